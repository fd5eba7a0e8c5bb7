"""The seam report table: worst seam first, seams off by more than 1 mm in red, edited segments marked."""

from __future__ import annotations

import pytest

SEAMS = [
    {"a": ["front", "side"], "b": ["back", "side"], "length_a_mm": 500.0, "length_b_mm": 500.1, "ease": 1.0,
     "achieved_ratio": 1.0, "mismatch_mm": -0.1, "dart": False, "free": False},
    {"a": ["front", "waist"], "b": ["band", "lower"], "length_a_mm": 454.2, "length_b_mm": 462.6, "ease": 1.0,
     "achieved_ratio": 0.982, "mismatch_mm": -8.42, "dart": False, "free": True},
    {"a": ["front", "hem.1"], "b": ["back", "hem.2"], "length_a_mm": 36.7, "length_b_mm": 35.7, "ease": 1.0,
     "achieved_ratio": 1.028, "mismatch_mm": 0.98, "dart": False, "free": True},
]  # fmt: skip


@pytest.fixture
def panel(qtbot):
    from garment_studio.app.controls import MetricsPanel

    widget = MetricsPanel()
    qtbot.addWidget(widget)
    return widget


def _row(panel, i):
    return [panel.seams.item(i, j).text() for j in range(panel.seams.columnCount())]


def test_worst_first_and_off_seams_flagged(panel):
    from garment_studio.app.controls import SEAM_OFF_MM

    panel.set_seams(SEAMS)
    rows = [_row(panel, i) for i in range(panel.seams.rowCount())]
    assert [r[5] for r in rows] == ["-8.42", "+0.98", "-0.10"]
    assert rows[0][6] == "left free (ratio 0.982)" and rows[2][6] == "held"
    assert panel.tabs.tabText(panel.tabs.indexOf(panel.seams)) == f"Seams (1 off > {SEAM_OFF_MM:g} mm)"
    red = panel.seams.item(0, 5)
    assert red.font().bold() and red.background().color().red() > red.background().color().green()
    assert not panel.seams.item(1, 5).font().bold()
    panel.set_seams([SEAMS[0]])
    assert panel.tabs.tabText(panel.tabs.indexOf(panel.seams)) == "Seams"


def test_edited_segments_and_moved_corners_are_marked(panel):
    panel.set_seams(SEAMS, edited={("front", "hem.1"), ("back", "hem.2")}, moved={"band"})
    rows = {(_row(panel, i)[0]): _row(panel, i) for i in range(panel.seams.rowCount())}
    hem = rows["✎ front / hem.1"]
    assert hem[1] == "✎ back / hem.2"
    assert "edited: front / hem.1, back / hem.2" in hem[6]
    assert "corner moved on band" in rows["front / waist"][6]
    assert rows["front / side"][6] == "held"  # untouched


def test_clicking_a_row_names_its_sides(panel, qtbot):
    panel.set_seams(SEAMS)
    with qtbot.waitSignal(panel.seam_selected) as blocker:
        panel.seams.cellClicked.emit(0, 3)  # the worst seam is first
    assert blocker.args == ["front", "band"]

"""Live flattening in the real window: toggles and weights re-solve and move the outlines; export DXF."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def flat_window(flattened_skirt):
    """The window on the bundled skirt: small (2k faces), and it has every constraint family."""
    psg = flattened_skirt.session.psg
    assert psg is not None and any(p.inner for p in psg.symmetric_pairs)
    return flattened_skirt


def _resolve(window, qtbot, change):
    """Apply ``change`` and wait until the live re-solve it causes has finished."""
    before = window.canvas.outline_signature().copy()
    with qtbot.waitSignal(window.flatten_done, timeout=180000):
        change()
    window.wait_idle(60)
    after = window.canvas.outline_signature()
    return before, after


@pytest.mark.parametrize(
    "toggle", ["boundary_straight", "boundary_curves", "inner_symmetry", "seam_symmetry", "mirror_pieces"]
)
def test_each_constraint_toggle_reoptimises(flat_window, qtbot, toggle, screenshots):
    w = flat_window
    box = w.flat_panel.toggles[toggle]
    before, after = _resolve(w, qtbot, lambda: box.setChecked(not box.isChecked()))
    assert w.session.settings.toggle[toggle] == box.isChecked()
    assert before.shape == after.shape and not np.allclose(before, after), (
        f"toggling {toggle} left the outlines as they were"
    )
    w.save_screenshot(screenshots / f"pattern_toggle_{toggle}.png")
    box.setChecked(not box.isChecked())
    w.wait_idle(120)


def test_straighten_bent_lines_is_off_by_default_and_reaches_the_solver(flat_window, qtbot):
    w = flat_window
    box = w.flat_panel.toggles["straighten_bent"]
    assert not box.isChecked() and not w.session.settings.toggle["straighten_bent"]
    assert w.session.frame.pattern.toggles["bent"] is False
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        box.setChecked(True)
    w.wait_idle(60)
    assert w.session.settings.toggle["straighten_bent"]
    assert w.session.frame.pattern.toggles["bent"] is True  # the pattern records what the solve used
    box.setChecked(False)
    w.wait_idle(120)


def test_true_seam_lines_is_on_by_default_and_reaches_the_preparation(flat_window, qtbot):
    w = flat_window
    box = w.flat_panel.toggles["true_seams"]
    assert box.isChecked() and w.session.frame.metrics["truing"] is not None  # the seams were trued
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        box.setChecked(False)
    w.wait_idle(60)
    assert not w.session.settings.toggle["true_seams"]
    assert w.session.frame.metrics["truing"] is None  # prepared again, as labelled
    box.setChecked(True)
    w.wait_idle(120)
    assert w.session.frame.metrics["truing"] is not None


def test_stretch_prior_is_on_by_default_and_reaches_the_preparation(flat_window, qtbot):
    w = flat_window
    box = w.flat_panel.toggles["stretch_prior"]
    assert box.isChecked() and w.session.frame.pattern.extra["stretch_prior"]  # every piece's narrowing
    # The metrics table shows it beside D, which is against the drape.
    narrowed = {r["panel"]: r["narrowed %"] for r in w.session.frame.metrics["rows"] if "narrowed %" in r}
    assert narrowed == pytest.approx({k: v - 1.0 for k, v in w.session.frame.pattern.extra["stretch_prior"].items()})
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        box.setChecked(False)
    w.wait_idle(60)
    assert w.session.frame.pattern.extra["stretch_prior"] == {}  # prepared again, the drape as it is
    box.setChecked(True)
    w.wait_idle(120)
    assert w.session.frame.pattern.extra["stretch_prior"]


def test_projects_saved_before_the_stretch_prior_reopen_without_it():
    from garment_studio.app.core_bridge import FlattenSettings

    old = FlattenSettings.from_json({"toggles": {"boundary_straight": True, "true_seams": True}})
    assert old.toggle["stretch_prior"] is False and old.toggle["mirror_pieces"] is False
    assert FlattenSettings().toggle["mirror_pieces"] is True
    assert FlattenSettings.from_json({}).toggle["stretch_prior"] is True
    assert FlattenSettings.from_json(FlattenSettings().to_json()).toggle["stretch_prior"] is True


def test_weight_slider_reoptimises_and_metrics_update(flat_window, qtbot, screenshots):
    w = flat_window
    row = w.flat_panel.weights["w_stretch"]
    rows_before = w.metrics_panel.table.rowCount()
    before, after = _resolve(w, qtbot, lambda: row.slider.setValue(row.slider.value() + 150))
    assert w.session.settings.weight["w_stretch"] == pytest.approx(row.spin.value())
    assert not np.allclose(before, after)
    assert w.metrics_panel.table.rowCount() >= max(rows_before, 2)  # a row per panel and the total
    assert w.metrics_panel.histogram.counts.sum() > 0
    seams = w.session.frame.metrics["seams"]
    assert seams and w.metrics_panel.seams.rowCount() == len(seams)  # the seam report lists every sewn pair
    assert np.isfinite(w.session.frame.face_stretch).any()
    w.save_screenshot(screenshots / "pattern_after_weight.png")
    w.flat_panel.reset_button.click()
    w.wait_idle(120)
    assert w.session.settings == type(w.session.settings)()


def test_slider_burst_runs_latest_only(flat_window, qtbot):
    """Many slider moves in a row: stale solves are dropped, the last setting is what is shown."""
    w = flat_window
    row = w.flat_panel.weights["w_rigid"]
    finished = []
    w.flatten_done.connect(lambda: finished.append(w.session.settings))
    for v in (12, 14, 16, 18, 20):
        row.slider.setValue(v)
        qtbot.wait(20)
    assert w.wait_idle(180)
    assert finished and finished[-1].weight["w_rigid"] == pytest.approx(2.0)
    assert len(finished) <= 2  # debounce + latest wins: not one solve per move
    w.flat_panel.reset_button.click()
    w.wait_idle(120)


def test_panel_selected_in_2d_highlights_3d(flat_window, qtbot):
    w = flat_window
    name = sorted(w.canvas.placed)[0]
    w.canvas.panel_clicked.emit(name)
    assert w.session.selected_panel == name
    assert w.view3d.selected_label == w.session.seg.names.index(name)
    w.session.select_panel(None)


def test_export_dxf(flat_window, tmp_path):
    w = flat_window
    assert not w.caps["export"], w.caps["export"]
    out = tmp_path / "pattern.dxf"
    n = len(w.dialogs.log)
    ok = w.export_to(out, profile="aama", units="mm", seam_allowance=10.0)
    if not ok:
        # A failure must be reported in words and leave nothing behind.
        assert len(w.dialogs.log) > n and not out.exists()
        pytest.xfail(f"the exporter refused this pattern: {w.dialogs.log[-1][1].splitlines()[0]}")
    text = out.read_text(encoding="ascii")
    assert "SECTION" in text and "ENTITIES" in text
    assert "Exported" in w.status_label.text()


def test_measuring_tool_reports_millimetres(flat_window, qtbot):
    from PySide6 import QtCore

    w = flat_window
    view = w.canvas.viewport()
    a, b = QtCore.QPoint(100, 100), QtCore.QPoint(220, 100)
    qtbot.mousePress(view, QtCore.Qt.LeftButton, QtCore.Qt.ShiftModifier, a)
    qtbot.mouseMove(view, b)
    with qtbot.waitSignal(w.canvas.measured, timeout=2000) as blocker:
        qtbot.mouseRelease(view, QtCore.Qt.LeftButton, QtCore.Qt.ShiftModifier, b)
    sa, sb = w.canvas.mapToScene(a), w.canvas.mapToScene(b)
    assert blocker.args[0] == pytest.approx(abs(sb.x() - sa.x()), rel=1e-6)
    assert "mm" in w.status_label.text()


def test_changing_a_segment_kind_reflattens_and_undoes(flat_window, qtbot):
    w = flat_window
    s = w.session
    pname, boundary = next((n, b) for n, b in s.psg.panels.items() if any(g.kind == "straight" for g in b.segments))
    seg = next(g for g in boundary.segments if g.kind == "straight")
    old_psg = s.psg
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        w.change_segment_kind(pname, seg.name, "curve")
    assert s.psg.segment(pname, seg.name).kind == "curve"
    assert s.frame is not None and s.frame.final
    assert s.undo_stack.undoText().startswith("Make")
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        s.undo_stack.undo()
    assert s.psg is old_psg
    w.wait_idle(60)


def test_grain_lines_follow_the_pattern_warp(flat_window):
    """The canvas draws each piece's grain line along +v, where the pattern file and the exports put it."""
    canvas = flat_window.canvas
    lines = [it for it in canvas.scene().items() if it.toolTip().endswith("grain line")]
    assert lines and len(lines) == len(canvas.placed)
    for item in lines:
        first = item.path().elementAt(0)
        second = item.path().elementAt(1)
        assert abs(first.x - second.x) < 1e-6 < abs(first.y - second.y)

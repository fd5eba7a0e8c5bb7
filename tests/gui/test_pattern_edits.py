"""Editing in 2D on the real window: drag a corner, split and merge segments, undo, save and reopen."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PySide6 import QtCore


@pytest.fixture(scope="module")
def edit_window(flattened_skirt):
    return flattened_skirt


def _largest_panel(w) -> tuple[str, str]:
    """(outline name, PSG panel) of the panel with the most vertices."""
    from garment_studio.app import core_bridge as core

    names = core.psg_panel_names(w.session.psg, w.outlines)
    name = max((n for n in w.canvas.placed if n in names), key=lambda n: len(w.canvas.placed[n]))
    return name, names[name]


def _view_px(w, point: QtCore.QPointF) -> QtCore.QPoint:
    return w.canvas.mapFromScene(point)


def _flipped(w, name: str) -> int:
    row = next(r for r in w.session.frame.metrics["rows"] if r["panel"] == name)
    return int(row["flipped"])


def _undo_all(w, qtbot) -> None:
    s = w.session
    while s.undo_stack.canUndo():
        with qtbot.waitSignal(w.flatten_done, timeout=180000):
            s.undo_stack.undo()
        w.wait_idle(60)


def _drag(w, qtbot, name: str, vertex: int, mm: float) -> QtCore.QPointF:
    """Drag a corner ``mm`` outwards with the mouse; the scene point it was dropped on."""
    canvas, view = w.canvas, w.canvas.viewport()
    start = canvas.corner_scene_pos(name, vertex)
    centre = canvas.placed[name].mean(axis=0)
    away = np.array([start.x() - centre[0], -start.y() - centre[1]])
    away /= np.linalg.norm(away)
    goal = QtCore.QPointF(start.x() + mm * away[0], start.y() - mm * away[1])
    a, b = _view_px(w, start), _view_px(w, goal)
    qtbot.mousePress(view, QtCore.Qt.LeftButton, QtCore.Qt.NoModifier, a)
    qtbot.mouseMove(view, (a + b) / 2)
    qtbot.mouseMove(view, b)
    dropped = canvas.mapToScene(b)
    t0 = time.perf_counter()
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        qtbot.mouseRelease(view, QtCore.Qt.LeftButton, QtCore.Qt.NoModifier, b)
    print(f"drop to re-flattened pattern: {time.perf_counter() - t0:.2f} s")
    w.wait_idle(60)
    assert canvas.mapToScene(b) == dropped  # the view did not move under the mouse
    return dropped


def test_drag_a_corner_moves_it_and_undo_restores(edit_window, qtbot, screenshots):
    from garment_studio.app.latency import LatencyProbe
    from garment_studio.flatten.edits import corners

    w, s = edit_window, edit_window.session
    name, pname = _largest_panel(w)
    vertex = corners(s.psg, pname)[0]
    before = w.canvas.outline_signature().copy()
    uvs_before = {k: v.copy() for k, v in s.frame.uvs.items()}
    start = w.canvas.corner_scene_pos(name, vertex)
    probe = LatencyProbe(10)
    probe.start()
    dropped = _drag(w, qtbot, name, vertex, 15.0)
    probe.stop()
    latency = probe.summary()
    print("event-loop latency while the drag re-flattens:", latency)
    assert latency["max_ms"] < 500
    assert s.undo_stack.undoText() == f"Move a corner of {pname}"
    # Every corner of the piece is pinned: the dragged one where it was dropped, the others where they were.
    assert {v for p, v in s.pins if p == pname} == set(corners(s.psg, pname))
    after = w.canvas.outline_signature()
    assert after.shape == before.shape and not np.allclose(after, before)
    landed = w.canvas.corner_scene_pos(name, vertex)
    miss = np.hypot(landed.x() - dropped.x(), landed.y() - dropped.y())
    moved = np.hypot(landed.x() - start.x(), landed.y() - start.y())
    print(f"corner dragged {moved:.2f} mm, lands {miss:.4f} mm from where it was dropped")
    assert miss < 0.5 and moved > 10.0
    local = int(np.flatnonzero(w.outlines[name].vertex_map == vertex)[0])
    assert np.linalg.norm(s.frame.uvs[name][local] - s.pins[(pname, vertex)]) < 0.5
    assert _flipped(w, name) == 0
    assert (pname, vertex) in w.canvas.pins  # drawn as a pinned (red) corner
    w.save_screenshot(screenshots / "pattern_corner_dragged.png")
    w.canvas.grab().save(str(screenshots / "canvas_corner_dragged.png"))
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        s.undo_stack.undo()
    w.wait_idle(60)
    assert s.pins == {}
    back = w.canvas.corner_scene_pos(name, vertex)
    print(f"after undo the corner is {np.hypot(back.x() - start.x(), back.y() - start.y()):.3f} mm from where it was")
    assert np.hypot(back.x() - start.x(), back.y() - start.y()) < 0.5
    # Undo gives back the pattern the edit started from (the worker keeps results per pins and settings).
    assert max(np.abs(s.frame.uvs[k] - uv).max() for k, uv in uvs_before.items()) < 0.5
    # Redo, then release the piece's pins from the segment menu: a new undo step, nothing pinned.
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        s.undo_stack.redo()
    w.wait_idle(60)
    assert s.pins and w.canvas.pins
    _, ids, _ = w.canvas._items[name]["segments"][0]
    pos = _view_px(w, QtCore.QPointF(*(w.canvas.placed[name][ids[len(ids) // 2]] * [1, -1])))
    release = next(fn for text, fn in w.canvas.segment_actions(pos) if text.startswith("Release the pinned corners"))
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        release()
    w.wait_idle(60)
    assert s.pins == {} and w.canvas.pins == set() and s.undo_stack.undoText() == f"Release the corners of {pname}"
    s.undo_stack.undo()
    s.undo_stack.undo()
    w.wait_idle(60)
    assert s.pins == {} and not s.undo_stack.canUndo()


def test_split_and_merge_segments_from_the_canvas(edit_window, qtbot, screenshots):
    w, s = edit_window, edit_window.session
    base = s.psg
    name, pname = _largest_panel(w)
    item, ids, seg = max(w.canvas._items[name]["segments"], key=lambda t: len(t[1]))
    n_before = len(s.psg.panels[pname].segments)
    n_items = len(w.canvas._items[name]["segments"])
    pos = _view_px(w, QtCore.QPointF(*(w.canvas.placed[name][ids[len(ids) // 2]] * [1, -1])))
    split = next(fn for text, fn in w.canvas.segment_actions(pos) if text.startswith(f"Split {pname} / {seg.name}"))
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        split()
    w.wait_idle(60)
    assert len(s.psg.panels[pname].segments) == n_before + 1
    assert len(w.canvas._items[name]["segments"]) == n_items + 1  # drawn with one more segment
    assert s.frame.final and _flipped(w, name) == 0
    assert s.undo_stack.undoText() == f"Split {pname} / {seg.name}"
    w.save_screenshot(screenshots / "pattern_segment_split.png")
    w.canvas.grab().save(str(screenshots / "canvas_segment_split.png"))
    # Merge the halves back with the keyboard: M on the first half, under the mouse.
    first = next(t for t in w.canvas._items[name]["segments"] if t[2].name == f"{seg.name}.1")
    pos = _view_px(w, QtCore.QPointF(*(w.canvas.placed[name][first[1][len(first[1]) // 2]] * [1, -1])))
    qtbot.mouseMove(w.canvas.viewport(), pos)
    assert any(t.startswith(f"Merge {pname} / {seg.name}.1 with the next") for t, _ in w.canvas.segment_actions(pos))
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        QtCore.QTimer.singleShot(0, lambda: qtbot.keyClick(w.canvas, QtCore.Qt.Key_M))
    w.wait_idle(60)
    merged = s.psg.panels[pname].segments
    assert [g.name for g in merged] == [g.name for g in base.panels[pname].segments]
    assert all(np.array_equal(a.vertices, b.vertices) for a, b in zip(merged, base.panels[pname].segments, strict=True))
    _undo_all(w, qtbot)
    assert s.psg is base and s.psg_edits == ()


def test_edits_survive_save_and_reopen(edit_window, qtbot, tmp_path):
    from garment_studio.flatten.edits import corners

    w, s = edit_window, edit_window.session
    name, pname = _largest_panel(w)
    item, ids, seg = max(w.canvas._items[name]["segments"], key=lambda t: len(t[1]))
    vertex = int(w.outlines[name].vertex_map[ids[len(ids) // 3]])
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        assert w.split_segment(pname, seg.name, vertex)
    w.wait_idle(60)
    corner = corners(s.psg, pname)[0]
    _drag(w, qtbot, name, corner, 12.0)
    saved_edits, saved_pins = s.psg_edits, dict(s.pins)
    saved_segments = [g.name for g in s.psg.panels[pname].segments]
    saved_uvs = {k: v.copy() for k, v in s.frame.uvs.items()}
    path = tmp_path / "edited.gsproj"
    assert w.save_to(path)
    _undo_all(w, qtbot)
    assert s.pins == {} and s.psg_edits == ()
    with qtbot.waitSignal(w.loaded, timeout=30000):
        w.open_path(path, ask=False)
    w.wait_idle(120)
    assert s.psg_edits == saved_edits and s.pins == saved_pins
    assert [g.name for g in s.psg.panels[pname].segments] == saved_segments
    for k, uv in saved_uvs.items():
        np.testing.assert_array_equal(s.frame.uvs[k], uv)
    assert w.canvas.pins == set(saved_pins) and not s.dirty
    # A fresh (cold) flatten of the reopened project holds the corners where they were saved.
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        w.run_flatten()
    w.wait_idle(60)
    local = {int(g): i for i, g in enumerate(w.outlines[name].vertex_map)}
    worst = max(np.linalg.norm(s.frame.uvs[name][local[v]] - uv) for (p, v), uv in s.pins.items() if p == pname)
    print(f"reopened and re-flattened cold: pins within {worst:.4f} mm")
    assert worst < 0.5 and _flipped(w, name) == 0
    s.mark_clean()


def _seam_rows(w) -> list[list[str]]:
    table = w.metrics_panel.seams
    return [[table.item(i, j).text() for j in range(table.columnCount())] for i in range(table.rowCount())]


def test_seam_report_marks_the_seams_of_edited_pieces(edit_window, qtbot, screenshots):
    """A split sewn segment: both halves' seams are marked edited in the report, with their mismatch; undo clears it."""
    w, s = edit_window, edit_window.session
    pname, seg = next(
        (p, g) for p, b in s.psg.panels.items() for g in b.segments if g.partner is not None and len(g.vertices) >= 5
    )
    qname, tname = seg.partner
    middle = int(seg.vertices[len(seg.vertices) // 2])
    halves = {f"{pname} / {seg.name}.1", f"{pname} / {seg.name}.2"}

    def rows_of_halves():
        return [r for r in _seam_rows(w) if {r[0].removeprefix("✎ "), r[1].removeprefix("✎ ")} & halves]

    assert rows_of_halves() == []
    with qtbot.waitSignal(w.flatten_done, timeout=180000):
        assert w.split_segment(pname, seg.name, middle)
    w.wait_idle(60)
    rows = _seam_rows(w)
    edited = rows_of_halves()
    assert len(edited) == 2
    for r in edited:
        assert r[0].startswith("✎ ") and r[1].startswith("✎ ") and "edited:" in r[6]
        assert f"{qname} / {tname}." in (r[0] + r[1])  # sewn half to half
        assert r[5][0] in "+-" and abs(float(r[5])) < 1000
    # The worst seam first, each mismatch signed in mm.
    off = [abs(float(r[5])) for r in rows]
    assert off == sorted(off, reverse=True)
    # Clicking a row selects its side A's piece in both views.
    from garment_studio.app import core_bridge as core

    w.metrics_panel.seams.cellClicked.emit(0, 0)
    side_a = rows[0][0].removeprefix("✎ ").split(" / ")[0]
    assert core.psg_panel_names(s.psg, w.outlines)[s.selected_panel] == side_a
    assert w.canvas.selected == s.selected_panel
    w.metrics_panel.tabs.setCurrentWidget(w.metrics_panel.seams)
    w.save_screenshot(screenshots / "seam_report_after_split.png")
    s.select_panel(None)
    w.metrics_panel.tabs.setCurrentIndex(0)
    s.undo_stack.undo()
    w.wait_idle(60)
    assert rows_of_halves() == []

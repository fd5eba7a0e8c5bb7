"""Drive the real main window: open, QA brush + undo, PSG problems, project round trip, errors, latency."""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore

from garment_studio.app import core_bridge as core
from garment_studio.app.latency import LatencyProbe


def _center(widget) -> QtCore.QPoint:
    return QtCore.QPoint(widget.width() // 2, widget.height() // 2)


def test_opens_demo_garment_coloured_by_panel(window, screenshots):
    s = window.session
    assert s.garment is not None and s.garment.n_faces > 1000
    assert s.seg is not None and len(s.seg.names) >= 2
    colors = window.view3d.face_colors()
    # Faces of two different panels get different colours, faces of one panel the same.
    a, b = np.flatnonzero(s.seg.labels == 0)[:1], np.flatnonzero(s.seg.labels == 1)[:1]
    assert not np.array_equal(colors[a], colors[b])
    assert len(np.unique(colors[s.seg.labels == 0], axis=0)) == 1
    assert window.view3d._lines_actor is not None  # panel boundaries drawn
    assert window.save_screenshot(screenshots / "window_demo.png")


def test_pick_face_selects_panel_in_both_views(window, qtbot):
    plotter = window.view3d.plotter
    window.view3d.camera("front")
    qtbot.wait(50)
    face = window.view3d.pick_face(plotter.width() / 2, plotter.height() / 2)
    assert face >= 0
    qtbot.mouseClick(plotter, QtCore.Qt.LeftButton, pos=_center(plotter))
    name = window.session.panel_of_face(face)
    assert window.session.selected_panel == name
    assert window.canvas.selected == name
    label = window.session.seg.names.index(name)
    assert window.view3d.selected_label == label
    window.session.select_panel(None)


def test_brush_relabels_faces_and_undo_restores(window, qtbot, screenshots):
    s = window.session
    plotter = window.view3d.plotter
    window.view3d.camera("front")
    before = s.seg.labels.copy()
    face = window.view3d.pick_face(plotter.width() / 2, plotter.height() / 2)
    assert face >= 0
    target = next(i for i in range(len(s.seg.names)) if i != before[face])
    window.qa_panel.label_combo.setCurrentIndex(target)
    window.qa_panel.tool_buttons["brush"].click()
    assert window.view3d.tool == "brush"
    window.qa_panel.radius.setValue(4.0)
    c = _center(plotter)
    qtbot.mousePress(plotter, QtCore.Qt.LeftButton, pos=c)
    qtbot.mouseMove(plotter, c + QtCore.QPoint(15, 0))
    qtbot.mouseRelease(plotter, QtCore.Qt.LeftButton, pos=c + QtCore.QPoint(15, 0))
    changed = np.flatnonzero(s.seg.labels != before)
    assert len(changed) > 5, "the brush stroke changed no faces"
    assert np.all(s.seg.labels[changed] == target)
    assert s.undo_stack.count() == 1  # one stroke, one undo step
    assert s.dirty
    window.save_screenshot(screenshots / "window_after_brush.png")
    s.undo_stack.undo()
    assert np.array_equal(s.seg.labels, before)
    s.undo_stack.redo()
    assert np.array_equal(np.flatnonzero(s.seg.labels != before), changed)
    s.undo_stack.undo()
    window.qa_panel.tool_buttons["navigate"].click()


def test_fill_reassigns_a_connected_region(window, qtbot):
    s = window.session
    plotter = window.view3d.plotter
    window.view3d.camera("front")
    before = s.seg.labels.copy()
    face = window.view3d.pick_face(plotter.width() / 2, plotter.height() / 2)
    region = window.view3d.fill_faces(face)
    assert np.all(before[region] == before[face])
    target = next(i for i in range(len(s.seg.names)) if i != before[face])
    window.qa_panel.label_combo.setCurrentIndex(target)
    window.qa_panel.tool_buttons["fill"].click()
    qtbot.mouseClick(plotter, QtCore.Qt.LeftButton, pos=_center(plotter))
    assert np.array_equal(np.flatnonzero(s.seg.labels != before), np.sort(region))
    s.undo_stack.undo()
    assert np.array_equal(s.seg.labels, before)
    window.qa_panel.tool_buttons["navigate"].click()


def test_brush_only_offers_template_labels(window):
    combo = window.qa_panel.label_combo
    assert [combo.itemText(i) for i in range(combo.count())] == list(window.session.seg.names)


def test_psg_problems_select_faces(window, qtbot):
    assert not window.caps["psg"], window.caps["psg"]
    s = window.session
    qtbot.waitUntil(lambda: s.psg is not None or s.psg_error is not None, timeout=30000)
    assert s.psg is not None, s.psg_error
    assert {b.label for b in s.psg.panels.values()} == set(np.unique(s.seg.labels).tolist())
    # A problem naming a panel selects exactly that panel's faces.
    name = s.seg.names[0]
    faces = core.problem_faces(f"panel '{name}' has an extra seam", s.garment, s.seg, s.psg)
    assert np.array_equal(faces, np.flatnonzero(s.seg.labels == 0))
    window.qa_panel.problems.clear()
    window.qa_panel.problems.addItem(f"panel '{name}' has an extra seam")
    item = window.qa_panel.problems.item(0)
    window.qa_panel.problems.itemClicked.emit(item)
    assert np.array_equal(window.view3d.highlight_faces, faces)
    s.select_faces(None)


def test_project_round_trip_keeps_state(window, qtbot, tmp_path):
    s = window.session
    before = s.seg.labels.copy()
    window.qa_panel.label_combo.setCurrentIndex(1)
    assert s.relabel(np.arange(40), 1)
    window.flat_panel.weights["w_sym"].spin.setValue(7.5)
    window.flat_panel.toggles["seam_symmetry"].setChecked(False)
    assert s.settings.weight["w_sym"] == 7.5 and not s.settings.toggle["seam_symmetry"]
    assert window.wait_idle(120)
    if window.caps["flatten"] is None:
        assert s.frame is not None and s.frame.final, window.dialogs.log
    path = tmp_path / "session.gsproj"
    assert window.save_to(path)
    assert not s.dirty
    saved_labels, saved_settings = s.seg.labels.copy(), s.settings
    saved_uvs = {} if s.frame is None else {k: v.copy() for k, v in s.frame.uvs.items()}
    # Change the session, then reopen the project: everything comes back.
    s.undo_stack.undo()
    window.flat_panel.reset_button.click()
    assert np.array_equal(s.seg.labels, before)
    with qtbot.waitSignal(window.loaded, timeout=30000):
        window.open_path(path, ask=False)
    window.wait_idle(60)
    assert np.array_equal(s.seg.labels, saved_labels)
    assert s.settings == saved_settings
    assert window.flat_panel.weights["w_sym"].spin.value() == 7.5
    assert not window.flat_panel.toggles["seam_symmetry"].isChecked()
    if saved_uvs:
        assert set(s.frame.uvs) == set(saved_uvs)
        for name, uv in saved_uvs.items():
            np.testing.assert_array_equal(s.frame.uvs[name], uv)
    assert s.project_path == path and not s.dirty
    window.flat_panel.reset_button.click()
    s.mark_clean()


def test_broken_file_reports_error_and_keeps_session(window, qtbot, tmp_path):
    s = window.session
    garment, labels = s.garment, s.seg.labels.copy()
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    n = len(window.dialogs.log)
    window.open_path(bad, ask=False)
    qtbot.waitUntil(lambda: len(window.dialogs.log) > n, timeout=10000)
    title, text = window.dialogs.log[-1]
    assert "Could not open" in title and "broken.obj" in text
    assert s.garment is garment and np.array_equal(s.seg.labels, labels)
    assert "broken.obj" in window.status_label.text()


def test_unsaved_changes_prompt_on_close(window):
    s = window.session
    other = (int(s.seg.labels[0]) + 1) % len(s.seg.names)
    assert s.relabel(np.arange(10), other)
    assert s.dirty
    window.dialogs.answers["save"] = "cancel"
    assert window.maybe_save() is False  # cancel keeps the window open
    window.dialogs.answers["save"] = "discard"
    assert window.maybe_save() is True
    s.undo_stack.undo()
    s.mark_clean()


def test_event_loop_never_stalls_during_jobs(window, qtbot, screenshots):
    """Timer latency while every available job runs in its worker (load, segmentation, template match, flatten)."""
    from garment_studio.resources import demo_garment

    probe = LatencyProbe(10)
    probe.start()
    window.open_path(demo_garment(), ask=False)
    assert window.wait_idle(120)
    ran = ["load"]
    if window.caps["segmentation"] is None:
        with qtbot.waitSignal(window.segmentation_done, timeout=180000):
            window.run_segmentation()
        ran.append("segmentation")
    window.wait_idle(120)
    if window.caps["flatten"] is None:
        with qtbot.waitSignal(window.flatten_done, timeout=120000):
            window.run_flatten()
        ran.append("flatten")
    probe.stop()
    summary = probe.summary()
    print("event-loop latency during", ran, summary)
    assert summary["ticks"] > 20
    assert summary["max_ms"] < 500, f"event loop stalled {summary['max_ms']:.0f} ms during {ran}"
    window.save_screenshot(screenshots / "window_after_jobs.png")


def test_drop_a_file_opens_it(window, qtbot, tmp_path):
    from PySide6 import QtCore, QtGui

    from garment_studio.resources import SAMPLES

    skirt = next(iter(sorted(SAMPLES.glob("skirt*/*_sim.obj"))))
    mime = QtCore.QMimeData()
    mime.setUrls([QtCore.QUrl.fromLocalFile(str(skirt))])
    pos = QtCore.QPointF(200, 200)
    enter = QtGui.QDragEnterEvent(pos, QtCore.Qt.CopyAction, mime, QtCore.Qt.LeftButton, QtCore.Qt.NoModifier)
    window.dragEnterEvent(enter)
    assert enter.isAccepted()
    drop = QtGui.QDropEvent(pos, QtCore.Qt.CopyAction, mime, QtCore.Qt.LeftButton, QtCore.Qt.NoModifier)
    with qtbot.waitSignal(window.loaded, timeout=30000):
        window.dropEvent(drop)
    assert window.session.mesh_path == skirt
    assert str(skirt.resolve()) == window.recent_files()[0]  # and it is a recent file now
    window.wait_idle(120)


def test_export_dialog_offers_every_format_and_option(window):
    from garment_studio.app import core_bridge as core

    assert not window.caps["export"], window.caps["export"]
    from garment_studio.app.export_dialog import ExportDialog

    dialog = ExportDialog(window)
    formats = [dialog.format_combo.itemData(i) for i in range(dialog.format_combo.count())]
    assert set(formats) == set(core.export_formats()) and {"dxf", "svg", "pdf", "json"} <= set(formats)
    dialog.format_combo.setCurrentIndex(formats.index("pdf"))
    dialog.tile_combo.setCurrentIndex(1)
    dialog.seam.setValue(15.0)
    options = dialog.options()
    assert dialog.path().suffix == ".pdf"
    assert options["tile"] in core.export_choices()["tile"] and options["seam_allowance"] == 15.0
    assert options["profile"] in core.export_choices()["profile"] and options["units"] in core.export_choices()["units"]
    dialog.deleteLater()


def _on_the_demo(window) -> None:
    """The demo garment with its file labels, flattened (an earlier test may have opened another file)."""
    from garment_studio.resources import demo_garment

    assert window.wait_idle(120)
    s = window.session
    if s.mesh_path != demo_garment() or s.seg is None or s.seg.source != "file" or s.undo_stack.canUndo():
        window.open_path(demo_garment(), ask=False)
        assert window.wait_idle(120)


def test_pattern_pieces_are_named_as_in_the_metrics(window):
    """The demo's file labels have their own names; the canvas shows the pattern graph's, like the tables."""
    _on_the_demo(window)
    s = window.session
    assert s.frame is not None and s.frame.final, window.dialogs.log
    names = core.psg_panel_names(s.psg, window.outlines)
    shown = {n: items["label"].text() for n, items in window.canvas._items.items()}
    assert shown and shown == {n: names[n] for n in shown}
    assert any(n != names[n] for n in shown)  # the file's names differ: the test would see a mix-up
    table = {r["panel"] for r in s.frame.metrics.get("rows", [])} - {"total"}
    assert set(shown.values()) <= table


# ---------------------------------------------------------------- segmentation notes
UNSURE = "unsure of the garment type (tshirt 55 %, dress 40 %): choose the type if this is wrong"


def _model_seg_with_a_sliver(garment):
    """The demo's labels as if the model gave them, with ~20 faces of one panel turned into a new tiny piece."""
    file_seg = core.file_segmentation(garment)
    labels = np.array(file_seg.labels)
    centroids = garment.face_centroids
    panel_faces = np.flatnonzero(labels == 0)
    seed = centroids[panel_faces[0]]
    sliver = panel_faces[np.argsort(np.linalg.norm(centroids[panel_faces] - seed, axis=1))[:20]]
    labels[sliver] = len(file_seg.names)
    names = (*file_seg.names, "sleeve_cuff_left_back")
    confidence = np.full(len(labels), 0.9)
    confidence[sliver] = 0.55
    seg = core.Segmentation(labels, names, confidence, "tshirt", "model", notes=(UNSURE,))
    return seg, sliver


def test_small_pieces_are_named_as_likely_wrong(window):
    _on_the_demo(window)
    g = window.session.garment
    seg, sliver = _model_seg_with_a_sliver(g)
    warnings = core.segmentation_warnings(g, seg)
    assert len(warnings) == 2
    assert warnings[0].startswith("The model is unsure")
    assert warnings[1].startswith("Piece 'sleeve_cuff_left_back' (") and "is very small" in warnings[1]
    assert "20 faces" in warnings[1]
    assert "stray bit of a wrong segmentation" in warnings[1]
    assert "mean confidence 0.55" in warnings[1]
    # The same labels from the file are the file's: nothing to say about them.
    file_like = core.Segmentation(seg.labels, seg.names, None, None, "file")
    assert core.segmentation_warnings(g, file_like) == []


def test_notes_shown_in_dock_and_status_bar_and_follow_the_brush(window, qtbot, screenshots, tmp_path):
    _on_the_demo(window)
    s = window.session
    seg, sliver = _model_seg_with_a_sliver(s.garment)
    window._on_seg_done(seg)  # as if the worker had returned it
    try:
        assert window.seg_panel.warnings.isVisibleTo(window)
        text = window.seg_panel.warnings.text()
        assert "unsure what kind of garment" in text and "sleeve_cuff_left_back" in text
        assert window.seg_notes_button.isVisibleTo(window)
        assert window.seg_notes_button.text() == "⚠ 2 notes on the segmentation"
        assert "sleeve_cuff_left_back" in window.seg_notes_button.toolTip()
        assert "The model is unsure" in window.status_label.text()
        assert window.canvas.suspect == {"sleeve_cuff_left_back"}  # marked and laid out last if drawn
        assert window.wait_idle(180)
        window.save_screenshot(screenshots / "window_segmentation_notes.png")
        # Later messages replace the status text; the button keeps the notes in sight.
        assert window.seg_notes_button.isVisibleTo(window)
        window.seg_notes_button.click()
        assert window.status_label.text().startswith("The model is unsure")
        # Painting the sliver into its neighbour removes its note; the model's own note stays.
        assert window.seg_panel.absorb_button.isVisibleTo(window)
        labels_before = s.seg.labels.copy()
        window.seg_panel.absorb_button.click()
        assert s.undo_stack.undoText() == "Paint small pieces into their neighbours"
        assert np.all(s.seg.labels[sliver] == 0)  # the panel it was cut out of, all around it
        others = np.setdiff1d(np.arange(len(labels_before)), sliver)
        np.testing.assert_array_equal(s.seg.labels[others], labels_before[others])
        assert window.seg_notes_button.text() == "⚠ 1 note on the segmentation"
        assert "sleeve_cuff_left_back" not in window.seg_panel.warnings.text()
        assert not window.seg_panel.absorb_button.isVisibleTo(window)
        assert window.canvas.suspect == set()
        s.undo_stack.undo()  # one step gives the sliver back
        np.testing.assert_array_equal(s.seg.labels, labels_before)
        assert window.seg_notes_button.text() == "⚠ 2 notes on the segmentation"
        # A saved project shows the model's notes again when it is reopened.
        assert window.wait_idle(180)
        path = tmp_path / "notes.gsproj"
        assert window.save_to(path)
        with qtbot.waitSignal(window.loaded, timeout=30000):
            window.open_path(path, ask=False)
        assert window.wait_idle(180)
        assert s.seg.notes == (UNSURE,)
        assert window.seg_notes_button.text() == "⚠ 2 notes on the segmentation"
    finally:
        while s.undo_stack.canUndo():
            s.undo_stack.undo()
        assert window.wait_idle(180)
        s.mark_clean()
        _on_the_demo(window)
    assert s.seg.source == "file"
    assert not window.seg_notes_button.isVisibleTo(window)
    assert not window.seg_panel.warnings.isVisibleTo(window)

"""The segmentation's notes (unsure garment type, low confidence, decimation, stray small pieces) reach the user."""

from __future__ import annotations

import numpy as np

from garment_studio.app import core_bridge as core

UNSURE = "unsure of the garment type (tshirt 55 %, dress 40 %): choose the type if this is wrong"
LOW = "low confidence (mean 0.41): this may not be a tshirt or a garment like those the model was trained on"
DECIMATE = "could not decimate the mesh for the network (the fork timed out); ran it on all faces"


def test_model_result_notes_reach_the_app_segmentation():
    from garment_studio.segment.infer import SegmentationResult

    labels = np.array([0, 0, 1], dtype=np.int64)
    result = SegmentationResult(labels, ("a", "b"), np.full(3, 0.9), "tshirt", notes=(UNSURE, DECIMATE))
    seg = core._as_segmentation(result, "auto")
    assert seg.notes == (UNSURE, DECIMATE)
    assert seg.garment_type == "tshirt"
    # Refinement and relabelling keep them (the garment type stays as unsure as it was).
    assert core.Segmentation(seg.labels, seg.names, notes=seg.notes).notes == seg.notes


def test_notes_in_plain_words():
    words = [core._plain_note(n) for n in (UNSURE, LOW, DECIMATE, "something else happened")]
    assert words[0].startswith("The model is unsure what kind of garment this is (tshirt 55 %, dress 40 %)")
    assert "choose the garment type and segment again" in words[0]
    assert words[1].startswith("The model is not sure of these labels (mean confidence 0.41): this may not be a tshirt")
    assert "decimate" not in words[2] and "the fork timed out" in words[2] and "every face" in words[2]
    assert words[3] == "Something else happened."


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
    g = window.session.garment
    seg, sliver = _model_seg_with_a_sliver(g)
    warnings = core.segmentation_warnings(g, seg)
    assert len(warnings) == 2
    assert warnings[0].startswith("The model is unsure")
    assert "'sleeve_cuff_left_back' is very small" in warnings[1] and "20 faces" in warnings[1]
    assert "mean confidence 0.55" in warnings[1]
    # The same labels from the file are the file's: nothing to say about them.
    file_like = core.Segmentation(seg.labels, seg.names, None, None, "file")
    assert core.segmentation_warnings(g, file_like) == []


def test_notes_shown_in_dock_and_status_bar_and_follow_the_brush(window, qtbot, screenshots):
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
        assert window.wait_idle(180)
        window.save_screenshot(screenshots / "window_segmentation_notes.png")
        # Later messages replace the status text; the button keeps the notes in sight.
        assert window.seg_notes_button.isVisibleTo(window)
        window.seg_notes_button.click()
        assert window.status_label.text().startswith("The model is unsure")
        # Painting the sliver into its neighbour removes its note; the model's own note stays.
        assert s.relabel(sliver, 0, "Paint")
        assert window.seg_notes_button.text() == "⚠ 1 note on the segmentation"
        assert "sleeve_cuff_left_back" not in window.seg_panel.warnings.text()
    finally:
        while s.undo_stack.canUndo():
            s.undo_stack.undo()
        assert window.wait_idle(180)
    assert s.seg.source == "file"
    assert not window.seg_notes_button.isVisibleTo(window)
    assert not window.seg_panel.warnings.isVisibleTo(window)

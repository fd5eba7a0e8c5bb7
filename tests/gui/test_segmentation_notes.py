"""The segmentation's notes (unsure garment type, low confidence, decimation) in plain words; the window tests are in test_window.py."""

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

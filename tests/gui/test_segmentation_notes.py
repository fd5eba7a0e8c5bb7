"""The segmentation's notes (unsure garment type, low confidence, decimation) in plain words; the window tests are in test_window.py."""

from __future__ import annotations

import numpy as np

from garment_studio.app import core_bridge as core

UNSURE = "unsure of the garment type (tshirt 55 %, dress 40 %): choose the type if this is wrong"
LOW = "low confidence (mean 0.41): this may not be a tshirt or a garment like those the model was trained on"
DECIMATE = "could not decimate the mesh for the network (the fork timed out); ran it on all faces"
OVERRULED = (
    "the network took this for a dress, but the mesh's seam lines fit a tshirt's panels "
    "(78 % of the boundaries on seam lines): segmented as a tshirt; choose the type if this is wrong"
)
GORES = (
    "the skirt's 10 gores were counted and numbered on the mesh's seam lines "
    "(the network found 7; 61 % of the garment relabelled)"
)
GODETS = (
    "the skirt back had 2 godets at its hem, bounded by seam lines, which the network did not label "
    "(check them in the 3D view)"
)
WAIST = "4.2 % of the garment lay on the wrong side of the waistband's ring seams: it went to its side"
GATHERED_WAIST = (
    "15.6 % of the garment lay on the wrong side of the waistband's seam, where its gathers stop: it went to its side"
)
UNSEWN = "panels that no template sews together meet: the torso back right and the sleeve right front"
GODET = (
    "the skirt front had a godet at its hem, bounded by seam lines, which the network did not label "
    "(check it in the 3D view)"
)

# segment.halves' three outcomes, as pair_halves words them.
HALF_ADDED = "the waistband back had no waistband front: added where the seams show it"
HALF_KEPT = "the sleeve cuff left back has no sleeve cuff left front, and the seams do not show where it is: check it"
HALF_DROPPED = (
    "the sleeve cuff right back had no sleeve cuff right front (no seam shows either): "
    "its faces went to the pieces around it"
)
HALF_NO_SEAMS = (
    "the collar left back had no collar left front (the mesh shows no seams to tell): "
    "its faces went to the pieces around it"
)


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
    words = [
        core._plain_note(n)
        for n in (
            UNSURE,
            LOW,
            DECIMATE,
            "something else happened",
            OVERRULED,
            GORES,
            GODETS,
            GODET,
            WAIST,
            GATHERED_WAIST,
        )
    ]
    assert words[0].startswith("The model is unsure what kind of garment this is (tshirt 55 %, dress 40 %)")
    assert "choose the garment type and segment again" in words[0]
    assert words[1].startswith("The model is not sure of these labels (mean confidence 0.41): this may not be a tshirt")
    assert "decimate" not in words[2] and "the fork timed out" in words[2] and "every face" in words[2]
    assert words[3] == "Something else happened."
    assert words[4].startswith(
        "The model took this for a dress, but the seams of the mesh match the panels of a tshirt"
    )
    assert "segmented as a tshirt" in words[4] and "choose the garment type and segment again" in words[4]
    assert words[5].startswith("The skirt has 10 gores by the seams of the mesh (the model found 7)")
    assert "61 % of the garment was relabelled" in words[5]
    assert words[6].startswith("The seams of the mesh show 2 godets let into the skirt back at the hem")
    assert words[7].startswith("The seams of the mesh show a godet let into the skirt front at the hem")
    assert words[8].endswith("4.2 % of the garment went to its side of the waistband (check the waist in the 3D view).")
    assert words[9].startswith("The waistband's gathers wrinkle the cloth down to its seam")
    unsewn = core._plain_note(UNSEWN)
    assert unsewn.startswith("Some pieces meet that no garment template sews together (the torso back right and")
    assert "15.6 % of the garment went to its side of the waistband" in words[9]


def test_lone_band_halves_in_plain_words():
    added, kept, dropped, no_seams = (core._plain_note(n) for n in (HALF_ADDED, HALF_KEPT, HALF_DROPPED, HALF_NO_SEAMS))
    assert added.startswith("Added the waistband front: the model found only the waistband back")
    assert kept.startswith("Kept the sleeve cuff left back although the model found no sleeve cuff left front")
    assert dropped.startswith("Dropped the sleeve cuff right back: the model found no sleeve cuff right front")
    assert "no seam of the mesh shows one" in dropped
    assert no_seams.startswith("Dropped the collar left back") and "the mesh has no seams to tell by" in no_seams


def test_skirt_pieces_in_plain_words(tiered_tube):
    """The notes segment.skirts and segment.halves write, as they write them, reworded."""
    from garment_studio.pattern.labels import canonical_labels
    from garment_studio.segment.halves import pair_halves
    from garment_studio.segment.skirts import hang_levels, one_family

    def argmax_cut(prob, allowed, firm=None):
        return np.asarray(allowed)[np.argmax(prob[:, allowed], axis=1)]

    classes = canonical_labels()
    everything = np.arange(len(classes))
    garment, graph, labels, _ = tiered_tube("level", "tiers")
    (copied,) = hang_levels(tiered_tube.prob(labels), labels, classes, everything, garment, graph, argmax_cut)[2]
    garment, graph, labels, _ = tiered_tube("level", "level")
    spaced, _ = hang_levels(tiered_tube.prob(labels), labels, classes, everything, garment, graph, argmax_cut)[2]
    # A lone back level (the tube shows no seam lines), and gores on a front and back skirt.
    centroids = garment.vertices[garment.faces].mean(axis=1)
    lone = np.where(labels == classes.index("skirt_front_0"), classes.index("skirt_front"), labels)
    (joined,) = pair_halves(tiered_tube.prob(lone), lone, classes, everything, centroids, graph, argmax_cut)[2]
    gored = np.where(centroids[:, 1] < 10, classes.index("skirt_panel_0"), lone)
    (gores,) = one_family(tiered_tube.prob(gored), gored, classes, everything, centroids, graph, argmax_cut)[2]
    garment, graph, labels, _ = tiered_tube("level", "level", gathered_below=20.0)
    gathered, _ = hang_levels(tiered_tube.prob(labels), labels, classes, everything, garment, graph, argmax_cut)[2]
    y = garment.vertices[garment.faces].mean(axis=1)[:, 1]
    off = np.where((np.asarray(garment.labels) == 1) & (y > 40) & (y < 55), classes.index("skirt_back"), labels)
    _, moved = hang_levels(tiered_tube.prob(off), off, classes, everything, garment, graph, argmax_cut)[2]
    # A front of level 0 only and no front waistband to touch: no base for it to hang from.
    garment, graph, labels, _ = tiered_tube("level", "tiers")
    bare = np.where(labels == classes.index("waistband_front"), classes.index("waistband_back"), labels)
    (baseless,) = hang_levels(tiered_tube.prob(bare), bare, classes, everything, garment, graph, argmax_cut)[2]
    assert baseless == "the skirt front 0 had no skirt front above it: its tiers were copied from the back's"
    words = [core._plain_note(n) for n in (copied, spaced, joined, gores, gathered, moved, baseless)]
    assert words[0].startswith(
        "The model hung the skirt front 0 from the top of the skirt instead of from the skirt front"
    )
    assert "this side's tiers were copied from the back's" in words[0]
    assert "they were spaced evenly up the skirt" in words[1]
    assert words[4].endswith("the tier seam was put where the gathers' wrinkles stop (check it in the 3D view).")
    assert words[5].startswith("Moved the skirt back's tier seam to where the gathers' wrinkles stop")
    assert words[6] == (
        "The model gave the skirt front 0 no skirt front above it to hang from: its tiers were copied from the "
        "back's (check the tier seams in the 3D view)."
    )
    assert words[2].startswith("Joined the skirt back 0 to the skirt back: the model found no skirt front 0")
    assert words[3].startswith("The model gave") and "the gores went to the pieces beside them" in words[3]
    # A band's half dropped to the pieces around it is not a level joined to its base.
    assert core._plain_note(HALF_DROPPED).startswith("Dropped the sleeve cuff right back")


def test_small_pieces_by_area_and_confidence():
    """Under 1 % of the garment, or under 3 % with a mean confidence under 0.7 (the demo's false cuffs, not true ones)."""
    from types import SimpleNamespace

    # One face per piece, its area the piece's share: body, body, false cuff, true cuff, sliver.
    share = np.array([0.50, 0.455, 0.02, 0.02, 0.005])
    confidence = np.array([0.9, 0.9, 0.62, 0.75, 0.9])
    garment = SimpleNamespace(face_areas=share, n_faces=len(share))
    names = ("torso", "sleeve", "cuff_false", "cuff_true", "sliver")
    seg = core.Segmentation(np.arange(5), names, confidence, "tshirt", "model")
    assert core.small_pieces(garment, seg) == [4, 2]  # smallest first
    warnings = core.segmentation_warnings(garment, seg)
    assert warnings[0].startswith(
        "Piece 'sliver' (0.5 % of the garment, 1 face, mean confidence 0.90) is very small: it"
    )
    assert warnings[1].startswith("Piece 'cuff_false' (2.0 % of the garment, 1 face, mean confidence 0.62) is small")
    assert "paint it into the piece beside it" in warnings[1]
    assert len(warnings) == 2
    # Several at once: one sentence naming them all.
    several = SimpleNamespace(face_areas=np.array([0.49, 0.49, 0.004, 0.006, 0.01]), n_faces=5)
    seg = core.Segmentation(np.arange(5), tuple("abcde"), np.full(5, 0.9), "tshirt", "model")
    many = core.segmentation_warnings(several, seg)
    assert len(many) == 1
    assert many[0].startswith("Pieces 'c' (0.4 % of the garment, 1 face, mean confidence 0.90), 'd' (0.6 %")
    assert "are very small: they may be stray bits" in many[0] and "paint them into the pieces beside them" in many[0]
    assert "'e'" not in many[0]  # 1 % and sure of: a piece like any other
    # Labels from the file are the file's.
    assert core.small_pieces(garment, core.Segmentation(np.arange(5), names, None, None, "file")) == []

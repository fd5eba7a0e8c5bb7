"""A skirt's pieces: levels hang from the piece above them, and gores do not mix with a
front and back (segment.skirts; lone levels in segment.halves)."""

from __future__ import annotations

import numpy as np
import pytest
from one_hot import one_hot

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.features import FacePairs, face_pairs, normalised_vertices
from garment_studio.segment.halves import pair_halves
from garment_studio.segment.infer import network_cut
from garment_studio.segment.skirts import hang_levels, hung_from_top, level_parent, mixes_families, one_family
from garment_studio.segment.train import class_labels

CLASSES = canonical_labels()
INDEX = {c: i for i, c in enumerate(CLASSES)}
needs_corpus = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")

TIER_CLASSES = [
    "waistband_front",
    "skirt_front",
    "skirt_front_0",
    "skirt_front_1",
    "skirt_back",
    "skirt_back_0",
    "waistband_back",
    "torso_front_left",
]


def _graph(pairs, lengths=None, n=None):
    """Face pairs sharing edges of the given lengths (1 by default)."""
    pairs = np.asarray(pairs)
    n = n or int(pairs.max()) + 1
    return FacePairs(
        pairs=pairs,
        pair_length=np.ones(len(pairs)) if lengths is None else np.asarray(lengths, dtype=float),
        pair_dihedral=np.zeros(len(pairs)),
        area=np.ones(n),
    )


def _column(labels):
    """Faces in a column from the waist down, each pair of neighbours sharing an edge of length 1."""
    return _graph([(i, i + 1) for i in range(len(labels) - 1)], n=len(labels))


def _argmax_cut(prob, allowed, firm=None):
    allowed = np.asarray(allowed)
    return allowed[np.argmax(prob[:, allowed], axis=1)]


def test_levels_hang_from_the_top_where_they_touch_it():
    everything = np.arange(len(TIER_CLASSES))
    # waistband, then level 0 and level 1: the front's levels hang from the top.
    hung = np.array([0, 2, 2, 3, 3])
    assert hung_from_top(hung, TIER_CLASSES, _column(hung), everything) == ["front"]
    # From a bodice too (a dress).
    assert hung_from_top(np.array([7, 2, 3]), TIER_CLASSES, _column([7, 2, 3]), everything) == ["front"]
    # With the base between them, or no level at all, or a base the labels may not use:
    # nothing to move.
    for labels, allowed in (
        (np.array([0, 1, 2, 3]), everything),
        (np.array([0, 1, 1]), everything),
        (hung, np.array([0, 2, 3])),
        (np.array([1, 2, 3]), everything),
        (np.array([6, 2, 1]), everything),  # the other side's waistband is no contact
    ):
        assert hung_from_top(labels, TIER_CLASSES, _column(labels), allowed) == []
    # Levels and no base at all hang from nothing, with or without a top piece (its own
    # side's or the other side's) to touch: as a fold model labelled skirt_2003_002's front.
    for labels in (np.array([2, 2, 3]), np.array([6, 2, 3])):
        assert hung_from_top(labels, TIER_CLASSES, _column(labels), everything) == ["front"]
    # The waistband (face 0) touches the base (face 1) and the level (face 2): a level
    # touching it along more than HUNG_SHARE of the two together hangs from it.
    labels = np.array([0, 1, 2])
    for to_base, to_level, expected in ((1.0, 3.0, ["front"]), (9.0, 1.0, ["front"]), (19.0, 1.0, []), (1.0, 0.0, [])):
        graph = _graph([(0, 1), (0, 2), (1, 2)], [to_base, to_level, 1.0])
        assert hung_from_top(labels, TIER_CLASSES, graph, everything) == expected


def test_a_side_hung_from_the_top_takes_the_other_sides_tiers(tiered_tube):
    garment, graph, labels, y = tiered_tube("level", "tiers")
    assert hung_from_top(labels, CLASSES, graph, np.arange(len(CLASSES))) == ["front"]
    prob, new, notes = hang_levels(
        tiered_tube.prob(labels), labels, CLASSES, np.arange(len(CLASSES)), garment, graph, _argmax_cut
    )
    front = np.asarray(garment.labels) == 0
    x = garment.vertices[garment.faces].mean(axis=1)[:, 0]
    expected = np.where(y > 40 + 0.5 * x, INDEX["skirt_front"], INDEX["skirt_front_0"])  # across the body too
    assert np.mean(new[front & (y < 55)] == expected[front & (y < 55)]) > 0.97
    assert np.array_equal(new[~front], labels[~front])
    assert np.allclose(prob.sum(axis=1), 1.0)
    assert notes == [
        "the skirt front 0 hung from the top, not from the skirt front: its tiers were copied from the back's"
    ]


def test_sides_both_hung_from_the_top_get_their_tiers_evenly_up_the_skirt(tiered_tube):
    garment, graph, labels, y = tiered_tube("level", "level")
    assert hung_from_top(labels, CLASSES, graph, np.arange(len(CLASSES))) == ["front", "back"]
    # Only the skirt's front and back and their first level allowed (the shipped card's skirt).
    allowed = np.array(
        [
            INDEX[c]
            for c in ("waistband_front", "waistband_back", "skirt_front", "skirt_back", "skirt_front_0", "skirt_back_0")
        ]
    )
    prob, new, notes = hang_levels(tiered_tube.prob(labels), labels, CLASSES, allowed, garment, graph, _argmax_cut)
    skirt = y < 55
    for k, side in enumerate(("front", "back")):
        on = (np.asarray(garment.labels) == k) & skirt
        expected = np.where(y > 27.5, INDEX[f"skirt_{side}"], INDEX[f"skirt_{side}_0"])  # halfway up the 55
        assert np.mean(new[on] == expected[on]) > 0.95
    assert np.isin(new, allowed).all()
    assert np.allclose(prob[:, np.setdiff1d(np.arange(len(CLASSES)), allowed)][skirt], 0.1 / len(CLASSES))
    assert len(notes) == 2 and all("spaced evenly up the skirt" in n for n in notes)
    # A side whose base holds only part of the top hangs too, and is no side to copy from.
    garment, graph, labels, y = tiered_tube("level", "middle")
    assert hung_from_top(labels, CLASSES, graph, np.arange(len(CLASSES))) == ["front", "back"]
    _, _, notes = hang_levels(tiered_tube.prob(labels), labels, CLASSES, allowed, garment, graph, _argmax_cut)
    assert len(notes) == 2 and all("spaced evenly up the skirt" in n for n in notes)


def test_sides_both_hung_from_the_top_get_their_tier_seam_where_the_gathers_stop(tiered_tube):
    # The level gathered below 20: the tier seam goes there, not halfway up.
    garment, graph, labels, y = tiered_tube("level", "level", gathered_below=20.0)
    everything = np.arange(len(CLASSES))
    _, new, notes = hang_levels(tiered_tube.prob(labels), labels, CLASSES, everything, garment, graph, _argmax_cut)
    skirt = y < 55
    for k, side in enumerate(("front", "back")):
        on = (np.asarray(garment.labels) == k) & skirt
        expected = np.where(y > 20, INDEX[f"skirt_{side}"], INDEX[f"skirt_{side}_0"])
        assert np.mean(new[on] == expected[on]) > 0.95
    assert len(notes) == 2 and all("where the gathers stop" in n for n in notes)


def test_the_other_sides_tiers_are_copied_where_they_agree_with_the_gathers(tiered_tube):
    garment, graph, labels, y = tiered_tube("level", "level", gathered_below=20.0)
    back = np.asarray(garment.labels) == 1
    everything = np.arange(len(CLASSES))
    for seam, redone in ((20.0, False), (40.0, True)):
        tiered = np.where(back & (y > seam) & (y < 55), INDEX["skirt_back"], labels)
        _, new, notes = hang_levels(tiered_tube.prob(tiered), tiered, CLASSES, everything, garment, graph, _argmax_cut)
        if redone:  # the back's tier seam 20 off the gathers' (more than GATHER_AGREE of 55): both go there
            assert (
                notes[1]
                == "the skirt back's tier seam was off the gathers: its tier seam was put where the gathers stop"
            )
        else:
            assert len(notes) == 1 and "copied from the back's" in notes[0]
        for k, side in enumerate(("front", "back")):
            on = (np.asarray(garment.labels) == k) & (y < 55)
            expected = np.where(y > 20, INDEX[f"skirt_{side}"], INDEX[f"skirt_{side}_0"])
            assert np.mean(new[on] == expected[on]) > 0.95


def test_a_side_with_two_levels_keeps_them_and_lends_them(tiered_tube):
    # The back's three tiers right (level 1 below the gathers at 20, level 0 up to 40, the
    # base above); the front hangs its levels from the waistband.  The gathers place one
    # tier seam: the back is not redone, and the front copies it.
    garment, graph, labels, y = tiered_tube("level", "level", gathered_below=20.0)
    back = np.asarray(garment.labels) == 1
    skirt = y < 55
    truth = labels.copy()
    for side, on in (("front", ~back), ("back", back)):
        truth[on & skirt & (y <= 20)] = INDEX[f"skirt_{side}_1"]
        truth[on & skirt & (y > 40)] = INDEX[f"skirt_{side}"]
    hung = np.where(~back & skirt & (y <= 20), INDEX["skirt_front_1"], np.where(back, truth, labels))
    everything = np.arange(len(CLASSES))
    _, new, notes = hang_levels(tiered_tube.prob(hung), hung, CLASSES, everything, garment, graph, _argmax_cut)
    assert notes == [
        "the skirt front 0 hung from the top, not from the skirt front: its tiers were copied from the back's"
    ]
    assert np.array_equal(new[back], truth[back])
    assert np.mean(new[skirt] == truth[skirt]) > 0.97


def test_a_level_hangs_from_the_level_above_or_the_base():
    assert level_parent("skirt_back_0") == "skirt_back"
    assert level_parent("skirt_front_2") == "skirt_front_1"
    assert level_parent("skirt_front") is None
    assert level_parent("skirt_panel_3") is None


def test_a_dropped_lone_level_joins_its_base_not_the_next_best_class():
    # A column of front faces over back faces; the front's two lowest faces are a level 0
    # whose back half is missing, and the network's second choice there is the back.
    classes = ["skirt_front", "skirt_back", "skirt_front_0", "skirt_back_0"]
    pairs = [(i, i + 1) for i in range(9)] + [(i, i + 1) for i in range(10, 19)] + [(0, 10), (9, 19)]
    graph = FacePairs(
        pairs=np.array(pairs),
        pair_length=np.ones(len(pairs)),
        pair_dihedral=np.zeros(len(pairs)),
        area=np.full(20, 0.05),
        pair_continuation=None,
    )
    centroids = np.array([[x, 0.0, z] for z in (1.0, -1.0) for x in range(10)], dtype=float)
    labels = np.array([0] * 8 + [2] * 2 + [1] * 10)
    prob = np.full((20, 4), 0.01)
    prob[np.arange(20), labels] = 0.97
    prob[8:10] = [0.01, 0.3, 0.68, 0.01]
    _, out, notes = pair_halves(prob, labels, classes, np.arange(4), centroids, graph, _argmax_cut)
    assert out.tolist() == [0] * 10 + [1] * 10
    assert len(notes) == 1 and "went to the skirt front" in notes[0]


def _tiered_skirt():
    for item in iter_corpus():
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        if {INDEX["skirt_front_0"], INDEX["skirt_back_0"], INDEX["waistband_front"]} <= set(np.unique(truth).tolist()):
            return garment, truth
    pytest.skip("no tiered skirt with a waistband in the corpus")


@needs_corpus
@pytest.mark.parametrize("side", ["front", "back"])
def test_a_tiered_side_hung_from_the_top_takes_the_other_sides_tiers(side):
    """One side's base and level both labelled level 0: that side takes the other side's
    tiers, at the same height above the hem, and comes out as it was (the first tiered
    corpus skirt, skirt_1004_001, has a shorter front than back: mirrored through the
    front/back plane instead, its front came out 74 % right).  Both sides so labelled,
    their tier seam goes where the gathers stop."""
    garment, truth = _tiered_skirt()
    graph = face_pairs(garment)
    everything = np.arange(len(CLASSES))

    def cut(prob, allowed, firm=None):
        return network_cut(prob, graph, allowed, firm=firm)

    assert hung_from_top(truth, CLASSES, graph, everything) == []  # the true labels hang nothing
    hung = truth.copy()
    hung[truth == INDEX[f"skirt_{side}"]] = INDEX[f"skirt_{side}_0"]
    assert np.mean(hung != truth) > 0.05
    _, labels, notes = hang_levels(one_hot(hung), hung, CLASSES, everything, garment, graph, cut)
    assert len(notes) == 1 and "copied from" in notes[0]
    assert np.mean(labels == truth) > 0.985  # 0.989-0.995
    other = "back" if side == "front" else "front"
    hung[truth == INDEX[f"skirt_{other}"]] = INDEX[f"skirt_{other}_0"]
    _, labels, notes = hang_levels(one_hot(hung), hung, CLASSES, everything, garment, graph, cut)
    assert len(notes) == 2 and all("where the gathers stop" in n for n in notes)
    # skirt_1004_001: 0.74 -> 0.974 (0.95 with the tiers spaced evenly)
    assert np.mean(labels == truth) > max(0.965, np.mean(hung == truth) + 0.1)


def test_gores_in_a_front_and_back_skirt_go_to_the_pieces_beside_them():
    classes = ["skirt_front", "skirt_back", "skirt_panel_0", "skirt_panel_1", "waistband_front", "skirt_back_0"]
    # Ten front faces (z = 6) and ten back faces (z = 4), the skirt centred off z = 0; a
    # gore island on the front, and one on the back beside the back's level.
    centroids = np.array([[x, 0.0, z] for z in (6.0, 4.0) for x in range(10)], dtype=float)
    labels = np.array([0] * 6 + [2] * 3 + [0] + [1] * 5 + [5] * 2 + [3] * 2 + [5])
    graph = _column(labels)
    prob = np.full((20, len(classes)), 0.01)
    prob[np.arange(20), labels] = 0.9
    assert mixes_families(labels, classes)
    # A back face just past the mid-plane (its side seam bulging forward), much of it gore
    # by the network: its gore probability stays with its own piece.
    centroids[10, 2] = 5.2
    prob[10] = [0.04, 0.4, 0.45, 0.03, 0.04, 0.04]
    out, new, notes = one_family(prob, labels, classes, np.arange(len(classes)), centroids, graph, _argmax_cut)
    assert new.tolist() == [0] * 10 + [1] * 5 + [5] * 5
    assert np.allclose(out[:, [2, 3]], 0.0) and np.allclose(out.sum(axis=1), 1.0)
    assert len(notes) == 1 and "25 % of a skirt cut as a front and a back to gores" in notes[0]
    # A gored skirt with a few front and back faces, or a skirt without gores: as they were.
    gored = np.array([2] * 9 + [0] + [3] * 9 + [1])
    for same_labels in (gored, np.array([0] * 10 + [1] * 10)):
        _, same, none = one_family(prob, same_labels, classes, np.arange(6), centroids, graph, _argmax_cut)
        assert same is same_labels and none == []
    assert not mixes_families(np.array([0, 1, 4]), classes)


@needs_corpus
def test_gore_islands_on_a_front_and_back_skirt_are_taken_off():
    """A front and back skirt with a gore over part of its front hem and another on its
    back (as a fold model labelled skirt_2002_001) comes out as it was."""
    for item in iter_corpus(category="skirt"):
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        present = set(np.unique(truth).tolist())
        if {INDEX["skirt_front"], INDEX["skirt_back"]} <= present and not any(
            CLASSES[i].startswith(("skirt_panel", "skirt_front_")) for i in present
        ):
            break
    else:
        pytest.skip("no front and back skirt in the corpus")
    graph = face_pairs(garment)
    centroids = normalised_vertices(garment)[0][garment.faces].mean(axis=1)
    low = centroids[:, 1] < np.percentile(centroids[:, 1], 30)
    islands = truth.copy()
    islands[low & (truth == INDEX["skirt_front"]) & (centroids[:, 0] > 0)] = INDEX["skirt_panel_0"]
    islands[low & (truth == INDEX["skirt_back"]) & (centroids[:, 0] < 0)] = INDEX["skirt_panel_4"]
    assert np.mean(islands != truth) > 0.05

    def cut(prob, allowed, firm=None):
        return network_cut(prob, graph, allowed, firm=firm)

    _, labels, notes = one_family(one_hot(islands), islands, CLASSES, np.arange(len(CLASSES)), centroids, graph, cut)
    assert len(notes) == 1
    assert np.mean(labels == truth) > 0.995


def test_segmentation_runs_the_skirt_steps_in_order(small_sample, monkeypatch):
    """segment() hands its labels to the families' step, the levels', the halves', the
    families' again (these only where their checks find something), the waist's and
    then the godets', and keeps what they return."""
    from garment_studio.mesh.garment import Garment
    from garment_studio.segment import godets, halves, skirts, waist
    from garment_studio.segment.infer import segment

    calls = []

    def spy(name):
        def step(prob, labels, *args, **kwargs):
            calls.append(name)
            # Each step relabels one more face with class 0: the result keeps them all.
            labels = labels.copy()
            labels[len(calls) - 1] = 0
            return prob, labels, [f"{name} ran"]

        return step

    monkeypatch.setattr(skirts, "hang_levels", spy("levels"))
    monkeypatch.setattr(halves, "lone_halves", lambda *args: [(0, 1)])
    monkeypatch.setattr(halves, "pair_halves", spy("halves"))
    monkeypatch.setattr(skirts, "mixes_families", lambda *args: True)
    monkeypatch.setattr(skirts, "one_family", spy("families"))
    monkeypatch.setattr(godets, "find_godets", spy("godets"))
    monkeypatch.setattr(waist, "close_waistband", spy("waist"))
    geometry = Garment(vertices=small_sample.vertices, faces=small_sample.faces, units=small_sample.units)
    result = segment(geometry)
    assert calls == ["families", "levels", "halves", "families", "waist", "godets"]
    assert [n for n in result.notes if n.endswith(" ran")] == [f"{c} ran" for c in calls]
    zero = [result.names[k] for k in result.labels[:6]]
    assert zero == [CLASSES[0]] * 6
    # Without refinement none of them runs.
    calls.clear()
    segment(geometry, refine=False)
    assert calls == []

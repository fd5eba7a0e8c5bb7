"""A dress's waistband between the ring seams at its waist (segment.waist)."""

from __future__ import annotations

import numpy as np
import pytest
from one_hot import one_hot

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.features import face_pairs
from garment_studio.segment.infer import network_cut
from garment_studio.segment.train import class_labels
from garment_studio.segment.waist import close_waistband, waist_rings

pytestmark = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
CLASSES = canonical_labels()
INDEX = {c: i for i, c in enumerate(CLASSES)}
EVERYTHING = np.arange(len(CLASSES))


@pytest.fixture(scope="module")
def ringed_dress():
    """The first corpus dress whose waistband's two ring seams show: (garment, face pairs, truth)."""
    for item in iter_corpus(category="dress"):
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        graph = face_pairs(garment)
        if waist_rings(truth, CLASSES, garment, graph) is not None:
            return garment, graph, truth
    pytest.skip("no dress in the corpus shows its waistband's ring seams")


def test_true_labels_keep_their_waist(ringed_dress):
    garment, graph, truth = ringed_dress
    lower, upper, dist, body = waist_rings(truth, CLASSES, garment, graph)
    waistband = np.isin(truth, [INDEX["waistband_front"], INDEX["waistband_back"]])
    assert np.all(lower[waistband] < upper[waistband])
    assert np.mean((lower < dist) & (dist < upper) == waistband) > 0.99
    _, labels, notes = close_waistband(one_hot(truth), truth, CLASSES, EVERYTHING, garment, graph, None)
    assert notes == [] and labels is truth
    # Without a waistband in the labels there is no waist to look for.
    no_band = np.where(waistband, INDEX["torso_front_left"], truth)
    assert waist_rings(no_band, CLASSES, garment, graph) is None


def test_a_bodice_through_a_gap_in_the_waistband_goes_back_above_it(ringed_dress):
    """The right front bodice through a gap in the front waistband and over the skirt
    below it, as the shipped model labelled dress_1001_001."""
    garment, graph, truth = ringed_dress
    lower, upper, dist, _ = waist_rings(truth, CLASSES, garment, graph)
    x = garment.vertices[garment.faces].mean(axis=1)[:, 0]
    front = INDEX["waistband_front"]
    gap = (truth == front) & (x < np.percentile(x[truth == front], 25))
    skirt = np.isin(truth, [INDEX["skirt_front"], INDEX["skirt_back"]]) & (dist > lower - 0.1) & (dist < lower - 0.01)
    wrong = np.where(gap | (skirt & (x < np.percentile(x[skirt], 40))), INDEX["torso_front_right"], truth)
    assert np.mean(wrong != truth) > 0.01

    def cut(prob, allowed):
        return network_cut(prob, graph, allowed)

    _, labels, notes = close_waistband(one_hot(wrong), wrong, CLASSES, EVERYTHING, garment, graph, cut)
    # (worded as the app's plain-words test has it)
    assert len(notes) == 1 and notes[0].endswith(
        "of the garment lay on the wrong side of the waistband's ring seams: it went to its side"
    )
    # As the cut leaves the true labels (which it moves on 1.6 % of the faces elsewhere).
    assert np.mean(labels == cut(one_hot(truth), EVERYTHING)) > 0.995


def test_a_missing_waistband_half_comes_back_on_its_own_side(ringed_dress):
    """The front waistband labelled as the bodice: the faces between the rings there are
    the front half, not the back half the labels have (the nearest waistband faces)."""
    garment, graph, truth = ringed_dress
    x = garment.vertices[garment.faces].mean(axis=1)[:, 0]
    front = truth == INDEX["waistband_front"]
    bodice = np.where(x < 0, INDEX["torso_front_right"], INDEX["torso_front_left"])
    wrong = np.where(front, bodice, truth)

    def cut(prob, allowed):
        return network_cut(prob, graph, allowed)

    _, labels, _ = close_waistband(one_hot(wrong), wrong, CLASSES, EVERYTHING, garment, graph, cut)
    assert np.mean(labels[front] == INDEX["waistband_front"]) > 0.9  # 461 of 499
    assert not np.any(labels[front] == INDEX["waistband_back"])


@pytest.fixture(scope="module")
def gathered_trousers():
    """The first corpus skirt or trousers whose gathered waistband's seam shows as a
    roughness step: (garment, face pairs, truth, distance of the step)."""
    from garment_studio.segment.waist import waistband_step

    for item in iter_corpus():
        if item.category not in ("pants", "skirt"):
            continue
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        graph = face_pairs(garment)
        found = waistband_step(truth, CLASSES, garment, graph)
        if found is not None:
            return garment, graph, truth, found
    # Three corpus trousers do (pants_2003_001, pants_2004_001, pants_4001_001).
    pytest.fail("no skirt or trousers in the corpus shows a gathered waistband")


def _waistband_seam(labels, graph, dist):
    band = np.isin(labels, [INDEX["waistband_front"], INDEX["waistband_back"]])
    a, b = graph.pairs[:, 0], graph.pairs[:, 1]
    meet = band[a] != band[b]
    return float(np.median(0.5 * (dist[a[meet]] + dist[b[meet]])))


def test_a_gathered_waistbands_step_is_its_seam(gathered_trousers):
    from garment_studio.segment.waist import gathered_waistband

    garment, graph, truth, (seam, dist) = gathered_trousers
    assert abs(seam - _waistband_seam(truth, graph, dist)) < 0.006
    _, labels, notes = gathered_waistband(one_hot(truth), truth, CLASSES, EVERYTHING, garment, graph, None)
    assert notes == [] and labels is truth


@pytest.mark.parametrize("scale", [2.0, 0.5])
def test_a_waistband_too_deep_or_too_shallow_goes_to_its_gathers(gathered_trousers, scale):
    """The waistband labelled twice or half as deep as it is (the network saw no seam
    there): the step puts it back."""
    from garment_studio.segment.waist import gathered_waistband

    garment, graph, truth, (seam, dist) = gathered_trousers
    band = np.isin(truth, [INDEX["waistband_front"], INDEX["waistband_back"]])
    side = np.array(["_back" in CLASSES[c] for c in truth])
    half = np.where(side, INDEX["waistband_back"], INDEX["waistband_front"])
    if scale > 1:
        wrong = np.where(~band & (dist < scale * seam), half, truth)
    else:
        from scipy.spatial import cKDTree

        # The waistband's lower half labelled as the pieces below it.
        centroids = garment.vertices[garment.faces].mean(axis=1)
        lower = np.flatnonzero(band & (dist > scale * seam))
        below = np.flatnonzero(~band)
        wrong = truth.copy()
        wrong[lower] = truth[below[cKDTree(centroids[below]).query(centroids[lower])[1]]]
    assert np.mean(wrong != truth) > 0.01

    def cut(prob, allowed):
        return network_cut(prob, graph, allowed)

    _, labels, notes = gathered_waistband(one_hot(wrong), wrong, CLASSES, EVERYTHING, garment, graph, cut)
    assert len(notes) == 1 and "where its gathers stop" in notes[0]
    moved = wrong != truth
    # pants_2003_001: 86.3 -> 99.9 % (twice as deep), 93.4 -> 99.98 % (half as deep).
    assert np.mean(labels == truth) > 0.995
    assert np.mean(labels[moved] == truth[moved]) > 0.98


def test_a_smooth_waistband_shows_no_step():
    from garment_studio.segment.waist import waistband_step

    for item in iter_corpus(category="pants"):
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        graph = face_pairs(garment)
        if waistband_step(truth, CLASSES, garment, graph) is None:
            break
    else:
        # Five corpus trousers' waistbands show no step (pants_1002_001, ...).
        pytest.fail("every corpus trousers' waistband shows a gathered step")
    from garment_studio.segment.bands import boundary_edges, hem_distance
    from garment_studio.segment.features import normalised_vertices

    band = np.isin(truth, [INDEX["waistband_front"], INDEX["waistband_back"]])
    V = normalised_vertices(garment)[0]
    everything = np.ones(len(band), dtype=bool)
    dist = hem_distance(
        boundary_edges(V, garment.faces), V[garment.faces].mean(axis=1), graph.pairs, band, reach=everything
    )
    assert band.any() and dist is not None  # a waistband at the opening, only smooth
    seam = _waistband_seam(truth, graph, dist)
    # Labelled twice as deep, it still shows none: nothing to move.
    deep = np.where(~band & (dist < 2 * seam), INDEX["waistband_front"], truth)
    assert waistband_step(deep, CLASSES, garment, graph) is None


def _deep(truth, dist, seam, where):
    """``truth`` with the ``where`` faces less than twice the waistband's depth from the
    opening labelled as the waistband's half on their side."""
    band = np.isin(truth, [INDEX["waistband_front"], INDEX["waistband_back"]])
    half = np.where([("_back" in CLASSES[c]) for c in truth], INDEX["waistband_back"], INDEX["waistband_front"])
    return np.where(where & ~band & (dist < 2 * seam), half, truth)


def test_a_data_term_still_past_the_step_is_set_too(gathered_trousers):
    """The back's labels right (a step before put them there) but its data term still
    calling the pants below the seam waistband, the front's labels too deep: the cut runs
    on the whole data term again, so the back's is set as well as the front's."""
    from garment_studio.segment.waist import gathered_waistband

    garment, graph, truth, (seam, dist) = gathered_trousers
    front = np.array([("_front" in CLASSES[c]) for c in truth])
    data = _deep(truth, dist, seam, np.ones(len(truth), dtype=bool))
    labels_in = _deep(truth, dist, seam, front)
    back_wrong = (data != truth) & ~front
    assert back_wrong.mean() > 0.01

    def cut(prob, allowed):
        return network_cut(prob, graph, allowed)

    _, labels, notes = gathered_waistband(one_hot(data), labels_in, CLASSES, EVERYTHING, garment, graph, cut)
    assert len(notes) == 1
    assert np.mean(labels[back_wrong] == truth[back_wrong]) > 0.98

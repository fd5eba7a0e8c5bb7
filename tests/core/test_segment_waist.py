"""A dress's waistband between the ring seams at its waist (segment.waist)."""

from __future__ import annotations

import numpy as np
import pytest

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


def _one_hot(labels: np.ndarray) -> np.ndarray:
    prob = np.full((len(labels), len(CLASSES)), 1e-3)
    prob[np.arange(len(labels)), labels] = 1.0
    return prob / prob.sum(axis=1, keepdims=True)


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
    _, labels, notes = close_waistband(_one_hot(truth), truth, CLASSES, EVERYTHING, garment, graph, None)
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

    _, labels, notes = close_waistband(_one_hot(wrong), wrong, CLASSES, EVERYTHING, garment, graph, cut)
    # (worded as the app's plain-words test has it)
    assert len(notes) == 1 and notes[0].endswith(
        "of the garment lay on the wrong side of the waistband's ring seams: it went to its side"
    )
    # As the cut leaves the true labels (which it moves on 1.6 % of the faces elsewhere).
    assert np.mean(labels == cut(_one_hot(truth), EVERYTHING)) > 0.995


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

    _, labels, _ = close_waistband(_one_hot(wrong), wrong, CLASSES, EVERYTHING, garment, graph, cut)
    assert np.mean(labels[front] == INDEX["waistband_front"]) > 0.9  # 461 of 499
    assert not np.any(labels[front] == INDEX["waistband_back"])

"""Panels that no template sews together do not share a boundary (segment.unsewn)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.features import face_pairs
from garment_studio.segment.train import class_labels
from garment_studio.segment.unsewn import UNSEWN_COST, boundary_costs, settle_unsewn

CLASSES = canonical_labels()
INDEX = {c: i for i, c in enumerate(CLASSES)}


def _cost(a: str, b: str) -> float:
    return float(boundary_costs(tuple(CLASSES))[INDEX[a], INDEX[b]])


def test_boundary_costs_are_a_metric_from_the_templates_seams():
    costs = boundary_costs(tuple(CLASSES))
    assert np.all(np.diag(costs) == 0) and np.array_equal(costs, costs.T)
    assert set(np.unique(costs[~np.eye(len(CLASSES), dtype=bool)])) == {1.0, UNSEWN_COST}
    # The triangle inequality, which alpha-expansion's moves need: d(a, c) <= d(a, b) + d(b, c).
    assert np.all(costs[:, None, :] <= costs[:, :, None] + costs[None, :, :] + 1e-12)
    # Sewn in a template: a sleeve's front to the bodice's front, the side seams.
    assert _cost("torso_back_right", "sleeve_right_back") == 1.0
    assert _cost("pants_front_left", "pants_back_left") == 1.0
    # Sewn in none: the sleeve's front to the back bodice, a trouser crotch's diagonal.
    assert _cost("torso_back_right", "sleeve_right_front") == UNSEWN_COST
    assert _cost("pants_front_left", "pants_back_right") == UNSEWN_COST
    assert _cost("waistband_back", "skirt_front") == UNSEWN_COST
    # Numbered panels are one family (a design may have more gores than a template),
    # a flare may meet either half of its leg, and a class no template has is free.
    assert _cost("skirt_panel_3", "skirt_panel_11") == 1.0
    assert _cost("pants_back_left", "pants_cuff_skirt_left_front") == 1.0
    assert _cost("pants_back_left", "pants_cuff_skirt_right_front") == UNSEWN_COST
    assert _cost("other", "torso_front_left") == 1.0


@pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
def test_true_labels_have_no_unsewn_boundaries():
    """The corpus's own labels meet only where some template sews them (so the step
    leaves them as they are)."""
    costs = boundary_costs(tuple(CLASSES))
    for item in iter_corpus():
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        graph = face_pairs(garment)
        a, b = graph.pairs[:, 0], graph.pairs[:, 1]
        unsewn = costs[truth[a], truth[b]] > 1.0
        assert not unsewn.any(), (item.name, {(CLASSES[truth[i]], CLASSES[truth[j]]) for i, j in graph.pairs[unsewn]})
        labels, notes = settle_unsewn(None, truth, CLASSES, np.arange(len(CLASSES)), graph)
        assert labels is truth and notes == []


def test_the_demo_shirts_sleeve_no_longer_runs_along_the_back_bodice(demo_garment):
    """The shipped model runs the demo shirt's right front sleeve along the back bodice
    at the armpit for 3 % of the garment's diagonal; cut again with the unsewn cost, the
    sleeve's back takes that strip."""
    from garment_studio.mesh.garment import Garment
    from garment_studio.segment.infer import segment

    geometry = Garment(vertices=demo_garment.vertices, faces=demo_garment.faces, units=demo_garment.units)
    result = segment(geometry)
    labels = np.array([INDEX[n] for n in result.names])[result.labels]
    graph = face_pairs(geometry)
    a, b = labels[graph.pairs[:, 0]], labels[graph.pairs[:, 1]]
    for front, back in itertools.product(
        ("sleeve_right_front", "sleeve_left_front"), ("torso_back_right", "torso_back_left")
    ):
        meet = ((a == INDEX[front]) & (b == INDEX[back])) | ((a == INDEX[back]) & (b == INDEX[front]))
        assert not meet.any(), (front, back)
    assert not any("no template sews" in n for n in result.notes)


def test_a_panel_that_would_lose_much_keeps_its_labels_and_the_meeting_is_noted(demo_garment, monkeypatch):
    """Where the cut would take more than MAX_LOSS of a panel (here: any area at all),
    the labels stay and the note names the panels that still meet."""
    from garment_studio.mesh.garment import Garment
    from garment_studio.segment import unsewn
    from garment_studio.segment.infer import segment

    monkeypatch.setattr(unsewn, "MAX_LOSS", 0.0)
    geometry = Garment(vertices=demo_garment.vertices, faces=demo_garment.faces, units=demo_garment.units)
    notes = [n for n in segment(geometry).notes if "no template sews" in n]
    assert notes == ["panels that no template sews together meet: the torso back right and the sleeve right front"]

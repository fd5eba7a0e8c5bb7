"""Godets in a skirt's front and back pieces, found on the mesh's seam lines (segment.godets)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.features import face_pairs, normalised_vertices
from garment_studio.segment.godets import find_godets, godet_regions
from garment_studio.segment.graphcut import refine
from garment_studio.segment.infer import NETWORK_ZONE_RINGS, NETWORK_ZONE_WEIGHT
from garment_studio.segment.train import class_labels

pytestmark = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
CLASSES = canonical_labels()
INSERT = re.compile(r"skirt_insert_(front|back)_\d+$")


def _one_hot(labels: np.ndarray) -> np.ndarray:
    prob = np.full((len(labels), len(CLASSES)), 1e-3)
    prob[np.arange(len(labels)), labels] = 1.0
    return prob / prob.sum(axis=1, keepdims=True)


def _skirts():
    """(garment, true classes) of every corpus garment with a skirt front and back."""
    out = []
    for cg in iter_corpus():
        if {"skirt_front", "skirt_back"} <= {
            CLASSES[k] for k in np.unique(class_labels(cg.load(labels=True), CLASSES))
        }:
            g = cg.load()
            out.append((cg.name, g, class_labels(g, CLASSES)))
    return out


def _merged(truth: np.ndarray) -> np.ndarray:
    """``truth`` with every godet labelled as the piece it is sewn into (the network's mistake)."""
    out = truth.copy()
    for k in np.unique(truth):
        if m := INSERT.match(CLASSES[k]):
            out[truth == k] = CLASSES.index(f"skirt_{m.group(1)}")
    return out


def _has_godets(truth: np.ndarray) -> bool:
    return any(INSERT.match(CLASSES[k]) for k in np.unique(truth))


@pytest.fixture(scope="module")
def skirts():
    found = _skirts()
    if not found:
        pytest.skip("no skirt with a front and back in the corpus")
    return found


def test_godets_labelled_as_their_piece_come_back_from_the_seam_lines(skirts):
    """The network's mistake on the godet dress: every godet labelled as the piece around
    it.  The godets come back, numbered from the wearer's right as GarmentCode does."""
    with_godets = [(n, g, t) for n, g, t in skirts if _has_godets(t)]
    if not with_godets:
        pytest.skip("no godet skirt in the corpus")
    for _name, garment, truth in with_godets:
        merged = _merged(truth)
        graph = face_pairs(garment)
        allowed = np.unique(merged)

        def cut(prob, allowed, graph=graph):
            return refine(prob, graph, allowed=allowed, rings=NETWORK_ZONE_RINGS, zone_weight=NETWORK_ZONE_WEIGHT)

        _prob, labels, notes = find_godets(_one_hot(merged), merged, CLASSES, allowed, garment, graph, cut)
        # The words tests/gui/test_segmentation_notes.py puts in plain words.
        count = {
            side: sum(bool(re.match(f"skirt_insert_{side}_", CLASSES[k])) for k in np.unique(truth))
            for side in ("front", "back")
        }
        assert notes == [
            f"the skirt {side} had {'a godet' if n == 1 else f'{n} godets'} at its hem, bounded by seam lines, "
            "which the network did not label (check them in the 3D view)"
            for side, n in count.items()
            if n
        ]
        for k in np.unique(truth):
            if INSERT.match(CLASSES[k]):
                iou = np.sum((labels == k) & (truth == k)) / np.sum((labels == k) | (truth == k))
                assert iou > 0.85, (CLASSES[k], iou)
        skirt = np.isin(truth, [k for k in np.unique(truth) if CLASSES[k].startswith("skirt_")])
        assert np.mean(labels[skirt] == truth[skirt]) > 0.95
        assert np.mean(merged[skirt] == truth[skirt]) < 0.7


def test_no_godets_where_the_pieces_are_right(skirts):
    """True labels, godet dress included: no skirt piece's hem is cut off on seam lines."""
    for name, garment, truth in skirts:
        V = normalised_vertices(garment)[0]
        assert godet_regions(truth, CLASSES, V, garment.faces, face_pairs(garment)) == {}, name


def test_no_godets_without_seam_lines(skirts):
    """Without seam lines (a scan, a remeshed garment) nothing is cut off."""
    from dataclasses import replace

    found = [(g, t) for _n, g, t in skirts if _has_godets(t)]
    if not found:
        pytest.skip("no godet skirt in the corpus")
    garment, truth = found[0]
    merged = _merged(truth)
    graph = face_pairs(garment)
    V = normalised_vertices(garment)[0]
    assert godet_regions(merged, CLASSES, V, garment.faces, graph)
    no_lines = replace(graph, pair_continuation=np.full(len(graph.pairs), np.pi))
    assert godet_regions(merged, CLASSES, V, garment.faces, no_lines) == {}

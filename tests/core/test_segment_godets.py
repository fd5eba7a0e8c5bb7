"""Godets in a skirt's front and back pieces, found on the mesh's seam lines (segment.godets)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from one_hot import one_hot

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.features import face_pairs, normalised_vertices
from garment_studio.segment.godets import find_godets, godet_regions
from garment_studio.segment.infer import network_cut
from garment_studio.segment.train import class_labels

pytestmark = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
CLASSES = canonical_labels()
INSERT = re.compile(r"skirt_insert_(front|back)_\d+$")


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


def _has_godets(truth: np.ndarray) -> bool:
    return any(INSERT.match(CLASSES[k]) for k in np.unique(truth))


def _merged_into(truth: np.ndarray, pattern: str, into) -> np.ndarray:
    """``truth`` with the classes matching ``pattern`` relabelled ``into(match)``."""
    out = truth.copy()
    for k in np.unique(truth):
        if m := re.match(pattern, CLASSES[k]):
            out[truth == k] = CLASSES.index(into(m))
    return out


def _merged(truth: np.ndarray) -> np.ndarray:
    """``truth`` with every godet labelled as the piece it is sewn into (the network's mistake)."""
    return _merged_into(truth, INSERT.pattern, lambda m: f"skirt_{m.group(1)}")


@pytest.fixture(scope="module")
def skirts():
    found = _skirts()
    if not found:
        pytest.skip("no skirt with a front and back in the corpus")
    return found


@pytest.fixture(scope="module")
def godet_skirt(skirts):
    found = [(g, t) for _n, g, t in skirts if _has_godets(t)]
    if not found:
        pytest.skip("no godet skirt in the corpus")
    return found[0]


def _cut(graph):
    return lambda prob, allowed: network_cut(prob, graph, allowed)


def _iou(labels, truth, k):
    return np.sum((labels == k) & (truth == k)) / np.sum((labels == k) | (truth == k))


def test_godets_labelled_as_their_piece_come_back_from_the_seam_lines(godet_skirt):
    """The network's mistake on the godet dress: every godet labelled as the piece around
    it.  The godets come back, numbered from the wearer's right as GarmentCode does."""
    garment, truth = godet_skirt
    merged = _merged(truth)
    graph = face_pairs(garment)
    _prob, labels, notes = find_godets(one_hot(merged), merged, CLASSES, np.unique(merged), garment, graph, _cut(graph))
    # The words tests/gui/test_segmentation_notes.py puts in plain words.
    count = {
        side: sum(bool(re.match(f"skirt_insert_{side}_", CLASSES[k])) for k in np.unique(truth))
        for side in ("front", "back")
    }
    assert notes == [
        f"the skirt {side} had {'a godet' if n == 1 else f'{n} godets'} at its hem, bounded by seam lines, "
        f"which the network did not label (check {'it' if n == 1 else 'them'} in the 3D view)"
        for side, n in count.items()
        if n
    ]
    for k in np.unique(truth):
        if INSERT.match(CLASSES[k]):
            assert _iou(labels, truth, k) > 0.85, CLASSES[k]
    skirt = np.isin(truth, [k for k in np.unique(truth) if CLASSES[k].startswith("skirt_")])
    assert np.mean(labels[skirt] == truth[skirt]) > 0.95
    assert np.mean(merged[skirt] == truth[skirt]) < 0.7


def test_a_godet_the_labels_have_keeps_its_number(godet_skirt):
    """One godet labelled, its neighbour merged into the piece: the found one is numbered
    after the labelled one, not over it."""
    garment, truth = godet_skirt
    ks = sorted(k for k in np.unique(truth) if re.match("skirt_insert_front_", CLASSES[k]))
    if len(ks) < 2:
        pytest.skip("the godet skirt has fewer than two front godets")
    labels = truth.copy()
    labels[truth == ks[-1]] = CLASSES.index("skirt_front")
    graph = face_pairs(garment)
    _prob, out, _notes = find_godets(one_hot(labels), labels, CLASSES, np.unique(labels), garment, graph, _cut(graph))
    assert _iou(out, truth, ks[-1]) > 0.85 and _iou(out, truth, ks[0]) > 0.85


def test_a_template_without_godets_gets_none(godet_skirt):
    """Where the user's template sets the panels, only the godet classes it allows are used."""
    garment, truth = godet_skirt
    merged = _merged(truth)
    graph = face_pairs(garment)
    args = (one_hot(merged), merged, CLASSES, np.unique(merged), garment, graph, _cut(graph))
    prob, labels, notes = find_godets(*args, extend=False)
    assert np.array_equal(labels, merged) and not any("had" in n for n in notes)
    assert any("more than the 0 the panel names allow" in n for n in notes)


def test_a_skirt_without_a_waistband_is_cut_from_its_hem(godet_skirt):
    """The godet skirt's skirt alone (its waist an open edge, as fully skirt as its hem):
    the godets are found from the hem, not the waist."""
    from garment_studio.mesh.garment import Garment

    garment, truth = godet_skirt
    keep = np.flatnonzero(np.char.startswith(np.array(CLASSES)[truth], "skirt_"))
    used, faces = np.unique(garment.faces[keep], return_inverse=True)
    skirt = Garment(vertices=garment.vertices[used], faces=faces.reshape(-1, 3), units=garment.units)
    sub_truth = truth[keep]
    merged = _merged(sub_truth)
    V = normalised_vertices(skirt)[0]
    found = godet_regions(merged, CLASSES, V, skirt.faces, face_pairs(skirt))
    godets = [p for parts in found.values() for p in parts]
    assert len(godets) == sum(bool(INSERT.match(CLASSES[k])) for k in np.unique(sub_truth))
    for part in godets:
        assert np.mean(np.char.startswith(np.array(CLASSES)[sub_truth[part]], "skirt_insert_")) > 0.9


def test_no_godets_where_the_pieces_are_right_or_are_other_pieces_merged(skirts):
    """True labels, godet dress included, and true labels with a skirt's levels or its
    waistband merged into the pieces they are sewn to: nothing is cut off on seam lines."""
    for name, garment, truth in skirts:
        V = normalised_vertices(garment)[0]
        graph = face_pairs(garment)
        levels = _merged_into(truth, r"skirt_(front|back)_\d+$", lambda m: f"skirt_{m.group(1)}")
        band = _merged_into(truth, r"waistband_(front|back)$", lambda m: f"skirt_{m.group(1)}")
        for labels in (truth, levels, band):
            assert godet_regions(labels, CLASSES, V, garment.faces, graph) == {}, name


def test_no_godets_without_seam_lines(godet_skirt):
    """Without seam lines (a scan, a remeshed garment) nothing is cut off."""
    from dataclasses import replace

    garment, truth = godet_skirt
    merged = _merged(truth)
    graph = face_pairs(garment)
    V = normalised_vertices(garment)[0]
    assert godet_regions(merged, CLASSES, V, garment.faces, graph)
    no_lines = replace(graph, pair_continuation=np.full(len(graph.pairs), np.pi))
    assert godet_regions(merged, CLASSES, V, garment.faces, no_lines) == {}


def test_seam_lines_alone_keep_true_pieces_and_merged_levels(skirts, monkeypatch):
    """Each check holds on its own: with the crosswise check off, the seam-line share
    still finds nothing on true labels or on levels merged into their base."""
    from garment_studio.segment import godets

    monkeypatch.setattr(godets, "ACROSS_LIMIT", 1.0)
    for name, garment, truth in skirts:
        V = normalised_vertices(garment)[0]
        graph = face_pairs(garment)
        levels = _merged_into(truth, r"skirt_(front|back)_\d+$", lambda m: f"skirt_{m.group(1)}")
        for labels in (truth, levels):
            assert godets.godet_regions(labels, CLASSES, V, garment.faces, graph) == {}, name

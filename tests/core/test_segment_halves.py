"""A band's lone front or back half is dropped or completed (segment.halves)."""

from __future__ import annotations

import numpy as np
import pytest
from one_hot import one_hot

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.pattern.labels import canonical_labels
from garment_studio.segment.bands import boundary_edges, hem_faces
from garment_studio.segment.features import FacePairs, face_pairs, normalised_vertices
from garment_studio.segment.gores import region_distances
from garment_studio.segment.halves import lone_halves, mirror_faces, pair_halves
from garment_studio.segment.infer import network_cut
from garment_studio.segment.train import class_labels

CLASSES = canonical_labels()
INDEX = {c: i for i, c in enumerate(CLASSES)}
needs_corpus = pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")


def test_lone_halves_are_band_halves_without_their_partner():
    classes = [
        "torso_front_left",
        "waistband_back",
        "waistband_front",
        "sleeve_cuff_left_back",
        "sleeve_cuff_left_front",
    ]
    everything = np.arange(len(classes))
    labels = np.array([0, 0, 1, 1, 1, 3])
    assert lone_halves(labels, classes, everything) == [(1, 2), (3, 4)]  # the largest first
    assert lone_halves(np.array([0, 1, 2, 3, 4]), classes, everything) == []
    # A main panel alone is not a band's half; a partner the labels may not use is not missing.
    assert lone_halves(np.array([0, 0]), classes, everything) == []
    assert lone_halves(labels, classes, [0, 1, 3]) == []


def test_mirror_faces_reflect_through_the_limbs_own_mid_plane():
    # Two limbs side by side: at x = 0 the half (z = 0.5) and the face across (z = 0.1);
    # at x = 1 faces from z = -1.3 to 0.5.  Through the whole garment's mid-plane
    # (z = -0.4) the half would land on the other limb's z = -1.3.
    centroids = np.array([[0.0, 1.0, 0.5], [0.0, 1.0, 0.1], [1.0, 1.0, -1.3], [1.0, 1.0, 0.5]])
    half = np.array([True, False, False, False])
    assert np.flatnonzero(mirror_faces(centroids, half)).tolist() == [1]
    # Nothing across from a face: no image (not the face itself).
    assert not mirror_faces(centroids[:1], half[:1]).any()


STRIP_CLASSES = ["sleeve_left_front", "sleeve_left_back", "sleeve_cuff_left_front", "sleeve_cuff_left_back"]


def _strip(on_line_pairs):
    """A sleeve as two strips of ten faces, front (z = 1) over back (z = -1), joined at
    both ends; the front's last two faces are a cuff without its back half.  The face
    pairs listed in ``on_line_pairs`` are seam lines."""
    pairs = [(i, i + 1) for i in range(9)] + [(i, i + 1) for i in range(10, 19)] + [(0, 10), (9, 19)]
    line = np.array([p in (on_line_pairs or ()) for p in pairs])
    graph = FacePairs(
        pairs=np.array(pairs),
        pair_length=np.ones(len(pairs)),
        pair_dihedral=np.zeros(len(pairs)),
        area=np.full(20, 0.05),
        pair_continuation=None if on_line_pairs is None else np.where(line, 0.0, np.pi),
    )
    centroids = np.array([[x, 0.0, z] for z in (1.0, -1.0) for x in range(10)], dtype=float)
    labels = np.array([0] * 8 + [2] * 2 + [1] * 10)
    prob = np.full((20, 4), 0.01)
    prob[np.arange(20), labels] = 0.97
    return prob, labels, centroids, graph


def _argmax_cut(prob, allowed):
    allowed = np.asarray(allowed)
    return allowed[np.argmax(prob[:, allowed], axis=1)]


@pytest.mark.parametrize(
    "on_line, expected, note",
    [
        # The seams where the back cuff would meet the sleeve and the front cuff show: added.
        ({(7, 8), (17, 18)}, [0] * 8 + [2] * 2 + [1] * 8 + [3] * 2, "added"),
        # The front cuff's own seam with the sleeve shows, the back's does not: kept, flagged.
        ({(7, 8)}, [0] * 8 + [2] * 2 + [1] * 10, "check it"),
        # Only the sleeve's own front/back seam shows where the cuff lies across it, seam
        # lines elsewhere, or none on the mesh: dropped.
        ({(9, 19)}, [0] * 10 + [1] * 10, "no seam shows either"),
        ({(0, 10)}, [0] * 10 + [1] * 10, "no seam shows either"),
        (None, [0] * 10 + [1] * 10, "no seams to tell"),
    ],
)
def test_a_lone_half_is_added_kept_or_dropped_by_the_seam_lines(on_line, expected, note):
    prob, labels, centroids, graph = _strip(on_line)
    out_prob, out, notes = pair_halves(prob, labels, STRIP_CLASSES, np.arange(4), centroids, graph, _argmax_cut)
    assert out.tolist() == expected
    assert len(notes) == 1 and note in notes[0]
    assert np.isfinite(out_prob).all() and np.allclose(out_prob.sum(axis=1), 1.0)


def test_a_dropped_half_that_held_all_of_a_face_leaves_it_to_the_others():
    prob, labels, centroids, graph = _strip(None)
    prob = prob.astype(np.float32)
    prob[8:10] = [0.0, 0.0, 1.0, 0.0]
    out_prob, out, _ = pair_halves(prob, labels, STRIP_CLASSES, np.arange(4), centroids, graph, _argmax_cut)
    # Float32 in, no NaN out: the faces share themselves over the classes still allowed.
    assert np.allclose(out_prob[8:10], [1 / 3, 1 / 3, 0.0, 1 / 3])
    assert 2 not in out


def _cut(graph):
    return lambda prob, allowed: network_cut(prob, graph, allowed)


def _first(category: str, has, lacks=()):
    """The first corpus garment of ``category`` whose true labels have ``has`` and lack ``lacks``."""
    for item in iter_corpus():
        if item.category != category:
            continue
        garment = item.load()
        truth = class_labels(garment, CLASSES)
        present = {CLASSES[i] for i in np.unique(truth)}
        if set(has) <= present and not set(lacks) & present:
            return garment, truth
    pytest.skip(f"no {category} with {has} and without {lacks} in the corpus")


@needs_corpus
def test_a_lost_front_waistband_comes_back_on_the_seam_lines():
    """Trousers whose front waistband went to the trouser fronts (as a network unsure of it
    leaves it) get it back: the back waistband's mirror image, snapped onto the seams."""
    garment, truth = _first("pants", ["waistband_front", "waistband_back"])
    graph = face_pairs(garment)
    front = truth == INDEX["waistband_front"]
    lost = truth.copy()
    a, b = graph.pairs.T
    below = np.r_[truth[b[front[a] & ~front[b]]], truth[a[front[b] & ~front[a]]]]
    lost[front] = np.bincount(below[below != INDEX["waistband_back"]]).argmax()
    centroids = normalised_vertices(garment)[0][garment.faces].mean(axis=1)
    _, labels, notes = pair_halves(one_hot(lost), lost, CLASSES, np.arange(len(CLASSES)), centroids, graph, _cut(graph))
    got = labels == INDEX["waistband_front"]
    assert (got & front).sum() / (got | front).sum() > 0.9, notes
    assert np.mean(labels == truth) > 0.995


@needs_corpus
def test_a_phantom_back_cuff_is_dropped():
    """Sleeves without cuffs, given a back cuff at the hem of each (as the network gave
    shirt_mean), come out as they were: no seam shows the front halves."""
    garment, truth = _first("tshirt", ["sleeve_left_back", "sleeve_right_back"], lacks=["sleeve_cuff_left_front"])
    graph = face_pairs(garment)
    V = normalised_vertices(garment)[0]
    centroids = V[garment.faces].mean(axis=1)
    boundary = boundary_edges(V, garment.faces)
    phantom = truth.copy()
    for side in ("left", "right"):
        sleeve = np.isin(truth, [INDEX[f"sleeve_{side}_front"], INDEX[f"sleeve_{side}_back"]])
        hem = hem_faces(boundary, sleeve, np.zeros_like(sleeve))
        assert len(hem), side
        rows, dist = region_distances(centroids, sleeve, graph.pairs, [hem])
        near_hem = rows[dist[0] < 0.25 * np.max(dist[0][np.isfinite(dist[0])])]
        back = near_hem[truth[near_hem] == INDEX[f"sleeve_{side}_back"]]
        phantom[back] = INDEX[f"sleeve_cuff_{side}_back"]
    assert np.mean(phantom != truth) > 0.005
    _, labels, notes = pair_halves(
        one_hot(phantom), phantom, CLASSES, np.arange(len(CLASSES)), centroids, graph, _cut(graph)
    )
    assert len(notes) == 2 and all("went to the pieces around it" in n for n in notes)
    assert np.mean(labels == truth) > 0.998

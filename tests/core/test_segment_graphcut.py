"""Graph-cut refinement: energy, sawtooth and island removal, one piece per label."""

from __future__ import annotations

import itertools

import numpy as np

from garment_studio.mesh.garment import Garment
from garment_studio.segment.features import face_graph_features, face_pairs
from garment_studio.segment.graphcut import (
    alpha_expansion,
    energy,
    one_piece_per_label,
    pair_weights,
    refine,
    transition_zone,
)


def grid(n=30):
    """A flat n x n square grid, two triangles per cell."""
    xs = np.linspace(0, 1, n + 1)
    X, Y = np.meshgrid(xs, xs)
    V = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    F = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            F += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return Garment(vertices=V, faces=np.array(F), units="m")


def components(labels, pairs, lab):
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    keep = (labels[pairs[:, 0]] == lab) & (labels[pairs[:, 1]] == lab)
    m = len(labels)
    g = sp.coo_matrix((np.ones(keep.sum()), (pairs[keep, 0], pairs[keep, 1])), shape=(m, m))
    n, comp = connected_components(g, directed=False)
    return len(np.unique(comp[labels == lab]))


def test_refine_removes_sawtooth_and_islands():
    g = grid()
    graph = face_graph_features(g)
    cen = g.face_centroids
    truth = (cen[:, 0] > 0.5).astype(int)
    rng = np.random.default_rng(0)
    # A sawtooth boundary: one-cell teeth on alternate rows, and a few islands,
    # with the network unsure (0.65) in a band around the boundary.
    band = np.abs(cen[:, 0] - 0.5) < 0.07
    tooth = (np.abs(cen[:, 0] - 0.5) < 1 / 30) & ((cen[:, 1] * 30).astype(int) % 2 == 0)
    noisy = np.where(tooth, 1 - truth, truth)
    islands = rng.choice(np.flatnonzero(~band), 12, replace=False)
    noisy[islands] = 1 - noisy[islands]
    prob = np.eye(3)[truth] * 0.97 + 0.01
    unsure = band | np.isin(np.arange(len(cen)), islands)
    prob[unsure] = 0.65 * np.eye(3)[noisy[unsure]] + 0.35 * np.eye(3)[1 - noisy[unsure]]
    before = float((noisy == truth).mean())
    out = refine(prob, graph, rings=4, lam=0.02)
    after = float((out == truth).mean())
    assert after > before + 0.02
    assert after > 0.97
    for lab in (0, 1):
        assert components(out, graph.pairs, lab) == 1
    assert not (out == 2).any()  # a class with no probability is never used


def test_alpha_expansion_lowers_energy_and_is_near_optimal():
    rng = np.random.default_rng(1)
    # tiny random graph: 7 nodes, 3 labels, brute force the optimum
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 6], [0, 6], [1, 4]])
    weights = rng.uniform(0.2, 1.0, len(pairs))
    cost = rng.uniform(0, 2, (7, 3))
    start = cost.argmax(axis=1)  # a bad start
    out = alpha_expansion(cost, pairs, weights, start, np.ones(7, bool), lam=1.0, sweeps=5)
    e_out = energy(out, cost, pairs, weights, 1.0)
    best = min(energy(np.array(lab), cost, pairs, weights, 1.0) for lab in itertools.product(range(3), repeat=7))
    assert e_out <= energy(start, cost, pairs, weights, 1.0)
    assert e_out <= 2 * best + 1e-9  # alpha-expansion's Potts guarantee
    # fixed faces never change
    free = np.array([True, True, True, False, False, True, True])
    out2 = alpha_expansion(cost, pairs, weights, start, free, lam=1.0)
    assert (out2[~free] == start[~free]).all()


def test_a_label_cost_metric_prices_boundaries_by_the_labels_they_part():
    """Labels 0 and 2 never sewn together (cost 2), each sewn to 1: between a face
    wanting 0 and one wanting 2, a face slightly preferring 1 over 0 takes 1 where
    Potts (one boundary instead of two) gives it 0."""
    pairs = np.array([[0, 1], [1, 2]])
    weights = np.ones(2)
    cost = np.array([[0.0, 9.0, 9.0], [0.5, 0.4, 9.0], [9.0, 9.0, 0.0]])
    metric = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]])
    start = np.array([0, 0, 2])
    free = np.ones(3, dtype=bool)
    every = [0, 1, 2]
    assert alpha_expansion(cost, pairs, weights, start, free, lam=1.0, candidates=every).tolist() == [0, 0, 2]
    moved = alpha_expansion(cost, pairs, weights, start, free, lam=1.0, candidates=every, label_cost=metric)
    assert moved.tolist() == [0, 1, 2]
    assert energy(np.array([0, 0, 2]), cost, pairs, weights, 1.0, metric) == 0.5 + 2.0
    # Near-optimal on a random graph, as alpha-expansion is for a metric (within twice
    # the largest over the smallest label cost).
    rng = np.random.default_rng(2)
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5], [5, 6], [0, 6], [1, 4]])
    weights = rng.uniform(0.2, 1.0, len(pairs))
    cost = rng.uniform(0, 2, (7, 3))
    start = cost.argmax(axis=1)
    out = alpha_expansion(cost, pairs, weights, start, np.ones(7, bool), lam=1.0, sweeps=5, label_cost=metric)
    e_out = energy(out, cost, pairs, weights, 1.0, metric)
    best = min(
        energy(np.array(lab), cost, pairs, weights, 1.0, metric) for lab in itertools.product(range(3), repeat=7)
    )
    assert e_out <= energy(start, cost, pairs, weights, 1.0, metric)
    assert e_out <= best + 1e-9  # here the optimum (the guarantee: within 4x)


def test_transition_zone_grows_by_rings():
    g = grid(10)
    graph = face_graph_features(g)
    labels = (g.face_centroids[:, 0] > 0.5).astype(int)
    z0 = transition_zone(labels, graph.pairs, 0)
    z2 = transition_zone(labels, graph.pairs, 2)
    assert z0.sum() > 0 and z2.sum() > z0.sum()
    assert z0[z0].all() and z2[z0].all()


def test_one_piece_per_label():
    g = grid(10)
    graph = face_graph_features(g)
    labels = (g.face_centroids[:, 0] > 0.5).astype(int)
    labels[5] = 1  # an island of label 1 inside label 0
    prob = np.eye(2)[labels] * 0.6 + 0.2
    out = one_piece_per_label(labels, prob, graph.pairs)
    assert out[5] == 0
    assert components(out, graph.pairs, 1) == 1


def test_crease_makes_cuts_cheaper():
    from garment_studio.segment.graphcut import CREASE_ANGLE

    w = pair_weights(np.array([1.0, 1.0, 1.0]), np.array([0.0, CREASE_ANGLE, 2 * CREASE_ANGLE]))
    assert np.allclose(w, [1.0, 0.5, 0.2])


def test_tiny_spurious_panel_is_merged():
    g = grid(20)
    graph = face_graph_features(g)
    cen = g.face_centroids
    labels = (cen[:, 0] > 0.5).astype(int)
    labels[np.argmin(np.linalg.norm(cen - [0.25, 0.5, 0], axis=1))] = 2  # a one-face "panel"
    prob = np.eye(3)[labels] * 0.7 + 0.1
    out = one_piece_per_label(labels, prob, graph.pairs, area=graph.area, min_area=0.004)
    assert not (out == 2).any()
    assert (out == one_piece_per_label(labels, prob, graph.pairs, area=graph.area, min_area=0.0)).sum() == len(out) - 1


def test_boundary_snaps_to_a_seam_line_near_it():
    from dataclasses import replace

    from garment_studio.mesh.procedural import seamed_sheet

    g = seamed_sheet()
    graph = face_graph_features(g.with_labels(None, ()))
    cen = g.face_centroids
    # The network puts the boundary two face columns right of the seam, barely sure
    # of the faces in between.
    predicted = (cen[:, 0] > 0.5 + 2 / 30).astype(int)
    truth = g.labels
    prob = np.eye(2)[predicted] * 0.96 + 0.02
    between = predicted != truth
    prob[between] = [0.52, 0.48]

    out = refine(prob, graph, rings=3)
    # All but a few faces where the seam line meets the hem (its chain ends there).
    wrong = out != truth
    assert np.sum(wrong) <= 30 and np.all((cen[wrong, 1] < 0.12) | (cen[wrong, 1] > 0.88))
    # Without the seam-line evidence the boundary stays where the network put it.
    out = refine(prob, replace(graph, pair_continuation=None), rings=3)
    assert np.array_equal(out, predicted)


def test_seam_line_evidence_is_ignored_on_a_regular_grid():
    g = grid()
    graph = face_graph_features(g)
    # Every edge of a regular grid runs straight on through vertices of six edges: a
    # lattice, as isotropic remeshing leaves, where no chain of edges is a seam line.
    from garment_studio.mesh.topology import seam_line_edges

    assert not seam_line_edges(graph.pair_continuation, graph.pair_length).any()
    assert np.allclose(
        pair_weights(graph.pair_length, graph.pair_dihedral, graph.pair_continuation),
        pair_weights(graph.pair_length, graph.pair_dihedral),
    )


def test_near_a_seam_line_a_confident_network_gives_way():
    from dataclasses import replace

    from garment_studio.mesh.procedural import seamed_sheet
    from garment_studio.segment.infer import NETWORK_ZONE_RINGS, NETWORK_ZONE_WEIGHT

    g = seamed_sheet()
    graph = face_graph_features(g.with_labels(None, ()))
    # The network puts the boundary two face columns right of the seam, and is fairly sure
    # of it (as on pants_2003_001's waistband, predicted twice its width).
    predicted = (g.face_centroids[:, 0] > 0.5 + 2 / 30).astype(int)
    prob = np.eye(2)[predicted] * 0.8 + 0.1
    kw = dict(rings=NETWORK_ZONE_RINGS, zone_weight=NETWORK_ZONE_WEIGHT)
    # The plain cut keeps the network's boundary; the weighted one moves onto the seam line.
    assert np.array_equal(refine(prob, graph, rings=3), predicted)
    # (all but a few faces where the seam line meets the hems: 26 of the 120 between)
    assert np.sum(refine(prob, graph, **kw) != g.labels) <= 40
    # Without seam lines (a scan, a remeshed copy) the weight does nothing.
    plain = replace(graph, pair_continuation=None)
    assert np.array_equal(refine(prob, plain, **kw), refine(prob, plain, rings=NETWORK_ZONE_RINGS))
    # Faces placed on other evidence (``firm``) keep their data term's weight: the boundary stays.
    firm = np.abs(g.face_centroids[:, 0] - 0.5) < 0.2
    assert np.array_equal(refine(prob, graph, firm=firm, **kw), refine(prob, graph, rings=NETWORK_ZONE_RINGS))


def test_a_narrow_panel_beside_a_seam_line_keeps_its_weight():
    from garment_studio.mesh.procedural import seamed_sheet
    from garment_studio.segment.infer import NETWORK_ZONE_RINGS, NETWORK_ZONE_WEIGHT

    g = seamed_sheet()
    graph = face_graph_features(g.with_labels(None, ()))
    # A strip one face column wide just right of the seam (3.3 % of the sheet, like a
    # placket or a narrow band), and the network fairly sure of all three panels.
    x = g.face_centroids[:, 0]
    predicted = np.where(x < 0.5, 0, np.where(x < 0.5 + 1 / 30, 2, 1))
    prob = np.eye(3)[predicted] * 0.8 + 0.2 / 3
    out = refine(prob, graph, rings=NETWORK_ZONE_RINGS, zone_weight=NETWORK_ZONE_WEIGHT)
    assert np.sum(out == 2) >= 0.9 * np.sum(predicted == 2)


def test_ring_counts_keep_their_width_on_finer_meshes(monkeypatch):
    from garment_studio.mesh.procedural import seamed_sheet
    from garment_studio.segment import graphcut
    from garment_studio.segment.features import face_pairs
    from garment_studio.segment.infer import NETWORK_ZONE_RINGS, NETWORK_ZONE_WEIGHT

    coarse = face_pairs(seamed_sheet(30))
    assert graphcut.ring_scale(coarse.area) == 1.0
    # 115k faces, four times the corpus's finest: rings twice as wide.
    g = seamed_sheet(240)
    graph = face_pairs(g.with_labels(None, ()))
    assert abs(graphcut.ring_scale(graph.area) - np.sqrt(2 * 240**2 / graphcut.REFERENCE_FACES)) < 0.05
    # The network's boundary 0.05 right of the seam (1.5 columns of the 30 x 30 sheet,
    # 12 of this one), fairly sure of it: the snapping must reach as far on the cloth.
    predicted = (g.face_centroids[:, 0] > 0.55).astype(int)
    prob = np.eye(2)[predicted] * 0.8 + 0.1
    kw = dict(rings=NETWORK_ZONE_RINGS, zone_weight=NETWORK_ZONE_WEIGHT)
    between = np.sum(predicted != g.labels)
    assert np.sum(graphcut.refine(prob, graph, **kw) != g.labels) < 0.05 * between
    # Counted in this mesh's own rings, the seam-line weight would not reach the boundary.
    monkeypatch.setattr(graphcut, "REFERENCE_FACES", 10**9)
    assert np.sum(graphcut.refine(prob, graph, **kw) != g.labels) > 0.9 * between


def test_straight_chains_of_a_regular_lattice_are_no_seam_lines(monkeypatch):
    import garment_studio.segment.features as features
    from garment_studio.mesh.procedural import grid as unit_grid
    from garment_studio.mesh.topology import seam_line_edges

    uv, faces = unit_grid(30, 30)
    jitter = np.random.default_rng(0).uniform(-0.3, 0.3, uv.shape) / 30
    # An unjittered patch on the left keeps the regular lattice an isotropic remesh leaves.
    jitter[~np.all((uv > 0) & (uv < 1), axis=1) | (uv[:, 0] < 0.2)] = 0.0
    g = Garment(np.column_stack([uv + jitter, np.zeros(len(uv))]), faces, units="m")

    def lines_in_patch():
        pairs = face_pairs(g)
        lines = seam_line_edges(pairs.pair_continuation, pairs.pair_length)
        return lines[g.face_centroids[pairs.pairs].mean(axis=1)[:, 0] < 0.15]

    assert not lines_in_patch().any()
    # Taken for seam lines without the lattice rule.
    monkeypatch.setattr(features, "_without_lattice_chains", lambda continuation, topo, n: continuation)
    assert lines_in_patch().mean() > 0.2


def test_seam_line_fit_measures_boundaries_on_seam_lines():
    from garment_studio.mesh.procedural import seamed_sheet
    from garment_studio.segment.graphcut import seam_line_fit

    g = seamed_sheet()
    graph = face_graph_features(g.with_labels(None, ()))
    truth = np.asarray(g.labels)
    precision, recall = seam_line_fit(truth, graph)
    # (the seam line stops a few faces short of the hems, where its chain ends)
    assert precision > 0.7 and recall > 0.85
    # The same two panels with the boundary two face columns off the seam: none of it on a seam line.
    shifted = (g.face_centroids[:, 0] > 0.5 + 2 / 30).astype(int)
    assert seam_line_fit(shifted, graph) == (0.0, 0.0)
    # No boundary, or a mesh without seam lines: no evidence either way.
    assert seam_line_fit(np.zeros_like(truth), graph) == (0.0, 0.0)
    flat = face_graph_features(grid())
    assert seam_line_fit((flat.node[:, 0] > 0).astype(int), flat) == (0.0, 0.0)

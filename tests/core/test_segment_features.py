"""Face graph features: density, unit and pose invariance."""

from __future__ import annotations

import numpy as np
import pytest

from garment_studio.mesh.garment import Garment
from garment_studio.mesh.io import read_mesh
from garment_studio.resources import SAMPLES
from garment_studio.segment.features import (
    EDGE_NAMES,
    N_EDGE,
    N_NODE,
    NODE_NAMES,
    face_graph_features,
    transform_graph,
)
from garment_studio.segment.remesh import nearest_faces, subdivide


@pytest.fixture(scope="module")
def skirt():
    folder = SAMPLES / "skirt_2002_001"
    return read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")


@pytest.fixture(scope="module")
def skirt_graph(skirt):
    return face_graph_features(skirt)


def test_shapes_and_finite(skirt, skirt_graph):
    g = skirt_graph
    assert g.node.shape == (skirt.n_faces, N_NODE) == (skirt.n_faces, len(NODE_NAMES))
    assert g.edge.shape == (len(g.src), N_EDGE) == (len(g.src), len(EDGE_NAMES))
    assert np.isfinite(g.node).all() and np.isfinite(g.edge).all()
    # one self loop per face, and every interior face pair in both directions
    assert (g.src == g.dst).sum() == skirt.n_faces
    assert len(g.src) == skirt.n_faces + 2 * len(g.pairs)
    assert abs(g.area.sum() - 1) < 1e-9
    assert 1 < g.n_clusters < skirt.n_faces


def test_density_invariance(skirt, skirt_graph):
    """The same garment with 4x the faces gives about the same features.

    A neighbourhood defined by ring count or k nearest faces would halve the
    offsets and PCA spreads on the finer mesh and fail this.
    """
    fine = subdivide(skirt)
    assert fine.n_faces == 4 * skirt.n_faces
    fg = face_graph_features(fine)
    parent = nearest_faces(skirt, fine.vertices, fine.faces)
    spread = skirt_graph.node.std(axis=0) + 1e-6
    diff = np.abs(fg.node - skirt_graph.node[parent]).mean(axis=0) / spread
    worst = {n: round(float(d), 3) for n, d in zip(NODE_NAMES, diff) if d > 0.2}
    assert not worst, f"features change with density: {worst}"


def test_unit_and_translation_invariance(skirt, skirt_graph):
    mm = Garment(vertices=skirt.vertices * 10.0 + np.array([500.0, -20.0, 3.0]), faces=skirt.faces, units="mm")
    g = face_graph_features(mm)
    np.testing.assert_allclose(g.node, skirt_graph.node, atol=2e-4)
    np.testing.assert_allclose(g.edge, skirt_graph.edge, atol=2e-4)
    assert g.scale == pytest.approx(10.0 * skirt_graph.scale)


def _edge_table(g):
    order = np.lexsort((g.src, g.dst))
    return g.src[order], g.dst[order], g.edge[order]


@pytest.mark.parametrize("mirror", [False, True])
def test_transform_equals_recomputation(skirt, skirt_graph, mirror):
    angle = 0.3
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    V = skirt.vertices @ R.T
    F = skirt.faces
    if mirror:
        V = V * np.array([-1.0, 1.0, 1.0])
        F = F[:, ::-1]  # keep the faces' outward orientation
    moved = face_graph_features(Garment(vertices=V, faces=F, units=skirt.units))
    predicted = transform_graph(skirt_graph, angle, mirror)
    np.testing.assert_allclose(moved.node, predicted.node, atol=1e-4)
    s1, d1, e1 = _edge_table(moved)
    s2, d2, e2 = _edge_table(predicted)
    assert (s1 == s2).all() and (d1 == d2).all()
    np.testing.assert_allclose(e1, e2, atol=1e-4)


def test_rotation_changes_features(skirt_graph):
    # The frame is fixed (up and front), so rotating the garment is visible to the network.
    assert np.abs(transform_graph(skirt_graph, 0.5).node - skirt_graph.node).max() > 0.05


def test_isolated_face_and_small_mesh():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [5, 5, 0], [6, 5, 0], [5, 6, 0.0]])
    F = np.array([[0, 1, 2], [1, 3, 2], [4, 5, 6]])
    g = face_graph_features(Garment(vertices=V, faces=F, units="m"))
    assert np.isfinite(g.node).all() and np.isfinite(g.edge).all()
    assert len(g.pairs) == 1
    # the isolated face still has its self loop
    assert ((g.src == 2) & (g.dst == 2)).sum() == 1


def test_loop_distances_on_a_tube():
    """An open tube (a skirt): distances to the waist and hem run straight up and down the tube."""
    from garment_studio.mesh.procedural import tube_garment
    from garment_studio.segment.features import FAR, loop_distance_features, normalised_vertices

    tube = tube_garment(radius=16.0, height=60.0, n_around=48, n_up=24)
    V, _ = normalised_vertices(tube)
    d = loop_distance_features(V, tube.faces)
    height = V[:, 1].max() - V[:, 1].min()
    up = (V[:, 1] - V[:, 1].min()) / height  # 0 at the hem, 1 at the waist
    # On this grid the shortest edge path from a ring to a loop runs straight along the tube.
    assert np.allclose(d[:, 0], (1 - up) * height, atol=1e-6)  # top opening
    assert np.allclose(d[:, 1], up * height, atol=1e-6)  # bottom opening
    assert np.all(d[:, 2] == FAR)  # no side openings on a skirt
    assert np.allclose(d[:, 3], np.minimum(up, 1 - up) * height, atol=1e-6)
    assert np.allclose(d[:, 4], 1 - up, atol=1e-6)  # relative height: 0 at the waist, 1 at the hem
    # Units and density do not matter: the same tube in metres, twice as fine.
    fine = tube_garment(radius=0.16, height=0.60, n_around=96, n_up=48, units="m")
    Vf, _ = normalised_vertices(fine)
    df = loop_distance_features(Vf, fine.faces)
    assert np.isclose(df[:, 0].max(), d[:, 0].max(), rtol=1e-3)  # the finer polygon has slightly more area


def test_decimation_works_inside_a_daemonic_worker(skirt):
    """The app segments in a daemonic worker process; decimating there must not need multiprocessing children."""
    import multiprocessing as mp

    from garment_studio.segment.remesh import decimate

    ctx = mp.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)

    def work():
        try:
            send.send(decimate(skirt, 1000).n_faces)
        except BaseException as exc:
            send.send(repr(exc))

    worker = ctx.Process(target=work, daemon=True)
    worker.start()
    assert receive.poll(60)
    result = receive.recv()
    worker.join()
    assert isinstance(result, int) and 900 <= result <= 1000, result

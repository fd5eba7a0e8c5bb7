"""Symmetry as linear rows: mirror images through an axis of fixed direction (any offset), and
left and right pieces congruent through a fixed reflection (anywhere)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from garment_studio.flatten import metrics
from garment_studio.flatten.result import to_pattern
from garment_studio.flatten.segments import segments_from_labels
from garment_studio.flatten.solver import Toggles, Weights, _symmetry_rows, prepare, run
from garment_studio.resources import SAMPLES


def _residual(Z, A, B, normal=None, Q=None):
    """The rows' values on layout ``Z``: through the axis with unit ``normal``, or (a mirror
    pair) through the fixed reflection ``Q``."""
    system = SimpleNamespace(n_unknowns=len(Z))
    if normal is not None:
        normal = np.asarray(normal, dtype=float)
        Q = np.eye(2) - 2.0 * np.outer(normal, normal)
    C, w = _symmetry_rows(system, [(np.asarray(A), np.asarray(B), Q, normal, 1.0)])
    assert np.all(w > 0)
    return C @ Z.T.reshape(-1)


def test_inner_symmetry_rows_vanish_exactly_on_mirror_images_whatever_the_axis_offset():
    half = np.array([[3.0, 1.0], [5.0, 4.0], [1.0, 9.0]])
    th = np.radians(30.0)
    normal = np.array([np.cos(th), np.sin(th)])
    tangent = np.array([-normal[1], normal[0]])
    for offset in (0.0, 7.0, -120.0):
        # Points in the axis frame (across, along), mirrored across the axis n . x = offset.
        A = offset * normal + half[:, :1] * normal + half[:, 1:] * tangent
        B = offset * normal - half[:, :1] * normal + half[:, 1:] * tangent
        Z = np.vstack([A, B])
        assert np.allclose(_residual(Z, [0, 1, 2], [3, 4, 5], normal), 0.0, atol=1e-12)
        # Any rigid translation keeps them mirrored (through a shifted axis): no cost.
        assert np.allclose(_residual(Z + [11.0, -4.0], [0, 1, 2], [3, 4, 5], normal), 0.0, atol=1e-12)
    # One node off its mirror place, along the axis or across it: the rows see it.
    for step in (tangent, normal):
        Zb = Z.copy()
        Zb[4] += 0.5 * step
        assert np.max(np.abs(_residual(Zb, [0, 1, 2], [3, 4, 5], normal))) > 0.1


def test_mirror_rows_vanish_exactly_on_congruent_pieces_wherever_they_lie():
    left = np.array([[0.0, 0.0], [40.0, 0.0], [35.0, 60.0], [5.0, 55.0]])
    th = np.radians(25.0)
    turn = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    Q = turn @ np.diag([-1.0, 1.0])  # a reflection and a turn
    for shift in ([0.0, 0.0], [300.0, -80.0]):
        right = left @ np.linalg.inv(Q).T + shift  # left = Q right + c
        Z = np.vstack([left, right])
        assert np.allclose(_residual(Z, [0, 1, 2, 3], [4, 5, 6, 7], Q=Q), 0.0, atol=1e-12)
        # Moving both pieces together, or either on its own, costs nothing ...
        Zm = Z.copy()
        Zm[4:] += [25.0, 9.0]
        assert np.allclose(_residual(Zm, [0, 1, 2, 3], [4, 5, 6, 7], Q=Q), 0.0, atol=1e-12)
    # ... but a glide through an axis does (inner symmetry: the mirror halves face each other),
    normal = np.array([1.0, 0.0])
    A, B = np.array([[2.0, 0.0], [3.0, 5.0]]), np.array([[-2.0, 0.0], [-3.0, 5.0]])
    assert np.allclose(_residual(np.vstack([A, B]), [0, 1], [2, 3], normal), 0.0, atol=1e-12)
    assert np.max(np.abs(_residual(np.vstack([A, B + [0.0, 1.0]]), [0, 1], [2, 3], normal))) > 0.5
    # and so does a corner off its mirror place.
    Zb = np.vstack([left, left @ np.linalg.inv(Q).T])
    Zb[6] += [0.5, 0.0]
    assert np.max(np.abs(_residual(Zb, [0, 1, 2, 3], [4, 5, 6, 7], Q=Q))) > 0.1


def test_left_and_right_pieces_come_out_congruent_on_the_shirt_sample():
    """Toggles.mirror (on by default) holds the shirt's left and right pieces to mirror
    images of each other, at (almost) no cost in stretch."""
    from garment_studio.mesh.io import read_mesh

    d = SAMPLES / "shirt_mean"
    g = read_mesh(d / "shirt_mean_sim.obj", labels=d / "shirt_mean_face_panels.txt", units="cm")
    system = prepare(g, segments_from_labels(g))
    assert system.cross_pairs and Toggles().mirror
    m = metrics.pattern_metrics(to_pattern(system, run(system), Weights(), Toggles()), g)
    held = [s for s in m["symmetry"] if not s["inner"] and s["enforced_pairs"]]
    assert held and max(s["enforced_residual_mm"] for s in held) < 0.05
    free = run(system, toggles=Toggles(mirror=False))
    m_free = metrics.pattern_metrics(to_pattern(system, free, Weights(), Toggles(mirror=False)), g)
    assert (
        max(s["residual_mm"] for s in m_free["symmetry"] if (s["a"], s["b"]) in {(h["a"], h["b"]) for h in held}) > 0.3
    )
    assert m["total"]["D"] < 1.05 * m_free["total"]["D"]


def test_inner_symmetry_held_on_the_skirt_sample_without_refitted_targets():
    from garment_studio.mesh.io import read_mesh

    d = SAMPLES / "skirt_2002_001"
    g = read_mesh(d / "skirt_2002_001_sim.obj", labels=d / "skirt_2002_001_face_panels.txt", units="cm")
    system = prepare(g, segments_from_labels(g))
    assert system.inner_pairs
    step = run(system)
    m = metrics.pattern_metrics(to_pattern(system, step, Weights(), Toggles()), g)
    assert m["total"]["enforced_symmetry_max_mm"] < 0.05
    # Holding the symmetry costs (almost) no stretch against leaving it free.
    free = run(system, toggles=Toggles(inner=False))
    m_free = metrics.pattern_metrics(to_pattern(system, free, Weights(), Toggles(inner=False)), g)
    assert m["total"]["D"] < 1.05 * m_free["total"]["D"]

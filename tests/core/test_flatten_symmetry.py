"""Inner symmetry as linear rows: mirror images through an axis of fixed direction, any offset."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from garment_studio.flatten import metrics
from garment_studio.flatten.result import to_pattern
from garment_studio.flatten.segments import segments_from_labels
from garment_studio.flatten.solver import Toggles, Weights, _inner_symmetry_rows, prepare, run
from garment_studio.resources import SAMPLES


def _residual(Z, A, B, normal):
    system = SimpleNamespace(n_unknowns=len(Z))
    C, w = _inner_symmetry_rows(system, [(np.asarray(A), np.asarray(B), np.asarray(normal, dtype=float), 1.0)])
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

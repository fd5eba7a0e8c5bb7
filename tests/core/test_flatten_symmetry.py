"""Symmetry as linear rows: mirror images through an axis of fixed direction (any offset), and
left and right pieces congruent through a fixed reflection (anywhere)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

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
    # every pair's glide counts (the old rows' weighting, one tangent row per pair)
    assert np.sum(_residual(np.vstack([A, B + [0.0, 1.0]]), [0, 1], [2, 3], normal) ** 2) == pytest.approx(2.0)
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


def _shirt_system():
    from garment_studio.mesh.io import read_mesh

    d = SAMPLES / "shirt_mean"
    g = read_mesh(d / "shirt_mean_sim.obj", labels=d / "shirt_mean_face_panels.txt", units="cm")
    return prepare(g, segments_from_labels(g))


def _report(system, step, toggles):
    pattern = to_pattern(system, step, Weights(), toggles)
    return pattern.extra["unenforced_symmetry"], [p for p in pattern.problems if p.startswith("symmetry")]


def test_a_kept_solve_is_reported_as_it_was_solved():
    """Which symmetry pairs a solve held travels with its result: after the mirror pairs
    are switched off and on again (the second time from the factorisation cache), and
    for a result kept from before (the app shows it again without solving)."""
    system = _shirt_system()
    on, off = Toggles(), Toggles(mirror=False)
    first = run(system, toggles=on)
    expected = _report(system, first, on)
    assert expected[0] and expected[1]  # some pairs are too far apart to hold
    second = run(system, toggles=off, start=first)
    assert _report(system, second, off) != expected
    assert _report(system, first, on) == expected  # the kept result
    third = run(system, toggles=on, start=second)
    assert _report(system, third, on) == expected  # the cached factorisation's pairs


def test_a_solve_without_constraints_reports_no_other_solves_seams_or_pairs():
    """A solve that builds no seam or symmetry rows holds none, whatever the solve before it
    held, and its result says so also after later solves."""
    system = _shirt_system()
    free = run(system, toggles=Toggles.none())
    alone = to_pattern(system, free, Weights(), Toggles.none())
    run(system)  # the default solve holds seams and pairs, and reports what it left free
    again = run(system, toggles=Toggles.none())
    for step in (free, again):
        pattern = to_pattern(system, step, Weights(), Toggles.none())
        assert pattern.problems == alone.problems
        assert not any(p.startswith(("symmetry", "seam")) for p in pattern.problems)


def test_mirror_pairs_of_a_pinned_piece_are_not_enforced():
    """A piece whose corners the user drags is not held to its mirror piece: the
    reflection between them was fitted before the drag."""
    system = _shirt_system()
    base = run(system)
    piece = next(p for p in system.panels if any(e["panels"][0] == system.panels.index(p) for e in system.cross_pairs))
    corner = piece.offset + int(piece.segments[0].verts[0])
    pinned = run(system, start=base, pins={corner: tuple(base.uv[corner] + [5.0, 0.0])})
    unenforced, problems = _report(system, pinned, Toggles())
    partners = {
        system.panels[e["panels"][1]].name for e in system.cross_pairs if system.panels[e["panels"][0]] is piece
    }
    assert any(a[0] == piece.name and b[0] in partners for a, b in unenforced)
    assert any("pieces have pinned corners; not enforced" in p for p in problems)

"""Flip-free flattening: the rotation-field start, the stage-1 restart and the final flip repair."""

from __future__ import annotations

import re

import numpy as np

from garment_studio.flatten import metrics
from garment_studio.flatten.rotation_field import rotation_field_layout
from garment_studio.flatten.solver import (
    Toggles,
    Weights,
    _factor,
    _flipped_count,
    _repair_flips,
    _restart_stage1,
    initial_layout,
    prepare,
    run,
)
from garment_studio.flatten.untangle import repair_flips
from garment_studio.mesh.garment import Garment
from garment_studio.mesh.procedural import flat_panel, grid
from garment_studio.mesh.topology import boundary_loops


def _ring_sector(sweep_deg=330.0, r_in=150.0, r_out=300.0, n_around=80, n_across=8):
    """(flat (n, 2), faces) a nearly closed annular sector (a circle-skirt panel), in mm."""
    uv, faces = grid(n_around, n_across)
    theta = np.radians(sweep_deg) * uv[:, 0]
    r = r_in + (r_out - r_in) * uv[:, 1]
    flat = np.column_stack([r * np.cos(theta), r * np.sin(theta)])
    # grid() faces are counter-clockwise in (u, v); theta grows with u and r with v,
    # which turns them clockwise in the plane: flip them to keep the 3D orientation.
    return flat, faces[:, ::-1].copy()


def _wrap_on_cylinder(flat, radius=90.0):
    """An isometric 3D drape of a flat layout: rolled around a vertical cylinder."""
    x, y = flat[:, 0], flat[:, 1]
    return np.column_stack([radius * np.sin(x / radius), y, radius * np.cos(x / radius)])


def _rigid_rms(A, B):
    R, t = metrics._kabsch(A, B, reflect=False)
    return float(np.sqrt(np.mean(np.sum((A - (B @ R.T + t)) ** 2, axis=1))))


def test_rotation_field_layout_recovers_a_developable_ring():
    flat, faces = _ring_sector()
    V3 = _wrap_on_cylinder(flat)
    uv = rotation_field_layout(V3, faces)
    assert uv is not None and np.all(np.isfinite(uv))
    assert metrics.flipped_faces(uv, faces) == 0
    # Every face keeps its size: the ring comes back as the ring, not bent or shrunk.
    assert _rigid_rms(flat, uv) < 0.01 * 300.0
    assert not metrics.outline_self_intersects(uv[boundary_loops(faces)[0]])


def test_stage1_restart_replaces_a_panel_left_with_inverted_faces():
    flat, faces = _ring_sector(n_around=60, n_across=6)
    V3 = _wrap_on_cylinder(flat)
    g = Garment(V3, faces, labels=np.zeros(len(faces), dtype=np.int64), label_names=("ring",), units="mm")
    system = prepare(g)
    Z = initial_layout(system)
    p = system.panels[0]
    # A layout that stage 1 could not have fixed: the panel mirrored, every face inverted.
    Z[p.offset : p.offset + p.n] *= np.array([-1.0, 1.0])
    assert _flipped_count(system, Z, 0) == len(faces)
    fac1 = _factor(system, Weights(), Toggles(), None, 1, None)
    out = _restart_stage1(system, Z, fac1, Weights(), set(), 5)
    assert _flipped_count(system, out, 0) == 0
    assert _rigid_rms(flat[p.vmap], out[p.offset : p.offset + p.n]) < 0.01 * 300.0


def test_repair_flips_untangles_locally_and_keeps_the_outline():
    g = flat_panel(units="mm", width=400.0, height=600.0, n=16)
    system = prepare(g)
    p = system.panels[0]
    uv = p.V3[:, :2].copy()
    fixed = np.zeros(p.n, dtype=bool)
    fixed[p.outer] = True
    tangled = uv.copy()
    rng = np.random.default_rng(1)
    for v in rng.choice(np.flatnonzero(~fixed), 3, replace=False):
        nb = np.unique(p.faces[(p.faces == v).any(axis=1)])
        nb = nb[(nb != v) & ~fixed[nb]]
        tangled[v] = uv[v] + 2.5 * (uv[nb[0]] - uv[v])  # pushed past a neighbour
    assert metrics.flipped_faces(tangled, p.faces) > 0
    out, report = repair_flips(tangled, p.faces, p.V3, fixed)
    assert metrics.flipped_faces(out, p.faces) == 0 and report.bad_after == 0
    assert np.array_equal(out[fixed], tangled[fixed])
    # Only the tangled neighbourhood moved, and it went back to (nearly) the exact flat layout.
    assert np.max(np.linalg.norm(out - uv, axis=1)) < 0.5
    assert report.region_faces < 0.5 * len(p.faces)


def test_a_solve_from_a_tangled_start_ends_without_flips():
    flat, faces = _ring_sector(n_around=60, n_across=6)
    g = Garment(
        _wrap_on_cylinder(flat), faces, labels=np.zeros(len(faces), dtype=np.int64), label_names=("ring",), units="mm"
    )
    system = prepare(g)
    first = run(system, toggles=Toggles.none())
    p = system.panels[0]
    start = np.concatenate([first.uv, first.control])
    uv = start[p.offset : p.offset + p.n]
    outline = np.zeros(p.n, dtype=bool)
    outline[p.outer] = True
    inner = np.flatnonzero(~outline)
    for v in inner[:: len(inner) // 3][:3]:  # three local tangles, far apart
        nb = np.unique(p.faces[(p.faces == v).any(axis=1)])
        nb = nb[(nb != v) & ~outline[nb]]
        uv[v] = uv[v] + 2.5 * (uv[nb[0]] - uv[v])
    assert metrics.flipped_faces(uv, p.faces) > 0
    step = run(system, toggles=Toggles.none(), start=start, stage2_iterations=1)
    assert metrics.flipped_faces(step.uv[p.offset : p.offset + p.n], p.faces) == 0
    assert system.cache["flips_repaired"] > 0
    assert not system.cache["flip_problems"]


def test_an_outline_that_closes_past_a_full_turn_is_opened_and_reported():
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.untangle import RING_GAP_MM

    results = {}
    for sweep in (330.0, 400.0):
        flat, faces = _ring_sector(sweep_deg=sweep, n_around=60, n_across=4)
        g = Garment(
            _wrap_on_cylinder(flat),
            faces,
            labels=np.zeros(len(faces), dtype=np.int64),
            label_names=("ring",),
            units="mm",
        )
        system = prepare(g)
        step = run(system, toggles=Toggles.none())
        p = system.panels[0]
        uv = step.uv[p.offset : p.offset + p.n]
        results[sweep] = (uv, faces, p.outer, [q for q in to_pattern(system, step).problems if "overlap" in q])
    # The draped ring is developable: it comes back as cut with a gap for 330 degrees.
    uv, faces, outer, notes = results[330.0]
    assert not notes and np.allclose(
        metrics.stretch_D(_wrap_on_cylinder(_ring_sector(330.0, n_around=60, n_across=4)[0]), faces, uv), 0, atol=1e-3
    )
    # At 400 degrees it would overlap itself: it is opened, flip-free, with room for two seam
    # allowances between its ends (the inner radius is 150 mm), and said so.
    uv, faces, outer, notes = results[400.0]
    assert not metrics.outline_self_intersects(uv[outer])
    assert metrics.flipped_faces(uv, faces) == 0
    assert len(notes) == 1 and re.search(r"opened to 34[45] degrees", notes[0])
    assert abs(int(re.search(r"wound (\d+) degrees", notes[0]).group(1)) - 400) <= 3
    first, last = uv[0], uv[len(uv) - 5]  # the inner corners at both ends of the ring
    centre = np.mean(uv, axis=0)  # the ring is nearly closed, so its centroid is near its centre
    turn = np.arccos(
        np.clip(
            np.dot(first - centre, last - centre) / np.linalg.norm(first - centre) / np.linalg.norm(last - centre),
            -1,
            1,
        )
    )
    assert abs(turn - RING_GAP_MM / 150.0) < np.radians(2.0)


def test_a_ring_that_closes_past_a_full_turn_is_opened_without_folds():
    from garment_studio.flatten.untangle import open_ring

    # An annular sector of 400 degrees (a circular tier whose gathered edge the drape hid), off the origin.
    flat, faces = _ring_sector(sweep_deg=400.0, n_around=60, n_across=6)
    centre = np.array([30.0, -10.0])
    uv = flat + centre
    outer = boundary_loops(faces)[0]
    assert metrics.outline_self_intersects(uv[outer])
    opened, span, target = open_ring(uv, faces, outer)
    assert abs(np.degrees(span) - 400) < 3
    assert not metrics.outline_self_intersects(opened[outer])
    # Every face keeps its orientation and every vertex about its radius (about the fitted
    # centre, a few mm off); the ring is shortened round by target/span, and its inner ends are
    # RING_GAP_MM apart (the inner radius is 150 mm).
    assert (np.sign(metrics.signed_areas(opened, faces)) == np.sign(metrics.signed_areas(uv, faces))).all()
    assert np.allclose(np.linalg.norm(opened - centre, axis=1), np.linalg.norm(flat, axis=1), atol=5.0)
    hem = np.arange(6, len(uv), 7)  # the outer edge, r = 300
    ratio = metrics.polyline_length(opened[hem]) / metrics.polyline_length(uv[hem])
    assert abs(np.degrees(target) - (360 - np.degrees(40.0 / 150.0))) < 1.0
    assert abs(ratio - target / span) < 0.01
    ends = np.arctan2(*(opened[[0, len(uv) - 7]] - centre).T[::-1])
    assert abs((ends[0] - ends[1]) % (2 * np.pi) - (2 * np.pi - target)) < np.radians(0.5)
    assert np.linalg.norm(opened[0] - opened[len(uv) - 7]) > 38.0


def test_open_ring_leaves_alone_a_piece_round_its_own_centre():
    from garment_studio.flatten.untangle import open_ring

    # A sheared, noisy sheet with one outline vertex dragged (a ragged segmentation):
    # the circle through its outline has its centre inside it, where the angle about it has
    # no continuous branch; unchecked, its "span" came out at 363 degrees and the sheet was
    # torn open (flipped faces 1 -> 5, longest edge 62 -> 366 mm).
    rng = np.random.default_rng(0)
    for _ in range(17):
        nx, ny = rng.integers(3, 40, 2)
        uv, faces = grid(int(nx), int(ny))
        uv = uv * np.array([rng.uniform(50, 500), rng.uniform(50, 500)])
        uv = uv + rng.normal(0, 0.2, uv.shape) * (uv.max(0) - uv.min(0)) / np.array([nx, ny])
        uv[:, 0] += rng.uniform(-1, 1) * uv[:, 1] ** 2 / uv[:, 1].max()
    outer = boundary_loops(faces)[0]
    dragged = uv.copy()
    dragged[outer[5]] = uv[outer[7]] + 0.5 * (uv[outer[7]] - uv[outer[6]]) + 0.02 * (uv.mean(0) - uv[outer[7]])
    assert open_ring(dragged, faces, outer) is None
    # Nor is a flat piece, untouched.
    uv0, faces0 = grid(60, 6)
    assert open_ring(uv0 * 100, faces0, boundary_loops(faces0)[0]) is None


def _remeshed_corpus_garment(name):
    """The corpus garment ``name`` isotropically remeshed, its true labels moved along
    (skips the test without gpytoolbox or the corpus)."""
    import pytest

    pytest.importorskip("gpytoolbox")
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
    from garment_studio.pattern.labels import canonical_names
    from garment_studio.segment.remesh import isotropic_remesh

    found = [cg for cg in iter_corpus(default_corpus_root()) if cg.name == name]
    if not found:
        pytest.skip("../shared/data/garmentcode is not present")
    g = found[0].load()
    return isotropic_remesh(g.with_labels(g.labels, canonical_names(g.label_names, warn=False)))


def test_flips_beside_a_free_hem_are_repaired_by_moving_the_hem(monkeypatch):
    """The remeshed circle tier of skirt_2003_002 folds over at its hem; the flips there
    touch the hem, which the solve leaves free, so the repair may move it (6 were left)."""
    import garment_studio.flatten.untangle as untangle
    from garment_studio.flatten.result import to_pattern
    from garment_studio.pattern.psg import extract_psg

    g = _remeshed_corpus_garment("skirt_2003_002")
    match = extract_psg(g)
    system = prepare(g, match)
    # What the repair may move: first nothing of the outline, then its free hems only.
    # (The outline-fold repair after it calls repair_flips too, on the tier's crossing
    # outline; it is tested on its own.)
    import garment_studio.flatten.solver as solver

    monkeypatch.setattr(solver, "_unfold_outlines", lambda system, Z, skip=frozenset(): (Z, []))
    real_repair = untangle.repair_flips
    calls = []

    def recording(uv, faces, V3, fixed, **kw):
        calls.append(fixed.copy())
        return real_repair(uv, faces, V3, fixed, **kw)

    monkeypatch.setattr(untangle, "repair_flips", recording)
    run(system, Weights(), Toggles())
    tier = next(p for p in system.panels if p.name == "skirt_front_0")
    assert len(calls) == 2 and calls[0][tier.outer].all()
    fits = system.cache["solved_fits"]
    for s in tier.segments:
        must_stay = [s.verts[0], s.verts[-1]] if s.open_edge and "skip" in fits[(tier.name, s.name)] else s.verts
        assert calls[1][must_stay].all(), s.name
    assert not calls[1][tier.outer].all()
    # A held open edge stays: with the tier's hem marked held, the repair moves no outline vertex.
    monkeypatch.setattr(untangle, "repair_flips", lambda uv, *a, **kw: (uv, untangle.RepairReport(1, 1, 0, 0, 0.0)))
    step = run(system, Weights(), Toggles())  # not repaired: it keeps its flips
    hem = next(s for s in tier.segments if s.open_edge and len(s.verts) > 2)
    solved = system.cache["solved_fits"]
    fits = dict(solved)
    fits[(tier.name, hem.name)] = {k: v for k, v in fits[(tier.name, hem.name)].items() if k != "skip"}
    Z = np.concatenate([step.uv, step.control])
    monkeypatch.setattr(untangle, "repair_flips", recording)
    calls.clear()
    system.cache["solved_fits"] = fits
    _repair_flips(system, Z, Toggles())
    assert calls and all(c[tier.outer].all() for c in calls)
    # A pinned vertex (a corner the user dragged) never moves, on a free hem either.
    calls.clear()
    system.cache["solved_fits"] = solved
    pinned = int(hem.verts[len(hem.verts) // 2])
    _repair_flips(system, Z, Toggles(), pin_ids=np.array([tier.offset + pinned]))
    assert len(calls) == 2 and all(c[pinned] for c in calls)
    monkeypatch.setattr(untangle, "repair_flips", real_repair)
    system = prepare(g, match)
    for toggles in (Toggles(), Toggles.none()):
        step = run(system, Weights(), toggles)
        assert sum(_flipped_count(system, step.uv, i) for i in range(len(system.panels))) == 0
        assert system.cache["flips_repaired"] > 0 and not system.cache["flip_problems"]
        # The lines the solve held are still straight (the repair moved no vertex of theirs).
        pieces = metrics.pattern_metrics(to_pattern(system, step, Weights(), toggles), system.garment)["pieces"]
        assert max(m["straightness_max_mm"] for m in pieces.values()) < 0.5


def test_local_outline_folds_are_found_and_straightened():
    from garment_studio.flatten.untangle import local_folds, straighten_folds

    # A square outline, 40 points a side, with a zig-zag on its bottom side: point 12
    # pokes back past point 10, so edges 9 and 12 cross (as a remeshed boundary does).
    side = np.linspace(0.0, 1.0, 41)[:-1]
    square = np.concatenate(
        [np.c_[side, 0 * side], np.c_[0 * side + 1, side], np.c_[1 - side, 0 * side + 1], np.c_[0 * side, 1 - side]]
    )
    folded = square.copy()
    folded[10] = [0.26, -0.02]
    folded[11] = [0.24, 0.02]
    folded[12] = [0.23, -0.01]
    assert not metrics.outline_self_intersects(square) and metrics.outline_self_intersects(folded)
    assert local_folds(square) == []
    folds = local_folds(folded)
    assert len(folds) == 1 and folds[0][0] <= 10 and folds[0][1] >= 11 and folds[0][1] - folds[0][0] <= 5
    fixed = straighten_folds(folded, np.arange(len(folded)), folds)
    assert not metrics.outline_self_intersects(fixed)
    moved = np.flatnonzero(np.any(fixed != folded, axis=1))
    assert moved.min() > folds[0][0] and moved.max() <= folds[0][1]
    assert np.allclose(fixed[moved, 1], 0.0, atol=0.02)  # onto the chord across the fold
    # The same fold across the outline's first point: found and straightened alike.
    rolled = np.roll(folded, -11, axis=0)
    ((i, j),) = local_folds(rolled)
    assert j >= len(rolled) > i and j - i == folds[0][1] - folds[0][0]
    assert not metrics.outline_self_intersects(straighten_folds(rolled, np.arange(len(rolled)), [(i, j)]))
    # A figure eight of 12 points whose one crossing (edges 0 and 5) is no nearer one
    # way round than the other: straightening a run over half the outline would wipe
    # out one loop, so none is returned.
    eight = np.array(
        [[0, 0], [1, 1.5], [1.5, 3], [1, 4], [0, 4.2], [-0.5, 3.5], [1.2, -0.3], [1.5, -1.5], [1, -3], [0, -3.5]]
        + [[-1, -2.5], [-0.6, -1]]
    )
    assert metrics.outline_self_intersects(eight) and local_folds(eight) == []
    # A piece lapping over itself far along its outline is no local fold.
    lapped = square.copy()
    lapped[60] = [-0.1, 0.5]
    assert metrics.outline_self_intersects(lapped) and local_folds(lapped) == []


def test_remeshed_outline_folds_are_straightened_in_the_solve():
    """On the isotropically remeshed dress_1003_001 (true labels) the back torso's outline
    folded over itself at a zig-zag of its boundary (edges 42 and 45), with no triangle
    inverted: a piece that cannot be cut.  The solve straightens it and says so."""
    from garment_studio.pattern.psg import extract_psg

    g = _remeshed_corpus_garment("dress_1003_001")
    system = prepare(g, extract_psg(g))
    step = run(system, Weights(), Toggles())
    for i, p in enumerate(system.panels):
        assert not metrics.outline_self_intersects(step.uv[p.offset + p.outer]), p.name
        assert _flipped_count(system, step.uv, i) == 0, p.name
    notes = system.cache["outline_problems"]
    assert any("folded over itself" in n and "straightened" in n for n in notes), notes


def test_a_fold_on_a_strip_without_inner_points_is_straightened():
    """A strip one triangle wide has no inner vertex; a zig-zag of its outline is
    straightened all the same (the note's inner-move figure crashed on it)."""
    from garment_studio.flatten import solver

    n = 12
    top = np.c_[np.arange(n, dtype=float), np.ones(n)]
    bottom = np.c_[np.arange(n, dtype=float), np.zeros(n)]
    uv = np.concatenate([bottom, top]) * 20.0
    faces = np.array([[i, i + 1, n + i + 1] for i in range(n - 1)] + [[i, n + i + 1, n + i] for i in range(n - 1)])
    V3 = np.c_[uv, np.zeros(len(uv))]
    g = Garment(V3, faces, labels=np.zeros(len(faces), dtype=np.int64), label_names=("strip",), units="mm")
    system = prepare(g)
    p = system.panels[0]
    Z = initial_layout(system)
    assert p.n == len(uv) and not np.any(np.isin(np.arange(p.n), p.outer, invert=True))  # no inner vertex
    # The strip laid flat, its bottom edge folded: points 5 and 6 (x 100, 120) pushed
    # past each other, so the edges into 5 and out of 6 cross.
    local = np.empty(p.n, dtype=np.int64)
    local[p.vmap] = np.arange(p.n)
    folded = uv.copy()
    folded[[5, 6]] = [[125.0, -3.0], [95.0, -3.0]]
    Z[p.offset + local] = folded
    assert metrics.outline_self_intersects(Z[p.offset + p.outer])
    Z2, notes = solver._unfold_outlines(system, Z)
    assert not metrics.outline_self_intersects(Z2[p.offset + p.outer]) and notes

"""Truing the panel boundaries (flatten.truing): zigzags through the triangles become
smooth, boundaries that follow mesh edges (folded or not) and corners stay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from garment_studio.flatten.result import to_pattern
from garment_studio.flatten.solver import Toggles, Weights, prepare, run
from garment_studio.flatten.truing import ZIGZAG_TURN, boundary_runs, boundary_turns, true_seams, true_vertices
from garment_studio.mesh.garment import Garment
from garment_studio.mesh.procedural import grid
from garment_studio.pattern.cleanup import remove_teeth

N = 40


def _sheet(height=None):
    """A unit square meshed by a jittered grid, lying flat or, with ``height``, corrugated."""
    uv, faces = grid(N, N)
    rng = np.random.default_rng(3)
    jitter = rng.uniform(-0.25, 0.25, uv.shape) / N
    jitter[~np.all((uv > 0) & (uv < 1), axis=1)] = 0.0
    uv = uv + jitter
    z = np.zeros(len(uv)) if height is None else height(uv)
    return np.column_stack([uv, z]), faces


def _clean(V, F, labels):
    """``labels`` as a graph cut or the PSG's cleaning leaves them: no teeth."""
    return remove_teeth(Garment(V, F), labels)[0]


def _line_labels(V, F):
    """Two panels split by the line y = 0.3 + 0.4 x, which no mesh edge follows."""
    c = V[F].mean(axis=1)
    return _clean(V, F, (c[:, 1] > 0.3 + 0.4 * c[:, 0]).astype(np.int64))


def _seam_vertices(F, labels):
    """The vertices on edges between two panels."""
    pairs = {}
    for f, face in enumerate(F):
        for k in range(3):
            pairs.setdefault(tuple(sorted((face[k], face[(k + 1) % 3]))), set()).add(labels[f])
    return np.unique([v for e, labs in pairs.items() if len(labs) == 2 for v in e])


def _distance_to_line(P):
    return np.abs(P[:, 1] - 0.3 - 0.4 * P[:, 0]) / np.sqrt(1.16)


def test_a_cut_through_the_triangles_becomes_a_straight_seam_on_the_surface():
    V, F = _sheet()
    labels = _line_labels(V, F)
    W = true_vertices(V, F, labels)
    ids = _seam_vertices(F, labels)
    inner = ids[(V[ids, 0] > 1e-9) & (V[ids, 0] < 1 - 1e-9)]
    before, after = _distance_to_line(V[inner]), _distance_to_line(W[inner])
    edge = 1.0 / N
    assert before.max() > 0.4 * edge  # the cut zigzags by about half an edge
    # What is left is the least-squares spline's noise, a fraction of the zigzag.
    assert after.max() < 0.3 * edge and np.mean(after) < 0.5 * np.mean(before)
    assert np.allclose(W[:, 2], 0.0)  # the vertices stay on the surface
    n0 = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])[:, 2]
    n1 = np.cross(W[F[:, 1]] - W[F[:, 0]], W[F[:, 2]] - W[F[:, 0]])[:, 2]
    assert np.all(np.sign(n1) == np.sign(n0))  # no triangle flipped
    ends = [r[k] for r in boundary_runs(V, F, labels) for k in (0, -1)]
    assert np.array_equal(W[ends], V[ends])  # the ends on the sheet's edge stay


def test_a_seam_along_mesh_edges_does_not_move_even_where_the_cloth_folds():
    # Corrugated like a gathered seam: the boundary, a grid column, waves in 3D
    # (with the surface), but it does not turn within the surface.
    V, F = _sheet(height=lambda uv: 0.02 * np.sin(2 * np.pi * 8 * uv[:, 1]))
    col = np.isclose(grid(N, N)[0][:, 0], 0.5)
    V[col, 0] = 0.5  # the seam's vertices on their line
    labels = (V[F].mean(axis=1)[:, 0] > 0.5).astype(np.int64)
    assert np.abs(boundary_turns(V, F, labels)[_seam_vertices(F, labels)]).max() < ZIGZAG_TURN
    assert np.array_equal(true_vertices(V, F, labels), V)


def test_a_ragged_mesh_edge_is_trued_and_a_straight_one_stays():
    V, F = _sheet()
    c = V[F].mean(axis=1)
    keep = c[:, 1] < 0.7 + 0.2 * c[:, 0]  # cut off by a slanted line: a ragged hem
    used, local = np.unique(F[keep], return_inverse=True)
    V, F = V[used], local.reshape(-1, 3)
    labels = np.zeros(len(F), dtype=np.int64)
    W = true_vertices(V, F, labels)
    # The hem's vertices (those off the sheet's own straight sides and bottom).
    hem = np.unique(np.concatenate([r for r in boundary_runs(V, F, labels)]))
    hem = hem[(V[hem, 0] > 1e-9) & (V[hem, 0] < 1 - 1e-9) & (V[hem, 1] > 0.5)]

    def off(P):
        return np.abs(P[:, 1] - 0.7 - 0.2 * P[:, 0]) / np.sqrt(1.04)

    assert np.mean(off(W[hem])) < 0.6 * np.mean(off(V[hem]))
    assert np.allclose(W[:, 2], 0.0)
    straight = (V[:, 1] < 1e-9) | (V[:, 0] < 1e-9) | (V[:, 0] > 1 - 1e-9)
    assert np.array_equal(W[straight], V[straight])  # the sheet's straight sides do not move


def test_a_corner_of_a_zigzag_boundary_stays_sharp():
    V, F = _sheet()
    c = V[F].mean(axis=1)
    # A square patch turned by 20 degrees: four corners of 90 degrees, no edge along its sides.
    rot = np.array([[np.cos(0.35), -np.sin(0.35)], [np.sin(0.35), np.cos(0.35)]])
    local = (c[:, :2] - 0.5) @ rot
    labels = _clean(V, F, np.all(np.abs(local) < 0.25, axis=1).astype(np.int64))
    W = true_vertices(V, F, labels)
    ids = _seam_vertices(F, labels)

    def off_square(P):
        q = np.abs((P[:, :2] - 0.5) @ rot)
        return np.abs(np.max(q, axis=1) - 0.25)

    assert off_square(W[ids]).max() < off_square(V[ids]).max()
    assert np.mean(off_square(W[ids])) < 0.6 * np.mean(off_square(V[ids]))
    seam_runs = [r for r in boundary_runs(V, F, labels) if np.isin(r, ids).all()]
    assert len(seam_runs) == 4  # the loop is cut at its four corners, which stay
    corners = 0.5 + np.array([[s, t] for s in (-0.25, 0.25) for t in (-0.25, 0.25)]) @ rot.T
    for corner in corners:
        # The trued boundary reaches into every corner as far as the labels did (a
        # rounded one would stay away by a good part of an edge).
        before, after = (np.min(np.linalg.norm(X[ids, :2] - corner, axis=1)) for X in (V, W))
        assert after < before + 0.25 / N


def test_flattened_seam_has_the_length_of_the_true_line_once_trued():
    V, F = _sheet()
    garment = Garment(V, F, labels=_line_labels(V, F), label_names=("below", "above"), units="m")
    true_length = 1000.0 * np.sqrt(1.16)  # mm, from (0, 0.3) to (1, 0.7)
    lengths = {}
    free = Toggles.none()  # no spline to pull the zigzag flat in 2D either
    for on in (False, True):
        system = prepare(garment, true_seams=on)
        pattern = to_pattern(system, run(system, Weights(), free), Weights(), free)
        piece = pattern.pieces[0]
        sewn = [s for s in piece.segments if s.partner is not None]
        lengths[on] = sum(
            float(np.linalg.norm(np.diff(s.polyline(piece.vertices), axis=0), axis=1).sum()) for s in sewn
        )
    assert lengths[False] > 1.04 * true_length  # the zigzag makes the seam too long
    assert abs(lengths[True] / true_length - 1.0) < 0.01


def test_true_seams_keeps_faces_labels_and_untouched_garments():
    V, F = _sheet()
    garment = Garment(V, F, labels=_line_labels(V, F), label_names=("below", "above"), units="m")
    trued = true_seams(garment)
    assert np.array_equal(trued.faces, garment.faces) and np.array_equal(trued.labels, garment.labels)
    assert not np.array_equal(trued.vertices, garment.vertices)
    one = garment.with_labels(np.zeros(len(F), dtype=np.int64), ("all",))
    assert np.array_equal(true_seams(one).vertices, one.vertices)  # no boundary between panels


def test_teeth_flip_but_the_tip_of_a_pointed_panel_stays():
    V, F = _sheet()
    c = V[F].mean(axis=1)
    raw = (c[:, 1] > 0.3 + 0.4 * c[:, 0]).astype(np.int64)
    # A narrow wedge (a godet) pointing down into panel 0, ending in one triangle.
    garment = Garment(V, F)
    adj = garment.face_adjacency
    tip = int(np.argmin(np.linalg.norm(c[:, :2] - [0.5, 0.1], axis=1)))
    wedge = (np.abs(c[:, 0] - 0.5) < 0.1 * (c[:, 1] - c[tip, 1]) / 0.35) & (c[:, 1] > c[tip, 1]) & (c[:, 1] < 0.5)
    below = [g for g in adj[tip] if g >= 0 and wedge[g]]
    wedge[below[1:]] = False  # the tip touches the wedge by one edge only
    if not below:
        wedge[max((g for g in adj[tip] if g >= 0), key=lambda g: c[g, 1])] = True
    wedge[tip] = True
    raw[wedge] = 2

    def teeth_of(lab):
        nb = np.where(adj >= 0, lab[np.maximum(adj, 0)], -1)
        other = (nb != lab[:, None]) & (nb >= 0)
        same_pair = [(nb[:, i] == nb[:, j]) & other[:, i] for i, j in ((0, 1), (1, 2), (0, 2))]
        return np.logical_or.reduce(same_pair)

    teeth = teeth_of(raw)
    assert teeth[tip] and teeth[~np.isin(np.arange(len(F)), np.flatnonzero(wedge))].sum() >= 2
    cleaned, changed = remove_teeth(garment, raw)
    assert changed >= 2
    assert cleaned[tip] == 2  # the pointed panel keeps its tip
    left = teeth_of(cleaned)
    near_wedge = np.abs(c[:, 0] - 0.5) < 0.2
    assert left[tip] and not left[~near_wedge].any()  # along the line no tooth is left
    assert np.sum(cleaned == 2) >= 0.8 * np.sum(raw == 2)  # the wedge loses at most teeth of its sides
    changed_faces = np.flatnonzero(cleaned != raw)
    at_line = np.abs(c[changed_faces, 1] - 0.3 - 0.4 * c[changed_faces, 0]) < 1.5 / N
    assert np.all(at_line | near_wedge[changed_faces])  # only boundary faces change


def test_a_restored_pattern_measures_its_stretch_on_the_trued_garment():
    from garment_studio.app import core_bridge as core
    from garment_studio.flatten.metrics import stretch_ratios

    V, F = _sheet()
    labels = _line_labels(V, F)
    garment = Garment(V, F, labels=labels, label_names=("below", "above"), units="m")
    system = prepare(garment)
    step = run(system, Weights(), Toggles())
    seg = core.Segmentation(labels, ("below", "above"))
    outlines, uvs = core._system_outlines(system, seg), core._panel_uvs(system, step, seg)
    solved = np.full(len(F), np.nan)
    for name, o in outlines.items():
        ru, rv = stretch_ratios(system.garment.vertices_mm[o.vertex_map], o.faces, uvs[name])
        solved[o.face_map] = np.sqrt((ru - 1) ** 2 + (rv - 1) ** 2)
    restored = core.finished_frame(garment, outlines, uvs, labels).face_stretch
    assert np.allclose(restored, solved)
    untrued = core.finished_frame(garment, outlines, uvs).face_stretch
    assert not np.allclose(untrued, solved)  # the untrued garment is not what was flattened


def test_unlabelled_faces_are_a_panel_of_their_own():
    V, F = _sheet()
    labels = _line_labels(V, F)
    corner_face = int(np.flatnonzero((F == 0).any(axis=1))[0])
    labels[corner_face] = -1  # an unlabelled face on the sheet's corner
    turns = boundary_turns(V, F, labels)
    assert np.all(np.isfinite(turns))
    shifted = labels.copy()
    shifted[shifted < 0] = 7  # the same partition under other numbers
    assert np.array_equal(true_vertices(V, F, labels), true_vertices(V, F, shifted))
    assert np.allclose(np.abs(turns), np.abs(boundary_turns(V, F, shifted)))  # the sign follows the label order


def test_a_round_patch_is_one_smooth_loop_without_false_corners():
    V, F = _sheet()
    c = V[F].mean(axis=1)
    # Radius 0.2: over one knot spacing (0.18) the circle turns by more than CORNER_ANGLE.
    labels = _clean(V, F, (np.linalg.norm(c[:, :2] - 0.5, axis=1) < 0.2).astype(np.int64))
    ids = _seam_vertices(F, labels)
    loops = [r for r in boundary_runs(V, F, labels) if np.isin(r, ids).all()]
    assert len(loops) == 1 and loops[0][0] == loops[0][-1]  # no corner cuts it
    W = true_vertices(V, F, labels)

    def off(P):
        return np.abs(np.linalg.norm(P[:, :2] - 0.5, axis=1) - 0.2)

    assert off(W[ids]).max() < 0.7 * off(V[ids]).max()  # no vertex is left pinned on the zigzag
    assert np.mean(off(W[ids])) < 0.5 * np.mean(off(V[ids]))


def test_on_a_curved_surface_the_trued_seam_stays_on_the_surface():
    import igl

    uv, F = grid(N, N)
    angle = uv[:, 0] * np.pi  # half a cylinder of radius 0.3, the grid wrapped round it
    V = np.column_stack([0.3 * np.cos(angle), uv[:, 1], 0.3 * np.sin(angle)])
    c = uv[F].mean(axis=1)
    labels = _clean(V, F, (c[:, 1] > 0.3 + 0.4 * c[:, 0]).astype(np.int64))
    W = true_vertices(V, F, labels)
    moved = np.flatnonzero(np.linalg.norm(W - V, axis=1) > 0)
    assert len(moved) > 10
    distance, _, _ = igl.point_mesh_squared_distance(W[moved], V, F)
    assert np.sqrt(distance).max() < 1e-9  # on the triangles, not on a chord across them


def test_no_triangle_folds_where_a_move_would_fold_it():
    V, F = _sheet()
    labels = _line_labels(V, F)
    free = true_vertices(V, F, labels) - V
    seam = set(_seam_vertices(F, labels).tolist())
    # Pull an inner neighbour of every moving vertex almost onto it, ahead of its move:
    # the triangles between them would turn over if the moves went through unchecked.
    squeezed = V.copy()
    for v in np.flatnonzero(np.linalg.norm(free, axis=1) > 1e-4 / N):
        for f in np.flatnonzero((F == v).any(axis=1)):
            for w in F[f]:
                if w not in seam and 0 < V[w, 0] < 1 and 0 < V[w, 1] < 1:
                    squeezed[w] = V[v] + 0.5 * free[v]
    W = true_vertices(squeezed, F, labels)

    def signs(X):
        return np.sign(np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])[:, 2])

    before = signs(squeezed)
    assert np.all(signs(W)[before > 0] > 0)


def test_true_labels_of_corpus_garments_do_not_move():
    from garment_studio.mesh.corpus import iter_corpus

    garments = [cg for cg in iter_corpus() if cg.split == "test"][:3]
    if not garments:
        pytest.skip("../shared/data/garmentcode is not present")
    for cg in garments:
        g = cg.load()
        assert np.array_equal(true_vertices(g.vertices, g.faces, g.labels), g.vertices), cg.name


def test_the_labels_only_match_removes_teeth_too():
    from garment_studio.flatten.segments import segments_from_labels

    V, F = _sheet()
    c = V[F].mean(axis=1)
    raw = (c[:, 1] > 0.3 + 0.4 * c[:, 0]).astype(np.int64)
    match = segments_from_labels(Garment(V, F, labels=raw, label_names=("below", "above")))
    assert match.labels is not None and np.array_equal(match.labels, _clean(V, F, raw))
    assert not np.array_equal(match.labels, raw)


def test_the_flatten_command_writes_the_trued_garment_so_its_obj_reproduces_the_report(tmp_path):
    import json

    from garment_studio.cli import main
    from garment_studio.flatten.metrics import stretch_D
    from garment_studio.mesh.io import read_mesh, write_labels, write_obj

    V, F = _sheet()
    garment = Garment(V, F, labels=_line_labels(V, F), label_names=("below", "above"), units="m")
    write_obj(garment.with_labels(None, ()), tmp_path / "sheet.obj")
    write_labels(tmp_path / "sheet_labels.txt", garment.labels, garment.label_names)
    for flag in ([], ["--no-truing"]):
        stem = tmp_path / ("raw" if flag else "trued")
        args = ["flatten", str(tmp_path / "sheet.obj"), "--labels", str(tmp_path / "sheet_labels.txt")]
        assert main([*args, "--template", "none", "-o", str(stem), *flag]) == 0
        out = read_mesh(f"{stem}.obj")
        report = json.loads(Path(f"{stem}.json").read_text())
        moved = not np.allclose(out.vertices, 1000.0 * V)
        assert moved == (not flag)  # the OBJ holds the garment as flattened
        shift = np.linalg.norm(out.vertices - 1000.0 * V, axis=1)
        expected = None if flag else {"vertices_moved": int(np.count_nonzero(shift > 1e-6)), "max_move_mm": shift.max()}
        if expected is None:
            assert report["truing"] is None
        else:  # the report says how far the seams moved
            assert report["truing"]["vertices_moved"] == expected["vertices_moved"]
            assert abs(report["truing"]["max_move_mm"] - expected["max_move_mm"]) < 1e-3
        for label, name in enumerate(out.label_names):
            faces = np.flatnonzero(out.labels == label)
            uv = out.corner_uvs[faces].reshape(-1, 2)
            tri = np.arange(3 * len(faces)).reshape(-1, 3)
            D = stretch_D(out.vertices[out.faces[faces]].reshape(-1, 3), tri, uv)
            assert abs(D - report["pieces"][name]["D"]) < 1e-6, name  # recomputed from the OBJ alone


def test_a_spline_fit_the_points_cannot_pin_down_still_gives_finite_control_points():
    """A run whose points leave control points undetermined (model labels on
    skirt_1004_001 gave one: numpy raised 'Singular matrix' in truing)."""
    from garment_studio.flatten import bspline

    points = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [10.0, 0.0], [10.0, 0.0]])
    t = np.array([0.0, 0.0, 0.0, 1.0, 1.0])
    knots = bspline.clamped_knots(np.linspace(0.0, 1.0, 8)[1:-1])
    P = bspline.fit_clamped(points, t, knots, smooth=0.0)
    assert np.all(np.isfinite(P))
    assert np.allclose(P[0], points[0]) and np.allclose(P[-1], points[-1])

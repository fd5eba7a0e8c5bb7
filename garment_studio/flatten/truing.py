"""Truing the seam lines: panel boundaries moved onto smooth curves along the surface.

A segmentation labels faces, so a panel boundary runs along mesh edges.  Where
the true seam crosses the triangles (the network's labels on any mesh, a painted
correction, a scan or a remeshed export) that is a sawtooth of about one edge
length, and the flattened pieces inherit it: their outlines zigzag and their
seam lengths come out too long by the zigzag.  Pattern makers "true" such lines
by hand.  Here every boundary run (between two panels, from junction to junction,
or along the mesh's own edge between seams: a scan's ragged hem) is replaced by
its least-squares cubic B-spline with knots every few triangles (a low-pass).  Its
zigzagging vertices move onto that curve, projected back onto the draped surface,
unless that would fold a triangle.  The labels, faces and vertex order stay the
same; the two panels of a seam share the moved vertices, so their sides stay equal.

Only zigzags move (turns one way and back within the surface): a boundary that
follows mesh edges along the seam, such as every corpus garment's true labels,
stays exactly where it is, and so does a seam that bends with the cloth (a fold,
a gather).  The teeth a labelling can leave (faces with two edges on the boundary)
are removed before, by :func:`garment_studio.pattern.cleanup.remove_teeth`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from garment_studio.flatten import bspline
from garment_studio.mesh.topology import edge_topology, face_adjacency, face_angles

# Knot spacing of the truing splines: this share of sqrt(total area) (40 mm on a
# shirt), and at least MIN_KNOT_EDGES median edge lengths, so that a knot span
# averages the zigzag of several triangles.  The edge floor decides on the corpus
# meshes and their remeshed copies (0.03, 0.05 and 0.08 gave the same result there);
# the share keeps the spacing from shrinking with the edges on a finer export.
KNOT_SPACING = 0.05
MIN_KNOT_EDGES = 6
# A corner (a run ends there and the vertex stays) turns by more than CORNER_ANGLE
# between the chords one knot spacing before and after it, and has most of that turn
# (CORNER_SHARE) within half a spacing: a smooth curve (an armhole) turns by half as
# much over the half span, a zigzag only over an edge or two.
CORNER_ANGLE = np.deg2rad(50.0)
CORNER_SHARE = 0.8
# A boundary vertex moves only in a zigzag: where the boundary turns within the
# surface by more than ZIGZAG_TURN one way and, at most ZIGZAG_GAP vertices on, as
# far back (see boundary_turns and _zigzag).  Measured: no vertex of the true seams of
# the 28 corpus garments moves (a single kink of 20 degrees and more is common there,
# 12 % of the vertices on dress_1005_004); on the remeshed test garments with their
# true labels moved by nearest face, the flattened pieces' perimeters exceed the true
# patterns' by 6.4 % untrued, 4.5 % trued with gap 1, 1.4 % with gap 2 (1.1 % at gap
# 4 and 10 degrees, but then 86 vertices of true seams move).
ZIGZAG_TURN = np.deg2rad(20.0)
ZIGZAG_GAP = 2
# A move is halved (up to HALVINGS times) where it would turn an incident
# triangle by more than about 70 degrees or shrink it below 5 % of its area.
HALVINGS = 8


@dataclass(frozen=True)
class _Mesh:
    """The topology every step needs, computed once."""

    V: np.ndarray  # (n, 3)
    F: np.ndarray  # (m, 3)
    labels: np.ndarray  # (m,) 0..k-1 (unlabelled faces are a panel of their own)
    edges: np.ndarray  # (e, 2)
    cut: np.ndarray  # (e,) bool: between two panels
    rim: np.ndarray  # (e,) bool: on the mesh's own edge
    odd: np.ndarray  # (n,) bool: on a non-manifold edge
    panels: np.ndarray  # (n,) how many panels touch each vertex
    spacing: float  # the truing splines' knot spacing (see knot_spacing)

    @property
    def rim_vertices(self) -> np.ndarray:
        out = np.zeros(len(self.V), dtype=bool)
        out[self.edges[self.rim].reshape(-1)] = True
        return out


def _mesh(vertices, faces, labels) -> _Mesh:
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    labels = np.unique(np.asarray(labels), return_inverse=True)[1].reshape(-1).astype(np.int64)
    topo = edge_topology(F)
    across = face_adjacency(F, topo)
    cut = np.zeros(len(topo.edges), dtype=bool)
    cut[topo.face_edges[(across >= 0) & (labels[:, None] != labels[np.maximum(across, 0)])]] = True
    cut &= topo.face_count == 2
    odd = np.zeros(len(V), dtype=bool)
    odd[topo.edges[topo.face_count > 2].reshape(-1)] = True
    k = int(labels.max()) + 1 if len(labels) else 1
    keys = np.unique(F.reshape(-1) * k + np.repeat(labels, 3))
    return _Mesh(
        V=V,
        F=F,
        labels=labels,
        edges=topo.edges,
        cut=cut,
        rim=topo.face_count == 1,
        odd=odd,
        panels=np.bincount(keys // k, minlength=len(V)),
        spacing=knot_spacing(V, F),
    )


def boundary_runs(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> list[np.ndarray]:
    """Vertex chains of the panel boundaries, from junction to junction.

    The boundaries between two panels end where three panels meet, on the mesh's
    own edge and at non-manifold edges; the mesh's own edge (hems, openings) is cut
    where a seam meets it.  Every chain is also cut at its corners (CORNER_ANGLE).
    A closed boundary with no such vertex is one chain whose first and last vertex
    are the same.
    """
    return _runs(_mesh(vertices, faces, labels))


def _runs(m: _Mesh) -> list[np.ndarray]:
    n = len(m.V)
    seams = m.edges[m.cut]
    degree = np.bincount(seams.reshape(-1), minlength=n)
    runs = _chains(seams, (degree != 2) | m.rim_vertices | (m.panels > 2) | m.odd)
    rim = m.edges[m.rim]
    degree = np.bincount(rim.reshape(-1), minlength=n)
    runs += _chains(rim, (degree != 2) | (m.panels > 1) | m.odd)
    out = []
    for run in runs:
        out.extend(_split_at_corners(np.asarray(run, dtype=np.int64), m.V, m.spacing))
    return out


def _chains(edges: np.ndarray, fixed: np.ndarray) -> list[list[int]]:
    """The edges joined into chains that end at ``fixed`` vertices (closed loops whole)."""
    neighbours: dict[int, list[int]] = {}
    for a, b in edges.tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    used: set[tuple[int, int]] = set()

    def walk(start: int, first: int) -> list[int]:
        chain = [start, first]
        used.add((min(start, first), max(start, first)))
        while not fixed[chain[-1]] and chain[-1] != start:
            a = chain[-1]
            nxt = next((b for b in neighbours[a] if (min(a, b), max(a, b)) not in used), None)
            if nxt is None:
                break
            used.add((min(a, nxt), max(a, nxt)))
            chain.append(nxt)
        return chain

    runs = []
    for v in sorted(neighbours):
        if fixed[v]:
            for w in neighbours[v]:
                if (min(v, w), max(v, w)) not in used:
                    runs.append(walk(v, w))
    for a, b in edges.tolist():  # closed loops that meet no fixed vertex
        if (min(a, b), max(a, b)) not in used:
            runs.append(walk(a, b))
    return runs


def knot_spacing(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The truing splines' knot spacing: KNOT_SPACING of the garment's size, and at
    least MIN_KNOT_EDGES median edge lengths on a coarse mesh."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    area = 0.5 * float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
    edge = float(np.median(np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1))) if len(f) else 0.0
    return max(KNOT_SPACING * float(np.sqrt(area)), MIN_KNOT_EDGES * edge)


def _chord_turns(P: np.ndarray, arc: np.ndarray, reach: float) -> np.ndarray:
    """(k,) radians between the chords ``reach`` along ``P`` before and after each point
    (0 where the polyline ends within ``reach``)."""
    back = np.searchsorted(arc, arc - reach, side="right") - 1
    ahead = np.searchsorted(arc, arc + reach, side="left")
    ok = (back >= 0) & (ahead <= len(P) - 1)
    a = P - P[np.clip(back, 0, len(P) - 1)]
    b = P[np.clip(ahead, 0, len(P) - 1)] - P
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.where(ok, np.arccos(np.clip(cos, -1.0, 1.0)), 0.0)


def _split_at_corners(run: np.ndarray, vertices: np.ndarray, spacing: float) -> list[np.ndarray]:
    """``run`` cut at its corners (see CORNER_ANGLE), the strongest within a spacing."""
    if len(run) < 5:
        return [run]
    exact = np.asarray(vertices, dtype=np.float64)[run]
    P = exact.copy()
    # Averaged over three vertices, so that the zigzag of the edges does not count.
    P[1:-1] = (P[:-2] + P[1:-1] + P[2:]) / 3.0
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    wide = _chord_turns(P, arc, spacing)
    narrow = _chord_turns(P, arc, 0.5 * spacing)
    corner = (wide > CORNER_ANGLE) & (narrow > CORNER_SHARE * wide)
    corner[[0, -1]] = False
    cuts: list[int] = []
    for i in np.flatnonzero(corner)[np.argsort(-narrow[corner])]:
        if all(abs(arc[i] - arc[c]) > spacing for c in cuts):
            cuts.append(_apex(exact, arc, int(i), spacing))
    bounds = [0, *sorted(cuts), len(run) - 1]
    return [run[s : e + 1] for s, e in zip(bounds[:-1], bounds[1:], strict=True)]


def _apex(P: np.ndarray, arc: np.ndarray, i: int, spacing: float) -> int:
    """The vertex within half a spacing of ``i`` farthest from the chord across the
    corner (one spacing either side): the one nearest to where the two sides meet."""
    lo = max(int(np.searchsorted(arc, arc[i] - spacing)), 0)
    hi = min(int(np.searchsorted(arc, arc[i] + spacing)), len(P) - 1)
    near = np.flatnonzero(np.abs(arc - arc[i]) <= 0.5 * spacing)
    near = near[(near > 0) & (near < len(P) - 1)]
    chord = P[hi] - P[lo]
    off = P[near] - P[lo]
    along = off @ chord / max(float(chord @ chord), 1e-300)
    dist = np.linalg.norm(off - along[:, None] * chord, axis=1)
    return int(near[np.argmax(dist)]) if len(near) else i


def boundary_turns(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(n,) radians: how far a panel boundary turns within the surface at each vertex.

    The turn is intrinsic, pi minus the sum of the triangle angles at the vertex in
    the panel of lower label (so its sign is the same along a boundary between two
    panels; on the mesh's own edge, in its one panel), and 0 off the boundaries and
    at junctions.  A seam that bends with the cloth (a fold, a gather) does not turn;
    a cut through the triangles zigzags, turning one way and back with every edge or two.
    """
    return _turns(_mesh(vertices, faces, labels))


def _turns(m: _Mesh) -> np.ndarray:
    n = len(m.V)
    angles = face_angles(m.V, m.F)
    n_labels = int(m.labels.max()) + 1 if len(m.labels) else 1
    keys, inverse = np.unique(m.F.reshape(-1) * n_labels + np.repeat(m.labels, 3), return_inverse=True)
    sums = np.bincount(inverse.reshape(-1), weights=angles.reshape(-1))
    first = np.searchsorted(keys // n_labels, np.arange(n))  # each vertex's panel of lowest label
    rim = m.rim_vertices
    out = np.zeros(n)
    two = np.flatnonzero((m.panels == 2) & ~rim & ~m.odd)
    out[two] = np.pi - sums[first[two]]
    one = np.flatnonzero((m.panels == 1) & rim & ~m.odd)  # the mesh's own edge inside one panel
    out[one] = np.pi - sums[first[one]]
    return out


def _zigzag(turn: np.ndarray) -> np.ndarray:
    """(k,) bool along one run: the vertices of a zigzag, those that turn by more than
    ZIGZAG_TURN one way within ZIGZAG_GAP vertices of one that turns as far back, and
    their neighbours (a staircase has straight steps between its turns).  A lone kink
    is the seam's own."""
    sharp = np.abs(turn) > ZIGZAG_TURN
    zig = np.zeros(len(turn), dtype=bool)
    for gap in range(1, ZIGZAG_GAP + 1):
        back = sharp[gap:] & sharp[:-gap] & (np.sign(turn[gap:]) != np.sign(turn[:-gap]))
        zig[gap:] |= back
        zig[:-gap] |= back
    out = zig.copy()
    out[1:] |= zig[:-1]
    out[:-1] |= zig[1:]
    return out


def _smooth_run(points: np.ndarray, spacing: float) -> np.ndarray:
    """``points`` moved onto their least-squares clamped cubic with knots every ``spacing``."""
    t = bspline.chord_parameters(points)
    length = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    n_interior = min(max(0, int(length / spacing) - 1), len(points) - 4)
    knots = bspline.clamped_knots(np.linspace(0.0, 1.0, n_interior + 2)[1:-1])
    P = bspline.fit_clamped(points, t, knots)
    for _ in range(2):  # parameter correction: each vertex moves across the curve, not along it
        t = bspline.project_parameters(points, knots, P, t)
        P = bspline.fit_clamped(points, t, knots)
    return bspline.basis_matrix(knots, t) @ P


def _normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])


def true_vertices(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(n, 3) ``vertices`` with every panel boundary trued (see the module docstring)."""
    import igl

    m = _mesh(vertices, faces, labels)
    V, F = m.V, m.F
    turns = _turns(m)
    target = V.copy()
    moved = np.zeros(len(V), dtype=bool)
    for run in _runs(m):
        if run[0] == run[-1] and len(run) > 4:
            # A closed loop keeps its first vertex: start it where the boundary turns least.
            start = int(np.argmin(np.abs(turns[run[:-1]])))
            run = np.concatenate([run[start:-1], run[: start + 1]])
        rough = _zigzag(turns[run])
        if len(run) < 4 or not rough[1:-1].any():
            continue
        target[run[1:-1]] = _smooth_run(V[run], m.spacing)[1:-1]
        moved[run[1:-1]] = rough[1:-1]
    ids = np.flatnonzero(moved)
    if len(ids) == 0:
        return V.copy()
    # Back onto the draped surface (the spline cuts across its bends); on the mesh's own
    # edge that can only pull a vertex in, never out beyond the cloth.
    step = np.zeros_like(V)
    step[ids] = igl.point_mesh_squared_distance(target[ids], V, F)[2] - V[ids]
    # The flip guard: halve the moves around every triangle they would fold or crush,
    # and after HALVINGS rounds drop them there, until no triangle is bad.
    n0 = _normals(V, F)
    a0 = np.linalg.norm(n0, axis=1)
    scale = np.ones(len(V))
    # Ends: each round past HALVINGS drops at least one move, and with none left no
    # triangle has changed.
    for halving in itertools.count():
        W = V + scale[:, None] * step
        n1 = _normals(W, F)
        a1 = np.linalg.norm(n1, axis=1)
        bad = (np.einsum("ij,ij->i", n1, n0) < 0.3 * a1 * a0) | (a1 < 0.05 * a0)
        if not bad.any():
            return W
        scale[np.unique(F[bad].reshape(-1))] *= 0.5 if halving < HALVINGS else 0.0


def true_seams(garment, labels: np.ndarray | None = None):
    """``garment`` with its panel boundaries trued (``labels`` default: its own)."""
    labels = garment.labels if labels is None else labels
    return garment.replace(vertices=true_vertices(garment.vertices, garment.faces, labels))

"""Truing the seam lines: panel boundaries moved onto smooth curves along the surface.

A segmentation labels faces, so a panel boundary runs along mesh edges.  Where
the true seam crosses the triangles (the network's labels on any mesh, a painted
correction, a scan or a remeshed export) that is a sawtooth of about one edge
length, and the flattened pieces inherit it: their outlines zigzag and their
seam lengths come out too long by the zigzag.  Pattern makers "true" such lines
by hand.  Here every boundary run (between two panels, from junction to junction,
or along the mesh's own edge between seams: a scan's ragged hem) is replaced by
its least-squares cubic B-spline with knots every few triangles (a low-pass).  Its
zigzagging vertices move across the boundary onto that curve, projected back onto
the draped surface, and the interior vertices beside them follow.  The labels,
faces and vertex order stay the same; the two panels of a seam share the moved
vertices, so their sides stay equal.

Only zigzags move (turns one way and back within the surface): a boundary that
follows mesh edges along the seam, such as every corpus garment's true labels,
stays exactly where it is, and so does a seam that bends with the cloth (a fold,
a gather).  The teeth a labelling can leave (faces with two edges on the boundary)
are removed before, by :func:`garment_studio.pattern.cleanup.remove_teeth`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from garment_studio.flatten import bspline
from garment_studio.mesh.topology import edge_topology

# Knot spacing of the truing splines: this share of sqrt(total area) (40 mm on a
# shirt), and at least MIN_KNOT_EDGES median edge lengths, so that a knot span
# averages the zigzag of several triangles.  The edge floor decides on the corpus
# meshes and their remeshed copies (0.03, 0.05 and 0.08 gave the same result there);
# the share keeps the spacing from shrinking with the edges on a finer export.
KNOT_SPACING = 0.05
MIN_KNOT_EDGES = 6
# A turn of the boundary by more than this between the chords one knot spacing
# before and after a vertex is a corner and stays where it is (both runs end there);
# a sawtooth turns by as much, but only over an edge or two.
CORNER_ANGLE = np.deg2rad(50.0)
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
# No vertex moves farther than this many times the mean edge length around it: a
# bound against a projection onto another layer of cloth.
MAX_MOVE = 2.0
# The interior vertices within this many rings of a moved boundary vertex follow its
# move (RELAX_ROUNDS of averaging the neighbours' moves) to make room for it.
RELAX_RINGS = 2
RELAX_ROUNDS = 5
# A move is halved (up to HALVINGS times) where it would turn an incident
# triangle by more than about 70 degrees or shrink it below 5 % of its area.
HALVINGS = 8


def _edge_faces(topo, n_faces: int) -> np.ndarray:
    """(e, 2) the faces on either side of every edge (-1 where there is none)."""
    fe = topo.face_edges.reshape(-1)
    faces = np.repeat(np.arange(n_faces), 3)
    order = np.argsort(fe, kind="stable")
    fe_sorted, f_sorted = fe[order], faces[order]
    start = np.searchsorted(fe_sorted, np.arange(len(topo.edges)))
    out = np.full((len(topo.edges), 2), -1, dtype=np.int64)
    out[:, 0] = f_sorted[start]
    two = topo.face_count >= 2
    out[two, 1] = f_sorted[start[two] + 1]
    return out


def boundary_runs(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> list[np.ndarray]:
    """Vertex chains of the panel boundaries, from junction to junction.

    The boundaries between two panels end where three panels meet, on the mesh's
    own edge and at non-manifold edges; the mesh's own edge (hems, openings) is cut
    where a seam meets it.  Every chain is also cut at its corners (a turn of more
    than CORNER_ANGLE over one knot spacing).  A closed boundary with no such vertex
    is one chain whose first and last vertex are the same.
    """
    faces = np.asarray(faces, dtype=np.int64)
    labels = np.asarray(labels)
    n = len(vertices)
    topo = edge_topology(faces)
    ef = _edge_faces(topo, len(faces))
    two = topo.face_count == 2
    cut = two & (labels[ef[:, 0]] != labels[np.maximum(ef[:, 1], 0)])
    on_edge = np.zeros(n, dtype=bool)
    on_edge[topo.edges[~two].reshape(-1)] = True
    panels = _labels_per_vertex(faces, labels, n)
    seams = topo.edges[cut]
    degree = np.bincount(seams.reshape(-1), minlength=n)
    runs = _chains(seams, (degree != 2) | on_edge | (panels > 2))
    rim = topo.edges[topo.face_count == 1]
    degree = np.bincount(rim.reshape(-1), minlength=n)
    non_manifold = np.zeros(n, dtype=bool)
    non_manifold[topo.edges[topo.face_count > 2].reshape(-1)] = True
    runs += _chains(rim, (degree != 2) | (panels > 1) | non_manifold)
    spacing = knot_spacing(vertices, faces)
    out = []
    for run in runs:
        out.extend(_split_at_corners(np.asarray(run, dtype=np.int64), vertices, spacing))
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


def _labels_per_vertex(faces: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """(n,) how many panels every vertex touches."""
    n_labels = int(labels.max()) + 1 if len(labels) else 1
    keys = np.unique(faces.reshape(-1) * n_labels + np.repeat(labels, 3))
    return np.bincount(keys // n_labels, minlength=n)


def knot_spacing(vertices: np.ndarray, faces: np.ndarray) -> float:
    """The truing splines' knot spacing: KNOT_SPACING of the garment's size, and at
    least MIN_KNOT_EDGES median edge lengths on a coarse mesh."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    area = 0.5 * float(np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())
    edge = float(np.median(np.linalg.norm(v[f[:, 1]] - v[f[:, 0]], axis=1))) if len(f) else 0.0
    return max(KNOT_SPACING * float(np.sqrt(area)), MIN_KNOT_EDGES * edge)


def _split_at_corners(run: np.ndarray, vertices: np.ndarray, spacing: float) -> list[np.ndarray]:
    """``run`` cut at its corners: turns of more than CORNER_ANGLE between the chords
    one knot spacing before and after a vertex (a local maximum of that turn)."""
    if len(run) < 5:
        return [run]
    P = np.asarray(vertices, dtype=np.float64)[run]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    half = spacing
    back = np.searchsorted(arc, arc - half, side="right") - 1
    ahead = np.searchsorted(arc, arc + half, side="left")
    inner = np.arange(1, len(run) - 1)
    inner = inner[(back[inner] >= 0) & (ahead[inner] <= len(run) - 1)]
    if len(inner) == 0:
        return [run]
    a = P[inner] - P[np.maximum(back[inner], 0)]
    b = P[np.minimum(ahead[inner], len(run) - 1)] - P[inner]
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    turn = np.arccos(np.clip(cos, -1.0, 1.0))
    cuts = []
    for k in np.flatnonzero(turn > CORNER_ANGLE):
        i = inner[k]
        window = (arc >= arc[i] - half) & (arc <= arc[i] + half)
        near = np.isin(inner, np.flatnonzero(window))
        if turn[k] >= turn[near].max() and (not cuts or arc[i] - arc[cuts[-1]] > half):
            cuts.append(int(i))
    bounds = [0, *cuts, len(run) - 1]
    return [run[s : e + 1] for s, e in zip(bounds[:-1], bounds[1:], strict=True)]


def boundary_turns(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(n,) radians: how far a panel boundary turns within the surface at each vertex.

    The turn is intrinsic, pi minus the sum of the triangle angles at the vertex in
    the panel of lower label (so its sign is the same along a boundary between two
    panels; on the mesh's own edge, in its one panel), and 0 off the boundaries and
    at junctions.  A
    seam that bends with the cloth (a fold, a gather) does not turn; a cut through the
    triangles zigzags, turning one way and back with every edge or two.
    """
    faces = np.asarray(faces, dtype=np.int64)
    labels = np.asarray(labels, dtype=np.int64)
    n = len(vertices)
    p = np.asarray(vertices, dtype=np.float64)[faces]
    angles = np.empty(faces.shape)
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        angles[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
    n_labels = int(labels.max()) + 1 if len(labels) else 1
    key = faces.reshape(-1) * n_labels + np.repeat(labels, 3)
    keys, inverse = np.unique(key, return_inverse=True)
    sums = np.bincount(inverse, weights=angles.reshape(-1))
    vertex = keys // n_labels
    count = np.bincount(vertex, minlength=n)
    first = np.searchsorted(vertex, np.arange(n))  # each vertex's panel of lowest label
    topo = edge_topology(faces)
    rim = np.zeros(n, dtype=bool)
    rim[topo.edges[topo.face_count == 1].reshape(-1)] = True
    odd = np.zeros(n, dtype=bool)
    odd[topo.edges[topo.face_count > 2].reshape(-1)] = True
    out = np.zeros(n)
    two = np.flatnonzero((count == 2) & ~rim & ~odd)
    out[two] = np.pi - sums[first[two]]
    one = np.flatnonzero((count == 1) & rim & ~odd)  # the mesh's own edge inside one panel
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

    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    spacing = knot_spacing(V, F)
    normal = np.zeros_like(V)
    np.add.at(normal, F.reshape(-1), np.repeat(_normals(V, F), 3, axis=0))
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    turns = boundary_turns(V, F, labels)
    target = V.copy()
    moved = np.zeros(len(V), dtype=bool)
    for run in boundary_runs(V, F, labels):
        inner = run[1:-1]
        rough = _zigzag(turns[run])
        if len(run) < 4 or not rough[1:-1].any():
            continue
        # Only the move across the boundary within the surface counts: a zigzag of the
        # cut through the triangles lies in the surface, while a gathered or folded seam
        # bends with the surface (along its normal) and is the cloth's true edge.
        tangent = V[run[2:]] - V[run[:-2]]
        across = np.cross(normal[inner], tangent)
        across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-300)
        delta = _smooth_run(V[run], spacing)[1:-1] - V[inner]
        target[inner] = V[inner] + np.einsum("ij,ij->i", delta, across)[:, None] * across
        moved[inner] = rough[1:-1]
    ids = np.flatnonzero(moved)
    if len(ids) == 0:
        return V.copy()
    topo = edge_topology(F)
    edges = topo.edges
    _, _, on_surface = igl.point_mesh_squared_distance(target[ids], V, F)
    # On the mesh's own edge there is no surface beyond: those vertices move in their
    # tangent plane (the moves are a fraction of an edge).
    rim = np.zeros(len(V), dtype=bool)
    rim[edges[topo.face_count == 1].reshape(-1)] = True
    on_surface[rim[ids]] = target[ids[rim[ids]]]
    n = len(V)
    adjacency = sp.coo_matrix((np.ones(2 * len(edges)), (edges.reshape(-1), edges[:, ::-1].reshape(-1))), shape=(n, n))
    adjacency = adjacency.tocsr()
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    # Mean length of the edges around every vertex bounds its move.
    length = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    around = np.bincount(edges.reshape(-1), weights=np.repeat(length, 2), minlength=n) / np.maximum(degree, 1)
    step = np.zeros_like(V)
    step[ids] = on_surface - V[ids]
    step[ids[np.linalg.norm(step[ids], axis=1) > MAX_MOVE * around[ids]]] = 0.0
    step += _relax_step(V, F, adjacency, degree, step, np.asarray(labels))
    n0 = _normals(V, F)
    a0 = np.linalg.norm(n0, axis=1)
    scale = np.ones(n)
    for _ in range(HALVINGS):
        W = V + scale[:, None] * step
        n1 = _normals(W, F)
        a1 = np.linalg.norm(n1, axis=1)
        bad = (np.einsum("ij,ij->i", n1, n0) < 0.3 * a1 * a0) | (a1 < 0.05 * a0)
        if not bad.any():
            return W
        scale[np.unique(F[bad].reshape(-1))] *= 0.5
    scale[np.unique(F[bad].reshape(-1))] = 0.0
    return V + scale[:, None] * step


def _relax_step(V, F, adjacency, degree, step, labels) -> np.ndarray:
    """Moves of the interior vertices near the moved boundary vertices that keep their
    triangles in shape: the boundary's moves ``step`` spread over RELAX_RINGS rings
    (RELAX_ROUNDS of neighbour averaging of the moves, the boundaries held), each
    vertex then projected back onto the surface.  Without them a zigzag's tip could
    not move onto the line: its neighbours' triangles would fold.  Averaging the
    moves rather than the positions leaves the mesh untouched where nothing moved."""
    import igl

    topo = edge_topology(F)
    ef = _edge_faces(topo, len(F))
    two = topo.face_count == 2
    cut = two & (labels[ef[:, 0]] != labels[np.maximum(ef[:, 1], 0)])
    pinned = np.zeros(len(V), dtype=bool)
    pinned[topo.edges[cut | ~two].reshape(-1)] = True  # every boundary keeps its own move
    near = np.linalg.norm(step, axis=1) > 0
    for _ in range(RELAX_RINGS):
        near |= (adjacency @ near.astype(np.float64)) > 0
    free = np.flatnonzero(near & ~pinned)
    out = np.zeros_like(V)
    if len(free) == 0:
        return out
    D = step.copy()
    for _ in range(RELAX_ROUNDS):
        D[free] = (adjacency[free] @ D) / degree[free, None]
    out[free] = igl.point_mesh_squared_distance(V[free] + D[free], V, F)[2] - V[free]
    return out


def true_seams(garment, labels: np.ndarray | None = None):
    """``garment`` with its panel boundaries trued (``labels`` default: its own)."""
    labels = garment.labels if labels is None else labels
    return garment.replace(vertices=true_vertices(garment.vertices, garment.faces, labels))

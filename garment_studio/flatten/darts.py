"""Opening darts: a welded dart cut open so the flattened piece shows its wedge.

A dart is two edges of one panel sewn together; on the draped mesh they are
welded into one line of mesh edges that runs from the panel's outline (the
dart's mouth, one vertex in 3D) into the cloth and ends at the dart's point.
Flattened as it is, the piece has no wedge there, and the cloth around the
point is stretched to make up for it.  The template says where darts are (the
mouth is the corner between the segments on either side of the dart); here
the line is found on the mesh and the panel is cut along it, so the solver
opens the wedge where the cloth wants it.

The dart's point concentrates the missing angle: the angles of the triangles
around it sum to 2 pi less the dart's angle (3-14 degrees at the corpus's darts
found), and the welded line runs straight on.  A template dart whose line ends
in no such point is not on this garment, and the panel stays closed there.

Measured on the corpus with its true labels (the true patterns tell which mesh
vertices lie on a dart): of the 52 template darts on the nine garments that have
darts, 37 are found, every one on a true dart line; of the 16 template darts on
the two garments without (shirt_mean, tshirt_2004_003), none.  Whether a dart
found stays open is the solver's decision (solver.DART_MIN_OPENING).
"""

from __future__ import annotations

import numpy as np

# A dart's line turns by at most this much from one mesh edge to the next.
MAX_TURN = np.deg2rad(50.0)
# The walk along the dart's line goes at most this many times the template's
# dart length (scaled to the panel) into the panel.
REACH = 1.6
# The point is the vertex along the line missing the most angle; below this
# the template's dart is taken to be absent from the garment.
MIN_DEFICIT = np.deg2rad(2.5)
# The PSG's corner may be a vertex or two off the mesh's dart mouth: the line may
# start this many outline vertices either side of it.
MOUTH_REACH = 2
# A line is a dart's when it is at least MIN_LENGTH of the template's dart long
# and its edges turn by a median STRAIGHT_TURN at most.  The corpus's welded darts
# found: 0.49-1.40 of the template's length, median turns 1.3-6.2 degrees; the
# lines that were found on cloth without a dart before this rule: 11-21 degrees.
# (A welded line may kink: dress_2001_003's turns by 46 degrees at one vertex.)
MIN_LENGTH = 0.4
STRAIGHT_TURN = np.deg2rad(8.0)


def angle_deficit(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n,) radians: 2 pi less the sum of the triangle angles at each vertex
    (meaningful at interior vertices: the concentrated Gaussian curvature)."""
    V, F = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    total = np.zeros(len(V))
    for k in range(3):
        a, b, c = V[F[:, k]], V[F[:, (k + 1) % 3]], V[F[:, (k + 2) % 3]]
        u, w = b - a, c - a
        angle = np.arctan2(np.linalg.norm(np.cross(u, w), axis=1), np.einsum("ij,ij->i", u, w))
        total += np.bincount(F[:, k], weights=angle, minlength=len(V))
    return 2.0 * np.pi - total


def _neighbours(faces: np.ndarray, n: int) -> list[np.ndarray]:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    both = np.concatenate([e, e[:, ::-1]])
    order = np.argsort(both[:, 0], kind="stable")
    both = both[order]
    starts = np.searchsorted(both[:, 0], np.arange(n + 1))
    return [both[starts[i] : starts[i + 1], 1] for i in range(n)]


def _walk(V, neighbours, on_outline, start: int, first: int, max_length: float) -> list[int]:
    """Vertices from ``start`` through ``first`` on along the straightest continuation."""
    path = [start, first]
    direction = V[first] - V[start]
    length = float(np.linalg.norm(direction))
    direction = direction / max(length, 1e-300)
    while length < max_length:
        v = path[-1]
        cand = np.array([w for w in neighbours[v] if not on_outline[w] and w not in path], dtype=np.int64)
        if not len(cand):
            break
        step = V[cand] - V[v]
        dist = np.linalg.norm(step, axis=1)
        cos = step @ direction / np.maximum(dist, 1e-300)
        best = int(np.argmax(cos))
        if cos[best] < np.cos(MAX_TURN):
            break
        path.append(int(cand[best]))
        direction = step[best] / max(dist[best], 1e-300)
        length += float(dist[best])
    return path


def _median_turn(points: np.ndarray) -> float:
    step = np.diff(points, axis=0)
    step /= np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-300)
    if len(step) < 2:
        return 0.0
    return float(np.median(np.arccos(np.clip(np.einsum("ij,ij->i", step[1:], step[:-1]), -1.0, 1.0))))


def dart_line(vertices, faces, outline: np.ndarray, mouth: int, length: float) -> np.ndarray | None:
    """Local vertex ids from the dart's mouth to its point, or None where no dart is found.

    ``outline``: the panel's outer boundary loop (local ids, in order); ``mouth``:
    its vertex where the template puts the dart; ``length``: the template's dart
    length scaled to the panel (mesh units).  From the outline vertices within
    MOUTH_REACH of the mouth, along every mesh edge into the panel, a line goes
    on along the edge that continues it most straightly (turning at most
    MAX_TURN, through interior vertices only, up to REACH times ``length``) and
    ends at the vertex along it, past MIN_LENGTH of ``length``, missing the most
    angle.  A welded dart's line runs straight on (its edges turn by a median
    STRAIGHT_TURN at most); of those lines the one whose point misses the most,
    if at least MIN_DEFICIT, is the dart's.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    outline = np.asarray(outline, dtype=np.int64)
    where = np.flatnonzero(outline == mouth)
    if len(where) != 1 or len(outline) < 3 or not length > 0:
        return None
    i = int(where[0])
    on_outline = np.zeros(len(V), dtype=bool)
    on_outline[outline] = True
    neighbours = _neighbours(F, len(V))
    deficit = angle_deficit(V, F)
    best_line, best_deficit = None, MIN_DEFICIT
    for k in range(-MOUTH_REACH, MOUTH_REACH + 1):
        start = int(outline[(i + k) % len(outline)])
        for first in neighbours[start]:
            if on_outline[first]:
                continue
            path = np.asarray(_walk(V, neighbours, on_outline, start, int(first), REACH * length))
            run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(V[path], axis=0), axis=1))])
            far = np.flatnonzero(run >= MIN_LENGTH * length)
            if not len(far):
                continue
            end = int(far[np.argmax(deficit[path[far]])])
            if deficit[path[end]] >= best_deficit and _median_turn(V[path[: end + 1]]) <= STRAIGHT_TURN:
                best_line, best_deficit = path[: end + 1], deficit[path[end]]
    return best_line


def cut_open(faces: np.ndarray, n_vertices: int, line: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Faces with the mesh cut along ``line`` (mouth first, point last).

    Every vertex of the line but the point gets a copy (ids ``n_vertices`` on, in
    line order), which the faces on the line's right-hand side (as the faces'
    winding sees it) use instead.  Returns (faces, copied vertex ids).
    """
    F = np.asarray(faces, dtype=np.int64).copy()
    line = np.asarray(line, dtype=np.int64)
    cut_vertices = line[:-1]
    on_cut = np.zeros(n_vertices, dtype=bool)
    on_cut[cut_vertices] = True
    cut_edges = {(int(a), int(b)) for a, b in zip(line[:-1], line[1:])}
    cut_edges |= {(b, a) for a, b in cut_edges}
    # Faces around the copied vertices, joined across every edge at such a vertex
    # that is not on the line: the fan of each splits into the line's two sides.
    touching = np.flatnonzero(on_cut[F].any(axis=1))
    parent = {int(f): int(f) for f in touching}

    def find(f):
        while parent[f] != f:
            parent[f] = parent[parent[f]]
            f = parent[f]
        return f

    by_edge: dict[tuple[int, int], int] = {}
    right = set()
    for f in touching:
        for k in range(3):
            a, b = int(F[f, k]), int(F[f, (k + 1) % 3])
            if (a, b) in cut_edges:
                # The line runs mouth -> point; a face that holds the edge in the
                # opposite order lies on its right.
                if list(line).index(a) > list(line).index(b):
                    right.add(int(f))
                continue
            if not (on_cut[a] or on_cut[b]):
                continue
            key = (min(a, b), max(a, b))
            other = by_edge.setdefault(key, int(f))
            if other != f:
                parent[find(int(f))] = find(other)
    right_roots = {find(f) for f in right}
    copy = np.full(n_vertices, -1, dtype=np.int64)
    copy[cut_vertices] = n_vertices + np.arange(len(cut_vertices))
    for f in touching:
        if find(int(f)) in right_roots:
            row = F[f]
            F[f] = np.where(on_cut[row], copy[row], row)
    return F, copy[cut_vertices]


def _boundary_pairs(faces: np.ndarray) -> set[tuple[int, int]]:
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(e, axis=0, return_counts=True)
    return {(int(a), int(b)) for a, b in uniq[count == 1]}


def _move_corner(before: np.ndarray, after: np.ndarray, start: int):
    """The two segments meeting at a corner, the corner moved to ``start``, a vertex of
    one of them (the dart's line leaves the outline a vertex or two from the corner)."""
    if before[-1] == start:
        return before, after
    hit = np.flatnonzero(before == start)
    if len(hit):
        k = int(hit[-1])
        return before[: k + 1], np.concatenate([before[k:-1], after])
    hit = np.flatnonzero(after == start)
    if len(hit):
        k = int(hit[0])
        return np.concatenate([before, after[1 : k + 1]]), after[k:]
    return None


def open_darts(V3: np.ndarray, faces: np.ndarray, segment_ids: dict, darts: list) -> tuple:
    """A panel's mesh cut open along its darts' lines.

    ``V3`` (k, 3) mm and ``faces`` are the panel's; ``segment_ids`` maps each
    outline segment's name to its local vertex ids (in outline order); ``darts``
    lists ``(mouth, (first_leg, second_leg), length_mm)``: the local vertex where
    the template puts the dart, the names of its two legs in outline order and its
    length scaled to the panel.  Returns ``(faces, copied, segment_ids, legs,
    missing)``: the cut faces; for every new vertex (ids k on) the local vertex
    it copies; the outline segments with the corners at the darts' mouths moved to
    the mesh's mouth vertex and each side's copy; for every dart opened, its two
    legs as ``(name, local ids)``, the first from the mouth to the point, the
    second back; and the leg names of the darts not found on the mesh.
    """
    from garment_studio.mesh.topology import boundary_loops

    F = np.asarray(faces, dtype=np.int64)
    n = len(V3)
    segment_ids = {k: np.asarray(v, dtype=np.int64) for k, v in segment_ids.items()}
    source = np.arange(n)  # the local vertex every vertex of the cut mesh copies
    legs: list[tuple[tuple[str, np.ndarray], tuple[str, np.ndarray]]] = []
    missing = []
    for mouth, (first, second), length in darts:
        ends = [k for k, v in segment_ids.items() if len(v) >= 2 and v[-1] == mouth]
        starts = [k for k, v in segment_ids.items() if len(v) >= 2 and v[0] == mouth]
        loops = boundary_loops(F)
        line = None
        if len(ends) == 1 and len(starts) == 1 and length:
            line = dart_line(V3[source], F, loops[0], mouth, length)
        moved = None if line is None else _move_corner(segment_ids[ends[0]], segment_ids[starts[0]], int(line[0]))
        if moved is None or min(len(moved[0]), len(moved[1])) < 2:
            missing.append((first, second))
            continue
        before, after = moved
        F, copies = cut_open(F, len(source), line)
        source = np.concatenate([source, source[line[:-1]]])
        rim = _boundary_pairs(F)
        q = int(before[-2])
        before_on_copy = (min(q, int(copies[0])), max(q, int(copies[0]))) in rim
        own, other = (copies, line[:-1]) if before_on_copy else (line[:-1], copies)
        before = np.concatenate([before[:-1], own[:1]])
        after = np.concatenate([other[:1], after[1:]])
        segment_ids[ends[0]], segment_ids[starts[0]] = before, after
        legs.append(((first, np.concatenate([own, line[-1:]])), (second, np.concatenate([line[-1:], other[::-1]]))))
    return F, source[n:], segment_ids, legs, missing

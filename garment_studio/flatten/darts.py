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
vertices lie on a dart): of the 68 darts the templates name, 41 are found, and none
of the 16 on the two garments that have no darts (shirt_mean, tshirt_2004_003);
with the darts no template names (free_dart_lines), 61 lines on the 11 garments
with darts and none on the other 17.  Whether a dart found stays open is the
solver's decision (solver.DART_MIN_OPENING): 29 do, 28 of them exactly on a true
dart's line (dress_2002_004's right front one runs a vertex, 19 mm, past its point).
"""

from __future__ import annotations

from dataclasses import dataclass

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
# ... and its point lacks at least this share of the angle missing or in excess
# around it (see _concentration): 0.17-0.51 at the template darts found on the
# corpus meshes; 0.01 at the one found on an isotropic remesh of a garment without
# darts (tshirt_2004_003), whose remesher's lattice offers straight lines anywhere.
CONCENTRATION = 0.1
# Darts the template does not name (free_dart_lines) need more evidence, as nothing
# says where to look.  Corpus, true labels, from the points lacking 4 degrees or more:
# lines on true darts are 101-217 mm and 17-38 % of their panel's diameter long and
# turn by a median 0.7-8.0 degrees; the 14 lines on cloth without a dart were 39-80
# mm long or 9-16 % of the diameter, but for two that turned by 6.9 and 7.9 degrees.
FREE_MIN_DEFICIT = np.deg2rad(4.0)
FREE_MIN_LENGTH_MM = 90.0
FREE_MIN_SHARE = 0.15
FREE_STRAIGHT_TURN = np.deg2rad(6.5)
# A welded dart leaves a cone point: the vertex lacks more angle than its two rings
# of neighbours lack or carry in excess together (see _concentration: 0.35-0.59 at
# the corpus's points of darts the template does not name).  An isotropic remesh
# smears it (0.01-0.22 at the points of the straight lattice lines it offers on the
# remeshed skirt_2003_002 and tshirt_101_001, which have no dart there).
FREE_CONCENTRATION = 0.3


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


def _edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e, 2) the mesh's undirected edges (smaller id first) and (e,) how many faces hold each."""
    F = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    n = int(F.max()) + 1 if len(F) else 1
    key, count = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    return np.stack([key // n, key % n], axis=1), count


def _neighbours(faces: np.ndarray, n: int) -> list[list[int]]:
    e, _ = _edges(faces)
    both = np.concatenate([e, e[:, ::-1]])
    both = both[np.argsort(both[:, 0], kind="stable")]
    starts = np.searchsorted(both[:, 0], np.arange(n + 1))
    other = both[:, 1].tolist()
    return [other[starts[i] : starts[i + 1]] for i in range(n)]


def _walk(V, neighbours, on_outline, start: int, first: int, max_length: float, to_outline: bool = False) -> list[int]:
    """Vertices from ``start`` through ``first`` on along the straightest continuation,
    through interior vertices only; with ``to_outline`` the walk may step onto the
    outline, and ends there."""
    path = [start, first]
    seen = {start, first}
    direction = V[first] - V[start]
    length = float(np.sqrt(direction @ direction))
    direction = direction / max(length, 1e-300)
    min_cos = np.cos(MAX_TURN)
    while length < max_length and not (to_outline and on_outline[path[-1]]):
        v = path[-1]
        cand = [w for w in neighbours[v] if w not in seen and (to_outline or not on_outline[w])]
        if not cand:
            break
        step = V[cand] - V[v]
        dist = np.sqrt(np.einsum("ij,ij->i", step, step))
        cos = step @ direction / np.maximum(dist, 1e-300)
        best = int(np.argmax(cos))
        if cos[best] < min_cos:
            break
        path.append(cand[best])
        seen.add(cand[best])
        direction = step[best] / max(dist[best], 1e-300)
        length += float(dist[best])
    return path


def _median_turn(points: np.ndarray) -> float:
    step = np.diff(points, axis=0)
    step /= np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-300)
    if len(step) < 2:
        return 0.0
    return float(np.median(np.arccos(np.clip(np.einsum("ij,ij->i", step[1:], step[:-1]), -1.0, 1.0))))


def dart_line(vertices, faces, outline: np.ndarray, mouth: int, length: float, starts=None) -> np.ndarray | None:
    """Local vertex ids from the dart's mouth to its point, or None where no dart is found.

    ``outline``: the panel's outer boundary loop (local ids, in order); ``mouth``:
    its vertex where the template puts the dart; ``length``: the template's dart
    length scaled to the panel (mesh units).  From the outline vertices within
    MOUTH_REACH of the mouth (or ``starts``), along every mesh edge into the panel, a line goes
    on along the edge that continues it most straightly (turning at most
    MAX_TURN, through interior vertices only, up to REACH times ``length``) and
    ends at the vertex along it, past MIN_LENGTH of ``length``, missing the most
    angle.  A welded dart's line runs straight on (its edges turn by a median
    STRAIGHT_TURN at most) to a point where the missing angle concentrates
    (CONCENTRATION); of those lines the one whose point misses the most, if at
    least MIN_DEFICIT, is the dart's.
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
    if starts is None:
        starts = [int(outline[(i + k) % len(outline)]) for k in range(-MOUTH_REACH, MOUTH_REACH + 1)]
    for start in starts:
        for first in neighbours[start]:
            if on_outline[first]:
                continue
            path = np.asarray(_walk(V, neighbours, on_outline, start, int(first), REACH * length))
            run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(V[path], axis=0), axis=1))])
            far = np.flatnonzero(run >= MIN_LENGTH * length)
            if not len(far):
                continue
            end = int(far[np.argmax(deficit[path[far]])])
            if (
                deficit[path[end]] >= best_deficit
                and _median_turn(V[path[: end + 1]]) <= STRAIGHT_TURN
                and _concentration(deficit, neighbours, int(path[end])) >= CONCENTRATION
            ):
                best_line, best_deficit = path[: end + 1], deficit[path[end]]
    return best_line


def _concentration(deficit: np.ndarray, neighbours, v: int) -> float:
    """The share of the angle missing or in excess around ``v`` (it and its two rings of
    neighbours) that ``v`` itself lacks: near 1 at a cone point."""
    ring = set(neighbours[v])
    for w in list(ring):
        ring.update(neighbours[w])
    ring.discard(v)
    around = float(np.abs(deficit[list(ring)]).sum())
    return float(deficit[v]) / max(float(deficit[v]) + around, 1e-300)


def free_dart_lines(V3: np.ndarray, faces: np.ndarray, outline: np.ndarray, skip=()) -> list[np.ndarray]:
    """Mouth-first local vertex ids of the welded darts the template does not name.

    ``V3`` in mm.  From every interior vertex that lacks at least FREE_MIN_DEFICIT
    of angle, concentrated there (FREE_CONCENTRATION; not in ``skip``), along every mesh edge, a line goes on as straight as
    it can (see :func:`dart_line`) until it reaches ``outline``; it is a dart's when
    it runs straighter than FREE_STRAIGHT_TURN, is at least FREE_MIN_LENGTH_MM and
    FREE_MIN_SHARE of the panel's diameter long, and no vertex along it lacks more
    angle than its point.  Lines are taken from the point lacking most angle on;
    one that meets a line already taken, or its mouth, is left out.
    """
    V = np.asarray(V3, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    rim = np.zeros(len(V), dtype=bool)
    edges, count = _edges(F)
    rim[edges[count == 1].reshape(-1)] = True
    on_outline = np.zeros(len(V), dtype=bool)
    on_outline[np.asarray(outline, dtype=np.int64)] = True
    deficit = angle_deficit(V, F)
    diameter = float(np.linalg.norm(np.ptp(V, axis=0))) if len(V) else 0.0
    min_length = max(FREE_MIN_LENGTH_MM, FREE_MIN_SHARE * diameter)
    points = np.flatnonzero(~rim & (deficit >= FREE_MIN_DEFICIT))
    skip = set(skip)
    points = [int(v) for v in points[np.argsort(-deficit[points], kind="stable")] if int(v) not in skip]
    if not points:
        return []
    neighbours = _neighbours(F, len(V))
    points = [v for v in points if _concentration(deficit, neighbours, v) >= FREE_CONCENTRATION]
    used = np.zeros(len(V), dtype=bool)
    lines = []
    for point in points:
        if used[point]:
            continue
        best = None
        for first in neighbours[point]:
            path = np.asarray(_walk(V, neighbours, rim, point, int(first), 0.5 * diameter, to_outline=True))
            if not on_outline[path[-1]] or used[path].any():
                continue
            length = float(np.linalg.norm(np.diff(V[path], axis=0), axis=1).sum())
            if (
                length >= min_length
                and _median_turn(V[path]) <= FREE_STRAIGHT_TURN
                and deficit[path[1:-1]].max(initial=-np.inf) <= deficit[point]
                and (best is None or len(path) > len(best))
            ):
                best = path
        if best is not None:
            used[best] = True
            lines.append(best[::-1].copy())
    return lines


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


def _insert_after(d: dict, key, new_key, value) -> dict:
    out = {}
    for k, v in d.items():
        out[k] = v
        if k == key:
            out[new_key] = value
    return out


def unique_part_name(name: str, taken) -> str:
    """``name.2`` (or the first ``name.k`` not in ``taken``): a part of segment ``name``."""
    k = 2
    while f"{name}.{k}" in taken:
        k += 1
    return f"{name}.{k}"


@dataclass
class PanelCut:
    """A panel's mesh cut open along its darts (see :func:`open_darts`)."""

    faces: np.ndarray  # the cut faces
    copied: np.ndarray  # for every new vertex (local ids k on), the local vertex it copies
    segments: dict  # outline segment name -> local ids, in outline order
    parents: dict  # segment cut in two at a dart's mouth: its second part's name -> the segment's
    darts: list  # per dart opened: ((first leg, ids), (second leg, ids)), mouth to point and back
    points: list  # per dart opened: its point's local id
    missing: list  # the template's darts not found: (leg names, "corner" or "line"), see open_darts


def open_darts(
    V3: np.ndarray, faces: np.ndarray, segment_ids: dict, darts: list, only=None, find_more=True
) -> PanelCut:
    """A panel's mesh cut open along its darts' lines.

    ``V3`` (k, 3) mm and ``faces`` are the panel's; ``segment_ids`` maps each
    outline segment's name to its local vertex ids (in outline order); ``darts``
    lists the template's as ``(mouth, (first_leg, second_leg), length_mm)``: the
    local vertex where the template puts the dart, the names of its two legs in
    outline order and its length scaled to the panel.  With ``find_more`` the
    darts the template does not name are looked for too (:func:`free_dart_lines`);
    their legs are named ``dartN.1`` and ``dartN.2``, and a segment whose inside
    such a dart's mouth falls on is cut in two there.  With ``only`` (local ids),
    only the darts ending at those points open: the others stay welded.  The
    corners at a template dart's mouth move to the mesh's mouth vertex; every
    segment ends on the copy of the mouth on its side.  A template dart is missing
    for want of a ``"corner"`` (no two segments meet at its mouth: merged there) or
    of a ``"line"`` (no welded line from there).
    """
    from garment_studio.mesh.topology import boundary_loops

    F = np.asarray(faces, dtype=np.int64)
    n = len(V3)
    only = None if only is None else {int(v) for v in only}
    segments = {k: np.asarray(v, dtype=np.int64) for k, v in segment_ids.items()}
    source = np.arange(n)  # the local vertex every vertex of the cut mesh copies
    cut = PanelCut(F, source[n:], segments, {}, [], [], [])

    def ending(mouth):
        ends = [k for k, v in cut.segments.items() if len(v) >= 2 and v[-1] == mouth]
        starts = [k for k, v in cut.segments.items() if len(v) >= 2 and v[0] == mouth]
        return (ends[0], starts[0]) if len(ends) == 1 and len(starts) == 1 else None

    def open_line(line, before_name, after_name, names) -> bool:
        nonlocal F, source
        before, after = cut.segments[before_name], cut.segments[after_name]
        cut_faces, copies = cut_open(F, len(source), line)
        # A clean cut adds both sides of the line to the outline; a line that hooks
        # round so that its sides meet again leaves the mesh as it was.
        if len(boundary_loops(cut_faces)[0]) != len(boundary_loops(F)[0]) + 2 * (len(line) - 1):
            return False
        F = cut_faces
        source = np.concatenate([source, source[line[:-1]]])
        q = int(before[-2])
        # The segment before runs along the outline into the mouth: on the side whose
        # copy of the mouth shares an outline edge (one face) with its last vertex but one.
        before_on_copy = int(np.count_nonzero((F == q).any(axis=1) & (F == copies[0]).any(axis=1))) == 1
        own, other = (copies, line[:-1]) if before_on_copy else (line[:-1], copies)
        if before_name == after_name:  # the whole outline is one segment: it now runs from copy to copy
            cut.segments[before_name] = np.concatenate([other[:1], before[1:-1], own[:1]])
        else:
            cut.segments[before_name] = np.concatenate([before[:-1], own[:1]])
            cut.segments[after_name] = np.concatenate([other[:1], after[1:]])
        cut.darts.append(
            ((names[0], np.concatenate([own, line[-1:]])), (names[1], np.concatenate([line[-1:], other[::-1]])))
        )
        cut.points.append(int(line[-1]))
        return True

    for mouth, names, length in darts:
        around = ending(mouth)
        line = None
        if around is not None and length:
            # Starts within MOUTH_REACH of the mouth, on the two segments meeting there
            # but short of their far corners (another dart's mouth may be one).
            before, after = cut.segments[around[0]], cut.segments[around[1]]
            starts = [int(v) for v in before[1:][-MOUTH_REACH - 1 :]] + [int(v) for v in after[1:-1][:MOUTH_REACH]]
            line = dart_line(V3[source], F, boundary_loops(F)[0], mouth, length, starts=starts)
        moved = None if line is None else _move_corner(cut.segments[around[0]], cut.segments[around[1]], int(line[0]))
        if around is None:
            cut.missing.append((tuple(names), "corner"))
        elif moved is None or min(len(moved[0]), len(moved[1])) < 2:
            cut.missing.append((tuple(names), "line"))
        elif only is None or int(line[-1]) in only:
            kept = cut.segments[around[0]], cut.segments[around[1]]
            cut.segments[around[0]], cut.segments[around[1]] = moved
            if not open_line(line, around[0], around[1], names):
                cut.segments[around[0]], cut.segments[around[1]] = kept
                cut.missing.append((tuple(names), "line"))
    if find_more:
        taken = set(cut.points)
        found = 0
        for line in free_dart_lines(V3[source], F, boundary_loops(F)[0], skip=taken):
            if int(line[-1]) in taken or (only is not None and int(line[-1]) not in only):
                continue
            mouth = int(line[0])
            around = ending(mouth)
            kept = dict(cut.segments), dict(cut.parents)
            if around is None:
                inside = [k for k, v in cut.segments.items() if mouth in v[1:-1]]
                if len(inside) != 1:
                    continue
                name = inside[0]
                ids = cut.segments[name]
                k = int(np.flatnonzero(ids == mouth)[0])
                second = unique_part_name(cut.parents.get(name, name), cut.segments)
                cut.segments[name] = ids[: k + 1]
                cut.segments = _insert_after(cut.segments, name, second, ids[k:])
                cut.parents[second] = cut.parents.get(name, name)
                around = (name, second)
            if open_line(line, around[0], around[1], (f"dart{found + 1}.1", f"dart{found + 1}.2")):
                found += 1
            else:
                cut.segments, cut.parents = kept
    cut.faces, cut.copied = F, source[n:]
    return cut

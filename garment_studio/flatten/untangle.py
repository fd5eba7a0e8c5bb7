"""Flip repair: make a flattened panel free of inverted triangles, touching only where it must.

The local/global solver (ARAP plus the anisotropic stretch term) minimises a
least-squares energy that has no barrier against inversion: on a crumpled drape
(skirt_1004_001's front panel: median dihedral angle 17 degrees, 1 % of edges
folded by more than 145 degrees) the optimum of that energy inverts a few
triangles beside a sharp fold, and libigl's ARAP does the same.  A cutting-room
pattern must have none, so after the solve:

1. The flipped (or collapsed) faces are grown by a few rings of faces into a
   repair region.  Every vertex of the region that touches a face outside it,
   and every outline vertex (held on its line or spline), keeps its place.
2. The free vertices get a Tutte embedding (each a convex combination of its
   neighbours: mean-value weights of the 3D one-ring, else uniform), which is
   flip-free when the fixed ring around them is a convex enough polygon; where
   it is not, the region grows and step 2 is tried again.
3. From that flip-free start, a few SLIM iterations (Rabinovich et al. 2017) of
   the symmetric Dirichlet energy, whose barrier keeps every face from
   collapsing, with a line search that never crosses an inversion
   (Smith and Schaefer 2015), bring the region back close to isometric.

Pure functions over arrays: ``uv`` (n, 2) and the draped ``V3`` (n, 3) in mm,
``faces`` (m, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from garment_studio.flatten.metrics import signed_areas

# A face whose pattern area is below this share of its 3D area counts as collapsed
# and is repaired with the flipped ones (a sliver is no better for a cutting room).
COLLAPSED_SHARE = 1e-3
# Rings of faces added around the bad faces at first, and per retry.
START_RINGS = 2
RING_STEP = 2
MAX_RINGS = 16
SLIM_ITERATIONS = 30


@dataclass(frozen=True)
class RepairReport:
    bad_before: int
    bad_after: int
    region_faces: int
    rings: int
    moved_mm: float  # largest vertex displacement


def bad_faces(uv: np.ndarray, faces: np.ndarray, area3: np.ndarray) -> np.ndarray:
    """(m,) bool: faces that are inverted or collapsed below COLLAPSED_SHARE of their 3D area."""
    a = signed_areas(uv, faces)
    return ~(a > COLLAPSED_SHARE * area3)


def _jacobians(X: np.ndarray, faces: np.ndarray, D: np.ndarray) -> np.ndarray:
    """(m, 2, 2) J[f, c, d]: derivative of pattern coordinate c along rest axis d."""
    return np.einsum("mkc,mkd->mcd", X[faces], D)


def _sym_dirichlet(J: np.ndarray, w: np.ndarray) -> float:
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    if np.any(det[w > 0] <= 0):
        return np.inf
    fro = np.sum(J**2, axis=(1, 2))
    safe = np.where(det > 0, det, 1.0)
    # ||J^-1||_F^2 = ||J||_F^2 / det^2 for a 2x2 matrix.
    return float(np.sum(w * (fro + fro / safe**2)))


def _max_step(X: np.ndarray, dX: np.ndarray, faces: np.ndarray) -> float:
    """Largest t with every face of ``X + t dX`` keeping its orientation (roots of the area quadratic)."""
    P, dP = X[faces], dX[faces]
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    d1, d2 = dP[:, 1] - dP[:, 0], dP[:, 2] - dP[:, 0]

    def cross(a, b):
        return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]

    c0 = cross(e1, e2)
    c1 = cross(e1, d2) + cross(d1, e2)
    c2 = cross(d1, d2)
    t = np.full(len(faces), np.inf)
    lin = np.abs(c2) < 1e-14 * np.maximum(np.abs(c0), 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        tl = -c0 / c1
        t = np.where(lin & (tl > 0), tl, t)
        disc = c1**2 - 4 * c2 * c0
        sq = np.sqrt(np.where(disc >= 0, disc, 0.0))
        for r in ((-c1 - sq) / (2 * c2), (-c1 + sq) / (2 * c2)):
            t = np.where(~lin & (disc >= 0) & (r > 0) & (r < t), r, t)
    return float(np.min(t)) if len(t) else np.inf


def _mean_value_weights(V3: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """(n, n) Floater's mean-value weights of the 3D one-rings: positive, and exact on a flat mesh."""
    from garment_studio.flatten.rotation_field import face_frames

    n = len(V3)
    Q, _ = face_frames(V3, faces)
    rows, cols, vals = [], [], []
    for k in range(3):
        i = faces[:, k]
        a = Q[:, (k + 1) % 3] - Q[:, k]
        b = Q[:, (k + 2) % 3] - Q[:, k]
        la, lb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(la * lb, 1e-300)
        t = np.tan(0.5 * np.arccos(np.clip(cos, -1.0, 1.0)))  # half the corner angle at i
        rows += [i, i]
        cols += [faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]]
        vals += [t / np.maximum(la, 1e-300), t / np.maximum(lb, 1e-300)]
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


def _tutte(X: np.ndarray, faces: np.ndarray, free: np.ndarray, weights: sp.csr_matrix | None = None) -> np.ndarray:
    """Free vertices at a convex combination of their neighbours (``weights``, else uniform), the rest fixed."""
    n = len(X)
    if weights is None:
        e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        e = np.unique(np.sort(e, axis=1), axis=0)
        A = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
        A = A + A.T
    else:
        A = weights
    L = sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A
    fi = np.flatnonzero(free)
    fx = np.flatnonzero(~free)
    Lff = L[fi][:, fi].tocsc()
    rhs = -(L[fi][:, fx] @ X[fx])
    out = X.copy()
    out[fi] = np.column_stack([spsolve(Lff, rhs[:, c]) for c in range(2)])
    return out


def _slim(X, faces, D, w, free, iterations):
    """SLIM iterations of the symmetric Dirichlet energy over the free vertices, flip-free."""
    n = len(X)
    fi = np.flatnonzero(free)
    col = -np.ones(n, dtype=np.int64)
    col[fi] = np.arange(len(fi))
    m = len(faces)
    E = _sym_dirichlet(_jacobians(X, faces, D), w)
    for _ in range(iterations):
        J = _jacobians(X, faces, D)
        U, s, Vt = np.linalg.svd(J)
        s = np.maximum(s, 1e-12)
        R = U @ Vt  # det J > 0, so U Vt is a rotation
        # SLIM's weights for f(s) = s^2 + s^-2: sqrt(f'(s) / (2 (s - 1))).
        ws = np.sqrt((s + 1) * (s**2 + 1) / s**3)
        W = np.einsum("mij,mj,mkj->mik", U, ws, U)
        target = W @ R  # (m, 2, 2) rows a, columns d
        # Rows (f, a, d): sum_c W[a, c] sum_k D[f, k, d] x[F[f, k], c] = target[f, a, d].
        coef = np.einsum("mac,mkd->madkc", W, D)  # (m, 2, 2, 3, 2)
        rows = np.broadcast_to(np.arange(4 * m).reshape(m, 2, 2, 1, 1), coef.shape)
        vert = np.broadcast_to(faces[:, None, None, :, None], coef.shape)
        c_ = np.broadcast_to(np.arange(2).reshape(1, 1, 1, 1, 2), coef.shape)
        sw = np.sqrt(np.repeat(w, 4))
        A = sp.csr_matrix((coef.reshape(-1), (rows.reshape(-1), (c_ * n + vert).reshape(-1))), shape=(4 * m, 2 * n))
        A = sp.diags(sw) @ A
        b = sw * target.reshape(-1)
        fcols = np.concatenate([fi, n + fi])
        xcols = np.setdiff1d(np.arange(2 * n), fcols)
        xall = X.T.reshape(-1)
        Af, Ax = A[:, fcols], A[:, xcols]
        rhs = Af.T @ (b - Ax @ xall[xcols])
        M = (Af.T @ Af).tocsc() + sp.identity(len(fcols), format="csc") * 1e-12 * (Af.multiply(Af)).sum()
        sol = spsolve(M, rhs)
        Xn = X.copy()
        Xn[fi, 0] = sol[: len(fi)]
        Xn[fi, 1] = sol[len(fi) :]
        dX = Xn - X
        t = min(1.0, 0.8 * _max_step(X, dX, faces))
        while t > 1e-8:
            En = _sym_dirichlet(_jacobians(X + t * dX, faces, D), w)
            if En < E:
                break
            t *= 0.5
        if t <= 1e-8:
            break
        X = X + t * dX
        done = (E - En) < 1e-6 * E
        E = En
        if done:
            break
    return X


def repair_flips(
    uv: np.ndarray,
    faces: np.ndarray,
    V3: np.ndarray,
    fixed: np.ndarray,
    iterations: int = SLIM_ITERATIONS,
) -> tuple[np.ndarray, RepairReport]:
    """``uv`` with its flipped and collapsed faces repaired, and what was done.

    Parameters
    ----------
    uv : (n, 2)
        The panel's layout (mm).
    faces : (m, 3)
    V3 : (n, 3)
        The panel's draped vertices (mm): the rest shape of every face.
    fixed : (n,) bool
        Vertices that must not move (the outline, held on its lines and splines).
    """
    from garment_studio.flatten.solver import _rest_frames

    # The solver's gradient coefficients into each face's 3D rest frame (the up axis is not needed).
    D, area3, _, ok = _rest_frames(V3, faces, np.array([0.0, 1.0, 0.0]))
    area3 = np.where(ok, area3, 0.0)
    uv = np.asarray(uv, dtype=np.float64)
    bad = bad_faces(uv, faces, area3)
    n_bad = int(bad.sum())
    if n_bad == 0:
        return uv, RepairReport(0, 0, 0, 0, 0.0)
    n = len(uv)
    m = len(faces)
    VF = sp.csr_matrix((np.ones(3 * m), (faces.reshape(-1), np.repeat(np.arange(m), 3))), shape=(n, m))
    FV = VF.T.tocsr()
    region = bad.copy()
    rings = 0
    best = (n_bad, uv, 0, 0)
    for target in range(START_RINGS, MAX_RINGS + 1, RING_STEP):
        while rings < target:
            verts = np.asarray(VF @ region.astype(np.float64)).ravel() > 0
            region = np.asarray(FV @ verts.astype(np.float64)).ravel() > 0
            rings += 1
        in_region = np.asarray(VF @ region.astype(np.float64)).ravel() > 0
        touches_outside = np.asarray(VF @ (~region).astype(np.float64)).ravel() > 0
        free = in_region & ~touches_outside & ~fixed
        if not free.any():
            continue
        rf = np.flatnonzero(region)
        # Work on the region alone: its faces and the vertices they use.
        used = np.unique(faces[rf])
        local = -np.ones(n, dtype=np.int64)
        local[used] = np.arange(len(used))
        Fr = local[faces[rf]]
        fr = free[used]
        # Mean-value weights of the 3D one-rings first: they reproduce a flat region
        # exactly, so they stay flip-free inside a curved band where the uniform
        # weights of Tutte's theorem (flip-free only inside a convex ring) fold it.
        for weights in (_mean_value_weights(V3[used], Fr), None):
            Xr = _tutte(uv[used], Fr, fr, weights)
            if not np.any(bad_faces(Xr, Fr, area3[rf])):
                break
        else:
            continue
        w = np.where(np.abs(D[rf]).sum(axis=(1, 2)) > 0, area3[rf], 0.0)
        Xr = _slim(Xr, Fr, D[rf], w, fr, iterations)
        out = uv.copy()
        out[used] = Xr
        left = int(bad_faces(out, faces, area3).sum())
        if left < best[0]:
            best = (left, out, int(region.sum()), rings)
        if left == 0:
            break
    left, out, size, used_rings = best
    moved = float(np.max(np.linalg.norm(out - uv, axis=1))) if left < n_bad else 0.0
    return out, RepairReport(n_bad, left, size, used_rings, moved)


# A ring opened by open_ring keeps a gap between its two ends of at least this angle
# (radians) and at least RING_GAP_MM at its inner edge: room for a 10 mm seam
# allowance on both ends and a cut between them (at 5 degrees, skirt_1004_001's tier
# had 11 mm there and the export bridged the gap, leaving its inner circle uncut).
RING_GAP = np.radians(5.0)
RING_GAP_MM = 40.0


def _circle_centre(points: np.ndarray) -> np.ndarray:
    """Centre of the least-squares circle through ``points`` (Kasa's algebraic fit)."""
    A = np.column_stack([2.0 * points, np.ones(len(points))])
    b = np.sum(points**2, axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    return sol[:2]


def _unwrapped_angles(uv: np.ndarray, edges: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(n,) angle of every vertex about ``centre``, continuous across the mesh's ``edges`` (e, 2).

    Valid on a piece that does not contain ``centre`` and is simply connected: then
    the angle has one continuous branch over it (the piece cannot wind round the
    centre without enclosing it).
    """
    from scipy.sparse.csgraph import breadth_first_order

    n = len(uv)
    raw = np.arctan2(uv[:, 1] - centre[1], uv[:, 0] - centre[0])
    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    graph = (graph + graph.T).tocsr()
    angle = raw.copy()
    seen = np.zeros(n, dtype=bool)
    for root in range(n):
        if seen[root]:
            continue
        order, parent = breadth_first_order(graph, root, directed=False)
        seen[order] = True
        for v in order[1:]:
            u = parent[v]
            # Each step turns by less than half a turn, so add the wrapped difference.
            angle[v] = angle[u] + (raw[v] - raw[u] + np.pi) % (2 * np.pi) - np.pi
    return angle


def open_ring(uv: np.ndarray, faces: np.ndarray, outer: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """A flattened ring-shaped piece (a circular flounce or tier) that closes past a full
    turn, opened to a full turn less a gap (RING_GAP, RING_GAP_MM): (uv, the angle it
    spanned, the angle it spans now; radians), or None when the piece does not wind
    round a centre by more than a turn.

    Every vertex keeps its distance from the ring's centre (the least-squares circle
    of the outline) and its angle about it is scaled by the same factor, so arcs
    about the centre stay arcs and lines through it stay lines; the piece is
    shortened round the ring by that factor.  The map turns no face over.
    """
    from garment_studio.mesh.topology import edge_topology

    uv = np.asarray(uv, dtype=np.float64)
    centre = _circle_centre(uv[outer])
    # The centre must lie outside the piece: the outline then does not wind round it.
    # (Inside it, the angle has no continuous branch, and its span means nothing.)
    turn = np.arctan2(*(uv[outer] - centre).T[::-1])
    winding = np.sum((np.diff(np.r_[turn, turn[:1]]) + np.pi) % (2 * np.pi) - np.pi) / (2 * np.pi)
    if abs(winding) > 0.5:
        return None
    edges = edge_topology(faces).edges
    angle = _unwrapped_angles(uv, edges, centre)
    if np.max(np.abs(angle[edges[:, 0]] - angle[edges[:, 1]])) > 0.5 * np.pi:
        return None  # an edge passes close by the centre: not a ring round it
    start, span = float(angle.min()), float(np.ptp(angle))
    if span <= 2 * np.pi:
        return None
    radius = np.linalg.norm(uv - centre, axis=1)
    target = 2 * np.pi - max(RING_GAP, RING_GAP_MM / max(float(radius.min()), 1e-9))
    if target <= np.pi:
        return None  # a ring so narrow inside would be more than half cut away
    new_angle = start + (angle - start) * (target / span)
    out = centre + radius[:, None] * np.column_stack([np.cos(new_angle), np.sin(new_angle)])
    return out, span, target


# Outline folds spanning at most this many outline vertices are local (a zig-zag of a
# boundary that cuts through the triangles of a remeshed or scanned garment); longer
# crossings are a piece lapping over itself, which moving a few vertices cannot mend.
LOCAL_FOLD_SPAN = 16
# ... and straightening one may take at most this many (median) outline edges off the
# outline's length: a longer fold is cloth lapping over (isotropic remeshes of the
# corpus: zig-zags 3-4 edges, a circle tier's ruffled hem looping 12-14).
LOCAL_FOLD_EDGES = 5.0


def local_folds(points: np.ndarray, max_span: int = LOCAL_FOLD_SPAN) -> list[tuple[int, int]]:
    """Where the closed outline ``points`` (b, 2) crosses itself locally.

    Returns ``(i, j)`` outline positions, ``0 <= i < b`` and ``j > i`` (``j`` may
    pass ``b``: positions wrap round), in order along the outline and not
    overlapping: edge ``i`` (from point ``i`` to ``i + 1``) and edge ``j`` cross, or
    the run lies between such crossings, with ``j - i <= max_span`` and the run
    shorter than half the outline; the points ``i + 1 .. j`` form the fold.
    """
    P = np.asarray(points, dtype=np.float64)
    b = len(P)
    if b < 6:
        return []
    A, B = P, np.roll(P, -1, axis=0)

    def orient(p, q, r):
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    hits = []
    # Offsets past half the outline would find the same crossings the other way round.
    for k in range(2, min(max_span, (b - 1) // 2) + 1):
        C, D = np.roll(A, -k, axis=0), np.roll(B, -k, axis=0)
        cross = (orient(A, B, C) * orient(A, B, D) < 0) & (orient(C, D, A) * orient(C, D, B) < 0)
        hits += [(int(i), int(i) + k) for i in np.flatnonzero(cross)]
    if not hits:
        return []
    # Merge overlapping runs along the ring, starting from a point no run covers.
    covered = np.zeros(b, dtype=bool)
    for i, j in hits:
        covered[np.arange(i, j + 2) % b] = True
    if covered.all():
        return []
    start = int(np.flatnonzero(~covered)[0])
    merged: list[list[int]] = []
    for i, j in sorted(((i - start) % b, (i - start) % b + j - i) for i, j in hits):
        if merged and i <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], j)
        else:
            merged.append([i, j])
    folds = [((i + start) % b, (i + start) % b + j - i) for i, j in merged]
    return sorted((i, j) for i, j in folds if j - i <= max_span and j - i + 2 <= b // 2)


def straighten_folds(uv: np.ndarray, outer: np.ndarray, folds: list[tuple[int, int]]) -> np.ndarray:
    """``uv`` with the outline points of every fold ``(i, j)`` (see :func:`local_folds`)
    moved onto the chord from outline point ``i`` to ``j + 1``, in their order along
    the outline and spaced as they were."""
    out = np.asarray(uv, dtype=np.float64).copy()
    b = len(outer)
    for i, j in folds:
        ids = outer[np.arange(i, j + 2) % b]
        run = out[ids]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(run, axis=0), axis=1))])
        t = arc / arc[-1] if arc[-1] > 0 else np.linspace(0.0, 1.0, len(ids))
        out[ids[1:-1]] = run[0] + t[1:-1, None] * (run[-1] - run[0])
    return out

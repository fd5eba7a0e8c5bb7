"""Clamped cubic B-splines on [0, 1]: basis matrices, derivative Gram matrices, knots, fits."""

from __future__ import annotations

import numpy as np

DEGREE = 3


def clamped_knots(interior) -> np.ndarray:
    """(n_interior + 8,) clamped cubic knot vector on [0, 1] with the given interior knots."""
    interior = np.sort(np.clip(np.asarray(interior, dtype=np.float64), 1e-6, 1 - 1e-6))
    return np.concatenate([np.zeros(DEGREE + 1), interior, np.ones(DEGREE + 1)])


def n_control(knots: np.ndarray) -> int:
    return len(knots) - DEGREE - 1


def _basis(knots: np.ndarray, t: np.ndarray, degree: int) -> np.ndarray:
    """(len(t), len(knots) - degree - 1) Cox-de Boor basis of ``degree`` on ``knots``."""
    m = len(knots) - 1
    B = np.zeros((len(t), m))
    last = int(np.max(np.flatnonzero(knots[:-1] < knots[1:])))
    span = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, last)
    B[np.arange(len(t)), span] = 1.0
    for p in range(1, degree + 1):
        Bn = np.zeros((len(t), m - p))
        for i in range(m - p):
            d1 = knots[i + p] - knots[i]
            d2 = knots[i + p + 1] - knots[i + 1]
            if d1 > 0:
                Bn[:, i] += (t - knots[i]) / d1 * B[:, i]
            if d2 > 0:
                Bn[:, i] += (knots[i + p + 1] - t) / d2 * B[:, i + 1]
        B = Bn
    return B


def basis_matrix(knots: np.ndarray, t: np.ndarray, derivative: int = 0) -> np.ndarray:
    """(len(t), n_control) values (or ``derivative``-th derivatives) of every basis function at ``t``.

    Evaluated by scipy's compiled de Boor with the identity as coefficients;
    ``t = 1`` belongs to the last span so the clamped curve ends exactly on its
    last control point.
    """
    from scipy.interpolate import BSpline

    knots = np.asarray(knots, dtype=np.float64)
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    n = n_control(knots)
    spline = BSpline(knots, np.eye(n), DEGREE, extrapolate=False)
    out = spline(t, nu=derivative)
    return np.nan_to_num(out, nan=0.0)


_GAUSS = np.polynomial.legendre.leggauss(8)


_GRAM_CACHE: dict = {}


def derivative_gram(knots: np.ndarray, derivative: int, n_quad: int = 64) -> np.ndarray:
    """(n, n) Gram matrix G with ``P^T G P = integral_0^1 |r^(d)(t)|^2 dt`` (per coordinate)."""
    key = (tuple(np.round(np.asarray(knots, dtype=np.float64), 12)), derivative)
    cached = _GRAM_CACHE.get(key)
    if cached is not None:
        return cached
    if len(_GRAM_CACHE) > 4096:
        _GRAM_CACHE.clear()
    x, w = _GAUSS
    breaks = np.unique(knots)
    ts, ws = [], []
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        ts.append(0.5 * (b - a) * x + 0.5 * (a + b))
        ws.append(0.5 * (b - a) * w)
    t = np.concatenate(ts)
    wq = np.concatenate(ws)
    D = basis_matrix(knots, t, derivative)
    G = D.T @ (wq[:, None] * D)
    G.setflags(write=False)
    _GRAM_CACHE[key] = G
    return G


def chord_parameters(points: np.ndarray) -> np.ndarray:
    """(k,) cumulative chord length of a polyline normalised to [0, 1]."""
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(d)])
    return s / s[-1] if s[-1] > 0 else np.linspace(0.0, 1.0, len(points))


def curvature_knots(points: np.ndarray, t: np.ndarray, n_interior: int) -> np.ndarray:
    """Interior knots at the polyline's curvature peaks (the paper), else at span midpoints.

    Peaks closer than one knot spacing to a chosen knot or an end are skipped so
    the spans stay well conditioned.
    """
    if n_interior <= 0:
        return np.zeros(0)
    k = len(points)
    uniform = np.linspace(0, 1, n_interior + 2)[1:-1]
    if k < 7:
        return uniform
    # Turning angle per interior vertex, smoothed over a few neighbours.
    d = np.diff(points, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs(np.angle(np.exp(1j * np.diff(ang))))
    w = max(1, k // 20)
    turn = np.convolve(turn, np.ones(2 * w + 1) / (2 * w + 1), mode="same")
    tt = t[1:-1]
    min_gap = 0.5 / (n_interior + 1)
    chosen: list[float] = []
    for idx in np.argsort(-turn):
        if len(chosen) == n_interior or turn[idx] < 1e-3:
            break
        c = tt[idx]
        if c < min_gap or c > 1 - min_gap or any(abs(c - o) < min_gap for o in chosen):
            continue
        chosen.append(float(c))
    # Fill the rest at midpoints of the widest spans.
    while len(chosen) < n_interior:
        edges = np.sort(np.concatenate([[0.0, 1.0], chosen]))
        i = int(np.argmax(np.diff(edges)))
        chosen.append(float(0.5 * (edges[i] + edges[i + 1])))
    return np.sort(np.array(chosen))


def fit_clamped(points: np.ndarray, t: np.ndarray, knots: np.ndarray, smooth: float = 1e-6) -> np.ndarray:
    """(n, 2) least-squares control points with the ends on the first and last point."""
    N = basis_matrix(knots, t)
    n = N.shape[1]
    P = np.zeros((n, points.shape[1]))
    P[0], P[-1] = points[0], points[-1]
    if n <= 2:
        return P
    inner = N[:, 1:-1]
    rhs = points - N[:, :1] * P[0] - N[:, -1:] * P[-1]
    G2 = derivative_gram(knots, 2)
    G = G2[1:-1, 1:-1]
    scale = np.trace(inner.T @ inner) / max(np.trace(G), 1e-12)
    A = inner.T @ inner + smooth * scale * G
    b = inner.T @ rhs - smooth * scale * (G2[1:-1][:, [0, -1]] @ P[[0, -1]])
    try:
        P[1:-1] = np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        # Points that do not pin every control point down (a run that doubles back on
        # itself, repeated points): the least-squares fit of smallest norm.
        P[1:-1] = np.linalg.lstsq(A, b, rcond=None)[0]
    return P


def project_parameters(
    points: np.ndarray, knots: np.ndarray, P: np.ndarray, t0: np.ndarray, samples: int = 256
) -> np.ndarray:
    """(k,) parameters of the closest curve points (parameter correction), monotone, ends fixed at 0 and 1."""
    from scipy.spatial import cKDTree

    ts = np.linspace(0.0, 1.0, samples)
    C = basis_matrix(knots, ts) @ P
    _, j = cKDTree(C).query(points)
    best_t = ts[j].copy()
    best_d = np.full(len(points), np.inf)
    # Refine on the two sample intervals around the nearest sample.
    for lo in (np.maximum(j - 1, 0), np.minimum(j, samples - 2)):
        a, b = C[lo], C[lo + 1]
        ab = b - a
        u = np.clip(np.einsum("ij,ij->i", points - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        d = np.linalg.norm(points - (a + u[:, None] * ab), axis=1)
        better = d < best_d
        best_d[better] = d[better]
        best_t[better] = ts[lo[better]] + u[better] * (ts[1] - ts[0])
    out = best_t
    out[0], out[-1] = 0.0, 1.0
    # Closest points of a tight fold could come out of order; keep the order of the polyline.
    out = np.maximum.accumulate(out)
    return np.where(np.isfinite(out), out, t0)


def fit_with_correction(points: np.ndarray, knots_interior: int, rounds: int = 2):
    """Fit a clamped cubic (ends on the end points) with parameter correction.

    Returns (t, knots, P): parameters whose residuals are normal to the curve, so
    a constraint ``x_i = B(t_i)`` pulls vertices across the curve, not along it.
    """
    t = chord_parameters(points)
    knots = clamped_knots(curvature_knots(points, t, knots_interior))
    P = fit_clamped(points, t, knots)
    for _ in range(rounds):
        t = project_parameters(points, knots, P, t)
        P = fit_clamped(points, t, knots)
    return t, knots, P

"""A rigid starting layout: synchronise one rotation per face, then integrate (one Poisson solve).

LSCM (conformal, two pins) lets the scale drift along a long, curved piece: on
a nearly closed circle-skirt panel (skirt_1004_001's front, a 330 degree
annular sector) it folds the ring into an "S" with a stretch D of 3.2, and the
local/global iterations cannot unwind that into the true "C": they stop in a
local minimum with a kink at the hem, 8 inverted triangles and 260 mm rms off
the true pattern (libigl's ARAP from the same start: the same "S", 270 mm).

Here every face keeps its 3D size and shape and only its rotation in the plane
is chosen: the rotations z_f (unit complex numbers) that best agree across
every interior edge, z_f = u_fg z_g with u_fg the rotation that unfolds face g
onto face f along their shared edge, is the smallest eigenvector of the
connection Laplacian of the face graph (the "globally optimal direction
field" of Knoeppel et al. 2013, here in the plane of each face's rest frame).
Then the layout whose face gradients best match those rotations is one
least-squares (ARAP global) solve.  The draped surface's curvature
(its folds and gathers) is spread smoothly over the rotations instead of
accumulating along the piece, so the ring comes out as a ring.

Pure functions over arrays (mm).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

INVERSE_ITERATIONS = 20


def face_frames(V3: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 3, 2) every face's corners in its own 2D rest frame (x along its first edge), and (m,) areas."""
    P = V3[faces]
    e1 = P[:, 1] - P[:, 0]
    n = np.cross(e1, P[:, 2] - P[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    l1 = np.linalg.norm(e1, axis=1)
    ok = (l1 > 0) & (area > 0)
    x = e1 / np.where(ok, l1, 1.0)[:, None]
    y = np.cross(n / np.where(ok, 2 * area, 1.0)[:, None], x)
    d = P - P[:, :1]
    Q = np.stack([np.einsum("mkj,mj->mk", d, x), np.einsum("mkj,mj->mk", d, y)], axis=-1)
    Q[~ok] = 0.0
    return Q, np.where(ok, area, 0.0)


def face_rotations(V3: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) unit complex numbers: each face's rotation from its rest frame into the plane."""
    m = len(faces)
    Q, area = face_frames(V3, faces)
    good = area > 1e-12 * max(float(area.max(initial=0.0)), 1e-300)
    # Directed half-edges (face f, corner k -> k + 1); pair each with its twin.
    a = faces.reshape(-1)
    b = np.roll(faces, -1, axis=1).reshape(-1)
    f_of = np.repeat(np.arange(m), 3)
    k_of = np.tile(np.arange(3), m)
    key = np.minimum(a, b) * (int(faces.max(initial=0)) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = np.flatnonzero(ks[1:] == ks[:-1])
    same = same[(same + 2 >= len(ks)) | (ks[np.minimum(same + 2, len(ks) - 1)] != ks[same])]  # manifold pairs only
    h1, h2 = order[same], order[same + 1]
    f1, f2 = f_of[h1], f_of[h2]
    keep = good[f1] & good[f2]
    h1, h2, f1, f2 = h1[keep], h2[keep], f1[keep], f2[keep]

    def edge(h):
        f, k = f_of[h], k_of[h]
        d = Q[f, (k + 1) % 3] - Q[f, k]
        return d[:, 0] + 1j * d[:, 1]

    e1, e2 = edge(h1), edge(h2)
    # The twin runs the other way: -e2 is the same edge seen from face f2.
    u = (-e2 / np.abs(e2)) / (e1 / np.abs(e1))  # z_f1 * e1 = z_f2 * (-e2)  =>  z_f1 = u z_f2
    w = np.ones(len(u))
    A = sp.coo_matrix(
        (
            np.concatenate([w, w, -w * u, -w * np.conj(u)]),
            (np.concatenate([f1, f2, f1, f2]), np.concatenate([f1, f2, f2, f1])),
        ),
        shape=(m, m),
    ).tocsc()
    mass = np.where(good, area / max(float(area[good].mean()) if good.any() else 1.0, 1e-300), 0.0) + 1e-9
    M = sp.diags(mass)
    # A is positive semi-definite with a zero eigenvalue only on a flat panel: shift it slightly.
    lu = splu((A + 1e-6 * M).tocsc())
    z = np.ones(m, dtype=complex)
    for _ in range(INVERSE_ITERATIONS):
        z = lu.solve(mass * z)
        z /= np.sqrt(max(float(np.real(np.vdot(z, mass * z))), 1e-300))
    mag = np.abs(z)
    return np.where(mag > 1e-12, z / np.where(mag > 0, mag, 1.0), 1.0)


def rotation_field_layout(V3: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """(n, 2) a layout of a disk-shaped panel in the 3D orientation (counter-clockwise), or None."""
    n, m = len(V3), len(faces)
    if m == 0:
        return None
    Q, area = face_frames(V3, faces)
    z = face_rotations(V3, faces)
    target = (Q[..., 0] + 1j * Q[..., 1]) * z[:, None]  # (m, 3) each face rotated into the plane
    # Least squares over every face edge: x_b - x_a = target_b - target_a, weighted by face area
    # over squared edge length (so every face counts by its area, whatever its size).
    rows, cols, vals, rhs, wts = [], [], [], [], []
    for k in range(3):
        ia, ib = faces[:, k], faces[:, (k + 1) % 3]
        r = np.arange(m) + k * m
        rows += [r, r]
        cols += [ib, ia]
        vals += [np.ones(m), -np.ones(m)]
        d = target[:, (k + 1) % 3] - target[:, k]
        rhs.append(d)
        wts.append(area / np.maximum(np.abs(d) ** 2, 1e-300))
    A = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * m, n))
    W = sp.diags(np.concatenate(wts))
    K = (A.T @ W @ A).tolil()
    K[0, 0] += float(K.diagonal().mean()) or 1.0  # gauge: vertex 0 near the origin
    try:
        lu = splu(K.tocsc())
    except RuntimeError:
        return None
    b = A.T @ (W @ np.concatenate(rhs))
    uv = np.column_stack([lu.solve(np.ascontiguousarray(b.real)), lu.solve(np.ascontiguousarray(b.imag))])
    if not np.all(np.isfinite(uv)) or np.ptp(uv, axis=0).min() <= 0:
        return None
    return uv

"""Small garments made in code, with known labels, for tests and examples."""

from __future__ import annotations

import numpy as np

from garment_studio.mesh.garment import Garment


def grid(nu: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """A regular (nu+1) x (nv+1) grid on the unit square: (uv (n, 2), faces (m, 3))."""
    u, v = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    uv = np.column_stack([u.ravel(), v.ravel()])
    idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return uv, faces.astype(np.int64)


def flat_panel(width: float = 40.0, height: float = 60.0, n: int = 12, units: str = "cm") -> Garment:
    """A flat rectangle in the XY plane (Y up, facing +Z): it must flatten to itself."""
    uv, faces = grid(n, int(round(n * height / width)))
    vertices = np.column_stack([uv[:, 0] * width, uv[:, 1] * height, np.zeros(len(uv))])
    return Garment(vertices, faces, labels=np.zeros(len(faces), dtype=np.int64), label_names=("panel",), units=units)


def seamed_sheet(n: int = 30, seed: int = 1) -> Garment:
    """A flat unit square of two panels, ``left`` and ``right``, sewn along x = 0.5.

    The grid's inner vertices are jittered, except those of the seam, which stay
    on its line: like two panels meshed apart and welded, the seam is a chain of
    mesh edges running straight on, which the triangulation elsewhere seldom has.
    Every other cell of the right panel is split along the other diagonal, so the
    seam's vertices do not all have the six edges of a regular lattice (two panels
    meshed apart seldom do).
    """
    uv, faces = grid(n, n)
    # grid() splits cell (a, b, c, d) into (a, b, c) and (a, c, d); these cells
    # into (a, b, d) and (b, c, d) instead.
    cells = faces[: len(faces) // 2]
    corner = np.rint(uv[cells[:, 0]] * n).astype(np.int64)
    right = (uv[cells].mean(axis=1)[:, 0] > 0.5) & (corner.sum(axis=1) % 2 == 0)
    a, b, c = cells[:, 0], cells[:, 1], cells[:, 2]
    d = faces[len(faces) // 2 :][:, 2]
    faces = np.concatenate(
        [
            np.where(right[:, None], np.stack([a, b, d], 1), cells),
            np.where(right[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1)),
        ]
    )
    rng = np.random.default_rng(seed)
    jitter = rng.uniform(-0.3, 0.3, uv.shape) / n
    jitter[~np.all((uv > 0) & (uv < 1), axis=1)] = 0.0
    jitter[np.isclose(uv[:, 0], 0.5), 0] = 0.0
    vertices = np.column_stack([uv + jitter, np.zeros(len(uv))])
    labels = (vertices[faces].mean(axis=1)[:, 0] > 0.5).astype(np.int64)
    return Garment(vertices, faces, labels=labels, label_names=("left", "right"), units="m")


def tube_garment(
    radius: float = 16.0,
    height: float = 60.0,
    n_around: int = 48,
    n_up: int = 24,
    units: str = "cm",
) -> Garment:
    """A straight tube (a skirt or torso) split into front and back halves by two side seams.

    Labels: 0 ``front`` (the half facing +Z), 1 ``back``.  The tube is open at
    both ends, so each half is a disk.
    """
    theta = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    y = np.linspace(0, height, n_up + 1)
    T, Y = np.meshgrid(theta, y, indexing="ij")
    vertices = np.column_stack([radius * np.sin(T.ravel()), Y.ravel(), radius * np.cos(T.ravel())])
    idx = np.arange(n_around * (n_up + 1)).reshape(n_around, n_up + 1)
    nxt = np.roll(idx, -1, axis=0)
    a, b, c, d = idx[:, :-1], nxt[:, :-1], nxt[:, 1:], idx[:, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    centre = vertices[faces].mean(axis=1)
    labels = (centre[:, 2] < 0).astype(np.int64)
    return Garment(vertices, faces, labels=labels, label_names=("front", "back"), units=units)

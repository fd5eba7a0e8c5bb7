"""The stretch prior: how much narrower than its drape each panel's pattern is around the body.

Draped cloth is longer than its pattern where the garment is tight. Against the
corpus's true patterns, the drapes are 5-28 % wider than the pattern around the
body on waistbands, 0-11 % on skirts, bodices and trouser legs, and about as
long up and down (-5 to +9 %). A flattening of the drape cannot see that: it cuts
a waistband as long as the waist it was stretched around.

The mesh shows it. A simulated garment (GarmentCode, CLO, Marvelous Designer) is
meshed in 2D, piece by piece, with triangles of one size, and then draped; where
the cloth stretched, its triangles stretched with it. So the mean squared
horizontal extent of a panel's triangle edges, over that of the garment's least
stretched panels, measures how far the drape stretched the panel around the body.
The vertical extent does not work so: measured on the corpus it follows the
mesher (rows of edges along hems and narrow strips) more than the cloth.

Measured against the true stretch of the 235 corpus panels (``pattern_corners_cm``
against the drape): the estimate around the body correlates 0.86 with the truth
and is 1.6 % off on average (2.5 % without it). Up and down it correlates 0.15 and
would be worse than nothing, so the prior narrows only around the body.

A mesh whose triangles are even in 3D (an isotropic remesh, a scan) shows little
stretch and gets little: on isotropic remeshes of the corpus, 18 % of the panels
read more than 1.02, the most (1.22) a narrow waistband whose remeshed rows stay
long (its true stretch: 1.25).  A panel meshed coarser than the rest on purpose
would be taken for stretched: ``prepare(..., stretch_prior=False)`` turns the
prior off.
"""

from __future__ import annotations

import numpy as np

# The garment's unstretched triangle size: this area-weighted quantile of the
# panels' triangle sizes (most garments have loose panels: skirts, sleeves, legs).
# Corpus, mean truth rms over all panels: 7.92 mm without the prior; 7.03 / 7.05 / 7.09
# mm at 0.1 / 0.25 / 0.4 (the lower, the more every panel is taken for stretched, noise
# on an evenly meshed scan included).
REFERENCE_QUANTILE = 0.25
# No panel is taken to be stretched by more than this (the corpus's largest: 1.28).
MAX_STRETCH = 1.35
# A face whose plane the up axis crosses this steeply (its in-plane projection shorter
# than this) lies flat across up: it has no "around" and is not narrowed.
FLAT_ACROSS_UP = 0.1
# Panels with fewer faces get no prior: too few triangles to average the mesher's
# own variation out.
MIN_FACES = 30


def _edge_extents(vertices: np.ndarray, faces: np.ndarray, up: np.ndarray):
    """Per face: summed squared edge extents across and along ``up`` in its plane, its
    area, and whether ``up`` has a direction in its plane."""
    P = vertices[faces]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    n = n / np.maximum(2.0 * area, 1e-300)[:, None]
    along = up[None, :] - (n @ up)[:, None] * n
    length = np.linalg.norm(along, axis=1)
    ok = (area > 0) & (length > FLAT_ACROSS_UP)
    along = along / np.maximum(length, 1e-300)[:, None]
    across = np.cross(along, n)
    ext_across = np.zeros(len(faces))
    ext_along = np.zeros(len(faces))
    for a, b in ((0, 1), (1, 2), (2, 0)):
        e = P[:, b] - P[:, a]
        ext_across += np.einsum("ij,ij->i", e, across) ** 2
        ext_along += np.einsum("ij,ij->i", e, along) ** 2
    return ext_across, ext_along, area, ok


def horizontal_stretch(
    vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, up, mirror: dict | None = None
) -> np.ndarray:
    """(m,) factor, at least 1, by which each face's panel is wider on the drape than in its
    pattern across ``up`` (around the body), in garment face order.

    Per panel, the squared horizontal extent of its faces' edges over the garment's
    reference triangle size (see REFERENCE_QUANTILE) is fitted linearly in height
    (a skirt is stretched at the waist, not at the hem), weighted by area.  An
    equilateral triangle of side L has edge extents summing to 1.5 L^2 in every
    direction, so sqrt(extent / 1.5) is the size of an undeformed one.

    ``mirror`` ({label: label of its mirror-image panel}): a left and a right panel are
    fitted together, so mirrored pieces are narrowed alike (fitted apart, dress_2002_004's
    front halves came out 1.054 and 1.008, their pieces 11 mm unlike).
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    labels = np.asarray(labels)
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    out = np.ones(len(F))
    if len(F) == 0:
        return out
    across, along, area, ok = _edge_extents(V, F, up)
    panels = []
    for label in np.unique(labels[labels >= 0]):
        f = np.flatnonzero((labels == label) & ok)
        w = area[f]
        if len(f) < MIN_FACES or w.sum() <= 0:
            continue
        size = (np.average(across[f], weights=w) * np.average(along[f], weights=w)) ** 0.25 / np.sqrt(1.5)
        panels.append((f, w, size))
    if not panels:
        return out
    sizes = np.array([p[2] for p in panels])
    weight = np.array([p[1].sum() for p in panels])
    order = np.argsort(sizes)
    cum = np.cumsum(weight[order]) / weight.sum()
    reference = sizes[order[min(int(np.searchsorted(cum, REFERENCE_QUANTILE)), len(order) - 1)]]
    height = V[F].mean(axis=1) @ up
    # Every panel with its mirror image: one fit, each half about its own mean height
    # (a raised arm's sleeve is narrowed like the other, not by a line through both).
    mirror = {int(k): int(v) for k, v in (mirror or {}).items()}
    done = set()
    for label in np.unique(labels[labels >= 0]).tolist():
        if label in done:
            continue
        group = [label] + ([mirror[label]] if mirror.get(label, label) != label else [])
        done.update(group)
        f = np.flatnonzero(np.isin(labels, group) & ok)
        w = area[f]
        if len(f) < MIN_FACES * len(group) or w.sum() <= 0:
            continue
        centre = {
            g: np.average(height[f][labels[f] == g], weights=w[labels[f] == g]) for g in group if np.any(labels[f] == g)
        }
        stretch = np.sqrt(across[f] / 1.5) / reference
        A = np.column_stack([np.ones(len(f)), height[f] - np.array([centre[g] for g in labels[f]])])
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(A * sw[:, None], stretch * sw, rcond=None)[0]
        # Every face of the panels, the ones flat across up included.
        for g in group:
            whole = np.flatnonzero(labels == g)
            if g in centre:
                out[whole] = np.clip(coef[0] + coef[1] * (height[whole] - centre[g]), 1.0, MAX_STRETCH)
    return out

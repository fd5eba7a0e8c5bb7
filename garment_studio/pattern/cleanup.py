"""Clean a predicted labelling before PSG extraction: stray pieces and unlabelled faces.

A segmentation, even after graph-cut refinement, can leave a few faces of one
label inside another panel, or faces with no label.  A label must be one
connected piece for the PSG (and for flattening), so every piece of a label
other than its largest one, when small, takes the label of the panel around it,
and unlabelled faces take their neighbours' label.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from garment_studio.mesh.garment import UNLABELLED


def _components(labels: np.ndarray, adj: np.ndarray) -> tuple[int, np.ndarray]:
    """Edge-connected pieces of equal label: (count, (m,) piece id)."""
    m = len(labels)
    rows = np.repeat(np.arange(m), 3)
    cols = adj.reshape(-1)
    keep = (cols >= 0) & (labels[rows] == labels[np.maximum(cols, 0)])
    graph = sp.coo_matrix((np.ones(int(keep.sum())), (rows[keep], cols[keep])), shape=(m, m))
    return connected_components(graph, directed=False)


# A tooth is flipped only where its panel holds at least this share of the face area
# within TOOTH_REACH mean edge lengths of its tip: a tooth on a long boundary leaves
# its panel about half of that disc; the tip of a narrow pointed panel (a godet, a
# dart's end), which must stay, a small fraction.
TOOTH_PANEL_SHARE = 0.25
TOOTH_REACH = 3.0


def remove_teeth(garment, labels: np.ndarray, max_rounds: int = 10) -> tuple[np.ndarray, int]:
    """Labels with every tooth given to the panel it sticks into, and how many faces changed.

    A tooth is a face two of whose neighbours carry one other label: labelling faces
    leaves such a sawtooth where a seam crosses the triangles (a label transfer, a
    brush stroke).  Its tip cannot be moved onto a smooth boundary without
    flattening the face to nothing (:mod:`garment_studio.flatten.truing`), and
    flipping it shortens the boundary by an edge.  The tips of pointed panels stay
    (TOOTH_PANEL_SHARE).  Adjacent teeth of each other flip one at a time (the lower
    face index first), so no pair swaps back and forth.
    """
    from scipy.spatial import cKDTree

    labels = np.asarray(labels).copy()
    adj = garment.face_adjacency
    area = garment.face_areas
    centre = garment.face_centroids
    reach = TOOTH_REACH * float(np.sqrt(np.mean(area) * 2.0))  # about three edge lengths
    tree = None
    changed = 0
    has = adj >= 0
    for _ in range(max_rounds):
        nb = np.where(has, labels[np.maximum(adj, 0)], UNLABELLED)
        target = np.full(len(labels), UNLABELLED, dtype=np.int64)
        for i, j in ((0, 1), (1, 2), (0, 2)):
            pair = (nb[:, i] == nb[:, j]) & (nb[:, i] >= 0) & (nb[:, i] != labels) & (labels >= 0)
            target[pair] = nb[pair, i]
        tooth = np.flatnonzero(target >= 0)
        if len(tooth) == 0:
            break
        tree = cKDTree(centre) if tree is None else tree
        keep = np.zeros(len(labels), dtype=bool)
        for f, near in zip(tooth.tolist(), tree.query_ball_point(centre[tooth], reach), strict=True):
            near = np.asarray(near)
            keep[f] = area[near][labels[near] == labels[f]].sum() >= TOOTH_PANEL_SHARE * area[near].sum()
        flip = keep & (target >= 0)
        # A tooth waits while a neighbouring tooth of lower index flips this round.
        rival = np.where(has & flip[np.maximum(adj, 0)], adj, len(labels))
        first = flip & (rival.min(axis=1) > np.arange(len(labels)))
        if not first.any():
            break
        labels[first] = target[first]
        changed += int(first.sum())
    return labels, changed


def clean_labels(
    garment, max_fraction: float = 0.1, max_rounds: int = 5, min_faces: int = 30, min_share: float = 0.002
) -> tuple[np.ndarray, list[str]]:
    """Per-face labels with stray pieces and unlabelled faces given to their surroundings.

    Parameters
    ----------
    garment : Garment
        With ``labels``.
    max_fraction : float
        A piece that is not its label's largest is relabelled when it has fewer
        than this fraction of the label's faces; a bigger one is left (the PSG
        reports the panel as split).
    min_faces, min_share : int, float
        A label with fewer than ``min_faces`` faces that is also under
        ``min_share`` of the mesh is a false detection, not a panel: it is
        dissolved into its surroundings.

    Returns
    -------
    labels : (m,) int64
        The cleaned labels (a new array; the garment is not changed).
    notes : list of str
        What was changed, in words.
    """
    if garment.labels is None:
        raise ValueError("The parameter `garment` has no labels")
    labels = garment.labels.copy()
    adj = garment.face_adjacency
    m = len(labels)
    moved = 0
    filled = 0
    dissolved = []
    dissolved_faces = 0
    counts = np.bincount(labels[labels >= 0]) if (labels >= 0).any() else np.zeros(0, int)
    for lab in np.flatnonzero((counts > 0) & (counts < min_faces) & (counts < min_share * m)):
        dissolved.append(f"{garment.label_names[lab] if lab < len(garment.label_names) else lab} ({counts[lab]})")
        dissolved_faces += int(counts[lab])
        labels[labels == lab] = UNLABELLED  # filled from the neighbours below
    for _ in range(max_rounds):
        n, comp = _components(labels, adj)
        size = np.bincount(comp, minlength=n)
        comp_label = np.full(n, UNLABELLED, dtype=np.int64)
        comp_label[comp] = labels
        n_labels = int(labels.max()) + 1 if (labels >= 0).any() else 0
        label_total = np.bincount(labels[labels >= 0], minlength=n_labels) if n_labels else np.zeros(0, int)
        # largest piece of every label
        best = np.full(max(n_labels, 1), -1)
        order = np.argsort(size)
        for c in order:  # ascending: the last write is the largest piece
            if comp_label[c] >= 0:
                best[comp_label[c]] = c
        stray = np.zeros(n, dtype=bool)
        for c in range(n):
            lab = comp_label[c]
            if lab < 0:
                stray[c] = True
            elif best[lab] != c and size[c] < max_fraction * label_total[lab]:
                stray[c] = True
        if not stray.any():
            break
        # Each stray piece takes the label it shares most edges with.
        rows = np.repeat(np.arange(m), 3)
        cols = adj.reshape(-1)
        ok = cols >= 0
        rows, cols = rows[ok], cols[ok]
        cross = stray[comp[rows]] & (comp[rows] != comp[cols]) & (labels[cols] >= 0)
        if not cross.any():
            break
        pc, pl = comp[rows[cross]], labels[cols[cross]]
        key = pc.astype(np.int64) * (n_labels + 1) + pl
        uniq, counts = np.unique(key, return_counts=True)
        target = {}
        for k, c in zip(uniq.tolist(), counts.tolist()):
            piece, lab = divmod(k, n_labels + 1)
            if piece not in target or c > target[piece][1]:
                target[piece] = (lab, c)
        new = labels.copy()
        for piece, (lab, _c) in target.items():
            faces = comp == piece
            if comp_label[piece] < 0:
                filled += int(faces.sum())
            else:
                moved += int(faces.sum())
            new[faces] = lab
        if np.array_equal(new, labels):
            break
        labels = new
    labels, teeth = remove_teeth(garment, labels)
    notes = []
    if teeth:
        notes.append(f"{teeth} faces that stuck out of their panel into another took that panel's label")
    if dissolved:
        notes.append(f"labels too small to be panels were given to their surroundings: {', '.join(dissolved)} faces")
        filled = max(filled - dissolved_faces, 0)  # those are reported here, not as unlabelled
    if moved:
        notes.append(f"{moved} faces in stray pieces took the label of the panel around them")
    if filled:
        notes.append(f"{filled} unlabelled faces took their neighbours' label")
    return labels, notes

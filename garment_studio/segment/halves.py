"""Bands cut in two halves: a front half without its back half (or the reverse) is dropped or completed.

A GarmentCode waistband, cuff, collar or godet comes as a front and a back piece
(``waistband_front`` / ``waistband_back``, ``sleeve_cuff_left_front`` /
``..._back``); no garment has one half alone.  A network that is unsure of a band
still leaves one: shirt_mean's sleeves got back cuffs it does not have, and the
godet dress dress_1001_001 lost its front waistband to the bodice and skirt while
keeping the back one.  Such a lone half is dropped (its faces go to the panels
around it) unless the mesh's seam lines show the missing half: the half's mirror
image through the garment's front/back mid-plane, handed to the graph cut as the
partner's, gives boundaries that follow the seam lines clearly better than
dropping does (segment.infer.seam_evidence).
"""

from __future__ import annotations

import re

import numpy as np

# The classes whose halves must come together: bands and inserts (the main panels,
# skirt tiers included, are the network's and the garment-type checks' business).
BAND_CLASS = re.compile(r"(waistband|cuff|collar|insert)")
# The completed half gets this probability on the mirror image's faces (the rest
# shares what is left as before).
PARTNER_CONFIDENCE = 0.9
# A lone half is completed where the boundary completing adds runs on seam lines
# for at least this share of its length.
ADDED_ON_LINES = 0.5


def partner_class(name: str) -> str | None:
    """The other half's class name: front <-> back, or None."""
    if "front" in name:
        return name.replace("front", "back")
    if "back" in name:
        return name.replace("back", "front")
    return None


def lone_halves(labels: np.ndarray, classes, allowed) -> list[tuple[int, int]]:
    """``(half, partner)`` class indices of the band halves present in ``labels``
    whose partner, allowed, is absent; the largest half (by face count) first."""
    index = {c: i for i, c in enumerate(classes)}
    counts = np.bincount(labels, minlength=len(classes))
    allowed = set(np.asarray(allowed).tolist())
    out = []
    for half in np.flatnonzero(counts):
        other = index.get(partner_class(classes[half]) or "", -1)
        if BAND_CLASS.search(classes[half]) and other in allowed and counts[other] == 0:
            out.append((int(half), other))
    return sorted(out, key=lambda pair: -counts[pair[0]])


def mirror_faces(centroids: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) bool: the faces nearest the mirror images of ``faces`` (bool) through the
    front/back mid-plane (``centroids`` in the garment frame: z is the front axis)."""
    from scipy.spatial import cKDTree

    z = centroids[:, 2]
    image = centroids[faces].copy()
    image[:, 2] = (z.min() + z.max()) - image[:, 2]
    out = np.zeros(len(centroids), dtype=bool)
    if len(image):
        out[cKDTree(centroids).query(image)[1]] = True
    return out


def _on_line_share(labels, other_labels, graph, on_line) -> float:
    """Share of the length of the boundary ``labels`` has and ``other_labels`` has not that
    runs on seam lines (0 where there is none)."""
    a, b = graph.pairs[:, 0], graph.pairs[:, 1]
    only = (labels[a] != labels[b]) & (other_labels[a] == other_labels[b])
    length = float(graph.pair_length[only].sum())
    return float(graph.pair_length[only & on_line].sum()) / length if length > 0 else 0.0


def pair_halves(prob, labels, classes, allowed, centroids, cut_graph, cut):
    """``(prob, labels, notes)`` with every lone band half dropped or completed.

    ``prob`` (m, C) the data term, ``labels`` the cut's labels, ``allowed`` the
    classes the labels may use, ``centroids`` (m, 3) face centroids in the garment
    frame, ``cut_graph`` the cut's face pairs (with ``pair_continuation``: without
    seam lines a lone half is dropped), ``cut(prob, allowed)`` the graph cut.
    Completed where the boundary that completing has and dropping has not runs on
    seam lines for at least ADDED_ON_LINES of its length, and for more of it than
    the boundary dropping has and completing has not.
    """
    from garment_studio.mesh.topology import seam_line_edges
    from garment_studio.pattern.labels import display_name

    notes = []
    allowed = np.asarray(allowed)
    on_line = (
        seam_line_edges(cut_graph.pair_continuation, cut_graph.pair_length)
        if cut_graph.pair_continuation is not None
        else np.zeros(len(cut_graph.pairs), dtype=bool)
    )
    done: set[int] = set()
    while True:
        lone = [pair for pair in lone_halves(labels, classes, allowed) if pair[0] not in done]
        if not lone:
            return prob, labels, notes
        half, other = lone[0]
        done.add(half)
        image = mirror_faces(centroids, labels == half)
        dropped = prob.copy()
        dropped[:, half] = 0.0
        dropped /= np.maximum(dropped.sum(axis=1, keepdims=True), 1e-300)
        drop_allowed = allowed[allowed != half]
        drop_labels = cut(dropped, drop_allowed)
        completed = prob.copy()
        completed[image, other] = 0.0
        completed[image] *= (1.0 - PARTNER_CONFIDENCE) / np.maximum(completed[image].sum(axis=1, keepdims=True), 1e-300)
        completed[image, other] = PARTNER_CONFIDENCE
        complete_labels = cut(completed, allowed)
        added = _on_line_share(complete_labels, drop_labels, cut_graph, on_line)
        removed = _on_line_share(drop_labels, complete_labels, cut_graph, on_line)
        if (complete_labels == other).any() and added >= ADDED_ON_LINES and added > removed:
            prob, labels = completed, complete_labels
            notes.append(
                f"the {display_name(classes[half])} had no {display_name(classes[other])}: added where the seams show it"
            )
        else:
            prob, labels, allowed = dropped, drop_labels, drop_allowed
            notes.append(
                f"the {display_name(classes[half])} had no {display_name(classes[other])} and no seam shows one: dropped"
            )

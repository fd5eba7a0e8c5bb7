"""Bands cut in two halves: a front half without its back half (or the reverse) is completed, kept or dropped.

The same goes for a skirt's levels (tiers), which are cut as a front and a back
piece too; a dropped level joins the piece it hangs from (segment.skirts).

A GarmentCode waistband, cuff, collar or godet comes as a front and a back piece
(``waistband_front`` / ``waistband_back``, ``sleeve_cuff_left_front`` /
``..._back``), and no corpus garment has one half alone (a one-piece collar or a
front-only godet elsewhere would).  A network unsure of a band still leaves one:
shirt_mean's sleeves got back cuffs it does not have, and the godet dress
dress_1001_001 lost its front waistband to the bodice and skirt while keeping the
back one.  The mesh's seam lines decide: the half's mirror image through the
front/back mid-plane of the limb or body around it, handed to the graph cut as the
missing half, is taken where the boundaries it adds run on seam lines; a half whose
own boundary runs on seam lines is real and kept (flagged in the notes); any other
lone half is dropped, its faces going to the panels around it.  On meshes without
seam lines (scans, remeshes) a lone half is dropped.
"""

from __future__ import annotations

import re

import numpy as np

# The classes whose halves must come together: bands, inserts and skirt levels (the
# main panels are the network's and the garment-type checks' business).  A level's
# tier seam is usually gathered and shows no seam line, so a lone level is mostly
# dropped, joining the piece it hangs from.
BAND_CLASS = re.compile(r"(waistband|cuff|collar|insert)")
# The completed half gets this probability on the mirror image's faces (the rest
# shares what is left as before).
PARTNER_CONFIDENCE = 0.9
# A lone half is completed where the boundary completing adds runs on seam lines
# for at least this share of its length, and kept where its own boundary does.
ADDED_ON_LINES = 0.5
KEEP_ON_LINES = 0.5


def partner_class(name: str) -> str | None:
    """The other half's class name (the word ``front`` and ``back`` swapped), or None."""
    words = name.split("_")
    swapped = ["back" if w == "front" else "front" if w == "back" else w for w in words]
    return "_".join(swapped) if swapped != words else None


def lone_halves(labels: np.ndarray, classes, allowed) -> list[tuple[int, int]]:
    """``(half, partner)`` class indices of the band halves present in ``labels`` whose
    partner, allowed (``allowed``: class indices), is absent; the largest half first."""
    from garment_studio.segment.skirts import LEVEL_CLASS

    index = {c: i for i, c in enumerate(classes)}
    labels = np.asarray(labels)
    counts = np.bincount(labels[labels >= 0], minlength=len(classes))
    allowed = set(np.asarray(allowed, dtype=np.int64).tolist())
    out = []
    for half in np.flatnonzero(counts):
        other = index.get(partner_class(classes[half]) or "", -1)
        is_band = BAND_CLASS.search(classes[half]) or LEVEL_CLASS.match(classes[half])
        if is_band and other in allowed and counts[other] == 0:
            out.append((int(half), other))
    return sorted(out, key=lambda pair: -counts[pair[0]])


def mirror_faces(centroids: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) bool: the faces nearest the mirror images of ``faces`` (bool) through the
    front/back mid-plane of the garment around them (``centroids`` in the garment
    frame: z is the front axis).  The plane lies midway between the front-most and
    the back-most face over the same stretch of right and up: a trouser leg's or a
    sleeve's own middle, not the whole garment's.  Images landing on ``faces`` are left
    out, and none is made where no other face lies across from them."""
    from scipy.spatial import cKDTree

    out = np.zeros(len(centroids), dtype=bool)
    if not faces.any():
        return out
    lo, hi = centroids[faces, :2].min(axis=0), centroids[faces, :2].max(axis=0)
    around = np.all((centroids[:, :2] >= lo) & (centroids[:, :2] <= hi), axis=1) & ~faces
    if not around.any():
        return out  # nothing across from the half: no image
    z = np.r_[centroids[faces, 2], centroids[around, 2]]
    image = centroids[faces].copy()
    image[:, 2] = (z.min() + z.max()) - image[:, 2]
    out[cKDTree(centroids).query(image)[1]] = True
    return out & ~faces


def _on_line_share(edges, graph, on_line) -> float:
    """Share of the length of the face pairs ``edges`` (bool) on seam lines (0 where there is none)."""
    length = float(graph.pair_length[edges].sum())
    return float(graph.pair_length[edges & on_line].sum()) / length if length > 0 else 0.0


def _completed(prob, faces, other):
    """``prob`` with ``other`` given PARTNER_CONFIDENCE on ``faces`` (all of it where nothing
    else has any), the other classes scaled to share the rest."""
    rows = prob[faces].copy()
    rows[:, other] = 0.0
    rest = rows.sum(axis=1, keepdims=True)
    rows = np.divide(rows * (1.0 - PARTNER_CONFIDENCE), rest, out=np.zeros_like(rows), where=rest > 0)
    rows[:, other] = 1.0 - rows.sum(axis=1)
    out = prob.copy()
    out[faces] = rows
    return out


def pair_halves(prob, labels, classes, allowed, centroids, cut_graph, cut):
    """``(prob, labels, notes)`` with every lone band half completed, kept or dropped.

    ``prob`` (m, C) the data term, ``labels`` the cut's labels, ``allowed`` the class
    indices the labels may use, ``centroids`` (m, 3) face centroids in the garment
    frame, ``cut_graph`` the cut's face pairs, ``cut(prob, allowed)`` the graph cut.
    Where the mesh shows seam lines (``pair_continuation``), a lone half is completed
    where the partner's boundary in the completed cut (leaving out where it meets the
    half) runs on seam lines for at least ADDED_ON_LINES of its length and the half
    keeps most of its faces, and kept as it is where its own boundary (leaving out
    where it meets its partner's place) runs on seam lines for at least KEEP_ON_LINES:
    a real half whose partner the network gave to the panels around it; otherwise, and
    on meshes without seam lines, it is dropped.
    """
    from garment_studio.mesh.topology import seam_line_edges
    from garment_studio.pattern.labels import display_name
    from garment_studio.segment.graphcut import without_classes
    from garment_studio.segment.skirts import level_parent

    notes = []  # app.core_bridge._plain_note rewords them for the dock: keep the two in step
    prob = np.asarray(prob, dtype=np.float64)
    allowed = np.asarray(allowed, dtype=np.int64)
    on_line = (
        seam_line_edges(cut_graph.pair_continuation, cut_graph.pair_length)
        if cut_graph.pair_continuation is not None
        else np.zeros(len(cut_graph.pairs), dtype=bool)
    )
    a, b = cut_graph.pairs[:, 0], cut_graph.pairs[:, 1]
    index = {c: i for i, c in enumerate(classes)}
    done: set[int] = set()
    while True:
        lone = [pair for pair in lone_halves(labels, classes, allowed) if pair[0] not in done]
        if not lone:
            return prob, labels, notes
        half, other = lone[0]
        done.add(half)
        name, missing = display_name(classes[half]), display_name(classes[other])
        image = mirror_faces(centroids, labels == half)
        if on_line.any() and image.any():
            completed = _completed(prob, image, other)
            complete_labels = cut(completed, allowed)
            # The partner's own boundary, not the one it shares with the half (which is
            # the half's evidence, below).
            partner = complete_labels == other
            near_half = (complete_labels[a] == half) | (complete_labels[b] == half)
            added = _on_line_share((partner[a] != partner[b]) & ~near_half, cut_graph, on_line)
            kept_half = np.mean(complete_labels[labels == half] == half) >= 0.5
            if partner.any() and kept_half and added >= ADDED_ON_LINES:
                prob, labels = completed, complete_labels
                notes.append(f"the {name} had no {missing}: added where the seams show it")
                continue
        if on_line.any():
            # The half's own boundary, leaving out where it meets its partner's place
            # (the limb's own front/back seam runs there whether the band exists or not).
            mine = labels == half
            edge = (mine[a] != mine[b]) & ~(image[a] | image[b])
            if _on_line_share(edge, cut_graph, on_line) >= KEEP_ON_LINES:
                notes.append(f"the {name} has no {missing}, and the seams do not show where it is: check it")
                continue
            reason = "no seam shows either"
        else:
            reason = "the mesh shows no seams to tell"
        parent = index.get(level_parent(classes[half]) or "", -1)
        if parent in allowed:
            # A skirt level joins the piece it hangs from, not whatever the network
            # ranked next there (on a tiered skirt: gores).
            prob = prob.copy()
            prob[:, parent] += prob[:, half]
        prob, allowed = without_classes(prob, [half], allowed)
        labels = cut(prob, allowed)
        where = f"the {display_name(classes[parent])}" if parent in allowed else "the pieces around it"
        notes.append(f"the {name} had no {missing} ({reason}): its faces went to {where}")

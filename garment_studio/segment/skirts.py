"""A skirt's pieces as GarmentCode cuts them: levels hang from the base, and gores and
front and back pieces do not mix.

A tiered skirt is a base piece on each side (``skirt_front``, ``skirt_back``) sewn
to the waistband or the bodice, and levels below it (``skirt_front_0``,
``skirt_front_1``, ...), each sewn to the hem of the one above.  The corpus has two
tiered designs, one with a short base over a long level and one with a long base
over a short level, and the shipped model, trained on the first, gives the
second's whole front to the level: a level hanging from the waistband with no base
above it, which no tiered skirt has.  Where the labels hang a side's levels from
its top piece (its half of the waistband or bodice), and the other side has a base
and levels that do not, the hung side takes the other side's tiers at the
same distance up from the hem: the tiers go round the skirt, and a level is as long
front and back where the base above it may not be (on the corpus's tiered skirts
with one side's base and level both labelled level 0, 98.9-99.5 % of the faces come
out right; mirrored front to back instead, 74 % on the asymmetric one).  Otherwise
(both sides hang, or the other has no tiers) the side's levels move up one: the base
takes level 0's probability, level k level k+1's (:func:`hang_levels`).  The tier
seam is usually gathered and shows no seam line, so the boundary between the tiers
stays the labels'; a level left on one side only goes through segment.halves like a
band's lone half, and joins the piece it hangs from when dropped.

A skirt is either gored (``skirt_panel_<k>``, counted on the seam lines by
segment.gores) or cut as a front and a back (with or without levels), never both.
A network unsure of the design leaves islands of gores in a front and back skirt
(a fold model gave a quarter of skirt_2002_001 to six gores); where the front and
back pieces hold more of the skirt than the gores, a gore face's probability goes
to the piece nearest it (base or level) on its side of the skirt's front/back
mid-plane, and the graph cut runs again (:func:`one_family`).
"""

from __future__ import annotations

import re

import numpy as np

LEVEL_CLASS = re.compile(r"skirt_(front|back)_(\d+)$")
FRONT_BACK_CLASS = re.compile(r"skirt_(front|back)(_\d+)?$")
SIDES = ("front", "back")
# No level touches the top in a tiered skirt; a level touching it along more than this
# share of the side's skirt-to-top boundary is no junction's few edges (5 % of a
# waistband half is about 2 cm).  The shipped model's skirt_2003_002: the front's
# levels 100 %, the back's 12 % (its base only in the middle of the back).
HUNG_SHARE = 0.05
# A face copied from the other side's tiers gets this probability for its class there.
COPY_CONFIDENCE = 0.9


def level_parent(name: str) -> str | None:
    """The piece a skirt level hangs from (``skirt_front_1`` -> ``skirt_front_0`` ->
    ``skirt_front``), or None for other classes."""
    m = LEVEL_CLASS.match(name)
    if m is None:
        return None
    side, k = m.group(1), int(m.group(2))
    return f"skirt_{side}" if k == 0 else f"skirt_{side}_{k - 1}"


def side_classes(classes, side: str) -> tuple[int, list[int]]:
    """``(base, [level 0, level 1, ...])``: the class indices of one side's skirt pieces
    (the base -1 where ``classes`` has none)."""
    levels = sorted(
        (int(m.group(2)), i) for i, c in enumerate(classes) if (m := LEVEL_CLASS.match(c)) and m.group(1) == side
    )
    return {c: i for i, c in enumerate(classes)}.get(f"skirt_{side}", -1), [i for _, i in levels]


def _contact(labels, graph, ours, theirs) -> float:
    """Length of the boundary between the faces labelled ``ours`` and ``theirs`` (class index arrays)."""
    a, b = labels[graph.pairs[:, 0]], labels[graph.pairs[:, 1]]
    touch = (np.isin(a, ours) & np.isin(b, theirs)) | (np.isin(b, ours) & np.isin(a, theirs))
    return float(graph.pair_length[touch].sum())


def hung_from_top(labels, classes, cut_graph, allowed) -> list[str]:
    """The sides (``"front"``, ``"back"``) whose levels touch the side's top pieces (its
    waistband half, its bodice pieces) along more than HUNG_SHARE of the boundary the
    side's skirt pieces share with them.  Only sides whose base is allowed (``allowed``:
    class indices) count."""
    present = set(np.unique(labels).tolist())
    allowed = set(np.asarray(allowed, dtype=np.int64).tolist())
    out = []
    for side in SIDES:
        base, levels = side_classes(classes, side)
        top = [i for i, c in enumerate(classes) if re.match(rf"(waistband|torso)_{side}", c) and i in present]
        if base in allowed and top:
            level_contact = _contact(labels, cut_graph, levels, top)
            if level_contact > HUNG_SHARE * (level_contact + _contact(labels, cut_graph, [base], top)):
                out.append(side)
    return out


def _tiers_across(labels, garment, cut_graph, faces, others) -> np.ndarray:
    """The labels of the ``others`` faces (bool) at the places of the ``faces`` (bool) on
    the other side of the skirt: the same distance across the body and the same surface
    distance up from the hem (a level is as long front and back; the base above it may
    not be, as an asymmetric skirt's), or the nearest mirror image through the front/back
    mid-plane where the skirt has no hem the two share."""
    from scipy.spatial import cKDTree

    from garment_studio.segment.bands import _boundary_edges, _hem_faces
    from garment_studio.segment.features import normalised_vertices
    from garment_studio.segment.gores import region_distances

    V = normalised_vertices(garment)[0]
    centroids = V[garment.faces].mean(axis=1)
    skirt = faces | others
    hem = _hem_faces(_boundary_edges(V, garment.faces), skirt, np.zeros_like(skirt))
    if len(hem):
        rows, dist = region_distances(centroids, skirt, cut_graph.pairs, [hem])
        up = np.full(len(labels), np.inf)
        up[rows] = dist[0]
        up[~np.isfinite(up)] = np.max(up[np.isfinite(up)], initial=0.0)
        key = np.c_[centroids[:, 0], up]
    else:
        z = centroids[skirt, 2]
        key = centroids.copy()
        key[faces, 2] = (z.min() + z.max()) - key[faces, 2]
    rows = np.flatnonzero(others)
    return labels[rows[cKDTree(key[rows]).query(key[faces])[1]]]


def hang_levels(prob, labels, classes, allowed, garment, cut_graph, cut):
    """``(prob, labels, notes)`` with the levels of the sides that hang from the top
    (:func:`hung_from_top`) put back below a base, and the graph cut ``cut(prob,
    allowed)`` run again: copied from the other side's tiers (:func:`_tiers_across`) where
    that side has a base and levels; otherwise moved up one.  ``garment`` the mesh the
    labels label."""
    from garment_studio.pattern.labels import display_name

    hung = hung_from_top(labels, classes, cut_graph, allowed)
    if not hung:
        return prob, labels, []
    prob = np.array(prob, dtype=np.float64, copy=True)
    present = set(np.unique(labels).tolist())
    notes = []
    for side in hung:
        base, levels = side_classes(classes, side)
        other = "back" if side == "front" else "front"
        other_base, other_levels = side_classes(classes, other)
        hung_note = (
            f"the {display_name(classes[levels[0]])} hung from the top, not from the {display_name(classes[base])}"
        )
        if other not in hung and other_base in present and present & set(other_levels):
            faces = np.isin(labels, [base, *levels])
            copied = _tiers_across(labels, garment, cut_graph, faces, np.isin(labels, [other_base, *other_levels]))
            # The other side's class k is this side's class k.
            to_ours = dict(zip([other_base, *other_levels], [base, *levels], strict=True))
            rows = np.flatnonzero(faces)
            ours = np.array([to_ours[int(c)] for c in copied])
            side_cols = [base, *levels]
            mass = prob[np.ix_(rows, side_cols)].sum(axis=1)
            prob[np.ix_(rows, side_cols)] = (1.0 - COPY_CONFIDENCE) / len(side_cols) * mass[:, None]
            prob[rows, ours] += COPY_CONFIDENCE * mass
            notes.append(f"{hung_note}: its tiers were copied from the {other}'s")
        else:
            prob[:, base] += prob[:, levels[0]]
            prob[:, levels[:-1]] = prob[:, levels[1:]]
            prob[:, levels[-1]] = 0.0
            notes.append(f"{hung_note}: the levels moved up one")
    return prob, cut(prob, allowed), notes


def mixes_families(labels, classes) -> bool:
    """Whether ``labels`` hold both gores and a skirt's front or back pieces."""
    from garment_studio.segment.gores import GORE_CLASS

    present = [classes[i] for i in np.unique(labels)]
    return any(GORE_CLASS.match(c) for c in present) and any(FRONT_BACK_CLASS.match(c) for c in present)


def one_family(prob, labels, classes, allowed, centroids, cut_graph, cut):
    """``(prob, labels, notes)`` with a front and back skirt's gores given to the pieces
    beside them (see the module), or everything as it was.

    ``centroids`` (m, 3) face centroids, ``cut_graph`` the cut's face pairs (their
    ``area``), ``cut(prob, allowed)`` the graph cut.
    """
    from scipy.spatial import cKDTree

    from garment_studio.segment.gores import GORE_CLASS
    from garment_studio.segment.graphcut import without_classes

    gores = [i for i, c in enumerate(classes) if GORE_CLASS.match(c)]
    front_back = [i for i, c in enumerate(classes) if FRONT_BACK_CLASS.match(c)]
    area = np.asarray(cut_graph.area, dtype=np.float64)
    in_gores, in_front_back = np.isin(labels, gores), np.isin(labels, front_back)
    if not in_gores.any() or area[in_front_back].sum() <= area[in_gores].sum():
        return prob, labels, []
    # A face's gore probability goes to its side of the skirt's front/back mid-plane (the
    # nearest front or back piece may be across the skirt, where the network gave most
    # of one side to gores), to the nearest of that side's pieces, base or level.
    z = centroids[:, 2]
    mid = 0.5 * (z[in_gores | in_front_back].min() + z[in_gores | in_front_back].max())
    prob = np.array(prob, dtype=np.float64, copy=True)
    for side, here in (("front", z > mid), ("back", z <= mid)):
        base, levels = side_classes(classes, side)
        rows = np.flatnonzero(here)  # every face's gore probability, not only the gores' faces
        keep = np.flatnonzero(np.isin(labels, [base, *levels]))
        if not len(rows) or (not len(keep) and base < 0):
            continue
        nearest = labels[keep[cKDTree(centroids[keep]).query(centroids[rows])[1]]] if len(keep) else base
        prob[rows, nearest] += prob[np.ix_(rows, gores)].sum(axis=1)
    share = 100 * area[in_gores].sum() / area[in_gores | in_front_back].sum()
    prob, allowed = without_classes(prob, gores, allowed)
    note = f"the network gave {share:.0f} % of a skirt cut as a front and a back to gores: they went to the pieces beside them"
    return prob, cut(prob, allowed), [note]

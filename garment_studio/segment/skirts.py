"""A skirt's pieces as GarmentCode cuts them: levels hang from the base, and gores and
front and back pieces do not mix.

A tiered skirt is a base piece on each side (``skirt_front``, ``skirt_back``) sewn
to the waistband or the bodice, and levels below it (``skirt_front_0``,
``skirt_front_1``, ...), each sewn to the hem of the one above.  The corpus has two
tiered designs, one with a short base over a long level and one with a long base
over a short level, and the shipped model, trained on the first, gives the
second's whole front to the level and the back's sides too: levels hanging from the
waistband, which no tiered skirt has.  Where the labels hang a side's levels from
its top piece (its half of the waistband or bodice), or give a side levels and no
base at all (which hang from nothing), and the other side has a base
and levels that do not, the hung side takes the other side's tiers at the
same distance up from the hem: the tiers go round the skirt, and a level is as long
front and back where the base above it may not be (on the corpus's tiered skirts
with one side's base and level both labelled level 0, 98.9-99.5 % of the faces come
out right; mirrored front to back instead, 74 % on the asymmetric one).  Otherwise
(both sides hang, or the other has no tiers) the tier seam of a skirt with one level
goes where the gathers stop (:func:`gathered_seam_height`): the tier seam is usually
gathered, the level's top eased onto the base's hem, and shows no seam line, but the
gathers wrinkle the level up to the seam and the base hardly at all.  Where no such
step shows, or the skirt has more levels, the tier seams go evenly up the side from
the hem, the guess nearest on average (see :func:`_tiers_evenly`).  A level left on
one side only goes through segment.halves like a band's lone half, and joins the
piece it hangs from when dropped.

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
# A face whose tier is copied or spaced gets this probability for its class there.
COPY_CONFIDENCE = 0.9
# A gathered tier seam: over the height above the hem (GATHER_BINS bins of the skirt's
# height, smoothed over three), the faces' roughness (the mean dihedral angle of their
# edges) within GATHER_WINDOW bins below the seam reaches GATHER_CONTRAST times the
# median of the 2 GATHER_WINDOW bins above; the seam is where the roughness falls
# GATHER_FALL of the way from that peak to that median (at half the fall, the wrinkles
# the gathers throw onto the base put it some 0.03 of the height too high).  The
# corpus's two tiered skirts (a level eased 1.38 and 1.15 times onto the base's hem),
# true labels, as simulated / remeshed / subdivided: contrast 1.88 / 1.44 / 1.84 and
# 2.02 / 1.52 / 1.99, faces on the right side of the seam found 97.2 / 96.7 / 97.8 and
# 97.2 / 93.1 / 97.2 % (a seam at one height at best: 97.9 / 97.8 % as simulated).
# Skirts without levels show such steps too (1.2-1.9: a yoke's or waistband's
# gathers): the rule only places a seam the labels say is there.
GATHER_BINS = 40
GATHER_WINDOW = 4
GATHER_CONTRAST = 1.3
GATHER_FALL = 0.7
# A side that does not hang keeps its tiers (and lends them to a hung side) where its
# tier seam (the median height of its base-to-level boundary) lies within this share
# of the skirt's height of the gathers': the corpus's tiered skirts, true labels, as
# simulated, remeshed and subdivided, 0.004-0.030 off but for the remeshed
# skirt_1004_001's back, 0.072; the shipped model's back of the remeshed
# skirt_2003_002, a base only along the waistband, 0.36.
GATHER_AGREE = 0.15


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


def hung_from_top(labels, classes, cut_graph, allowed, bare: bool = True) -> list[str]:
    """The sides (``"front"``, ``"back"``) whose levels touch the side's top pieces (its
    waistband half, its bodice pieces) along more than HUNG_SHARE of the boundary the
    side's skirt pieces share with them, or that have levels and no base at all (a level
    hangs from a base: a fold model labelled skirt_2003_002's whole front level 0, and
    no front waistband for it to touch; not with ``bare`` False).  Only sides whose base
    is allowed (``allowed``: class indices) count."""
    present = set(np.unique(labels).tolist())
    allowed = set(np.asarray(allowed, dtype=np.int64).tolist())
    out = []
    for side in SIDES:
        base, levels = side_classes(classes, side)
        top = [i for i, c in enumerate(classes) if re.match(rf"(waistband|torso)_{side}", c) and i in present]
        if bare and base in allowed and base not in present and present & set(levels):
            out.append(side)
        elif base in allowed and top:
            level_contact = _contact(labels, cut_graph, levels, top)
            if level_contact > HUNG_SHARE * (level_contact + _contact(labels, cut_graph, [base], top)):
                out.append(side)
    return out


def _height_above_hem(vertices, faces, cut_graph, skirt) -> np.ndarray | None:
    """(m,) the surface distance of every ``skirt`` face (bool) from the skirt's hem (the
    mesh boundary loop the skirt runs along; faces it does not reach at the largest
    distance found, other faces inf), or None where the skirt has no hem.  ``vertices``
    in the garment frame, ``faces`` (m, 3)."""
    from garment_studio.segment.bands import boundary_edges, hem_distance

    centroids = vertices[faces].mean(axis=1)
    up = hem_distance(boundary_edges(vertices, faces), centroids, cut_graph.pairs, skirt, height=centroids[:, 1])
    if up is None:
        return None
    unreached = skirt & ~np.isfinite(up)
    up[unreached] = np.max(up[skirt & np.isfinite(up)], initial=0.0)
    return up


def _tiers_across(labels, centroids, up, faces, others) -> np.ndarray:
    """The labels of the ``others`` faces (bool) at the places of the ``faces`` (bool) on
    the other side of the skirt: the same distance across the body and the same surface
    distance ``up`` from the hem (:func:`_height_above_hem`; a level is as long front and
    back, the base above it may not be, as an asymmetric skirt's), or the nearest mirror
    image through the front/back mid-plane where the skirt has no hem (``up`` None)."""
    from scipy.spatial import cKDTree

    if up is not None:
        key = np.c_[centroids[:, 0], up]
    else:
        z = centroids[faces | others, 2]
        key = centroids.copy()
        key[faces, 2] = (z.min() + z.max()) - key[faces, 2]
    rows = np.flatnonzero(others)
    return labels[rows[cKDTree(key[rows]).query(key[faces])[1]]]


def roughness_step(profile: np.ndarray, window: int = GATHER_WINDOW) -> tuple[float, float] | None:
    """``(contrast, position)`` of the strongest step down of a roughness ``profile``
    (per bin, rough bins first): the roughest of the ``window`` bins before a bin
    boundary over the median of the 2 ``window`` after it (the cloth away from the
    seam may wrinkle as much as the gathers, and the far end may lie flat: no median
    over the rest), and where the profile falls GATHER_FALL of the way from that peak
    to that median (in bins, fractional); None where the profile is too short or it
    does not fall below that level before its end."""
    w = window
    if len(profile) < 3 * w or not profile.max() > 0:
        return None
    contrast, s = max(
        (profile[s - w : s].max() / max(float(np.median(profile[s : s + 2 * w])), 1e-18), s)
        for s in range(w, len(profile) - 2 * w + 1)
    )
    peak, after = s - w + int(np.argmax(profile[s - w : s])), float(np.median(profile[s : s + 2 * w]))
    level = after + GATHER_FALL * (profile[peak] - after)
    j = peak
    while j + 1 < len(profile) and profile[j + 1] > level:
        j += 1
    if j + 1 == len(profile):
        return None
    between = (profile[j] - level) / max(profile[j] - profile[j + 1], 1e-18)  # bin centres j and j + 1
    return float(contrast), j + 0.5 + between


def roughness_profile(coordinate, region, bin_size: float, n_bins: int, roughness, area) -> np.ndarray | None:
    """The area-weighted mean ``roughness`` of the ``region`` faces in each of ``n_bins``
    bins of ``bin_size`` of their ``coordinate`` (per face; a face at the far end goes in
    the last bin, one past it or at an infinite coordinate in none), smoothed over three
    bins; None where a bin holds no face (a mesh too coarse for the bins: no profile)."""
    inside = region & np.isfinite(coordinate) & (coordinate <= n_bins * bin_size)
    bins = np.minimum((coordinate[inside] / bin_size).astype(np.int64), n_bins - 1)
    weight = np.bincount(bins, area[inside], n_bins)
    if n_bins == 0 or not np.all(weight > 0):
        return None
    profile = np.bincount(bins, area[inside] * roughness[inside], n_bins) / weight
    return np.convolve(np.r_[profile[0], profile, profile[-1]], [0.25, 0.5, 0.25], "valid")


def gathered_seam_height(up, roughness, area, region) -> float | None:
    """The height above the hem ``up`` of a gathered tier seam round the ``region``
    faces (bool), where the gathers' wrinkles stop (see GATHER_CONTRAST), or None where
    no such step shows.  ``roughness`` per face (segment.features.face_roughness), ``area``
    per face."""
    rows = region & np.isfinite(up)
    height = float(up[rows].max(initial=0.0)) if rows.any() else 0.0
    if height <= 0.0:
        return None
    profile = roughness_profile(up, rows, height / GATHER_BINS, GATHER_BINS, roughness, area)
    if profile is None:
        return None
    step = roughness_step(profile)
    if step is None or step[0] < GATHER_CONTRAST:
        return None
    return step[1] / GATHER_BINS * height


def _tiers_evenly(up, faces, tiers) -> np.ndarray:
    """The classes of the ``faces`` (bool) of a side whose tiers nothing shows: the side's
    height ``up`` above the hem (:func:`_height_above_hem`; all the top tier where
    None) in equal parts, ``tiers`` the classes from the hem up.  GarmentCode puts a
    tiered skirt's tier seam anywhere from 20 to 80 % of the way down: halfway is off by
    15 % of the length on average, calling it all base or all level by 50 %."""
    if up is None:
        return np.full(int(faces.sum()), tiers[-1])
    height = up[faces]
    part = np.minimum((height / max(float(height.max()), 1e-12) * len(tiers)).astype(np.int64), len(tiers) - 1)
    return np.asarray(tiers)[part]


def _tier_seam_height(labels, up, graph, base, level) -> float | None:
    """The median height ``up`` above the hem of the labels' seam between a side's
    ``base`` and its first ``level`` (class indices), or None where they do not meet."""
    a, b = labels[graph.pairs[:, 0]], labels[graph.pairs[:, 1]]
    meet = ((a == base) & (b == level)) | ((a == level) & (b == base))
    heights = 0.5 * (up[graph.pairs[meet, 0]] + up[graph.pairs[meet, 1]])
    heights = heights[np.isfinite(heights)]
    return float(np.median(heights)) if len(heights) else None


def hang_levels(prob, labels, classes, allowed, garment, cut_graph, cut):
    """``(prob, labels, notes)`` with the levels of the sides that hang from the top
    (:func:`hung_from_top`) put back below a base, and the graph cut ``cut(prob,
    allowed, firm)`` run again (``firm``: the faces near a tier seam the gathers placed).

    A hung side copies the other side's tiers (:func:`_tiers_across`) where that side
    has a base and levels that do not hang, and a tier seam no more than GATHER_AGREE of
    the skirt's height from the gathers' (where they show); otherwise its tier seam goes
    where the gathers stop (:func:`gathered_seam_height`; the other side's too where it
    has one level and its seam lies that far off them), or its tiers are spaced evenly
    up the side where none show (:func:`_tiers_evenly`).  ``garment`` the mesh the
    labels label."""
    from garment_studio.pattern.labels import display_name
    from garment_studio.segment.features import face_roughness, normalised_vertices
    from garment_studio.segment.graphcut import give_to

    hung = hung_from_top(labels, classes, cut_graph, allowed)
    if not hung:
        return prob, labels, []
    touching = hung_from_top(labels, classes, cut_graph, allowed, bare=False)
    prob = np.array(prob, dtype=np.float64, copy=True)
    present = set(np.unique(labels).tolist())
    allowed_set = set(np.asarray(allowed, dtype=np.int64).tolist())
    pieces = {side: side_classes(classes, side) for side in SIDES}
    on_side = {side: np.isin(labels, [base, *levels]) for side, (base, levels) in pieces.items()}
    # The labels do not change until the cut at the end: one height for both sides.
    V = normalised_vertices(garment)[0]
    centroids = V[garment.faces].mean(axis=1)
    skirt = on_side["front"] | on_side["back"]
    up = _height_above_hem(V, garment.faces, cut_graph, skirt)
    seam = None if up is None else gathered_seam_height(up, face_roughness(cut_graph), cut_graph.area, skirt)
    # A side that does not hang, with one level, whose tier seam the gathers contradict,
    # is redone too (the gathers place one tier seam; a side with more keeps its tiers).
    redo = list(hung)
    if seam is not None:
        height = float(up[skirt & np.isfinite(up)].max())
        for side in SIDES:
            base, levels = pieces[side]
            one_level = bool(levels) and [c for c in levels if c in present] == [levels[0]]
            if side in hung or base not in present or not one_level:
                continue
            at = _tier_seam_height(labels, up, cut_graph, base, levels[0])
            if at is not None and abs(at - seam) > GATHER_AGREE * height:
                redo.append(side)
    notes, placed = [], np.zeros(len(labels), dtype=bool)
    for side in redo:
        other = "back" if side == "front" else "front"
        (base, levels), (other_base, other_levels) = pieces[side], pieces[other]
        faces = on_side[side]
        if side in hung and side not in touching:
            said = f"the {display_name(classes[levels[0]])} had no {display_name(classes[base])} above it"
        elif side in hung:
            said = (
                f"the {display_name(classes[levels[0]])} hung from the top, not from the {display_name(classes[base])}"
            )
        else:
            said = f"the {display_name(classes[base])}'s tier seam was off the gathers"
        if other not in redo and other_base in present and present & set(other_levels):
            copied = _tiers_across(labels, centroids, up, faces, on_side[other])
            # The other side's level k is this side's level k (its last allowed where it
            # has fewer, its base where none is).
            mine = [c for c in levels if c in allowed_set] or [base]
            ours = {other_base: base} | {c: mine[min(k, len(mine) - 1)] for k, c in enumerate(other_levels)}
            target = np.array([ours[int(c)] for c in copied])
            notes.append(f"{said}: its tiers were copied from the {other}'s")
        else:
            had = [c for c in levels if np.isin(c, labels[faces])]
            tiers = [base, *levels[: len(had)]][::-1]  # from the hem up
            if len(tiers) == 2 and seam is not None:
                target = np.where(up[faces] < seam, tiers[0], tiers[1])
                # Near the seam placed, the data term keeps its weight (see the return).
                placed |= faces & (np.abs(up - seam) <= GATHER_AGREE * height)
                notes.append(f"{said}: its tier seam was put where the gathers stop")
            else:
                target = _tiers_evenly(up, faces, tiers)
                notes.append(f"{said}: its tiers were spaced evenly up the skirt (no seam shows them)")
        rows = np.flatnonzero(faces)
        columns = [c for c in (base, *levels) if c in allowed_set]
        give_to(prob, rows, target, columns, COPY_CONFIDENCE)
    # The seam lines near a tier seam the gathers placed are the side seams', which would
    # pull it along them: the data term keeps its weight there (refine's ``firm``).
    return prob, cut(prob, allowed, firm=placed), notes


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
    # A face's gore probability goes to its own piece where it is a front or back piece's,
    # else to its side of the skirt's front/back mid-plane (the nearest front or back
    # piece may be across the skirt, where the network gave most of one side to gores),
    # to the nearest of that side's pieces, base or level.
    z = centroids[:, 2]
    mid = 0.5 * (z[in_gores | in_front_back].min() + z[in_gores | in_front_back].max())
    target = np.where(in_front_back, labels, -1)
    for side, here in (("front", z > mid), ("back", z <= mid)):
        base, levels = side_classes(classes, side)
        rows = np.flatnonzero(here & ~in_front_back)
        keep = np.flatnonzero(np.isin(labels, [base, *levels]))
        if len(keep):
            target[rows] = labels[keep[cKDTree(centroids[keep]).query(centroids[rows])[1]]]
        elif base >= 0:
            target[rows] = base
    rows = np.flatnonzero(target >= 0)
    prob = np.array(prob, dtype=np.float64, copy=True)
    prob[rows, target[rows]] += prob[np.ix_(rows, gores)].sum(axis=1)
    share = 100 * area[in_gores].sum() / area[in_gores | in_front_back].sum()
    prob, allowed = without_classes(prob, gores, allowed)
    note = f"the network gave {share:.0f} % of a skirt cut as a front and a back to gores: they went to the pieces beside them"
    return prob, cut(prob, allowed), [note]

"""A dress's waistband between the two ring seams at its waist.

A GarmentCode dress with a waistband is a bodice, a waistband and a skirt, one above
the other: the waistband's seams go all the way round the body, and a mesh
simulated panel by panel shows them as ring seams (seam lines at one surface
distance from the hem, found as segment.bands finds a trouser leg's).  A network
unsure of the waistband leaves gaps in it, through which the bodice runs down into
the skirt: the godet dress dress_1001_001's front waistband (after segment.halves
completed it) was a strip with the right-front bodice going round its end and
spreading 673 faces over the skirt, though the labels' waistband sat at the right
height (its 10th-90th percentile distances from the hem within 0.001 of the truth's).

Where two ring seams show around the garment's body within WAIST_WIDTH of each
other and bracket the labels' waistband (its median distance from the hem between
them), the faces between them are the waistband, those below them the skirt and
those above them the bodice: a face labelled otherwise gets the label of the
nearest face labelled as its place allows (in the waistband, the half of its own
side of the body), and the graph cut runs again.  Faces within MARGIN of a ring
seam keep their labels for the cut to settle on the seam.  Three other corpus
dresses have a waistband: dress_2001_003 and dress_2002_004, whose skirts are
gathered onto it (their waistband's top ring shows, the seam under the gathers
does not: the skirt wrinkles instead), and rand1_002, whose waist shows no ring.

A skirt's or trousers' waistband at the garment's opening is found another way
(:func:`gathered_waistband`): where the waistband is gathered onto the body (an
elastic waist, a paper-bag waist) its cloth wrinkles and the piece below it hardly
at all, so the faces' roughness (segment.features.face_roughness) over the surface
distance from the waist opening falls steeply at its seam, also where the mesh shows
no seam line (a scan, a remeshed export), and the network, which sees no seam
there, puts the seam too low or too high.
"""

from __future__ import annotations

import re

import numpy as np

WAISTBAND_CLASS = re.compile(r"waistband_(front|back)$")
BODICE_CLASS = re.compile(r"torso_")
SKIRT_CLASS = re.compile(r"skirt_")
# The two ring seams of a waistband lie at most this far apart (the garment's scale):
# the corpus's waistbands are 0.02-0.12 wide.
WAIST_WIDTH = 0.15
# A ring seam's edges lie within RING_REACH of its distance from the hem (the
# corpus's ringed waistband: its true seams 0.027 off at most); a face within MARGIN
# of the ring's nearest edge keeps its label for the cut to settle (the true labels
# reach 0.02 past it).
RING_REACH = 0.03
MARGIN = 0.025
# A relabelled face gets this probability for its new class.
WAIST_CONFIDENCE = 0.9
# A gathered waistband's seam: over the surface distance from the waist opening (bins
# of STEP_BIN of the garment's scale, out to STEP_LIMIT), the roughness falls at least
# GATHERED_WAISTBAND times (see segment.skirts.roughness_step).  Corpus skirts and
# trousers with a waistband, true labels, as simulated and remeshed: the three trousers
# whose waistbands wrinkle 3.75-13.92, the step within 0.006 of the true seam
# (pants_2003_001 3.75-4.61, pants_2004_001, pants_4001_001 11-14); skirt_1004_001's
# 2.35-2.48 (at its seam too) and the others at most 1.40, but for pants_2002_001,
# whose top edge wrinkles 0.024 below the opening (2.23-2.24), inside a waistband
# 0.29-0.30 deep (the corpus's shallowest 0.025): no skirt of the corpus reaches the
# bar.  Faces within STEP_MARGIN of the step keep their labels for the cut to settle
# on the seam.
GATHERED_WAISTBAND = 3.0
# ... and the labels change only where that moves at least this share of the garment's
# area: the cut run again also moves other boundaries a little (a fold model's
# pants_4001_001, whose waistband the labels had right, 0.1 % moved: 85.98 -> 85.09 %).
STEP_MIN_MOVED = 0.005
STEP_BIN = 0.005
STEP_LIMIT = 0.25
STEP_MARGIN = 0.005


def waist_rings(labels, classes, garment, graph):
    """``(lower, upper, dist, body)``: per face, the distances from the hem of the two
    ring seams around the waistband the labels have, where they pass nearest the face,
    and the face's own distance from the hem (inf off the body); and the body's faces
    (bodice, waistband and skirt, bool).  None where the labels have no waistband, the
    garment no hem below it, or no two ring seams bracket it (see the module)."""
    from scipy.spatial import cKDTree

    from garment_studio.mesh.topology import seam_line_edges
    from garment_studio.segment.bands import boundary_edges, hem_distance, pairs_across, ring_seams
    from garment_studio.segment.features import normalised_vertices

    kinds = np.array(
        [
            3 if WAISTBAND_CLASS.match(c) else 2 if BODICE_CLASS.match(c) else 1 if SKIRT_CLASS.match(c) else 0
            for c in classes
        ]
    )
    kind = kinds[labels]
    if graph.pair_continuation is None or not (kind == 3).any() or not (kind == 1).any() or not (kind == 2).any():
        return None
    on_line = seam_line_edges(graph.pair_continuation, graph.pair_length)
    if not on_line.any():
        return None
    V = normalised_vertices(garment)[0]
    centroids = V[garment.faces].mean(axis=1)
    body = kind > 0
    dist = hem_distance(boundary_edges(V, garment.faces), centroids, graph.pairs, body, height=centroids[:, 1])
    if dist is None:
        return None
    reach = dist[np.isfinite(dist)]
    rings, _ = ring_seams(dist, centroids, body, graph.pairs, graph.pair_length, on_line, float(reach.max()))
    waistband = dist[(kind == 3) & np.isfinite(dist)]
    if not len(waistband):
        return None
    at = float(np.median(waistband))
    for lower, upper in zip(rings[:-1], rings[1:], strict=True):
        if lower < at < upper and upper - lower <= WAIST_WIDTH:
            break
    else:
        return None
    # Each face's own height of each ring seam: that of the nearest seam-line edge
    # running round the body (not up it, as a godet's seams do) within RING_REACH of
    # the ring (the seam wanders round the body).
    a, b = graph.pairs[:, 0], graph.pairs[:, 1]
    inside, lo, hi, across = pairs_across(dist, centroids, body, graph.pairs, graph.pair_length)
    mid = 0.5 * (lo + hi)
    heights = []
    for ring in (lower, upper):
        edges = np.flatnonzero(
            on_line & inside & (across >= 0.5 * graph.pair_length) & (np.abs(mid - ring) <= RING_REACH)
        )
        if not len(edges):
            return None  # the ring's seam lines run up the body more than round it
        where = 0.5 * (centroids[a[edges]] + centroids[b[edges]])
        heights.append(mid[edges][cKDTree(where).query(centroids)[1]])
    return heights[0], heights[1], dist, body


def close_waistband(prob, labels, classes, allowed, garment, cut_graph, cut):
    """``(prob, labels, notes)`` with the body's faces put on their side of the waist's
    ring seams (see the module) and the graph cut ``cut(prob, allowed)`` run again, or
    everything as it was where :func:`waist_rings` finds no waist."""
    from scipy.spatial import cKDTree

    from garment_studio.segment.features import normalised_vertices
    from garment_studio.segment.graphcut import give_to

    found = waist_rings(labels, classes, garment, cut_graph)
    if found is None:
        return prob, labels, []
    lower, upper, dist, body = found
    allowed_set = set(np.asarray(allowed, dtype=np.int64).tolist())
    pattern = {"skirt": SKIRT_CLASS, "waistband": WAISTBAND_CLASS, "bodice": BODICE_CLASS}
    columns = {
        place: [i for i, c in enumerate(classes) if p.match(c) and i in allowed_set] for place, p in pattern.items()
    }
    near_ring = (np.abs(dist - lower) <= MARGIN) | (np.abs(dist - upper) <= MARGIN)
    place = np.where(dist < lower, "skirt", np.where(dist > upper, "bodice", "waistband"))
    centroids = normalised_vertices(garment)[0][garment.faces].mean(axis=1)
    body_cols = [i for cols in columns.values() for i in cols]
    prob = np.array(prob, dtype=np.float64, copy=True)
    moved = 0.0
    index = {c: i for i, c in enumerate(classes)}
    for name, cols in columns.items():
        here = body & np.isfinite(dist) & ~near_ring & (place == name)
        wrong = here & ~np.isin(labels, cols)
        right = np.flatnonzero(here & np.isin(labels, cols))
        if not wrong.any() or not len(right):
            continue
        rows = np.flatnonzero(wrong)
        target = labels[right[cKDTree(centroids[right]).query(centroids[rows])[1]]]
        if name == "waistband":
            # The face's own side of the body (its class says front or back) picks the
            # waistband's half: where the labels have one half, the nearest is that one.
            for side in ("front", "back"):
                half = index.get(f"waistband_{side}", -1)
                if half in cols:
                    target = np.where([f"_{side}" in classes[c] for c in labels[rows]], half, target)
        give_to(prob, rows, target, body_cols, WAIST_CONFIDENCE)
        moved += float(cut_graph.area[rows].sum())
    if moved == 0.0:
        return prob, labels, []
    share = 100 * moved / float(cut_graph.area.sum())
    note = f"{share:.1f} % of the garment lay on the wrong side of the waistband's ring seams: it went to its side"
    return prob, cut(prob, allowed), [note]


def waistband_step(labels, classes, garment, graph):
    """``(seam, dist)``: the distance from the waist opening of a gathered waistband's
    seam (see GATHERED_WAISTBAND) and every face's (inf where the opening does not
    reach), or None where the labels' waistband runs along no opening of the mesh (a
    dress's) or no such step shows."""
    from garment_studio.segment.bands import boundary_edges, hem_distance
    from garment_studio.segment.features import face_roughness, normalised_vertices
    from garment_studio.segment.skirts import GATHER_WINDOW, roughness_profile, roughness_step

    waistband = np.isin(labels, [i for i, c in enumerate(classes) if WAISTBAND_CLASS.match(c)])
    if not waistband.any() or waistband.all():
        return None
    V = normalised_vertices(garment)[0]
    everything = np.ones(len(labels), dtype=bool)
    # The waist opening is the waistband's "hem"; the distance runs over the whole garment.
    dist = hem_distance(
        boundary_edges(V, garment.faces), V[garment.faces].mean(axis=1), graph.pairs, waistband, reach=everything
    )
    if dist is None:
        return None
    n_bins = int(STEP_LIMIT / STEP_BIN) + 2 * GATHER_WINDOW
    profile = roughness_profile(dist, everything, STEP_BIN, n_bins, face_roughness(graph), graph.area)
    step = None if profile is None else roughness_step(profile)
    if step is None or step[0] < GATHERED_WAISTBAND:
        return None
    return step[1] * STEP_BIN, dist


def gathered_waistband(prob, labels, classes, allowed, garment, cut_graph, cut):
    """``(prob, labels, notes)`` with a gathered waistband's seam where its wrinkles stop
    (:func:`waistband_step`): faces nearer the opening than the step go to the
    nearest waistband face's half (the labels have both: the step needs the waistband
    all round the opening), waistband faces beyond it to the nearest piece there, and
    the graph cut ``cut(prob, allowed)`` runs again;
    everything as it was where no step shows."""
    from scipy.spatial import cKDTree

    from garment_studio.segment.features import normalised_vertices
    from garment_studio.segment.graphcut import give_to

    found = waistband_step(labels, classes, garment, cut_graph)
    if found is None:
        return prob, labels, []
    seam, dist = found
    waistband_cols = [i for i, c in enumerate(classes) if WAISTBAND_CLASS.match(c)]
    waistband = np.isin(labels, waistband_cols)
    centroids = normalised_vertices(garment)[0][garment.faces].mean(axis=1)
    above = np.isfinite(dist) & (dist < seam - STEP_MARGIN)
    below = np.isfinite(dist) & (dist > seam + STEP_MARGIN)
    columns = np.union1d(np.asarray(allowed, dtype=np.int64), np.unique(labels))  # and the classes a step added
    original, prob = prob, np.array(prob, dtype=np.float64, copy=True)
    moved = 0.0
    # The cut runs on the whole data term again: a face already labelled right whose
    # data term still prefers the other side (a step before took it there) is set too.
    prefers_waistband = np.isin(prob.argmax(axis=1), waistband_cols)
    for side, into in ((above, True), (below, False)):
        right = side & (waistband == into)
        rows = np.flatnonzero(side & ~(right & (prefers_waistband == into)))
        nearest = np.flatnonzero(right)
        if not len(rows) or not len(nearest):
            continue
        target = labels[rows].copy()
        moving = ~right[rows]
        target[moving] = labels[nearest[cKDTree(centroids[nearest]).query(centroids[rows[moving]])[1]]]
        give_to(prob, rows, target, columns, WAIST_CONFIDENCE)
        moved += float(cut_graph.area[rows[moving]].sum())
    share = 100 * moved / float(cut_graph.area.sum())
    if share < 100 * STEP_MIN_MOVED:
        return original, labels, []
    note = (
        f"{share:.1f} % of the garment lay on the wrong side of the waistband's seam, where its gathers stop: "
        "it went to its side"
    )
    return prob, cut(prob, allowed), [note]

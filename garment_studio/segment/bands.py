"""Trouser legs' cuffs and flares found on the mesh's ring seams.

A GarmentCode trouser leg may end in a cuff (a straight band, ``pants_cuff_*``), a
flared cuff (``pants_cuff_skirt_*``) or a cuff and a flare below it.  Where the
bands start and whether they are there at all changes from design to design, and a
network that has not seen a design labels its leg ends with the proportions of the
others: leave-one-design-out, pants_4001_001's knee-length legs ran on through its
cuffs and most of its flares (50 % of the faces right).  A simulated garment is
meshed panel by panel, so a seam around a leg shows as a seam line
(mesh.topology.seam_line_edges) running all the way round at one surface distance
from the hem, unless it is gathered (about half of the corpus's ring seams are).
A gathered ring shows another way, also on a mesh with no seam lines (a scan, a
remeshed export): the gathered side's cloth wrinkles up to it and the other side's
hardly at all, a step in the faces' roughness over the distance from the hem
(:func:`gathered_rings`).  This module finds those rings on each leg and hands the
graph cut a data term in which the faces between the hem and the first ring are the
lowest band, those up to the second ring the cuff above it, and the rest the leg;
front and back stay the network's (the graph cut moves that boundary onto the side
seams).  segment.infer takes it where the labels already have exactly those bands,
where a gathered ring runs through one of the labels' pieces, or where the recount's
boundaries follow the seam lines clearly better: a band the labels have beyond the
rings found may sit on a seam that shows neither way.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

# A ring seam: a peak of the seam-line length over the surface distance from the hem
# (bins of BIN of the garment's scale, smoothed over SMOOTH bins, summed over
# +-WINDOW bins) holding at least this share of the leg's girth there (both counted
# across the leg, see ring_seams).  Corpus trousers, true labels: 4 of the 8 true ring
# seams show, at 0.31-0.85 of the girth (the others, gathered, zig-zag off the seam
# lines), no other peak above 0.1; on the copies subdivided into 4x the faces, whose
# every old edge is a straight chain, true rings 0.43-0.91 and others up to 0.22.
RING_SHARE = 0.26
BIN = 0.005
SMOOTH = 1.5
WINDOW = 3
# A leg's lowest band is a flare where its hem is this many times the girth at its
# top seam (mean over the legs).  Corpus trousers whose rings show: pants_1002_001's
# flares 1.98, pants_2004_001's cuffs 1.12; pants_4001_001's cuff and flare, whose
# seam between does not show, 1.56 (a flare, the larger part); pants_2001_001's short
# flares below long cuffs whose top seam does not show 1.28 (a cuff, wrongly: the
# labels have a flare there, so segment.infer takes that recount only on seam
# evidence, which it lacks).
FLARE_RATIO = 1.4
# Weight of the ring-distance class in the data term (the rest is spread over the
# leg's classes); the graph cut then moves the boundaries onto the seam lines.
BAND_CONFIDENCE = 0.9
# The labels contradict a ring seam where it runs through one of their pieces, both
# faces of its edges the same label, on at least this share of its length.
CROSSED_SHARE = 0.5
# The labels' parts of a leg meet off the rings found on a gathered seam (which shows
# no seam line) where the cloth's roughness (segment.features.face_roughness) within
# GATHER_REACH of the garment's scale below the boundary and above it differs
# GATHERED_STEP times or more: the longer side's gathers wrinkle, the other side is
# flat.  Corpus trousers, true labels: gathered ring seams 1.87-4.73, the others (seam
# lines show them) 1.04-1.39; the network's band boundaries on no seam
# (pants_1002_001's cuffs inside its flares, a fold model's flares on
# pants_2001_001) 1.02-1.54.
GATHER_REACH = 0.05
GATHERED_STEP = 1.7
# A ring seam gathered on one side shows as a roughness step over the distance from
# the hem (segment.skirts.roughness_step, in bins of BIN up to the crotch), also where
# the mesh shows no seam line: the strongest step with the rough side below and the
# strongest with it above, where at least GATHERED_RING.  Corpus trousers, true
# labels, left leg, as simulated / remeshed: the cuffs' and flares' seams of
# pants_1005_001 4.06 / 3.43 and 3.56 / 2.53, pants_2001_001 2.51 / 2.41 and 9.69 /
# 7.12, pants_4001_001 3.25 / 2.58 and 2.42 / 2.02, each within 0.008 of the true seam;
# pants_2004_001's cuff 2.11 / 1.70 and pants_1002_001's flare 1.84 / 1.72 (rings of
# seam lines on the simulated meshes); legs without bands at most 2.15
# (pants_2002_001, 1.55 remeshed).
GATHERED_RING = 2.3
# A leg's hem: a boundary loop holding at least MINOR_LOOP of the mesh's boundary
# length (no small hole), that the leg runs along HEM_SHARE of and the other leg not at all.
MINOR_LOOP = 0.02
HEM_SHARE = 0.75
SIDES = ("left", "right")


def leg_classes(side: str) -> dict[str, tuple[str, str]]:
    """The canonical (front, back) classes of one trouser leg's leg, cuff and flare."""
    return {
        "leg": (f"pants_front_{side}", f"pants_back_{side}"),
        "cuff": (f"pants_cuff_{side}_front", f"pants_cuff_{side}_back"),
        "flare": (f"pants_cuff_skirt_{side}_front", f"pants_cuff_skirt_{side}_back"),
    }


@dataclass(frozen=True)
class BandRecount:
    """What :func:`band_data_term` found."""

    prob: np.ndarray  # (m, C) the data term, the legs' bands recounted
    bands: tuple  # the bands of each leg from the hem up: ("flare",), ("cuff",) or ("flare", "cuff")
    called: bool  # whether the labels already have exactly these bands on every leg
    crossed: bool  # whether on every leg a ring found runs through a labelled piece (CROSSED_SHARE)
    fewer: bool  # whether every leg's labels have these bands and more
    gathered: bool  # whether on some leg the labels' parts meet off the rings where the cloth shows gathers
    # whether on every leg a gathered ring (gathered_rings) lies more than GATHER_REACH
    # from every seam between the labels' parts: a piece runs across a seam the cloth shows
    missed_gathers: bool
    lined: bool  # whether every leg shows a ring of seam lines (not only gathers)
    region: np.ndarray  # (m,) bool, the legs recounted


def boundary_edges(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(face, loop, length)`` of every mesh boundary edge: the face it belongs to, which
    boundary loop (connected chain of boundary edges) it is on, and its length."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    from garment_studio.mesh.topology import edge_topology

    topo = edge_topology(faces)
    face_edge = topo.face_edges.reshape(-1)
    on = topo.boundary[face_edge]  # a boundary edge belongs to one face: it is listed once
    ends = topo.edges[face_edge[on]]
    n = len(vertices)
    _, vertex_loop = connected_components(
        sp.coo_matrix((np.ones(len(ends)), (ends[:, 0], ends[:, 1])), shape=(n, n)), directed=False
    )
    length = np.linalg.norm(vertices[ends[:, 0]] - vertices[ends[:, 1]], axis=1)
    return np.flatnonzero(on) // 3, vertex_loop[ends[:, 0]], length


def hem_faces(boundary, region: np.ndarray, other: np.ndarray, height: np.ndarray | None = None) -> np.ndarray:
    """Faces of ``region`` on its hem: the boundary loop (of at least MINOR_LOOP of the
    boundary's length, not touched by ``other``) that it runs along HEM_SHARE or more of.

    With ``height`` (per face), the lowest such loop: a skirt without a waistband runs
    along its waist opening as fully as along its hem."""
    edge_face, edge_loop, length = boundary
    n_loops = int(edge_loop.max()) + 1 if len(edge_loop) else 0
    total = np.bincount(edge_loop, weights=length, minlength=n_loops)
    share = np.bincount(edge_loop, weights=length * region[edge_face], minlength=n_loops) / np.maximum(total, 1e-300)
    share[total < MINOR_LOOP * length.sum()] = 0.0
    share[np.bincount(edge_loop, weights=other[edge_face], minlength=n_loops) > 0] = 0.0
    if not n_loops or share.max() < HEM_SHARE:
        return np.zeros(0, dtype=np.int64)
    loop = int(np.argmax(share))
    if height is not None:
        level = np.bincount(edge_loop, weights=length * height[edge_face], minlength=n_loops) / np.maximum(
            total, 1e-300
        )
        loop = int(np.argmin(np.where(share >= HEM_SHARE, level, np.inf)))
    return np.unique(edge_face[(edge_loop == loop) & region[edge_face]])


def hem_distance(boundary, centroids, pairs, region, other=None, height=None, reach=None) -> np.ndarray | None:
    """(m,) every ``region`` face's surface distance from the region's hem
    (:func:`hem_faces`, with ``other`` and ``height`` as there), inf off the region and
    where the hem does not reach; None where the region has no hem.  With ``reach``
    (bool per face), the distances run over (and are finite on) those faces instead."""
    from garment_studio.segment.gores import region_distances

    hem = hem_faces(boundary, region, np.zeros_like(region) if other is None else other, height)
    if not len(hem):
        return None
    rows, from_hem = region_distances(centroids, region if reach is None else reach, pairs, [hem])
    dist = np.full(len(region), np.inf)
    dist[rows] = from_hem[0]
    return dist


def pairs_across(dist, centroids, region, pairs, pair_length):
    """``(inside, lo, hi, across)`` per face pair: both faces in ``region`` at a finite
    distance, their lower and higher distance from the hem, and the length the pair's
    shared edge counts across the leg: its length times the share of the step between
    the two faces' centroids that climbs the distance (an edge across the leg fully, a
    seam running up the leg, such as the side seams, hardly at all)."""
    a, b = pairs[:, 0], pairs[:, 1]
    inside = region[a] & region[b] & np.isfinite(dist[a]) & np.isfinite(dist[b])
    lo, hi = np.minimum(dist[a], dist[b]), np.maximum(dist[a], dist[b])
    climb = np.zeros(len(pairs))
    step = np.linalg.norm(centroids[a[inside]] - centroids[b[inside]], axis=1)
    climb[inside] = (hi[inside] - lo[inside]) / np.maximum(step, 1e-12)
    return inside, lo, hi, pair_length * np.clip(climb, 0.0, 1.0)


def ring_seams(dist, centroids, region, pairs, pair_length, on_line, limit, gathered=()):
    """Distances from the hem (sorted) of the ring seams below ``limit``, and the flare:
    the girth just above the hem over the girth at the lowest ring (nan without one).
    Face pairs count across the leg as :func:`pairs_across` says; ``gathered``: rings
    found otherwise (:func:`gathered_rings`), the same ring as a seam line's within
    2 WINDOW bins.
    """
    from scipy.ndimage import gaussian_filter1d

    n_bins = max(1, int(np.floor(limit / BIN - 0.5)) + 1)  # bins whose centre lies below limit
    inside, lo, hi, across = pairs_across(dist, centroids, region, pairs, pair_length)
    mid = 0.5 * (lo + hi)
    line = inside & on_line & (mid < limit)
    hist = np.bincount((mid[line] / BIN).astype(np.int64), weights=across[line], minlength=n_bins)[:n_bins]
    # Girth at each bin centre: the pairs the distance level set crosses.
    steps = np.zeros(n_bins + 1)
    first = np.clip(np.ceil(lo[inside] / BIN - 0.5), 0, n_bins).astype(np.int64)
    last = np.clip(np.ceil(hi[inside] / BIN - 0.5), 0, n_bins).astype(np.int64)
    np.add.at(steps, first, across[inside])
    np.add.at(steps, last, -across[inside])
    girth = np.cumsum(steps)[:n_bins]
    smooth = gaussian_filter1d(hist, SMOOTH, mode="constant")
    peaks = np.flatnonzero((smooth >= np.r_[0.0, smooth[:-1]]) & (smooth > np.r_[smooth[1:], 0.0]))
    mass = np.array([hist[max(0, p - WINDOW) : p + WINDOW + 1].sum() for p in peaks])
    share = mass / np.maximum(girth[peaks], 1e-300)
    # A ring lies above the bins the hem's girth is read from, where the leg has a
    # girth (not in a sliver the level sets barely cross); of two peaks whose windows
    # overlap the stronger is the ring.
    positive = girth[girth > 0]
    usable = (peaks > WINDOW) & (girth[peaks] >= 0.25 * (np.median(positive) if len(positive) else np.inf))
    kept: list[int] = []
    for k in np.argsort(-share):
        if usable[k] and share[k] >= RING_SHARE and all(abs(peaks[k] - peaks[j]) > 2 * WINDOW for j in kept):
            kept.append(int(k))
    found = [(peaks[k] + 0.5) * BIN for k in kept]
    found += [r for r in gathered if r < limit and all(abs(r - f) > 2 * WINDOW * BIN for f in found)]
    rings = np.sort(np.array(found))
    if not len(rings):
        return rings, float("nan")
    lowest = min(int(rings[0] / BIN), n_bins - 1)
    return rings, float(girth[min(WINDOW, n_bins - 1)] / max(girth[lowest], 1e-300))


def gathered_rings(dist, region, roughness, area, limit) -> list[float]:
    """Distances from the hem of the ``region`` (a leg) where its roughness steps at
    least GATHERED_RING times up the leg, the rough side below and above (see
    GATHERED_RING), below ``limit``; of two within 2 WINDOW bins, the stronger."""
    from garment_studio.segment.skirts import roughness_profile, roughness_step

    n_bins = int(limit / BIN)
    profile = roughness_profile(dist, region, BIN, n_bins, roughness, area)
    if profile is None:
        return []
    steps = []
    for flipped in (False, True):
        step = roughness_step(profile[::-1] if flipped else profile)
        if step is not None and step[0] >= GATHERED_RING:
            steps.append((step[0], (n_bins - step[1] if flipped else step[1]) * BIN))
    steps.sort(reverse=True)
    rings: list[float] = []
    for _, ring in steps:
        if all(abs(ring - r) > 2 * WINDOW * BIN for r in rings):
            rings.append(ring)
    return sorted(rings)


def ring_crossing(ring, dist, centroids, region, labels, pairs, pair_length, on_line) -> float:
    """The share of a ring seam's length (its seam-line face pairs within WINDOW bins of
    the distance ``ring`` from the hem, counted across the leg as :func:`pairs_across` says)
    that runs through one labelled piece, both faces the same label: a seam cannot."""
    inside, lo, hi, across = pairs_across(dist, centroids, region, pairs, pair_length)
    near = inside & on_line & (np.abs(0.5 * (lo + hi) - ring) <= (WINDOW + 0.5) * BIN)
    same = labels[pairs[near, 0]] == labels[pairs[near, 1]]
    return float(across[near][same].sum() / max(across[near].sum(), 1e-300))


def part_seams(labels, parts, region, dist, graph) -> list[float]:
    """The median distance from the hem (``dist`` per face) where each two of the
    labels' ``parts`` of a leg (class index lists: its leg, cuff, flare) meet on the
    ``region`` faces (``graph`` the face pairs); front and back do not count."""
    part = np.full(len(labels), -1)
    for k, classes in enumerate(parts):
        part[region & np.isin(labels, classes)] = k
    a, b = graph.pairs[:, 0], graph.pairs[:, 1]
    seams = []
    for p, q in itertools.combinations(range(len(parts)), 2):
        meet = ((part[a] == p) & (part[b] == q)) | ((part[a] == q) & (part[b] == p))
        at = float(np.median(0.5 * (dist[a[meet]] + dist[b[meet]]))) if meet.any() else np.inf
        if np.isfinite(at):
            seams.append(at)
    return seams


def labelled_gathers(labels, parts, region, dist, rings, roughness, graph) -> bool:
    """Whether the labels' ``parts`` of a leg (:func:`part_seams`) meet on the ``region``
    faces more than GATHER_REACH from every ring (distances from the hem, as ``dist``
    per face) where the cloth shows gathers (GATHERED_STEP): ``roughness`` per face,
    ``graph`` the face pairs."""
    for at in part_seams(labels, parts, region, dist, graph):
        if len(rings) and np.min(np.abs(np.asarray(rings) - at)) <= GATHER_REACH:
            continue
        below = region & (dist > at - GATHER_REACH) & (dist < at)
        above = region & (dist > at) & (dist < at + GATHER_REACH)
        if below.any() and above.any():
            rough_below = np.average(roughness[below], weights=graph.area[below])
            rough_above = np.average(roughness[above], weights=graph.area[above])
            rougher, smoother = max(rough_below, rough_above), min(rough_below, rough_above)
            if rougher > 0 and rougher >= GATHERED_STEP * smoother:
                return True
    return False


def band_data_term(prob, labels, classes, garment, graph, allowed=None):
    """The data term with the trouser legs' bands recounted from the ring seams, or None.

    ``prob`` (m, C) face probabilities, ``labels`` (m,) the cut's labels (class
    indices into ``classes``), ``garment`` the mesh they label, ``graph`` the cut's
    face pairs (with ``pair_continuation``), ``allowed`` the classes the labels may
    use (a template's).  None unless the labels have both trouser legs, both legs
    show one ring seam below the crotch (of seam lines, or gathered: see
    :func:`gathered_rings`) or both two, and
    ``classes`` and ``allowed`` hold their bands.  With one ring the band below it
    is a flare or a cuff by the legs' mean flare (FLARE_RATIO); with two, a flare
    below a cuff.  Above the top ring the leg's faces are the leg's.
    """
    from garment_studio.mesh.topology import seam_line_edges
    from garment_studio.segment.features import face_roughness, normalised_vertices

    index = {c: i for i, c in enumerate(classes)}
    sides = {s: {k: [index.get(c, -1) for c in v] for k, v in leg_classes(s).items()} for s in SIDES}
    if any(i < 0 for s in sides.values() for i in s["leg"]):
        return None
    leg_of = {s: np.isin(labels, [i for v in sides[s].values() for i in v if i >= 0]) for s in SIDES}
    if not all(region.any() for region in leg_of.values()):
        return None
    # Without the edges' continuation no seam line shows, but gathers still may.
    if graph.pair_continuation is None:
        on_line = np.zeros(len(graph.pairs), dtype=bool)
    else:
        on_line = seam_line_edges(graph.pair_continuation, graph.pair_length)
    roughness = face_roughness(graph)
    V = normalised_vertices(garment)[0]
    centroids = V[garment.faces].mean(axis=1)
    boundary = boundary_edges(V, garment.faces)
    pairs = graph.pairs
    a, b = pairs[:, 0], pairs[:, 1]
    legs, gathered_of = {}, {}
    for side, other in zip(SIDES, SIDES[::-1], strict=True):
        region = leg_of[side]
        dist = hem_distance(boundary, centroids, pairs, region, leg_of[other])
        if dist is None:
            return None
        # Up to the crotch: the nearest face (the hem reaches) touching the other leg.
        touch = (region[a] & leg_of[other][b]) | (region[b] & leg_of[other][a])
        near = dist[np.where(region[a[touch]], a[touch], b[touch])]
        reach = dist[np.isfinite(dist)]
        limit = float(near[np.isfinite(near)].min()) if np.isfinite(near).any() else float(reach.max())
        gathered_of[side] = gathered = gathered_rings(dist, region, roughness, graph.area, limit)
        legs[side] = (
            region,
            dist,
            *ring_seams(dist, centroids, region, pairs, graph.pair_length, on_line, limit, gathered),
        )
    # The legs are cut alike: both must show one ring, or both two.
    counts = {len(leg[2]) for leg in legs.values()}
    if len(counts) != 1 or not 1 <= next(iter(counts)) <= 2:
        return None
    if counts == {2}:
        bands = ("flare", "cuff")
    else:
        flare = np.mean([leg[3] for leg in legs.values()])
        bands = ("flare",) if flare >= FLARE_RATIO else ("cuff",)
    allowed = set(range(len(classes)) if allowed is None else np.asarray(allowed).tolist())
    if not all(i in allowed for s in sides.values() for name in bands for i in s[name]):
        return None
    crossed = all(
        max(ring_crossing(r, dist, centroids, region, labels, pairs, graph.pair_length, on_line) for r in rings)
        >= CROSSED_SHARE
        for region, dist, rings, _ in legs.values()
    )
    parts = {side: [[i for i in v if i >= 0] for v in sides[side].values()] for side in SIDES}
    gathered = any(labelled_gathers(labels, parts[side], *legs[side][:3], roughness, graph) for side in SIDES)
    seams_of = {side: part_seams(labels, parts[side], *legs[side][:2], graph) for side in SIDES}
    missed_gathers = all(
        any(all(abs(ring - at) > GATHER_REACH for at in seams_of[side]) for ring in gathered_of[side]) for side in SIDES
    )
    out = np.array(prob, dtype=np.float64, copy=True)
    called, fewer, recounted = True, True, np.zeros(len(labels), dtype=bool)
    for side, (region, dist, rings, _) in legs.items():
        rows = np.flatnonzero(region)
        leg = sides[side]
        fronts = [v[0] for v in leg.values() if v[0] >= 0]
        backs = [v[1] for v in leg.values() if v[1] >= 0]
        front = out[np.ix_(rows, fronts)].sum(axis=1)
        back = out[np.ix_(rows, backs)].sum(axis=1)
        front_share = np.where(front + back > 0, front / np.maximum(front + back, 1e-300), 0.5)
        # Each face's part of the leg: a band, or the leg itself past the top ring.  All
        # the leg's probability goes there, mostly (a cuff the rings do not show goes).
        target = np.array([*bands, "leg"])[np.searchsorted(rings, dist[rows])]
        names = ["leg", *bands]
        share = np.full((len(rows), 2 * len(names)), (1.0 - BAND_CONFIDENCE) / (2 * len(names)))
        for k, name in enumerate(names):
            here = target == name
            share[here, 2 * k] += BAND_CONFIDENCE * front_share[here]
            share[here, 2 * k + 1] += BAND_CONFIDENCE * (1.0 - front_share[here])
        out[np.ix_(rows, fronts + backs)] = 0.0
        out[np.ix_(rows, [i for name in names for i in leg[name]])] = (front + back)[:, None] * share
        # The labels already have exactly these bands on this leg.
        had = {name for name in ("cuff", "flare") if np.isin(labels[rows], [i for i in leg[name] if i >= 0]).any()}
        called &= had == set(bands)
        fewer &= had > set(bands)
        recounted |= region
    lined = all(any(ring not in gathered_of[side] for ring in legs[side][2]) for side in SIDES)
    return BandRecount(out, bands, called, crossed, fewer, gathered, missed_gathers, lined, recounted)

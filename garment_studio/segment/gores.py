"""Gored skirts: the gores counted and numbered from the mesh's seam lines.

A many-panel (gored) skirt's panels are named by number, ``skirt_panel_0`` to
``skirt_panel_<N-1>``, in GarmentCode's order: by angle around the body's up
axis, counter-clockwise seen from above (from the front towards the garment
frame's +right), gore 0 the one on the -right side.  The network cannot count
gores on a design it has not seen: the corpus has three gored garments (7, 8
and 10 gores), and a model trained without one of them labels the held-out
garment's gores with the count and the numbering of the others (10-19 % of its
faces right, leave-one-design-out).  A simulated garment is meshed panel by
panel, so its gore seams show as long vertical seam lines
(mesh.topology.seam_line_edges).  This module counts those seams and hands the
graph cut a data term in which every face belongs to the gore between its two
nearest seams (distances over the surface, so the deep folds of a flared skirt
do not mix gores up).  Where the network calls the skirt gored, segment.infer
takes the recount; where it does not (a model that never saw a gored skirt calls
one a front and a back), only if the recount's boundaries follow the seam lines
clearly better.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

GORE_CLASS = re.compile(r"skirt_panel_(\d+)$")
# The labels call the skirt gored where they give gore classes to at least this share
# of the skirt's body (its panels other than the waistband and the godets).
MIN_GORE_SHARE = 0.5
MIN_GORES = 3
# A seam: a peak of the seam-line length over the angle around the up axis (1-degree
# bins, smoothed over 3 degrees) holding at least this share of the strongest peak's
# length.  Corpus gored garments: true seams 0.26-1.0 of the strongest, other peaks
# 0.05 or less (seam lines off the gore seams: waist shaping, stray straight chains),
# except one beside a gore seam (see SEAM_MIN_GAP_DEG).  A godet skirt's partial seams
# pass too, and are told apart by segment.infer's seam-evidence test, which at a lower
# bar took the subdivided copy of dress_1001_001 for 9 gores (70.6 -> 31.8 %).
SEAM_PEAK_SHARE = 0.2
# ... where the labels already call the skirt gored.  A seam the labels leave half
# outside the skirt shows less: dress_2001_003's at -103 degrees, with a fold model,
# holds 0.27 of the strongest after a graph cut with segment.infer's zone weight at
# 0.06 and just under 0.20 at 0.03 (9 gores of 10 found, 80.1 -> 69.8 %); 0.12 lies
# between the stray peaks' 0.05 and such a seam's 0.2-0.27 on a log scale.
SEAM_PEAK_SHARE_GORED = 0.12
# ... and at least this much seam-line length per unit of the skirt's height (a seam
# running the whole height with no gaps has 1).
SEAM_PEAK_MIN = 0.05
# Two seams are at least this far apart around the body (15 gores: 24 degrees); a
# closer peak is a stray seam line beside a gore seam (dress_2002_004's right side).
SEAM_MIN_GAP_DEG = 15.0
BIN_DEG = 1.0
SMOOTH_DEG = 3.0
# Weight of the seam-distance gore in the data term (the rest is spread over all gores);
# the graph cut then moves the boundaries onto the seam lines between them.
GORE_CONFIDENCE = 0.9


@dataclass(frozen=True)
class GoreRecount:
    """What :func:`gore_data_term` found."""

    prob: np.ndarray  # (m, C) the data term, the skirt's gores recounted
    columns: np.ndarray  # the gore classes found, sorted
    found: int  # the number of gores
    called_gored: bool  # whether the labels gave gore classes to MIN_GORE_SHARE of the skirt's body
    region: np.ndarray  # (m,) bool, the skirt's body in the labels


def _wrap(degrees):
    """Angles (degrees) brought into [-180, 180)."""
    return (degrees + 180) % 360 - 180


def _angles(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Degrees around the up axis (garment frame: right, up, front), 0 at the front."""
    d = points - centre
    return np.degrees(np.arctan2(d[:, 0], d[:, 2]))


def gore_seams(centroids, region, pairs, pair_length, on_line, peak_share: float = SEAM_PEAK_SHARE):
    """The gore seams in ``region`` (m,) bool: peaks of at least ``peak_share`` of the strongest.

    Returns ``(centre, angles (K,) sorted, pair ids of seam-line edges inside the
    region, their angles)``; ``centre`` is the region's mean face centroid.
    """
    centre = centroids[region].mean(axis=0)
    inside = np.flatnonzero(region[pairs[:, 0]] & region[pairs[:, 1]] & on_line)
    mid = 0.5 * (centroids[pairs[inside, 0]] + centroids[pairs[inside, 1]])
    theta = _angles(mid, centre)
    bins = int(round(360 / BIN_DEG))
    hist = np.bincount(((theta + 180) / BIN_DEG).astype(np.int64) % bins, weights=pair_length[inside], minlength=bins)
    from scipy.ndimage import gaussian_filter1d

    smooth = gaussian_filter1d(hist, SMOOTH_DEG / BIN_DEG, mode="wrap")
    peaks = np.flatnonzero((smooth >= np.roll(smooth, 1)) & (smooth > np.roll(smooth, -1)))
    half = int(np.ceil(3 * SMOOTH_DEG / BIN_DEG))
    height = float(np.ptp(centroids[region, 1])) or 1.0
    mass = np.array([hist[(p + np.arange(-half, half + 1)) % bins].sum() for p in peaks]) / height
    keep = (mass >= SEAM_PEAK_MIN) & (mass >= peak_share * (mass.max() if len(mass) else 0.0))
    # Of two peaks closer than SEAM_MIN_GAP_DEG the stronger is the seam.
    kept: list[float] = []
    for k in np.flatnonzero(keep)[np.argsort(-mass[keep])]:
        angle = (peaks[k] + 0.5) * BIN_DEG - 180
        if all(abs(_wrap(angle - a)) >= SEAM_MIN_GAP_DEG for a in kept):
            kept.append(angle)
    angles = np.sort(np.array(kept, dtype=np.float64))
    return centre, angles, inside, theta


def region_distances(centroids, region, pairs, sources) -> tuple[np.ndarray, np.ndarray]:
    """``(rows, dist)``: the faces of ``region`` (m,) bool and their (K, r) surface distance
    (over face centroids, inside the region) from each of the K face-index arrays ``sources``."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    rows = np.flatnonzero(region)
    pos = np.full(len(region), -1, dtype=np.int64)
    pos[rows] = np.arange(len(rows))
    both = region[pairs[:, 0]] & region[pairs[:, 1]]
    a, b = pos[pairs[both, 0]], pos[pairs[both, 1]]
    w = np.linalg.norm(centroids[pairs[both, 0]] - centroids[pairs[both, 1]], axis=1) + 1e-12
    graph = sp.coo_matrix((np.r_[w, w], (np.r_[a, b], np.r_[b, a])), shape=(len(rows), len(rows))).tocsr()
    dist = np.full((len(sources), len(rows)), np.inf)
    for k, faces in enumerate(sources):
        if len(faces):
            dist[k] = dijkstra(graph, indices=pos[faces], min_only=True)
    return rows, dist


def gore_data_term(prob, labels, classes, garment, graph):
    """The data term with the skirt's gores recounted from the seam lines, or None.

    ``prob`` (m, C) face probabilities, ``labels`` (m,) the cut's labels (class
    indices into ``classes``), ``garment`` the mesh they label (its geometry), ``graph``
    the cut's face pairs (with ``pair_continuation``).  None
    unless the labels have a skirt, the mesh shows seam lines and MIN_GORES or
    more gore seams are found on the skirt, no more than ``classes`` has gore
    classes.  Otherwise a :class:`GoreRecount`: on the skirt's body its ``prob``
    has the body's probability in the gore columns, mostly the gore between the
    face's two nearest seams.  Where the labels do not call the skirt gored, the
    seams may be godets', darts' or other straight chains: see segment.infer.
    """
    from garment_studio.mesh.topology import seam_line_edges
    from garment_studio.segment.features import normalised_vertices

    gore_class = {int(m.group(1)): i for i, c in enumerate(classes) if (m := GORE_CLASS.match(c))}
    is_gore = np.zeros(len(classes), dtype=bool)
    is_gore[list(gore_class.values())] = True
    body = np.array([c.startswith("skirt_") and not c.startswith("skirt_insert") for c in classes])
    region = body[labels]
    if graph.pair_continuation is None or not region.any():
        return None
    called_gored = bool(is_gore[labels[region]].mean() >= MIN_GORE_SHARE)
    # Face centroids in the garment frame (right, up, front), only for garments with a skirt.
    centroids = normalised_vertices(garment)[0][garment.faces].mean(axis=1)
    on_line = seam_line_edges(graph.pair_continuation, graph.pair_length)
    share = SEAM_PEAK_SHARE_GORED if called_gored else SEAM_PEAK_SHARE
    centre, seams, seam_pairs, seam_theta = gore_seams(
        centroids, region, graph.pairs, graph.pair_length, on_line, share
    )
    k_seams = len(seams)
    if k_seams < MIN_GORES or any(n not in gore_class for n in range(k_seams)):
        return None
    # Each seam-line edge belongs to the nearest seam, if within 0.4 of the gap to the next.
    off = np.abs(_wrap(seam_theta[:, None] - seams[None, :]))
    nearest = off.argmin(axis=1)
    gap = np.minimum(np.diff(np.r_[seams[-1] - 360, seams]), np.diff(np.r_[seams, seams[0] + 360]))
    seam_of_pair = np.where(off[np.arange(len(nearest)), nearest] < 0.4 * gap[nearest], nearest, -1)
    seam_faces = [np.unique(graph.pairs[seam_pairs[seam_of_pair == k]].reshape(-1)) for k in range(k_seams)]
    rows, dist = region_distances(centroids, region, graph.pairs, seam_faces)
    # Gore j lies between seams j-1 and j (by angle): a face whose two nearest seams
    # are neighbours is in the gore between them; otherwise its angle decides.
    order = np.argsort(dist, axis=0)
    first, second = order[0], order[1]
    between = np.where((second - first) % k_seams == 1, second, np.where((first - second) % k_seams == 1, first, -1))
    # A face no path reaches from two seams (a piece of the skirt cut off from them) goes by its angle.
    between[~np.isfinite(dist[second, np.arange(len(rows))])] = -1
    by_angle = np.searchsorted(seams, _angles(centroids[rows], centre)) % k_seams
    gore_of_face = np.where(between >= 0, between, by_angle)
    # Numbering: gore 0 is the one whose middle is nearest the -right side (-90 degrees).
    middle = seams - 0.5 * ((seams - np.roll(seams, 1)) % 360)
    zero = int(np.argmin(np.abs(_wrap(middle + 90))))
    columns = np.array([gore_class[n] for n in (np.arange(k_seams) - zero) % k_seams])
    out = np.array(prob, dtype=np.float64, copy=True)
    mass = out[np.ix_(rows, np.flatnonzero(body))].sum(axis=1)
    out[np.ix_(rows, np.flatnonzero(body))] = 0.0
    share = np.full((len(rows), k_seams), (1.0 - GORE_CONFIDENCE) / k_seams)
    share[np.arange(len(rows)), gore_of_face] += GORE_CONFIDENCE
    out[np.ix_(rows, columns)] = mass[:, None] * share
    return GoreRecount(out, np.sort(columns), k_seams, called_gored, region)

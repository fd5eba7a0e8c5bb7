"""Godets: wedges sewn into a skirt's front or back piece at the hem, found on seam lines.

A GarmentCode godet (``skirt_insert_{front,back}_k``) is a wedge let into a cut of
the skirt piece from the hem up.  No training garment has one, so the network
labels a godet as the piece around it (the held-out godet dress dress_1001_001:
22 % of its faces).  A simulated garment is meshed panel by panel, so the godet's
seams show as seam lines (mesh.topology.seam_line_edges; 73-84 % of dress_1001_001's
godet boundaries), while a skirt piece has few seam lines inside it.  This module
asks each skirt piece: does the cheapest cut that separates its hem from the rest
of its border (cheap along seam lines, as the graph cut's smoothness is) run on
seam lines, and up the skirt rather than across it (as a waistband's or a tier's
seam would)?  If so, what it cuts off is a panel at the hem inside the piece: its
godets, which meet the hem side by side and are told apart where the cut-off part
narrows between them.  The graph cut then places the godets' boundaries.
"""

from __future__ import annotations

import numpy as np

from garment_studio.segment.bands import boundary_edges, hem_faces

# The piece's hem is cut off along seam lines for at least this share of the cut.
# Corpus, the skirt front and back pieces of the 7 skirts and dresses that have them,
# true labels and the shipped or leave-one-design-out networks' labels (18 pieces): the
# godet dress's two pieces as the network labels them 83 and 87 %, every other 0-22 %;
# true labels with the levels labelled as their base 0-36 %, with the waistband labelled
# as the skirt pieces 0-75 % (which the next check tells apart).
LINE_SHARE = 0.6
# ... and runs up the skirt more than across it: the length-weighted mean of |dy| / |d|,
# d the step between the centroids of the two faces of each cut edge (0 for a cut
# running straight up, 1 straight across), is at most this.  A godet's sides climb to
# its point (dress_1001_001: 0.29, 0.35); a waistband's or a tier's seam runs across
# (the corpus's waistbands labelled as their skirt pieces: 0.56-0.84, skirt_2002_001's
# on seam lines for 71-75 % of their length; levels labelled as their base: 0.65-0.81).
ACROSS_LIMIT = 0.5
# A cut-off part splits where a left-to-right cut through it is shorter than this many
# times the square root of its area: two godets meet at the hem with a tip of the
# piece between them (dress_1001_001: 0.12), a godet cut down its middle is much
# longer (0.39).
NECK_RATIO = 0.25
# Cut-off parts smaller than this share of the piece are no godets.
MIN_SHARE = 0.02
# Weight of a godet's class in the data term on its faces.
CONFIDENCE = 0.9
PIECES = {"skirt_front": "front", "skirt_back": "back"}
# A cut along a seam line costs this share of one elsewhere (as segment.graphcut's
# SEAM_LINE_FACTOR does for the graph cut; at 0.5 the godet dress's cuts leave the seams).
LINE_COST = 0.1


def _min_cut(region: np.ndarray, pairs: np.ndarray, capacity: np.ndarray, source, sink) -> np.ndarray:
    """(m,) bool: the faces of ``region`` on the source side of its minimum cut."""
    import maxflow

    rows = np.flatnonzero(region)
    pos = np.full(len(region), -1, dtype=np.int64)
    pos[rows] = np.arange(len(rows))
    both = region[pairs[:, 0]] & region[pairs[:, 1]]
    g = maxflow.Graph[float](len(rows), int(both.sum()))
    nodes = g.add_nodes(len(rows))
    c = capacity[both]
    g.add_edges(nodes[pos[pairs[both, 0]]], nodes[pos[pairs[both, 1]]], c, c)
    big = 1e3 * float(capacity.sum() + 1.0)
    terminal = np.zeros((len(rows), 2))
    terminal[pos[source], 0] = big
    terminal[pos[sink], 1] = big
    g.add_grid_tedges(nodes, terminal[:, 0], terminal[:, 1])
    g.maxflow()
    out = np.zeros(len(region), dtype=bool)
    out[rows[~g.get_grid_segments(nodes)]] = True
    return out


def _area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    e1, e2 = vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)


def godet_regions(labels: np.ndarray, classes, vertices: np.ndarray, faces: np.ndarray, graph) -> dict:
    """``{piece class: [(m,) bool per godet, left to right]}`` for the skirt pieces with godets.

    ``vertices`` in the garment frame (segment.features.normalised_vertices, x to the
    garment's left); ``graph`` the cut's face pairs with ``pair_continuation``.
    """
    from garment_studio.mesh.topology import seam_line_edges

    index = {c: i for i, c in enumerate(classes)}
    present = [p for p in PIECES if p in index and np.any(labels == index[p])]
    if not present or graph.pair_continuation is None or not len(graph.pairs):
        return {}
    pairs, length = graph.pairs, graph.pair_length
    a, b = pairs[:, 0], pairs[:, 1]
    on_line = seam_line_edges(graph.pair_continuation, length)
    if not on_line.any():
        return {}
    skirt = np.isin(labels, [i for i, c in enumerate(classes) if c.startswith("skirt_")])
    centroids = vertices[faces].mean(axis=1)
    boundary = boundary_edges(vertices, faces)
    hem = hem_faces(boundary, skirt, np.zeros(len(labels), dtype=bool), height=centroids[:, 1])
    on_edge = np.zeros(len(labels), dtype=bool)
    on_edge[boundary[0]] = True
    capacity = length * np.where(on_line, LINE_COST, 1.0)
    area = _area(vertices, faces)
    x = centroids[:, 0]
    step = centroids[b] - centroids[a]
    crosswise = np.abs(step[:, 1]) / np.maximum(np.linalg.norm(step, axis=1), 1e-300)
    out = {}
    for piece in present:
        region = labels == index[piece]
        source = hem[region[hem]]
        if len(source) < 10:
            continue
        # The rest of the piece's border: faces beside other pieces or on the mesh's
        # other openings (a skirt's waist where it has no waistband), off the hem.
        border = on_edge.copy()
        other = region[a] != region[b]
        border[a[other]] = border[b[other]] = True
        sink = np.setdiff1d(np.flatnonzero(border & region), source)
        if not len(sink):
            continue
        cut_off = _min_cut(region, pairs, capacity, source, sink)
        inside = region[a] & region[b] & (cut_off[a] != cut_off[b])
        total, lined = length[inside].sum(), length[inside & on_line].sum()
        share = area[cut_off].sum() / max(area[region].sum(), 1e-300)
        if not (total > 0 and lined >= LINE_SHARE * total and MIN_SHARE <= share < 1.0):
            continue
        if np.sum(length[inside] * crosswise[inside]) > ACROSS_LIMIT * total:
            continue
        parts, todo = [], [cut_off]
        while todo:
            part = todo.pop()
            rows = np.flatnonzero(part)
            left = _min_cut(
                part,
                pairs,
                capacity,
                rows[x[rows] <= np.quantile(x[rows], 0.05)],
                rows[x[rows] >= np.quantile(x[rows], 0.95)],
            )
            right = part & ~left
            neck = length[part[a] & part[b] & (left[a] != left[b])].sum()
            small = min(area[left].sum(), area[right].sum()) < MIN_SHARE * area[region].sum()
            if not small and neck < NECK_RATIO * np.sqrt(area[part].sum()):
                todo += [left, right]
            else:
                parts.append(part)
        out[piece] = sorted(parts, key=lambda p: float(np.average(x[p], weights=area[p])))
    return out


def find_godets(prob, labels, classes, allowed, geometry, cut_graph, cut, extend: bool = True):
    """``(prob, labels, notes)`` with the godets found (:func:`godet_regions`) given their classes.

    Godets are numbered from the garment's right to its left, as GarmentCode does
    (``skirt_insert_front_0`` on the wearer's right), those the labels already have
    counted in.  ``cut(prob, allowed)`` is segment.infer's graph cut.  ``extend``:
    the godets' classes may be added to ``allowed`` (False where the user's template
    sets the panels: then only the classes it allows are used).  Unchanged inputs
    come back where none is found.
    """
    from garment_studio.segment.features import normalised_vertices

    vertices = normalised_vertices(geometry)[0]
    found = godet_regions(labels, classes, vertices, geometry.faces, cut_graph)
    if not found:
        return prob, labels, []
    index = {c: i for i, c in enumerate(classes)}
    x = vertices[geometry.faces].mean(axis=1)[:, 0]
    prob = np.array(prob, dtype=np.float64, copy=True)
    allowed = set(np.asarray(allowed).tolist())
    placed, notes = {}, []
    for piece, parts in found.items():
        side = PIECES[piece]
        names = [c for c in classes if c.startswith(f"skirt_insert_{side}_")]
        # The side's godets the labels have already, with the new ones, right to left.
        godets = [labels == index[n] for n in names if np.any(labels == index[n])] + parts
        godets.sort(key=lambda g: float(x[g].mean()))
        usable = [index[n] for n in names if extend or index[n] in allowed]
        if len(godets) > len(usable):
            notes.append(
                f"the skirt {side} has {len(godets)} godets at its hem by the seam lines, more than the "
                f"{len(usable)} the panel names allow: left as they are"
            )
            continue
        for godet, k in zip(godets, usable, strict=False):
            prob[godet] *= 1.0 - CONFIDENCE
            prob[godet, k] += CONFIDENCE
            allowed.add(k)
        placed[side] = usable[: len(godets)]
    if not placed:
        return prob, labels, notes
    labels = cut(prob, np.array(sorted(allowed), dtype=np.int64))
    for side, ks in placed.items():
        n = int(np.isin(ks, np.unique(labels)).sum())
        if n:
            count = "a godet" if n == 1 else f"{n} godets"
            notes.append(
                f"the skirt {side} had {count} at its hem, bounded by seam lines, which the network did not label "
                f"(check {'it' if n == 1 else 'them'} in the 3D view)"
            )
    return prob, labels, notes

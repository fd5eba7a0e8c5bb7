"""Graph-cut refinement of per-face label probabilities (alpha-expansion, PyMaxflow).

Only a transition zone of a few face rings around the network's predicted
boundaries may change.  Energy (Boykov, Veksler and Zabih's alpha-expansion,
Potts smoothness)::

    E(l) = sum_f a_f * -log p_f(l_f)  +  lam * sum_(f,g) w_fg [l_f != l_g]

with ``a_f`` the face area relative to the garment (density invariant) and
``w_fg`` the shared edge length relative to the garment scale, lowered where
the two faces meet at a crease (large dihedral angle) and along a seam line (a
chain of mesh edges running straight on, as the borders of panels meshed one by
one do), so a cut is cheap along the folds and seams of the draped garment and
expensive across flat cloth: sawtooth boundaries straighten, small islands
vanish, and a boundary near a panel's own mesh border snaps onto it.  After the
network (``zone_weight``), the data term counts for less near those seam lines, so a
boundary the network is sure of but places a few rings off still moves onto one.
Afterwards every label is made one connected piece (:func:`one_piece_per_label`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from garment_studio.mesh.topology import seam_line_edges

# Potts weight relative to the data term; a boundary of relative length L costs LAMBDA * L.
# Chosen by the pattern pieces, not the accuracy: on the network's output for the 28
# corpus garments, LAMBDA from 0.004 to 0.064, 3 or 8 rings and CREASE_ANGLE from
# 0.35 to no crease at all give the same mean accuracy within 0.3 points (test split,
# garment type given: 79.3-79.6 %), but with 0.004 and 0.35 the boundaries zig-zag
# along the folds of crumpled cuffs and waists.  `garment-studio run` on all 28
# garments with the model's labels: 38 of 231 pieces could not be cut (a 10 mm
# allowance folds along the zig-zags, or the outline crosses itself); with 0.016 and
# 1.0 (and the winding repair of mesh.validate, which alone saved 4 of tshirt_4001_003's
# pieces), 7 of 228.  With 0.064 fewer pieces survive (small panels are cut away).
LAMBDA = 0.016
# Smallest panel kept, as a share of the garment's area (cuffs and collars are 1-3 %).
MIN_PANEL_AREA = 0.004
# Dihedral angle (radians) at which a cut costs half as much as on flat cloth.  Seams
# are creased more than cloth in general (median dihedral 12 degrees on true seams,
# 4 elsewhere), but folds are creased too and far more common: at 0.35 (20 degrees)
# cuts followed them (see LAMBDA).
CREASE_ANGLE = 1.0


# A cut along a seam line (a chain of mesh edges running straight on, see
# mesh.topology.edge_continuation) costs SEAM_LINE_FACTOR of a cut elsewhere, so
# the boundary snaps to the panels' own mesh borders where the network puts it
# near them.  Cached network output for the 28 corpus garments, garment type given
# (test split / train): true seam length cut exactly 43.5 / 61.7 % without, 49.6 /
# 68.1 % with 0.1 (10 degrees, reach 3; 50.8 / 70.8 % with reach 1, which remeshed
# copies fool 10x as often); accuracy 79.45 -> 79.80 / 89.24 -> 89.61 %.
SEAM_LINE_FACTOR = 0.1
# Faces within this many rings of a seam line are where refine's ``zone_weight`` applies
# (more on meshes finer than REFERENCE_FACES, see ring_scale).
SEAM_LINE_RINGS = 12
# ... except on the faces of predicted panels smaller than this share of the garment
# (or with no face farther than SEAM_LINE_RINGS rings from their border).
SMALL_PANEL_AREA = 0.03
# Ring counts were chosen on the corpus, whose meshes hold up to about this many faces
# of median size (total area over median face area: 2k-29k).  On a finer mesh a ring
# is narrower, so every ring count of :func:`refine` grows with the square root of the
# density past it: the zone keeps its width on the cloth, not in faces.
REFERENCE_FACES = 30_000


def ring_scale(area: np.ndarray) -> float:
    """Factor on the ring counts for a mesh with face areas ``area`` (1 up to REFERENCE_FACES)."""
    median = float(np.median(area)) if len(area) else 0.0
    if median <= 0.0:
        return 1.0
    return max(1.0, float(np.sqrt(area.sum() / median / REFERENCE_FACES)))


def pair_weights(pair_length: np.ndarray, pair_dihedral: np.ndarray, pair_continuation=None) -> np.ndarray:
    """(P,) Potts weight of each face pair: length, cheaper at creases and along seam lines."""
    w = pair_length / (1.0 + (pair_dihedral / CREASE_ANGLE) ** 2)
    if pair_continuation is not None and len(w):
        w = np.where(seam_line_edges(pair_continuation, pair_length), SEAM_LINE_FACTOR * w, w)
    return w


def transition_zone(labels: np.ndarray, pairs: np.ndarray, rings: int) -> np.ndarray:
    """(m,) bool: faces within ``rings`` face rings of a label boundary."""
    cut = labels[pairs[:, 0]] != labels[pairs[:, 1]]
    return faces_near(pairs[cut], pairs, len(labels), rings)


def faces_near(seed_pairs: np.ndarray, pairs: np.ndarray, m: int, rings: int) -> np.ndarray:
    """(m,) bool: faces within ``rings`` face rings of the faces of ``seed_pairs``."""
    zone = np.zeros(m, dtype=bool)
    zone[np.asarray(seed_pairs).reshape(-1)] = True
    a, b = pairs[:, 0], pairs[:, 1]
    for _ in range(rings):
        grow = zone.copy()
        grow[b[zone[a]]] = True
        grow[a[zone[b]]] = True
        zone = grow
    return zone


def energy(labels, cost, pairs, weights, lam, label_cost=None):
    """Total energy of a labelling (for tests and for accepting moves)."""
    data = cost[np.arange(len(labels)), labels].sum()
    la, lb = labels[pairs[:, 0]], labels[pairs[:, 1]]
    apart = (la != lb) if label_cost is None else label_cost[la, lb]
    return float(data + lam * (weights * apart).sum())


def alpha_expansion(cost, pairs, weights, labels, free, lam=LAMBDA, sweeps=2, candidates=None, label_cost=None):
    """Minimise the Potts energy by alpha-expansion moves over the ``free`` faces.

    Parameters
    ----------
    cost : (m, C) float64
        Data cost of every label at every face.
    pairs : (P, 2) int64
        Neighbouring faces.
    weights : (P,) float64
        Potts weight of each pair.
    labels : (m,) int64
        Starting labels; faces outside ``free`` keep theirs.
    free : (m,) bool
        Faces allowed to change.
    candidates : iterable of int, optional
        Labels to expand (default: those present in and around the free faces).
    label_cost : (C, C) float64, optional
        What a boundary between two labels costs per unit of pair weight: a metric
        (zero on the diagonal, symmetric, the triangle inequality), so every move is
        an exact cut; default 1 between any two labels (Potts).

    Returns
    -------
    (m,) int64 labels with energy no higher than the start.
    """
    import maxflow

    labels = np.asarray(labels, dtype=np.int64).copy()
    idx = np.flatnonzero(free)
    if len(idx) == 0:
        return labels
    local = np.full(len(labels), -1, dtype=np.int64)
    local[idx] = np.arange(len(idx))
    fa, fb = free[pairs[:, 0]], free[pairs[:, 1]]
    both = fa & fb
    pz = pairs[both]
    wz = lam * weights[both]
    # Pairs with one free face: the fixed neighbour acts as a unary term.
    one = fa ^ fb
    pf = pairs[one]
    wf = lam * weights[one]
    free_end = np.where(fa[one], pf[:, 0], pf[:, 1])
    fixed_end = np.where(fa[one], pf[:, 1], pf[:, 0])
    if candidates is None:
        candidates = np.unique(np.concatenate([labels[idx], labels[fixed_end]]))
    D = (1.0 - np.eye(cost.shape[1])) if label_cost is None else np.asarray(label_cost, dtype=np.float64)
    best = energy(labels, cost, pairs, weights, lam, D)
    for _ in range(sweeps):
        changed = False
        for alpha in candidates:
            cur = labels[idx]
            # cost of x=1 (take alpha) and of x=0 (keep current) per free face
            c1 = cost[idx, alpha].copy()
            c0 = cost[idx, cur].copy()
            fixed_lab = labels[fixed_end]
            np.add.at(c1, local[free_end], wf * D[fixed_lab, alpha])
            np.add.at(c0, local[free_end], wf * D[fixed_lab, labels[free_end]])
            li, lj = labels[pz[:, 0]], labels[pz[:, 1]]
            A = wz * D[li, lj]
            B = wz * D[li, alpha]
            C = wz * D[alpha, lj]
            # E(xi,xj) = A + (C-A) xi + (0-C) xj + (B+C-A) (1-xi) xj
            i, j = local[pz[:, 0]], local[pz[:, 1]]
            lin_i, lin_j, quad = C - A, -C, B + C - A
            np.add.at(c1, i, np.maximum(lin_i, 0))
            np.add.at(c0, i, np.maximum(-lin_i, 0))
            np.add.at(c1, j, np.maximum(lin_j, 0))
            np.add.at(c0, j, np.maximum(-lin_j, 0))
            g = maxflow.Graph[float](len(idx), len(pz))
            nodes = g.add_nodes(len(idx))
            g.add_edges(nodes[i], nodes[j], np.maximum(quad, 0.0), np.zeros(len(pz)))
            # Source capacity is paid when the node ends on the sink side (x=1).
            g.add_grid_tedges(nodes, c1, c0)
            g.maxflow()
            take = g.get_grid_segments(nodes)
            if not take.any():
                continue
            trial = labels.copy()
            trial[idx[take]] = alpha
            e = energy(trial, cost, pairs, weights, lam, D)
            if e < best - 1e-12:
                labels, best, changed = trial, e, True
        if not changed:
            break
    return labels


def one_piece_per_label(labels, prob, pairs, max_rounds: int = 50, area=None, min_area: float = 0.0):
    """Make every label one edge-connected piece.

    The largest piece of each label stays; every other piece joins the
    neighbouring kept piece whose label has the most probability over its
    faces.  With ``area`` (m,) relative face areas, a label whose largest
    piece is under ``min_area`` of the garment goes too (a spurious panel:
    real panels, even cuffs and collars, are bigger).  Pieces with no
    neighbour at all (a separate mesh component) keep their label.
    """
    labels = np.asarray(labels, dtype=np.int64).copy()
    prob = np.asarray(prob, dtype=np.float64)
    m, n_classes = prob.shape
    a, b = pairs[:, 0], pairs[:, 1]
    for _ in range(max_rounds):
        same = labels[a] == labels[b]
        graph = sp.coo_matrix((np.ones(int(same.sum())), (a[same], b[same])), shape=(m, m))
        n_comp, comp = connected_components(graph, directed=False)
        size = np.bincount(comp, minlength=n_comp)
        comp_label = np.zeros(n_comp, dtype=np.int64)
        comp_label[comp] = labels
        order = np.lexsort((-size, comp_label))
        first = np.ones(n_comp, dtype=bool)
        first[1:] = comp_label[order[1:]] != comp_label[order[:-1]]
        keep = np.zeros(n_comp, dtype=bool)
        keep[order[first]] = True
        if area is not None and min_area > 0:
            comp_area = np.bincount(comp, area, minlength=n_comp)
            tiny = keep & (comp_area < min_area)
            # Never drop every piece: the biggest one stays whatever its size.
            if tiny.any() and not tiny[keep].all():
                keep &= ~tiny
        if keep.all():
            break
        # Candidate labels of a stray piece: those of kept pieces touching it.
        ca, cb = comp[a], comp[b]
        touch = np.zeros((n_comp, n_classes), dtype=bool)
        sel = ~keep[ca] & keep[cb]
        touch[ca[sel], labels[b[sel]]] = True
        sel = ~keep[cb] & keep[ca]
        touch[cb[sel], labels[a[sel]]] = True
        score = np.zeros((n_comp, n_classes))
        np.add.at(score, comp, prob)
        score = np.where(touch, score + 1e-9, -1.0)
        movable = ~keep & touch.any(axis=1)
        if not movable.any():
            break
        target = score.argmax(axis=1)
        labels = np.where(movable[comp], target[comp], labels)
    return labels


def refine(
    prob,
    graph,
    rings: int = 3,
    lam: float = LAMBDA,
    allowed=None,
    zone_weight: float = 1.0,
    firm=None,
    label_cost=None,
    within=None,
    start=None,
):
    """Refined labels from network probabilities.

    Parameters
    ----------
    prob : (m, C) float
        Per-face class probabilities (rows sum to 1; disallowed classes zero).
    graph : FaceGraph
        The garment's face graph (pairs, pair_length, pair_dihedral, area).
    rings : int
        Width of the transition zone around the predicted boundaries, in face rings
        (of a mesh no finer than REFERENCE_FACES; see :func:`ring_scale`).
    allowed : array of int, optional
        Classes the refinement may use (default: those with any probability).
    zone_weight : float
        Weight of the data term on the zone's faces within SEAM_LINE_RINGS of a seam
        line (see mesh.topology.seam_line_edges; none without ``pair_continuation``),
        except on predicted panels under SMALL_PANEL_AREA or no wider than
        SEAM_LINE_RINGS rings (1: as everywhere).
    firm : (m,) bool, optional
        Faces whose data term keeps its weight near seam lines too: placed on other
        evidence than the seam lines (a tier seam where gathers stop).
    label_cost : (C, C) float, optional
        A boundary's cost between every two classes (see :func:`alpha_expansion`).
    within : (m,) bool, optional
        Only these faces may change in the cut (the zone is cut down to them; making
        every label one piece afterwards may still move a piece cut off outside).
    start : (m,) int, optional
        The labels to start from (default: the most probable class of every face).

    Returns
    -------
    (m,) int64 labels, each label one connected piece.
    """
    prob = np.asarray(prob, dtype=np.float64)
    m = len(prob)
    start = prob.argmax(axis=1) if start is None else np.asarray(start, dtype=np.int64)
    if allowed is None:
        allowed = np.flatnonzero(prob.max(axis=0) > 0)
    allowed = np.asarray(allowed, dtype=np.int64).reshape(-1)
    allowed = allowed[(allowed >= 0) & (allowed < prob.shape[1])]
    # Only the allowed classes and the network's choices can appear: the cut works on
    # those columns (a third of the model's classes; memory on a million faces).
    cols = np.union1d(allowed, start)
    prob = prob[:, cols]
    labels = np.searchsorted(cols, start)
    allowed = np.searchsorted(cols, allowed)
    pairs = graph.pairs
    weights = pair_weights(graph.pair_length, graph.pair_dihedral, graph.pair_continuation)
    # Area-weighted data cost; scaled by m so that numbers stay near 1 per face.
    cost = -np.log(np.clip(prob, 1e-6, 1.0)) * (graph.area[:, None] * m)
    scale = ring_scale(graph.area)
    zone = transition_zone(labels, pairs, round(rings * scale))
    if within is not None:
        zone &= np.asarray(within, dtype=bool)
    line_rings = round(SEAM_LINE_RINGS * scale)
    if zone_weight != 1.0 and graph.pair_continuation is not None and len(pairs):
        # Near the mesh's own seam lines the network's confidence gives way to the cut
        # (cheap along them), so a boundary a few rings off snaps onto the seam;
        # elsewhere (and on meshes without seam lines, like scans) it keeps its weight.
        # Small and narrow panels (collars, cuffs, strips) keep their weight: a weak data
        # term lets the cut close over them (dress_2001_003 lost its four 0.5 % collars).
        on_line = seam_line_edges(graph.pair_continuation, graph.pair_length)
        panel_area = np.bincount(labels, weights=graph.area, minlength=prob.shape[1])
        small = panel_area[labels] < SMALL_PANEL_AREA * graph.area.sum()
        thick = np.unique(labels[~transition_zone(labels, pairs, line_rings)])
        kept = small | ~np.isin(labels, thick)
        if firm is not None:
            kept |= np.asarray(firm, dtype=bool)
        cost[zone & ~kept & faces_near(pairs[on_line], pairs, m, line_rings)] *= zone_weight
    present = np.unique(labels[zone]) if zone.any() else np.zeros(0, dtype=np.int64)
    cands = np.intersect1d(present, allowed)
    if label_cost is not None:
        label_cost = np.asarray(label_cost, dtype=np.float64)[np.ix_(cols, cols)]
    labels = alpha_expansion(cost, pairs, weights, labels, zone, lam=lam * m, candidates=cands, label_cost=label_cost)
    return cols[one_piece_per_label(labels, prob, pairs, area=graph.area, min_area=MIN_PANEL_AREA)]


def without_classes(prob: np.ndarray, drop, allowed) -> tuple[np.ndarray, np.ndarray]:
    """``(prob, allowed)`` with the classes ``drop`` taken out: their columns zero and each
    row renormalised; a row that held nothing else shares itself evenly over the
    classes still allowed."""
    allowed = np.asarray(allowed)
    kept = allowed[~np.isin(allowed, drop)]
    out = np.array(prob, dtype=np.float64, copy=True)
    out[:, np.asarray(drop, dtype=np.int64)] = 0.0
    total = out.sum(axis=1, keepdims=True)
    empty = total[:, 0] <= 0
    out /= np.where(total > 0, total, 1.0)
    if empty.any() and len(kept):
        out[np.ix_(np.flatnonzero(empty), kept)] = 1.0 / len(kept)
    return out, kept


def give_to(prob: np.ndarray, rows, target, columns, confidence: float) -> None:
    """In place: the ``rows``' probability mass over the classes ``columns`` goes to
    their ``target`` class (one per row) with ``confidence``, the rest spread evenly
    over ``columns`` (a step that placed those faces on other evidence than the network)."""
    mass = prob[np.ix_(rows, columns)].sum(axis=1)
    prob[np.ix_(rows, columns)] = (1.0 - confidence) / len(columns) * mass[:, None]
    prob[rows, target] += confidence * mass


def seam_line_fit(labels: np.ndarray, graph, faces: np.ndarray | None = None) -> tuple[float, float]:
    """How well a labelling's boundaries follow the mesh's own seam lines.

    Returns ``(precision, recall)``: the share of the boundary length that runs on
    seam lines (see mesh.topology.seam_line_edges), and the share of the seam
    lines' length that a boundary runs on; ``(0, 0)`` where the mesh shows no
    seam lines (scans, remeshed copies, meshes without ``pair_continuation``).
    With ``faces`` (m,) bool, only the edges of those faces count.
    """
    if graph.pair_continuation is None or not len(graph.pairs):
        return 0.0, 0.0
    on_line = seam_line_edges(graph.pair_continuation, graph.pair_length)
    boundary = labels[graph.pairs[:, 0]] != labels[graph.pairs[:, 1]]
    length = graph.pair_length
    if faces is not None:
        length = np.where(faces[graph.pairs[:, 0]] | faces[graph.pairs[:, 1]], length, 0.0)
    line_length, boundary_length = float(length[on_line].sum()), float(length[boundary].sum())
    if line_length <= 0 or boundary_length <= 0:
        return 0.0, 0.0
    both = float(length[on_line & boundary].sum())
    return both / boundary_length, both / line_length

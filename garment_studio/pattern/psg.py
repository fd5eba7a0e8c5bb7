"""Patch stitching graph (PSG) extraction from a labelled garment, and matching onto a template.

The PSG's nodes are the panels present (labels, mapped to canonical labels);
a seam exists wherever two faces with different labels share an edge.  Every
panel's outer boundary loop is split into *runs* where the neighbouring panel
changes (an open edge has no neighbour), the runs are aligned with the
template panel's segments around the loop, and runs that the template splits
further (two stitches to the same neighbour, two open edges in a row, the two
sides of a dart mouth) are split at the best corners: vertices where the
panel's surface turns sharply (the intrinsic turning angle, pi minus the sum of
the panel's face angles at a boundary vertex, which is the pattern's corner
angle up to the drape's stretch), placed near where the template's segment
lengths put them.  A seam run is split once for both of its sides, so
partners always share their corner vertices.

For predicted labellings: stray pieces of a label and false tiny labels go to
the panel around them first (:mod:`~garment_studio.pattern.cleanup`, the labels
used are ``PSGMatch.labels``); short runs the template has no place for (a
zigzag seam touching a third panel at a junction) join the runs beside them;
partners are found by shared edges, so sides whose ends differ by a few edges
still pair.  Panels the template lacks borrow the outline of the best-ranked
other template that has them.  Segments that match no template segment are
split at clear corners and get a kind from their own turning.

Entry point: :func:`extract_psg`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from garment_studio.mesh.topology import face_angles
from garment_studio.pattern.labels import canonical_names, display_name, is_known
from garment_studio.pattern.model import BoundarySegment, Dart, PanelBoundary, PSGMatch, SymmetryPair
from garment_studio.pattern.template import Template, TemplateSegment

OPEN = -1  # neighbour label of an open (unsewn) boundary edge

# Corner placement: weight of the template's length fractions against the
# turning angle (radians).  A 10 % length misfit costs as much as a 0.5 rad corner.
LENGTH_WEIGHT = 5.0
# Turning (radians) above which an unmatched run is split, and a segment without a
# template kind is a curve when its smoothed turning exceeds CURVE_TURN in total.
CORNER_TURN = 0.6
CURVE_TURN = 0.2
# Run graphs leave out runs shorter than this fraction of the garment's diagonal.
SHORT_RUN = 0.01
# A run the template has no place for is noise, and joins the runs beside it,
# when shorter than this fraction of the outline or of the garment's diagonal
# (about 3 cm): a predicted seam touching a third panel at a junction.
ABSORB_FRACTION = 0.05
ABSORB_DIAG = 0.02


@dataclass
class _Loop:
    """One boundary loop of a panel: vertices (n,), neighbour label of edge i -> i+1 (n,)."""

    vertices: np.ndarray
    neighbour: np.ndarray
    edge_length: np.ndarray
    turning: np.ndarray  # (n,) intrinsic turning at each vertex, radians (left turn positive)

    @property
    def length(self) -> float:
        return float(self.edge_length.sum())


@dataclass
class _Run:
    """Loop edges start..start+count-1 (cyclic) with one neighbour."""

    start: int
    count: int
    neighbour: int
    length: float


def _panel_loops(garment, label: int, face_ids: np.ndarray, angle_sum: np.ndarray) -> list[_Loop]:
    """Boundary loops of one label's faces with the neighbour label of each edge, longest first."""
    F = garment.faces
    adj = garment.face_adjacency
    labels = garment.labels
    faces = F[face_ids]
    nb_face = adj[face_ids]
    nb_label = np.where(nb_face >= 0, labels[np.maximum(nb_face, 0)], OPEN)
    nb_label = np.where(nb_face >= 0, nb_label, OPEN)
    on_boundary = (nb_face < 0) | (nb_label != label)
    a = faces[on_boundary.nonzero()[0], on_boundary.nonzero()[1]]
    b = faces[on_boundary.nonzero()[0], (on_boundary.nonzero()[1] + 1) % 3]
    nbl = nb_label[on_boundary]
    nbl = np.where(nbl < 0, OPEN, nbl)
    outgoing: dict[int, list[int]] = {}
    for i, v in enumerate(a.tolist()):
        outgoing.setdefault(v, []).append(i)
    pinched = any(len(x) > 1 for x in outgoing.values())
    third: dict[tuple[int, int], int] = {}
    edge_index: dict[tuple[int, int], int] = {}
    if pinched:
        for f in faces.tolist():
            for k in range(3):
                third[(f[k], f[(k + 1) % 3])] = f[(k + 2) % 3]
        edge_index = {(int(x), int(y)): i for i, (x, y) in enumerate(zip(a.tolist(), b.tolist(), strict=True))}
    used = np.zeros(len(a), dtype=bool)
    loops = []
    V = garment.vertices
    for start in range(len(a)):
        if used[start]:
            continue
        verts, nbrs = [], []
        e = start
        while not used[e]:
            used[e] = True
            verts.append(int(a[e]))
            nbrs.append(int(nbl[e]))
            nxt = [x for x in outgoing.get(int(b[e]), []) if not used[x]]
            if not nxt:
                break
            if len(nxt) > 1:
                # A pinch: the panel touches itself at this vertex.  Follow the
                # fan of faces around it from the edge we came in on, so each
                # loop stays on one side of the pinch.
                nxt = [_fan_next(int(a[e]), int(b[e]), third, edge_index, nxt)]
            e = nxt[0]
        vv = np.array(verts, dtype=np.int64)
        el = np.linalg.norm(V[np.roll(vv, -1)] - V[vv], axis=1)
        turning = math.pi - angle_sum[vv]
        loops.append(_Loop(vv, np.array(nbrs, dtype=np.int64), el, turning))
    loops.sort(key=lambda lp: lp.length, reverse=True)
    return loops


def _fan_next(a: int, b: int, third: dict, edge_index: dict, options: list[int]) -> int:
    """The boundary edge leaving ``b`` on the same fan of faces as the edge a -> b.

    Walk around ``b`` through the panel's faces: from the face of a -> b take
    its edge b -> c; while that edge is interior, cross it to the face holding
    c -> b and take that face's edge out of ``b``.
    """
    w = third.get((a, b))
    for _ in range(64):
        if w is None:
            break
        hit = edge_index.get((b, w))
        if hit is not None and hit in options:
            return hit
        w = third.get((w, b))  # the face across b -> w holds w -> b; its edge out of b ends at third
    return options[0]


def _smoothed_turning(loop: _Loop, window: float) -> np.ndarray:
    """(n,) turning summed over +-window/2 of arc length around each vertex.

    A pattern corner is one vertex on a clean boundary, but a few zigzag vertices on
    a noisy (predicted) one; summing over a short window keeps the corner and
    cancels zigzag.
    """
    n = len(loop.vertices)
    if n == 0 or window <= 0 or window >= loop.length:
        return loop.turning.copy()
    s = np.concatenate([[0.0], np.cumsum(loop.edge_length)])[:n]  # arc position of vertex i
    L = loop.length
    ext_s = np.concatenate([s - L, s, s + L])
    ext_t = np.concatenate([loop.turning] * 3)
    csum = np.concatenate([[0.0], np.cumsum(ext_t)])
    lo = np.searchsorted(ext_s, s - window / 2, side="left")
    hi = np.searchsorted(ext_s, s + window / 2, side="right")
    return csum[hi] - csum[lo]


def _runs(loop: _Loop) -> list[_Run]:
    """Maximal runs of loop edges with one neighbour, in loop order (cyclic)."""
    nb = loop.neighbour
    n = len(nb)
    change = np.flatnonzero(nb != np.roll(nb, 1))
    if len(change) == 0:
        return [_Run(0, n, int(nb[0]), loop.length)]
    runs = []
    for i, st in enumerate(change):
        en = change[(i + 1) % len(change)]
        count = (en - st) % n
        idx = (st + np.arange(count)) % n
        runs.append(_Run(int(st), int(count), int(nb[st]), float(loop.edge_length[idx].sum())))
    return runs


def _place_corners(strength: np.ndarray, arc: np.ndarray, fractions: np.ndarray, weight: float) -> list[int]:
    """Choose ``len(fractions)`` increasing interior vertex positions for splits.

    Parameters
    ----------
    strength : (n+1,) corner strength at run vertex 0..n (ends excluded from choice)
    arc : (n+1,) arc length fraction of each run vertex, 0 .. 1
    fractions : (k,) target arc fractions of the splits (increasing)

    Maximises the total strength minus ``weight`` times the misfit of the arc
    fractions, by dynamic programming over the split order.
    """
    k = len(fractions)
    n = len(strength) - 1
    if k == 0:
        return []
    cand = np.arange(1, n)
    if len(cand) < k:
        # Too few vertices: spread over what there is.
        return sorted({int(round(f * n)) for f in fractions})
    # score[j, c]: best total for splits 0..j with split j at candidate c.
    neg = -1e18
    score = np.full((k, len(cand)), neg)
    back = np.zeros((k, len(cand)), dtype=np.int64)
    gain = strength[cand][None, :] - weight * np.abs(arc[cand][None, :] - fractions[:, None])
    score[0] = gain[0]
    for j in range(1, k):
        # best previous split strictly before c
        prev = np.maximum.accumulate(score[j - 1])
        arg = np.zeros(len(cand), dtype=np.int64)
        best_i = 0
        for c in range(len(cand)):
            if score[j - 1, c] >= score[j - 1, best_i]:
                best_i = c
            arg[c] = best_i
        shifted = np.concatenate([[neg], prev[:-1]])
        shifted_arg = np.concatenate([[0], arg[:-1]])
        score[j] = np.where(shifted > neg / 2, shifted + gain[j], neg)
        back[j] = shifted_arg
    c = int(np.argmax(score[k - 1]))
    out = [c]
    for j in range(k - 1, 0, -1):
        c = int(back[j, c])
        out.append(c)
    return [int(cand[c]) for c in reversed(out)]


# ---------------------------------------------------------------- alignment
def _align_runs(mesh: list[tuple[int, float]], tmpl: list[tuple[int, float]]):
    """Cyclic alignment of mesh runs with template runs.

    Each item is (neighbour key, length fraction).  Returns ``pairs``: a list of
    (mesh index or None, template index or None), and the cost.  Runs only pair
    when their neighbours agree; skipping a run costs its length fraction plus a
    little, so a clean match always wins.
    """
    nm, nt = len(mesh), len(tmpl)
    if nm == 0 or nt == 0:
        return [(i, None) for i in range(nm)] + [(None, j) for j in range(nt)], float("inf")
    best = None
    for rot in range(nm):
        m = [mesh[(rot + i) % nm] for i in range(nm)]
        D = np.full((nm + 1, nt + 1), np.inf)
        D[0, 0] = 0.0
        move = np.zeros((nm + 1, nt + 1), dtype=np.int8)
        for i in range(nm + 1):
            for j in range(nt + 1):
                if i == 0 and j == 0:
                    continue
                opts = []
                if i > 0 and j > 0 and m[i - 1][0] == tmpl[j - 1][0]:
                    opts.append((D[i - 1, j - 1] + abs(m[i - 1][1] - tmpl[j - 1][1]), 0))
                if i > 0:
                    opts.append((D[i - 1, j] + 0.2 + 2 * m[i - 1][1], 1))
                if j > 0:
                    opts.append((D[i, j - 1] + 0.2 + 2 * tmpl[j - 1][1], 2))
                cost, mv = min(opts)
                D[i, j] = cost
                move[i, j] = mv
        if best is None or D[nm, nt] < best[0] - 1e-12:
            i, j = nm, nt
            pairs = []
            while i > 0 or j > 0:
                mv = move[i, j]
                if mv == 0:
                    pairs.append(((rot + i - 1) % nm, j - 1))
                    i, j = i - 1, j - 1
                elif mv == 1:
                    pairs.append(((rot + i - 1) % nm, None))
                    i -= 1
                else:
                    pairs.append((None, j - 1))
                    j -= 1
            best = (float(D[nm, nt]), pairs[::-1])
    return best[1], best[0]


def _with_fallbacks(primary: Template, missing: list[str], ranked: list[Template]):
    """``primary`` plus, for every label in ``missing``, the panel of the first template in ``ranked`` that has it.

    Seams, darts and mirror pairs of a borrowed template come along where all
    their panels are borrowed from it; a borrowed segment sewn to a panel that is
    not is recorded in ``loose`` as sewn to that panel's label, so its outline
    still aligns.  Returns (working template, loose, {label: template name}).
    """
    from dataclasses import replace

    ids = set(primary.panel_ids)
    chosen: dict[str, Template] = {}
    for lab in missing:
        for t in ranked:
            if lab in t.panel_by_label():
                chosen[lab] = t
                break
    panels = list(primary.panels)
    seams, darts, sym = list(primary.seams), list(primary.darts), list(primary.symmetric)
    loose: dict[tuple[str, str], str] = {}
    for t in {id(t): t for t in chosen.values()}.values():
        labs = {lab for lab, src in chosen.items() if src is t}
        idmap = {}
        for p in t.panels:
            if p.label in labs:
                idmap[p.id] = p.id if p.id not in ids else f"{t.name}:{p.id}"
                ids.add(idmap[p.id])
                panels.append(replace(p, id=idmap[p.id]))
        label_of = {p.id: p.label for p in t.panels}
        for seam in t.seams:
            a_in, b_in = seam.a[0] in idmap, seam.b[0] in idmap
            if a_in and b_in:
                seams.append(replace(seam, a=(idmap[seam.a[0]], seam.a[1]), b=(idmap[seam.b[0]], seam.b[1])))
            elif a_in:
                loose[(idmap[seam.a[0]], seam.a[1])] = label_of[seam.b[0]]
            elif b_in:
                loose[(idmap[seam.b[0]], seam.b[1])] = label_of[seam.a[0]]
        for d in t.darts:
            if d.panel in idmap:
                darts.append(replace(d, panel=idmap[d.panel]))
        for y in t.symmetric:
            if y.a[0] in idmap and y.b[0] in idmap:
                sym.append(replace(y, a=(idmap[y.a[0]], y.a[1]), b=(idmap[y.b[0]], y.b[1])))
    work = replace(primary, panels=tuple(panels), seams=tuple(seams), darts=tuple(darts), symmetric=tuple(sym))
    return work, loose, {lab: t.name for lab, t in chosen.items()}


def _absorb_runs(pdata: _PanelData, short: list[int]) -> None:
    """Give the edges of runs ``short`` to the runs before and after them (half each)."""
    nb = pdata.loop.neighbour
    n = len(nb)
    runs = pdata.runs
    for mi in short:
        r = runs[mi]
        before = runs[(mi - 1) % len(runs)].neighbour
        after = runs[(mi + 1) % len(runs)].neighbour
        idx = (r.start + np.arange(r.count)) % n
        half = (r.count + 1) // 2
        nb[idx[:half]] = before
        nb[idx[half:]] = after
    pdata.runs = _runs(pdata.loop)


def _pair_leftovers(pairs, mesh_items, tmpl_items):
    """Pair runs the order-keeping alignment left out when their neighbours agree.

    A design may sew the same panels in another order around the outline than
    the exemplar (a short underarm run before or after the sleeve seam); such
    runs still correspond.  Closest length fractions pair first.
    """
    free_m = [mi for mi, ti in pairs if ti is None and mi is not None]
    free_t = [ti for mi, ti in pairs if mi is None and ti is not None]
    if not free_m or not free_t:
        return pairs
    options = sorted(
        (abs(mesh_items[mi][1] - tmpl_items[ti][1]), mi, ti)
        for mi in free_m
        for ti in free_t
        if mesh_items[mi][0] == tmpl_items[ti][0]
    )
    used_m, used_t, extra = set(), set(), []
    for _, mi, ti in options:
        if mi in used_m or ti in used_t:
            continue
        used_m.add(mi)
        used_t.add(ti)
        extra.append((mi, ti))
    kept = [(mi, ti) for mi, ti in pairs if not (mi in used_m and ti is None) and not (ti in used_t and mi is None)]
    return kept + extra


# ------------------------------------------------------------------ extract
@dataclass
class _PanelData:
    name: str
    label: int
    loop: _Loop
    holes: list[_Loop]
    runs: list[_Run]
    smooth: np.ndarray
    pieces: int


def _geometric_kind(loop: _Loop, smooth: np.ndarray, idx: np.ndarray) -> str:
    """Straight or curve from the boundary's own turning between two corners.

    ``idx`` are the loop vertex positions of the segment, corners included; the
    turning is taken at interior vertices only.
    """
    if len(idx) <= 2:
        return "straight"
    inner = idx[1:-1]
    total = abs(float(loop.turning[inner].sum()))
    spread = float(np.abs(loop.turning[inner]).sum())
    return "curve" if total > CURVE_TURN or spread > 3 * CURVE_TURN else "straight"


def build_panels(garment, window: float | None = None) -> tuple[list[str], dict[int, _PanelData], list[str]]:
    """The labelled garment's panels with their boundary loops and runs.

    Returns canonical names (per label index), panel data per label present and problems.
    """
    from garment_studio.mesh.topology import connected_components

    if garment.labels is None:
        raise ValueError("The parameter `garment` has no labels: segment it first or give --labels")
    # Unknown names become problems in words rather than Python warnings: a
    # labelling from elsewhere is normal input here, not a programming error.
    names = list(canonical_names(garment.label_names, warn=False))
    V, F = garment.vertices, garment.faces
    angles = face_angles(V, F)
    problems = []
    present = set(np.unique(garment.labels[garment.labels >= 0]).tolist())
    for i, name in enumerate(garment.label_names):
        if i in present and not is_known(name):
            problems.append(f"panel name {name!r} is not in the canonical label table; it is treated as '{names[i]}'")
    panels: dict[int, _PanelData] = {}
    diag = float(np.linalg.norm(np.ptp(V, axis=0))) if len(V) else 1.0
    if window is None:
        # About 1 cm on a garment, whatever the unit: a corner smeared over a few
        # zigzag edges of a predicted boundary is still one corner.
        window = 0.006 * diag
    for label in np.unique(garment.labels):
        if label < 0:
            continue
        face_ids = np.flatnonzero(garment.labels == label)
        n_comp, comp = connected_components(F[face_ids])
        if n_comp > 1:
            sizes = np.bincount(comp)
            problems.append(
                f"panel '{display_name(names[label])}' is in {n_comp} separate pieces; "
                f"only the largest ({sizes.max()} of {len(face_ids)} faces) is used"
            )
            face_ids = face_ids[comp == int(np.argmax(sizes))]
        angle_sum = np.zeros(len(V))
        np.add.at(angle_sum, F[face_ids].reshape(-1), angles[face_ids].reshape(-1))
        loops = _panel_loops(garment, int(label), face_ids, angle_sum)
        if not loops:
            problems.append(f"panel '{display_name(names[label])}' has no outline (a closed surface)")
            continue
        loop = loops[0]
        smooth = _smoothed_turning(loop, window)
        panels[int(label)] = _PanelData(names[label], int(label), loop, loops[1:], _runs(loop), smooth, n_comp)
    return names, panels, problems


def _template_runs(tpanel, present_labels: set[str], partner_of, label_of_tp, dart_edges, loose=None):
    """The template panel's non-dart segments grouped into runs of one neighbour.

    Returns a list of (neighbour label or 'open', [segments]) in loop order,
    starting at a run boundary.
    """
    segs = [s for s in tpanel.segments if (tpanel.id, s.name) not in dart_edges]
    if not segs:
        return []

    def nb(seg):
        hit = partner_of.get((tpanel.id, seg.name))
        if hit is None:
            lab = (loose or {}).get((tpanel.id, seg.name))
            return lab if lab is not None and lab in present_labels else "open"
        seam, is_a = hit
        other = seam.b if is_a else seam.a
        lab = label_of_tp[other[0]]
        return lab if lab in present_labels else "open"

    keys = [nb(s) for s in segs]
    n = len(segs)
    starts = [i for i in range(n) if keys[i] != keys[i - 1]]
    if not starts:
        return [(keys[0], segs)]
    out = []
    for i, st in enumerate(starts):
        en = starts[(i + 1) % len(starts)]
        count = (en - st) % n
        out.append((keys[st], [segs[(st + k) % n] for k in range(count)]))
    return out


def _upright(direction, grain) -> tuple[float, float] | None:
    """A template segment's direction in the frame where its panel's grain is +y."""
    if direction is None:
        return None
    g = np.asarray(grain, dtype=float)
    g = g / np.linalg.norm(g)
    d = np.asarray(direction, dtype=float)
    d = d / max(float(np.linalg.norm(d)), 1e-300)
    # Rotate g onto +y: (x, y) -> (x g_y - y g_x, x g_x + y g_y).
    return (float(d[0] * g[1] - d[1] * g[0]), float(d[0] * g[0] + d[1] * g[1]))


def _seg_length(s: TemplateSegment) -> float | None:
    return s.length


def _fractions(segs: list[TemplateSegment]) -> tuple[np.ndarray, bool]:
    """Cumulative split fractions of a run's template segments; False when lengths are unknown."""
    lengths = [_seg_length(s) for s in segs]
    known = all(x is not None and x > 0 for x in lengths)
    if not known:
        lengths = [1.0] * len(segs)
    c = np.cumsum(lengths)
    return c[:-1] / c[-1], known


def _dart_length_mm(garment, tpanel, edges, dart_edges, segments) -> float | None:
    """The template dart's mean leg length, scaled by the mesh panel's outline over the
    template panel's without its darts (the mesh's outline has them closed), in mm."""
    legs = [tpanel.segment(e).length for e in edges]
    rest = [s.length for s in tpanel.segments if (tpanel.id, s.name) not in dart_edges]
    if any(x is None for x in legs + rest) or sum(rest) <= 0:
        return None
    V = garment.vertices
    outline = sum(float(np.linalg.norm(np.diff(V[np.asarray(s.vertices)], axis=0), axis=1).sum()) for s in segments)
    return 0.5 * sum(legs) * outline * garment.mm_per_unit / sum(rest)


def extract_psg(
    garment,
    template: Template | None = None,
    templates=None,
    window: float | None = None,
    clean: bool = True,
    fallback: bool = True,
    ease: str = "auto",
) -> PSGMatch:
    """Extract the labelled garment's PSG and match it onto a template.

    Parameters
    ----------
    garment : Garment
        With per-face ``labels``; names are mapped to canonical labels.
    template : Template or str, optional
        The exemplar (a built-in template's name or a template file also do).
        None: the best-matching built-in template (see
        :func:`~garment_studio.pattern.consistency.choose_template`); the choice
        and the scores of every candidate are recorded in ``extra``.
    templates : list of Template, optional
        Candidates for the automatic choice (default: the built-in ones).
    window : float, optional
        Arc length (garment units) over which boundary turning is summed to find
        corners; default 0.6 % of the garment's diagonal (about 1 cm).
    clean : bool
        Give stray pieces of a label and unlabelled faces to the panel around
        them first (:func:`~garment_studio.pattern.cleanup.clean_labels`); the
        labels used are then in ``PSGMatch.labels``.
    fallback : bool
        Match panels the template lacks to the best-ranked other template that
        has them (``extra["panel_templates"]``); the structural comparison is
        still with the chosen template alone.
    ease : {"auto", "template", "plain"}
        Where seam ease comes from: the template's (its exemplar's length
        ratios), or 1.0 everywhere ("plain": the welded mesh shows equal sides).
        "auto": the template's when ``template`` is given, plain when it was
        chosen automatically (another design's gathers are a guess) and on
        borrowed panels.

    Returns
    -------
    PSGMatch
        Panels with their outlines split into segments (template names, kinds,
        partners, ease), darts and symmetric pairs from the template, problems
        in words, and the structural similarity and isomorphism to the template.
    """
    from garment_studio.pattern import consistency
    from garment_studio.pattern.cleanup import clean_labels

    if ease not in ("auto", "template", "plain"):
        raise ValueError(f"The parameter `ease` must be 'auto', 'template' or 'plain', got {ease!r}")
    ease_from_template = ease == "template" or (ease == "auto" and template is not None)

    if template is not None and not isinstance(template, Template):
        from garment_studio.pattern.template import find_template

        template = find_template(template)  # a built-in name or a template file

    if garment.labels is None:
        raise ValueError("The parameter `garment` has no labels: segment it first or give --labels")
    notes: list[str] = []
    used_labels = None
    if clean:
        cleaned, notes = clean_labels(garment)
        if notes:
            garment = garment.with_labels(cleaned)
            used_labels = cleaned
            used_labels.setflags(write=False)
    names, panels, problems = build_panels(garment, window=window)
    extra: dict = {"notes": notes}
    # Run graphs leave out runs shorter than this: noise on a predicted seam.
    min_run = SHORT_RUN * (float(np.linalg.norm(np.ptp(garment.vertices, axis=0))) if garment.n_vertices else 1.0)
    min_run_cm = min_run * garment.mm_per_unit / 10.0
    candidates = templates
    if template is None:
        from garment_studio.pattern.template import builtin_templates

        candidates = templates if templates is not None else builtin_templates()
        if not candidates:
            raise ValueError("no templates to choose from")
        mesh_graph = run_graph(names, panels, min_run)
        template, ranking = consistency.choose_template(mesh_graph, candidates, min_run_cm)
        extra["template_choice"] = ranking
        extra["template_auto"] = True
    else:
        extra["template_auto"] = False
    extra["run_graph"] = run_graph(names, panels, min_run)
    extra["min_run_cm"] = min_run_cm

    present = {panels[lab].name for lab in panels}
    primary = template
    for p in primary.panels:
        if p.label not in present:
            if p.optional:
                extra.setdefault("absent_optional", []).append(p.id)
            else:
                problems.append(f"panel '{display_name(p.label)}' of template '{primary.name}' is missing")
    missing = [pd.name for pd in panels.values() if pd.name not in primary.panel_by_label()]
    loose: dict[tuple[str, str], str] = {}
    if missing and fallback:
        # Panels the template lacks take their outline from the best-ranked other
        # template that has them (a dress template lacks sleeves; a shirt has them).
        if "template_choice" in extra:
            order = [r["name"] for r in extra["template_choice"]]
            pool = candidates
        else:
            from garment_studio.pattern.template import builtin_templates

            pool = builtin_templates()
            _best, rows = consistency.choose_template(run_graph(names, panels, min_run), pool, min_run_cm)
            order = [r["name"] for r in rows]
        by_name = {t.name: t for t in pool}
        ranked = [by_name[n] for n in order if n in by_name and by_name[n] is not primary]
        template, loose, borrowed = _with_fallbacks(primary, missing, ranked)
        extra["panel_templates"] = borrowed
    for name in missing:
        source = extra.get("panel_templates", {}).get(name)
        problems.append(
            f"panel '{display_name(name)}' is not in template '{primary.name}'"
            + (f"; its outline is matched to template '{source}'" if source else "")
        )
    tp_by_label = {p.label: p for p in template.panels}
    label_of_tp = {p.id: p.label for p in template.panels}
    partner_of = template.partner_of()
    dart_edges = template.dart_edges()

    # 1. Align every panel's mesh runs with its template runs.  Short runs the
    # template has no place for (a zigzag predicted seam touching a third panel
    # for a few edges) are absorbed into the runs beside them, then re-aligned.
    assignment: dict[tuple[int, int], list[TemplateSegment] | None] = {}  # (label, run index) -> template segments
    diag = float(np.linalg.norm(np.ptp(garment.vertices, axis=0))) if garment.n_vertices else 1.0
    absorbed: list[str] = []
    for lab, pdata in panels.items():
        tpanel = tp_by_label.get(pdata.name)
        if tpanel is None:
            for r in range(len(pdata.runs)):
                assignment[(lab, r)] = None
            continue
        truns = _template_runs(tpanel, present, partner_of, label_of_tp, dart_edges, loose)
        tl = [sum((s.length or 0.0) for s in segs) for _, segs in truns]
        tot = sum(tl)
        if tot <= 0:
            tl = [len(segs) for _, segs in truns]
            tot = sum(tl)
        tmpl_items = [(key, x / tot) for (key, _), x in zip(truns, tl)]
        for attempt in range(2):
            runs = pdata.runs
            L = max(pdata.loop.length, 1e-12)
            mesh_items = [("open" if r.neighbour == OPEN else names[r.neighbour], r.length / L) for r in runs]
            pairs, _cost = _align_runs(mesh_items, tmpl_items)
            pairs = _pair_leftovers(pairs, mesh_items, tmpl_items)
            short = [
                mi
                for mi, ti in pairs
                if mi is not None
                and ti is None
                and len(runs) > 1
                and runs[mi].length < max(ABSORB_FRACTION * L, ABSORB_DIAG * diag)
            ]
            if attempt == 1 or not short:
                break
            for mi in short:
                key = mesh_items[mi][0]
                what = "open edge" if key == "open" else f"seam with '{display_name(key)}'"
                absorbed.append(
                    f"'{display_name(pdata.name)}': {what} ({runs[mi].length * garment.mm_per_unit:.0f} mm)"
                )
            _absorb_runs(pdata, short)
        for mi, ti in pairs:
            if mi is not None:
                assignment[(lab, mi)] = truns[ti][1] if ti is not None else None
            if mi is None and ti is not None:
                key, segs = truns[ti]
                where = "open edge" if key == "open" else f"seam with '{display_name(key)}'"
                problems.append(
                    f"panel '{display_name(pdata.name)}': the template's {where} "
                    f"({', '.join(s.name for s in segs)}) is not found on the mesh"
                )
            if mi is not None and ti is None:
                r = runs[mi]
                key = mesh_items[mi][0]
                where = "an open edge" if key == "open" else f"a seam with '{display_name(key)}'"
                problems.append(
                    f"panel '{display_name(pdata.name)}' has {where} ({r.length * garment.mm_per_unit:.0f} mm) "
                    f"that template '{extra.get('panel_templates', {}).get(pdata.name, primary.name)}' does not have"
                )
    if absorbed:
        notes.append(
            f"{len(absorbed)} short boundary run(s) the template has no place for were joined to the runs "
            f"beside them: {'; '.join(absorbed)}"
        )

    # 2. Split runs into segments; seam runs once for both sides.
    # Pieces: (label, run index) -> list of (loop positions array, template segment or None)
    pieces: dict[tuple[int, int], list[tuple[np.ndarray, TemplateSegment | None]]] = {}

    def run_positions(pdata: _PanelData, r: _Run) -> np.ndarray:
        n = len(pdata.loop.vertices)
        return (r.start + np.arange(r.count + 1)) % n  # vertex positions, both ends

    def strength_at(pdata: _PanelData, pos: np.ndarray) -> np.ndarray:
        return np.abs(pdata.smooth[pos])

    pos_of_vertex = {lab: {int(v): i for i, v in enumerate(pd.loop.vertices)} for lab, pd in panels.items()}
    done: set[tuple[int, int]] = set()
    for lab, pdata in panels.items():
        for ri, r in enumerate(pdata.runs):
            if (lab, ri) in done:
                continue
            pos = run_positions(pdata, r)
            verts = pdata.loop.vertices[pos]
            segs = assignment.get((lab, ri))
            arc = np.concatenate([[0.0], np.cumsum(pdata.loop.edge_length[pos[:-1]])])
            arc = arc / max(arc[-1], 1e-300)
            strength = strength_at(pdata, pos)
            partner_lab = r.neighbour if r.neighbour != OPEN else None
            partner_run = None
            if partner_lab is not None and partner_lab in panels:
                # The partner's run covering the same seam (its loop runs the other way).
                pp = pos_of_vertex[partner_lab]
                mid = verts[len(verts) // 2 : len(verts) // 2 + 2]
                if len(mid) == 2 and int(mid[1]) in pp:
                    ppos = pp[int(mid[1])]
                    for rj, rr in enumerate(panels[partner_lab].runs):
                        n2 = len(panels[partner_lab].loop.vertices)
                        if (ppos - rr.start) % n2 < rr.count and rr.neighbour == lab:
                            partner_run = rj
                            break
            psegs = assignment.get((partner_lab, partner_run)) if partner_run is not None else None
            if partner_run is not None:
                ppd = panels[partner_lab]
                ppos_all = run_positions(ppd, ppd.runs[partner_run])
                pverts = ppd.loop.vertices[ppos_all]
                pmap = {int(v): i for i, v in enumerate(pverts)}
                # strength on the partner side at the same vertices
                pstr = np.array([abs(ppd.smooth[ppos_all[pmap[int(v)]]]) if int(v) in pmap else 0.0 for v in verts])
                strength = strength + pstr
            # How many pieces: the template's count on this side (the partner should agree).
            if segs is not None:
                k = len(segs)
                fr, known = _fractions(segs)
            elif psegs is not None:
                k = len(psegs)
                fr, known = _fractions(list(reversed(psegs)))
            else:
                k = 0
                known = False
                fr = np.zeros(0)
            if segs is not None and psegs is not None and len(psegs) != len(segs):
                problems.append(
                    f"seam '{display_name(pdata.name)}'-'{display_name(panels[partner_lab].name)}': the template "
                    f"has {len(segs)} stitches on one side and {len(psegs)} on the other"
                )
            if k == 0:
                # No template: split at clear corners only.
                cut = [i for i in range(1, len(pos) - 1) if strength[i] > CORNER_TURN]
                cut = _non_max(cut, strength, arc, 0.05)
            else:
                cut = _place_corners(strength, arc, np.asarray(fr, dtype=float), LENGTH_WEIGHT if known else 1.0)
            bounds = [0, *cut, len(pos) - 1]
            mine = []
            for j in range(len(bounds) - 1):
                seg = segs[j] if segs is not None and j < len(segs) else None
                mine.append((pos[bounds[j] : bounds[j + 1] + 1], seg))
            pieces[(lab, ri)] = mine
            done.add((lab, ri))
            if partner_run is not None and (partner_lab, partner_run) not in done:
                ppd = panels[partner_lab]
                prun = ppd.runs[partner_run]
                ppos_all = run_positions(ppd, prun)
                pverts = ppd.loop.vertices[ppos_all]
                pmap = {int(v): i for i, v in enumerate(pverts)}
                cut_verts = [int(verts[c]) for c in cut]
                pcut = []
                for v in cut_verts:
                    if v in pmap:
                        pcut.append(pmap[v])
                    elif len(pverts) > 2:
                        # A noisy seam whose sides differ near its ends: the nearest vertex.
                        d = np.linalg.norm(garment.vertices[pverts[1:-1]] - garment.vertices[v], axis=1)
                        pcut.append(1 + int(np.argmin(d)))
                pcut = sorted(set(pcut))
                if len(pcut) != len(cut_verts):
                    problems.append(
                        f"seam '{display_name(pdata.name)}'-'{display_name(ppd.name)}' is not the same run on both sides"
                    )
                pb = [0, *pcut, len(ppos_all) - 1]
                theirs = []
                for j in range(len(pb) - 1):
                    seg = psegs[j] if psegs is not None and j < len(psegs) else None
                    theirs.append((ppos_all[pb[j] : pb[j + 1] + 1], seg))
                pieces[(partner_lab, partner_run)] = theirs
                done.add((partner_lab, partner_run))

    # 3. Name the pieces, give them kinds, and find partners through shared vertices.
    seg_records: dict[int, list[dict]] = {}
    for lab, pdata in panels.items():
        recs = []
        used_names: set[str] = set()
        extra_count = 0
        for ri, r in enumerate(pdata.runs):
            for posi, seg in pieces.get((lab, ri), []):
                verts = pdata.loop.vertices[posi]
                # The last loop vertex wraps to the first: posi already covers it.
                gkind = _geometric_kind(pdata.loop, pdata.smooth, posi)
                if seg is not None and seg.name not in used_names:
                    name, kind, n_control, is_open = seg.name, seg.kind, seg.n_control, seg.open
                else:
                    while f"x{extra_count}" in used_names:
                        extra_count += 1
                    name = f"x{extra_count}"
                    extra_count += 1
                    kind = gkind
                    n_control = 4 if kind == "curve" else 0
                    is_open = r.neighbour == OPEN
                    seg = None
                used_names.add(name)
                length = float(pdata.loop.edge_length[posi[:-1]].sum())
                recs.append(
                    dict(
                        name=name,
                        kind=kind,
                        n_control=n_control,
                        open=r.neighbour == OPEN,
                        template_open=is_open,
                        neighbour=r.neighbour,
                        vertices=verts,
                        tseg=seg,
                        gkind=gkind,
                        length=length,
                    )
                )
        seg_records[lab] = recs

    # Partner lookup: the neighbour's piece sharing most edges with this one.  On a
    # clean labelling the two sides are the same edges run the other way; on a
    # noisy one their ends can differ by a few edges.
    by_side: dict[tuple[int, int], list[tuple[dict, set, set]]] = {}
    for lab, recs in seg_records.items():
        for rec in recs:
            v = [int(x) for x in rec["vertices"]]
            directed = set(zip(v[:-1], v[1:]))
            by_side.setdefault((lab, rec["neighbour"]), []).append((rec, directed, {(b, a) for a, b in directed}))

    def find_partner(lab: int, rec: dict):
        v = [int(x) for x in rec["vertices"]]
        mine = set(zip(v[:-1], v[1:]))
        best, best_n, best_rev = None, 0, True
        for other, directed, flipped in by_side.get((rec["neighbour"], lab), []):
            n_rev = len(mine & flipped)
            n_fwd = len(mine & directed)
            if max(n_rev, n_fwd) > best_n:
                best, best_n, best_rev = other, max(n_rev, n_fwd), n_rev >= n_fwd
        return best, best_rev

    tpartner = {}
    for seam in template.seams:
        tpartner[seam.a] = (seam.b, seam.ease, seam.reversed)
        tpartner[seam.b] = (seam.a, 1.0 / seam.ease, seam.reversed)
    out_panels: dict[str, PanelBoundary] = {}
    for lab, recs in seg_records.items():
        pdata = panels[lab]
        tpanel = tp_by_label.get(pdata.name)
        segs_out = []
        for rec in recs:
            partner = None
            rev = True
            seam_ease = 1.0
            if rec["neighbour"] != OPEN:
                other, rev = find_partner(lab, rec)
                if other is not None:
                    partner = (names[rec["neighbour"]], other["name"])
                    if tpanel is not None and rec["tseg"] is not None:
                        hit = tpartner.get((tpanel.id, rec["tseg"].name))
                        other_tp = tp_by_label.get(names[rec["neighbour"]])
                        borrowed = extra.get("panel_templates", {})
                        use_ease = ease_from_template and pdata.name not in borrowed
                        use_ease = use_ease and names[rec["neighbour"]] not in borrowed
                        if not use_ease:
                            pass
                        elif hit is not None and other_tp is not None and hit[0] == (other_tp.id, other["name"]):
                            seam_ease = float(hit[1])
                        elif other["tseg"] is not None and rec["tseg"].length and other["tseg"].length:
                            seam_ease = float(rec["tseg"].length / other["tseg"].length)
                        if hit is not None and other_tp is not None and hit[0] != (other_tp.id, other["name"]):
                            problems.append(
                                f"'{display_name(pdata.name)}' {rec['name']} is sewn to "
                                f"'{display_name(names[rec['neighbour']])}' {other['name']}, "
                                f"the template sews it to '{display_name(label_of_tp.get(hit[0][0], hit[0][0]))}' {hit[0][1]}"
                            )
                else:
                    problems.append(
                        f"'{display_name(pdata.name)}' {rec['name']}: no matching run on "
                        f"'{display_name(names[rec['neighbour']])}'"
                    )
            elif rec["tseg"] is not None and not rec["template_open"]:
                hit = tpartner.get((tpanel.id, rec["tseg"].name)) if tpanel is not None else None
                if hit is not None and label_of_tp.get(hit[0][0]) in present:
                    problems.append(
                        f"'{display_name(pdata.name)}' {rec['name']} is open on the mesh but the template sews it to "
                        f"'{display_name(label_of_tp[hit[0][0]])}'"
                    )
            vv = np.asarray(rec["vertices"], dtype=np.int64)
            vv.setflags(write=False)
            segs_out.append(
                BoundarySegment(
                    panel=pdata.name,
                    name=rec["name"],
                    kind=rec["kind"],
                    vertices=vv,
                    n_control=int(rec["n_control"]),
                    open_edge=rec["neighbour"] == OPEN,
                    partner=partner,
                    reversed_partner=rev,
                    ease=seam_ease,
                    direction=_upright(rec["tseg"].direction, tpanel.grain)
                    if rec["tseg"] is not None and tpanel is not None
                    else None,
                )
            )
        holes = []
        for h in pdata.holes:
            hv = h.vertices.copy()
            hv.setflags(write=False)
            holes.append(hv)
        out_panels[pdata.name] = PanelBoundary(
            panel=pdata.name,
            label=lab,
            segments=tuple(segs_out),
            symmetry_axis=bool(tpanel.symmetry_axis) if tpanel is not None else False,
            cut_on_fold=bool(tpanel.cut_on_fold) if tpanel is not None else False,
            holes=tuple(holes),
        )
    extra["geometric_kinds"] = {
        (panels[lab].name, rec["name"]): rec["gkind"] for lab, recs in seg_records.items() for rec in recs
    }
    extra["canonical_names"] = tuple(names)
    extra["ease_source"] = "template" if ease_from_template else "plain"

    # Darts and symmetry from the template, for the panels present.
    darts = []
    dart_mouths = {}
    for d in template.darts:
        tp = template.panel(d.panel)
        if tp.label not in out_panels:
            continue
        darts.append(Dart(panel=tp.label, edges=d.edges))
        # The dart's mouth: the corner between the segments just before and after it
        # (the welded dart's line leaves the outline there; flatten.darts opens it).
        idx = [tp.index(e) for e in d.edges]
        n = len(tp.segments)
        before = tp.segments[(min(idx) - 1) % n].name
        after = tp.segments[(max(idx) + 1) % n].name
        segs = {s.name: s for s in out_panels[tp.label].segments}
        if before in segs and after in segs and int(segs[before].vertices[-1]) == int(segs[after].vertices[0]):
            dart_mouths[(tp.label, d.edges)] = {
                "vertex": int(segs[before].vertices[-1]),
                "legs": (tp.segments[min(idx)].name, tp.segments[max(idx)].name),
                "length_mm": _dart_length_mm(garment, tp, d.edges, dart_edges, out_panels[tp.label].segments),
            }
    extra["dart_mouths"] = dart_mouths
    sym = []
    for s in template.symmetric:
        if s.a[1] is None or s.b[1] is None:
            continue
        la, lb = label_of_tp[s.a[0]], label_of_tp[s.b[0]]
        if la in out_panels and lb in out_panels:
            have_a = {x.name for x in out_panels[la].segments}
            have_b = {x.name for x in out_panels[lb].segments}
            if s.a[1] in have_a and s.b[1] in have_b:
                sym.append(SymmetryPair(a=(la, s.a[1]), b=(lb, s.b[1]), inner=la == lb))

    match = PSGMatch(
        template=primary.name,
        panels=out_panels,
        symmetric_pairs=tuple(sym),
        darts=tuple(darts),
        problems=tuple(dict.fromkeys(problems)),
        extra=extra,
    )
    g_mesh = match_graph(match)
    g_tmpl = consistency.template_graph(primary, present=set(out_panels))
    iso = consistency.compare_graphs(g_mesh, g_tmpl)
    extra["comparison"] = iso
    extra["template_obj"] = primary
    return PSGMatch(
        template=match.template,
        panels=match.panels,
        symmetric_pairs=match.symmetric_pairs,
        darts=match.darts,
        problems=match.problems,
        similarity=consistency.structural_similarity(g_mesh, g_tmpl),
        isomorphic=iso["isomorphic"],
        extra=extra,
        labels=used_labels,
    )


def _non_max(cands: list[int], strength: np.ndarray, arc: np.ndarray, min_gap: float) -> list[int]:
    """Keep the strongest of candidate corners closer than ``min_gap`` (arc fraction)."""
    keep: list[int] = []
    for c in sorted(cands, key=lambda i: -strength[i]):
        if all(abs(arc[c] - arc[k]) >= min_gap for k in keep):
            keep.append(c)
    return sorted(keep)


# ------------------------------------------------------------------- graphs
def run_graph(names, panels: dict[int, _PanelData], min_length: float = 0.0):
    """The mesh's panel multigraph before matching: one edge per seam run (contiguous shared boundary).

    Runs shorter than ``min_length`` (garment units) are left out, and the runs
    on either side of one joined when they have the same neighbour: a predicted
    seam that zigzags into a third panel for a few edges is one seam.  A run
    counted from both sides is one edge: the count between two panels is the
    larger of the two sides' counts.
    """
    import networkx as nx

    g = nx.MultiGraph()
    for pd in panels.values():
        g.add_node(pd.name)
    counts: dict[tuple[str, str], list[int]] = {}
    for pd in panels.values():
        keys = [r.neighbour for r in pd.runs if r.length >= min_length] or [r.neighbour for r in pd.runs]
        runs = [k for i, k in enumerate(keys) if len(keys) == 1 or k != keys[i - 1]]
        for nb in runs:
            if nb == OPEN or nb not in panels:
                continue
            other = panels[nb].name
            key = tuple(sorted((pd.name, other)))
            counts.setdefault(key, [0, 0])[0 if pd.name == key[0] else 1] += 1
    for (a, b), c in counts.items():
        for _ in range(max(c)):
            g.add_edge(a, b)
    return g


def match_graph(match: PSGMatch):
    """The matched PSG as a multigraph: one edge per sewn segment pair."""
    import networkx as nx

    g = nx.MultiGraph()
    for name in match.panels:
        g.add_node(name)
    seen = set()
    for name, pb in match.panels.items():
        for seg in pb.segments:
            if seg.partner is None:
                continue
            key = tuple(sorted([(name, seg.name), seg.partner]))
            if key in seen:
                continue
            seen.add(key)
            g.add_edge(name, seg.partner[0], segments=key)
    return g


def vertex_segments(match: PSGMatch) -> dict[str, dict[int, list[str]]]:
    """For every panel, each outline vertex's segment names (two at a corner).

    Returns ``{panel: {vertex: [segment, ...]}}``; a segment's kind, partner and
    ease are then ``match.segment(panel, name)``.
    """
    out: dict[str, dict[int, list[str]]] = {}
    for name, pb in match.panels.items():
        table: dict[int, list[str]] = {}
        for seg in pb.segments:
            for v in seg.vertices.tolist():
                names = table.setdefault(int(v), [])
                if seg.name not in names:
                    names.append(seg.name)
        out[name] = table
    return out

"""Boundary segments from labels alone: the fallback PSG when no template match is given.

:func:`segments_from_labels` splits each panel's outer boundary loop where the
panel across the boundary changes (seams) and, on unsewn runs, at sharp
corners; each seam run's partner is the run of the neighbouring panel over the
same (welded) vertices.  A segment is straight when a quick conformal
flattening puts it within ``STRAIGHT_TOLERANCE`` of its chord, else a curve
whose control point count is the smallest that fits it.  Mirror pairs (left and
right panels, and the two halves of a panel symmetric in itself) are found by
reflecting the garment through its sagittal plane.
"""

from __future__ import annotations

import numpy as np

from garment_studio.mesh.topology import boundary_loops, classify_panel, extract_panel
from garment_studio.pattern.model import BoundarySegment, PanelBoundary, PSGMatch, SymmetryPair

STRAIGHT_TOLERANCE = 0.012  # max distance to the chord over chord length, in a quick flattening
CORNER_ANGLE = np.deg2rad(50.0)  # an open boundary turning this sharply (3D) has a corner there
MIN_SEGMENT_EDGES = 2
SYMMETRY_TOLERANCE = 0.02  # mean mirror distance over garment diagonal for a mirror pair


def _neighbour_labels(garment, loop: np.ndarray, label: int) -> np.ndarray:
    """(len(loop),) label across each boundary edge loop[i] -> loop[i+1] (-1 for an open edge)."""
    F = garment.faces
    n = garment.n_vertices
    directed = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    keys = directed[:, 0] * n + directed[:, 1]
    order = np.argsort(keys)
    skeys = keys[order]
    a, b = loop, np.roll(loop, -1)
    out = np.full(len(loop), -1, dtype=np.int64)
    labels = garment.labels
    for query in (b * n + a, a * n + b):  # consistent orientation first, then flipped neighbours
        pos = np.searchsorted(skeys, query)
        pos = np.clip(pos, 0, len(skeys) - 1)
        hit = skeys[pos] == query
        # Several faces may share a directed key on flipped meshes: scan forward for another label.
        for i in np.flatnonzero(hit & (out < 0)):
            p = pos[i]
            while p < len(skeys) and skeys[p] == query[i]:
                lab = labels[order[p] // 3]
                if lab != label:
                    out[i] = lab
                    break
                p += 1
    return out


def _turning_3d(points: np.ndarray, window: int) -> np.ndarray:
    """(k,) angle between the incoming and outgoing boundary direction at every loop vertex."""
    k = len(points)
    prev = points - points[(np.arange(k) - window) % k]
    nxt = points[(np.arange(k) + window) % k] - points
    cosang = np.einsum("ij,ij->i", prev, nxt) / np.maximum(
        np.linalg.norm(prev, axis=1) * np.linalg.norm(nxt, axis=1), 1e-12
    )
    return np.arccos(np.clip(cosang, -1.0, 1.0))


def _split_runs(neighbour: np.ndarray) -> list[tuple[int, int]]:
    """Runs of equal neighbour labels as (start, end) loop positions, end exclusive (edges)."""
    k = len(neighbour)
    change = np.flatnonzero(neighbour != np.roll(neighbour, 1))
    if len(change) == 0:
        return [(0, k)]
    runs = []
    for i, s in enumerate(change):
        e = change[(i + 1) % len(change)]
        if e <= s:
            e += k
        runs.append((int(s), int(e)))
    return runs


def _merge_short(runs, neighbour, k):
    """Absorb runs of fewer than MIN_SEGMENT_EDGES edges (three-panel junction noise) into a neighbour run."""
    runs = list(runs)
    changed = True
    while changed and len(runs) > 2:
        changed = False
        for i, (s, e) in enumerate(runs):
            if e - s < MIN_SEGMENT_EDGES:
                j = (i - 1) % len(runs)
                ps, _pe = runs[j]
                runs[j] = (ps, ps + (runs[j][1] - ps) + (e - s))
                del runs[i]
                # Re-normalise positions so the first run starts below k.
                runs = [(s2 % k, s2 % k + (e2 - s2)) for s2, e2 in runs]
                changed = True
                break
    return runs


def _split_at_corners(run, points, turning, min_edges):
    """Split an open run at its sharpest interior turn(s) above CORNER_ANGLE."""
    s, e = run
    k = len(points)
    idx = np.arange(s + min_edges, e - min_edges + 1) % k
    if len(idx) == 0:
        return [run]
    best = int(np.argmax(turning[idx]))
    if turning[idx[best]] < CORNER_ANGLE:
        return [run]
    cut = s + min_edges + best
    return _split_at_corners((s, cut), points, turning, min_edges) + _split_at_corners(
        (cut, e), points, turning, min_edges
    )


def _quick_uv(panel) -> np.ndarray | None:
    """A conformal flattening of the panel, for classifying segments; None when it fails."""
    import igl

    loops = boundary_loops(panel.faces)
    if not loops:
        return None
    loop = loops[0]
    V = np.ascontiguousarray(panel.vertices)
    d = np.linalg.norm(V[loop][:, None] - V[loop][None, :], axis=2) if len(loop) < 1500 else None
    if d is None:
        i, j = 0, int(np.argmax(np.linalg.norm(V[loop] - V[loop[0]], axis=1)))
    else:
        i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    b = np.array([loop[i], loop[j]], dtype=np.int64)
    dist = float(np.linalg.norm(V[b[0]] - V[b[1]]))
    bc = np.array([[0.0, 0.0], [dist, 0.0]])
    try:
        uv, _ = igl.lscm(V, np.ascontiguousarray(panel.faces), b, bc)
    except Exception:  # noqa: BLE001 - libigl raises plain RuntimeError on degenerate input
        return None
    if not np.all(np.isfinite(uv)):
        return None
    return uv


def _deviation(points: np.ndarray) -> float:
    """Largest distance to the chord over the chord length."""
    chord = points[-1] - points[0]
    length = float(np.linalg.norm(chord))
    if length <= 0:
        return 1.0
    normal = np.array([-chord[1], chord[0]]) / length
    return float(np.abs((points - points[0]) @ normal).max() / length)


def _unify_mirrors(panels: dict, pairs, raw) -> dict:
    """Give mirrored segments one kind and control count (the flattening of either side may be noisy)."""
    from dataclasses import replace

    dev = {(p, s["name"]): s["deviation"] for p, info in raw.items() for s in info["segments"]}
    segs = {(p, s.name): s for p, pb in panels.items() for s in pb.segments}
    for pair in pairs:
        a, b = segs[pair.a], segs[pair.b]
        if a.kind != b.kind:
            kind = (
                "straight"
                if min(dev[pair.a], dev[pair.b]) <= STRAIGHT_TOLERANCE
                and max(dev[pair.a], dev[pair.b]) <= 2 * STRAIGHT_TOLERANCE
                else "curve"
            )
        else:
            kind = a.kind
        n = max(a.n_control, b.n_control, 4) if kind == "curve" else 0
        segs[pair.a] = replace(segs[pair.a], kind=kind, n_control=n)
        segs[pair.b] = replace(segs[pair.b], kind=kind, n_control=n)
    return {p: replace(pb, segments=tuple(segs[(p, s.name)] for s in pb.segments)) for p, pb in panels.items()}


def classify_kind(points: np.ndarray) -> tuple[str, int]:
    """("straight", 0) or ("curve", n_control) for a 2D polyline."""
    from garment_studio.flatten.bspline import (
        basis_matrix,
        chord_parameters,
        clamped_knots,
        curvature_knots,
        fit_clamped,
    )

    chord = points[-1] - points[0]
    length = float(np.linalg.norm(chord))
    arc = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
    if length <= 0 or arc <= 0:
        return "curve", 4
    normal = np.array([-chord[1], chord[0]]) / length
    dev = np.abs((points - points[0]) @ normal).max()
    if dev <= STRAIGHT_TOLERANCE * length and len(points) >= 2:
        return "straight", 0
    t = chord_parameters(points)
    for n in range(4, 7):
        knots = clamped_knots(curvature_knots(points, t, n - 4))
        P = fit_clamped(points, t, knots)
        res = np.linalg.norm(basis_matrix(knots, t) @ P - points, axis=1).max()
        if res <= 0.004 * arc:
            return "curve", n
    return "curve", 6


def _sagittal_mirror(garment, points: np.ndarray) -> np.ndarray:
    lateral = np.cross(garment.up, garment.front)
    lateral = lateral / np.linalg.norm(lateral)
    lo, hi = garment.bbox
    centre = 0.5 * (lo + hi) @ lateral
    return points - 2.0 * ((points @ lateral) - centre)[:, None] * lateral[None, :]


def segments_from_labels(garment, uv_hint: dict | None = None) -> PSGMatch:
    """A :class:`PSGMatch` built from the garment's labels alone (no template).

    Parameters
    ----------
    garment : Garment
        Must have labels.
    uv_hint : dict, optional
        Panel name -> (k, 2) 2D positions of the panel's vertices (in
        ``extract_panel`` order) to classify segments with; a quick conformal
        map is used otherwise.

    Returns
    -------
    PSGMatch
        ``template`` is ``""``; panels that are not usable get a line in ``problems``.
    """
    if garment.labels is None:
        raise ValueError("The parameter `garment` has no labels: segment it first or pass --labels")
    from garment_studio.pattern.cleanup import remove_teeth

    # As the template match does (pattern.cleanup.clean_labels): a tooth cannot be trued.
    labels, teeth = remove_teeth(garment, garment.labels)
    used_labels = None
    if teeth:
        garment = garment.with_labels(labels)
        used_labels = labels
        used_labels.setflags(write=False)
    problems: list[str] = []
    raw: dict[str, dict] = {}
    V = garment.vertices
    diag = float(np.linalg.norm(np.ptp(V, axis=0))) if len(V) else 1.0
    for label in np.unique(garment.labels[garment.labels >= 0]):
        name = garment.label_names[label]
        panel = extract_panel(garment, int(label))
        shape = classify_panel(panel.faces)
        if shape.kind in ("empty", "closed", "pieces"):
            what = {
                "empty": "has no faces",
                "closed": "has no boundary (a closed surface: segmentation did not cut it open)",
                "pieces": f"is {shape.n_components} separate pieces",
            }[shape.kind]
            problems.append(f"panel {name!r} {what}; it is not flattened")
            continue
        loops = boundary_loops(panel.faces)
        outer_local = loops[0]
        outer = panel.vertex_map[outer_local]
        holes = tuple(panel.vertex_map[h] for h in loops[1:])
        if holes:
            problems.append(f"panel {name!r} has {len(holes)} hole(s) in it; it is flattened with the hole(s) open")
        k = len(outer)
        neighbour = _neighbour_labels(garment, outer, int(label))
        runs = _merge_short(_split_runs(neighbour), neighbour, k)
        uv_local = (uv_hint or {}).get(name)
        if uv_local is None:
            uv_local = _quick_uv(panel)
        local_of = {int(g): i for i, g in enumerate(panel.vertex_map)}
        # Corners of unsewn runs from the flattened outline: a draped hem folds in 3D
        # but its pattern outline is smooth, so 3D turning would cut it at every fold.
        pts = uv_local[outer_local] if uv_local is not None else V[outer]
        window = max(1, k // 60)
        turning = _turning_3d(pts if pts.shape[1] == 3 else np.column_stack([pts, np.zeros(k)]), window)
        if len(runs) == 1:
            # One neighbour (or none) all round: cut at the sharpest corner and the farthest point.
            s0 = int(np.argmax(turning))
            far = int(np.argmax(np.linalg.norm(pts - pts[s0], axis=1)))
            cuts = sorted({s0, far})
            runs = [(cuts[0], cuts[1]), (cuts[1], cuts[0] + k)]
        split = []
        for run in runs:
            if neighbour[run[0] % k] < 0:
                split.extend(_split_at_corners(run, pts, turning, max(MIN_SEGMENT_EDGES, window)))
            else:
                split.append(run)
        segs = []
        for i, (s, e) in enumerate(split):
            verts = outer[np.arange(s, e + 1) % k]
            nb = int(neighbour[s % k])
            if uv_local is not None:
                kind, n_ctrl = classify_kind(uv_local[[local_of[int(v)] for v in verts]])
            else:
                kind, n_ctrl = "curve", 4
            segs.append(
                {
                    "name": f"s{i}",
                    "kind": kind,
                    "n_control": n_ctrl,
                    "vertices": verts,
                    "neighbour": nb,
                    "deviation": _deviation(uv_local[[local_of[int(v)] for v in verts]])
                    if uv_local is not None
                    else 1.0,
                }
            )
        raw[name] = {"label": int(label), "segments": segs, "holes": holes}

    # Partners: the run of the neighbouring panel over the same vertices.
    names_by_label = {v["label"]: n for n, v in raw.items()}
    partner: dict[tuple[str, str], tuple[str, str, bool]] = {}
    for name, info in raw.items():
        for seg in info["segments"]:
            nb = seg["neighbour"]
            if nb < 0 or nb not in names_by_label:
                continue
            other = names_by_label[nb]
            mine = set(seg["vertices"].tolist())
            best, best_overlap = None, 0
            for oseg in raw[other]["segments"]:
                overlap = len(mine & set(oseg["vertices"].tolist()))
                if overlap > best_overlap:
                    best, best_overlap = oseg, overlap
            if best is None or best_overlap < 2:
                continue
            rev = bool(seg["vertices"][0] == best["vertices"][-1])
            partner[(name, seg["name"])] = (other, best["name"], rev)
    # Sewn partners share the curve description so their key nodes correspond.
    for (pa, sa), (pb, sb, _r) in partner.items():
        a = next(s for s in raw[pa]["segments"] if s["name"] == sa)
        b = next(s for s in raw[pb]["segments"] if s["name"] == sb)
        if a["kind"] != b["kind"]:
            a["kind"] = b["kind"] = "curve"
        n = max(a["n_control"], b["n_control"], 4 if a["kind"] == "curve" else 0)
        a["n_control"] = b["n_control"] = n

    panels = {}
    for name, info in raw.items():
        segments = []
        for seg in info["segments"]:
            p = partner.get((name, seg["name"]))
            segments.append(
                BoundarySegment(
                    panel=name,
                    name=seg["name"],
                    kind=seg["kind"],
                    vertices=np.asarray(seg["vertices"], dtype=np.int64),
                    n_control=int(seg["n_control"]) if seg["kind"] == "curve" else 0,
                    open_edge=seg["neighbour"] < 0,
                    partner=(p[0], p[1]) if p else None,
                    reversed_partner=p[2] if p else True,
                )
            )
        panels[name] = PanelBoundary(panel=name, label=info["label"], segments=tuple(segments), holes=info["holes"])

    pairs = _mirror_pairs(garment, panels, diag)
    panels = _unify_mirrors(panels, pairs, raw)
    return PSGMatch(
        template="", panels=panels, symmetric_pairs=tuple(pairs), problems=tuple(problems), labels=used_labels
    )


def _mirror_pairs(garment, panels: dict, diag: float) -> list[SymmetryPair]:
    """Segment pairs that mirror each other through the garment's sagittal plane.

    A panel's mirror partner is the panel its reflected vertices land on (itself
    for a panel symmetric in itself); segments are then paired one to one by
    mutual nearest reflected distance.  Segments that are their own mirror (a
    centre-front seam) are not paired.
    """
    from scipy.spatial import cKDTree

    V = garment.vertices
    tol = SYMMETRY_TOLERANCE * diag
    verts = {p: np.unique(np.concatenate([s.vertices for s in pb.segments])) for p, pb in panels.items()}
    trees = {p: cKDTree(V[v]) for p, v in verts.items()}
    pairs = []
    seen = set()
    for pa in panels:
        mirrored = _sagittal_mirror(garment, V[verts[pa]])
        dists = {pb: float(np.mean(trees[pb].query(mirrored)[0])) for pb in panels}
        pb = min(dists, key=dists.get)
        if dists[pb] > tol or (pb, pa) in seen or (pa, pb) in seen:
            continue
        seen.add((pa, pb))
        segs_a, segs_b = panels[pa].segments, panels[pb].segments
        cost = np.full((len(segs_a), len(segs_b)), np.inf)
        for i, sa in enumerate(segs_a):
            m = _sagittal_mirror(garment, V[sa.vertices])
            for j, sb in enumerate(segs_b):
                if pa == pb and i == j:
                    continue
                cost[i, j] = float(np.mean(cKDTree(V[sb.vertices]).query(m)[0]))
        for i, sa in enumerate(segs_a):
            j = int(np.argmin(cost[i]))
            if not np.isfinite(cost[i, j]) or cost[i, j] > tol or int(np.argmin(cost[:, j])) != i:
                continue
            if pa == pb:
                if j < i:
                    continue  # each inner pair once
                if (
                    float(np.mean(cKDTree(V[sa.vertices]).query(_sagittal_mirror(garment, V[sa.vertices]))[0]))
                    < cost[i, j]
                ):
                    continue  # the segment is its own mirror
            pairs.append(SymmetryPair(a=(pa, sa.name), b=(pb, segs_b[j].name), inner=pa == pb))
    return pairs

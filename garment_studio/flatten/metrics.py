"""Quality metrics of a flattened pattern: pure functions over arrays (mm).

- :func:`stretch_ratios`, :func:`stretch_D`: the paper's eq. 19-20 (r_u, r_v: 3D
  length of a unit pattern step along weft u and warp v; D area weighted).
- :func:`shear_angles`: deviation from 90 degrees between the 3D pre-images of
  the pattern's u and v directions.
- :func:`straightness`, :func:`spline_residual`: distance of a segment's
  vertices to its line or spline.
- :func:`mirror_residual`, seam length mismatch, :func:`flipped_faces`,
  :func:`outline_self_intersects`.
- :func:`truth_deviation`: against a ground-truth pattern after the best rigid
  alignment (reflection allowed).
- :func:`pattern_metrics`: everything above for a whole :class:`Pattern`.
"""

from __future__ import annotations

import numpy as np


# ---------------------------------------------------------------- stretch
def _jacobian_inverse(V3: np.ndarray, faces: np.ndarray, uv: np.ndarray):
    """(m, 3, 2) map from pattern steps to 3D vectors per face, and (m,) 3D areas."""
    P = V3[faces]
    Q = uv[faces]
    E3 = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)  # (m, 3, 2)
    E2 = np.stack([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]], axis=2)  # (m, 2, 2)
    det = E2[:, 0, 0] * E2[:, 1, 1] - E2[:, 0, 1] * E2[:, 1, 0]
    safe = np.where(np.abs(det) > 1e-300, det, 1.0)
    inv = np.empty_like(E2)
    inv[:, 0, 0] = E2[:, 1, 1] / safe
    inv[:, 1, 1] = E2[:, 0, 0] / safe
    inv[:, 0, 1] = -E2[:, 0, 1] / safe
    inv[:, 1, 0] = -E2[:, 1, 0] / safe
    M = E3 @ inv  # 3D vector of a unit pattern step along u (column 0) and v (column 1)
    area = 0.5 * np.linalg.norm(np.cross(E3[:, :, 0], E3[:, :, 1]), axis=1)
    M[np.abs(det) <= 1e-300] = np.nan
    return M, area


def stretch_ratios(V3: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m,), (m,): r_u, r_v per face (eq. 19); > 1 where the 3D surface is longer than the pattern.

    V3 (n, 3) and uv (n, 2) in the same length unit; faces (m, 3).
    """
    M, _ = _jacobian_inverse(V3, faces, uv)
    return np.linalg.norm(M[:, :, 0], axis=1), np.linalg.norm(M[:, :, 1], axis=1)


def shear_angles(V3: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(m,) degrees: |angle between the 3D pre-images of pattern u and v - 90|."""
    M, _ = _jacobian_inverse(V3, faces, uv)
    a, b = M[:, :, 0], M[:, :, 1]
    c = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.abs(90.0 - np.degrees(np.arccos(np.clip(c, -1, 1))))


def stretch_D(V3: np.ndarray, faces: np.ndarray, uv: np.ndarray) -> float:
    """The paper's stretch metric D (eq. 20), area weighted over the 3D faces."""
    ru, rv = stretch_ratios(V3, faces, uv)
    _, area = _jacobian_inverse(V3, faces, uv)
    d = np.sqrt((ru - 1) ** 2 + (rv - 1) ** 2)
    good = np.isfinite(d)
    if not np.any(good) or area[good].sum() <= 0:
        return float("nan")
    # A collapsed face counts as fully stretched rather than silently vanishing.
    d = np.where(good, d, 1.0)
    return float(np.sum(area * d) / area.sum())


def outside_share(V3, faces, uv, tolerance: float = 0.05) -> float:
    """Area share of faces whose warp or weft stretch is outside +-tolerance."""
    ru, rv = stretch_ratios(V3, faces, uv)
    _, area = _jacobian_inverse(V3, faces, uv)
    bad = ~(np.isfinite(ru) & np.isfinite(rv)) | (np.abs(ru - 1) > tolerance) | (np.abs(rv - 1) > tolerance)
    return float(area[bad].sum() / max(area.sum(), 1e-300))


def signed_areas(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) signed pattern area of every face (positive: counter-clockwise, the 3D orientation)."""
    Q = uv[faces]
    return 0.5 * (
        (Q[:, 1, 0] - Q[:, 0, 0]) * (Q[:, 2, 1] - Q[:, 0, 1]) - (Q[:, 1, 1] - Q[:, 0, 1]) * (Q[:, 2, 0] - Q[:, 0, 0])
    )


def flipped_faces(uv: np.ndarray, faces: np.ndarray) -> int:
    """Faces whose pattern orientation is reversed or collapsed (signed area <= 0)."""
    return int(np.sum(~(signed_areas(uv, faces) > 0)))


def outline_self_intersects(points: np.ndarray) -> bool:
    """Whether the closed outline (b, 2) crosses itself."""
    from shapely.geometry import LinearRing

    if len(points) < 3:
        return True
    return not LinearRing(points).is_simple


# -------------------------------------------------------------- boundary
def straightness(points: np.ndarray) -> float:
    """Largest distance (same unit) of a polyline's points to the line through its ends."""
    chord = points[-1] - points[0]
    length = np.linalg.norm(chord)
    if length <= 0:
        return float(np.max(np.linalg.norm(points - points[0], axis=1)))
    n = np.array([-chord[1], chord[0]]) / length
    return float(np.max(np.abs((points - points[0]) @ n)))


def point_polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """(k,) distance of every point to a polyline (p, 2)."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    out = np.full(len(points), np.inf)
    for start in range(0, len(points), 256):
        P = points[start : start + 256]
        t = np.clip(np.einsum("kij,ij->ki", P[:, None, :] - a[None], ab) / denom, 0, 1)
        proj = a[None] + t[..., None] * ab[None]
        out[start : start + 256] = np.min(np.linalg.norm(P[:, None, :] - proj, axis=2), axis=1)
    return out


def spline_residual(points: np.ndarray, control_points: np.ndarray, knots: np.ndarray, samples: int = 400) -> float:
    """Largest distance of a curve segment's points to its clamped cubic B-spline."""
    from garment_studio.flatten.bspline import basis_matrix

    curve = basis_matrix(knots, np.linspace(0, 1, samples)) @ control_points
    return float(np.max(point_polyline_distance(points, curve)))


def _kabsch(A: np.ndarray, B: np.ndarray, reflect: bool | None):
    """Rigid (R, t) minimising |A - (B R^T + t)|; ``reflect`` True/False forces det -1/+1, None tries both."""
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    H = (B - cb).T @ (A - ca)
    U, _, Vt = np.linalg.svd(H)
    options = (True, False) if reflect is None else (reflect,)
    best = None
    for want_reflect in options:
        d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
        Dm = np.eye(len(ca))
        Dm[-1, -1] = d * (-1.0 if want_reflect else 1.0)
        R = Vt.T @ Dm @ U.T
        res = A - ((B - cb) @ R.T + ca)
        err = float(np.sum(res**2))
        if best is None or err < best[0]:
            best = (err, R, ca - cb @ R.T)
    return best[1], best[2]


def mirror_residual(A: np.ndarray, B: np.ndarray) -> float:
    """Largest distance between key nodes A (k, 2) and the best reflection of B (k, 2) onto them."""
    if len(A) < 2:
        return 0.0
    R, t = _kabsch(A, B, reflect=True)
    return float(np.max(np.linalg.norm(A - (B @ R.T + t), axis=1)))


def polyline_length(points: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


# ---------------------------------------------------------- ground truth
def truth_vertex_positions(faces: np.ndarray, corners: np.ndarray, n_vertices: int) -> np.ndarray:
    """(n, 2) one true position per vertex from per-corner positions (m, 3, 2) (the first corner seen)."""
    out = np.full((n_vertices, 2), np.nan)
    flat_v = faces.reshape(-1)[::-1]
    flat_c = corners.reshape(-1, 2)[::-1]
    out[flat_v] = flat_c  # reversed so the first occurrence wins
    return out


def true_run_length(faces: np.ndarray, corners: np.ndarray, run: np.ndarray) -> float:
    """Length on the true pattern of the boundary run ``run`` (vertex indices into ``faces``).

    Each edge is measured between the corners of the face it belongs to: a vertex
    where a dart opens has one true position per side of the dart, and one position
    per vertex would add the dart's mouth to a seam that ends there.
    """
    if len(run) < 2:
        return 0.0
    edges = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    lengths = np.linalg.norm(corners - np.roll(corners, -1, axis=1), axis=2).reshape(-1)
    n = int(max(faces.max(), run.max())) + 1
    key = np.minimum(edges[:, 0], edges[:, 1]) * n + np.maximum(edges[:, 0], edges[:, 1])
    order = np.argsort(key)
    wanted = np.minimum(run[:-1], run[1:]) * n + np.maximum(run[:-1], run[1:])
    at = np.clip(np.searchsorted(key[order], wanted), 0, len(key) - 1)
    found = key[order][at] == wanted
    if not found.all():
        return float("nan")
    return float(lengths[order][at].sum())


def truth_deviation(uv: np.ndarray, truth: np.ndarray, faces: np.ndarray | None = None) -> dict:
    """Compare a piece's layout with its true pattern, after the best rigid alignment (reflection allowed).

    Parameters
    ----------
    uv, truth : (k, 2) float64
        Our and the true position of every vertex, same unit (mm).
    faces : (p, 3) int64, optional
        For the outline Hausdorff distance and area error.

    Returns
    -------
    dict
        ``rms_mm``, ``max_mm``, ``rms_share`` / ``max_share`` (of the true
        bounding-box diagonal), ``grain_deg`` (angle between our +v and the true
        pattern's +y, either way along), ``hausdorff_mm``, ``area_error`` (relative).
    """
    ok = np.all(np.isfinite(uv), axis=1) & np.all(np.isfinite(truth), axis=1)
    A, B = truth[ok], uv[ok]
    R, t = _kabsch(A, B, reflect=None)
    aligned = uv @ R.T + t
    d = np.linalg.norm(aligned[ok] - A, axis=1)
    diag = float(np.linalg.norm(np.ptp(A, axis=0)))
    out = {
        "rms_mm": float(np.sqrt(np.mean(d**2))),
        "max_mm": float(d.max()),
        "rms_share": float(np.sqrt(np.mean(d**2)) / diag),
        "max_share": float(d.max() / diag),
        # Our warp (+v) in the true pattern's frame after the alignment, against the true
        # pattern's +y (a GarmentCode panel's own vertical, its grain), sign free.
        "grain_deg": float(np.degrees(np.arctan2(abs(R[0, 1]), abs(R[1, 1])))),
    }
    if faces is not None:
        from garment_studio.mesh.topology import boundary_loops

        loops = boundary_loops(faces)
        if loops:
            loop = loops[0]
            ours, true = aligned[loop], truth[loop]
            if np.all(np.isfinite(ours)) and np.all(np.isfinite(true)):
                h1 = point_polyline_distance(ours, np.vstack([true, true[:1]])).max()
                h2 = point_polyline_distance(true, np.vstack([ours, ours[:1]])).max()
                out["hausdorff_mm"] = float(max(h1, h2))

        def area(X):
            Q = X[faces]
            return 0.5 * np.abs(
                np.sum(
                    (Q[:, 1, 0] - Q[:, 0, 0]) * (Q[:, 2, 1] - Q[:, 0, 1])
                    - (Q[:, 1, 1] - Q[:, 0, 1]) * (Q[:, 2, 0] - Q[:, 0, 0])
                )
            )

        at = area(truth)
        out["area_error"] = float((area(uv) - at) / at) if at > 0 else float("nan")
    return out


# ------------------------------------------------------------ a pattern
def pattern_metrics(pattern, garment, truth_corners_cm: np.ndarray | None = None) -> dict:
    """Every metric of a :class:`~garment_studio.flatten.pattern_file.Pattern` against its garment.

    Parameters
    ----------
    pattern : Pattern
    garment : Garment
        The 3D garment the pattern was flattened from.
    truth_corners_cm : (m, 3, 2) float64, optional
        The corpus's true pattern (``*_pattern_corners_cm.npy``).

    Returns
    -------
    dict
        ``pieces``: name -> metrics; ``seams``: list; ``symmetry``: list; ``total``: summary.
    """
    V3 = garment.vertices_mm
    pieces = {}
    total_area = 0.0
    D_sum = 0.0
    out_sum = 0.0
    shear_sum = 0.0
    for p in pattern.pieces:
        X = p.vertices
        P3 = V3[p.vertex_ids]
        ru, rv = stretch_ratios(P3, p.faces, X)
        shear = shear_angles(P3, p.faces, X)
        _, area = _jacobian_inverse(P3, p.faces, X)
        A = float(area.sum())
        D = stretch_D(P3, p.faces, X)
        outside = outside_share(P3, p.faces, X)
        w = area / max(A, 1e-300)
        good = np.isfinite(shear)
        m = {
            "faces": int(len(p.faces)),
            "area_3d_mm2": A,
            "area_2d_mm2": p.area_mm2,
            "D": D,
            "warp_stretch_mean": float(np.nansum(w * (rv - 1))),
            "weft_stretch_mean": float(np.nansum(w * (ru - 1))),
            "warp_stretch_max": float(np.nanmax(np.abs(rv - 1))) if len(rv) else 0.0,
            "weft_stretch_max": float(np.nanmax(np.abs(ru - 1))) if len(ru) else 0.0,
            "shear_mean_deg": float(np.sum(w[good] * shear[good])),
            "shear_max_deg": float(np.max(shear[good])) if np.any(good) else float("nan"),
            "outside_5pct": outside,
            # How much narrower than the drape around the body the stretch prior cut it
            # (flatten.prior; 1: not at all).  D and the stretches are against the drape.
            "stretch_prior": float(pattern.extra.get("stretch_prior", {}).get(p.name, 1.0)),
            "flipped": flipped_faces(X, p.faces),
            "self_intersects": bool(outline_self_intersects(X[p.outline()])) if len(p.segments) else None,
            "segments": {},
        }
        for s in p.segments:
            pts = X[s.vertices]
            entry = {
                "kind": s.kind,
                "length_mm": polyline_length(pts),
                "constrained": bool(getattr(s, "constrained", True)),
            }
            if s.kind == "straight":
                entry["straightness_mm"] = straightness(pts)
            elif len(s.knots):
                entry["spline_mm"] = spline_residual(pts, s.control_points, s.knots)
            m["segments"][s.name] = entry
        # Residuals of the segments the flattening held; the others are reported as problems.
        held = [e for e in m["segments"].values() if e["constrained"]]
        straight = [e["straightness_mm"] for e in held if "straightness_mm" in e]
        curves = [e["spline_mm"] for e in held if "spline_mm" in e]
        m["free_segments"] = [n for n, e in m["segments"].items() if not e["constrained"]]
        m["straightness_max_mm"] = max(straight) if straight else 0.0
        m["spline_max_mm"] = max(curves) if curves else 0.0
        # The same over every segment, held or not (to compare with other flattenings).
        every = m["segments"].values()
        m["straightness_all_max_mm"] = max((e["straightness_mm"] for e in every if "straightness_mm" in e), default=0.0)
        m["spline_all_max_mm"] = max((e["spline_mm"] for e in every if "spline_mm" in e), default=0.0)
        if truth_corners_cm is not None:
            truth = truth_vertex_positions(p.faces, truth_corners_cm[p.face_ids] * 10.0, len(X))
            m["truth"] = truth_deviation(X, truth, p.faces)
        pieces[p.name] = m
        if np.isfinite(D):
            total_area += A
            D_sum += D * A
            out_sum += outside * A
            shear_sum += m["shear_mean_deg"] * A
    # Seams: achieved length ratio beside the wanted one (and the true pattern's).
    seams = []
    by_name = {p.name: p for p in pattern.pieces}
    for s in pattern.seams:
        if s.a[0] not in by_name or s.b[0] not in by_name:
            continue
        pa, pb = by_name[s.a[0]], by_name[s.b[0]]
        try:
            sa, sb = pa.segment(s.a[1]), pb.segment(s.b[1])
        except KeyError:
            continue
        # Measure over the vertices both sides share (their corners may differ at junctions).
        common_a = np.flatnonzero(np.isin(sa.source_vertices, sb.source_vertices))
        common_b = np.flatnonzero(np.isin(sb.source_vertices, sa.source_vertices))
        if len(common_a) < 2 or len(common_b) < 2:
            continue
        run_a = sa.vertices[common_a[0] : common_a[-1] + 1]
        run_b = sb.vertices[common_b[0] : common_b[-1] + 1]
        la = polyline_length(pa.vertices[run_a])
        lb = polyline_length(pb.vertices[run_b])
        seam = {
            "a": list(s.a),
            "b": list(s.b),
            "length_a_mm": la,
            "length_b_mm": lb,
            "ease": s.ease,
            "achieved_ratio": la / lb if lb > 0 else float("nan"),
            "mismatch_mm": la - s.ease * lb,
            "dart": s.a[0] == s.b[0],
            "free": bool(getattr(s, "free", False)),
        }
        if truth_corners_cm is not None:  # the same run of vertices on the true pattern
            true_a = true_run_length(pa.faces, truth_corners_cm[pa.face_ids] * 10.0, run_a)
            true_b = true_run_length(pb.faces, truth_corners_cm[pb.face_ids] * 10.0, run_b)
            if np.isfinite(true_a) and np.isfinite(true_b) and true_b > 0:
                seam |= {"true_ratio": true_a / true_b, "true_mismatch_mm": true_a - true_b}
        seams.append(seam)
    # Symmetry: key nodes of mirrored segments after the best reflection (jointly per piece pair).
    groups: dict[tuple, list] = {}
    seg_names = {p.name: {s.name for s in p.segments} for p in pattern.pieces}
    unenforced = {(tuple(a), tuple(b)) for a, b in pattern.extra.get("unenforced_symmetry", [])}
    toggles = pattern.toggles or {}
    enforced_groups: dict[tuple, bool] = {}
    for a, b, inner in pattern.symmetry:
        on = bool(toggles.get("inner" if inner else "mirror", False)) and (tuple(a), tuple(b)) not in unenforced
        key = (a[0], b[0], inner)
        enforced_groups[key] = enforced_groups.get(key, False) or on
    for a, b, inner in pattern.symmetry:
        if a[1] in seg_names.get(a[0], ()) and b[1] in seg_names.get(b[0], ()):
            groups.setdefault((a[0], b[0], inner), []).append((a, b))
    symmetry = []
    for (pa_name, pb_name, inner), pairs in groups.items():
        A, B, A_held, B_held = [], [], [], []
        for a, b in pairs:
            sa, sb = by_name[a[0]].segment(a[1]), by_name[b[0]].segment(b[1])
            A.append(_segment_keys(sa, sb)(by_name[a[0]].vertices))
            B.append(_segment_keys(sb, sa)(by_name[b[0]].vertices))
            A_held.append(_segment_keys(sa, sb, held_only=True)(by_name[a[0]].vertices))
            B_held.append(_segment_keys(sb, sa, held_only=True)(by_name[b[0]].vertices))
        # Mirrored segments run opposite ways or not: pick each pair's order that fits the joint reflection.
        rev = [False] * len(B)
        for _ in range(2):
            for i in range(len(B)):
                costs = []
                for flip in (False, True):
                    rev[i] = flip
                    BB = np.concatenate([b[::-1] if r else b for b, r in zip(B, rev, strict=True)])
                    costs.append(mirror_residual_sum(np.concatenate(A), BB))
                rev[i] = bool(costs[1] < costs[0])
        Bo = [b[::-1] if r else b for b, r in zip(B, rev, strict=True)]
        on = bool(toggles.get("inner" if inner else "mirror", False))
        held = [i for i, (a, b) in enumerate(pairs) if on and (tuple(a), tuple(b)) not in unenforced]
        # The residual of the pairs the flattening enforced, on their own: a group
        # often mixes held pairs with ones the drape contradicts (left free).
        held_res = (
            mirror_residual(
                np.concatenate([A_held[i] for i in held]),
                np.concatenate([B_held[i][::-1] if rev[i] else B_held[i] for i in held]),
            )
            if held
            else 0.0
        )
        A = np.concatenate(A)
        B = np.concatenate(Bo)
        symmetry.append(
            {
                "a": pa_name,
                "b": pb_name,
                "inner": inner,
                "pairs": len(pairs),
                "residual_mm": mirror_residual(A, B),
                "enforced": enforced_groups.get((pa_name, pb_name, inner), False),
                "enforced_pairs": len(held),
                "enforced_residual_mm": held_res,
            }
        )
    # Plain seams whose length the flattening held (the ones it left free, gathered or
    # eased beyond the template, are listed with their achieved ratio in ``seams``).
    plain = [abs(s["mismatch_mm"]) for s in seams if s["ease"] == 1.0 and not s["dart"] and not s["free"]]
    plain_all = [abs(s["mismatch_mm"]) for s in seams if s["ease"] == 1.0 and not s["dart"]]
    total = {
        "pieces": len(pieces),
        "D": D_sum / total_area if total_area > 0 else float("nan"),
        "shear_mean_deg": shear_sum / total_area if total_area > 0 else float("nan"),
        "outside_5pct": out_sum / total_area if total_area > 0 else float("nan"),
        "flipped": int(sum(m["flipped"] for m in pieces.values())),
        "self_intersecting": [n for n, m in pieces.items() if m["self_intersects"]],
        "straightness_max_mm": max((m["straightness_max_mm"] for m in pieces.values()), default=0.0),
        "spline_max_mm": max((m["spline_max_mm"] for m in pieces.values()), default=0.0),
        "straightness_all_max_mm": max((m["straightness_all_max_mm"] for m in pieces.values()), default=0.0),
        "spline_all_max_mm": max((m["spline_all_max_mm"] for m in pieces.values()), default=0.0),
        "symmetry_max_mm": max((s["residual_mm"] for s in symmetry), default=0.0),
        "enforced_symmetry_max_mm": max((s["enforced_residual_mm"] for s in symmetry if s["enforced"]), default=0.0),
        "inner_symmetry_max_mm": max((s["residual_mm"] for s in symmetry if s["inner"]), default=0.0),
        "mirror_symmetry_max_mm": max((s["residual_mm"] for s in symmetry if not s["inner"]), default=0.0),
        "free_segments": sum(len(m["free_segments"]) for m in pieces.values()),
        "seam_mismatch_max_mm": max(plain, default=0.0),
        "seam_mismatch_all_max_mm": max(plain_all, default=0.0),
        "free_seams": [
            f"{s['a'][0]}.{s['a'][1]} / {s['b'][0]}.{s['b'][1]}: {s['achieved_ratio']:.3f} (template {s['ease']:.3f})"
            for s in seams
            if s["free"]
        ],
    }
    if truth_corners_cm is not None:
        rms = [m["truth"]["rms_share"] for m in pieces.values()]
        total["truth_rms_share_mean"] = float(np.mean(rms)) if rms else float("nan")
        total["truth_hausdorff_max_mm"] = max(
            (m["truth"].get("hausdorff_mm", 0.0) for m in pieces.values()), default=0.0
        )
    return {"pieces": pieces, "seams": seams, "symmetry": symmetry, "total": total}


def _segment_keys(s, other, held_only: bool = False):
    """Key nodes of a segment: its control points when both sides are like curves, else its ends.

    ``held_only``: the control points only where both curves were held as splines
    (``constrained``); the flattening mirrors only the ends of a curve it left free,
    whose control points are then just a fit to the outline.
    """
    held = getattr(s, "constrained", True) and getattr(other, "constrained", True)
    if (
        s.kind == other.kind == "curve"
        and len(s.control_points) == len(other.control_points)
        and (held or not held_only)
    ):
        return lambda X: np.asarray(s.control_points)
    return lambda X: X[s.vertices[[0, -1]]]


def mirror_residual_sum(A, B) -> float:
    R, t = _kabsch(A, B, reflect=True)
    return float(np.sum((A - (B @ R.T + t)) ** 2))

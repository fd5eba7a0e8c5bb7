"""From a solved :class:`~garment_studio.flatten.solver.System` to the :class:`Pattern` model."""

from __future__ import annotations

import numpy as np

from garment_studio.flatten import bspline
from garment_studio.flatten.pattern_file import Pattern, Piece, Seam, Segment
from garment_studio.flatten.solver import PROBLEMS, _dart_pairs


def _grain_line(X: np.ndarray) -> np.ndarray:
    """A grain line along +v through the piece's centre, over 60 % of its height."""
    c = 0.5 * (X.min(axis=0) + X.max(axis=0))
    h = 0.3 * np.ptp(X[:, 1])
    return np.array([[c[0], c[1] - h], [c[0], c[1] + h]])


def to_pattern(system, step, weights=None, toggles=None) -> Pattern:
    """The :class:`Pattern` of a solve result (2D in mm, each piece in its own frame).

    Control points of curves come from the solve's spline unknowns when the
    curve constraint was on, else from a least-squares fit of the result.
    """
    # What the solve of ``step`` held and reported (a step kept and shown again carries
    # it; system.cache holds the last solve's), e.g. the lines and splines (a solve with
    # pinned corners holds more).
    known = step.decisions if step.decisions is not None else system.cache
    fits = known.get("solved_fits") or system.cache.get("fits", {})
    use_unknowns = toggles is None or toggles.curve
    control = np.concatenate([step.uv, step.control]) if len(step.control) else step.uv
    pieces = []
    for p in system.panels:
        X = np.asarray(step.uv[p.offset : p.offset + p.n], dtype=np.float64)
        X = np.where(np.isfinite(X), X, 0.0)
        segments = []
        corners = []
        for s in p.segments:
            pts = X[s.verts]
            knots = np.zeros(0)
            if s.kind == "curve":
                fit = fits.get((p.name, s.name))
                if fit is not None:
                    knots = fit["knots"]
                    t = fit["t"]
                else:
                    t = bspline.chord_parameters(pts)
                    knots = bspline.clamped_knots(bspline.curvature_knots(pts, t, s.n_control - 4))
                if use_unknowns and s.cp_offset >= 0 and fit is not None and "skip" not in fit:
                    inner = control[s.cp_offset : s.cp_offset + s.n_control - 2]
                    cp = np.vstack([pts[:1], inner, pts[-1:]])
                else:
                    cp = bspline.fit_clamped(pts, t, knots)
            else:
                cp = np.vstack([pts[0], pts[-1]])
            corners.append(int(s.verts[0]))
            fit = fits.get((p.name, s.name), {})
            if s.kind == "curve":
                held = toggles is None or toggles.curve
            else:
                held = toggles is None or toggles.straight
            held = held and bool(fit) and "skip" not in fit
            segments.append(
                Segment(
                    name=s.name,
                    kind=s.kind,
                    vertices=s.verts,
                    source_vertices=p.vmap[s.verts],
                    control_points=cp,
                    knots=knots,
                    open_edge=s.open_edge,
                    partner=s.partner,
                    reversed_partner=s.reversed_partner,
                    ease=s.ease,
                    constrained=held,
                )
            )
        pb = system.match.panels.get(p.name)
        fold = None
        if pb is not None and getattr(pb, "cut_on_fold", False):
            opens = [s for s in p.segments if s.open_edge and s.kind == "straight"]
            fold = max(opens, key=lambda s: s.length).name if opens else None
        pieces.append(
            Piece(
                name=p.name,
                label=p.label,
                vertices=X,
                faces=p.faces,
                vertex_ids=p.vmap,
                face_ids=p.fmap,
                corners=np.asarray(corners, dtype=np.int64),
                segments=tuple(segments),
                grain=_grain_line(X),
                fold=fold,
                holes=p.holes,
                problems=tuple(p.problems),
            )
        )
    seams = []
    seen = set()
    for p in system.panels:
        for s in p.segments:
            if s.partner is None:
                continue
            key = tuple(sorted([(p.name, s.name), tuple(s.partner)]))
            if key in seen:
                continue
            seen.add(key)
            free_seams = known.get("free_seams", set())
            is_free = (p.name, s.name) in free_seams or tuple(s.partner) in free_seams
            if toggles is not None and not toggles.seam:
                is_free = True
            seams.append(
                Seam(a=(p.name, s.name), b=tuple(s.partner), ease=s.ease, reversed=s.reversed_partner, free=is_free)
            )
    match = system.match
    return Pattern(
        pieces=tuple(pieces),
        seams=tuple(seams),
        # The darts flattening opened (flatten.darts): their legs, in outline order.
        darts=tuple((p.name, (a.name, b.name)) for p in system.panels for a, b in _dart_pairs(p)),
        # The pairs the solver holds (a segment cut at dart mouths pairs part by part).
        symmetry=tuple(
            ((system.panels[ia].name, sa.name), (system.panels[ib].name, sb.name), e["inner"])
            for e in (*system.inner_pairs, *system.cross_pairs)
            for (ia, sa), (ib, sb) in [(e["a"], e["b"])]
        ),
        weights=weights.as_dict() if weights is not None else {},
        toggles=toggles.as_dict() if toggles is not None else {},
        source=getattr(system.garment, "source", None),
        template=getattr(match, "template", None) or None,
        extra={
            # Per piece, how much narrower than the drape around the body its rest shape was (flatten.prior).
            "stretch_prior": dict(system.cache.get("stretch_prior", {})),
            "unenforced_symmetry": sorted([list(a), list(b)] for a, b in known.get("unenforced_symmetry", set()))
            if toggles is None or toggles.inner or toggles.mirror
            else [],
        },
        problems=tuple(system.problems) + tuple(m for k in PROBLEMS for m in known.get(k, ())),
    )

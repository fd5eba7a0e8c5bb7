"""GarmentCode pattern specifications: read them as pieces, write pieces as one, check one's structure.

The format (``*_specification.json``): ``pattern.panels`` maps a panel name to
its 2D ``vertices``, ``edges`` (``endpoints`` and an optional ``curvature``:
``quadratic`` / ``cubic`` with control points in the edge's relative frame, or
``circle`` with ``[radius, large_arc, right]``), and a 3D ``translation`` and
xyz Euler ``rotation`` (degrees) placing it around the body; ``pattern.stitches``
lists pairs of ``{panel, edge}``.  Lengths are in ``1 / units_in_meter`` metres
(cm in GarmentCode's own files).  Pieces are in mm.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from garment_studio.export.curves import (
    abs_to_rel,
    arc_to_cubics,
    elevate_quadratic,
    fit_cubic,
    point_at_fraction,
    rel_to_abs,
    sample_arc,
    sample_bezier,
)
from garment_studio.export.piece import (
    Dart,
    ExportError,
    Piece,
    Placement,
    Segment,
    chord_deviation,
    grain_line,
    make_dart,
    oriented,
    signed_area,
)

CURVATURE_TYPES = ("quadratic", "cubic", "circle")


def euler_xyz_to_matrix(euler_deg) -> np.ndarray:
    """GarmentCode's rotation: ``Rz @ Ry @ Rx`` of the xyz Euler angles in degrees (3, 3)."""
    x, y, z = np.deg2rad(np.asarray(euler_deg, float))
    rx = np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(z), -np.sin(z), 0], [np.sin(z), np.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_to_euler_xyz(r: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`euler_xyz_to_matrix` (one of the solutions), degrees."""
    r = np.asarray(r, float)
    sy = -r[2, 0]
    y = np.arcsin(np.clip(sy, -1.0, 1.0))
    if abs(np.cos(y)) > 1e-9:
        x = np.arctan2(r[2, 1], r[2, 2])
        z = np.arctan2(r[1, 0], r[0, 0])
    else:  # gimbal lock: put everything in x
        x = np.arctan2(-r[1, 2], r[1, 1])
        z = 0.0
    return tuple(float(v) for v in np.rad2deg([x, y, z]))


def to_3d(points_2d: np.ndarray, placement: Placement) -> np.ndarray:
    """Piece coordinates (n, 2) placed in 3D by a :class:`Placement` (n, 3), same length unit."""
    pts = np.asarray(points_2d, float)
    p3 = np.concatenate([pts, np.zeros((len(pts), 1))], axis=1)
    return p3 @ euler_xyz_to_matrix(placement.rotation).T + np.asarray(placement.translation, float)


# --------------------------------------------------------------------------- read


def load_spec(path) -> dict:
    """Read a specification file; :class:`ExportError` with the file name when it is not one."""
    path = Path(path)
    try:
        spec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ExportError(f"{path}: cannot read a GarmentCode specification ({exc})") from None
    problems = check_spec(spec)
    if problems:
        raise ExportError(f"{path}: not a valid GarmentCode specification: {problems[0]}")
    return spec


def pieces_from_spec(spec: dict, step: float = 2.0) -> list[Piece]:
    """The panels of a GarmentCode specification as export pieces (mm, counter-clockwise).

    Curves are sampled with chords of about ``step`` mm and keep their exact
    Bezier or circle form; stitches become seam partners; a stitch between two
    edges of one panel becomes a dart.  GarmentCode draws every panel
    counter-clockwise seen from outside the garment, so two sewn edges run
    against each other, unless the stitch is marked ``right_wrong`` (right
    side sewn to wrong side).  (Judging this from where the panels sit in 3D
    got 9 of the corpus's 488 clear-cut seams wrong.)
    """
    problems = check_spec(spec)
    if problems:
        raise ExportError(f"not a valid GarmentCode specification: {problems[0]}")
    pattern = spec["pattern"]
    mm = 1000.0 / float(spec.get("properties", {}).get("units_in_meter", 100))
    order = [n for n in pattern.get("panel_order", []) if n in pattern["panels"]]
    order += [n for n in pattern["panels"] if n not in order]

    partner: dict[tuple[str, int], tuple[str, int]] = {}
    right_wrong: set[tuple[str, int]] = set()
    for st in pattern.get("stitches", []):
        a, b = st[0], st[1]
        ka, kb = (a["panel"], int(a["edge"])), (b["panel"], int(b["edge"]))
        partner[ka], partner[kb] = kb, ka
        if len(st) > 2 and st[2] == "right_wrong":
            right_wrong.update({ka, kb})

    pieces = []
    reversed_names: dict[str, bool] = {}  # made counter-clockwise by reversing the loop
    for name in order:
        panel = pattern["panels"][name]
        verts = np.asarray(panel["vertices"], float) * mm
        segs = []
        for i, edge in enumerate(panel["edges"]):
            s, e = verts[edge["endpoints"][0]], verts[edge["endpoints"][1]]
            curv = edge.get("curvature")
            kind, beziers, arc = "straight", None, None
            if curv is None:
                pts = np.array([s, e])
            elif curv["type"] == "circle":
                r, large, right = curv["params"]
                arc = (float(r) * mm, bool(large), bool(right))
                pts = sample_arc(s, e, arc[0], arc[1], arc[2], step)
                beziers = arc_to_cubics(s, e, *arc)
                kind = "curve"
            else:
                cps = rel_to_abs(s, e, np.asarray(curv["params"], float))
                ctrl = np.concatenate([[s], cps, [e]])
                ctrl = elevate_quadratic(ctrl) if curv["type"] == "quadratic" else ctrl
                beziers = ctrl[None]
                pts = sample_bezier(ctrl, step)
                kind = "curve"
            key = (name, i)
            other = partner.get(key)
            segs.append(
                Segment(
                    name=f"e{i}",
                    points=pts,
                    kind=kind,
                    beziers=beziers,
                    arc=arc,
                    open_edge=other is None,
                    partner=None if other is None else (other[0], f"e{other[1]}"),
                    partner_reversed=key not in right_wrong,
                    label=str(edge.get("label", "")),
                    dart=other is not None and other[0] == name,
                )
            )
        placement = Placement(
            tuple(float(v) * mm for v in panel.get("translation", (0, 0, 0))),
            tuple(float(v) for v in panel.get("rotation", (0, 0, 0))),
        )
        piece = Piece(
            name=name,
            segments=tuple(segs),
            placement=placement,
            category=str(panel.get("label", "")),
            extra={"source": "garmentcode"},
        )
        ccw = oriented(piece)
        reversed_names[name], piece = ccw is not piece, ccw
        try:
            piece = piece.replace(grain=grain_line(piece, _warp_direction(name, panel)))
        except ExportError:
            pass  # a broken outline: reading still works, exporting it will say what is wrong
        pieces.append(piece)

    pieces = [_with_partner_reversal(p, reversed_names) for p in pieces]
    return [_with_darts(p) for p in pieces]


def _warp_direction(name: str, panel: dict) -> np.ndarray:
    """The grain (warp) direction in a GarmentCode panel's own frame.

    Sleeves are drafted along the arm (the panel's x axis); every other panel
    hangs with the body's up axis, which its 3D rotation maps into the panel.
    """
    if "sleeve" in name or panel.get("label") == "arm":
        return np.array([1.0, 0.0])
    up = euler_xyz_to_matrix(panel.get("rotation", (0, 0, 0))).T @ np.array([0.0, 1.0, 0.0])
    d = up[:2]
    return d / np.linalg.norm(d) if np.linalg.norm(d) > 0.3 else np.array([0.0, 1.0])


def _with_partner_reversal(piece: Piece, reversed_names: dict[str, bool]) -> Piece:
    """Seam directions after orienting: reversing a piece flipped its own side (see
    :func:`reverse_piece`), reversing the partner's piece flips it again (for a
    dart, the same piece: its two legs still run as before)."""
    segs = []
    for s in piece.segments:
        if s.partner is not None and reversed_names.get(s.partner[0]):
            s = dataclasses.replace(s, partner_reversed=not s.partner_reversed)
        segs.append(s)
    return piece.replace(segments=tuple(segs))


def _with_darts(piece: Piece) -> Piece:
    """Darts from pairs of consecutive segments of one piece sewn to each other."""
    darts: list[Dart] = []
    segs = piece.segments
    n = len(segs)
    for i, s in enumerate(segs):
        nxt = segs[(i + 1) % n]
        if s.dart and s.partner == (piece.name, nxt.name):
            darts.append(make_dart(piece, s.name, nxt.name))
    return piece.replace(darts=tuple(darts)) if darts else piece


# --------------------------------------------------------------------------- write


def _curved(pieces: list[Piece], tol: float) -> set[tuple[str, str]]:
    """The segments written as curves: the curves, and the lines straying more than ``tol``
    mm from their chords (a flattening leaves a bent line free; a straight edge would cut
    the piece off its outline).  A straight side sewn to a curve stays straight, as in
    GarmentCode's own patterns."""
    return {
        (p.name, s.name)
        for p in pieces
        for s in p.segments
        if s.kind == "curve" or (len(s.points) > 2 and chord_deviation(s.points) > tol)
    }


def _split_counts(pieces: list[Piece], tol: float, curved: set) -> dict[tuple[str, str], int]:
    """How many cubic edges each curve needs to stay within ``tol`` mm; both sides of a seam get the same count."""
    need: dict[tuple[str, str], int] = {}
    for p in pieces:
        for s in p.segments:
            k = 1
            if (p.name, s.name) in curved and s.arc is None and not (s.beziers is not None and len(s.beziers) == 1):
                # at most 16 cubics, each fitted to at least 4 points
                k_max = max(1, min(16, (len(s.points) - 1) // 3))
                while True:
                    errs = [fit_cubic(part)[1] for part in _split_polyline(s.points, k)]
                    if max(errs) <= tol or k >= k_max:
                        break
                    k = min(2 * k, k_max)
            need[(p.name, s.name)] = k
    # A seam is split the same on both sides (so stitches stay one-to-one).
    for (pn, sn), k in list(need.items()):
        for p in pieces:
            if p.name != pn:
                continue
            s = p.segment(sn)
            if s.partner is not None and s.partner in need:
                m = max(k, need[s.partner])
                need[(pn, sn)] = need[s.partner] = m
    return need


def _split_polyline(points: np.ndarray, k: int) -> list[np.ndarray]:
    """A polyline cut into ``k`` runs of equal arc length (cut points inserted)."""
    if k <= 1:
        return [np.asarray(points, float)]
    pts = np.asarray(points, float)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    out = []
    for j in range(k):
        a, b = cum[-1] * j / k, cum[-1] * (j + 1) / k
        inner = pts[(cum > a + 1e-9) & (cum < b - 1e-9)]
        pa = point_at_fraction(pts, j / k)[0]
        pb = point_at_fraction(pts, (j + 1) / k)[0]
        out.append(np.concatenate([[pa], inner, [pb]]))
    return out


def spec_from_pieces(pieces: list[Piece], tol: float = 0.5) -> dict:
    """A GarmentCode specification of the pieces (cm, relative curvature).

    Straight segments are straight edges (unless they stray more than ``tol`` mm from
    their chords); a circle arc stays a ``circle`` edge; every other curve is a
    ``cubic`` edge (its exact Bezier when known, else a least-squares fit), split
    into several edges, on both sides of its seam alike, where one cubic would stray
    more than ``tol`` mm.  Seams become ``stitches``, each piece's
    :class:`Placement` its translation and rotation.
    """
    if not pieces:
        raise ExportError("the pattern has no pieces")
    cm = 0.1
    curved = _curved(pieces, tol)
    need = _split_counts(pieces, tol, curved)
    edge_ids: dict[tuple[str, str], list[int]] = {}
    panels = {}
    for p in pieces:
        verts: list[np.ndarray] = []
        edges: list[dict] = []
        for s in p.segments:
            k = need.get((p.name, s.name), 1)
            parts = _split_polyline(s.points, k)
            ids = []
            for part in parts:
                start_idx = len(verts)
                verts.append(part[0])
                edge: dict = {"endpoints": [start_idx, None]}
                a, b = part[0], part[-1]
                if (p.name, s.name) in curved:
                    if s.arc is not None:
                        edge["curvature"] = {
                            "type": "circle",
                            "params": [s.arc[0] * cm, int(bool(s.arc[1])), int(bool(s.arc[2]))],
                        }
                    else:
                        if k == 1 and s.beziers is not None and len(s.beziers) == 1:
                            ctrl = s.beziers[0]
                        else:
                            ctrl, _ = fit_cubic(part)
                        rel = abs_to_rel(a, b, ctrl[1:3])
                        edge["curvature"] = {"type": "cubic", "params": rel.tolist()}
                if s.label:
                    edge["label"] = s.label
                ids.append(len(edges))
                edges.append(edge)
            edge_ids[(p.name, s.name)] = ids
        n = len(verts)
        for i, e in enumerate(edges):
            e["endpoints"][1] = (i + 1) % n
        placement = p.placement or Placement()
        panel = {
            "translation": [float(v) * cm for v in placement.translation],
            "rotation": [float(v) for v in placement.rotation],
            "vertices": (np.asarray(verts) * cm).tolist(),
            "edges": edges,
        }
        if p.category:
            panel["label"] = p.category
        panels[p.name] = panel

    stitches, done = [], set()
    for p in pieces:
        for s in p.segments:
            if s.partner is None or s.fold or s.partner not in edge_ids or (p.name, s.name) in done:
                continue
            done.update({(p.name, s.name), s.partner})
            mine, theirs = edge_ids[(p.name, s.name)], edge_ids[s.partner]
            theirs = theirs[::-1] if s.partner_reversed else theirs
            # Every panel is written counter-clockwise, so a seam whose sides run the
            # same way is sewn right side to wrong side (as pieces_from_spec reads it).
            flag = [] if s.partner_reversed else ["right_wrong"]
            for ea, eb in zip(mine, theirs, strict=True):
                stitches.append([{"panel": p.name, "edge": ea}, {"panel": s.partner[0], "edge": eb}, *flag])
    return {
        "pattern": {"panels": panels, "stitches": stitches, "panel_order": [p.name for p in pieces]},
        "parameters": {},
        "parameter_order": [],
        "properties": {
            "curvature_coords": "relative",
            "normalize_panel_translation": False,
            "normalized_edge_loops": True,
            "units_in_meter": 100,
        },
    }


def write_spec(spec: dict) -> str:
    """The specification as JSON text (7-bit ASCII)."""
    return json.dumps(spec, indent=2, ensure_ascii=True)


# --------------------------------------------------------------------------- check


def _is_xy(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == 2 and all(isinstance(c, (int, float)) for c in v)


def check_spec(spec) -> list[str]:
    """What GarmentCode's loader needs from a specification, as a list of problems (empty when fine).

    Checks: ``pattern.panels`` is a non-empty mapping; each panel has a
    3-vector ``translation`` and ``rotation``, 2D ``vertices`` and ``edges``
    whose ``endpoints`` index the vertices and chain into one closed loop;
    curvatures are of a known type with the right parameters; every stitch
    names two existing edges and no edge is stitched twice; ``properties``
    says ``curvature_coords: relative`` and ``units_in_meter``.
    """
    problems: list[str] = []
    if not isinstance(spec, dict) or not isinstance(spec.get("pattern"), dict):
        return ["the file has no 'pattern' object"]
    panels = spec["pattern"].get("panels")
    if not isinstance(panels, dict) or not panels:
        return ["'pattern.panels' is missing or empty"]
    props = spec.get("properties", {})
    if props.get("curvature_coords", "relative") != "relative":
        problems.append("properties.curvature_coords must be 'relative'")
    if not isinstance(props.get("units_in_meter", 100), (int, float)) or props.get("units_in_meter", 100) <= 0:
        problems.append("properties.units_in_meter must be a positive number")
    for name, panel in panels.items():
        where = f"panel {name!r}"
        if not isinstance(panel, dict):
            problems.append(f"{where} is not an object")
            continue
        for key in ("translation", "rotation"):
            v = panel.get(key)
            if not (isinstance(v, list) and len(v) == 3 and all(isinstance(c, (int, float)) for c in v)):
                problems.append(f"{where}: '{key}' must be 3 numbers")
        verts = panel.get("vertices")
        edges = panel.get("edges")
        if not isinstance(verts, list) or len(verts) < 2 or not all(_is_xy(v) for v in verts):
            problems.append(f"{where}: 'vertices' must be a list of [x, y]")
            continue
        if not isinstance(edges, list) or len(edges) < 2:
            problems.append(f"{where}: 'edges' must list at least 2 edges")
            continue
        ok = True
        for i, e in enumerate(edges):
            ep = e.get("endpoints") if isinstance(e, dict) else None
            if not (
                isinstance(ep, list) and len(ep) == 2 and all(isinstance(j, int) and 0 <= j < len(verts) for j in ep)
            ):
                problems.append(f"{where}: edge {i} has bad 'endpoints'")
                ok = False
                continue
            curv = e.get("curvature")
            if curv is None:
                continue
            t, params = (
                curv.get("type") if isinstance(curv, dict) else None,
                curv.get("params") if isinstance(curv, dict) else None,
            )
            if t not in CURVATURE_TYPES:
                problems.append(f"{where}: edge {i} has unknown curvature type {t!r}")
            elif t == "quadratic" and not (isinstance(params, list) and len(params) == 1 and _is_xy(params[0])):
                problems.append(f"{where}: edge {i}: a quadratic curvature needs 1 control point")
            elif t == "cubic" and not (
                isinstance(params, list) and len(params) == 2 and all(_is_xy(q) for q in params)
            ):
                problems.append(f"{where}: edge {i}: a cubic curvature needs 2 control points")
            elif t == "circle" and not (
                isinstance(params, list) and len(params) == 3 and isinstance(params[0], (int, float)) and params[0] > 0
            ):
                problems.append(f"{where}: edge {i}: a circle curvature needs [radius, large_arc, right]")
        if ok:
            for i, e in enumerate(edges):
                nxt = edges[(i + 1) % len(edges)]
                if e["endpoints"][1] != nxt["endpoints"][0]:
                    problems.append(f"{where}: edge {i} does not end where edge {(i + 1) % len(edges)} starts")
                    break
    seen = set()
    for k, st in enumerate(spec["pattern"].get("stitches", [])):
        if not isinstance(st, list) or len(st) < 2 or not all(isinstance(side, dict) for side in st[:2]):
            problems.append(f"stitch {k} is not a pair of {{panel, edge}}")
            continue
        for side in st[:2]:
            pn, ei = side.get("panel"), side.get("edge")
            if pn not in panels or not isinstance(ei, int) or not (0 <= ei < len(panels[pn].get("edges", []))):
                problems.append(f"stitch {k} names a missing edge {pn!r}/{ei!r}")
            elif (pn, ei) in seen:
                problems.append(f"stitch {k}: edge {pn!r}/{ei} is stitched twice")
            else:
                seen.add((pn, ei))
    return problems


def spec_area(spec: dict, panel: str) -> float:
    """Area (mm^2) of one panel of a specification, its curves sampled finely."""
    pieces = {p.name: p for p in pieces_from_spec(spec, step=0.5)}
    from garment_studio.export.piece import sew_line

    return abs(signed_area(sew_line(pieces[panel])))

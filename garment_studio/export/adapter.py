"""From the flattening's pattern (``*.pattern.json``) or a GarmentCode specification to export pieces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from garment_studio.export.piece import ExportError, Piece, Placement, Segment, make_dart, oriented


def placement_from_3d(points_2d: np.ndarray, points_3d: np.ndarray) -> Placement:
    """The rigid placement (GarmentCode translation + xyz Euler rotation) that best maps a piece onto its 3D panel.

    Least squares (Kabsch) of the piece's points lifted to ``z = 0`` onto their
    3D positions; both in the same unit (mm).

    Parameters
    ----------
    points_2d : (n, 2) float
    points_3d : (n, 3) float
    """
    from garment_studio.export.garmentcode import matrix_to_euler_xyz

    a = np.concatenate([np.asarray(points_2d, float), np.zeros((len(points_2d), 1))], axis=1)
    b = np.asarray(points_3d, float)
    ca, cb = a.mean(0), b.mean(0)
    h = (a - ca).T @ (b - cb)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    t = cb - r @ ca
    return Placement(tuple(float(v) for v in t), matrix_to_euler_xyz(r))


def pieces_from_pattern(
    pattern, garment_vertices_mm: np.ndarray | None = None, clearance_mm: float | None = 30.0
) -> list[Piece]:
    """Export pieces of a flattened :class:`garment_studio.flatten.pattern_file.Pattern`.

    Parameters
    ----------
    pattern : Pattern
    garment_vertices_mm : (v, 3) float, optional
        The 3D garment's vertices in mm, for each piece's 3D placement (the
        GarmentCode export); without them pieces are placed at the origin.
    clearance_mm : float or None
        Move each flat piece out along its normal until it is this far beyond
        the whole garment, so a simulator starts from panels around the body,
        not through it (as GarmentCode's own placements are); None keeps the
        best fit onto the drape.
    """
    if not pattern.pieces:
        raise ExportError("the pattern has no pieces")
    out = []
    seams = {}
    for s in pattern.seams:
        seams[tuple(s.a)] = (tuple(s.b), s.reversed)
        seams[tuple(s.b)] = (tuple(s.a), s.reversed)
    for p in pattern.pieces:
        if len(p.segments) == 0:
            raise ExportError(f"piece {p.name!r} has no outline segments")
        segs = []
        for s in p.segments:
            partner = s.partner
            rev = s.reversed_partner
            if partner is None and (p.name, s.name) in seams:
                partner, rev = seams[(p.name, s.name)]
            segs.append(
                Segment(
                    name=s.name,
                    points=p.vertices[s.vertices],
                    kind=s.kind,
                    open_edge=bool(s.open_edge) and partner is None,
                    fold=p.fold == s.name,
                    partner=None if p.fold == s.name else partner,
                    partner_reversed=bool(rev),
                    dart=partner is not None and partner[0] == p.name,
                )
            )
        placement = None
        if garment_vertices_mm is not None and len(p.vertex_ids):
            g = np.asarray(garment_vertices_mm, float)
            placement = placement_from_3d(p.vertices, g[p.vertex_ids])
            if clearance_mm is not None:
                placement = _clear_of(placement, p.vertices, g, clearance_mm)
        piece = Piece(
            name=p.name,
            segments=tuple(segs),
            grain=np.asarray(p.grain, float) if p.grain is not None and len(p.grain) == 2 else None,
            placement=placement,
            cutouts=tuple(p.vertices[np.asarray(h, int)] for h in p.holes if len(h) >= 3),
            source_area=abs(float(p.area_mm2)) if len(p.faces) else None,
            extra={"source": "pattern", "label": int(p.label)},
        )
        out.append(oriented(piece))
    darts = list(pattern.darts)
    if darts:
        by = {q.name: q for q in out}
        for piece_name, (a, b) in darts:
            if piece_name not in by:
                continue
            q = by[piece_name]
            names = [s.name for s in q.segments]
            if a in names and b in names:
                ia, ib = names.index(a), names.index(b)
                n = len(names)
                if (ia + 1) % n == ib:
                    by[piece_name] = q.replace(darts=q.darts + (make_dart(q, a, b),))
                elif (ib + 1) % n == ia:
                    by[piece_name] = q.replace(darts=q.darts + (make_dart(q, b, a),))
        out = [by[q.name] for q in out]
    return out


def _clear_of(placement: Placement, points_2d: np.ndarray, garment: np.ndarray, clearance: float) -> Placement:
    """The placement moved along the piece's normal until the piece lies ``clearance`` beyond ``garment``."""
    from garment_studio.export.garmentcode import euler_xyz_to_matrix, to_3d

    n = euler_xyz_to_matrix(placement.rotation)[:, 2]
    need = float((garment @ n).max() - (to_3d(points_2d, placement) @ n).min() + clearance)
    if need <= 0:
        return placement
    t = np.asarray(placement.translation, float) + need * n
    return Placement(tuple(float(v) for v in t), placement.rotation)


def load_pieces(path) -> tuple[list[Piece], dict]:
    """Read a pattern file (``*.pattern.json`` from the flattening, or a GarmentCode ``*_specification.json``).

    Returns the pieces and a dict of metadata (``style`` name, ``pattern`` object when there is one).
    """
    import json

    path = Path(path)
    if not path.is_file():
        raise ExportError(f"{path}: no such pattern file")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ExportError(f"{path}: not a pattern file ({exc})") from None
    style = path.name.split(".")[0].removesuffix("_specification")
    if isinstance(data, dict) and "pattern" in data and "format" not in data:
        from garment_studio.export.garmentcode import check_spec, pieces_from_spec

        problems = check_spec(data)
        if problems:
            raise ExportError(f"{path}: not a valid GarmentCode specification: {problems[0]}")
        pieces = pieces_from_spec(data)
        if not pieces:
            raise ExportError(f"{path}: the pattern has no pieces")
        return pieces, {"style": style}
    from garment_studio.flatten.pattern_file import PatternFileError, pattern_from_dict

    try:
        pattern = pattern_from_dict(data)
    except PatternFileError as exc:
        raise ExportError(f"{path}: {exc}") from None
    if not pattern.pieces:
        raise ExportError(f"{path}: the pattern has no pieces")
    verts = None
    mesh = None
    if pattern.source:
        # the mesh as written, else beside the pattern file (a moved project folder)
        for candidate in (Path(pattern.source), path.parent / Path(pattern.source).name):
            if candidate.is_file():
                mesh = candidate
                break
    if mesh is not None:
        try:
            from garment_studio.mesh.io import read_mesh

            g = read_mesh(mesh)
            verts = np.asarray(g.vertices, float) * float(g.mm_per_unit)
        except Exception:  # the placement is optional; a missing or changed mesh only loses it
            verts = None
    if verts is not None:
        top = max((int(p.vertex_ids.max()) for p in pattern.pieces if len(p.vertex_ids)), default=-1)
        if top >= len(verts):  # not the mesh this pattern was flattened from
            verts = None
    return pieces_from_pattern(pattern, verts), {"style": style, "pattern": pattern}

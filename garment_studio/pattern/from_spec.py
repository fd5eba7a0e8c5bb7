"""Build a :class:`~garment_studio.pattern.template.Template` from a GarmentCode specification.

Panels become template panels named by their canonical label; each panel edge
becomes a boundary segment ``e<i>`` (straight without curvature, a curve with
``circle``/``quadratic``/``cubic`` curvature); stitches between two panels become
seams (ease = length ratio of the two edges), stitches within one panel darts;
edges in no stitch are open.  Left/right panel pairs and their mirrored edges
become symmetric pairs; a panel that is mirror symmetric about its vertical
(grain) line gets ``symmetry_axis``.
"""

from __future__ import annotations

import math

import numpy as np

from garment_studio.pattern.labels import canonical_label, canonical_names, mirror_label
from garment_studio.pattern.spec import Spec, SpecEdge, read_spec
from garment_studio.pattern.template import (
    Template,
    TemplateDart,
    TemplateError,
    TemplatePanel,
    TemplateSeam,
    TemplateSegment,
    TemplateSymmetry,
)


def curve_control_points(edge: SpecEdge) -> int:
    """Control points of the cubic B-spline that follows a curved edge.

    A Bezier of degree 2 or 3 is one cubic span (4 points); a circular arc gets
    one more point per quarter turn beyond the first.
    """
    if edge.curvature is None:
        return 0
    if edge.curvature["type"] != "circle":
        return 4
    pts = edge.points(33)
    d = np.diff(pts, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = float(np.abs(np.angle(np.exp(1j * np.diff(ang)))).sum())
    return 4 + max(0, math.ceil(turn / (math.pi / 2)) - 1)


def edge_directions(edges: tuple[SpecEdge, ...]) -> list[tuple[float, float] | None]:
    """Every edge's unit chord (start to end) in the panel's frame, outline counter-clockwise.

    GarmentCode draws back panels as seen from the front, so their outlines run
    clockwise; a flattened piece's outline runs counter-clockwise (surface to the
    left), so those are mirrored across the vertical (x -> -x), which keeps the
    grain (+y) where it is.  None for an edge whose ends meet (a closed curve).
    """
    pts = np.concatenate([e.points(17)[:-1] for e in edges])
    area2 = float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
    flip = np.array([-1.0, 1.0]) if area2 < 0 else np.ones(2)
    out = []
    for e in edges:
        chord = (np.asarray(e.end, dtype=float) - np.asarray(e.start, dtype=float)) * flip
        norm = float(np.linalg.norm(chord))
        out.append(None if norm <= 1e-9 * max(e.length, 1e-300) or norm == 0 else (chord[0] / norm, chord[1] / norm))
    return out


def garment_type_of(labels) -> str:
    """The garment type a set of canonical labels describes."""
    labels = set(labels)
    top = any(lab.startswith("torso_") for lab in labels)
    pants = any(lab.startswith("pants_") and "cuff" not in lab for lab in labels)
    skirt = any(lab.startswith("skirt_") for lab in labels)
    if top and pants:
        return "jumpsuit"
    if top and skirt:
        return "dress"
    if top:
        return "top"
    if pants:
        return "pants"
    if skirt or any(lab.startswith("waistband_") for lab in labels):
        return "skirt"
    return "other"


def _self_symmetric(edges: tuple[SpecEdge, ...]) -> bool:
    """Whether the outline is mirror symmetric about the vertical line through its middle."""
    from scipy.spatial import cKDTree

    pts = np.concatenate([e.points(40) for e in edges])
    size = float(np.linalg.norm(np.ptp(pts, axis=0)))
    mid = 0.5 * (pts[:, 0].min() + pts[:, 0].max())
    mirrored = pts.copy()
    mirrored[:, 0] = 2 * mid - mirrored[:, 0]
    d, _ = cKDTree(pts).query(mirrored)
    return bool(d.max() < 0.01 * size)


def _edge_mirror_map(a: tuple[SpecEdge, ...], b: tuple[SpecEdge, ...], directions=(-1, 1)) -> dict[int, int] | None:
    """Edge i of ``a`` -> its mirror edge of ``b``, found from the cyclic order of edge lengths.

    A mirrored panel runs its outline the other way, so the map is
    ``j = (c - i) mod n`` for some shift ``c`` (or ``c + i`` when the exporter kept the order).
    Among the maps whose lengths fit, the edge directions (:func:`edge_directions`,
    both outlines counter-clockwise) decide: a rectangle's lengths also fit a mirror
    through its horizontal middle, which would put a waistband's grain across it and
    pair a cuff's top with its mirror image's bottom.
    """
    n = len(a)
    if len(b) != n:
        return None
    la = np.array([e.length for e in a])
    lb = np.array([e.length for e in b])
    da = np.array([d if d is not None else (0.0, 0.0) for d in edge_directions(a)])
    db = np.array([d if d is not None else (0.0, 0.0) for d in edge_directions(b)])
    best = None
    for direction in directions:
        # Mirrored through the vertical and run the other way round, edge (dx, dy) comes
        # back as (dx, -dy); with the order kept, the mirror image's outline runs clockwise
        # and edge_directions turns it back, so the edge comes back as it was.
        expect = da * ([1.0, -1.0] if direction < 0 else [1.0, 1.0])
        for c in range(n):
            j = (c + direction * np.arange(n)) % n
            length_error = float(np.abs(la - lb[j]).sum())
            if length_error > 0.02 * la.sum() + 1e-6:
                continue
            key = (round(float(np.abs(expect - db[j]).sum()), 6), length_error)
            if best is None or key < best[0]:
                best = (key, j)
    if best is None:
        return None
    return {i: int(best[1][i]) for i in range(n)}


def template_from_spec(
    spec: Spec | str,
    name: str | None = None,
    garment_type: str | None = None,
    keep=None,
    description: str = "",
    optional=(),
) -> Template:
    """A template from a GarmentCode specification (a :class:`Spec` or a path).

    Parameters
    ----------
    keep : iterable of str, optional
        Panel names (GarmentCode or canonical) to keep; stitches to dropped panels
        become open edges.  Default: every panel.
    optional : iterable of str
        Canonical labels of panels that designs of this type may lack.
    """
    if not isinstance(spec, Spec):
        spec = read_spec(spec)
    source = None
    if spec.source:
        from pathlib import Path

        source = Path(spec.source).name.replace("_specification.json", "")
    # Unknown names warn and become other, other#2, ... so every panel stays distinct.
    ids = dict(zip(spec.panel_order, canonical_names(spec.panel_order, warn=True), strict=True))
    if keep is not None:
        keep = {canonical_label(k, warn=False) for k in keep}
        ids = {k: v for k, v in ids.items() if v in keep}
        if not ids:
            raise TemplateError("none of the panels to keep are in the specification")
    optional = {canonical_label(k, warn=False) for k in optional}

    stitched: dict[tuple[str, int], tuple[str, int]] = {}
    seams, darts = [], []
    for st in spec.stitches:
        if st.a[0] not in ids or st.b[0] not in ids:
            continue
        for side in (st.a, st.b):
            if side in stitched:
                raise TemplateError(f"specification edge {side[1]} of {side[0]!r} is in two stitches")
        stitched[st.a] = st.b
        stitched[st.b] = st.a
        if st.is_dart:
            darts.append(TemplateDart(ids[st.a[0]], (f"e{st.a[1]}", f"e{st.b[1]}")))
        else:
            la = spec.panels[st.a[0]][st.a[1]].length
            lb = spec.panels[st.b[0]][st.b[1]].length
            seams.append(
                TemplateSeam(
                    a=(ids[st.a[0]], f"e{st.a[1]}"),
                    b=(ids[st.b[0]], f"e{st.b[1]}"),
                    reversed=not st.right_wrong,
                    ease=la / lb if lb > 0 else 1.0,
                )
            )
    panels = []
    for pname, pid in ids.items():
        edges = spec.panels[pname]
        segs = tuple(
            TemplateSegment(
                name=f"e{e.index}",
                kind=e.kind,
                n_control=curve_control_points(e),
                open=(pname, e.index) not in stitched,
                length=e.length,
                role=e.label,
                direction=None if d is None else (round(float(d[0]), 4), round(float(d[1]), 4)),
            )
            for e, d in zip(edges, edge_directions(edges), strict=True)
        )
        panels.append(
            TemplatePanel(
                id=pid,
                label=pid,
                segments=segs,
                name=pid.replace("_", " "),
                symmetry_axis=_self_symmetric(edges),
                optional=pid in optional,
            )
        )
    sym = []
    by_label = {pid: pname for pname, pid in ids.items()}
    for pname, pid in ids.items():
        other = mirror_label(pid)
        if other is not None and other in by_label and other > pid:
            sym.append(TemplateSymmetry((pid, None), (other, None)))
            emap = _edge_mirror_map(spec.panels[pname], spec.panels[by_label[other]])
            for i, j in (emap or {}).items():
                sym.append(TemplateSymmetry((pid, f"e{i}"), (other, f"e{j}")))
        if panels[[p.id for p in panels].index(pid)].symmetry_axis:
            # Within a panel symmetric about its grain line, edge i mirrors edge c - i.
            emap = _edge_mirror_map(spec.panels[pname], spec.panels[pname], directions=(-1,))
            for i, j in (emap or {}).items():
                if i < j:
                    sym.append(TemplateSymmetry((pid, f"e{i}"), (pid, f"e{j}")))
    labels = list(ids.values())
    return Template(
        name=name or source or "template",
        garment_type=garment_type or garment_type_of(labels),
        panels=tuple(panels),
        seams=tuple(seams),
        darts=tuple(darts),
        symmetric=tuple(sym),
        description=description or f"built from GarmentCode specification {source or ''}".strip(),
        source=source,
    )

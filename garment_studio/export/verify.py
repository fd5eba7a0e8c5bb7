"""Check an export end to end: build every format in memory, read it back, compare with the pieces.

:func:`verify_pieces` returns plain numbers (for a report or a benchmark
table); ``python -m garment_studio.export.verify`` runs it over the
GarmentCode corpus (true patterns, and the project's flattening with
``--flatten``) and writes a markdown table.
"""

from __future__ import annotations

import argparse
import io
import re
import sys
import time

import numpy as np

from garment_studio.export.api import ExportOptions, prepare_pieces


def _area(points) -> float:
    x, y = np.asarray(points, float).T
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def verify_pieces(pieces, options: ExportOptions | None = None, profiles=("aama", "astm", "gerber")) -> dict:
    """Export ``pieces`` to every format in memory and measure what came back.

    Returns
    -------
    dict
        ``area_err`` (largest relative difference between a DXF sew line and the
        piece's source area, or its own outline when it has none),
        ``allowance_err`` (largest miss, in mm, of the cut line against the
        requested allowance along straight runs), ``notch_mismatch`` (seams whose
        two sides carry different notch counts), ``audit_errors`` and
        ``dxf_seconds`` per profile, ``spec_area_err``, ``spec_outline_mm`` (largest
        outline distance, mm) and ``spec_problems`` for the GarmentCode JSON,
        ``square_mm`` (the tiled PDF's test square as drawn), and ``seconds`` per format.
    """
    import ezdxf
    from shapely.geometry import Point, Polygon

    from garment_studio.export.curves import point_at_fraction
    from garment_studio.export.drawing import draw_pieces
    from garment_studio.export.dxf import dxf_text, pattern_dxf
    from garment_studio.export.garmentcode import check_spec, pieces_from_spec, spec_from_pieces
    from garment_studio.export.pdf import pdf_tiled
    from garment_studio.export.piece import allowance_of, piece_area, sew_line

    options = options or ExportOptions()
    out: dict = {"pieces": len(pieces), "seconds": {}}
    t = time.perf_counter()
    prepared = prepare_pieces(pieces, options)
    drawings = draw_pieces(prepared, options.seam_allowance, options.hem_allowance)
    out["seconds"]["pieces"] = time.perf_counter() - t

    # Allowance along straight runs, away from the corners.
    worst = 0.0
    reach = max(options.seam_allowance, options.hem_allowance) + 1.0
    for p, d in zip(prepared, drawings, strict=True):
        ring = Polygon(d.cut).exterior
        slit_points = [x[0] for x in d.slashes]  # legs of a bridged slit have no allowance line of their own
        for s in p.segments:
            if s.kind != "straight" or s.dart or s.length < 2 * reach + 1:
                continue
            if any(min(np.linalg.norm(s.points[[0, -1]] - q, axis=1)) < 1e-6 for q in slit_points):
                continue
            a = allowance_of(s, options.seam_allowance, options.hem_allowance)
            for f in (0.5 - 0.5 * (1 - 2 * reach / s.length), 0.5, 0.5 + 0.5 * (1 - 2 * reach / s.length)):
                worst = max(worst, abs(ring.distance(Point(point_at_fraction(s.points, f)[0])) - a))
    out["allowance_err"] = worst

    by = {p.name: p for p in prepared}
    mismatch = 0
    for p in prepared:
        for s in p.segments:
            if s.sewn and s.partner[0] != p.name and s.partner[0] in by:
                mine = sum(n.segment == s.name for n in p.notches)
                theirs = sum(n.segment == s.partner[1] for n in by[s.partner[0]].notches)
                mismatch += mine != theirs
    out["notch_mismatch"] = mismatch // 2 if mismatch else 0

    out["audit_errors"], out["dxf_seconds"], area_err = {}, {}, 0.0
    reference = {p.name: (p.source_area or piece_area(p)) for p in prepared}
    for profile in profiles:
        t = time.perf_counter()
        text = dxf_text(pattern_dxf(drawings, profile, options.units, options.style), profile)
        out["dxf_seconds"][profile] = time.perf_counter() - t
        doc = ezdxf.read(io.StringIO(text))
        auditor = doc.audit()
        out["audit_errors"][profile] = len(auditor.errors)
        for blk in doc.blocks:
            if blk.name not in reference:
                continue
            # the outer sew line less the holes' sew lines
            areas = sorted(
                (_area([[v.x, v.y] for v in e.points()]) for e in blk.query("POLYLINE[layer=='14']")), reverse=True
            )
            area = areas[0] - sum(areas[1:])
            area_err = max(area_err, abs(area / reference[blk.name] - 1))
    out["area_err"] = area_err

    t = time.perf_counter()
    spec = spec_from_pieces(prepared)
    out["seconds"]["json"] = time.perf_counter() - t
    out["spec_problems"] = len(check_spec(spec))
    back = {p.name: p for p in pieces_from_spec(spec)}
    out["spec_area_err"] = max(abs(_area(sew_line(back[p.name])) / _area(sew_line(p)) - 1) for p in prepared)
    # The outline too: areas hid straight edges written across bent free lines.
    out["spec_outline_mm"] = max(
        Polygon(sew_line(back[p.name])).hausdorff_distance(Polygon(sew_line(p))) for p in prepared
    )
    out["stitches"] = len(spec["pattern"]["stitches"])

    t = time.perf_counter()
    pdf = pdf_tiled(drawings, "a4")
    out["seconds"]["pdf_tiled"] = time.perf_counter() - t
    stream = pdf.split(b"Print at 100 %", 1)[0]
    m = list(re.finditer(rb"([-\d.]+) ([-\d.]+) ([-\d.]+) ([-\d.]+) re", pdf))
    scale = np.prod([float(c.group(1)) for c in re.finditer(rb"([-\d.]+) 0 0 ([-\d.]+) 0 0 cm", stream)] or [1.0])
    out["square_mm"] = float(m[0].group(3)) * scale * 25.4 / 72.0 if m else float("nan")
    return out


def _true_pieces(item):
    """Pieces of a corpus garment's true pattern, each with the area of its true triangulation."""
    import collections

    from garment_studio.export.garmentcode import load_spec, pieces_from_spec

    folder = item.folder
    corners = np.load(folder / f"{item.name}_pattern_corners_cm.npy") * 10.0
    labels = (folder / f"{item.name}_face_panels.txt").read_text(encoding="utf-8").split()
    d1, d2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    tri = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    area: dict[str, float] = collections.defaultdict(float)
    for a, label in zip(tri, labels, strict=True):
        area[label] += float(a)
    pieces = pieces_from_spec(load_spec(folder / f"{item.name}_specification.json"))
    return [p.replace(source_area=area.get(p.name)) for p in pieces]


def _flattened_pieces(item):
    """Pieces of the project's own flattening of a corpus garment (None when it fails)."""
    from garment_studio.export.adapter import pieces_from_pattern
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import prepare, run
    from garment_studio.mesh.io import read_mesh

    folder = item.folder
    g = read_mesh(folder / f"{item.name}_sim.obj", labels=folder / f"{item.name}_face_panels.txt")
    system = prepare(g)
    pattern = to_pattern(system, run(system))
    return pieces_from_pattern(pattern, system.garment.vertices_mm)  # the garment as flattened, seams trued


def main(argv=None) -> int:
    from garment_studio.mesh.corpus import iter_corpus

    parser = argparse.ArgumentParser(prog="python -m garment_studio.export.verify", description=__doc__)
    parser.add_argument("--limit", type=int, default=20, help="garments per category (default 20)")
    parser.add_argument("--flatten", action="store_true", help="also export the project's flattening of each garment")
    parser.add_argument("-o", "--output", default="export_verify.md", help="markdown table to write")
    args = parser.parse_args(argv)
    rows = []
    seen: dict[str, int] = {}
    for item in iter_corpus():
        if seen.get(item.category, 0) >= args.limit:
            continue
        seen[item.category] = seen.get(item.category, 0) + 1
        sources = [("truth", lambda item=item: _true_pieces(item))]
        if args.flatten:
            sources.append(("flattened", lambda item=item: _flattened_pieces(item)))
        for kind, make in sources:
            t = time.perf_counter()
            try:
                r = verify_pieces(make())
                r["error"] = ""
            except Exception as exc:  # a benchmark reports failures instead of stopping
                r = {"error": f"{type(exc).__name__}: {exc}"[:120]}
            r.update(name=item.name, kind=kind, total=time.perf_counter() - t)
            rows.append(r)
            print(item.name, kind, r.get("area_err"), r.get("spec_area_err"), r["error"], file=sys.stderr)
    lines = [
        "| garment | source | pieces | DXF area err | allowance err mm | notch mismatches | audit errors | JSON area err | JSON outline mm | stitches | square mm | s | error |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if r["error"]:
            lines.append(f"| {r['name']} | {r['kind']} | | | | | | | | | | {r['total']:.1f} | {r['error']} |")
            continue
        lines.append(
            f"| {r['name']} | {r['kind']} | {r['pieces']} | {r['area_err']:.2e} | {r['allowance_err']:.3f} | "
            f"{r['notch_mismatch']} | {sum(r['audit_errors'].values())} | {r['spec_area_err']:.2e} | "
            f"{r['spec_outline_mm']:.2f} | {r['stitches']} | "
            f"{r['square_mm']:.3f} | {r['total']:.1f} | |"
        )
    ok = [r for r in rows if not r["error"]]
    for kind in ("truth", "flattened"):
        sel = [r for r in ok if r["kind"] == kind]
        if sel:
            lines.append("")
            lines.append(
                f"**{kind}**: {len(sel)} garments exported ({sum(r['kind'] == kind and bool(r['error']) for r in rows)} failed); "
                f"worst DXF area error {max(r['area_err'] for r in sel):.2e}, worst allowance error "
                f"{max(r['allowance_err'] for r in sel):.3f} mm, notch mismatches {sum(r['notch_mismatch'] for r in sel)}, "
                f"audit errors {sum(sum(r['audit_errors'].values()) for r in sel)}, worst JSON area error "
                f"{max(r['spec_area_err'] for r in sel):.2e}, worst JSON outline distance "
                f"{max(r['spec_outline_mm'] for r in sel):.2f} mm, median time {np.median([r['total'] for r in sel]):.1f} s"
            )
    from garment_studio.util import atomic_write

    with atomic_write(args.output, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``garment-studio run``: the whole pipeline, headless (the app's twin).

Load, segment (unless labels are given), flatten, export every format, report
metrics.  Each stage is the same code as its own subcommand, run in turn, so
the files in DIR are exactly what the separate commands would write.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

HELP = "whole pipeline on a mesh (default: the demo garment): segment, flatten, export DXF/SVG/PDF/JSON, metrics"

EXPORTS = (
    (".dxf", ["--profile", "aama"]),
    ("_astm.dxf", ["--profile", "astm"]),
    (".svg", []),
    (".pdf", []),
    ("_tiled_a4.pdf", ["--tile", "a4"]),
    ("_garmentcode.json", []),
    (".png", []),
)


def add_arguments(parser) -> None:
    parser.add_argument("mesh", nargs="?", help="garment mesh (default: the demo garment)")
    parser.add_argument("-o", "--output", metavar="DIR", required=True, help="folder for every output file")
    parser.add_argument("--labels", metavar="L", help="use these per-face labels instead of segmenting")
    parser.add_argument("--template", metavar="T", help="template name or file (default: detected)")
    parser.add_argument("--no-refine", action="store_true", help="skip the graph-cut refinement of the segmentation")
    parser.add_argument("--seam-allowance", type=float, default=10.0, metavar="MM", help="seam allowance (default 10)")
    parser.add_argument("--up", default="y", help="up axis (default y)")
    parser.add_argument("--front", default="z", help="front direction (default z)")


def _stage(name: str, argv: list[str]) -> None:
    from garment_studio.cli import UserError, main

    start = time.perf_counter()
    print(f"== {name}: garment-studio {' '.join(argv)}", file=sys.stderr)
    if main(argv) != 0:
        raise UserError(f"the {name} stage failed (see the message above); files written so far are kept")
    print(f"== {name} done in {time.perf_counter() - start:.1f} s", file=sys.stderr)


def run(args) -> int:
    from garment_studio.cli import UserError
    from garment_studio.flatten.solver import check_size
    from garment_studio.mesh.io import read_mesh
    from garment_studio.resources import demo_garment

    mesh = Path(args.mesh) if args.mesh else demo_garment()
    out = Path(args.output)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a file of that name, or no permission: one line, not a traceback
        raise UserError(f"{out}: cannot make the output folder ({exc.strerror or exc})") from None
    stem = out / mesh.name.removesuffix("_sim.obj").removesuffix(mesh.suffix)
    axes = ["--up", args.up, "--front", args.front]
    template = ["--template", args.template] if args.template else []

    check_size(read_mesh(mesh))  # a garment too big to flatten is refused before it is segmented
    labels = args.labels
    if labels is None:
        labels = str(stem) + "_labels.txt"
        _stage(
            "segment",
            ["segment", str(mesh), "-o", labels, *axes, *template, *(["--no-refine"] if args.no_refine else [])],
        )
    _stage("flatten", ["flatten", str(mesh), "--labels", str(labels), "-o", str(stem), *axes, *template])
    pattern = str(stem) + ".pattern.json"
    for suffix, extra in EXPORTS:
        _stage(
            f"export {suffix}",
            [
                "export",
                pattern,
                "-o",
                str(stem) + suffix,
                "--seam-allowance",
                str(args.seam_allowance),
                "--skip-bad-pieces",
                *extra,
            ],
        )
    print(f"all outputs in {out}/ (metrics report: {stem}.json)")
    return 0

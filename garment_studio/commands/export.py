"""``garment-studio export``: a pattern file to DXF (AAMA/ASTM/Gerber), SVG, PDF (full size or tiled), PNG or GarmentCode JSON."""

from __future__ import annotations

import dataclasses
import sys

HELP = (
    "export a pattern (PATTERN.pattern.json or a GarmentCode specification) to DXF, SVG, PDF, PNG or GarmentCode JSON"
)


def add_arguments(parser) -> None:
    parser.add_argument(
        "pattern", help="pattern file written by `garment-studio flatten` (or a GarmentCode *_specification.json)"
    )
    parser.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="OUT",
        help="output file: .dxf, .svg, .pdf, .png or .json (GarmentCode)",
    )
    parser.add_argument(
        "--profile", choices=("aama", "astm", "gerber"), default="aama", help="DXF flavour (default aama)"
    )
    parser.add_argument(
        "--seam-allowance", type=float, default=10.0, metavar="MM", help="seam allowance on sewn edges (default 10 mm)"
    )
    parser.add_argument(
        "--hem-allowance",
        type=float,
        default=30.0,
        metavar="MM",
        help="allowance on open edges: hems, necklines (default 30 mm)",
    )
    parser.add_argument(
        "--allowance",
        action="append",
        default=[],
        metavar="PIECE:SEGMENT=MM",
        help="seam allowance of one segment (repeatable; '*' matches every piece or segment)",
    )
    parser.add_argument("--size", default="", help="size name for the piece labels")
    parser.add_argument("--material", default="", help="material for the piece labels (default: self)")
    parser.add_argument("--tile", choices=("a4", "letter"), help="PDF tiled on home-printer pages (default: full size)")
    parser.add_argument(
        "--roll-width",
        type=float,
        metavar="MM",
        help="full-size PDF as one sheet this wide instead of a page per piece",
    )
    parser.add_argument(
        "--units",
        choices=("mm", "cm", "inch"),
        default="mm",
        help="units of the DXF coordinates and labels (default mm)",
    )
    parser.add_argument(
        "--notch", choices=("slit", "V", "T", "castle", "check", "U"), default="slit", help="notch shape (default slit)"
    )
    parser.add_argument("--notch-depth", type=float, default=6.0, metavar="MM", help="notch depth (default 6 mm)")
    parser.add_argument(
        "--notch-spacing",
        type=float,
        default=150.0,
        metavar="MM",
        help="inner notches on seams about this far apart (default 150 mm)",
    )
    parser.add_argument("--pairs", action="store_true", help="export mirrored left/right pieces once as 'cut 1 pair'")
    parser.add_argument(
        "--skip-bad-pieces",
        action="store_true",
        help="leave out (and report) pieces whose outline or allowance cannot be cut, instead of refusing the pattern",
    )
    parser.add_argument(
        "--fold",
        action="append",
        default=[],
        metavar="PIECE:SEGMENT",
        help="join two halves on the fold along PIECE's SEGMENT (repeatable); 'auto' joins every mirrored pair sewn along a straight centre line",
    )


def run(args) -> int:
    import re

    from garment_studio.cli import UserError
    from garment_studio.export.adapter import load_pieces
    from garment_studio.export.api import ExportOptions, drop_uncuttable, export_pattern
    from garment_studio.export.piece import ExportError

    folds = []
    for item in args.fold:
        if item == "auto":
            folds.append(("auto", ""))
            continue
        if ":" not in item:
            raise UserError(f"--fold must be PIECE:SEGMENT, got {item!r}")
        folds.append(tuple(item.split(":", 1)))
    allowances = []
    for item in args.allowance:
        m = re.fullmatch(r"([^:=]+):([^:=]+)=([0-9.]+)", item)
        try:
            mm = float(m.group(3)) if m else None
        except ValueError:  # "1.2.3" passes the pattern but is no number
            mm = None
        if mm is None:
            raise UserError(f"--allowance must be PIECE:SEGMENT=MM, got {item!r}")
        allowances.append((m.group(1), m.group(2), mm))
    try:
        pieces, meta = load_pieces(args.pattern)
        options = ExportOptions(
            profile=args.profile,
            seam_allowance=args.seam_allowance,
            hem_allowance=args.hem_allowance,
            units=args.units,
            tile=args.tile,
            roll_width=args.roll_width,
            notch=args.notch,
            notch_depth=args.notch_depth,
            notch_spacing=args.notch_spacing,
            pairs=args.pairs,
            folds=tuple(folds),
            style=meta.get("style", "pattern"),
            allowances=tuple(allowances),
            size=args.size,
            material=args.material,
        )
        left_out = []
        if args.skip_bad_pieces:
            # A GarmentCode specification carries no cut lines: there only an outline
            # that crosses itself (it cannot be simulated either) leaves a panel out.
            to_json = str(args.output).lower().endswith(".json")
            check = (
                dataclasses.replace(options, seam_allowance=0.0, hem_allowance=0.0, allowances=())
                if to_json
                else options
            )
            pieces, left_out = drop_uncuttable(pieces, check)
            for problem in left_out:
                print(f"garment-studio: problem: {problem}", file=sys.stderr)
        out = export_pattern(pieces, args.output, options)
    except ExportError as exc:
        raise UserError(str(exc)) from None
    print(f"wrote {out} ({len(pieces)} pieces{f', {len(left_out)} left out' if left_out else ''})")
    return 0

"""``garment-studio flatten``: flatten every panel of a labelled garment into a 2D pattern."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from garment_studio.commands.common import add_mesh_arguments, load_garment

HELP = "flatten a labelled garment into pattern pieces (OUT.pattern.json, OUT.obj with UVs in mm, OUT.json metrics)"


def add_arguments(parser) -> None:
    add_mesh_arguments(parser, mesh_optional=True)
    parser.add_argument(
        "--template",
        metavar="T",
        help="template file or built-in name; 'auto' (default): the best built-in; "
        "'none': boundary segments from the labels alone",
    )
    parser.add_argument(
        "--weights",
        metavar="W",
        help="energy weights, e.g. 'boundary=5,sym=5,stretch=5,rigid=1,alpha=3,beta=3' or '5,5,5,1'",
    )
    parser.add_argument("--no-boundary", action="store_true", help="no straight-line and spline boundary constraints")
    parser.add_argument("--no-symmetry", action="store_true", help="no inner, mirror or seam constraints")
    parser.add_argument("--no-curves", action="store_true", help="no spline constraints (straight lines stay)")
    parser.add_argument("--no-seams", action="store_true", help="no seam-length constraints")
    parser.add_argument(
        "--straighten-bent",
        action="store_true",
        help="hold the straight segments straight also where the drape bends them (up to 25 %% of their "
        "length), except on panels whose stretch that raises by half (right when the template is the "
        "garment's own; by default such segments are left free and reported)",
    )
    parser.add_argument(
        "--no-mirror",
        action="store_true",
        help="do not make left and right pieces congruent (the template's mirror pairs; on by default)",
    )
    parser.add_argument(
        "--no-truing",
        action="store_true",
        help="keep the panel boundaries exactly as labelled (by default a boundary that zigzags "
        "through the triangles is first moved onto a smooth curve on the surface)",
    )
    parser.add_argument(
        "--no-stretch-prior",
        action="store_true",
        help="flatten the drape as it is (by default a panel whose triangles show the drape stretched it "
        "around the body is cut that much narrower, see garment_studio.flatten.prior)",
    )
    parser.add_argument(
        "--truth",
        metavar="CORNERS.npy",
        help="true pattern (m, 3, 2) in cm to compare with "
        "(default: the corpus's *_pattern_corners_cm.npy beside the mesh, when present)",
    )
    parser.add_argument("--png", metavar="OUT.png", help="also draw the pattern to a PNG")
    parser.add_argument(
        "-o", "--output", metavar="OUT", help="output stem (default: the mesh name in the current folder)"
    )


def _output_stem(args, garment) -> Path:
    if args.output:
        out = str(args.output)
        for suffix in (".pattern.json", ".json", ".obj"):
            if out.endswith(suffix):
                out = out[: -len(suffix)]
        return Path(out)
    source = Path(garment.source or "garment")
    name = source.name
    for suffix in ("_sim.obj", ".obj", ".ply", ".stl", ".off", ".glb", ".gltf"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
            break
    return Path(name)


def _match(garment, template_arg: str | None):
    """(PSGMatch, note): the template match, or the labels-only fallback."""
    from garment_studio.flatten.segments import segments_from_labels

    if template_arg and template_arg.lower() == "none":
        return segments_from_labels(garment), "boundary segments from the labels alone (--template none)"
    try:
        from garment_studio.pattern.psg import extract_psg
        from garment_studio.pattern.template import find_template
    except ImportError:
        return segments_from_labels(garment), "no template matching available: segments from the labels alone"
    template = None if template_arg in (None, "", "auto") else find_template(template_arg)
    try:
        match = extract_psg(garment, template)
    except ValueError as exc:
        if template is not None:
            raise
        return segments_from_labels(garment), f"no built-in template fits ({exc}): segments from the labels alone"
    return match, f"template {match.template}"


def _truth_for(args, garment):
    path = args.truth
    if path is None and garment.source:
        candidate = Path(str(garment.source).replace("_sim.obj", "_pattern_corners_cm.npy"))
        if candidate != Path(garment.source) and candidate.is_file():
            path = candidate
    if path is None:
        return None
    corners = np.load(path, allow_pickle=False)
    if corners.shape != (garment.n_faces, 3, 2):
        print(f"garment-studio: note: {path} does not match the mesh's faces; no truth comparison", file=sys.stderr)
        return None
    return corners


def run(args) -> int:
    from garment_studio.cli import UserError
    from garment_studio.flatten.metrics import pattern_metrics
    from garment_studio.flatten.pattern_file import save_pattern
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import Toggles, Weights, check_size, prepare, solve
    from garment_studio.mesh.io import write_obj
    from garment_studio.util import atomic_write

    try:
        weights = Weights.parse(args.weights) if args.weights else Weights()
    except ValueError as exc:
        raise UserError(f"--weights: {exc}") from None
    toggles = Toggles(
        straight=not args.no_boundary,
        curve=not (args.no_boundary or args.no_curves),
        inner=not args.no_symmetry,
        seam=not (args.no_symmetry or args.no_seams),
        mirror=not (args.no_symmetry or args.no_mirror),
        bent=bool(args.straighten_bent) and not args.no_boundary,
    )
    garment = load_garment(args)
    if garment.labels is None:
        raise UserError("the mesh has no panel labels: give --labels L or run `garment-studio segment` first")
    check_size(garment)
    stem = _output_stem(args, garment)
    match, note = _match(garment, args.template)
    print(f"garment-studio: {note}", file=sys.stderr)
    system = prepare(garment, match, true_seams=not args.no_truing, stretch_prior=not args.no_stretch_prior)
    if not system.panels:
        raise UserError("no panel could be flattened: " + "; ".join(system.problems))
    truing = system.cache.get("truing")
    if truing and truing["vertices_moved"]:
        print(
            f"garment-studio: seams trued: {truing['vertices_moved']} boundary vertices moved onto smooth curves "
            f"(at most {truing['max_move_mm']:.1f} mm; --no-truing keeps them)",
            file=sys.stderr,
        )
    narrowed = {k: v for k, v in system.cache.get("stretch_prior", {}).items() if v >= 1.01}
    if narrowed:
        print(
            "garment-studio: stretch prior: cut narrower around the body where the drape stretched the cloth: "
            + ", ".join(f"{k} {100 * (v - 1):.0f} %" for k, v in sorted(narrowed.items(), key=lambda kv: -kv[1]))
            + " (--no-stretch-prior keeps the drape's width)",
            file=sys.stderr,
        )
    interactive = sys.stderr.isatty()
    step = None
    for step in solve(system, weights, toggles):
        msg = f"stage {step.stage} iteration {step.iteration + 1}  energy {step.energies['total']:.4g}  {step.elapsed:.2f} s"
        if interactive:
            print(f"\rflatten: {msg}   ", end="", file=sys.stderr, flush=True)
    if interactive:
        print(file=sys.stderr)
    pattern = to_pattern(system, step, weights, toggles)
    labels = match.labels if getattr(match, "labels", None) is not None else garment.labels
    truth = _truth_for(args, garment)
    garment = system.garment  # its seams trued (see flatten.truing)
    metrics = pattern_metrics(pattern, garment, truth)
    metrics["solve_seconds"] = step.elapsed
    metrics["energies"] = {k: v for k, v in step.energies.items() if isinstance(v, float)}
    metrics["problems"] = list(pattern.problems)
    metrics["template"] = match.template or None
    metrics["truing"] = system.cache.get("truing")

    stem.parent.mkdir(parents=True, exist_ok=True)
    pattern_path = stem.with_name(stem.name + ".pattern.json")
    obj_path = stem.with_name(stem.name + ".obj")
    json_path = stem.with_name(stem.name + ".json")
    save_pattern(pattern, pattern_path)
    uvs = pattern.corner_uvs(garment.n_faces)
    uvs = np.where(np.isfinite(uvs), uvs, 0.0)  # faces of unflattened panels get (0, 0)
    out_garment = garment.replace(vertices=garment.vertices_mm, units="mm").with_labels(labels)
    write_obj(out_garment, obj_path, corner_uvs=uvs)
    with atomic_write(json_path, "w", encoding="utf-8") as out:
        json.dump(metrics, out, indent=1, default=float)
    t = metrics["total"]
    print(
        f"{len(pattern.pieces)} pieces in {step.elapsed:.2f} s: D {t['D']:.4f}, shear {t['shear_mean_deg']:.2f} deg, "
        f"straightness {t['straightness_max_mm']:.2f} mm, splines {t['spline_max_mm']:.2f} mm, "
        f"symmetry {t['enforced_symmetry_max_mm']:.2f} mm held ({t['symmetry_max_mm']:.2f} mm over every pair), "
        f"plain seams {t['seam_mismatch_max_mm']:.2f} mm, flipped {t['flipped']}"
    )
    if "truth_rms_share_mean" in t:
        print(
            f"against the true pattern: mean rms deviation {100 * t['truth_rms_share_mean']:.2f} % of the piece diagonal"
        )
    print(f"wrote {pattern_path}, {obj_path}, {json_path}")
    if args.png:
        from garment_studio.flatten.render import render_pattern

        render_pattern(pattern.pieces, args.png, title=str(garment.source or ""))
        print(f"wrote {args.png}")
    for problem in pattern.problems:
        print(f"garment-studio: problem: {problem}", file=sys.stderr)
    return 0

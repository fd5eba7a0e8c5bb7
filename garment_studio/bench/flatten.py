"""``garment-studio bench flatten``: speed and quality of flattening on corpus garments.

For the corpus garments nearest to the requested face counts (about 11k and
28k by default, chosen by face count, not by name) it times ``prepare``, the
full two-stage solve and a warm re-solve after one weight change, and compares
our solver with constraints off and on against libigl's LSCM and LSCM + ARAP
on the same panels: stretch D, shear, straightness, splines, symmetry, seams,
flips and the deviation from the true pattern.  Then, over every corpus
garment, it checks the issue's criterion: per panel, the constrained result's
rms deviation from the true pattern is at most 1.1 times libigl ARAP's, and
lists the panels that miss (panels with darts separately).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

HELP = "flattening speed and quality on corpus garments vs libigl LSCM/ARAP (markdown table)"


def add_arguments(parser) -> None:
    parser.add_argument("--root", help="corpus root (default ../shared/data/garmentcode)")
    parser.add_argument(
        "--sizes", default="11000,28000", help="face counts of the timed garments (default 11000,28000)"
    )
    parser.add_argument("--no-corpus", action="store_true", help="skip the whole-corpus ground-truth comparison")
    parser.add_argument(
        "--straighten-bent", action="store_true", help="hold the straight segments the drape bends too (Toggles.bent)"
    )
    parser.add_argument("--limit", type=int, default=0, help="at most this many garments in the corpus comparison")
    parser.add_argument(
        "--template",
        default="auto",
        help="'auto' (built-in templates, chosen automatically), 'spec' (each corpus garment's own GarmentCode "
        "specification as its template: the best a template can do) or 'none' (labels only)",
    )
    parser.add_argument("--repeat", type=int, default=3, help="timing repetitions (best is reported)")
    parser.add_argument("-o", "--output", default="benchmark_flatten.md", help="markdown file to write")
    parser.add_argument(
        "--truing",
        action="store_true",
        help="only measure seam truing: piece perimeters against the true patterns on the test split's "
        "garments and their remeshed copies, trued and not (a few minutes)",
    )
    parser.add_argument(
        "--corners",
        action="store_true",
        help="only measure corner placement against the true patterns and which segments stay held (about a minute)",
    )


def _face_count(cg) -> int:
    with open(cg.labels_path, encoding="utf-8") as fh:
        return sum(1 for _ in fh)


def _match(garment, template: str, corpus_garment=None):
    from garment_studio.flatten.segments import segments_from_labels

    if template == "none":
        return segments_from_labels(garment)
    if template == "spec" and corpus_garment is not None:
        from garment_studio.pattern.from_spec import template_from_spec
        from garment_studio.pattern.psg import extract_psg
        from garment_studio.pattern.spec import parse_spec

        spec = parse_spec(corpus_garment.specification(), source=str(corpus_garment.spec_path))
        return extract_psg(garment, template=template_from_spec(spec))
    try:
        from garment_studio.pattern.psg import extract_psg

        return extract_psg(garment)
    except (ImportError, ValueError):
        return segments_from_labels(garment)


def igl_baselines(system, arap_iterations: int = 10) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(n_vertices, 2) libigl LSCM and LSCM + ARAP layouts of every panel, and their wall times."""
    import igl

    from garment_studio.flatten.solver import _lscm_init

    lscm = np.zeros((system.n_vertices, 2))
    arap = np.zeros((system.n_vertices, 2))
    t_lscm = t_arap = 0.0
    for p in system.panels:
        t0 = time.perf_counter()
        uv = _lscm_init(p.V3, p.faces, p.outer)
        t1 = time.perf_counter()
        lscm[p.offset : p.offset + p.n] = uv
        # libigl's ARAP needs one pinned vertex on curved meshes (it fails otherwise).
        b = np.array([int(p.outer[0])], dtype=np.int32)
        data = igl.ARAPData()
        data.max_iter = arap_iterations
        try:
            igl.arap_precomputation(np.ascontiguousarray(p.V3), np.ascontiguousarray(p.faces), 2, b, data)
            out = igl.arap_solve(np.ascontiguousarray(uv[b]), data, np.ascontiguousarray(uv))
        except Exception:  # noqa: BLE001 - report the LSCM layout when libigl fails
            out = uv
        t2 = time.perf_counter()
        arap[p.offset : p.offset + p.n] = out if np.all(np.isfinite(out)) else uv
        t_lscm += t1 - t0
        t_arap += t2 - t0
    return lscm, arap, t_lscm, t_arap


def _as_step(system, uv):
    from garment_studio.flatten.solver import SolveStep

    return SolveStep(2, 0, uv, np.zeros((system.n_unknowns - system.n_vertices, 2)), {}, 0.0, final=True)


def _metrics(system, step, truth, toggles):
    from garment_studio.flatten.metrics import pattern_metrics
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import Weights

    pattern = to_pattern(system, step, Weights(), toggles)
    return pattern_metrics(pattern, system.garment, truth)


def _best(fn, repeat, cpu: list | None = None):
    """Best wall time of ``repeat`` calls (and, into ``cpu``, the best process CPU time: the
    machine is shared, so CPU time shows what the code costs when others load it)."""
    best, best_cpu, out = np.inf, np.inf, None
    for _ in range(max(1, repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    if cpu is not None:
        cpu.append(best_cpu)
    return best, out


def _truth_D(garment, truth_cm: np.ndarray) -> float:
    """The stretch D of the true pattern (per face corner, cm) against the drape."""
    from garment_studio.flatten.metrics import stretch_D

    m = garment.n_faces
    corners = garment.vertices[garment.faces].reshape(-1, 3) * garment.mm_per_unit
    return stretch_D(corners, np.arange(3 * m).reshape(m, 3), 10.0 * np.asarray(truth_cm).reshape(-1, 2))


def bench_garment(cg, template: str, repeat: int, straighten_bent: bool = False) -> dict:
    """Timings and metrics of one corpus garment."""
    from garment_studio.flatten.solver import PROBLEMS, Toggles, Weights, _dart_pairs, _rest_stretch_D, prepare, run

    garment = cg.load()
    truth = cg.pattern_corners_cm()
    t0 = time.perf_counter()
    match = _match(garment, template, cg)
    t_match = time.perf_counter() - t0
    t_prep, system = _best(lambda: prepare(garment, match), 1)
    on, off = Toggles(bent=straighten_bent), Toggles.none()
    cpu: list[float] = []
    t_on, step_on = _best(lambda: run(system, Weights(), on), repeat, cpu)
    t_off, step_off = _best(lambda: run(system, Weights(), off), repeat)
    # Warm re-solve: one weight changes, the previous result is the start (refactorisation included).
    run(system, Weights(), on)
    t_warm, _ = _best(lambda: run(system, Weights(boundary=6.0), on, start=step_on), repeat, cpu)
    lscm, arap, t_lscm, t_arap = igl_baselines(system)
    # The same solve flattening the drape as it is (no stretch prior, flatten.prior).
    plain_system = prepare(garment, match, stretch_prior=False)
    t_plain, step_plain = _best(lambda: run(plain_system, Weights(), on), 1)
    rows = {
        "ours, constraints on": (t_on, _metrics(system, step_on, truth, on)),
        "ours, no stretch prior": (t_plain, _metrics(plain_system, step_plain, truth, on)),
        "ours, constraints off": (t_off, _metrics(system, step_off, truth, off)),
        "libigl LSCM": (t_lscm, _metrics(system, _as_step(system, lscm), truth, off)),
        "libigl LSCM + ARAP (10 it.)": (t_arap, _metrics(system, _as_step(system, arap), truth, off)),
    }
    fits = system.cache.get("fits", {})
    kinds = {(p.name, sg.name): sg.kind for p in system.panels for sg in p.segments}
    held = {"straight": [0, 0], "curve": [0, 0]}
    for key, fit in fits.items():
        entry = held[kinds.get(key, "curve")]
        entry[0] += "skip" not in fit
        entry[1] += 1
    # Which seams the constrained solve held (the warm re-solve above keeps its decision).
    seams = [len(system.cache.get("held_seams") or []), len(system.seam_pairs)]
    # The darts opened (flatten.darts), and what the same solve with them welded gives.
    legs = {p.name: [a.name for a, _ in _dart_pairs(p)] for p in system.panels if _dart_pairs(p)}
    darts = {
        "open": sum(len(v) for v in legs.values()),
        "free": sum(n.startswith("dart") for v in legs.values() for n in v),
        "closes_up": sum("closes up when flattened" in m for m in system.problems),
        "mirror": sum("so the two pieces stay mirror images" in m for m in system.problems),
        "pieces": {},
    }
    if legs:
        welded_system = prepare(garment, match, open_darts=False)
        welded = _metrics(welded_system, run(welded_system, Weights(), on), truth, on)["pieces"]
        ours = rows["ours, constraints on"][1]["pieces"]
        darts["pieces"] = {
            k: (ours[k]["truth"]["rms_mm"], welded[k]["truth"]["rms_mm"], ours[k]["D"], welded[k]["D"])
            for k in legs
            if k in welded and "truth" in ours[k] and "truth" in welded[k]
        }
    # D against the rest triangles the solve aims at (the drape narrowed by the prior),
    # and the true pattern's own D against the drape.
    Z = np.vstack([step_on.uv, np.zeros((system.n_unknowns - system.n_vertices, 2))])
    areas = np.array([p.area for p in system.panels])
    D_rest = float(np.average(_rest_stretch_D(system, Z), weights=areas)) if len(areas) else float("nan")
    return {
        "name": cg.name,
        "faces": garment.n_faces,
        "D_rest": D_rest,
        "D_truth": _truth_D(garment, truth),
        "held": held,
        "seams_held": seams,
        "panels": len(system.panels),
        "template": match.template or "labels only",
        "t_match": t_match,
        "t_prepare": t_prep,
        "t_warm": t_warm,
        "cpu_full": cpu[0],
        "cpu_warm": cpu[1],
        "rows": rows,
        "darts": {d.panel for d in getattr(match, "darts", ())},
        "opened_darts": darts,
        "problems": list(system.problems) + [m for k in PROBLEMS for m in system.cache.get(k, [])],
    }


def _table(results: list[dict]) -> list[str]:
    lines = [
        "| garment | faces | method | time s | D | shear deg | >5 % | straight mm held / all | spline mm held / all "
        "| symmetry mm enforced / all | plain seams mm held / all | flips | truth rms % |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        for method, (t, m) in r["rows"].items():
            tt = m["total"]
            lines.append(
                f"| {r['name']} | {r['faces']} | {method} | {t:.3f} | {tt['D']:.4f} | {tt['shear_mean_deg']:.2f} | "
                f"{100 * tt['outside_5pct']:.1f} | {tt['straightness_max_mm']:.2f} / {tt['straightness_all_max_mm']:.2f} | "
                f"{tt['spline_max_mm']:.2f} / {tt['spline_all_max_mm']:.2f} | "
                f"{tt['enforced_symmetry_max_mm']:.2f} / {tt['symmetry_max_mm']:.2f} | "
                f"{tt['seam_mismatch_max_mm']:.2f} / {tt['seam_mismatch_all_max_mm']:.2f} | {tt['flipped']} | "
                f"{100 * tt.get('truth_rms_share_mean', float('nan')):.2f} |"
            )
    return lines


def _true_corners_mm(spec_vertices_cm: np.ndarray, truth_mm: np.ndarray) -> np.ndarray:
    """(k, 2) the specification's panel vertices placed in the true pattern's frame.

    The corpus's true patterns are each panel's specification outline, mirrored
    and shifted: try the four mirrorings, start from the bounding-box centres and
    refine the shift towards the nearest true positions; keep the best fit.
    """
    best = None
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            c = spec_vertices_cm * 10.0 * np.array([sx, sy])
            c = c - 0.5 * (c.min(0) + c.max(0)) + 0.5 * (truth_mm.min(0) + truth_mm.max(0))
            for _ in range(15):
                d = np.linalg.norm(c[:, None] - truth_mm[None], axis=2)
                c = c + np.mean(truth_mm[np.argmin(d, axis=1)] - c, axis=0)
            err = float(np.median(np.min(np.linalg.norm(c[:, None] - truth_mm[None], axis=2), axis=1)))
            if best is None or err < best[0]:
                best = (err, c)
    return best[1]


def corner_accuracy(cg) -> dict:
    """Distance (mm) from every detected corner to the nearest true pattern corner, and
    which segments the solver holds, for one corpus garment with its true labels."""
    from garment_studio.flatten.solver import prepare, run
    from garment_studio.pattern.psg import extract_psg

    garment = cg.load()
    truth = cg.pattern_corners_cm() * 10.0
    spec = cg.specification()
    spec_panels = spec.get("pattern", spec).get("panels", {})
    match = extract_psg(garment)
    labels = match.labels if match.labels is not None else garment.labels
    err = {}
    for pname, pb in match.panels.items():
        sname = garment.label_names[pb.label]
        if sname not in spec_panels:
            continue
        fids = np.flatnonzero(labels == pb.label)
        F = garment.faces[fids]
        corners = _true_corners_mm(np.asarray(spec_panels[sname]["vertices"], dtype=float), truth[fids].reshape(-1, 2))
        for s in pb.segments:
            r, c = np.nonzero(F == int(s.vertices[0]))
            if len(r):
                err[(pname, s.name)] = float(np.min(np.linalg.norm(corners - truth[fids[r[0]], c[0]], axis=1)))
    system = prepare(garment, match)
    run(system)
    seg = {"held": [], "free": []}
    for (pname, sname), fit in system.cache["fits"].items():
        names = [s.name for s in match.panels[pname].segments]
        if sname not in names:
            continue  # a dart's leg (flatten.darts), no segment of the match
        nxt = names[(names.index(sname) + 1) % len(names)]
        if (pname, sname) in err and (pname, nxt) in err:
            seg["free" if "skip" in fit else "held"].append(max(err[(pname, sname)], err[(pname, nxt)]))
    return {"name": cg.name, "corners": list(err.values()), **seg}


def _corner_report(corpus) -> list[str]:
    rows = []
    for i, cg in enumerate(corpus, 1):
        print(f"bench flatten: corners {i}/{len(corpus)} {cg.name}", file=sys.stderr)
        rows.append(corner_accuracy(cg))
    allc = np.concatenate([r["corners"] for r in rows])
    out = [
        "## Corner placement against the true patterns (true labels, built-in templates)",
        "",
        f"- detected corners: {len(allc)}; within 2 mm of a true corner: {100 * np.mean(allc <= 2):.1f} %, "
        f"within 10 mm: {100 * np.mean(allc <= 10):.1f} %; median {np.median(allc):.2f} mm",
    ]
    for kind in ("held", "free"):
        v = np.concatenate([r[kind] for r in rows]) if rows else np.zeros(0)
        if len(v):
            out.append(
                f"- {kind} segments: {len(v)}; both corners within 2 mm: {100 * np.mean(v <= 2):.1f} %, "
                f"within 10 mm: {100 * np.mean(v <= 10):.1f} %"
            )
    held = sum(len(r["held"]) for r in rows)
    out.append(f"- segments held: {held}/{held + sum(len(r['free']) for r in rows)}")
    return out


def _perimeters(pattern) -> dict[str, float]:
    """Outline length (mm) of every piece, its darts' legs left out (as the welded outline
    that :func:`_true_perimeters` measures has them closed)."""
    out = {}
    for p in pattern.pieces:
        legs = {n for d in pattern.darts if d[0] == p.name for n in d[1]}
        out[p.name] = sum(
            float(np.linalg.norm(np.diff(p.vertices[s.vertices], axis=0), axis=1).sum())
            for s in p.segments
            if s.name not in legs
        )
    return out


def _true_perimeters(cg, garment) -> dict[str, float]:
    """Outer outline length (mm) of every true pattern piece, by canonical panel name."""
    from garment_studio.flatten.metrics import truth_vertex_positions
    from garment_studio.mesh.topology import boundary_loops, submesh

    corners = cg.pattern_corners_cm() * 10.0
    out = {}
    for label in np.unique(garment.labels):
        fids = np.flatnonzero(garment.labels == label)
        _, F, vmap = submesh(garment.vertices, garment.faces, fids)
        P = truth_vertex_positions(F, corners[fids], len(vmap))
        loop = boundary_loops(F)[0]
        out[garment.label_names[label]] = float(np.linalg.norm(P[loop] - P[np.roll(loop, -1)], axis=1).sum())
    return out


def truing_effect(cg) -> list[dict]:
    """Piece perimeters against the true pattern's, seams trued and not, on the garment and
    on its isotropically remeshed copy (true labels moved by nearest face: a scan)."""
    from garment_studio.flatten.metrics import pattern_metrics
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import Toggles, Weights, prepare, run
    from garment_studio.pattern.labels import canonical_label
    from garment_studio.pattern.psg import extract_psg
    from garment_studio.segment.remesh import RemeshError, isotropic_remesh

    garment = cg.load()
    names = tuple(canonical_label(n, warn=False) for n in garment.label_names)
    garment = garment.with_labels(garment.labels, names)
    truth = _true_perimeters(cg, garment)
    rows = []
    for variant in ("original", "remeshed"):
        g = garment
        if variant == "remeshed":
            try:
                g = isotropic_remesh(garment)
            except RemeshError as exc:
                print(f"bench flatten: {cg.name}: remeshing failed ({exc}); skipped", file=sys.stderr)
                continue
        try:
            match = extract_psg(g)
        except ValueError as exc:
            print(f"bench flatten: {cg.name} ({variant}): no template fits ({exc}); skipped", file=sys.stderr)
            continue
        row = {"name": cg.name, "variant": variant}
        for on in (False, True):
            system = prepare(g, match, true_seams=on)
            pattern = to_pattern(system, run(system, Weights(), Toggles()), Weights(), Toggles())
            excess = [v / truth[k] - 1.0 for k, v in _perimeters(pattern).items() if k in truth and truth[k] > 0]
            row["trued" if on else "raw"] = float(np.mean(excess)) if excess else float("nan")
            if on:
                row["moved"] = system.cache["truing"]["vertices_moved"]
                fits = system.cache["fits"].values()
                row["held"] = (sum("skip" not in f for f in fits), len(fits))
                # What holding the template's lines and curves costs each piece: its D
                # over its D flattened without constraints, and flipped triangles.
                on_pieces = pattern_metrics(pattern, system.garment)["pieces"]
                free = to_pattern(system, run(system, Weights(), Toggles.none()), Weights(), Toggles.none())
                free_pieces = pattern_metrics(free, system.garment)["pieces"]
                row["flips"] = sum(m["flipped"] for m in on_pieces.values())
                row["crossing"] = [k for k, m in on_pieces.items() if m["self_intersects"]]
                ratio = {k: m["D"] / max(free_pieces[k]["D"], 1e-12) for k, m in on_pieces.items()}
                worst = max(ratio, key=ratio.get)
                row["worst_D"] = (worst, ratio[worst])
        rows.append(row)
    return rows


def _seam_truth_lines(seams: list[dict]) -> list[str]:
    """What the constrained solve makes of the sewn seams, beside the true patterns' own lengths."""
    seams = [s for s in seams if not s["dart"] and "true_ratio" in s]
    if not seams:
        return []

    def buckets(group) -> str:
        true = np.abs([s["true_mismatch_mm"] for s in group])
        return (
            f"the true pattern has {int(np.sum(true < 3))} of them plain (sides within 3 mm), "
            f"{int(np.sum((true >= 3) & (true < 10)))} eased by 3-10 mm, {int(np.sum(true >= 10))} gathered by more"
        )

    from garment_studio.flatten.solver import MAX_EASE

    held = [s for s in seams if not s["free"] and abs(s["ease"] - 1.0) <= MAX_EASE]
    free = [s for s in seams if s["free"]]
    out = []
    if held:
        ours = np.abs([s["mismatch_mm"] for s in held])
        largest = max(held, key=lambda s: abs(s["true_mismatch_mm"]))
        out.append(
            f"- plain seams held to their length: {len(held)}, within {ours.max():.2f} mm; {buckets(held)} "
            f"(largest: {largest['garment']} {largest['a'][0]}.{largest['a'][1]}, "
            f"{largest['true_mismatch_mm']:+.0f} mm, which the drape hides)"
        )
    ours = np.array([s["length_a_mm"] - s["length_b_mm"] for s in free])
    true = np.array([s["true_mismatch_mm"] for s in free])
    gathered = np.abs(true) >= 10
    if gathered.any():
        out.append(
            f"- seams left free (their flattened sides differ beyond the template's ease): {len(free)}; {buckets(free)}. "
            f"On the gathered ones the longer side is the true pattern's in {int(np.sum(np.sign(ours[gathered]) == np.sign(true[gathered])))}"
            f"/{int(gathered.sum())}, with a median {np.median(ours[gathered] / true[gathered]) * 100:.0f} % of the true "
            f"difference (the rest is in gathers the drape folds away); achieved / true length ratio, "
            f"largest gathers: "
            + ", ".join(
                f"{s['garment']} {s['a'][0]}.{s['a'][1]} {s['achieved_ratio']:.2f} / {s['true_ratio']:.2f}"
                for s in sorted(free, key=lambda s: -abs(s["true_mismatch_mm"]))[:3]
                if abs(s["true_mismatch_mm"]) >= 10
            )
        )
    return out


def _truing_report(corpus) -> list[str]:
    rows = []
    for i, cg in enumerate(corpus, 1):
        print(f"bench flatten: truing {i}/{len(corpus)} {cg.name}", file=sys.stderr)
        rows += truing_effect(cg)
    out = [
        "## Seam truing: piece perimeters over the true pattern's (true labels, built-in templates)",
        "",
        "Remeshed: an isotropic remesh of the garment with its true labels moved by nearest face, so the",
        "seams cross the triangles as on a scan.  Mean per piece of (perimeter / true perimeter - 1);",
        "segments held: the template segments the trued solve holds straight or on their spline; crossing:",
        "pieces whose outline crosses itself (they cannot be cut); worst piece: the largest stretch D over",
        "the same piece's D flattened without constraints.",
        "",
        "| garment | mesh | untrued | trued | vertices moved | segments held | flipped | crossing | worst piece |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        out.append(
            f"| {r['name']} | {r['variant']} | {100 * r['raw']:+.2f} % | {100 * r['trued']:+.2f} % | {r['moved']} "
            f"| {r['held'][0]}/{r['held'][1]} | {r['flips']} | {', '.join(r['crossing']) or 0} "
            f"| {r['worst_D'][0]} {r['worst_D'][1]:.2f}x |"
        )
    for variant in ("original", "remeshed"):
        sel = [r for r in rows if r["variant"] == variant]
        if sel:
            held = np.sum([r["held"] for r in sel], axis=0)
            out.append(
                f"| mean | {variant} | {100 * np.mean([r['raw'] for r in sel]):+.2f} % | "
                f"{100 * np.mean([r['trued'] for r in sel]):+.2f} % | {sum(r['moved'] for r in sel)} "
                f"| {held[0]}/{held[1]} ({100 * held[0] / max(held[1], 1):.0f} %) | {sum(r['flips'] for r in sel)} "
                f"| {sum(len(r['crossing']) for r in sel)} | {max(r['worst_D'][1] for r in sel):.2f}x |"
            )
    original = {r["name"]: r["raw"] for r in rows if r["variant"] == "original"}
    pairs = [(r, original[r["name"]]) for r in rows if r["variant"] == "remeshed" and r["name"] in original]
    if pairs:
        out += [
            "",
            "Remeshed copies against their own garment's original mesh (mean |perimeter excess difference|): "
            f"untrued {100 * np.mean([abs(r['raw'] - o) for r, o in pairs]):.2f} points, "
            f"trued {100 * np.mean([abs(r['trued'] - o) for r, o in pairs]):.2f} points.",
        ]
    return out


def run(args) -> int:
    from garment_studio.mesh.corpus import iter_corpus

    corpus = list(iter_corpus(args.root))
    if not corpus:
        print("garment-studio: no corpus garments found", file=sys.stderr)
        return 1
    if getattr(args, "truing", False):
        from garment_studio.segment.remesh import isotropic_remesher_missing

        if missing := isotropic_remesher_missing():
            print(f"garment-studio: bench flatten --truing: {missing}", file=sys.stderr)
            return 1
        chosen = [cg for cg in corpus if cg.split == "test"] or corpus
        chosen = chosen[: args.limit] if args.limit else chosen
        out = ["# Flattening benchmark: seam truing", ""] + _truing_report(chosen)
        Path(args.output).write_text("\n".join(out) + "\n", encoding="utf-8")
        print("\n".join(out))
        return 0
    if getattr(args, "corners", False):
        out = ["# Flattening benchmark: corners", ""] + _corner_report(corpus[: args.limit] if args.limit else corpus)
        Path(args.output).write_text("\n".join(out) + "\n", encoding="utf-8")
        print("\n".join(out))
        return 0
    counts = {cg.name: _face_count(cg) for cg in corpus}
    sizes = [int(s) for s in str(args.sizes).split(",") if s.strip()]
    chosen = []
    for size in sizes:
        cg = min(corpus, key=lambda c: abs(counts[c.name] - size))
        if cg not in chosen:
            chosen.append(cg)
    out = ["# Flattening benchmark", ""]
    import os

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    out.append(
        f"Machine: {sys.platform}, {os.cpu_count()} CPUs, load average {load:.1f} at the start; "
        f"timings best of {args.repeat}. Template: {args.template}."
        + (" Straight segments bent by the drape held too (--straighten-bent)." if args.straighten_bent else "")
    )
    out.append("")
    timed = []
    for cg in chosen:
        print(f"bench flatten: {cg.name} ({counts[cg.name]} faces)", file=sys.stderr)
        timed.append(bench_garment(cg, args.template, args.repeat, args.straighten_bent))
    out.append("## Speed")
    out.append("")
    out.append(
        "| garment | faces | panels | template match s | prepare s | full solve s (CPU s) | warm re-solve s (CPU s) "
        "| constraints off s | libigl LSCM+ARAP s |"
    )
    out.append("|---|---|---|---|---|---|---|---|---|")
    for r in timed:
        out.append(
            f"| {r['name']} | {r['faces']} | {r['panels']} | {r['t_match']:.3f} | {r['t_prepare']:.3f} | "
            f"{r['rows']['ours, constraints on'][0]:.3f} ({r['cpu_full']:.3f}) | {r['t_warm']:.3f} ({r['cpu_warm']:.3f}) | "
            f"{r['rows']['ours, constraints off'][0]:.3f} | "
            f"{r['rows']['libigl LSCM + ARAP (10 it.)'][0]:.3f} |"
        )
    out += [
        "",
        "Prepare includes seam truing, the dart search (flatten.darts) and, where darts are found, one "
        "flattening of the darted panels without constraints (the darts that close up there stay welded).",
    ]
    out += ["", "## Quality on the timed garments", ""] + _table(timed)
    for r in timed:
        if r["problems"]:
            out += ["", f"Problems reported on {r['name']}:", ""] + [f"- {p}" for p in r["problems"]]
    if not args.no_corpus:
        rows = []
        per_panel = []
        garments = corpus[: args.limit] if args.limit else corpus
        for i, cg in enumerate(garments, 1):
            print(f"bench flatten: truth {i}/{len(garments)} {cg.name}", file=sys.stderr)
            r = bench_garment(cg, args.template, 1, args.straighten_bent)
            rows.append(r)
            ours = r["rows"]["ours, constraints on"][1]["pieces"]
            off = r["rows"]["ours, constraints off"][1]["pieces"]
            plain = r["rows"]["ours, no stretch prior"][1]["pieces"]
            arap = r["rows"]["libigl LSCM + ARAP (10 it.)"][1]["pieces"]
            for name, m in ours.items():
                if name not in arap or "truth" not in m:
                    continue
                per_panel.append(
                    {
                        "garment": cg.name,
                        "panel": name,
                        "dart": name in r["darts"],
                        "ours": m["truth"]["rms_mm"],
                        "ours_share": m["truth"]["rms_share"],
                        "off": off[name]["truth"]["rms_mm"],
                        "plain": plain[name]["truth"]["rms_mm"] if "truth" in plain.get(name, {}) else float("nan"),
                        "arap": arap[name]["truth"]["rms_mm"],
                        "arap_share": arap[name]["truth"]["rms_share"],
                        "ours_max": m["truth"]["max_mm"],
                        "arap_max": arap[name]["truth"]["max_mm"],
                        "D": m["D"],
                        "D_arap": arap[name]["D"],
                        "grain": m["truth"].get("grain_deg", float("nan")),
                    }
                )
        out += ["", "## Against the true patterns (whole corpus)", ""]
        plain = [p for p in per_panel if not p["dart"]]
        dart = [p for p in per_panel if p["dart"]]
        for label, group in (("panels without darts", plain), ("panels with darts", dart)):
            if not group:
                continue
            ok = [p for p in group if p["ours"] <= 1.1 * p["arap"]]
            out.append(
                f"- {label}: {len(ok)}/{len(group)} ({100 * len(ok) / len(group):.1f} %) within 1.1x libigl ARAP's rms deviation; "
                f"mean rms {np.mean([p['ours'] for p in group]):.2f} mm ({100 * np.mean([p['ours_share'] for p in group]):.2f} % of diagonal) "
                f"vs ARAP {np.mean([p['arap'] for p in group]):.2f} mm ({100 * np.mean([p['arap_share'] for p in group]):.2f} %); "
                f"ours without constraints {np.mean([p['off'] for p in group]):.2f} mm"
            )
        opened = [r["opened_darts"] for r in rows]
        pieces = [v for d in opened for v in d["pieces"].values()]
        if pieces:
            rms, rms_welded, D, D_welded = np.mean(pieces, axis=0)
            out.append(
                f"- darts opened: {sum(d['open'] for d in opened)} ({sum(d['free'] for d in opened)} not named by the "
                f"template) on {len(pieces)} pieces of {sum(bool(d['pieces']) for d in opened)} garments; closed again: "
                f"{sum(d['closes_up'] for d in opened)} that close up when flattened, {sum(d['mirror'] for d in opened)} "
                f"whose mirror image does not open; those pieces: mean rms {rms:.2f} mm against {rms_welded:.2f} mm "
                f"with every dart welded ({sum(a < b for a, b, _, _ in pieces)} nearer), D {D:.4f} against {D_welded:.4f}"
            )
        straight = np.sum([r["held"]["straight"] for r in rows], axis=0)
        curve = np.sum([r["held"]["curve"] for r in rows], axis=0)
        seams = np.sum([r["seams_held"] for r in rows], axis=0)
        sym = {
            kind: np.sum(
                [
                    [s["enforced_pairs"], s["pairs"]]
                    for r in rows
                    for s in r["rows"]["ours, constraints on"][1]["symmetry"]
                    if s["inner"] == (kind == "inner")
                ]
                or [[0, 0]],
                axis=0,
            )
            for kind in ("inner", "mirror")
        }
        out.append(
            f"- template segments held as constraints: {straight[0] + curve[0]}/{straight[1] + curve[1]} "
            f"({100 * (straight[0] + curve[0]) / max(straight[1] + curve[1], 1):.1f} %): straight "
            f"{straight[0]}/{straight[1]}, curves {curve[0]}/{curve[1]}; seams held to their length "
            f"{seams[0]}/{seams[1]}; symmetry pairs enforced: within a piece {sym['inner'][0]}/{sym['inner'][1]}, "
            f"between pieces {sym['mirror'][0]}/{sym['mirror'][1]}"
        )
        methods = ("ours, constraints on", "ours, constraints off", "libigl LSCM + ARAP (10 it.)")
        flips = [sum(r["rows"][k][1]["total"]["flipped"] for r in rows) for k in methods]
        out.append(
            f"- flipped triangles over the corpus: {flips[0]} constrained, {flips[1]} unconstrained "
            f"(libigl LSCM + ARAP: {flips[2]})"
        )
        crossing = [
            [f"{r['name']} {n}" for r in rows for n in r["rows"][k][1]["total"]["self_intersecting"]] for k in methods
        ]
        out.append(
            f"- outlines crossing themselves over the corpus: {len(crossing[0])} constrained"
            f"{' (' + ', '.join(crossing[0]) + ')' if crossing[0] else ''}, {len(crossing[1])} unconstrained "
            f"(libigl LSCM + ARAP: {len(crossing[2])})"
        )
        out += _seam_truth_lines([s | {"garment": r["name"]} for r in rows for s in r["rows"][methods[0]][1]["seams"]])
        shear = {
            k: [r["rows"][k][1]["total"]["shear_mean_deg"] for r in rows]
            for k in ("ours, constraints on", "libigl LSCM + ARAP (10 it.)")
        }
        shear_max = [
            max((m["shear_max_deg"] for m in r["rows"]["ours, constraints on"][1]["pieces"].values()), default=0.0)
            for r in rows
        ]
        out.append(
            f"- shear (area-weighted mean per garment, degrees): ours median {np.median(shear['ours, constraints on']):.2f}, "
            f"worst {np.max(shear['ours, constraints on']):.2f} (ARAP {np.median(shear['libigl LSCM + ARAP (10 it.)']):.2f}, "
            f"{np.max(shear['libigl LSCM + ARAP (10 it.)']):.2f}); largest on one face {np.max(shear_max):.1f}"
        )
        grain = np.array([p["grain"] for p in per_panel])
        if len(grain) and np.any(np.isfinite(grain)):

            def piece_kind(name: str) -> str:
                return "_".join(
                    w for w in name.split("_") if w not in ("left", "right", "front", "back") and not w.isdigit()
                )

            off = sorted(((p["grain"], p["panel"]) for p in per_panel if p["grain"] > 5), reverse=True)
            kinds: dict[str, list[float]] = {}
            for g, name in off:
                kinds.setdefault(piece_kind(name), []).append(g)
            within: dict[str, list[int]] = {}
            for p in per_panel:
                entry = within.setdefault(piece_kind(p["panel"]), [0, 0])
                entry[0] += bool(p["grain"] <= 5)
                entry[1] += 1
            out.append(
                f"- grain (our warp +v against the true pattern's +y): median {np.nanmedian(grain):.1f} deg, "
                f"90th percentile {np.nanpercentile(grain, 90):.1f}; {len(off)}/{len(grain)} pieces more than 5 deg off"
                + (
                    ": "
                    + ", ".join(
                        f"{k} {len(v)} (up to {max(v):.0f})"
                        for k, v in sorted(kinds.items(), key=lambda kv: -max(kv[1]))
                    )
                    if off
                    else ""
                )
                + "; within 5 deg per kind: "
                + ", ".join(f"{k} {a}/{n}" for k, (a, n) in sorted(within.items()))
            )
        allp = per_panel
        if allp:
            ok = [p for p in allp if p["ours"] <= 1.1 * p["arap"]]
            out.append(
                f"- all panels: {len(ok)}/{len(allp)} ({100 * len(ok) / len(allp):.1f} %) within 1.1x (target: 90 %)"
            )
            D_ratio = [p["D"] / p["D_arap"] for p in allp if p["D_arap"] > 0]
            out.append(
                f"- D over libigl ARAP's D per panel: median {np.median(D_ratio):.2f}, 90th percentile {np.percentile(D_ratio, 90):.2f}"
            )
            with_arap = [r for r in rows if r["rows"]["libigl LSCM + ARAP (10 it.)"][1]["total"]["D"] > 0]
            if with_arap:

                def over_arap(D_of):
                    ratios = [
                        (D_of(r) / r["rows"]["libigl LSCM + ARAP (10 it.)"][1]["total"]["D"], r["name"])
                        for r in with_arap
                    ]
                    worst = max(ratios)
                    return f"median {np.median([g for g, _ in ratios]):.2f}, worst {worst[0]:.2f} ({worst[1]})"

                def total_D(method):
                    return lambda r: r["rows"][method][1]["total"]["D"]

                out.append(
                    "- D over libigl ARAP's D per garment (target: at most 2), against the drape: "
                    f"{over_arap(total_D('ours, constraints on'))}; without the stretch prior "
                    f"{over_arap(total_D('ours, no stretch prior'))}; against the rest triangles the prior sets "
                    f"{over_arap(lambda r: r['D_rest'])}; the true patterns' own D against their drapes "
                    f"{over_arap(lambda r: r['D_truth'])}"
                )
            both = [p for p in allp if np.isfinite(p["plain"])]
            if both:
                ok_plain = [p for p in both if p["plain"] <= 1.1 * p["arap"]]
                out.append(
                    f"- stretch prior (flatten.prior): mean truth rms {np.mean([p['ours'] for p in both]):.2f} mm, "
                    f"without it {np.mean([p['plain'] for p in both]):.2f} mm; {sum(p['ours'] < p['plain'] for p in both)}"
                    f"/{len(both)} panels nearer with it, {sum(p['ours'] > p['plain'] + 0.5 for p in both)} more than "
                    f"0.5 mm farther; within 1.1x ARAP without it {len(ok_plain)}/{len(both)} "
                    f"({100 * len(ok_plain) / len(both):.1f} %)"
                )
                farther = sorted(
                    (p for p in both if p["ours"] > p["plain"] + 0.5), key=lambda p: p["plain"] - p["ours"]
                )
                if farther:
                    out.append(
                        "- farther with the prior (mm without / with): "
                        + ", ".join(f"{p['garment']} {p['panel']} {p['plain']:.1f} / {p['ours']:.1f}" for p in farther)
                    )
        out += ["", "Per garment (constraints on):", ""] + _table(
            [
                {
                    **r,
                    "rows": {
                        "on": r["rows"]["ours, constraints on"],
                        "no prior": r["rows"]["ours, no stretch prior"],
                        "ARAP": r["rows"]["libigl LSCM + ARAP (10 it.)"],
                    },
                }
                for r in rows
            ]
        )
        misses = [p for p in allp if p["ours"] > 1.1 * p["arap"]]
        if misses:
            out += ["", "Panels that miss the 1.1x criterion (rms mm ours / ARAP, max mm ours / ARAP, dart):", ""]
            for p in sorted(misses, key=lambda p: -p["ours"] / max(p["arap"], 1e-9)):
                out.append(
                    f"- {p['garment']} {p['panel']}: {p['ours']:.2f} / {p['arap']:.2f}, {p['ours_max']:.1f} / {p['arap_max']:.1f}"
                    + (" (dart)" if p["dart"] else "")
                )
        problems = [(r["name"], q) for r in rows for q in r["problems"]]
        if problems:
            out += ["", "Problems reported (these explain most misses):", ""] + [f"- {n}: {q}" for n, q in problems]
    Path(args.output).write_text("\n".join(out) + "\n", encoding="utf-8")
    print("\n".join(out))
    print(f"wrote {args.output}", file=sys.stderr)
    return 0

"""``garment-studio bench segment``: segmentation accuracy, boundaries, timing, ablations.

Inputs carry geometry only (the corpus labels are read separately as the
truth).  Reports, per category and overall (mean face accuracy, paper eq. 18):

- the test split, before and after graph-cut refinement, with boundary
  accuracy (share of true seam length within one face ring of a predicted
  boundary) and structural consistency (the predicted panel graph -- panels
  and which panels touch -- equal to the true one);
- remeshed copies of the test garments (isotropic remeshing at the garment's
  own edge length, so seams no longer follow mesh edges; labels moved by
  nearest face);
- the test garments subdivided into four times the faces (seams still on mesh
  edges): what a finer export of the same garment gives;
- leave-one-design-out (``--lodo``): every group of garments sharing a design
  seed held out in turn, a model trained on the rest with a reduced budget;
- ablations (``--ablations``): without virtual nodes, without dynamic fusion,
  dense attention (on meshes decimated small enough for it), each with the
  same reduced training budget;
- timing (features / network / graph cut) on the largest corpus garment,
  and the shipped model's training time from its card.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

HELP = "segmentation accuracy (test split, remeshed, leave-one-design-out), boundaries, timing, ablations"


def add_arguments(parser) -> None:
    parser.add_argument("--data", default=None, help="corpus folder (default: ../shared/data/garmentcode)")
    parser.add_argument("--model", default=None, help="model to evaluate (default: the shipped one)")
    parser.add_argument("-o", "--output", default="bench_segment.md", help="markdown file for the table")
    parser.add_argument(
        "--lodo", action="store_true", help="also run leave-one-design-out (trains one model per design)"
    )
    parser.add_argument("--lodo-minutes", type=float, default=3.0, help="training minutes per held-out design")
    parser.add_argument("--lodo-max", type=int, default=0, help="at most this many designs (0: all)")
    parser.add_argument("--ablations", action="store_true", help="also train and evaluate the ablations")
    parser.add_argument("--ablation-minutes", type=float, default=4.0, help="training minutes per ablation")
    parser.add_argument("--no-remesh", action="store_true", help="skip the remeshed and subdivided copies")
    parser.add_argument(
        "--update-card", action="store_true", help="write the measured accuracies into the model's card"
    )


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def panel_graph(labels: np.ndarray, pairs: np.ndarray, pair_length=None, min_length: float = 0.0):
    """(panels, touching panel pairs) of a labelling: frozensets.

    With ``pair_length`` (the shared edges' lengths), two panels touch where their
    shared boundary, all of it together, is at least ``min_length`` long: the patch
    stitching graph's seams, near enough to pattern.psg's rule (which leaves out each
    run shorter than SHORT_RUN of the garment's diagonal as noise at a junction).
    """
    a, b = labels[pairs[:, 0]], labels[pairs[:, 1]]
    cut = a != b
    ends, where = np.unique(np.sort(np.stack([a[cut], b[cut]], 1), axis=1), axis=0, return_inverse=True)
    if pair_length is not None:
        ends = ends[np.bincount(where.reshape(-1), weights=pair_length[cut], minlength=len(ends)) >= min_length]
    return frozenset(np.unique(labels).tolist()), frozenset(map(tuple, ends.tolist()))


def seam_graph(labels: np.ndarray, graph, diagonal: float):
    """:func:`panel_graph` whose seams are at least pattern.psg.SHORT_RUN of ``diagonal``
    (the garment's, in the units of ``graph.pair_length``) long."""
    from garment_studio.pattern.psg import SHORT_RUN

    return panel_graph(labels, graph.pairs, graph.pair_length, SHORT_RUN * diagonal)


def boundary_accuracy(pred: np.ndarray, truth: np.ndarray, graph) -> float:
    """Share of true seam length lying within one face ring of a predicted boundary."""
    from garment_studio.segment.graphcut import transition_zone

    pairs = graph.pairs
    seam = truth[pairs[:, 0]] != truth[pairs[:, 1]]
    if not seam.any():
        return 1.0
    near = transition_zone(pred, pairs, 1)
    hit = near[pairs[seam, 0]] | near[pairs[seam, 1]]
    length = graph.pair_length[seam]
    return float((length * hit).sum() / length.sum())


def seam_followed(pred: np.ndarray, truth: np.ndarray, graph) -> float:
    """Share of true seam length that a predicted boundary runs along exactly (the same mesh edges)."""
    a, b = graph.pairs.T
    seam = truth[a] != truth[b]
    if not seam.any():
        return 1.0
    length = graph.pair_length[seam]
    return float((length * (pred[a] != pred[b])[seam]).sum() / length.sum())


def evaluate(garment_truth, true_labels, net, card, true_category=None) -> dict:
    """Accuracy before/after refinement, boundary accuracy, structure and timings for one garment.

    Runs :func:`~garment_studio.segment.infer.segment` as ``garment-studio
    segment`` does, on the geometry only.  With ``true_category``, also the
    accuracy after refinement when the garment type is given instead of
    detected (``after_given``; the paper's setting, where the user picks the
    garment type's template).
    """
    from garment_studio.mesh.garment import Garment
    from garment_studio.segment.features import face_pairs, normalised_vertices
    from garment_studio.segment.infer import segment

    geometry = Garment(vertices=garment_truth.vertices, faces=garment_truth.faces, units=garment_truth.units)
    index = {c: i for i, c in enumerate(card["classes"])}

    def run(**kw):
        r = segment(geometry, model=(net, card), **kw)
        return np.array([index[n] for n in r.names], dtype=np.int64)[r.labels], r

    after, result = run()
    before, _ = run(refine=False)
    after_given = after
    if true_category is not None and true_category != result.category and true_category in card["category_classes"]:
        after_given, _ = run(category=true_category)
    graph = face_pairs(geometry)
    normalised = normalised_vertices(geometry)[0]  # the units of graph.pair_length
    diagonal = float(np.linalg.norm(np.ptp(normalised, axis=0)))
    return {
        "faces": geometry.n_faces,
        "category": result.category,
        "before": float((before == true_labels).mean()),
        "after": float((after == true_labels).mean()),
        "after_given": float((after_given == true_labels).mean()),
        "boundary_before": boundary_accuracy(before, true_labels, graph),
        "boundary_after": boundary_accuracy(after, true_labels, graph),
        "followed_after": seam_followed(after, true_labels, graph),
        "structure": panel_graph(after, graph.pairs) == panel_graph(true_labels, graph.pairs),
        "seams": seam_graph(after, graph, diagonal) == seam_graph(true_labels, graph, diagonal),
        "t_features": result.timings["features"],
        "t_network": result.timings["network"],
        "t_graphcut": result.timings["graphcut"],
    }


def _rows_table(rows: list[dict], title: str) -> list[str]:
    out = [
        f"### {title}",
        "",
        "| garment | category | detected | faces | acc before % | acc after % | acc after, type given % "
        "| boundary % (after) | seam followed % (after) | structure | seams |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |",
    ]
    for r in rows:
        out.append(
            f"| {r['name']} | {r['true_category']} | {r['category']} | {r['faces']} | {100 * r['before']:.2f} | "
            f"{100 * r['after']:.2f} | {100 * r['after_given']:.2f} | {100 * r['boundary_after']:.1f} | "
            f"{100 * r['followed_after']:.1f} | {'same' if r['structure'] else 'differs'} | "
            f"{'same' if r['seams'] else 'differs'} |"
        )
    out.append("")
    out += _summary(rows)
    return out


def _summary(rows: list[dict]) -> list[str]:
    out = [
        "| category | garments | mean acc before % | mean acc after % | mean acc after, type given % "
        "| boundary before % | boundary after % | seam followed after % | structure same | seams same |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    cats = sorted({r["true_category"] for r in rows})
    for cat in [*cats, "all"]:
        sel = [r for r in rows if cat == "all" or r["true_category"] == cat]
        if not sel:
            continue
        out.append(
            f"| {cat} | {len(sel)} | {100 * np.mean([r['before'] for r in sel]):.2f} | {100 * np.mean([r['after'] for r in sel]):.2f} | "
            f"{100 * np.mean([r['after_given'] for r in sel]):.2f} | "
            f"{100 * np.mean([r['boundary_before'] for r in sel]):.1f} | {100 * np.mean([r['boundary_after'] for r in sel]):.1f} | "
            f"{100 * np.mean([r['followed_after'] for r in sel]):.1f} | {sum(r['structure'] for r in sel)}/{len(sel)} | "
            f"{sum(r['seams'] for r in sel)}/{len(sel)} |"
        )
    out.append("")
    return out


def _eval_items(items, net, card, variant=None):
    """Rows of :func:`evaluate` over corpus garments; ``variant`` 'remeshed' or 'subdivided' alters them first."""
    from garment_studio.segment.remesh import RemeshError, isotropic_remesh, subdivide
    from garment_studio.segment.train import class_labels

    rows = []
    for item in items:
        g = item.load()
        truth = class_labels(g, card["classes"])
        g = g.with_labels(truth, card["classes"])
        if variant == "remeshed":
            try:
                g = isotropic_remesh(g)
            except RemeshError as exc:
                _log(f"  {item.name}: remeshing failed ({exc}); skipped")
                continue
        elif variant == "subdivided":
            g = subdivide(g)
        row = evaluate(g, np.asarray(g.labels), net, card, true_category=item.category)
        row["name"], row["true_category"] = item.name, item.category
        rows.append(row)
        _log(
            f"  {item.name}{f' ({variant})' if variant else ''}: {100 * row['before']:.2f} -> {100 * row['after']:.2f} %"
        )
    return rows


def _train_quick(items, minutes, model_cfg, out, densities=None, synthetic=()):
    from garment_studio.segment.train import TrainConfig, train

    kw = {"densities": densities, "remesh_densities": ()} if densities else {}
    cfg = TrainConfig(epochs=10_000, minutes=minutes, model=model_cfg, **kw)
    gen = train(items, out, cfg, log=lambda m: None, synthetic=synthetic)
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value


def run(args) -> int:
    import tempfile

    import torch

    from garment_studio.cli import UserError
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
    from garment_studio.segment.infer import get_model, segment
    from garment_studio.segment.remesh import isotropic_remesher_missing
    from garment_studio.segment.shipped import DEFAULT_MODEL, ModelFileError, load_model
    from garment_studio.segment.train import check_split

    if not args.no_remesh and (missing := isotropic_remesher_missing()):
        raise UserError(f"{missing}, or run with --no-remesh")
    torch.set_num_threads(1)
    root = Path(args.data) if args.data else default_corpus_root()
    items = list(iter_corpus(root))
    if not items:
        raise UserError(f"--data {root}: no corpus garments found")
    check_split(items)
    try:
        net, card = load_model(args.model or DEFAULT_MODEL)
    except ModelFileError as exc:
        raise UserError(str(exc)) from None
    test = [it for it in items if it.split == "test"]
    train_items = [it for it in items if it.split == "train"]
    lines = [
        "# Segmentation benchmark",
        "",
        f"Model: `{args.model or DEFAULT_MODEL.name}`, trained on {len(card['training']['garments'])} corpus garments"
        + (
            f" and {card['training']['specification_garments']} assembled from GarmentCode specifications "
            "(not draped: sewn and relaxed, see `segment/synthetic.py`)"
            if card["training"].get("specification_garments")
            else ""
        )
        + f" ({card['training']['epochs']} epochs, {card['training']['train_seconds'] / 60:.1f} min training"
        f" + {card['training'].get('prepare_seconds', 0) / 60:.1f} min data preparation, 1 thread).",
        f"Corpus: {len(items)} garments, {len(test)} in the test split (designs never in training).",
        "Inputs are geometry only.  Accuracy = mean over garments of the share of faces labelled right (eq. 18);",
        "boundary = share of true seam length within one face ring of a predicted boundary; seam followed = share of",
        "true seam length that a predicted boundary runs along exactly (the same mesh edges); structure = the predicted",
        "panel graph (panels and which panels touch) equals the true one; seams = the same, counting only panels that share",
        "at least 1 % of the garment's diagonal of boundary (the patch stitching graph's seams: a touch at a junction is none).",
        "The garment type is detected (no template);",
        "'type given' restricts the classes to the true garment type instead (as when the user picks the template).",
        "The network's output is averaged over the garment and its mirror image (as `garment-studio segment` does), except for the classes whose mirror image no training garment showed.",
        "",
    ]
    _log("test split")
    rows = _eval_items(test, net, card)
    lines += _rows_table(rows, "Test split (held-out designs)")
    if not args.no_remesh:
        _log("remeshed test garments")
        rrows = _eval_items(test, net, card, variant="remeshed")
        lines += _rows_table(rrows, "Remeshed test garments (isotropic remeshing: seams off mesh edges)")
        _log("subdivided test garments")
        srows = _eval_items(test, net, card, variant="subdivided")
        lines += _rows_table(srows, "Test garments subdivided into 4x the faces (seams on mesh edges)")

    # Timing on the largest corpus garment.
    largest = max(items, key=lambda it: it.meta.get("faces", 0) or sum(1 for _ in open(it.labels_path)))
    g = largest.load(labels=False)
    segment(g, model=(net, card))  # warm-up
    runs = [segment(g, model=(net, card)).timings for _ in range(3)]
    med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    total = sum(med.values())
    lines += [
        "### Inference time",
        "",
        f"{largest.name}, {g.n_faces} faces, median of 3 runs, 1 thread:",
        "",
        "| features s | network s | graph cut s | total s |",
        "| ---: | ---: | ---: | ---: |",
        f"| {med['features']:.3f} | {med['network']:.3f} | {med['graphcut']:.3f} | {total:.3f} |",
        "",
    ]
    _log(f"timing on {largest.name}: {total:.3f} s")

    with tempfile.TemporaryDirectory() as tmp:
        if args.lodo:
            designs = sorted({it.design for it in items})
            if args.lodo_max:
                designs = designs[: args.lodo_max]
            # The shipped model's recipe: with the garments assembled from specifications
            # when it was trained with them (prepared once for all the folds).
            synthetic = []
            if card["training"].get("specification_garments"):
                from garment_studio.segment.synthetic import spec_garments
                from garment_studio.segment.train import TrainConfig, prepare_synthetic

                specs = root.parent / "garmentcode-specs"
                if specs.is_dir():
                    densities = card["training"]["config"].get("synthetic_densities", TrainConfig.synthetic_densities)
                    cfg = TrainConfig(synthetic_densities=tuple(densities))
                    synthetic = prepare_synthetic(spec_garments(specs), cfg, log=_log)
                else:
                    _log(f"  {specs} is missing: the folds train on the corpus only")
            lrows = []
            for d in designs:
                held = [it for it in items if it.design == d]
                rest = [it for it in items if it.design != d]
                _log(f"leave out design {d} ({len(held)} garments), training {args.lodo_minutes} min")
                out = Path(tmp) / f"lodo_{d}.pt"
                _train_quick(rest, args.lodo_minutes, {}, out, synthetic=synthetic)
                fold = load_model(out)
                lrows += _eval_items(held, *fold)
            with_specs = (
                f", with {len({s.name for s in synthetic})} garments assembled from specifications" if synthetic else ""
            )
            lines += _rows_table(
                lrows,
                f"Leave-one-design-out ({len(designs)} designs, {args.lodo_minutes} min training each{with_specs})",
            )
        if args.ablations:
            from garment_studio.segment.remesh import decimate

            variants = [
                ("complete model", {}),
                ("without virtual nodes", {"use_virtual": False}),
                ("without dynamic fusion", {"dynamic_fusion": False}),
                ("dense attention", {"dense": True}),
            ]
            small = 1500
            arows = []
            for title, mcfg in variants:
                _log(f"ablation: {title}, {args.ablation_minutes} min")
                out = Path(tmp) / "ablation.pt"
                t0 = time.perf_counter()
                c = _train_quick(train_items, args.ablation_minutes, mcfg, out, densities=(small,))
                anet, acard = load_model(out)
                accs = []
                from garment_studio.segment.train import class_labels

                for it in test:
                    gt = it.load()
                    gt = gt.with_labels(class_labels(gt, acard["classes"]), acard["classes"])
                    gt = decimate(gt, small)
                    accs.append(evaluate(gt, np.asarray(gt.labels), anet, acard)["before"])
                arows.append((title, float(np.mean(accs)), c["training"]["epochs"], time.perf_counter() - t0))
            lines += [
                f"### Ablations (train split only, {args.ablation_minutes} min each, all meshes decimated to {small} faces)",
                "",
                "| configuration | test acc before refinement % | epochs in budget | train+eval s |",
                "| --- | ---: | ---: | ---: |",
                *[f"| {t} | {100 * a:.2f} | {e} | {s:.0f} |" for t, a, e, s in arows],
                "",
            ]
    del get_model
    if args.update_card:
        import json

        from garment_studio.segment.shipped import card_path

        cpath = card_path(args.model or DEFAULT_MODEL)
        data = json.loads(cpath.read_text())
        data["accuracy"] = {
            "test_split_garments": [r["name"] for r in rows],
            "test_mean_face_accuracy_before_refine": round(float(np.mean([r["before"] for r in rows])), 5),
            "test_mean_face_accuracy_after_refine": round(float(np.mean([r["after"] for r in rows])), 5),
            "test_boundary_accuracy_after_refine": round(float(np.mean([r["boundary_after"] for r in rows])), 5),
            "measured_by": "garment-studio bench segment",
        }
        if not args.no_remesh:
            for key, copies in (("remeshed", rrows), ("subdivided", srows)):
                if copies:
                    data["accuracy"][f"{key}_test_mean_face_accuracy_after_refine"] = round(
                        float(np.mean([r["after"] for r in copies])), 5
                    )
        cpath.write_text(json.dumps(data, indent=1) + "\n")
    Path(args.output).write_text("\n".join(lines) + "\n")
    _log(f"wrote {args.output}")
    print("\n".join(lines))
    return 0

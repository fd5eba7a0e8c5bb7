"""``garment-studio train``: train the segmentation network on a corpus."""

from __future__ import annotations

import sys
import time
from pathlib import Path

HELP = "train the panel segmentation network on the GarmentCode corpus"


def add_arguments(parser) -> None:
    parser.add_argument("--data", default=None, help="corpus folder (default: ../shared/data/garmentcode)")
    parser.add_argument(
        "-o", "--output", default="model.pt", help="weights file; the card (.json) and curve (.png) go beside it"
    )
    parser.add_argument("--epochs", type=int, default=300, help="epochs (default 300, as the paper)")
    parser.add_argument("--minutes", type=float, default=28.0, help="stop after this much training time (default 28)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1: the machine is shared)")
    parser.add_argument("--hidden", type=int, default=None, help="hidden size")
    parser.add_argument("--split", default="train", help="corpus split to train on (default train)")
    parser.add_argument(
        "--specs",
        default=None,
        help="also train on garments assembled from the GarmentCode specifications in this folder "
        "(e.g. ../shared/data/garmentcode-specs; not the shipped model's recipe, as it did not help: "
        "see resources/models/segmentation_bench.md)",
    )


def run(args) -> int:
    from garment_studio.cli import UserError
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
    from garment_studio.segment.synthetic import spec_garments
    from garment_studio.segment.train import TrainConfig, check_split, prepare_synthetic, train

    root = args.data or default_corpus_root()
    everything = list(iter_corpus(root))
    if not everything:
        raise UserError(f"--data {root}: no corpus garments found")
    check_split(everything)
    items = [it for it in everything if it.split == args.split]
    if not items:
        raise UserError(f"--data {root}: no garments in split {args.split!r}")
    model = {"hidden": args.hidden} if args.hidden else {}
    cfg = TrainConfig(epochs=args.epochs, minutes=args.minutes, seed=args.seed, threads=args.threads, model=model)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    synthetic, seconds = [], 0.0
    if args.specs:
        if not Path(args.specs).is_dir():
            raise UserError(f"--specs {args.specs}: not a folder")
        garments = spec_garments(args.specs)
        if not garments:
            raise UserError(
                f"--specs {args.specs}: no *_specification.json of a top, dress, skirt or trousers in this folder"
            )
        t0 = time.perf_counter()
        synthetic = prepare_synthetic(garments, cfg, log=log)
        seconds = time.perf_counter() - t0
    log(
        f"training on {len(items)} garments ({args.split} split of {root})"
        + (
            f" and {len({s.name for s in synthetic})} assembled from the specifications in {args.specs}"
            if synthetic
            else ""
        )
    )
    gen = train(items, args.output, cfg, log=log, synthetic=synthetic, synthetic_seconds=seconds)
    try:
        while True:
            row = next(gen)
            log(
                f"epoch {row['epoch']:4d}  loss {row['loss']:.4f}  ce {row['ce']:.4f}  "
                f"acc {100 * row['accuracy']:.2f} %  lr {row['lr']:.2e}  {row['seconds']:.0f} s"
            )
    except StopIteration as stop:
        card = stop.value
    log(f"saved {args.output} ({card['training']['epochs']} epochs, {card['training']['train_seconds']} s)")
    return 0

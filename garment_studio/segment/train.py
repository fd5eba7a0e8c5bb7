"""Training the segmentation network on the GarmentCode corpus.

Split by design (``splits.json``; a design seed never sits on both sides,
checked).  Augmentation:

- remeshing at several densities with labels moved by nearest face
  (edge-collapse decimation, and decimation + subdivision so seams no longer
  follow mesh edges);  this also keeps training meshes small (a few thousand
  faces) for speed on a CPU;
- small rotations about the up axis and left/right mirroring with the labels
  swapped, applied to finished features (:func:`~garment_studio.segment.features.transform_graph`);
- scale: the features are exactly unit/scale invariant (tested), so a random
  scale would change nothing and is not drawn; a garment stretched or shrunk
  along its up axis, or with other proportions (a longer or shorter lower half,
  a longer top, wider, narrower: :func:`warp_proportions`), is a new sample,
  features recomputed.

Optimiser as the paper: AdamW (lr 0.002, betas 0.99/0.999), the learning rate
halved when the epoch training loss plateaus (min 1e-6).  The corpus has no
validation split, so the plateau is judged on the training loss rather than
on test garments (which would leak them into training).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from garment_studio.mesh.garment import Garment


@dataclass
class Sample:
    """One training mesh: a remeshed variant of a corpus garment, ready for the network."""

    name: str
    category: str
    graph: object  # FaceGraph
    labels: np.ndarray  # (m,) class index
    mirror_map: np.ndarray | None  # (C,) class -> mirrored class, None if the garment is not symmetric


@dataclass
class TrainConfig:
    epochs: int = 300
    minutes: float = 28.0
    lr: float = 0.002
    coherence_weight: float = 0.1
    category_weight: float = 0.3
    max_rotation_deg: float = 10.0
    densities: tuple = (1500, 2500, 4000)
    remesh_densities: tuple = (3000,)
    # Heights of extra variants relative to the garment (stretched along its up axis).
    height_scales: tuple = (0.8, 1.25)
    # Extra variants with other proportions (see :func:`warp_proportions`): (pivot as a
    # share of the height from the hem, scale below the pivot, scale above, width scale).
    proportion_warps: tuple = (
        (0.5, 1.5, 1.0, 1.0),  # longer lower half: a tunic, a maxi skirt, long trouser legs
        (0.5, 0.7, 1.0, 1.0),  # shorter lower half: a crop top, a mini skirt
        (0.7, 1.0, 1.35, 1.0),  # longer top: a deep yoke, a long bodice
        (0.5, 1.0, 1.0, 1.2),  # wider
        (0.5, 1.0, 1.0, 0.85),  # narrower
    )
    # Garments assembled from specifications (see segment.synthetic): how many join
    # each epoch's real garments, and the face counts of their variants.
    synthetic_per_epoch: int = 21
    synthetic_densities: tuple = (2500,)
    seed: int = 0
    threads: int = 1
    model: dict = field(default_factory=dict)


def class_labels(garment: Garment, classes: list[str]) -> np.ndarray:
    """(m,) class index of every face from the garment's panel names (canonical labels)."""
    from garment_studio.pattern.labels import canonical_label

    index = {c: i for i, c in enumerate(classes)}
    table = np.array([index[canonical_label(n, warn=False)] for n in garment.label_names], dtype=np.int64)
    return table[garment.labels]


def mirror_class_map(garment: Garment, labels: np.ndarray, n_classes: int, min_agreement: float = 0.8):
    """Class permutation of the garment's left/right mirror image, from its own geometry.

    Every face's centroid is mirrored across the garment's sagittal plane and
    looked up on the garment; the label found there is what the mirrored face
    should be called (left and right swap; numbered skirt panels permute).
    Returns None when a class maps inconsistently (an asymmetric garment).
    """
    import igl

    from garment_studio.segment.features import normalised_vertices

    V, _ = normalised_vertices(garment)
    F = garment.faces
    cen = V[F].mean(axis=1)
    cen[:, 0] *= -1.0
    _, nearest, _ = igl.point_mesh_squared_distance(cen, np.asfortranarray(V), np.asfortranarray(F.astype(np.int32)))
    target = labels[np.asarray(nearest, dtype=np.int64)]
    out = np.arange(n_classes)
    for c in np.unique(labels):
        hit = np.bincount(target[labels == c], minlength=n_classes)
        best = int(hit.argmax())
        if hit[best] < min_agreement * hit.sum():
            return None
        out[c] = best
    # A valid swap is a permutation of the present classes.
    present = np.unique(labels)
    if sorted(out[present].tolist()) != present.tolist():
        return None
    return out


def majority_mirror_map(samples, n_classes: int) -> np.ndarray:
    """(C,) the class every class becomes in the left/right mirror image, by majority over training garments.

    Used at inference to average the network's output over the garment and its
    mirror image.  A class is -1 (left out of the average) unless every training
    garment that shows it mirrored agrees on its image: a many-panel skirt's panel k
    mirrors to another number, which depends on the panel count.  (In the corpus
    those garments give no mirror map at all: their mirrored centroids land in
    other panels too often, see :func:`mirror_class_map`.)
    """
    votes = np.zeros((n_classes, n_classes))
    seen = set()
    for s in samples:
        if s.mirror_map is None or s.name in seen:
            continue
        seen.add(s.name)
        present = np.unique(s.labels)
        votes[present, s.mirror_map[present]] += 1
    total = votes.sum(axis=1)
    return np.where((total > 0) & (votes.max(axis=1) == total), votes.argmax(axis=1), -1)


def category_loop_counts(items) -> dict[str, list[int]]:
    """Major boundary loop counts seen per category in the training garments (skirt 2, pants 3, tops 4...)."""
    from garment_studio.segment.features import major_boundary_loops

    out: dict[str, set] = {}
    for item in items:
        g = item.load(labels=False)
        out.setdefault(item.category, set()).add(major_boundary_loops(g.vertices, g.faces))
    return {c: sorted(v) for c, v in sorted(out.items())}


def check_split(items) -> None:
    """Raise if a design seed appears in both the train and the test split."""
    sides: dict[str, set] = {}
    for item in items:
        if item.split:
            sides.setdefault(item.design, set()).add(item.split)
    both = sorted(d for d, s in sides.items() if len(s) > 1)
    if both:
        raise ValueError(f"designs in both train and test splits: {', '.join(both)}")


def stretch_height(garment: Garment, factor: float) -> Garment:
    """The garment scaled by ``factor`` along its up axis, labels kept."""
    return warp_proportions(garment, 0.5, factor, factor)


def warp_proportions(garment: Garment, pivot: float, below: float, above: float, width: float = 1.0) -> Garment:
    """The garment with other proportions, labels kept.

    Heights along the up axis are scaled by ``below`` under the plane at
    ``pivot`` (a share of the garment's height, from its lowest point) and by
    ``above`` over it, continuously; the horizontal directions are scaled by
    ``width`` about the centre.  A longer lower half turns a t-shirt into a
    tunic or a knee skirt into a maxi skirt: design variation that the corpus's
    few designs do not show.
    """
    up = np.asarray(garment.up, dtype=np.float64)
    V = np.asarray(garment.vertices, dtype=np.float64)
    centre = V.mean(axis=0)
    h = (V - centre) @ up
    flat = V - centre - np.outer(h, up)
    lo, hi = float(h.min()), float(h.max())
    h0 = lo + pivot * (hi - lo)
    warped = h0 + np.where(h < h0, below, above) * (h - h0)
    return garment.replace(vertices=centre + width * flat + np.outer(warped, up))


def _with_classes(garment: Garment, classes: list[str]):
    """The garment labelled with class indices, and its mirror class map (see :func:`mirror_class_map`)."""
    labels = class_labels(garment, classes)
    return garment.with_labels(labels, classes), mirror_class_map(garment, labels, len(classes))


def make_synthetic_samples(garment: Garment, name: str, category: str, classes: list[str], cfg: TrainConfig):
    """Training variants of a garment assembled from a specification: decimated, and remeshed like a scan."""
    from garment_studio.segment.features import face_graph_features
    from garment_studio.segment.remesh import RemeshError, decimate, remesh

    g, mirror = _with_classes(garment, classes)
    variants = []
    for n in cfg.synthetic_densities:
        try:
            variants += [decimate(g, n) if n < g.n_faces else g, remesh(g, n / g.n_faces)]
        except RemeshError:
            variants += [g]
    return [Sample(name, category, face_graph_features(v), np.asarray(v.labels), mirror) for v in variants]


def _synthetic_samples_of(job):
    """(samples, None), or ([], the reason) for a specification that cannot be sewn."""
    from garment_studio.pattern.spec import SpecError

    item, classes, cfg = job
    try:
        return make_synthetic_samples(item.load(), item.name, item.category, classes, cfg), None
    except SpecError as exc:
        return [], str(exc)


def prepare_synthetic(items, cfg: TrainConfig | None = None, classes=None, log=print, workers: int = 2) -> list[Sample]:
    """Training samples of garments assembled from specifications (:func:`segment.synthetic.spec_garments`).

    Assembling takes a few seconds a garment, so ``workers`` processes share
    the work (spawned, not forked: the caller may hold torch's threads).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from garment_studio.pattern.labels import canonical_labels

    cfg = cfg or TrainConfig()
    jobs = [(item, list(classes or canonical_labels()), cfg) for item in items]
    t0 = time.perf_counter()
    samples: list[Sample] = []
    with ProcessPoolExecutor(max(1, workers), mp_context=multiprocessing.get_context("spawn")) as pool:
        for i, (made, problem) in enumerate(pool.map(_synthetic_samples_of, jobs)):
            samples += made
            if problem:
                log(f"skipped: {problem}")
            if (i + 1) % 10 == 0 or i + 1 == len(jobs):
                log(f"assembled {i + 1}/{len(jobs)} garments from specifications, {time.perf_counter() - t0:.0f} s")
    return samples


def make_samples(garment: Garment, name: str, category: str, classes: list[str], cfg: TrainConfig):
    """The remeshed training variants of one labelled garment."""
    from garment_studio.segment.features import face_graph_features
    from garment_studio.segment.remesh import RemeshError, decimate, remesh

    g, mirror = _with_classes(garment, classes)
    variants = []
    try:
        variants += [decimate(g, n) for n in cfg.densities if n < g.n_faces]
        variants += [remesh(g, n / g.n_faces) for n in cfg.remesh_densities]
    except RemeshError:
        # libigl's decimation cannot handle every mesh; train on the original then.
        variants += [g]
    if not variants:
        variants = [g]
    # Proportions vary between designs far more than the corpus shows (a tunic is a
    # t-shirt 1.5x as long; tiers and yokes sit at other heights): shorter and longer
    # copies of the middle variant, features recomputed (they are not linear in height).
    base = variants[len(variants) // 2]
    variants += [stretch_height(base, k) for k in cfg.height_scales]
    # The warps take turns over the density variants, so each density sees some.
    sources = variants[: max(1, len(variants) - len(cfg.height_scales))]
    variants += [warp_proportions(sources[i % len(sources)], *w) for i, w in enumerate(cfg.proportion_warps)]
    return [Sample(name, category, face_graph_features(v), np.asarray(v.labels), mirror) for v in variants]


def train(
    items, out_path, cfg: TrainConfig | None = None, log=print, classes=None, synthetic=(), synthetic_seconds=0.0
):
    """Train on corpus garments ``items`` and save the model and its card.

    ``synthetic`` are the samples of extra garments assembled from
    specifications (:func:`prepare_synthetic`, made with the same ``classes``):
    each epoch sees every corpus garment and ``cfg.synthetic_per_epoch`` of them;
    ``synthetic_seconds``, the time their preparation took, goes on the card.

    A generator: yields a dict of progress (epoch, loss, accuracy, lr, seconds)
    after every epoch and returns the card.  Stops at ``cfg.epochs`` or when
    ``cfg.minutes`` is spent.
    """
    import torch

    from garment_studio.pattern.labels import canonical_labels
    from garment_studio.segment.features import FEATURE_VERSION, major_boundary_loops, transform_graph
    from garment_studio.segment.model import ModelConfig, SegmentationNet, graph_to_batch, losses
    from garment_studio.segment.shipped import save_model

    cfg = cfg or TrainConfig()
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    classes = list(classes or canonical_labels())
    items = list(items)
    check_split(items)
    t0 = time.perf_counter()
    samples: list[Sample] = []
    category_classes: dict[str, set] = {}
    category_loops: dict[str, set] = {}
    for i, item in enumerate(items):
        g = item.load()
        made = make_samples(g, item.name, item.category, classes, cfg)
        samples += made
        category_classes.setdefault(item.category, set()).update(np.unique(made[0].labels).tolist())
        category_loops.setdefault(item.category, set()).add(major_boundary_loops(g.vertices, g.faces))
        log(f"prepared {item.name} ({i + 1}/{len(items)}): {len(made)} variants, {time.perf_counter() - t0:.0f} s")
    synthetic = list(synthetic)
    samples += synthetic
    for s in synthetic:
        category_classes.setdefault(s.category, set()).update(np.unique(s.labels).tolist())
    prep_seconds = time.perf_counter() - t0
    by_garment: dict[str, list[Sample]] = {}
    for s in samples:
        by_garment.setdefault(s.name, []).append(s)

    categories = sorted(category_classes)
    class_masks = {}
    for cat, present in category_classes.items():
        mask = torch.zeros(len(classes), dtype=torch.bool)
        mask[sorted(present)] = True
        class_masks[cat] = mask
    mcfg = ModelConfig(n_classes=len(classes), n_categories=len(categories), **cfg.model)
    net = SegmentationNet(mcfg)
    net.set_normalisation(
        torch.from_numpy(np.concatenate([s.graph.node for s in samples])),
        torch.from_numpy(np.concatenate([s.graph.edge for s in samples])),
    )
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, betas=(0.99, 0.999))
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(opt, mode="min", factor=0.5, patience=8, min_lr=1e-6)
    history = []
    t_train = time.perf_counter()

    def make_card():
        return {
            "format": "garment-studio-segmentation",
            "feature_version": FEATURE_VERSION,
            "classes": classes,
            "model": mcfg.to_dict(),
            "categories": categories,
            "category_classes": {c: sorted(classes[i] for i in v) for c, v in sorted(category_classes.items())},
            "category_loops": {c: sorted(v) for c, v in sorted(category_loops.items())},
            "mirror_classes": [classes[k] if k >= 0 else None for k in majority_mirror_map(samples, len(classes))],
            "training": {
                "garments": [it.name for it in items],
                "specification_garments": len({s.name for s in synthetic}),
                "designs": sorted({it.design for it in items}),
                "epochs": len(history),
                "train_seconds": round(time.perf_counter() - t_train, 1),
                "prepare_seconds": round(prep_seconds + synthetic_seconds, 1),
                "final_train_accuracy": history[-1]["accuracy"] if history else None,
                "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in cfg.__dict__.items()},
            },
        }

    real = sorted({it.name for it in items})
    extra = sorted({s.name for s in synthetic})
    for epoch in range(1, cfg.epochs + 1):
        net.train()
        tot_loss = tot_ce = correct = count = 0.0
        real_loss = []
        names = real + list(rng.choice(extra, min(len(extra), cfg.synthetic_per_epoch), replace=False) if extra else [])
        for gi in rng.permutation(len(names)):
            options = by_garment[names[gi]]
            s = options[rng.integers(len(options))]
            mirror = s.mirror_map is not None and rng.random() < 0.5
            angle = np.deg2rad(rng.uniform(-cfg.max_rotation_deg, cfg.max_rotation_deg))
            graph = transform_graph(s.graph, angle, mirror)
            labels = s.mirror_map[s.labels] if mirror else s.labels
            batch = graph_to_batch(graph, labels)
            batch["class_mask"] = class_masks[s.category]
            logits, z = net(batch)
            ce, sc = losses(logits, z, batch, cfg.coherence_weight)
            cat_logits = net.face_category_logits(z)
            cat_target = torch.full((len(cat_logits),), categories.index(s.category), dtype=torch.int64)
            cat_ce = torch.nn.functional.cross_entropy(cat_logits, cat_target)
            loss = ce + cfg.coherence_weight * sc + cfg.category_weight * cat_ce
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            tot_loss += float(loss.detach())
            if gi < len(real):  # names lists the corpus garments first
                real_loss.append(float(loss.detach()))
            tot_ce += float(ce.detach())
            masked = logits.detach().masked_fill(~batch["class_mask"][None, :], -1e4)
            correct += float((masked.argmax(1) == batch["labels"]).float().mean())
            count += 1
        mean_loss = tot_loss / count
        # The schedule follows the corpus garments' loss: the same garments every
        # epoch, where the assembled ones are a different draw each time.
        sched.step(sum(real_loss) / len(real_loss) if real_loss else mean_loss)
        elapsed = time.perf_counter() - t_train
        row = {
            "epoch": epoch,
            "loss": mean_loss,
            "ce": tot_ce / count,
            "accuracy": correct / count,
            "lr": opt.param_groups[0]["lr"],
            "seconds": elapsed,
        }
        history.append(row)
        if epoch % 20 == 0:  # a usable model exists even if training is stopped early
            save_model(net, make_card(), out_path)
        yield row
        if elapsed > cfg.minutes * 60:
            log(f"time budget of {cfg.minutes} min reached after epoch {epoch}")
            break

    card = make_card()
    save_model(net, card, out_path)
    save_curve(history, Path(out_path).with_suffix(".png"))
    Path(out_path).with_suffix(".history.json").write_text(json.dumps(history))
    return card


def save_curve(history, path) -> None:
    """Loss and accuracy per epoch as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    ep = [h["epoch"] for h in history]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].plot(ep, [h["loss"] for h in history], label="loss")
    ax[0].plot(ep, [h["ce"] for h in history], label="cross-entropy")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("epoch")
    ax[0].legend()
    ax[1].plot(ep, [100 * h["accuracy"] for h in history])
    ax[1].set_xlabel("epoch")
    ax[1].set_ylabel("train face accuracy (%)")
    ax[1].set_ylim(max(0, min(100 * h["accuracy"] for h in history) - 1), 100)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)

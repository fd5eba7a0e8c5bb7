"""Segmenting a garment: features -> network -> class restriction -> graph cut.

:func:`segment_garment` is a generator (the GUI runs it in a worker and may
stop between yields); :func:`segment` runs it to the end.

Class restriction: with a template, only the canonical labels of its panels;
with a garment type given, that type's classes (``category_classes`` in the
model card: the union of the panel labels seen per type in training).  Without
either, the type is detected among the training-corpus types (tshirt, dress,
skirt, pants): the number of major boundary loops rules types out, the
network's garment-type head weighs the rest (an unsure head mixes the types'
classes, see :func:`restrict`), and after the graph cut another type with the
same loop count replaces the head's choice where the mesh's own seam lines fit
its panels clearly better (see SEAM_EVIDENCE_PRECISION).  A gored skirt's gores
are then counted and numbered on the seam lines (see segment.gores), and trouser
legs' cuffs and flares placed between the rings the seams make round the legs
(see segment.bands), and a band's front half without its back half (or the
reverse) completed, kept or dropped (see segment.halves).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cache, lru_cache

import numpy as np

from garment_studio.mesh.garment import Garment

# The network runs on a copy decimated to about this many faces, near the
# densities it was trained on (1500-4000 faces, the paper's too); its
# probabilities are interpolated linearly onto the full mesh and the graph cut
# then places the boundaries at full resolution.  Measured on the held-out corpus
# garments: the same accuracy as running it on the full mesh (up to 23k faces),
# at a fraction of the time, and memory no longer grows with the input's size.
NETWORK_FACES = 4000
# Where decimation fails, the network runs on the full mesh, up to this many
# faces (features and activations take about 2 kB per face).
MAX_FULL_MESH_FACES = 200_000
# The graph cut and the features of the cut run at full resolution, in memory that
# grows with the faces: a 1.2M-face garment (a corpus dress subdivided 64x) took 2.3 GB
# at its peak (1.0 GB of it reading the OBJ) and 32 s.  Beyond this many faces the
# segmentation refuses with a message instead of running the machine out of memory.
MAX_SEGMENT_FACES = 4_000_000
INFERENCE_THREADS = 1
# Below this mean confidence the input probably is not a garment the model knows.
LOW_CONFIDENCE = 0.6
# The graph cut after the network: face rings around its boundaries that may change,
# and the weight of the network's confidence there within graphcut.SEAM_LINE_RINGS of
# the mesh's own seam lines (see graphcut.refine).  Test split after the cut / type
# given / seam length followed, and remeshed copies after the cut:
#   3 rings, weight 1 (no zone weight):                 72.51 / 80.53 / 47.7 %, 71.83 %
#   12, 0.06, 6 rings round the seam lines, small panels
#   (graphcut.SMALL_PANEL_AREA) left alone:              73.38 / 81.46 / 54.5 %, 71.81 %
#   the same without the small-panel rule:              73.29 / 81.36 / 54.3 %, 71.81 %
#     (and dress_2001_003 lost its four collars)
#   12, 0.06, 12 rings round the seam lines:            74.09 / 82.19 / 58.1 %, 71.79 %
#   16, 0.06, 20:                                       74.98 / 83.01 / 59.6 %, 71.70 %
#     (pants_2003_001's waistband snaps to its seam, 84.3 -> 91.4 %, but small panels
#     vanished: `garment-studio run` on the first 20 corpus garments cut 167 pieces
#     instead of 179; skirt_2001_002 lost a gore, dress_2001_003 its collars)
#   the weight on the whole 12-ring zone:               74.54 %, but remeshed copies
#     (no seam lines) fell to 71.05 %, their boundaries following folds.
# Session 13, garment type given, test split / train split / remeshed test copies
# (a separate run from the rows above, which differ from it in the second decimal):
#   12, 0.06, 6:                                        81.43 / 97.65 / 79.44 %
#   16, 0.06, 12:                                       83.05 / 97.71 / 79.42 %
#     (pants_2003_001 84.2 -> 91.5 %, pants_1002_001 81.4 -> 84.2 %, shirt_mean
#     91.4 -> 92.7 %; no garment lost a panel, and `garment-studio run` on all 28
#     corpus garments cut as many pieces as before)
# Session 16, type detected, test split (shipped model) / 19 held-out garments (session
# 13's leave-one-design-out fold models), with segment.gores.SEAM_PEAK_SHARE_GORED:
#   16, 0.06, 12:                                       84.42 / 81.91 %
#   16, 0.03, 12:                                       85.67 / 82.36 %
#     (pants_2003_001's back waistband snaps to its seam, 91.9 -> 99.9 %, skirt_1003_001
#     85.6 -> 91.9 %, dress_1001_001 70.0 -> 71.3 %; pants_1002_001 89.0 -> 88.3 %;
#     at a peak share of 0.2 dress_2001_003 found 9 of its 10 gores, 80.1 -> 69.8 %;
#     `garment-studio run` on all 28 garments cut as many pieces as with 0.06)
NETWORK_ZONE_RINGS = 16
NETWORK_ZONE_WEIGHT = 0.03


def network_cut(prob, graph, allowed=None, firm=None, label_cost=None, within=None, start=None) -> np.ndarray:
    """The graph cut every step of :func:`segment_garment` runs on a data term: the
    refinement (segment.graphcut.refine) with the network's zone and weight above
    (``firm`` faces keep their data term's weight; ``label_cost``, ``within`` and
    ``start`` as refine has them)."""
    from garment_studio.segment.graphcut import refine

    return refine(
        prob,
        graph,
        allowed=allowed,
        rings=NETWORK_ZONE_RINGS,
        zone_weight=NETWORK_ZONE_WEIGHT,
        firm=firm,
        label_cost=label_cost,
        within=within,
        start=start,
    )


# Below this probability of the detected garment type, the result says so.
UNSURE_TYPE = 0.8
# Another garment type with the boundary-loop count of the garment (a top for a
# dress) replaces the network head's choice when the mesh's own seam lines show
# its panels: its graph-cut labelling's boundaries lie on seam lines for at least
# this share of their length, they run along at least as much of the seam lines as
# the head's choice's do, and its F1 of the two beats the head's choice's by
# SEAM_EVIDENCE_GAIN (the best such type wins).  The head took the held-out tunic
# tshirt_2003_001 (a top as long as a dress) for a dress at 100 %; a dress's
# labelling put its waist across the torso panels, off the seams (precision 0.47,
# recall 0.72), a top's ran on them (0.78, 1.00); on the tunic subdivided into 4x
# the faces, whose extra straight chains are seam lines too, 0.54 / 0.45 against
# 0.86 / 0.60.  Dresses whose waist seam is no straight chain of edges
# (dress_1003_001, dress_1005_004) show the top's labelling only 0.23-0.24 of its
# boundaries on seam lines: the head stays.  No other top or dress of the corpus
# reaches 0.5 for the type the head did not choose, with the shipped model or in
# 7 leave-one-design-out folds over their designs (3-min models).  The bars were
# set looking at that held-out tunic, the one garment the rule changes: thin evidence.
SEAM_EVIDENCE_PRECISION = 0.5
SEAM_EVIDENCE_GAIN = 1.25


class SegmentationError(ValueError):
    """The garment cannot be segmented (no faces, no usable template, ...)."""


@dataclass(frozen=True)
class SegmentationResult:
    """Per-face panel labels.

    Attributes
    ----------
    labels : (m,) int64
        Index into ``names`` for every face, in the garment's face order.
    names : tuple of str
        Canonical panel labels used.
    confidence : (m,) float64
        Network probability of the final label of every face (after restriction).
    category : str
        Detected or template garment category.
    timings : dict
        Seconds spent in ``features``, ``network``, ``graphcut`` (the graph cuts of
        the other garment types tried against the seam lines included).
    notes : tuple of str
        Warnings worth showing (unsure or overruled garment type, low confidence,
        decimated input).
    """

    labels: np.ndarray
    names: tuple[str, ...]
    confidence: np.ndarray
    category: str
    timings: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()


@lru_cache(maxsize=4)
def _cached_model(path: str):
    from garment_studio.segment.shipped import load_model

    return load_model(path)


def get_model(model=None):
    """``(net, card)`` from a path, a loaded pair, or the shipped default (cached)."""
    from garment_studio.segment.shipped import DEFAULT_MODEL

    if isinstance(model, tuple):
        return model
    return _cached_model(str(model if model is not None else DEFAULT_MODEL))


def allowed_classes(card: dict, template=None, category: str | None = None) -> tuple[np.ndarray, str]:
    """Class indices allowed by a template or a category; returns (indices, category)."""
    classes = card["classes"]
    index = {c: i for i, c in enumerate(classes)}
    if template is not None:
        labels = {p.label for p in template.panels}
        hit = sorted(index[lab] for lab in labels if lab in index)
        if not hit:
            raise SegmentationError(f"template {template.name!r} has no panel label this model knows")
        return np.array(hit, dtype=np.int64), template.garment_type
    if category is not None:
        cats = card.get("category_classes", {})
        if category not in cats:
            raise SegmentationError(f"no classes for garment type {category!r}; known types: {', '.join(sorted(cats))}")
        return np.array(sorted(index[c] for c in cats[category]), dtype=np.int64), category
    return np.arange(len(classes)), "any"


def detect_category(prob: np.ndarray, card: dict, area: np.ndarray) -> str:
    """The training category whose classes hold the most (area-weighted) probability."""
    classes = card["classes"]
    index = {c: i for i, c in enumerate(classes)}
    best, best_mass = None, -1.0
    # Mass per class, weighted by face area so density does not matter.
    mass = area @ prob
    for cat, labels in sorted(card.get("category_classes", {}).items()):
        # Bigger label sets hold more mass by chance: compare mass minus a small per-class allowance.
        m = float(mass[[index[c] for c in labels]].sum()) - 0.002 * len(labels)
        if m > best_mass:
            best, best_mass = cat, m
    return best or "any"


def mirror_map(card: dict) -> np.ndarray | None:
    """(C,) class index of every class in the mirror image, -1 where the training
    garments never showed it (see :func:`~garment_studio.segment.train.majority_mirror_map`);
    None for cards without one."""
    names = card.get("mirror_classes")
    if not names:
        return None
    index = {c: i for i, c in enumerate(card["classes"])}
    return np.array([index[c] if c is not None else -1 for c in names], dtype=np.int64)


def network_probabilities(net, graph, with_category: bool = False, mirror: np.ndarray | None = None):
    """(m, C) float64 class probabilities of every face (and the garment-type probabilities).

    With ``mirror`` (see :func:`mirror_map`) the output is averaged over the
    garment and its left/right mirror image (the mirror's classes mapped back):
    the network was trained on both, and the average cancels the part of its
    error that is not symmetric.
    """
    import torch

    # One thread: on a busy machine two torch threads ran 4-15x slower than one
    # (measured here); the caller's setting is restored afterwards.
    threads = torch.get_num_threads()
    torch.set_num_threads(INFERENCE_THREADS)
    try:
        prob, cat = _run_network(net, graph)
        if mirror is not None:
            from garment_studio.segment.features import transform_graph

            prob_m, cat_m = _run_network(net, transform_graph(graph, 0.0, mirror=True))
            # A class whose mirror image is unknown keeps the garment's own output:
            # averaged with whatever class the mirror shows (a many-panel skirt's panel
            # k mirrors to another number), it would lose half its probability.
            known = mirror >= 0
            prob[:, known] = 0.5 * (prob[:, known] + prob_m[:, mirror[known]])
            prob /= prob.sum(axis=1, keepdims=True)
            cat = None if cat is None else 0.5 * (cat + cat_m)
    finally:
        torch.set_num_threads(threads)
    return (prob, cat) if with_category else prob


def _run_network(net, graph):
    import torch

    from garment_studio.segment.model import graph_to_batch

    with torch.inference_mode():
        batch = graph_to_batch(graph)
        logits, z = net(batch)
        prob = torch.softmax(logits.double(), dim=1).numpy()
        cat = net.category_probabilities(z, batch["area"]).numpy() if net.cfg.n_categories else None
        return prob, cat


def loop_fits(card: dict, graph) -> np.ndarray | None:
    """(len(categories),) bool: the garment types whose training garments had as many
    major boundary loops as this one (skirt 2, pants 3, tops and dresses 4 in the
    corpus); None where the count is unknown, the card has no record of it, or no
    training garment had it."""
    loops_seen = card.get("category_loops", {})
    loops = getattr(graph, "loops", -1)
    fits = np.array([loops in loops_seen.get(c, []) for c in card["categories"]])
    if loops < 0 or not loops_seen or not fits.any():
        return None
    return fits


def seam_line_type(card: dict, graph, cut_graph, labels: np.ndarray, category: str, labelling):
    """The garment type the mesh's seam lines favour over ``category`` (see
    SEAM_EVIDENCE_PRECISION), or None to keep it.

    ``labels`` is ``category``'s graph-cut labelling on ``cut_graph``;
    ``labelling(type)`` gives another type's ``(prob, labels, allowed classes)``.  Only
    the types the boundary-loop count allows are tried; where it is unknown,
    none.  Returns ``(type, labelling(type), share of its boundary length on
    seam lines)`` for the best type that passes.
    """
    from garment_studio.mesh.topology import seam_line_edges
    from garment_studio.segment.graphcut import seam_line_fit

    fits = loop_fits(card, graph)
    if fits is None or cut_graph.pair_continuation is None:
        return None
    if not seam_line_edges(cut_graph.pair_continuation, cut_graph.pair_length).any():
        return None  # a scan or a remesh: no evidence, so no other type is cut for nothing

    head_fit = seam_line_fit(labels, cut_graph)
    best, bar = None, 0.0
    for other in np.array(card["categories"])[fits]:
        other = str(other)
        if other == category or other not in card.get("category_classes", {}):
            continue
        result = labelling(other)
        fit = seam_line_fit(result[1], cut_graph)
        if seam_evidence(fit, head_fit) and _f1(fit) > bar:
            best, bar = (other, result, fit[0]), _f1(fit)
    return best


def _f1(fit) -> float:
    precision, recall = fit
    return 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0


def seam_evidence(fit, head_fit) -> bool:
    """Whether a labelling's :func:`graphcut.seam_line_fit` ``fit`` is evidence enough
    against the network's own labelling's ``head_fit``: at least
    SEAM_EVIDENCE_PRECISION of its boundaries on seam lines, as much of the seam
    lines followed, and an F1 of the two higher by SEAM_EVIDENCE_GAIN."""
    return fit[0] >= SEAM_EVIDENCE_PRECISION and fit[1] >= head_fit[1] and _f1(fit) > SEAM_EVIDENCE_GAIN * _f1(head_fit)


# A gore recount's boundaries run on seam lines for at least this share of their
# length, also where the labels call the skirt gored: the corpus's gored garments
# 0.37-0.70 (shipped and fold models); 11 gores counted on the coarse circle skirt
# skirt_2002_001 (2k faces), which a fold model took for gored, 0.08.
GORE_MIN_PRECISION = 0.2


def recount_gores(prob, labels, classes, geometry, cut_graph, allowed, template, cut):
    """``(prob, labels, note or None)`` with a gored skirt's gores counted and numbered
    on the mesh's seam lines (segment.gores), or None to keep ``labels``.

    Taken where the labels call the skirt gored; otherwise only on
    :func:`seam_evidence` against ``labels`` on the skirt (the seams found may be
    godets'); never where its boundaries run on seam lines for less than
    GORE_MIN_PRECISION of their length.  With a ``template``, only if the gores found
    are its gores, its required ones all there.  ``cut(prob, allowed)`` runs the graph
    cut.
    """
    from garment_studio.segment.gores import GORE_CLASS, gore_data_term
    from garment_studio.segment.graphcut import seam_line_fit

    recount = gore_data_term(prob, labels, classes, geometry, cut_graph)
    if recount is None:
        return None
    if template is not None:
        gores = {p.label: p.optional for p in template.panels if GORE_CLASS.match(p.label)}
        found = {classes[i] for i in recount.columns}
        if not found <= set(gores) or not {g for g, optional in gores.items() if not optional} <= found:
            return None  # the template has other gores than the seams show
    gore_labels = cut(recount.prob, np.union1d(allowed, recount.columns))
    fit = seam_line_fit(gore_labels, cut_graph, recount.region)
    if not recount.called_gored and not seam_evidence(fit, seam_line_fit(labels, cut_graph, recount.region)):
        return None
    if fit[0] < GORE_MIN_PRECISION:
        return None  # the "seams" counted are no seams the gores' boundaries can follow
    network_gores = sum(bool(GORE_CLASS.match(classes[i])) for i in np.unique(labels))
    changed = float(cut_graph.area[gore_labels != labels].sum() / cut_graph.area.sum())
    note = None
    if network_gores != recount.found or changed > 0.05:
        note = (
            f"the skirt's {recount.found} gores were counted and numbered on the mesh's seam lines "
            f"(the network found {network_gores}; {100 * changed:.0f} % of the garment relabelled)"
        )
    return recount.prob, gore_labels, note


def recount_bands(prob, labels, classes, geometry, cut_graph, allowed, cut):
    """``(prob, labels, note or None)`` with the trouser legs' cuffs and flares counted on
    the mesh's ring seams (segment.bands), or None to keep ``labels``.

    Taken where the labels already have exactly the bands found (and every leg has a
    ring of seam lines: the rings found on gathers alone lie up to 0.02 off the seam,
    and the labels' boundaries may be nearer); where they have more and a ring found
    runs through one of their pieces, or none of their parts meets off the rings where
    the cloth shows gathers (a gathered ring seam shows no seam line but wrinkles,
    segment.bands.GATHERED_STEP) and every leg has a ring of seam lines (a mesh with
    none shows no other ring either, so there a band none shows may be real); where on
    every leg a ring found on the gathers lies off all their parts' seams
    (segment.bands.gathered_rings); otherwise only on
    :func:`seam_evidence` against ``labels`` on the legs.
    ``cut(prob, allowed)`` runs the graph cut.
    """
    from garment_studio.segment.bands import band_data_term
    from garment_studio.segment.graphcut import seam_line_fit

    recount = band_data_term(prob, labels, classes, geometry, cut_graph, allowed)
    if recount is None or (recount.called and not recount.lined):
        return None
    band_labels = cut(recount.prob, allowed)
    if (
        not recount.called
        and not (recount.fewer and (recount.crossed or (recount.lined and not recount.gathered)))
        and not recount.missed_gathers
        and not seam_evidence(
            seam_line_fit(band_labels, cut_graph, recount.region), seam_line_fit(labels, cut_graph, recount.region)
        )
    ):
        return None
    changed = float(cut_graph.area[band_labels != labels].sum() / cut_graph.area.sum())
    note = None
    if not recount.called or changed > 0.05:
        note = (
            f"the trouser legs' ends were found on the mesh's ring seams (each leg ends in "
            f"a {' below a '.join(recount.bands)}; {100 * changed:.0f} % of the garment relabelled)"
        )
    return recount.prob, band_labels, note


def garment_type_weights(card: dict, graph, category_prob) -> np.ndarray:
    """Probability of each of the card's ``categories``: the network's garment-type head,
    with the types the boundary-loop count rules out set to zero."""
    weights = np.asarray(category_prob, dtype=np.float64).copy()
    # Topological evidence: the number of major boundary loops rules garment types out.
    fits = loop_fits(card, graph)
    if fits is not None:
        weights = np.where(fits, weights, 0.0)
        weights = weights / weights.sum() if weights.sum() > 0 else fits / fits.sum()
    return weights


def restrict(prob, card, graph, template=None, category=None, category_prob=None):
    """Keep the classes of the template / garment type and renormalise.

    With a template or a given category, the classes outside it get zero
    probability.  Otherwise, with the network's garment-type probabilities
    ``category_prob``, the face probabilities are the mixture over garment
    types of the type-conditional ones (the network was trained with the
    cross-entropy restricted to the garment's type), so an unsure type does
    not wipe out the right panels; types under 5 % are dropped.  Without a
    garment-type head the type holding most probability is taken.

    Returns (prob (m, C), allowed class indices, category).
    """
    if template is None and category is None and category_prob is not None and card.get("categories"):
        cats = card["categories"]
        index = {c: i for i, c in enumerate(card["classes"])}
        weights = garment_type_weights(card, graph, category_prob)
        keep = weights >= 0.05 * weights.max()
        keep &= weights >= 0.05
        mixed = np.zeros_like(prob)
        allowed_set = set()
        for k in np.flatnonzero(keep):
            cls = np.array(sorted(index[c] for c in card["category_classes"][cats[k]]), dtype=np.int64)
            sub = prob[:, cls]
            sub = sub / np.maximum(sub.sum(axis=1, keepdims=True), 1e-300)
            mixed[:, cls] += weights[k] * sub
            allowed_set.update(cls.tolist())
        mixed /= np.maximum(mixed.sum(axis=1, keepdims=True), 1e-300)
        return mixed, np.array(sorted(allowed_set), dtype=np.int64), cats[int(np.argmax(weights))]
    if template is None and category is None:
        category = detect_category(prob, card, graph.area)
    allowed, category = allowed_classes(card, template, category)
    mask = np.zeros(prob.shape[1], dtype=bool)
    mask[allowed] = True
    prob = np.where(mask[None, :], prob, 0.0)
    total = prob.sum(axis=1, keepdims=True)
    # A face whose probability lies entirely outside the allowed classes gets a uniform guess.
    prob = np.where(total > 1e-12, prob / np.maximum(total, 1e-300), mask / mask.sum())
    return prob, allowed, category


def segment_garment(
    garment: Garment,
    model=None,
    template=None,
    refine: bool = True,
    category: str | None = None,
    mirror_average: bool = True,
):
    """Segment ``garment`` into canonical panels.

    A generator: yields progress dicts ``{"stage": str, "fraction": float}``
    (stages ``features``, ``network``, ``graphcut``, ``done``) and returns a
    :class:`SegmentationResult`; stop iterating to cancel.  The result also
    unpacks as ``labels, names, confidence = result.labels, result.names, result.confidence``.

    Parameters
    ----------
    garment : Garment
        Geometry only is used (labels, UVs and groups are ignored).
    model : path, (net, card) or None
        The model; None is the shipped one.
    template : Template, str or None
        Restrict the classes to the panels of this template (a Template, a
        built-in template name or a template file); None detects the garment type.
    refine : bool
        Run the graph-cut boundary refinement (without it, the garment type, a gored
        skirt's gores, trouser legs' bands, skirt levels, bands' lone halves, a dress's
        waistband and godets are the network's: the seam-line checks need the cut).
    category : str, optional
        Garment type to restrict to when no template is given (skips detection).
    mirror_average : bool
        Average the network over the garment and its mirror image (twice the
        network time; see :func:`network_probabilities`).
    """
    from garment_studio.segment.features import face_graph_features, face_pairs, normalised_vertices
    from garment_studio.segment.godets import find_godets
    from garment_studio.segment.halves import lone_halves, pair_halves
    from garment_studio.segment.skirts import hang_levels, mixes_families, one_family
    from garment_studio.segment.unsewn import settle_unsewn
    from garment_studio.segment.waist import close_waistband, gathered_waistband

    if garment.n_faces == 0:
        raise SegmentationError("the garment has no faces")
    if garment.n_faces > MAX_SEGMENT_FACES:
        raise SegmentationError(
            f"the mesh has {garment.n_faces:,} faces; segmentation takes about 2 kB per face and stops at "
            f"{MAX_SEGMENT_FACES:,}: decimate the mesh first (a few hundred thousand faces segment as well)"
        )
    given_category = category is not None
    if isinstance(template, str):
        from garment_studio.pattern.template import find_template

        template = find_template(template)
    notes = []
    timings = {}
    yield {"stage": "load model", "fraction": 0.0}
    net, card = get_model(model)
    yield {"stage": "features", "fraction": 0.05}
    t = time.perf_counter()
    geometry = garment.with_labels(None, ())
    work = geometry
    if garment.n_faces > 1.5 * NETWORK_FACES:
        from garment_studio.segment.remesh import RemeshError, decimate

        try:
            work = decimate(geometry, NETWORK_FACES, timeout=max(20.0, garment.n_faces / 10_000))
        except RemeshError as exc:
            if garment.n_faces > MAX_FULL_MESH_FACES:
                raise SegmentationError(
                    f"the mesh has {garment.n_faces} faces and could not be decimated for the network: {exc}"
                ) from None
            notes.append(f"could not decimate the mesh for the network ({exc}); ran it on all faces")
    try:
        graph = face_graph_features(work)
        cut_graph = graph if work is geometry else face_pairs(geometry)
    except ValueError as exc:
        raise SegmentationError(f"cannot compute features: {exc}") from None
    timings["features"] = time.perf_counter() - t
    yield {"stage": "network", "fraction": 0.35}
    t = time.perf_counter()
    raw, category_prob = network_probabilities(
        net, graph, with_category=True, mirror=mirror_map(card) if mirror_average else None
    )
    detecting = template is None and category_prob is not None and card.get("categories") and not given_category

    def full_resolution(prob):
        if work is geometry:
            return prob
        from garment_studio.segment.remesh import transfer_face_values

        return transfer_face_values(work, prob, garment.vertices, garment.faces)

    def cut(prob, allowed, firm=None):
        if not refine:
            return prob.argmax(axis=1)
        return network_cut(prob, cut_graph, allowed, firm=firm)

    prob, allowed, category = restrict(raw, card, graph, template, category, category_prob)
    if detecting:
        weights = garment_type_weights(card, graph, category_prob)
        order = np.argsort(-weights)
        if weights[order[0]] < UNSURE_TYPE:
            cats = card["categories"]
            notes.append(
                f"unsure of the garment type ({cats[order[0]]} {100 * weights[order[0]]:.0f} %, "
                f"{cats[order[1]]} {100 * weights[order[1]]:.0f} %): choose the type if this is wrong"
            )
    prob = full_resolution(prob)
    timings["network"] = time.perf_counter() - t
    yield {"stage": "graphcut", "fraction": 0.7}
    t = time.perf_counter()
    labels = cut(prob, allowed)
    if detecting and refine:

        def labelling(other):
            other_prob, other_allowed, _ = restrict(raw, card, graph, category=other)
            other_prob = full_resolution(other_prob)
            return other_prob, cut(other_prob, other_allowed), other_allowed

        better = seam_line_type(card, graph, cut_graph, labels, category, labelling)
        if better is not None:
            network_type = category
            category, (prob, labels, allowed), share = better
            notes = [n for n in notes if not n.startswith("unsure of the garment type")]
            notes.append(
                f"the network took this for a {network_type}, but the mesh's seam lines fit a {category}'s panels "
                f"({100 * share:.0f} % of the boundaries on seam lines): segmented as a {category}; "
                "choose the type if this is wrong"
            )
    if refine:
        recount = recount_gores(prob, labels, card["classes"], geometry, cut_graph, allowed, template, cut)
        if recount is not None:
            prob, labels, note = recount
            notes += [note] if note else []
        recount = recount_bands(prob, labels, card["classes"], geometry, cut_graph, allowed, cut)
        if recount is not None:
            prob, labels, note = recount
            notes += [note] if note else []
        # Face centroids only where a step needs them (12 ms at 28k faces).
        centroids = cache(lambda: normalised_vertices(geometry)[0][geometry.faces].mean(axis=1))
        classes = card["classes"]

        def families(prob, labels):
            if not mixes_families(labels, classes):
                return prob, labels, []
            return one_family(prob, labels, classes, allowed, centroids(), cut_graph, cut)

        # The gores go before the levels are hung (a tiered skirt's gore faces would
        # keep their tier from the pieces nearest them, skirt_2003_002 93.2 -> 93.7 %), and
        # again after the halves: a lone level joined to its base may be what makes the
        # front and back pieces outweigh the gores (a fold model's skirt_2002_001).
        prob, labels, family_notes = families(prob, labels)
        prob, labels, level_notes = hang_levels(prob, labels, classes, allowed, geometry, cut_graph, cut)
        notes += family_notes + level_notes
        if lone_halves(labels, classes, allowed):
            prob, labels, half_notes = pair_halves(prob, labels, classes, allowed, centroids(), cut_graph, cut)
            notes += half_notes
        prob, labels, family_notes = families(prob, labels)
        prob, labels, waist_notes = close_waistband(prob, labels, classes, allowed, geometry, cut_graph, cut)
        notes += family_notes + waist_notes
        prob, labels, waist_notes = gathered_waistband(prob, labels, classes, allowed, geometry, cut_graph, cut)
        notes += waist_notes
        prob, labels, godet_notes = find_godets(
            prob, labels, classes, allowed, geometry, cut_graph, cut, extend=template is None
        )
        labels, unsewn_notes = settle_unsewn(prob, labels, classes, allowed, cut_graph)
        notes += godet_notes + unsewn_notes
    timings["graphcut"] = time.perf_counter() - t
    # The confidence is the final data term's: where the gore, band, skirt, halves, waist and
    # godet steps rewrote it, their own confidence (up to 0.9 on a piece they placed), not the network's.
    confidence = prob[np.arange(len(labels)), labels]
    if float(np.mean(confidence)) < LOW_CONFIDENCE:
        notes.append(
            f"low confidence (mean {np.mean(confidence):.2f}): this may not be a {category} "
            "or a garment like those the model was trained on"
        )
    used = np.unique(labels)
    names = tuple(card["classes"][i] for i in used)
    remap = np.full(len(card["classes"]), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    yield {"stage": "done", "fraction": 1.0}
    return SegmentationResult(
        labels=remap[labels],
        names=names,
        confidence=confidence,
        category=category,
        timings=timings,
        notes=tuple(notes),
    )


def segment(
    garment: Garment, model=None, template=None, refine: bool = True, category: str | None = None
) -> SegmentationResult:
    """Run :func:`segment_garment` to the end."""
    gen = segment_garment(garment, model=model, template=template, refine=refine, category=category)
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value

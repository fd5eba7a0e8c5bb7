"""The app's one door into the core.

Every call the GUI makes into segmentation, PSG extraction, flattening,
metrics and export goes through this module, so a change in a core API
touches one place.  Capabilities that have not landed in the core yet are
reported by :func:`capabilities` with a reason; the GUI shows that state
instead of results.  Nothing here imports Qt.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from garment_studio.mesh.garment import Garment
from garment_studio.mesh.io import MESH_FORMATS, read_mesh
from garment_studio.mesh.topology import boundary_loops, extract_panel

WEIGHT_NAMES = ("w_boundary", "w_sym", "w_stretch", "w_rigid", "alpha", "beta")
TOGGLE_NAMES = (
    "boundary_straight",
    "boundary_curves",
    "inner_symmetry",
    "seam_symmetry",
    "mirror_pieces",
    "straighten_bent",
    "true_seams",
    "stretch_prior",
)
TOGGLE_LABELS = {
    "boundary_straight": "Boundary: straight lines",
    "boundary_curves": "Boundary: curves",
    "inner_symmetry": "Inner symmetry",
    "seam_symmetry": "Seam symmetry",
    "mirror_pieces": "Left and right pieces mirror images",
    "straighten_bent": "Straighten lines the drape bends",
    "true_seams": "True seam lines",
    "stretch_prior": "Stretch prior: cut stretched panels narrower",
}
# Not constraints: how the drape is read before flattening (a new preparation).
PREPARE_TOGGLES = ("true_seams", "stretch_prior")
# Off by default (see garment_studio.flatten.solver.Toggles.bent): right for a template
# that is the garment's own, wrong where a template calls a curved side straight.
TOGGLE_DEFAULTS = {name: name != "straighten_bent" for name in TOGGLE_NAMES}
# Paper, section 3.3: (w_boundary, w_sym, w_stretch, w_rigid) = (5, 5, 5, 1) and alpha = beta = 3 (eq. 12).
PAPER_WEIGHTS = {"w_boundary": 5.0, "w_sym": 5.0, "w_stretch": 5.0, "w_rigid": 1.0, "alpha": 3.0, "beta": 3.0}
WEIGHT_RANGES = {name: (0.0, 50.0) for name in WEIGHT_NAMES}


class NotAvailable(RuntimeError):
    """A core capability the app needs has not landed (or failed to import)."""


@dataclass(frozen=True)
class Progress:
    """A step of a long job: ``fraction`` in [0, 1] or None when unknown."""

    fraction: float | None
    message: str


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Per-face labels with names and optional confidence (m,) in [0, 1]."""

    labels: np.ndarray
    names: tuple[str, ...]
    confidence: np.ndarray | None = None
    garment_type: str | None = None
    source: str = "model"  # "model", "file" or "project"
    probabilities: np.ndarray | None = None  # (m, k) when the model gives them (for refinement)
    notes: tuple[str, ...] = ()  # the model's warnings (unsure garment type, low confidence, decimation)


@dataclass(frozen=True, eq=False)
class PanelOutline:
    """One panel's geometry for drawing: its outer loop and holes as garment vertex ids."""

    name: str
    label: int
    vertex_map: np.ndarray  # (k,) garment vertex of each panel vertex
    faces: np.ndarray  # (f, 3) panel-local faces
    face_map: np.ndarray  # (f,) garment face of each panel face
    loops: tuple[np.ndarray, ...]  # panel-local vertex loops, outer (longest) first
    # The flattened piece's outline segments, in order: (name, panel-local ids, the
    # pattern graph's segment it is or is part of, None for a dart's leg).  A dart cut
    # open gives a panel vertex two copies, so the graph's garment vertex ids alone do
    # not say which copy a segment runs through.
    segments: tuple = ()


@dataclass(frozen=True, eq=False)
class FlattenFrame:
    """The pattern at one solver iteration.

    ``uvs`` maps panel name to (k, 2) float64 millimetres, indexed like the
    panel's :attr:`PanelOutline.vertex_map`.
    """

    iteration: int
    uvs: dict[str, np.ndarray]
    energy: float | None = None
    final: bool = False
    metrics: dict = field(default_factory=dict)
    face_stretch: np.ndarray | None = None  # (m,) per garment face, NaN where not flattened
    pattern: object = None  # flatten.pattern_file.Pattern of a final frame (for export)
    outlines: dict | None = None  # the solver's panels (it may drop stray islands), keyed like ``uvs``
    vertices_mm: np.ndarray | None = None  # (n, 3) the garment as flattened (seams trued), of a final frame


@dataclass(frozen=True)
class FlattenSettings:
    """The user's flattening intent: weights and the constraint toggles."""

    weights: tuple[tuple[str, float], ...] = tuple(PAPER_WEIGHTS.items())
    toggles: tuple[tuple[str, bool], ...] = tuple(TOGGLE_DEFAULTS.items())

    def __post_init__(self):
        w = dict(self.weights)
        if set(w) != set(WEIGHT_NAMES):
            raise ValueError(f"The parameter `weights` must name exactly {WEIGHT_NAMES}, got {tuple(w)}")
        for name, value in w.items():
            lo, hi = WEIGHT_RANGES[name]
            if not (lo <= float(value) <= hi):
                raise ValueError(f"The weight `{name}` must be in [{lo}, {hi}], got {value}")
        t = dict(self.toggles)
        if set(t) != set(TOGGLE_NAMES):
            raise ValueError(f"The parameter `toggles` must name exactly {TOGGLE_NAMES}, got {tuple(t)}")

    @property
    def weight(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.weights}

    @property
    def toggle(self) -> dict[str, bool]:
        return {k: bool(v) for k, v in self.toggles}

    def with_weight(self, name: str, value: float) -> FlattenSettings:
        w = self.weight
        w[name] = float(value)
        return FlattenSettings(tuple((k, w[k]) for k in WEIGHT_NAMES), self.toggles)

    def with_toggle(self, name: str, value: bool) -> FlattenSettings:
        t = self.toggle
        t[name] = bool(value)
        return FlattenSettings(self.weights, tuple((k, t[k]) for k in TOGGLE_NAMES))

    def to_json(self) -> dict:
        return {"weights": self.weight, "toggles": self.toggle}

    @classmethod
    def from_json(cls, data: dict) -> FlattenSettings:
        w = {**PAPER_WEIGHTS, **{k: float(v) for k, v in data.get("weights", {}).items()}}
        saved = data.get("toggles", {})
        # Projects saved before the stretch prior and the mirror pairs existed were flattened without them.
        before = {"stretch_prior": False, "mirror_pieces": False} if saved else {}
        t = {**TOGGLE_DEFAULTS, **before, **{k: bool(v) for k, v in saved.items()}}
        return cls(tuple((k, w[k]) for k in WEIGHT_NAMES), tuple((k, t[k]) for k in TOGGLE_NAMES))


PRESETS = {
    "Paper defaults (5/5/5/1, 3/3)": FlattenSettings(),
    "Unconstrained (stretch only)": FlattenSettings(
        tuple({**PAPER_WEIGHTS, "w_boundary": 0.0, "w_sym": 0.0}.items()),
        tuple((name, name in PREPARE_TOGGLES) for name in TOGGLE_NAMES),
    ),
    "Strong boundary (20/5/5/1)": FlattenSettings(tuple({**PAPER_WEIGHTS, "w_boundary": 20.0}.items())),
}


# ------------------------------------------------------------ capabilities
def _probe(module: str, *names: str):
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.startswith("garment_studio"):
            return None, f"{module} has not landed yet"
        return None, f"{module} needs a missing package: {exc.name}"
    except Exception as exc:  # a broken core module must not take the app down
        return None, f"{module} failed to import: {exc}"
    missing = [n for n in names if not hasattr(mod, n)]
    if missing:
        return None, f"{module} has no {', '.join(missing)} yet"
    return mod, None


def capabilities() -> dict[str, str | None]:
    """Each capability the app wires in, mapped to None when usable or the reason it is not."""
    out = {}
    out["segmentation"] = _probe("garment_studio.segment.infer", "segment_garment")[1]
    if out["segmentation"] is None:
        from garment_studio.segment.shipped import DEFAULT_MODEL

        if not Path(DEFAULT_MODEL).is_file():
            out["segmentation"] = f"the shipped model {Path(DEFAULT_MODEL).name} is not trained yet"
    out["psg"] = _probe("garment_studio.pattern.psg", "extract_psg")[1]
    out["psg_fallback"] = _probe("garment_studio.flatten.segments", "segments_from_labels")[1]
    out["refine"] = (
        _probe("garment_studio.segment.graphcut", "refine")[1]
        or _probe("garment_studio.segment.features", "face_graph_features")[1]
    )
    out["flatten"] = _probe("garment_studio.flatten.solver", "prepare", "solve")[1]
    out["metrics"] = _probe("garment_studio.flatten.metrics")[1]
    out["export"] = _probe("garment_studio.export.api", "export_pattern")[1]
    return out


def _need(module: str, *names: str):
    mod, reason = _probe(module, *names)
    if mod is None:
        raise NotAvailable(reason)
    return mod


# ------------------------------------------------------------------ meshes
def mesh_file_filter() -> str:
    pats = " ".join(f"*{ext}" for ext in MESH_FORMATS)
    return f"Garments and projects ({pats} *.gsproj);;Meshes ({pats});;Projects (*.gsproj);;All files (*)"


def label_sidecar(path: Path) -> Path | None:
    """The ``<stem>_face_panels.txt`` sidecar of a ``<stem>_sim.obj`` corpus mesh, when present."""
    path = Path(path)
    stem = path.stem[: -len("_sim")] if path.stem.endswith("_sim") else path.stem
    for candidate in (path.with_name(f"{stem}_face_panels.txt"), path.with_name(f"{path.stem}_face_panels.txt")):
        if candidate.is_file():
            return candidate
    return None


def load_garment(path) -> Garment:
    """Read a garment mesh with its label sidecar when one sits beside it."""
    path = Path(path)
    return read_mesh(path, labels=label_sidecar(path))


def garment_types() -> list[str]:
    """Garment types the shipped segmentation model knows (its card's categories), "auto" first."""
    types: list[str] = []
    mod, _ = _probe("garment_studio.segment.shipped", "read_card", "DEFAULT_MODEL")
    if mod is not None and Path(mod.DEFAULT_MODEL).is_file():
        try:
            types = [str(t) for t in mod.read_card(mod.DEFAULT_MODEL).get("categories", ())]
        except Exception:  # a broken card is reported when segmentation runs
            types = []
    return ["auto", *dict.fromkeys(types)]


def file_segmentation(garment: Garment) -> Segmentation | None:
    """The labels the garment file carried, if any (shown as such, never as a model result)."""
    if garment.labels is None:
        return None
    return Segmentation(np.array(garment.labels), garment.label_names, None, None, "file")


# ------------------------------------------------------------ segmentation
def segment(garment: Garment, garment_type: str = "auto") -> Generator[Progress, None, Segmentation]:
    """Run the shipped model: yields :class:`Progress`, returns a :class:`Segmentation`."""
    infer = _need("garment_studio.segment.infer", "segment_garment")
    fn = infer.segment_garment
    kwargs = {}
    params = inspect.signature(fn).parameters
    for key in ("category", "garment_type"):
        if key in params and garment_type and garment_type != "auto":
            kwargs[key] = garment_type
            break
    gen = fn(garment, **kwargs)
    result = yield from _progress_from(gen)
    return _as_segmentation(result, garment_type)


def _progress_from(gen):
    """Re-yield a core generator's items as :class:`Progress` and return its value."""
    while True:
        try:
            item = next(gen)
        except StopIteration as stop:
            return stop.value
        yield _as_progress(item)


def _as_progress(item) -> Progress:
    if isinstance(item, Progress):
        return item
    if isinstance(item, tuple) and len(item) == 2:
        a, b = item
        if isinstance(a, int | float):
            return Progress(float(a), str(b))
        return Progress(float(b) if isinstance(b, int | float) else None, str(a))
    if isinstance(item, dict):
        frac = item.get("fraction")
        msg = item.get("message") or item.get("stage") or ""
        return Progress(None if frac is None else float(frac), f"Segmentation: {msg}" if msg else "Segmenting")
    frac = getattr(item, "fraction", None)
    msg = getattr(item, "message", None) or getattr(item, "stage", None) or str(item)
    return Progress(None if frac is None else float(frac), str(msg))


def _as_segmentation(result, garment_type) -> Segmentation:
    if isinstance(result, Segmentation):
        return result
    get = (lambda k: result.get(k)) if isinstance(result, dict) else (lambda k: getattr(result, k, None))
    labels = get("labels")
    names = get("names") or get("label_names")
    if labels is None or names is None:
        raise RuntimeError("segmentation returned no labels")
    conf = get("confidence")
    probs = get("probabilities")
    gtype = get("garment_type") or get("category") or (None if garment_type == "auto" else garment_type)
    return Segmentation(
        np.asarray(labels, dtype=np.int64),
        tuple(str(n) for n in names),
        None if conf is None else np.asarray(conf, dtype=np.float64),
        gtype,
        "model",
        None if probs is None else np.asarray(probs),
        tuple(str(n) for n in (get("notes") or ())),
    )


def refine(garment: Garment, seg: Segmentation) -> Segmentation:
    """Re-run graph-cut refinement on ``seg``, hand edits included.

    The current labels are the data term: each face's label gets its
    confidence (0.9 for hand-set or file labels), the rest is spread over the
    other panels in use; the segmentation package's alpha expansion then
    smooths boundaries along the garment's geometry and makes each panel one piece.
    """
    _need("garment_studio.segment.graphcut", "refine")
    from garment_studio.segment.features import face_pairs
    from garment_studio.segment.graphcut import refine as graph_cut
    from garment_studio.segment.infer import MAX_SEGMENT_FACES, SegmentationError

    if garment.n_faces > MAX_SEGMENT_FACES:
        raise SegmentationError(
            f"the mesh has {garment.n_faces:,} faces; the refinement stops at {MAX_SEGMENT_FACES:,}: decimate the mesh first"
        )

    graph = face_pairs(garment)  # the cut needs only the face pairs, not the network's features
    m, k = len(seg.labels), len(seg.names)
    present = np.unique(seg.labels[seg.labels >= 0])
    conf = (
        np.full(m, 0.9) if seg.confidence is None else np.clip(np.asarray(seg.confidence, dtype=np.float64), 0.34, 0.99)
    )
    prob = np.zeros((m, k))
    rest = (1.0 - conf) / max(len(present) - 1, 1)
    prob[:, present] = rest[:, None]
    labelled_faces = seg.labels >= 0
    prob[np.flatnonzero(labelled_faces), seg.labels[labelled_faces]] = conf[labelled_faces]
    prob[np.ix_(np.flatnonzero(~labelled_faces), present)] = 1.0 / max(len(present), 1)
    prob /= prob.sum(axis=1, keepdims=True)
    labels = np.asarray(graph_cut(prob, graph, allowed=present), dtype=np.int64)
    return Segmentation(labels, seg.names, seg.confidence, seg.garment_type, seg.source, seg.probabilities, seg.notes)


# Pieces of a model segmentation that are most likely stray bits of a wrong one: under
# SMALL_PIECE_AREA of the garment's area, or under SMALL_UNSURE_AREA with a mean confidence
# under SMALL_UNSURE_CONFIDENCE.  Measured with the shipped model before segment.halves
# dropped lone halves: the demo shirt (no cuffs) got four cuff pieces of 1.6-2.4 % at mean
# confidence 0.61-0.66; tshirt_2004_003's true cuffs are 1.6-1.7 % at 0.72-0.79; the
# smallest true body piece seen is a sleeve half at 7.4 %.
SMALL_PIECE_AREA = 0.01
SMALL_UNSURE_AREA = 0.03
SMALL_UNSURE_CONFIDENCE = 0.7


# Model notes (segment.infer's words) and the sentences a pattern maker reads for them:
# (pattern, text with the pattern's groups as {1}, {2}, ...).
_NOTE_WORDS = (
    (
        r"unsure of the garment type \((.*)\)",
        "The model is unsure what kind of garment this is ({1}). "
        "If the likeliest type is wrong, choose the garment type and segment again.",
    ),
    (
        r"the network took this for a (\S+), but the mesh's seam lines fit a (\S+)'s panels",
        "The model took this for a {1}, but the seams of the mesh match the panels of a {2} better, so it was "
        "segmented as a {2}. If that is wrong, choose the garment type and segment again.",
    ),
    (
        r"the skirt's (\d+) gores were counted and numbered on the mesh's seam lines \(the network found (\d+); ([0-9]+) %",
        "The skirt has {1} gores by the seams of the mesh (the model found {2}), so they were counted and numbered "
        "from the seams: {3} % of the garment was relabelled. Check the gores in the 3D view.",
    ),
    # A band's lone half (segment.halves).
    (
        r"the (.+?) had no (.+?): added where the seams show it",
        "Added the {2}: the model found only the {1}, and the seams of the mesh show where it is "
        "(check it in the 3D view).",
    ),
    (
        r"the (.+?) has no (.+?), and the seams do not show where it is",
        "Kept the {1} although the model found no {2}: the seams of the mesh show the one but not the other "
        "(paint it in if the garment has it).",
    ),
    (
        r"the (.+?) had no (.+?) \(no seam shows either\): its faces went to the pieces around it",
        "Dropped the {1}: the model found no {2}, and no seam of the mesh shows one "
        "(paint it back in if the garment has it).",
    ),
    (
        r"the (.+?) had no (.+?) \(the mesh shows no seams to tell\): its faces went to the pieces around it",
        "Dropped the {1}: the model found no {2}, and the mesh has no seams to tell by "
        "(paint it back in if the garment has it).",
    ),
    # A skirt's pieces (segment.skirts, and a lone level through segment.halves).
    (
        r"the (.+?) hung from the top, not from the (.+?): its tiers were copied from the (\S+)'s",
        "The model hung the {1} from the top of the skirt instead of from the {2}: this side's tiers were "
        "copied from the {3}'s (check the tier seams in the 3D view).",
    ),
    (
        r"the (.+?) had no (.+?) above it: (its .+?)(?: \(no seam shows them\))?$",
        "The model gave the {1} no {2} above it to hang from: {3} (check the tier seams in the 3D view).",
    ),
    (
        r"the (.+?)'s tier seam was off the gathers: its tier seam was put where the gathers stop",
        "Moved the {1}'s tier seam to where the gathers' wrinkles stop: the model had put it elsewhere "
        "(check it in the 3D view).",
    ),
    (
        r"the (.+?) hung from the top, not from the (.+?): its tier seam was put where the gathers stop",
        "The model hung the {1} from the top of the skirt instead of from the {2}: the tier seam was put where "
        "the gathers' wrinkles stop (check it in the 3D view).",
    ),
    (
        r"the (.+?) hung from the top, not from the (.+?): its tiers were spaced evenly up the skirt",
        "The model hung the {1} from the top of the skirt instead of from the {2}, and no seam of the mesh shows "
        "where the tiers meet: they were spaced evenly up the skirt (move the tier seams in the 3D view).",
    ),
    (
        r"the (.+?) had no (.+?) \((?:no seam shows either|the mesh shows no seams to tell)\): "
        r"its faces went to the (?!pieces around it)(.+)",
        "Joined the {1} to the {3}: the model found no {2}, and no seam of the mesh shows the tier between them "
        "(paint it back in if the skirt has it).",
    ),
    (
        r"the network gave ([0-9]+) % of a skirt cut as a front and a back to gores",
        "The model gave {1} % of the skirt to gores, but more of it is cut as a front and a back: the gores went "
        "to the pieces beside them (check the side seams in the 3D view).",
    ),
    (
        r"([0-9.]+) % of the garment lay on the wrong side of the waistband's ring seams",
        "The seams of the mesh show the waistband all the way round, but the model ran the bodice or the skirt "
        "past it: {1} % of the garment went to its side of the waistband (check the waist in the 3D view).",
    ),
    (
        r"([0-9.]+) % of the garment lay on the wrong side of the waistband's seam, where its gathers stop",
        "The waistband's gathers wrinkle the cloth down to its seam and the piece below hardly at all, but the "
        "model put the seam elsewhere: {1} % of the garment went to its side of the waistband (check the waist "
        "in the 3D view).",
    ),
    (
        r"panels that no template sews together meet: (.+)",
        "Some pieces meet that no garment template sews together ({1}): a seam is probably misplaced there "
        "(check it in the 3D view).",
    ),
    (
        r"the skirt (front|back) had (a godet|\d+ godets) at its hem, bounded by seam lines",
        "The seams of the mesh show {2} let into the skirt {1} at the hem, which the model did not know "
        "(check the labels there in the 3D view).",
    ),
    (
        r"low confidence \(mean ([0-9.]+)\): this may not be an? (\S+)",
        "The model is not sure of these labels (mean confidence {1}): this may not be a {2}, or not like the "
        "garments it was trained on. Check them with View > Colour by confidence.",
    ),
    (
        r"could not decimate the mesh for the network \((.*)\); ran it on all faces",
        "The mesh could not be simplified for the model ({1}), so the model ran on every face: "
        "that is slower and the labels may be less reliable.",
    ),
)


def _plain_note(note: str) -> str:
    """A model note (``segment.infer`` words) as a sentence for a pattern maker."""
    import re

    text = note.strip()
    for pattern, words in _NOTE_WORDS:
        m = re.match(pattern, text, re.S)
        if m:
            return words.format(None, *m.groups())
    text = text[:1].upper() + text[1:]
    return text if text.endswith((".", "!", "?")) else text + "."


def small_pieces(garment: Garment, seg: Segmentation | None) -> list[int]:
    """Labels of a segmentation's pieces under :data:`SMALL_PIECE_AREA` of the garment, smallest first.

    Labels from the garment file are taken as they are (none is small).
    """
    if seg is None or garment is None or seg.source == "file" or len(seg.labels) != garment.n_faces:
        return []
    areas = np.asarray(garment.face_areas, dtype=np.float64)
    labels = np.asarray(seg.labels)
    ok = (labels >= 0) & (labels < len(seg.names))
    total = float(areas.sum())
    if total <= 0 or not ok.any():
        return []
    share = np.bincount(labels[ok], weights=areas[ok], minlength=len(seg.names)) / total
    faces = np.bincount(labels[ok], minlength=len(seg.names))
    conf = np.ones(len(seg.names))
    if seg.confidence is not None and len(seg.confidence) == len(labels):
        conf_sum = np.bincount(labels[ok], weights=np.asarray(seg.confidence)[ok], minlength=len(seg.names))
        conf = conf_sum / np.maximum(faces, 1)
    small = (share < SMALL_PIECE_AREA) | ((share < SMALL_UNSURE_AREA) & (conf < SMALL_UNSURE_CONFIDENCE))
    return [int(k) for k in np.argsort(share, kind="stable") if faces[k] > 0 and small[k]]


def neighbour_label(garment: Garment, seg: Segmentation, label: int) -> int | None:
    """The label that shares the most edges with piece ``label`` (where to paint a stray piece), or None."""
    labels = np.asarray(seg.labels)
    adjacency = garment.face_adjacency
    inside = np.flatnonzero(labels == label)
    across = adjacency[inside].ravel()
    across = across[across >= 0]
    others = labels[across]
    others = others[(others != label) & (others >= 0)]
    if len(others) == 0:
        return None
    return int(np.bincount(others).argmax())


def segmentation_warnings(garment: Garment, seg: Segmentation | None) -> list[str]:
    """What a pattern maker should check in these labels, in plain words.

    The model's own notes first, then pieces of a model segmentation so small
    they are most likely wrong (cuff slivers at the sleeve ends).  Labels
    from the garment file are taken as they are.
    """
    if seg is None or garment is None:
        return []
    out = [_plain_note(n) for n in seg.notes]
    areas = np.asarray(garment.face_areas, dtype=np.float64)
    labels = np.asarray(seg.labels)
    very, unsure = [], []
    for label in small_pieces(garment, seg):
        mine = labels == label
        share = float(areas[mine].sum() / areas.sum())
        conf = ""
        if seg.confidence is not None and len(seg.confidence) == len(labels):
            conf = f", mean confidence {float(np.mean(seg.confidence[mine])):.2f}"
        n = int(mine.sum())
        text = f"{seg.names[label]!r} ({100 * share:.1f} % of the garment, {n} face{'s' if n != 1 else ''}{conf})"
        (very if share < SMALL_PIECE_AREA else unsure).append(text)
    advice = (
        "If so, paint {it} into the {piece} beside {it} (Brush or Fill, or 'Paint small pieces into their neighbours')."
    )
    for pieces, one, many in (
        (very, "Piece {} is very small", "Pieces {} are very small"),
        (
            unsure,
            "Piece {} is small and the model is unsure of it",
            "Pieces {} are small and the model is unsure of them",
        ),
    ):
        if not pieces:
            continue
        it = "it" if len(pieces) == 1 else "them"
        stray = "a stray bit" if len(pieces) == 1 else "stray bits"
        head = (one if len(pieces) == 1 else many).format(", ".join(pieces))
        out.append(
            f"{head}: {'it' if len(pieces) == 1 else 'they'} may be {stray} of a wrong segmentation "
            f"(like cuffs on a garment without any). {advice.format(it=it, piece='piece' if len(pieces) == 1 else 'pieces')}"
        )
    return out


def write_decimated(garment: Garment, n_faces: int, path):
    """Write ``garment`` decimated to about ``n_faces`` faces to the OBJ ``path``, its labels
    (if any) moved to the nearest face and written as groups.

    A generator: yields None while the decimation runs (closing it stops the
    decimation, and nothing is written).
    """
    from garment_studio.mesh.io import write_obj
    from garment_studio.segment.remesh import RemeshError, decimate_steps

    if not 4 <= n_faces < garment.n_faces:
        raise ValueError(f"ask for between 4 and {garment.n_faces - 1:,} faces, not {n_faces:,}")
    try:
        # libigl's collapse took 1.8 s for 300k faces and 9.8 s for 1.2M here; never wait forever.
        small = yield from decimate_steps(garment, n_faces, timeout=max(60.0, garment.n_faces / 5_000))
    except RemeshError as exc:
        raise ValueError(str(exc)) from None
    write_obj(small, path)


# --------------------------------------------------------------------- PSG
def labelled(garment: Garment, seg: Segmentation) -> Garment:
    return garment.with_labels(seg.labels, seg.names)


def extract_psg(garment: Garment, seg: Segmentation, template=None):
    """Match the labelled garment to its template: a :class:`~garment_studio.pattern.model.PSGMatch`."""
    psg = _need("garment_studio.pattern.psg", "extract_psg")
    return psg.extract_psg(labelled(garment, seg), template=template)


def pattern_graph(garment: Garment, seg: Segmentation, template=None):
    """The PSG to draw and flatten with, and a note on where it came from.

    The template match when the pattern package offers it; otherwise the
    flatten package's label-only PSG (segments, seams, mirror pairs; no
    template, so no structural check).
    """
    mod, reason = _probe("garment_studio.pattern.psg", "extract_psg")
    if mod is not None:
        try:
            return mod.extract_psg(labelled(garment, seg), template=template), None
        except ValueError as exc:
            if "no templates" not in str(exc):
                raise
            reason = "no built-in templates yet"
    fallback = _need("garment_studio.flatten.segments", "segments_from_labels")
    psg = fallback.segments_from_labels(labelled(garment, seg))
    return psg, f"no template match ({reason}); segments and seams from the labels alone"


def edited_segments(base, edited) -> set[tuple[str, str]]:
    """(panel, segment) of every segment of ``edited`` that ``base`` does not have as it is (split, merged, re-kinded)."""
    if base is None or edited is None or edited is base:
        return set()
    out = set()
    for panel, boundary in edited.panels.items():
        for seg in boundary.segments:
            try:
                old = base.segment(panel, seg.name)
            except KeyError:
                out.add((panel, seg.name))
                continue
            if old.kind != seg.kind or not np.array_equal(np.asarray(old.vertices), np.asarray(seg.vertices)):
                out.add((panel, seg.name))
    return out


def psg_panel_names(psg, outlines: dict[str, PanelOutline]) -> dict[str, str]:
    """Outline (label) name -> the PSG's panel name for the same label (PSGs use canonical names)."""
    if psg is None:
        return {}
    by_label = {b.label: name for name, b in psg.panels.items()}
    return {name: by_label[o.label] for name, o in outlines.items() if o.label in by_label}


def problem_faces(problem: str, garment: Garment, seg: Segmentation, psg=None) -> np.ndarray:
    """Faces a PSG problem is about: those of every panel the problem names.

    Problems are pattern-maker sentences ("panel 'left sleeve front' is
    missing", "extra seam between 'a' and 'b'"), so the panels quoted in
    them, by label name, canonical PSG name or display name, pick the faces.
    """
    import re

    quoted = set(re.findall(r"'([^']+)'", problem)) | set(re.findall(r'"([^"]+)"', problem))
    aliases: dict[str, int] = {n: i for i, n in enumerate(seg.names)}
    if psg is not None:
        for name, boundary in psg.panels.items():
            aliases.setdefault(name, boundary.label)
    mod, _ = _probe("garment_studio.pattern.labels", "display_name")
    if mod is not None:
        for name, label in list(aliases.items()):
            try:
                aliases.setdefault(mod.display_name(name), label)
            except Exception:
                pass
    hits = {label for name, label in aliases.items() if name in quoted}
    if not hits:
        hits = {label for name, label in aliases.items() if re.search(rf"\b{re.escape(name)}\b", problem)}
    return np.flatnonzero(np.isin(seg.labels, sorted(hits)))


def panel_outlines(garment: Garment, seg: Segmentation) -> dict[str, PanelOutline]:
    """Every non-empty panel's faces and boundary loops, for drawing and flattening."""
    g = labelled(garment, seg)
    out = {}
    for label, name in enumerate(seg.names):
        if not np.any(seg.labels == label):
            continue
        panel = extract_panel(g, label)
        loops = sorted(boundary_loops(panel.faces), key=len, reverse=True)
        out[name] = PanelOutline(name, label, panel.vertex_map, panel.faces, panel.face_map, tuple(loops))
    return out


# ---------------------------------------------------------------- flatten
class FlattenContext:
    """The prepared flattening :class:`System` of one segmentation, and its last result.

    Owned by the GUI but only touched inside the flatten worker, one job at a
    time, so a weight change re-solves warm without preparing again.
    """

    def __init__(self):
        self.seg = None
        self.psg = None
        self.prepared_with = None  # the PREPARE_TOGGLES ``system`` was prepared with
        self.system = None
        self.last_step = None
        self.outlines: dict[str, PanelOutline] = {}
        # The final result per (pins, settings) of this preparation: undoing an edit
        # gives back the result it had before, not a re-solve drifting from the edited
        # one (measured on the skirt sample: 0.8 mm off after undoing a 15 mm drag).
        self.steps: dict[tuple, object] = {}


MAX_KEPT_STEPS = 16


def _weights_toggles(settings: FlattenSettings):
    from garment_studio.flatten.solver import Toggles, Weights

    w, t = settings.weight, settings.toggle
    weights = Weights(
        boundary=w["w_boundary"],
        sym=w["w_sym"],
        stretch=w["w_stretch"],
        rigid=w["w_rigid"],
        alpha=w["alpha"],
        beta=w["beta"],
    )
    toggles = Toggles(
        straight=t["boundary_straight"],
        curve=t["boundary_curves"],
        inner=t["inner_symmetry"],
        seam=t["seam_symmetry"],
        mirror=t["mirror_pieces"],
        bent=t["straighten_bent"] and t["boundary_straight"],
    )
    return weights, toggles


def _system_outlines(system, seg: Segmentation) -> dict[str, PanelOutline]:
    """The solver's panels as outlines keyed by label name (its vertex order, its loops)."""
    out = {}
    for p in system.panels:
        if 0 <= p.label < len(seg.names):
            loops = (np.asarray(p.outer, dtype=np.int64), *(np.asarray(h, dtype=np.int64) for h in p.holes))
            segments = tuple(
                (
                    s.name,
                    np.asarray(s.verts, dtype=np.int64),
                    s.parent,
                )
                for s in p.segments
            )
            out[seg.names[p.label]] = PanelOutline(
                seg.names[p.label], p.label, p.vmap, p.faces, p.fmap, loops, segments
            )
    return out


def _panel_uvs(system, step, seg: Segmentation) -> dict[str, np.ndarray]:
    """The solver's per-panel UVs (mm, each panel's vertex order), keyed by label name."""
    return {
        seg.names[p.label]: np.array(step.uv[p.offset : p.offset + p.n], dtype=np.float64)
        for p in system.panels
        if 0 <= p.label < len(seg.names)
    }


def _face_stretch(garment: Garment, system, step) -> np.ndarray:
    """(m,) per-face stretch sqrt((r_u-1)^2 + (r_v-1)^2) (the summand of the paper's D), NaN off-pattern."""
    from garment_studio.flatten.metrics import stretch_ratios

    out = np.full(garment.n_faces, np.nan)
    for p in system.panels:
        X = step.uv[p.offset : p.offset + p.n]
        ru, rv = stretch_ratios(p.V3, p.faces, X)
        out[p.fmap] = np.sqrt((ru - 1) ** 2 + (rv - 1) ** 2)
    return out


def _metric_row(name: str, m: dict) -> dict:
    return {
        "panel": name,
        "D": m.get("D", float("nan")),
        "shear°": m.get("shear_mean_deg", float("nan")),
        ">5%": m.get("outside_5pct", float("nan")),
        # The stretch prior's narrowing: D and ">5%" are against the drape, which it
        # takes to be stretched by this much around the body (pieces only).
        **({"narrowed %": m["stretch_prior"] - 1.0} if "stretch_prior" in m else {}),
        "straight mm": m.get("straightness_max_mm", 0.0),
        "spline mm": m.get("spline_max_mm", 0.0),
        "flipped": m.get("flipped", 0),
    }


def metric_rows(metrics: dict, seg: Segmentation | None = None, psg_names: dict | None = None) -> list[dict]:
    """Table rows (one per piece, then "total") from :func:`flatten.metrics.pattern_metrics`."""
    rows = [_metric_row(name, m) for name, m in metrics.get("pieces", {}).items()]
    t = metrics.get("total", {})
    if t:
        rows.append(
            _metric_row("total", t)
            | {
                "sym mm": t.get("symmetry_max_mm", 0.0),
                # Every plain seam, the ones the solver left free too: the held ones alone
                # read 0.00 while a free seam may be several mm off (see the seam report).
                "seam Δ mm": t.get("seam_mismatch_all_max_mm", t.get("seam_mismatch_max_mm", 0.0)),
            }
        )
    return rows


def flatten(
    ctx: FlattenContext,
    garment: Garment,
    seg: Segmentation,
    psg,
    settings: FlattenSettings,
    warm: bool = True,
    pins: dict | None = None,
):
    """Flatten every panel: yields :class:`FlattenFrame` per iteration, returns the final one.

    ``pins`` ({(PSG panel, garment vertex): (u, v) mm}) are dragged corners the
    solver holds (see :func:`garment_studio.flatten.edits.pin_unknowns`).  The
    final frame carries the :class:`Pattern`, per-panel and total metrics and
    per-face stretch.
    """
    _need("garment_studio.flatten.solver", "prepare", "solve")
    from garment_studio.flatten import solver
    from garment_studio.flatten.edits import pin_unknowns
    from garment_studio.flatten.metrics import pattern_metrics
    from garment_studio.flatten.result import to_pattern

    options = {name: settings.toggle[name] for name in PREPARE_TOGGLES}
    if not (ctx.seg is seg and ctx.psg is psg and ctx.prepared_with == options and ctx.system is not None):
        yield Progress(None, "Preparing the flattening")
        ctx.system = solver.prepare(labelled(garment, seg), psg, **options)
        ctx.seg, ctx.psg, ctx.prepared_with, ctx.last_step, ctx.steps = seg, psg, options, None, {}
        ctx.outlines = _system_outlines(ctx.system, seg)
    system, outlines = ctx.system, ctx.outlines
    weights, toggles = _weights_toggles(settings)
    pins = dict(pins or {})
    memo = (frozenset(pins.items()), settings)
    unknowns, pin_notes = pin_unknowns(system, pins, None if ctx.last_step is None else ctx.last_step.uv)
    known = ctx.steps.get(memo) if warm else None
    if known is not None:
        steps = iter([known])  # these very inputs were solved in this preparation
    else:
        steps = solver.solve(system, weights, toggles, start=ctx.last_step if warm else None, pins=unknowns)
    step = None
    for step in steps:
        if step.final:
            break
        yield FlattenFrame(
            step.iteration + (0 if step.stage == 1 else 100),
            _panel_uvs(system, step, seg),
            float(step.energies.get("total", np.nan)),
            outlines=outlines,
        )
    if step is None:
        raise RuntimeError("the solver returned no result")
    ctx.last_step = step
    ctx.steps.pop(memo, None)
    if len(ctx.steps) >= MAX_KEPT_STEPS:
        ctx.steps.pop(next(iter(ctx.steps)))  # the oldest
    ctx.steps[memo] = step
    yield Progress(None, "Measuring the pattern")
    pattern = to_pattern(system, step, weights, toggles)
    metrics = pattern_metrics(pattern, system.garment)  # the garment with its seams trued
    metrics["energies"] = dict(step.energies)
    metrics["truing"] = system.cache.get("truing")
    metrics["rows"] = metric_rows(metrics)
    failed = step.energies.get("failed_panels") or []
    problems = [f"panel {n!r} could not be flattened" for n in failed] + pin_notes
    if problems:
        metrics["problems"] = problems
    return FlattenFrame(
        step.iteration,
        _panel_uvs(system, step, seg),
        float(step.energies.get("total", np.nan)),
        True,
        metrics,
        _face_stretch(garment, system, step),
        pattern,
        outlines,
        system.garment.vertices_mm,
    )


def finished_frame(
    garment: Garment, outlines: dict[str, PanelOutline], uvs: dict[str, np.ndarray], labels: np.ndarray | None = None
) -> FlattenFrame:
    """A final frame for UVs restored from a project, with its stretch metrics recomputed.

    ``labels`` are those the pattern was flattened with: the stretch is measured
    against the garment with its seams trued by them, as the flattening was.
    There is no solver state behind it, so it carries no Pattern: export asks
    for a flatten first.
    """
    stretch = np.full(garment.n_faces, np.nan)
    rows = []
    mod, _ = _probe("garment_studio.flatten.metrics", "stretch_ratios", "stretch_D")
    if mod is not None:
        V3 = garment.vertices_mm
        if labels is not None:
            from garment_studio.flatten.truing import true_vertices

            V3 = true_vertices(V3, garment.faces, labels)
        for name, uv in uvs.items():
            o = outlines[name]
            ru, rv = mod.stretch_ratios(V3[o.vertex_map], o.faces, uv)
            stretch[o.face_map] = np.sqrt((ru - 1) ** 2 + (rv - 1) ** 2)
            rows.append({"panel": name, "D": mod.stretch_D(V3[o.vertex_map], o.faces, uv)})
    return FlattenFrame(-1, uvs, None, True, {"rows": rows} if rows else {}, stretch, None, outlines)


def export_formats() -> list[str]:
    """Export formats the core offers (e.g. "dxf", "svg", "pdf", "json")."""
    mod, _ = _probe("garment_studio.export.api", "FORMATS", "export_pattern")
    if mod is None:
        return []
    return [f.lstrip(".") for f in mod.FORMATS]


def export_choices() -> dict[str, tuple]:
    """Option choices the export dialog offers: profiles, units, page sizes, notch kinds."""
    from garment_studio.export.dxf import PROFILES
    from garment_studio.export.pdf import PAGE_SIZES_MM
    from garment_studio.export.piece import NOTCH_KINDS, UNITS

    return {
        "profile": tuple(PROFILES),
        "units": tuple(UNITS),
        "tile": tuple(PAGE_SIZES_MM),
        "notch": tuple(NOTCH_KINDS),
    }


def export(frame: FlattenFrame, garment: Garment, path, **options) -> Path:
    """Write the final frame's pattern to ``path`` (format from the extension), atomically."""
    api = _need("garment_studio.export.api", "export_pattern", "ExportOptions")
    from garment_studio.export.adapter import pieces_from_pattern

    if frame is None or frame.pattern is None:
        raise NotAvailable("there is no finished pattern to export: flatten first")
    # The 3D placement of each piece from the garment as it was flattened (its seams trued).
    pieces = pieces_from_pattern(frame.pattern, garment.vertices_mm if frame.vertices_mm is None else frame.vertices_mm)
    return api.export_pattern(pieces, path, api.ExportOptions(**options))

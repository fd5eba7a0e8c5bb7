"""The project file (``.gsproj``): a zip holding ``project.json`` and ``arrays.npz``.

JSON carries the mesh reference, label names, template, garment type,
weights and toggles, and the 2D edits (segment edits replayed on the
template match, dragged corners as pins); the npz carries labels,
confidence and the flattened panels' UVs.  Arrays load with ``allow_pickle=False``; nothing is ever
pickled.  Saves are atomic.  No Qt here, so the format can be tested alone.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from garment_studio import __version__
from garment_studio.app.core_bridge import FlattenSettings
from garment_studio.flatten import edits as pattern_edits
from garment_studio.util import atomic_write

SUFFIX = ".gsproj"
FORMAT = "garment-studio-project"
FORMAT_VERSION = 1


class ProjectError(Exception):
    """A project file that cannot be read, in plain words."""


@dataclass(frozen=True, eq=False)
class ProjectState:
    """Everything a project file restores.

    ``uvs`` maps panel name to (k, 2) float64 millimetres in the panel's
    vertex order (see :class:`~garment_studio.app.core_bridge.PanelOutline`).
    """

    mesh_path: str
    labels: np.ndarray | None = None
    label_names: tuple[str, ...] = ()
    confidence: np.ndarray | None = None
    label_source: str = "file"
    garment_type: str = "auto"
    template: str | None = None
    settings: FlattenSettings = field(default_factory=FlattenSettings)
    uvs: dict[str, np.ndarray] = field(default_factory=dict)
    n_faces: int | None = None
    # Per flattened panel: (vertex_map (k,), faces (f, 3), face_map (f,), loops, segments) as
    # the solver built it; segments: ((name, local ids, pattern-graph segment or None), ...),
    # () in projects written before darts were opened.
    panels: dict[str, tuple] = field(default_factory=dict)
    # 2D edits: segment edits in order (see flatten.edits.apply_edit) and dragged corners
    # {(PSG panel, garment vertex): (u, v) mm}.
    psg_edits: tuple[dict, ...] = ()
    pins: dict = field(default_factory=dict)
    # The model's notes on the labels ("unsure of the garment type ..."), shown again on reopening.
    segmentation_notes: tuple[str, ...] = ()


def save_project(path, state: ProjectState) -> None:
    """Write ``state`` to ``path`` atomically (mesh path stored relative to it and absolute)."""
    path = Path(path)
    mesh = Path(state.mesh_path).resolve()
    try:
        relative = os.path.relpath(mesh, path.resolve().parent)
    except ValueError:  # another drive on Windows
        relative = None
    meta = {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "app_version": __version__,
        "mesh": {"path": str(mesh), "relative": relative, "n_faces": state.n_faces},
        "label_names": list(state.label_names),
        "label_source": state.label_source,
        "garment_type": state.garment_type,
        "template": state.template,
        "flatten": state.settings.to_json(),
        "panels": sorted(state.uvs),
        "pattern_edits": [dict(e) for e in state.psg_edits],
        "pins": pattern_edits.pins_to_json(state.pins),
        "segmentation_notes": [str(n) for n in state.segmentation_notes],
    }
    arrays = {}
    if state.labels is not None:
        arrays["labels"] = np.asarray(state.labels, dtype=np.int64)
    if state.confidence is not None:
        arrays["confidence"] = np.asarray(state.confidence, dtype=np.float64)
    for i, name in enumerate(sorted(state.uvs)):
        arrays[f"uv_{i}"] = np.asarray(state.uvs[name], dtype=np.float64)
        if name in state.panels:
            vmap, faces, fmap, loops, *rest = state.panels[name]
            segments = rest[0] if rest else ()
            if segments:
                meta.setdefault("panel_segments", {})[name] = [[str(n), parent] for n, _, parent in segments]
                arrays[f"segs_{i}"] = np.concatenate([np.asarray(ids, dtype=np.int64) for _, ids, _ in segments])
                arrays[f"segsizes_{i}"] = np.array([len(ids) for _, ids, _ in segments], dtype=np.int64)
            arrays[f"vmap_{i}"] = np.asarray(vmap, dtype=np.int64)
            arrays[f"faces_{i}"] = np.asarray(faces, dtype=np.int64)
            arrays[f"fmap_{i}"] = np.asarray(fmap, dtype=np.int64)
            arrays[f"loops_{i}"] = (
                np.concatenate([np.asarray(lp, dtype=np.int64) for lp in loops]) if loops else np.zeros(0, np.int64)
            )
            arrays[f"loopsizes_{i}"] = np.array([len(lp) for lp in loops], dtype=np.int64)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    with atomic_write(path, "wb") as handle:
        with zipfile.ZipFile(handle, "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr("project.json", json.dumps(meta, indent=2))
            z.writestr("arrays.npz", buffer.getvalue())


def load_project(path) -> ProjectState:
    """Read a project; the mesh is found by its relative path first, then the absolute one."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            meta = json.loads(z.read("project.json").decode("utf-8"))
            data = z.read("arrays.npz")
    except FileNotFoundError:
        raise ProjectError(f"{path}: the project file does not exist") from None
    except OSError as exc:  # a folder, no permission
        raise ProjectError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except (zipfile.BadZipFile, KeyError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProjectError(f"{path}: not a Garment Studio project ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ProjectError(f"{path}: not a Garment Studio project")
    if not isinstance(meta.get("version", 0), int):
        raise ProjectError(f"{path}: its format version {meta['version']!r} is not a number")
    if meta.get("version", 0) > FORMAT_VERSION:
        raise ProjectError(f"{path}: written by a newer Garment Studio (format {meta['version']})")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (ValueError, OSError, zipfile.BadZipFile) as exc:  # np.load raises any of these on a damaged npz
        raise ProjectError(f"{path}: its arrays cannot be read ({exc})") from None
    mesh = meta.get("mesh", {})
    candidates = []
    if mesh.get("relative"):
        candidates.append((path.resolve().parent / mesh["relative"]).resolve())
    if mesh.get("path"):
        candidates.append(Path(mesh["path"]))
    mesh_path = next((c for c in candidates if c.is_file()), None)
    if mesh_path is None:
        raise ProjectError(f"{path}: its garment mesh is missing (looked for {', '.join(map(str, candidates))})")
    panels = meta.get("panels", [])
    uvs = {name: arrays[f"uv_{i}"] for i, name in enumerate(panels) if f"uv_{i}" in arrays}
    geometry = {}
    for i, name in enumerate(panels):
        if f"vmap_{i}" in arrays:
            cuts = np.cumsum(arrays[f"loopsizes_{i}"])[:-1]
            loops = tuple(np.split(arrays[f"loops_{i}"], cuts)) if len(arrays[f"loopsizes_{i}"]) else ()
            segments = ()
            names = (meta.get("panel_segments") or {}).get(name)
            if names and f"segs_{i}" in arrays:
                ids = np.split(arrays[f"segs_{i}"], np.cumsum(arrays[f"segsizes_{i}"])[:-1])
                if len(ids) != len(names):
                    raise ProjectError(f"{path}: the outline segments of panel {name!r} do not match their names")
                segments = tuple(
                    (str(n), v, None if parent is None else str(parent)) for (n, parent), v in zip(names, ids)
                )
            geometry[name] = (arrays[f"vmap_{i}"], arrays[f"faces_{i}"], arrays[f"fmap_{i}"], loops, segments)
    try:
        settings = FlattenSettings.from_json(meta.get("flatten", {}))
        psg_edits = tuple(pattern_edits.check_edits(meta.get("pattern_edits")))
        pins = pattern_edits.pins_from_json(meta.get("pins"))
        notes = meta.get("segmentation_notes") or []
        if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
            raise ValueError(f"the segmentation notes must be a list of text, got {notes!r}")
    except (ValueError, KeyError, TypeError) as exc:
        raise ProjectError(f"{path}: {exc}") from None
    return ProjectState(
        mesh_path=str(mesh_path),
        labels=arrays.get("labels"),
        label_names=tuple(meta.get("label_names", ())),
        confidence=arrays.get("confidence"),
        label_source=meta.get("label_source", "file"),
        garment_type=meta.get("garment_type", "auto"),
        template=meta.get("template"),
        settings=settings,
        uvs=uvs,
        n_faces=mesh.get("n_faces"),
        panels=geometry,
        psg_edits=psg_edits,
        pins=pins,
        segmentation_notes=tuple(notes),
    )

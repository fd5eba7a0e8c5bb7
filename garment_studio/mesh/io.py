"""Mesh readers and writers.

Reads OBJ (groups ``g``/``o`` and ``usemtl`` become labels, ``vt`` become
per-corner UVs), PLY (a face ``label`` property becomes labels), STL, OFF and
glTF/GLB (one label per mesh node when there are several).  Quads and n-gons
are fan-triangulated, keeping labels and UVs.  Every problem raises a
:class:`~garment_studio.mesh.errors.MeshError` subclass naming the file.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from garment_studio.mesh.errors import (
    EmptyMeshError,
    LabelCountError,
    MeshError,
    UnknownFormatError,
    UnreadableFileError,
)
from garment_studio.mesh.garment import UNLABELLED, Garment
from garment_studio.mesh.validate import clean_mesh
from garment_studio.util import atomic_write

# The group / line name the writers give faces without a label; it reads back as unlabelled.
UNLABELLED_NAME = "unlabelled"

MESH_FORMATS = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")
LABEL_SOURCES = ("auto", "file", "uv", "none")


class _Raw:
    """What a reader found, before validation: polygons and optional per-polygon data."""

    def __init__(self):
        self.vertices: list | np.ndarray = []
        self.faces: list | np.ndarray = []  # triangles
        self.face_origin: list | np.ndarray = []  # source polygon of each triangle
        self.groups: list[str] | None = None  # per source polygon
        self.materials: list[str] | None = None  # per source polygon
        self.corner_uvs: np.ndarray | None = None  # (triangles, 3, 2)
        self.labels: np.ndarray | None = None  # per source polygon, ints
        self.label_names: tuple[str, ...] = ()
        self.n_polygons = 0


def _fan(polygon: list[int]) -> list[tuple[int, int, int]]:
    return [(polygon[0], polygon[i], polygon[i + 1]) for i in range(1, len(polygon) - 1)]


# --------------------------------------------------------------------- OBJ
def _read_obj(path: Path) -> _Raw:
    raw = _Raw()
    vertices, texcoords = [], []
    faces, face_uv, origin = [], [], []
    groups, materials = [], []
    group, material = "", ""
    has_uv = True
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise UnreadableFileError(f"cannot be read ({exc.strerror or exc})", path) from None
    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        key = parts[0]
        try:
            if key == "v":
                vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
            elif key == "vt":
                texcoords.append((float(parts[1]), float(parts[2]) if len(parts) > 2 else 0.0))
            elif key == "f":
                vids, tids = [], []
                for token in parts[1:]:
                    fields = token.split("/")
                    vi = int(fields[0])
                    vids.append(vi - 1 if vi > 0 else len(vertices) + vi)
                    if len(fields) > 1 and fields[1]:
                        ti = int(fields[1])
                        tids.append(ti - 1 if ti > 0 else len(texcoords) + ti)
                if len(vids) < 3:
                    raise ValueError("a face needs at least three vertices")
                if len(tids) != len(vids):
                    has_uv = False
                    tids = [0] * len(vids)
                for tri, uvtri in zip(_fan(vids), _fan(tids)):
                    faces.append(tri)
                    face_uv.append(uvtri)
                    origin.append(raw.n_polygons)
                groups.append(group)
                materials.append(material)
                raw.n_polygons += 1
            elif key in ("g", "o"):
                group = " ".join(parts[1:]) or group
            elif key == "usemtl":
                material = " ".join(parts[1:])
        except (ValueError, IndexError) as exc:
            raise UnreadableFileError(f"line {lineno} cannot be parsed ({exc}): {line[:60]!r}", path) from None
    raw.vertices = np.array(vertices, dtype=np.float64).reshape(-1, 3)
    raw.faces = np.array(faces, dtype=np.int64).reshape(-1, 3)
    raw.face_origin = np.array(origin, dtype=np.int64)
    raw.groups, raw.materials = groups, materials
    if has_uv and texcoords and len(faces):
        tc = np.array(texcoords, dtype=np.float64)
        uv_index = np.array(face_uv, dtype=np.int64)
        if uv_index.min() < 0 or uv_index.max() >= len(tc):
            raise UnreadableFileError("a face refers to a texture coordinate that does not exist", path)
        raw.corner_uvs = tc[uv_index]
    return raw


# -------------------------------------------------------------- PLY/STL/OFF/glTF
def _read_with_trimesh(path: Path) -> _Raw:
    import trimesh

    raw = _Raw()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(str(path), process=False, force=None)
    except Exception as exc:  # trimesh raises many types on bad input
        raise UnreadableFileError(f"cannot be parsed as {path.suffix[1:].upper()} ({exc})", path) from None
    if isinstance(loaded, trimesh.Scene):
        geometries = [
            (name, loaded.geometry[geom_name].copy(), transform)
            for name, (transform, geom_name) in ((node, loaded.graph[node]) for node in loaded.graph.nodes_geometry)
        ]
        meshes = []
        for name, geom, transform in geometries:
            if isinstance(geom, trimesh.Trimesh):
                geom.apply_transform(transform)
                meshes.append((name, geom))
    elif isinstance(loaded, trimesh.Trimesh):
        meshes = [("", loaded)]
    else:
        meshes = []
    vertices, faces, groups = [], [], []
    offset = 0
    ply_labels = []
    for name, mesh in meshes:
        vertices.append(np.asarray(mesh.vertices, dtype=np.float64))
        faces.append(np.asarray(mesh.faces, dtype=np.int64) + offset)
        groups += [name] * len(mesh.faces)
        offset += len(mesh.vertices)
        # trimesh keeps PLY face properties it does not know in its raw metadata.
        attributes = getattr(mesh, "metadata", {}).get("_ply_raw", {}).get("face", {}).get("data")
        if isinstance(attributes, dict) and "label" in attributes:
            ply_labels.append(np.asarray(attributes["label"], dtype=np.int64).reshape(-1))
    raw.vertices = np.concatenate(vertices) if vertices else np.zeros((0, 3))
    raw.faces = np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64)
    raw.face_origin = np.arange(len(raw.faces))
    raw.n_polygons = len(raw.faces)
    if len(meshes) > 1:
        raw.groups = groups
    if ply_labels and sum(len(x) for x in ply_labels) == len(raw.faces):
        labels = np.concatenate(ply_labels)
        names = _ply_label_names(path)
        raw.labels = labels
        raw.label_names = (
            tuple(names) if names and len(names) > labels.max() else tuple(str(i) for i in range(int(labels.max()) + 1))
        )
    return raw


def _ply_label_names(path: Path) -> list[str]:
    """Label names stored by :func:`write_ply` as ``comment label <index> <name>`` header lines."""
    names: dict[int, str] = {}
    with open(path, "rb") as handle:
        for raw_line in handle:
            line = raw_line.decode("ascii", errors="replace").strip()
            if line == "end_header":
                break
            parts = line.split(maxsplit=3)
            if len(parts) == 4 and parts[0] == "comment" and parts[1] == "label" and parts[2].isdigit():
                names[int(parts[2])] = parts[3]
    return [names.get(i, str(i)) for i in range(max(names) + 1)] if names else []


# ------------------------------------------------------------------ labels
def _names_to_labels(names) -> tuple[np.ndarray, tuple[str, ...]]:
    """Integer labels and a name table, names in order of first appearance; the name
    the writers give unlabelled faces (UNLABELLED_NAME) reads back as unlabelled (-1)."""
    table: dict[str, int] = {}
    labels = np.array(
        [UNLABELLED if str(n) == UNLABELLED_NAME else table.setdefault(str(n), len(table)) for n in names],
        dtype=np.int64,
    )
    return labels, tuple(table)


def read_labels(path, n_faces: int | None = None) -> tuple[np.ndarray, tuple[str, ...]]:
    """Read a per-face label sidecar: text (a name or integer per line) or ``.npy``.

    Returns (labels (m,) int64, label names).  Integer labels get names "0", "1"...;
    a negative integer means unlabelled.
    """
    path = Path(path)
    if path.suffix.lower() == ".npy":
        try:
            values = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise UnreadableFileError(f"cannot be read as a label array ({exc})", path) from None
        values = values.reshape(-1)
        if values.dtype.kind not in "USiufb":
            raise UnreadableFileError(f"label array holds {values.dtype} values, not integers or names", path)
        entries = [str(v) for v in values] if values.dtype.kind in "US" else values
    else:
        try:
            entries = [line.strip() for line in path.read_text(encoding="utf-8").splitlines()]
        except (OSError, UnicodeDecodeError) as exc:
            raise UnreadableFileError(f"cannot be read as a label file ({exc})", path) from None
        while entries and entries[-1] == "":
            entries.pop()
    if len(entries) == 0:
        raise EmptyMeshError("the label file is empty", path)
    if n_faces is not None and len(entries) != n_faces:
        raise LabelCountError(f"has {len(entries)} labels but the mesh has {n_faces} faces", path)
    if isinstance(entries, np.ndarray):  # numbers (or booleans) from a .npy
        ints = entries.astype(np.int64)
        if entries.dtype.kind == "f" and not np.all(ints == entries):
            raise UnreadableFileError("label array holds non-integer numbers", path)
        return ints, tuple(str(i) for i in range(int(max(ints.max(), -1)) + 1))
    if all(e.lstrip("-").isdigit() for e in entries):
        ints = np.array([int(e) for e in entries], dtype=np.int64)
        return ints, tuple(str(i) for i in range(int(max(ints.max(), -1)) + 1))
    if any(e == "" for e in entries):
        raise UnreadableFileError(f"line {entries.index('') + 1} holds no label", path)
    return _names_to_labels(entries)


def uv_island_labels(faces: np.ndarray, corner_uvs: np.ndarray) -> np.ndarray:
    """(m,) label per face: faces joined where they share an edge with equal UVs on both sides.

    Meshes exported from CLO or Marvelous carry one UV island per pattern piece,
    so islands are panels.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces)
    m = len(faces)
    # Key each directed face edge by its vertex pair and the UVs at its two ends.
    a = faces
    b = np.roll(faces, -1, axis=1)
    uva = corner_uvs
    uvb = np.roll(corner_uvs, -1, axis=1)
    lo = np.minimum(a, b)
    swap = a > b
    uv_lo = np.where(swap[..., None], uvb, uva)
    uv_hi = np.where(swap[..., None], uva, uvb)
    keys = np.concatenate(
        [
            lo[..., None].astype(np.float64),
            np.maximum(a, b)[..., None].astype(np.float64),
            np.round(uv_lo, 9),
            np.round(uv_hi, 9),
        ],
        axis=2,
    ).reshape(-1, 6)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    face_of = np.repeat(np.arange(m), 3)
    order = np.argsort(inverse, kind="stable")
    same = inverse[order][1:] == inverse[order][:-1]
    rows, cols = face_of[order][:-1][same], face_of[order][1:][same]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(m, m))
    _, comp = connected_components(graph, directed=False)
    return comp.astype(np.int64)


# ---------------------------------------------------------------- read_mesh
def read_mesh(
    path,
    labels=None,
    labels_from: str = "auto",
    units: str | None = None,
    up=(0.0, 1.0, 0.0),
    front=(0.0, 0.0, 1.0),
    strict: bool = False,
) -> Garment:
    """Read a garment mesh.

    Parameters
    ----------
    path : path-like
        OBJ, PLY, STL, OFF, glTF or GLB file.
    labels : path-like, optional
        A per-face label sidecar (text or ``.npy``); it wins over labels in the file.
    labels_from : {"auto", "file", "uv", "none"}
        ``auto``: a sidecar if given, else OBJ groups/materials or glTF meshes when
        there are at least two, else a PLY ``label`` property; ``uv``: UV islands;
        ``file``: only labels stored in the file; ``none``: no labels.
    units : {"m", "cm", "mm"}, optional
        Overrides the unit detected from the garment's size.
    strict : bool
        Raise on repairable problems (duplicate vertices, degenerate or duplicate
        faces, non-manifold edges, several components) instead of repairing and noting them.
    """
    path = Path(path)
    if labels_from not in LABEL_SOURCES:
        raise ValueError(f"The parameter `labels_from` must be one of {LABEL_SOURCES}, got {labels_from!r}")
    suffix = path.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise UnknownFormatError(
            f"unknown mesh format {path.suffix or '(no extension)'!r}; supported: {', '.join(MESH_FORMATS)}", path
        )
    if not path.is_file():
        raise UnreadableFileError("does not exist" if not path.exists() else "is not a file", path)
    if path.stat().st_size == 0:
        raise EmptyMeshError("the file is empty", path)
    raw = _read_obj(path) if suffix == ".obj" else _read_with_trimesh(path)
    if len(raw.vertices) == 0:
        raise EmptyMeshError("holds no vertices", path)
    if len(raw.faces) == 0:
        raise EmptyMeshError("holds no faces", path)

    # Per source polygon labels, chosen in the documented order.
    poly_labels, names = None, ()
    if labels is not None and labels_from in ("auto", "file"):
        poly_labels, names = read_labels(labels, raw.n_polygons)
    elif labels_from in ("auto", "file"):
        for per_polygon in (raw.groups, raw.materials):
            if per_polygon is not None and len(set(per_polygon)) >= 2:
                poly_labels, names = _names_to_labels(per_polygon)
                break
        else:
            if raw.labels is not None:
                poly_labels, names = raw.labels, raw.label_names
    face_labels = None if poly_labels is None else poly_labels[raw.face_origin]

    cleaned = clean_mesh(
        raw.vertices,
        raw.faces,
        labels=face_labels,
        corner_uvs=raw.corner_uvs,
        path=path,
        strict=strict,
        expect_duplicates=suffix == ".stl",
    )
    if labels_from == "uv":
        if cleaned.corner_uvs is None:
            raise MeshError("--labels-from uv was asked for but the file has no texture coordinates", path)
        island = uv_island_labels(cleaned.faces, cleaned.corner_uvs)
        face_labels, names = island, tuple(f"island_{i}" for i in range(int(island.max()) + 1))
    elif cleaned.labels is not None:
        face_labels = cleaned.labels
    else:
        face_labels = None
    return Garment(
        vertices=cleaned.vertices,
        faces=cleaned.faces,
        labels=face_labels,
        label_names=names if face_labels is not None else (),
        corner_uvs=cleaned.corner_uvs,
        units=units,
        up=up,
        front=front,
        source=str(path),
        notes=cleaned.notes,
        problems=cleaned.problems,
    )


# ------------------------------------------------------------------ writers
def _obj_name(name: str) -> str:
    return "_".join(str(name).split()) or "unnamed"


def write_obj(garment: Garment, path, corner_uvs: np.ndarray | None = None) -> None:
    """Write an OBJ with one group per label and optional per-corner ``vt``.

    ``corner_uvs`` (m, 3, 2) overrides ``garment.corner_uvs``.
    """
    uvs = garment.corner_uvs if corner_uvs is None else np.asarray(corner_uvs, dtype=np.float64)
    F = garment.faces
    with atomic_write(path, "w", encoding="utf-8") as out:
        out.write(f"# Garment Studio OBJ, units: {garment.units}\n")
        np.savetxt(out, garment.vertices, fmt="v %.9g %.9g %.9g")
        if uvs is not None:
            np.savetxt(out, uvs.reshape(-1, 2), fmt="vt %.9g %.9g")
        if garment.labels is None:
            groups = [("", np.arange(len(F)))]
        else:
            groups = [
                (garment.label_names[lab] if lab >= 0 else UNLABELLED_NAME, np.flatnonzero(garment.labels == lab))
                for lab in np.unique(garment.labels)
            ]
        for name, ids in groups:
            if name:
                out.write(f"g {_obj_name(name)}\n")
            v = F[ids] + 1
            if uvs is None:
                np.savetxt(out, v, fmt="f %d %d %d")
            else:
                t = (ids[:, None] * 3 + np.arange(3)[None, :]) + 1
                np.savetxt(out, np.stack([v, t], axis=2).reshape(-1, 6), fmt="f %d/%d %d/%d %d/%d")


def write_ply(garment: Garment, path) -> None:
    """Write an ASCII PLY; labels go into a face property ``label`` with names in header comments."""
    V, F = garment.vertices, garment.faces
    with atomic_write(path, "w", encoding="ascii", errors="replace") as out:
        out.write("ply\nformat ascii 1.0\ncomment Garment Studio\n")
        out.write(f"comment units {garment.units}\n")
        for i, name in enumerate(garment.label_names):
            out.write(f"comment label {i} {name}\n")
        out.write(f"element vertex {len(V)}\nproperty double x\nproperty double y\nproperty double z\n")
        out.write(f"element face {len(F)}\nproperty list uchar int vertex_indices\n")
        if garment.labels is not None:
            out.write("property int label\n")
        out.write("end_header\n")
        np.savetxt(out, V, fmt="%.9g %.9g %.9g")
        if garment.labels is None:
            np.savetxt(out, F, fmt="3 %d %d %d")
        else:
            np.savetxt(out, np.column_stack([F, garment.labels]), fmt="3 %d %d %d %d")


def write_labels(path, labels: np.ndarray, label_names) -> None:
    """Write one label name per face (the corpus ``*_face_panels.txt`` format)."""
    names = list(label_names)
    with atomic_write(path, "w", encoding="utf-8") as out:
        out.write("\n".join(names[i] if i >= 0 else UNLABELLED_NAME for i in labels) + "\n")

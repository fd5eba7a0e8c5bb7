"""Validation and cleanup of raw mesh arrays.

Fatal problems (non-finite coordinates, face indices out of range) always raise.
Repairable ones (duplicate vertices, degenerate or duplicate faces) are repaired
and described in ``Garment.notes``, or raised with ``strict=True``.  Non-manifold
edges and several components cannot be repaired without guessing; they are
noted, or raised with ``strict=True``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from garment_studio.mesh.errors import (
    DegenerateFacesError,
    DuplicateFacesError,
    DuplicateVerticesError,
    EmptyMeshError,
    FaceIndexError,
    MultipleComponentsError,
    NonFiniteError,
    NonManifoldError,
)


class CleanMesh(NamedTuple):
    """Arrays after cleanup and the notes saying what changed."""

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray | None
    corner_uvs: np.ndarray | None
    notes: tuple[str, ...]
    problems: tuple[str, ...]


def weld_vertices(vertices: np.ndarray, faces: np.ndarray, tolerance: float):
    """Merge vertices closer than ``tolerance``: (V, F, number merged)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(vertices).query_pairs(tolerance, output_type="ndarray")
    if len(pairs) == 0:
        return vertices, faces, 0
    n = len(vertices)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_groups, group = connected_components(graph, directed=False)
    # Keep the first vertex of every group, in original order.
    first = np.full(n_groups, n, dtype=np.int64)
    np.minimum.at(first, group, np.arange(n))
    order = np.argsort(first)
    new_index = np.empty(n_groups, dtype=np.int64)
    new_index[order] = np.arange(n_groups)
    return vertices[first[order]], new_index[group][faces], n - n_groups


def orient_consistently(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Faces wound consistently across shared edges: (faces, (m,) bool flipped).

    Each edge-connected patch keeps the winding of most of its faces, so a mesh
    that is already consistent comes back unchanged; a flipped face keeps its
    first corner and swaps the other two.
    """
    import igl

    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return faces.copy(), np.zeros(0, dtype=bool)  # (igl.bfs_orient crashes on none)
    oriented, patch = igl.bfs_orient(faces)
    # A face kept its winding if the BFS result contains its directed edge (corner 0 -> corner 1).
    nxt = np.roll(oriented, -1, axis=1)
    same = ((oriented == faces[:, :1]) & (nxt == faces[:, 1:2])).any(axis=1)
    # Per patch, flip whichever side is the minority.
    n_patch = int(patch.max()) + 1 if len(patch) else 0
    keep_votes = np.bincount(patch, weights=same.astype(float), minlength=n_patch)
    total = np.bincount(patch, minlength=n_patch)
    majority_same = keep_votes >= 0.5 * total
    flipped = same != majority_same[patch]
    out = faces.copy()
    out[flipped] = faces[flipped][:, [0, 2, 1]]
    return out, flipped


def clean_mesh(
    vertices,
    faces,
    labels=None,
    corner_uvs=None,
    path=None,
    strict: bool = False,
    expect_duplicates: bool = False,
    weld_tolerance: float = 1e-6,
) -> CleanMesh:
    """Check and clean raw arrays; the result's ``notes`` and ``problems`` say what changed.

    ``weld_tolerance`` is relative to the bounding-box diagonal.  With
    ``expect_duplicates`` (STL, which stores every triangle's corners apart)
    welding is normal and not a problem even when ``strict``.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    notes: list[str] = []
    problems: list[str] = []

    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        raise NonFiniteError(
            f"{int(bad.sum())} vertex coordinate(s) are NaN or infinite (first: vertex {int(np.argmax(bad)) + 1})", path
        )
    out_of_range = (F < 0) | (F >= len(V))
    if out_of_range.any():
        face = int(np.argmax(out_of_range.any(axis=1)))
        raise FaceIndexError(
            f"face {face + 1} refers to vertex {int(F[face][out_of_range[face]][0]) + 1}, but there are only {len(V)} vertices",
            path,
        )

    def problem(error_type, text):
        if strict:
            raise error_type(text, path)
        problems.append(text)

    diagonal = float(np.linalg.norm(np.ptp(V, axis=0))) or 1.0
    V, F, merged = weld_vertices(V, F, weld_tolerance * diagonal)
    if merged:
        text = f"welded {merged} duplicate vertices (closer than {weld_tolerance:g} of the size)"
        if expect_duplicates:
            notes.append(text)
        else:
            problem(DuplicateVerticesError, text)
    keep = np.ones(len(F), dtype=bool)

    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    tri = V[F]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    zero_area = area2 <= 1e-12 * diagonal**2
    degenerate = repeated | zero_area
    if degenerate.any():
        problem(
            DegenerateFacesError,
            f"removed {int(degenerate.sum())} degenerate face(s) (repeated vertex or zero area; first: face {int(np.argmax(degenerate)) + 1})",
        )
        keep &= ~degenerate

    key = np.sort(F, axis=1)
    _, first_index = np.unique(key, axis=0, return_index=True)
    duplicate = np.ones(len(F), dtype=bool)
    duplicate[first_index] = False
    duplicate &= keep
    if duplicate.any():
        problem(
            DuplicateFacesError,
            f"removed {int(duplicate.sum())} duplicate face(s) (first: face {int(np.argmax(duplicate)) + 1})",
        )
        keep &= ~duplicate

    F = F[keep]
    if labels is not None:
        labels = np.asarray(labels)[keep]
    if corner_uvs is not None:
        corner_uvs = np.asarray(corner_uvs)[keep]
    if len(F) == 0:
        raise EmptyMeshError("no valid faces remain after removing degenerate ones", path)

    # Drop vertices no face uses (common after cleanup; isolated points carry nothing).
    used = np.unique(F)
    if len(used) < len(V):
        remap = np.full(len(V), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        notes.append(f"removed {len(V) - len(used)} unused vertices")
        V, F = V[used], remap[F]

    from garment_studio.mesh.topology import connected_components, edge_topology

    topo = edge_topology(F)
    n_nonmanifold = int(topo.non_manifold.sum())
    if n_nonmanifold:
        a, b = topo.edges[np.argmax(topo.non_manifold)]
        problem(
            NonManifoldError,
            f"{n_nonmanifold} non-manifold edge(s) shared by more than two faces (first: vertices {a + 1}-{b + 1})",
        )
    F, flipped = orient_consistently(F)
    if flipped.any():
        # Boundary loops, seam directions and flip checks all read the winding: an
        # exporter's turned-over collar wound the other way (tshirt_4001_003 has 134
        # such edges) broke its panels' outlines into stray pieces.
        notes.append(f"turned {int(flipped.sum())} face(s) whose winding disagreed with their neighbours")
        if corner_uvs is not None:
            corner_uvs = np.array(corner_uvs, copy=True)
            corner_uvs[flipped] = corner_uvs[flipped][:, [0, 2, 1]]
    n_comp, comp = connected_components(F)
    if n_comp > 1:
        sizes = np.sort(np.bincount(comp))[::-1]
        problem(
            MultipleComponentsError,
            f"the mesh has {n_comp} separate pieces (faces per piece: {', '.join(map(str, sizes[:6]))}{'...' if n_comp > 6 else ''})",
        )

    return CleanMesh(V, F, labels, corner_uvs, tuple(notes), tuple(problems))

"""Face graph and density-/unit-invariant features for segmentation.

Nodes are faces; directed edges join faces that share a mesh edge, plus one
self loop per face (so a face with no neighbours still attends to itself).

Invariance: every length is divided by the garment scale ``s = sqrt(total
area)`` and expressed in the garment frame (x right, y up, z front), so units
and translation drop out.  Neighbourhood descriptors come from heat diffusion
with the cotangent Laplacian at two geodesic radii relative to ``s``: the
diffusion of area-weighted moments converges with refinement, so the same
garment remeshed finer gives about the same descriptors, unlike a fixed
k-ring or k-nearest-neighbour count.

Vector channels (listed in :data:`VECTOR_SLICES`) rotate with the garment;
:func:`transform_graph` applies a rotation about the up axis and a left/right
mirror to finished features, so training can augment without recomputing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from garment_studio.mesh.garment import Garment
from garment_studio.mesh.topology import SEAM_LINE_ANGLE, edge_continuation, edge_topology, face_adjacency

FEATURE_VERSION = 2
# Geodesic radii of the two neighbourhood scales, relative to sqrt(total area).
RADII = (0.04, 0.12)
# A major boundary loop whose centre lies within this distance (relative) of the
# sagittal plane is a centred opening (neck, waist, hem); the others come in
# left/right pairs (sleeve ends, armholes, trouser legs).
CENTRED_LOOP = 0.06
# Surface distances are clipped here (relative to the scale): farther is "far".
FAR = 2.0
# Cluster (pooling) cell size for the encoder-decoder, relative to sqrt(total area).
CLUSTER_CELL = 0.05

NODE_NAMES = (
    ["cx", "cy", "cz", "nx", "ny", "nz"]
    + [f"{k}{r}" for r in (1, 2) for k in ("snx", "sny", "snz")]
    + [f"{k}{r}" for r in (1, 2) for k in ("ox", "oy", "oz")]
    + [f"{k}{r}" for r in (1, 2) for k in ("sn_len", "pca0", "pca1", "pca2", "bnd")]
    + ["h_smooth", "k_smooth", "log_rel_area"]
    + ["d_top", "d_bottom", "d_side", "d_nearest", "rel_height"]
)
N_NODE = len(NODE_NAMES)
# Start index of every 3-vector among the node features.
NODE_VECTORS = (0, 3, 6, 9, 12, 15)
EDGE_NAMES = ["dx", "dy", "dz", "mx", "my", "mz", "rel_len", "dihedral", "convex", "kn", "self"]
N_EDGE = len(EDGE_NAMES)
EDGE_VECTORS = (0, 3)


@dataclass(frozen=True)
class FaceGraph:
    """Features of one garment's face graph.

    Attributes
    ----------
    node : (m, N_NODE) float32
        Per-face features (see :data:`NODE_NAMES`).
    src, dst : (E,) int64
        Directed edges ``src -> dst`` (messages flow from src to dst), self loops included.
    edge : (E, N_EDGE) float32
        Per-edge features (see :data:`EDGE_NAMES`).
    cluster : (m,) int64
        Pooling cluster of every face (geodesic-ish patches of size CLUSTER_CELL * s).
    csrc, cdst : (C,) int64
        Directed cluster-graph edges, self loops included.
    cedge : (C, 4) float32
        Cluster edge features: offset between cluster centres (garment frame, relative) and self flag.
    pairs : (P, 2) int64
        Undirected face pairs sharing an edge (for the coherence loss and the graph cut).
    pair_length : (P,) float64
        Shared edge length relative to ``scale``.
    pair_dihedral : (P,) float64
        Unsigned angle between the two face normals, radians.
    pair_continuation : (P,) float64
        How straight the chain of mesh edges through the shared edge runs, radians
        (see :func:`garment_studio.mesh.topology.edge_continuation`): low on seam lines.
    area : (m,) float64
        Face area relative to the total area (sums to 1).
    scale : float
        ``sqrt(total area)`` in the garment's units.
    loops : int
        Number of major boundary loops (hems, neck, cuffs, waist: each at least
        2 % of the total boundary length), evidence of the garment type.
    """

    node: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    edge: np.ndarray
    cluster: np.ndarray
    csrc: np.ndarray
    cdst: np.ndarray
    cedge: np.ndarray
    pairs: np.ndarray
    pair_length: np.ndarray
    pair_dihedral: np.ndarray
    area: np.ndarray
    scale: float
    loops: int = -1
    pair_continuation: np.ndarray | None = None

    @property
    def n_faces(self) -> int:
        return len(self.node)

    @property
    def n_clusters(self) -> int:
        return int(self.cluster.max()) + 1 if len(self.cluster) else 0


@dataclass(frozen=True)
class FacePairs:
    """Faces sharing a mesh edge: what the graph cut and the boundary metrics need.

    Same meaning as the fields of :class:`FaceGraph` with those names, without
    the costly features, for a mesh finer than the one the network ran on.
    """

    pairs: np.ndarray
    pair_length: np.ndarray
    pair_dihedral: np.ndarray
    area: np.ndarray
    pair_continuation: np.ndarray | None = None

    @property
    def n_faces(self) -> int:
        return len(self.area)


def face_pairs(garment: Garment) -> FacePairs:
    """Undirected face pairs sharing an edge, with edge length (relative), dihedral angle and face area."""
    F = np.ascontiguousarray(garment.faces, dtype=np.int64)
    V, _ = normalised_vertices(garment)
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    dblarea = np.linalg.norm(cross, axis=1)
    fn = np.divide(cross, dblarea[:, None], out=np.zeros_like(cross), where=dblarea[:, None] > 0)
    topo = edge_topology(F)
    return _face_pairs(V, F, fn, dblarea, face_adjacency(F, topo), topo, _unit(_integrated_normals(F, cross, len(V))))


def face_roughness(pairs: FacePairs) -> np.ndarray:
    """(m,) radians: each face's mean dihedral angle over its edges, weighted by their
    length.  Gathered cloth wrinkles: the roughness steps where gathers meet flat cloth
    at a seam (segment.skirts, segment.bands)."""
    n = len(pairs.area)
    weight = np.bincount(pairs.pairs.ravel(), np.repeat(pairs.pair_length, 2), n)
    bent = np.bincount(pairs.pairs.ravel(), np.repeat(pairs.pair_length * pairs.pair_dihedral, 2), n)
    return bent / np.maximum(weight, 1e-18)


def _integrated_normals(F: np.ndarray, cross: np.ndarray, n: int) -> np.ndarray:
    """(n, 3) per vertex, a third of each face's area times its normal (``cross``: the
    faces' edge cross products): the exact integral of the face normal field."""
    out = np.zeros((n, 3))
    for k in range(3):
        np.add.at(out, F[:, k], cross / 6.0)
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-18)


def _face_pairs(V, F, fn, dblarea, adj, topo, vertex_normals) -> FacePairs:
    """:func:`face_pairs` from the normalised vertices, face normals, doubled areas, face
    adjacency, edge topology and unit vertex normals."""
    fi = np.repeat(np.arange(len(F)), 3)
    fj = adj.reshape(-1)
    once = (fj >= 0) & (fi < fj)
    corner_a, corner_b = F.reshape(-1), np.roll(F, -1, axis=1).reshape(-1)
    length = np.linalg.norm(V[corner_b] - V[corner_a], axis=1)[once]
    i, j = fi[once], fj[once]
    dihedral = np.arccos(np.clip(np.einsum("ij,ij->i", fn[i], fn[j]), -1.0, 1.0))
    # A seam line runs on within SEAM_LINE_ANGLE in space or half that in the tangent
    # plane: a seam around a leg or a sleeve turns some 14 degrees an edge in space
    # and almost none on the cloth.  Test split, share of true seam length on seam
    # lines / of seam-line length on true seams: 39 / 84 % in space only, 59 / 83 %
    # with the tangent turn (67 / 82 % at the full angle, but subdivided copies then
    # fall to 39 % precision and a gored skirt's seams split in two).
    continuation = np.minimum(
        edge_continuation(V, topo.edges), 2.0 * edge_continuation(V, topo.edges, normals=vertex_normals)
    )
    continuation = _without_lattice_chains(continuation, topo, len(V))
    continuation = continuation[topo.face_edges.reshape(-1)[once]]
    return FacePairs(np.stack([i, j], axis=1), length, dihedral, dblarea / dblarea.sum(), continuation)


def _without_lattice_chains(continuation: np.ndarray, topo, n_vertices: int) -> np.ndarray:
    """``continuation`` (per edge) with the straight chains through a regular lattice set
    to pi: a chain every vertex of which has six edges, as isotropic remeshing leaves
    most of a mesh, is the remesher's, not a seam line.

    Test split of the corpus, isotropically remeshed: the graph cut then gains 0.4
    points instead of losing 0.3 (bench segment: 71.48 % after it, 71.12 % before;
    70.80 % without this rule); on the original meshes 73.36 % (73.38 %) although
    the rule drops up to 29 % of their true seam-line length (shirt_mean), subdivided
    4x 73.53 % (unchanged: the seam's original vertices keep their valences).  The
    chains are grouped where they meet, so a lattice chain crossing an irregular one
    stays (grouping only chains that run straight on through each other: 71.45 %).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    line = np.flatnonzero(continuation < SEAM_LINE_ANGLE)
    if not len(line):
        return continuation
    ends = topo.edges[line]
    graph = sp.coo_matrix((np.ones(len(line)), (ends[:, 0], ends[:, 1])), shape=(n_vertices, n_vertices))
    chain = connected_components(graph, directed=False)[1]
    irregular = np.bincount(topo.edges.reshape(-1), minlength=n_vertices) != 6
    on_line = np.unique(ends)
    chain_irregular = np.bincount(chain[on_line], weights=irregular[on_line], minlength=chain.max() + 1) > 0
    out = continuation.copy()
    out[line[~chain_irregular[chain[ends[:, 0]]]]] = np.pi
    return out


def garment_frame(garment: Garment) -> np.ndarray:
    """(3, 3) rows: right, up, front unit axes (front made orthogonal to up)."""
    up = np.asarray(garment.up, dtype=np.float64)
    front = np.asarray(garment.front, dtype=np.float64)
    front = front - up * (front @ up)
    if np.linalg.norm(front) < 1e-9:
        raise ValueError("The parameters `up` and `front` of the garment must not be parallel")
    front /= np.linalg.norm(front)
    right = np.cross(up, front)
    return np.stack([right, up, front])


def normalised_vertices(garment: Garment) -> tuple[np.ndarray, float]:
    """Vertices in the garment frame, centred on the area centroid, divided by the scale.

    Returns
    -------
    V : (n, 3) float64
    scale : float
        ``sqrt(total area)`` in the garment's units.
    """
    V = np.asarray(garment.vertices, dtype=np.float64)
    F = garment.faces
    tri = V[F]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    total = float(area.sum())
    if not np.isfinite(total) or total <= 0:
        raise ValueError("The garment has no area (all faces degenerate)")
    centre = (area[:, None] * tri.mean(axis=1)).sum(axis=0) / total
    scale = float(np.sqrt(total))
    return (V - centre) @ garment_frame(garment).T / scale, scale


def _heat_solver(V, F, t):
    """Factorisation of (M - t L), the backward-Euler heat step, and the lumped mass M."""
    import igl
    from scipy.sparse.linalg import splu

    L = igl.cotmatrix(V, F)
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI)
    # Degenerate or isolated vertices have zero mass; a tiny floor keeps A regular.
    mass = np.maximum(M.diagonal(), 1e-12)
    M = sp.diags(mass)
    A = (M - t * L).tocsc()
    # A is symmetric positive definite: symmetric mode with no pivoting is 100x faster than the default.
    lu = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return lu, mass, L


def _moments(lu, mass, P, N_int, bnd_measure, extra=None):
    """Heat-smoothed area-weighted moments at every vertex (extra right-hand sides appended).

    ``N_int`` is the integrated normal per vertex (already area weighted).
    """
    pp = np.stack(
        [P[:, 0] ** 2, P[:, 1] ** 2, P[:, 2] ** 2, P[:, 0] * P[:, 1], P[:, 0] * P[:, 2], P[:, 1] * P[:, 2]], 1
    )
    rhs = np.concatenate([P, pp], axis=1) * mass[:, None]
    rhs = np.concatenate(
        [rhs, N_int, mass[:, None], bnd_measure[:, None]] + ([extra] if extra is not None else []), axis=1
    )
    return lu.solve(rhs)


def _scale_descriptors(sol, P, r):
    """Per-vertex descriptors from smoothed moments: mean normal, offset, PCA, boundary density."""
    w = np.maximum(sol[:, 12:13], 1e-12)  # smoothed constant: renormalise (mass at the rim leaks)
    mean = sol[:, 0:3] / w
    pp = sol[:, 3:9] / w
    sn = sol[:, 9:12] / w
    cov = np.empty((len(P), 3, 3))
    cov[:, 0, 0] = pp[:, 0] - mean[:, 0] ** 2
    cov[:, 1, 1] = pp[:, 1] - mean[:, 1] ** 2
    cov[:, 2, 2] = pp[:, 2] - mean[:, 2] ** 2
    cov[:, 0, 1] = cov[:, 1, 0] = pp[:, 3] - mean[:, 0] * mean[:, 1]
    cov[:, 0, 2] = cov[:, 2, 0] = pp[:, 4] - mean[:, 0] * mean[:, 2]
    cov[:, 1, 2] = cov[:, 2, 1] = pp[:, 5] - mean[:, 1] * mean[:, 2]
    eig = np.linalg.eigvalsh(cov)[:, ::-1]
    pca = np.sqrt(np.maximum(eig, 0.0)) / r
    offset = (mean - P) / r
    sn_len = np.linalg.norm(sn, axis=1, keepdims=True)
    # Boundary line density: integral of the heat kernel over the rim, times r (dimensionless).
    bnd = sol[:, 13:14] * r
    return sn, offset, np.concatenate([sn_len, pca, bnd], axis=1)


def face_graph_features(garment: Garment) -> FaceGraph:
    """Build the face graph of ``garment`` and its features.

    Parameters
    ----------
    garment : Garment
        Any triangle mesh; only geometry is used (no labels, UVs or groups).

    Returns
    -------
    FaceGraph
    """
    import igl

    F = np.ascontiguousarray(garment.faces, dtype=np.int64)
    m = len(F)
    if m == 0:
        raise ValueError("The parameter `garment` has no faces")
    V, scale = normalised_vertices(garment)
    n = len(V)

    tri = V[F]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    cross = np.cross(e1, e2)
    dblarea = np.linalg.norm(cross, axis=1)
    area = 0.5 * dblarea
    fn = np.divide(cross, dblarea[:, None], out=np.zeros_like(cross), where=dblarea[:, None] > 0)
    cen = tri.mean(axis=1)

    # Vertex normals (area weighted) for the smoothed normal field.
    # Integrated normal per vertex (a third of each face's area times its normal): the exact
    # integral of the face normal field, so its smoothing does not change under refinement.
    vn_int = _integrated_normals(F, cross, n)
    vn = _unit(vn_int)

    # Boundary edges: line measure per vertex (half of each adjacent rim edge's length).
    topo = edge_topology(F)
    adj = face_adjacency(F, topo)
    corner_a, corner_b = F, np.roll(F, -1, axis=1)
    elen = np.linalg.norm(V[corner_b] - V[corner_a], axis=2)  # (m, 3) length of face edge k
    rim = adj < 0
    bnd_measure = np.zeros(n)
    np.add.at(bnd_measure, corner_a[rim], 0.5 * elen[rim])
    np.add.at(bnd_measure, corner_b[rim], 0.5 * elen[rim])
    loops = major_loops(V, F)

    Vf = np.asfortranarray(V)
    Fi = np.asfortranarray(F.astype(np.int32))
    interior = bnd_measure == 0
    descriptors = []
    for i, r in enumerate(RADII):
        lu, mass, L = _heat_solver(Vf, Fi, 0.5 * r * r)
        extra = None
        if i == 0:
            # Mean curvature from the cotangent Laplacian (igl's L is negative semi-definite),
            # Gaussian curvature (angle defect, already integrated) and face count, all
            # smoothed in the same solve as the moments.  Unsmoothed curvature is left out:
            # it is mostly tessellation noise and changes with density.
            hn = -(L @ V) / (2.0 * mass[:, None])
            h = np.einsum("ij,ij->i", hn, vn)
            kg = np.where(interior, igl.gaussian_curvature(Vf, Fi), 0.0)
            count = np.bincount(F.reshape(-1), minlength=n) / 3.0
            extra = np.stack([h * mass, kg, count], axis=1)
        sol = _moments(lu, mass, V, vn_int, bnd_measure, extra)
        descriptors.append(_scale_descriptors(sol, V, r))
        if i == 0:
            smooth_mass = np.maximum(sol[:, 12], 1e-12)
            h_smooth, k_smooth, faces_per_area = (sol[:, 14 + k] / smooth_mass for k in range(3))

    def to_face(x):
        return x[F].mean(axis=1)

    (sn1, off1, sc1), (sn2, off2, sc2) = descriptors
    # Smoothed face count per unit area: area * that is the face's area relative to its neighbours'.
    faces_per_area = to_face(faces_per_area)
    log_rel_area = np.log(np.clip(area * np.maximum(faces_per_area, 1e-12), 1e-3, 1e3))

    node = np.concatenate(
        [
            cen,
            fn,
            to_face(sn1),
            to_face(sn2),
            to_face(off1),
            to_face(off2),
            to_face(sc1),
            to_face(sc2),
            np.tanh(0.05 * to_face(h_smooth))[:, None],
            np.tanh(0.01 * to_face(k_smooth))[:, None],
            log_rel_area[:, None],
            to_face(loop_distance_features(V, F, loops)),
        ],
        axis=1,
    )

    # ---- edges: interior face pairs
    fi = np.repeat(np.arange(m), 3)
    fj = adj.reshape(-1)
    keep = (fj >= 0) & (fi != fj)
    src_nb, dst_nb = fj[keep], fi[keep]  # message from neighbour to face
    mid = 0.5 * (V[corner_a] + V[corner_b]).reshape(-1, 3)[keep]
    lens = elen.reshape(-1)[keep]
    d = cen[src_nb] - cen[dst_nb]
    dist = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
    cosang = np.clip(np.einsum("ij,ij->i", fn[src_nb], fn[dst_nb]), -1.0, 1.0)
    angle = np.arccos(cosang)
    convex = (np.einsum("ij,ij->i", d, fn[dst_nb]) < 0).astype(np.float64)
    signed = np.where(convex > 0, angle, -angle)
    local = np.sqrt(np.maximum(0.5 * (area[src_nb] + area[dst_nb]), 1e-18))
    edge_nb = np.concatenate(
        [
            d / dist[:, None],
            (mid - cen[dst_nb]) / local[:, None],
            (lens / local)[:, None],
            signed[:, None],
            convex[:, None],
            np.tanh(signed / dist * RADII[0])[:, None],
            np.zeros((len(d), 1)),
        ],
        axis=1,
    )
    loop = np.arange(m)
    edge_self = np.zeros((m, N_EDGE))
    edge_self[:, -1] = 1.0
    src = np.concatenate([src_nb, loop])
    dst = np.concatenate([dst_nb, loop])
    edge = np.concatenate([edge_nb, edge_self])

    # Undirected pairs (each once) for the coherence loss and the graph cut.
    cut = _face_pairs(V, F, fn, dblarea, adj, topo, vn)
    cluster, csrc, cdst, cedge = _clusters(cen, area, cut.pairs)

    return FaceGraph(
        node=node.astype(np.float32),
        src=src.astype(np.int64),
        dst=dst.astype(np.int64),
        edge=edge.astype(np.float32),
        cluster=cluster,
        csrc=csrc,
        cdst=cdst,
        cedge=cedge,
        pairs=cut.pairs,
        pair_length=cut.pair_length,
        pair_dihedral=cut.pair_dihedral,
        area=cut.area,
        scale=scale,
        loops=len(loops),
        pair_continuation=cut.pair_continuation,
    )


def major_loops(V: np.ndarray, F: np.ndarray, share: float = 0.02) -> list[np.ndarray]:
    """Boundary loops at least ``share`` of the total boundary length (tiny holes ignored)."""
    from garment_studio.mesh.topology import boundary_loops

    loops = boundary_loops(F)
    lengths = [float(np.linalg.norm(V[loop] - V[np.roll(loop, -1)], axis=1).sum()) for loop in loops]
    total = sum(lengths)
    return [loop for loop, x in zip(loops, lengths) if total > 0 and x >= share * total]


def major_boundary_loops(V: np.ndarray, F: np.ndarray, share: float = 0.02) -> int:
    """Number of major boundary loops (see :func:`major_loops`), evidence of the garment type."""
    return len(major_loops(V, F, share))


def loop_distance_features(V: np.ndarray, F: np.ndarray, loops: list[np.ndarray] | None = None) -> np.ndarray:
    """(n, 5) per-vertex distances over the surface to the garment's openings, and relative height.

    Columns: distance to the top centred opening (neck or waist), to the
    bottom centred opening (hem; FAR when there is none, as on trousers), to
    the nearest side opening (sleeve end, armhole, trouser leg; FAR when none),
    to the nearest opening of any kind, and the height between the top
    opening (0) and the lowest one (1).  These tell panels apart that local
    shape cannot: a cuff lies next to a side opening, a waistband next to the
    top one, a skirt tier or a dress's waist seam at a typical relative height.

    ``V`` is in the normalised garment frame, so distances are relative to the
    scale.  Distances run along mesh edges (Dijkstra), which overestimates the
    geodesic by a few percent on any reasonably isotropic mesh, independently
    of its density.  Every column is symmetric under the left/right mirror
    and unchanged by small turns about the up axis, so the training
    augmentation leaves them alone.  ``loops``: :func:`major_loops` of the
    mesh, when the caller has them already.
    """
    from scipy.sparse.csgraph import dijkstra

    n = len(V)
    out = np.full((n, 5), FAR)
    out[:, 4] = 0.5
    loops = major_loops(V, F) if loops is None else loops
    if not loops:
        return out
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    length = np.maximum(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1), 1e-12)
    graph = sp.coo_matrix((length, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    centre = np.array([V[loop].mean(axis=0) for loop in loops])
    centred = np.abs(centre[:, 0]) < CENTRED_LOOP

    def distance(group):
        if not group:
            return np.full(n, FAR)
        sources = np.unique(np.concatenate([loops[k] for k in group]))
        d = dijkstra(graph, directed=False, indices=sources, min_only=True, limit=FAR)
        return np.minimum(d, FAR)

    top = [int(np.argmax(np.where(centred, centre[:, 1], -np.inf)))] if centred.any() else []
    bottom_centred = [k for k in np.flatnonzero(centred) if k not in top and centre[k, 1] < centre[top[0], 1]]
    bottom = [min(bottom_centred, key=lambda k: centre[k, 1])] if bottom_centred else []
    side = np.flatnonzero(~centred).tolist()
    out[:, 0] = distance(top)
    out[:, 1] = distance(bottom)
    out[:, 2] = distance(side)
    out[:, 3] = distance(list(range(len(loops))))
    y_top = centre[top[0], 1] if top else V[:, 1].max()
    y_low = centre[:, 1].min()
    if y_top - y_low > 1e-6:
        out[:, 4] = (y_top - V[:, 1]) / (y_top - y_low)
    return out


def _clusters(cen, area, pairs):
    """Geodesic-ish patches: faces in the same grid cell that are connected within it."""
    m = len(cen)
    cell = np.floor(cen / CLUSTER_CELL).astype(np.int64)
    _, cell_id = np.unique(cell, axis=0, return_inverse=True)
    cell_id = cell_id.reshape(-1)
    same = cell_id[pairs[:, 0]] == cell_id[pairs[:, 1]]
    p = pairs[same]
    graph = sp.coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(m, m))
    _, cluster = connected_components(graph, directed=False)
    cluster = cluster.astype(np.int64)
    k = int(cluster.max()) + 1
    w = np.bincount(cluster, area, minlength=k)
    ccen = (
        np.stack([np.bincount(cluster, area * cen[:, i], minlength=k) for i in range(3)], 1)
        / np.maximum(w, 1e-18)[:, None]
    )
    a, b = cluster[pairs[:, 0]], cluster[pairs[:, 1]]
    cross = a != b
    cp = np.unique(np.sort(np.stack([a[cross], b[cross]], 1), axis=1), axis=0)
    csrc = np.concatenate([cp[:, 0], cp[:, 1], np.arange(k)])
    cdst = np.concatenate([cp[:, 1], cp[:, 0], np.arange(k)])
    cedge = np.zeros((len(csrc), 4), dtype=np.float32)
    cedge[:, :3] = (ccen[csrc] - ccen[cdst]) / CLUSTER_CELL
    cedge[len(cp) * 2 :, 3] = 1.0
    return cluster, csrc.astype(np.int64), cdst.astype(np.int64), cedge


def transform_graph(graph: FaceGraph, angle: float = 0.0, mirror: bool = False) -> FaceGraph:
    """Features of the garment rotated by ``angle`` (radians) about up and optionally mirrored left/right.

    Equal (up to rounding) to recomputing the features of the transformed mesh,
    because every vector channel is expressed in the garment frame and every
    other channel is invariant.
    """
    c, s = np.cos(angle), np.sin(angle)
    # Rotation about y acting on (x, y, z); mirror negates x after rotating.
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=np.float32)
    if mirror:
        R = np.diag([-1.0, 1.0, 1.0]).astype(np.float32) @ R

    def apply(x, starts):
        x = x.copy()
        for i in starts:
            x[:, i : i + 3] = x[:, i : i + 3] @ R.T
        return x

    cedge = graph.cedge.copy()
    cedge[:, :3] = cedge[:, :3] @ R.T
    from dataclasses import replace

    return replace(graph, node=apply(graph.node, NODE_VECTORS), edge=apply(graph.edge, EDGE_VECTORS), cedge=cedge)

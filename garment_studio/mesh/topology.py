"""Mesh topology: edges, face adjacency, boundary loops, components, panels.

All functions take plain arrays: ``faces`` is (m, 3) int64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as _cc


@dataclass(frozen=True)
class EdgeTopology:
    """Unique undirected edges of a triangle mesh.

    Attributes
    ----------
    edges : (e, 2) int64
        Vertex pairs, smaller index first.
    face_edges : (m, 3) int64
        Edge index of face edge k (corners k and k+1).
    face_count : (e,) int64
        Number of faces using each edge (1 boundary, 2 interior, >2 non-manifold).
    """

    edges: np.ndarray
    face_edges: np.ndarray
    face_count: np.ndarray

    @property
    def boundary(self) -> np.ndarray:
        """(e,) bool, edges used by exactly one face."""
        return self.face_count == 1

    @property
    def non_manifold(self) -> np.ndarray:
        """(e,) bool, edges used by more than two faces."""
        return self.face_count > 2


def _directed_edges(faces: np.ndarray) -> np.ndarray:
    """(m, 3, 2) the directed edges (corner k, corner k+1) of every face."""
    return np.stack([faces, np.roll(faces, -1, axis=1)], axis=2)


def edge_topology(faces: np.ndarray) -> EdgeTopology:
    """Unique undirected edges of ``faces`` and which faces use them."""
    faces = np.asarray(faces, dtype=np.int64)
    directed = _directed_edges(faces).reshape(-1, 2)
    undirected = np.sort(directed, axis=1)
    # One integer key per vertex pair (lexicographic order kept): a 1D unique is
    # several times faster than np.unique(axis=0).
    n = int(undirected.max()) + 1 if len(undirected) else 1
    keys, inverse, counts = np.unique(undirected[:, 0] * n + undirected[:, 1], return_inverse=True, return_counts=True)
    return EdgeTopology(
        edges=np.stack([keys // n, keys % n], axis=1),
        face_edges=inverse.reshape(-1, 3),
        face_count=counts,
    )


# A chain of mesh edges is a seam line where every edge within SEAM_LINE_REACH
# edges along it runs on within SEAM_LINE_ANGLE (see edge_continuation).  A mesh
# where such chains are common (a regular grid, over 60 %) tells no seam apart: above
# SEAM_LINE_COMMON of the edge length none counts.  Corpus meshes: up to 3.8 %, a
# share that grows as a mesh gets coarser (seam length over all edge length).
SEAM_LINE_ANGLE = np.deg2rad(10.0)
SEAM_LINE_REACH = 3
SEAM_LINE_COMMON = 0.25


def seam_line_edges(continuation: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(e,) bool: the edges on seam lines, from their :func:`edge_continuation` and lengths
    (none where such chains are common, see SEAM_LINE_COMMON)."""
    line = np.asarray(continuation) < SEAM_LINE_ANGLE
    if np.sum(length[line]) > SEAM_LINE_COMMON * np.sum(length):
        return np.zeros_like(line)
    return line


def edge_continuation(
    vertices: np.ndarray, edges: np.ndarray, reach: int = SEAM_LINE_REACH, max_degree: int = 32, normals=None
) -> np.ndarray:
    """(e,) radians: how straight a chain of edges runs on through each edge.

    The turn of an edge at one end is the smallest turning angle from it into
    another edge there (0: a straight continuation).  Following the straightest
    continuation ``reach`` edges on from both ends, an edge's value is the
    largest turn met.  A sewing pattern's panels are meshed one by one, so a
    seam of a draped garment is a chain of mesh edges that runs on smoothly,
    while an irregular triangulation seldom does.  Test split of the corpus,
    below 10 degrees with reach 1 / 3: 12-85 / 3-78 % of the seam edges,
    0.2-1.7 / 0.0-0.2 % of the others; on remeshed copies (decimated, then
    subdivided, which leaves pairs of collinear edges) 1.3-3.8 / 0.0-0.3 % of
    all.  At a vertex an edge is compared with at most ``max_degree`` - 1 of
    the others (bounded work on fans).  With ``normals`` (per vertex, unit), the
    turns are measured in each vertex's tangent plane: how much the chain
    turns on the cloth, not with it.
    """
    V = np.asarray(vertices, dtype=np.float64)
    E = np.asarray(edges, dtype=np.int64)
    ne = len(E)
    if ne == 0:
        return np.zeros(0)
    # Incidences (vertex, edge), grouped by vertex.
    inc_v = E.T.reshape(-1)
    inc_e = np.tile(np.arange(ne), 2)
    inc_other = E[:, ::-1].T.reshape(-1)
    order = np.argsort(inc_v, kind="stable")
    inc_v, inc_e, inc_other = inc_v[order], inc_e[order], inc_other[order]
    start = np.searchsorted(inc_v, inc_v)  # first incidence of the same vertex
    degree = np.bincount(inc_v, minlength=len(V))[inc_v]
    rank = np.arange(len(inc_v)) - start
    # Direction of each edge away from the shared vertex.
    away = V[inc_other] - V[inc_v]
    if normals is not None:
        n = normals[inc_v]
        away -= np.einsum("ij,ij->i", away, n)[:, None] * n
    away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-300)
    best_cos = np.full(len(inc_v), -1.0)
    best_next = np.arange(len(inc_v))  # incidence (same vertex) of the straightest continuation
    for k in range(1, min(int(degree.max()), max_degree)):
        # Only the vertices with more than k edges have a k-th other edge: a fan of
        # many edges costs its own incidences, not every vertex's.
        i = np.flatnonzero(degree > k)
        j = start[i] + (rank[i] + k) % degree[i]
        # Coming in along edge i (direction -away_i), going out along edge j (away_j).
        cos = -np.einsum("ij,ij->i", away[i], away[j])
        better = cos > best_cos[i]
        best_cos[i[better]] = cos[better]
        best_next[i[better]] = j[better]
    turn = np.arccos(np.clip(best_cos, -1.0, 1.0))
    # Sorted incidence of the original incidence u (edge u % ne at end u // ne), and
    # the incidence of the same edge at its other vertex.
    position = np.empty(len(inc_v), dtype=np.int64)
    position[order] = np.arange(len(inc_v))
    opposite = position[(order + ne) % (2 * ne)]
    own = np.maximum(turn[position[:ne]], turn[position[ne:]])
    along = own.copy()
    # Walk the chain ``reach`` edges on from both ends of every edge.
    at = position.copy()  # the walker that set out from each edge's end (original order)
    for _ in range(reach):
        at = opposite[best_next[at]]
        along = np.maximum(along, np.maximum(own[inc_e[at[:ne]]], own[inc_e[at[ne:]]]))
    return along


def face_adjacency(faces: np.ndarray, topo: EdgeTopology | None = None) -> np.ndarray:
    """(m, 3) int64: the face across each face edge, -1 on a boundary.

    On a non-manifold edge (more than two faces) one of the other faces is given.
    ``topo``: the faces' :func:`edge_topology`, when the caller has it already.
    """
    faces = np.asarray(faces, dtype=np.int64)
    m = len(faces)
    topo = edge_topology(faces) if topo is None else topo
    edge_of = topo.face_edges.reshape(-1)
    order = np.argsort(edge_of, kind="stable")
    sorted_edges = edge_of[order]
    starts = np.searchsorted(sorted_edges, np.arange(len(topo.edges)))
    # For every half-edge pick the next half-edge of the same edge (cyclically).
    position = np.empty_like(order)
    position[order] = np.arange(len(order))
    rank = position - starts[edge_of]
    count = topo.face_count[edge_of]
    partner_slot = starts[edge_of] + (rank + 1) % count
    partner = order[partner_slot] // 3
    out = np.where(count > 1, partner, -1).reshape(m, 3)
    return out.astype(np.int64)


def face_angles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m, 3) interior angle of every face at each corner (radians)."""
    p = np.asarray(vertices, dtype=np.float64)[faces]
    out = np.empty((len(faces), 3))
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        out[:, k] = np.arccos(np.clip(cos, -1.0, 1.0))
    return out


def face_graph(faces: np.ndarray) -> sp.csr_matrix:
    """Sparse symmetric (m, m) adjacency of faces sharing an edge."""
    adj = face_adjacency(faces)
    rows = np.repeat(np.arange(len(faces)), 3)
    cols = adj.reshape(-1)
    keep = cols >= 0
    m = len(faces)
    graph = sp.coo_matrix((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(m, m)).tocsr()
    return ((graph + graph.T) > 0).astype(np.int8).tocsr()


def connected_components(faces: np.ndarray) -> tuple[int, np.ndarray]:
    """Edge-connected components of faces: (count, (m,) component id per face)."""
    if len(faces) == 0:
        return 0, np.zeros(0, dtype=np.int64)
    n, comp = _cc(face_graph(faces), directed=False)
    return int(n), comp.astype(np.int64)


def boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Ordered boundary loops as arrays of vertex indices, longest first.

    Loops follow the faces' orientation (the surface lies to the left).  Where
    a vertex has several outgoing boundary edges (a pinch point) the loops are
    still closed, each edge used once.
    """
    faces = np.asarray(faces, dtype=np.int64)
    topo = edge_topology(faces)
    directed = _directed_edges(faces).reshape(-1, 2)
    on_boundary = topo.boundary[topo.face_edges.reshape(-1)]
    bedges = directed[on_boundary]
    if len(bedges) == 0:
        return []
    outgoing: dict[int, list[int]] = {}
    for i, (a, _b) in enumerate(bedges):
        outgoing.setdefault(int(a), []).append(i)
    used = np.zeros(len(bedges), dtype=bool)
    loops = []
    for start in range(len(bedges)):
        if used[start]:
            continue
        loop = []
        edge = start
        while not used[edge]:
            used[edge] = True
            a, b = bedges[edge]
            loop.append(int(a))
            nxt = [e for e in outgoing.get(int(b), []) if not used[e]]
            if not nxt:
                break
            edge = nxt[0]
        loops.append(np.array(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


@dataclass(frozen=True)
class Panel:
    """The faces of one label, as a mesh of their own.

    Attributes
    ----------
    label : int
        The label in the garment.
    name : str
        The label's name.
    vertices : (k, 3) float64
    faces : (p, 3) int64
        Indices into ``vertices``.
    vertex_map : (k,) int64
        Garment vertex index of each panel vertex.
    face_map : (p,) int64
        Garment face index of each panel face.
    """

    label: int
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    vertex_map: np.ndarray
    face_map: np.ndarray


def submesh(vertices: np.ndarray, faces: np.ndarray, face_ids: np.ndarray):
    """Faces ``face_ids`` as their own mesh: (V, F, vertex_map)."""
    sub = np.asarray(faces)[face_ids]
    vertex_map, local = np.unique(sub.reshape(-1), return_inverse=True)
    return np.asarray(vertices)[vertex_map], local.reshape(-1, 3).astype(np.int64), vertex_map.astype(np.int64)


def extract_panel(garment, label: int | str) -> Panel:
    """The faces of one label of ``garment`` as a :class:`Panel`."""
    if garment.labels is None:
        raise ValueError("The parameter `garment` has no labels")
    if isinstance(label, str):
        label = garment.label_of(label)
    face_map = np.flatnonzero(garment.labels == label)
    V, F, vmap = submesh(garment.vertices, garment.faces, face_map)
    name = garment.label_names[label] if 0 <= label < len(garment.label_names) else str(label)
    return Panel(label=int(label), name=name, vertices=V, faces=F, vertex_map=vmap, face_map=face_map)


@dataclass(frozen=True)
class PanelShape:
    """Topological class of a panel.

    ``kind`` is one of ``"disk"`` (one piece, one boundary loop: flattens as is),
    ``"disk_with_holes"`` (one piece, several loops), ``"closed"`` (a piece with no
    boundary, e.g. an uncut tube closed at both ends), ``"pieces"`` (several
    components) or ``"empty"``.
    """

    kind: str
    n_components: int
    n_loops: int
    euler: int

    def describe(self) -> str:
        if self.kind == "disk":
            return "a single piece with one outline"
        if self.kind == "disk_with_holes":
            return f"a single piece with {self.n_loops - 1} hole(s) or an uncut tube ({self.n_loops} outlines)"
        if self.kind == "closed":
            return "a closed surface with no outline"
        if self.kind == "pieces":
            return f"{self.n_components} separate pieces"
        return "empty"


def classify_panel(faces: np.ndarray) -> PanelShape:
    """Classify a panel's faces as disk, disk with holes, closed or several pieces."""
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return PanelShape("empty", 0, 0, 0)
    n_comp, _ = connected_components(faces)
    loops = boundary_loops(faces)
    topo = edge_topology(faces)
    n_vertices = len(np.unique(faces))
    euler = n_vertices - len(topo.edges) + len(faces)
    if n_comp > 1:
        kind = "pieces"
    elif not loops:
        kind = "closed"
    elif len(loops) == 1 and euler == 1:
        kind = "disk"
    else:
        kind = "disk_with_holes"
    return PanelShape(kind, n_comp, len(loops), int(euler))

"""Garments assembled from sewing patterns alone, for training the segmentation.

The draped corpus is small; GarmentCode specifications (patterns with no 3D
mesh) cover many more designs.  :func:`assemble` turns one into a labelled 3D
garment: every panel is triangulated in its own 2D frame, placed where the
specification puts it around the body, and the stitches are pulled shut while
the cloth keeps its pattern's edge lengths, then welded.  It is not a drape:
there is no body and no gravity, so the folds and the fit around the body are
missing (a full circle skirt stands out level like an umbrella; pulling the
skirt panels down from a pinned top band did not make those hang), but which
panel sits where, facing which way, and how the panels meet is that of the
garment.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from garment_studio.export.garmentcode import check_spec, euler_xyz_to_matrix
from garment_studio.mesh.garment import Garment
from garment_studio.mesh.topology import edge_topology, face_adjacency
from garment_studio.pattern.spec import Spec, SpecError, read_spec


def _edge_counts(spec: Spec, spacing: float) -> dict[tuple[str, int], int]:
    """Segments per edge: about ``spacing`` long, equal on the two sides of every stitch."""
    counts = {
        (name, e.index): max(1, int(np.ceil(e.length / spacing))) for name, edges in spec.panels.items() for e in edges
    }
    for _ in range(len(spec.stitches) + 1):  # an edge may be in several stitches: settle the maximum
        changed = False
        for st in spec.stitches:
            n = max(counts[st.a], counts[st.b])
            if counts[st.a] != n or counts[st.b] != n:
                counts[st.a] = counts[st.b] = n
                changed = True
        if not changed:
            break
    return counts


def _triangulate(outline: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points (outline first, then a triangular lattice inside) and faces of a 2D polygon.

    A Delaunay triangulation, keeping the triangles whose centre lies inside
    the outline.  Lattice points keep half a spacing from the outline, so its
    edges come out as triangle edges except, at times, in the tip of a narrow
    wedge (a dart), which then loses a sliver.
    """
    import shapely
    from scipy.spatial import Delaunay

    # A self-crossing outline (a panel drawn as a bow tie) keeps all its lobes.
    parts = shapely.get_parts(shapely.make_valid(shapely.Polygon(outline)))
    poly = shapely.MultiPolygon([g for g in parts if isinstance(g, shapely.Polygon)])
    if poly.area < 0.5 * spacing**2:
        raise ValueError("its outline encloses no area")
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    row = spacing * np.sqrt(3) / 2
    ys = np.arange(lo[1] + row / 2, hi[1], row)
    lattice = []
    for i, y in enumerate(ys):
        xs = np.arange(lo[0] + (i % 2) * spacing / 2, hi[0], spacing)
        lattice.append(np.column_stack([xs, np.full(len(xs), y)]))
    inner = np.concatenate(lattice) if lattice else np.zeros((0, 2))
    if len(inner):
        keep = shapely.contains_xy(poly, inner[:, 0], inner[:, 1])
        inner = inner[keep]
        dist = shapely.distance(shapely.points(inner), poly.boundary) if len(inner) else np.zeros(0)
        inner = inner[dist > 0.5 * spacing]
    points = np.concatenate([outline, inner])
    tri = Delaunay(points).simplices
    centre = points[tri].mean(axis=1)
    tri = tri[shapely.contains_xy(poly, centre[:, 0], centre[:, 1])]
    a, b, c = (points[tri[:, k]] for k in range(3))
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    solid = np.abs(cross) > 1e-6 * spacing**2
    tri, cross = tri[solid], cross[solid]
    tri[cross < 0] = tri[cross < 0][:, ::-1]  # counter-clockwise
    if len(tri) == 0:
        raise ValueError("no triangle lies inside its outline")
    return points, tri


def _flexion_pairs(tri: np.ndarray, topo) -> np.ndarray:
    """(k, 2) the two far corners of every pair of triangles sharing an edge.

    Held at their distance in the flat pattern they give the cloth bending
    stiffness, as flexion springs do in mass-spring cloth: a fold around a
    body costs little, a crease within one triangle width a lot, so the
    relaxation cannot crumple the panels into accordion folds.
    """
    across = face_adjacency(tri, topo)
    f, k = np.nonzero(across > np.arange(len(tri))[:, None])  # every shared edge once
    g = across[f, k]
    far_g = tri[g].sum(axis=1) - tri[f, k] - tri[f, (k + 1) % 3]  # edge k joins corners k and k + 1
    return np.column_stack([tri[f, (k + 2) % 3], far_g])


def _even_points(edge, n: int) -> np.ndarray:
    """(n + 1, 2) points at equal arc length along a specification edge (a Bezier's parameter is not)."""
    dense = edge.points(8 * n + 1)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    at = np.linspace(0.0, arc[-1], n + 1)
    return np.column_stack([np.interp(at, arc, dense[:, 0]), np.interp(at, arc, dense[:, 1])])


def sew(spec: Spec, placements: dict, spacing: float = 2.0):
    """The panels triangulated and placed in 3D, and which of their vertices the stitches join.

    Returns (vertices (n, 3) as placed, faces (m, 3), face panel index (m,),
    rest edges (k, 2) with their pattern lengths (k,), stitched vertex pairs
    (s, 2), and the welded vertex of every vertex (n,)).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    counts = _edge_counts(spec, spacing)
    pts3, faces, panel_of, edges, lengths = [], [], [], [], []
    edge_ids: dict[tuple[str, int], np.ndarray] = {}  # vertex ids along each edge, start to end
    offset = 0
    for p, name in enumerate(spec.panel_order):
        outline, ids = [], []
        for e in spec.panels[name]:
            n = counts[(name, e.index)]
            ids.append((e.index, np.arange(len(outline), len(outline) + n + 1)))
            outline.extend(_even_points(e, n)[:-1])  # the last point is the next edge's first
        for index, idx in ids:
            edge_ids[(name, index)] = offset + idx % len(outline)
        try:
            points, tri = _triangulate(np.asarray(outline), spacing)
        except (ValueError, RuntimeError) as exc:  # scipy's QhullError is a RuntimeError
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise SpecError(f"{spec.source or 'specification'}: panel {name!r} cannot be meshed ({reason})") from None
        translation, rotation = placements[name]
        pts3.append(np.column_stack([points, np.zeros(len(points))]) @ euler_xyz_to_matrix(rotation).T + translation)
        faces.append(tri + offset)
        panel_of.append(np.full(len(tri), p))
        topo = edge_topology(tri)
        local = np.concatenate([topo.edges, _flexion_pairs(tri, topo)])
        edges.append(local + offset)
        lengths.append(np.linalg.norm(points[local[:, 0]] - points[local[:, 1]], axis=1))
        offset += len(points)
    pairs = []
    for st in spec.stitches:
        # GarmentCode's panels all run counter-clockwise seen from outside, so two sewn
        # edges run against each other, unless the stitch joins right side to wrong side.
        a, b = edge_ids[st.a], edge_ids[st.b]
        pairs.append(np.column_stack([a, b if st.right_wrong else b[::-1]]))
    pairs = np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)
    # Welded vertices: the connected pieces of the stitch graph.
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(offset, offset))
    weld = connected_components(graph, directed=False)[1]
    return (
        np.concatenate(pts3),
        np.concatenate(faces),
        np.concatenate(panel_of),
        np.concatenate(edges),
        np.concatenate(lengths),
        pairs[pairs[:, 0] != pairs[:, 1]],
        weld,
    )


def relax(x, edges, lengths, pairs, iterations: int = 400, sweeps: int = 6):
    """Close the stitches slowly while the cloth keeps its pattern's edge lengths.

    Jacobi position-based dynamics: every iteration the stitched pairs may be
    a little less far apart than before (closed at two thirds of the
    iterations), and each edge is pulled towards its length in the pattern.
    Closing slowly lets the panels move instead of crumpling, which welding
    them at once does (the welded seams start stretched many times over).
    The panels start around the body, so the tubes they close into stay open
    (a pressure inside them changed little).
    """
    import scipy.sparse as sp

    x = np.array(x, dtype=np.float64)
    ends = np.concatenate([edges, pairs])
    gap0 = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    close = max(1, int(2 * iterations / 3))
    degree = np.maximum(np.bincount(ends.ravel(), minlength=len(x)), 1).astype(np.float64)
    # Every constraint moves its two ends towards each other by half its error
    # (Jacobi: all at once, averaged per vertex, over-relaxed by 1.5).
    k = np.arange(len(ends))
    scatter = sp.csr_matrix(
        (np.concatenate([np.ones(len(ends)), -np.ones(len(ends))]), (ends.T.ravel(), np.concatenate([k, k]))),
        shape=(len(x), len(ends)),
    )
    scatter = sp.diags(1.5 / degree) @ scatter
    is_pair = np.arange(len(ends)) >= len(edges)
    target = np.concatenate([lengths, np.zeros(len(pairs))])
    for it in range(iterations):
        target[is_pair] = gap0 * max(0.0, 1.0 - (it + 1) / close)
        for _ in range(sweeps):
            d = x[ends[:, 1]] - x[ends[:, 0]]
            length = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
            error = length - target
            error[is_pair] = np.maximum(error[is_pair], 0.0)  # a stitch only pulls
            x += scatter @ ((0.5 * error / length)[:, None] * d)
    return x


def assemble(path, spacing: float = 2.0, iterations: int = 400) -> Garment:
    """A labelled 3D garment (cm, Y up, facing +Z) from a GarmentCode ``*_specification.json``.

    ``spacing`` is the mesh's edge length in the specification's units (cm in
    all of GarmentCode's).  Face labels are the specification's panel names.
    Raises :class:`SpecError`, naming the file, for one that cannot be sewn.
    """
    from garment_studio.mesh.validate import orient_consistently

    spec = read_spec(path)
    raw = json.loads(Path(path).read_text(encoding="utf-8"))
    problems = check_spec(raw)  # edges chain into loops, placements are there...
    if problems:
        raise SpecError(f"{path}: {problems[0]}")
    panels = raw["pattern"]["panels"]
    cm = 100.0 / float(raw.get("properties", {}).get("units_in_meter", 100))
    placements = {
        n: (np.asarray(panels[n].get("translation", (0, 0, 0)), float), panels[n].get("rotation", (0, 0, 0)))
        for n in spec.panel_order
    }
    x, faces, panel, edges, lengths, pairs, weld = sew(spec, placements, spacing)
    x = relax(x, edges, lengths, pairs, iterations)
    welded = np.zeros((weld.max() + 1, 3))
    np.add.at(welded, weld, x)
    welded /= np.bincount(weld)[:, None]
    faces = weld[faces]
    good = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    # One winding over the whole surface (each panel was triangulated in its own frame).
    faces, _ = orient_consistently(faces[good])
    # Drop the vertices no face kept (a dart tip's sliver, a zero-length edge).
    used, faces = np.unique(faces, return_inverse=True)
    return Garment(
        welded[used] * cm,
        faces.reshape(-1, 3),
        labels=panel[good].astype(np.int64),
        label_names=tuple(spec.panel_order),
        units="cm",
        source=spec.source,
    )


# The corpus's garment categories, by the garment type of a specification's panels.
CATEGORY_OF_TYPE = {"top": "tshirt", "dress": "dress", "skirt": "skirt", "pants": "pants"}


@dataclass(frozen=True)
class SpecGarment:
    """A training garment assembled from a specification (a stand-in for a corpus garment).

    Its design is its own: the specifications are independent draws from
    GarmentCode's design space, none of them a corpus garment's design.
    """

    name: str
    category: str
    path: Path
    spacing: float = 3.0
    split: str | None = None

    @property
    def design(self) -> str:
        return self.name

    def load(self, labels: bool = True) -> Garment:
        g = assemble(self.path, self.spacing)
        return g if labels else g.with_labels(None)


def spec_garments(folder, spacing: float = 3.0) -> list[SpecGarment]:
    """The specifications under ``folder`` whose garment type is a corpus category (no jumpsuits yet)."""
    from garment_studio.pattern.from_spec import garment_type_of
    from garment_studio.pattern.labels import canonical_label

    out = []
    for path in sorted(Path(folder).glob("*_specification.json")):
        spec = read_spec(path)
        kind = garment_type_of(canonical_label(n, warn=False) for n in spec.panel_order)
        if kind in CATEGORY_OF_TYPE:
            out.append(
                SpecGarment(path.name.removesuffix("_specification.json"), CATEGORY_OF_TYPE[kind], path, spacing)
            )
    return out

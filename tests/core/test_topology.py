import numpy as np

from garment_studio.mesh.procedural import flat_panel, grid, seamed_sheet, tube_garment
from garment_studio.mesh.topology import (
    boundary_loops,
    classify_panel,
    connected_components,
    edge_continuation,
    edge_topology,
    extract_panel,
    face_adjacency,
)


def test_face_adjacency_is_symmetric_and_marks_boundary():
    _, faces = grid(4, 3)
    adj = face_adjacency(faces)
    for f in range(len(faces)):
        for g in adj[f]:
            if g >= 0:
                assert f in adj[g]
    topo = edge_topology(faces)
    assert (adj < 0).sum() == topo.boundary.sum() == 2 * (4 + 3)


def test_boundary_loop_of_grid_is_ordered_and_closed():
    uv, faces = grid(5, 5)
    (loop,) = boundary_loops(faces)
    assert len(loop) == 20
    steps = np.linalg.norm(np.diff(uv[np.r_[loop, loop[:1]]], axis=0), axis=1)
    assert np.allclose(steps, 0.2)
    # surface to the left: the loop runs counter-clockwise, positive signed area
    x, y = uv[loop].T
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_tube_halves_are_disks_and_whole_tube_has_two_loops():
    g = tube_garment(n_around=24, n_up=6)
    assert len(boundary_loops(g.faces)) == 2
    assert classify_panel(g.faces).kind == "disk_with_holes"
    for name in ("front", "back"):
        panel = extract_panel(g, name)
        assert classify_panel(panel.faces).kind == "disk"
        np.testing.assert_array_equal(panel.vertices, g.vertices[panel.vertex_map])
        np.testing.assert_array_equal(panel.vertex_map[panel.faces], g.faces[panel.face_map])


def test_classify_pieces_and_closed():
    g = flat_panel(n=4)
    two = np.concatenate([g.faces, g.faces + g.n_vertices])
    assert classify_panel(two).kind == "pieces"
    assert connected_components(two)[0] == 2
    tetra = np.array([[0, 1, 2], [0, 3, 1], [1, 3, 2], [2, 3, 0]])
    assert classify_panel(tetra).kind == "closed"
    assert classify_panel(np.zeros((0, 3), dtype=np.int64)).kind == "empty"


def test_wrongly_wound_faces_are_turned_and_the_outline_closes():
    from garment_studio.mesh.validate import clean_mesh

    uv, faces = grid(6, 6)
    V = np.column_stack([uv, np.zeros(len(uv))])
    bad = faces.copy()
    turned = np.zeros(len(faces), dtype=bool)
    turned[[3, 4, 10, 40, 41]] = True  # a few faces wound the other way, as an exporter's turned-over collar
    bad[turned] = bad[turned][:, [1, 0, 2]]
    cleaned = clean_mesh(V, bad, corner_uvs=np.arange(len(faces) * 3, dtype=float).reshape(-1, 3, 1))
    assert any("turned 5 face" in n for n in cleaned.notes)
    # The faces are wound as the majority again (the first corner kept), the corner UVs follow their vertices.
    (loop,) = boundary_loops(cleaned.faces)
    assert len(loop) == 24
    for f in np.flatnonzero(turned):
        assert sorted(cleaned.faces[f]) == sorted(faces[f]) and cleaned.faces[f][0] == bad[f][0]
        assert list(cleaned.corner_uvs[f, :, 0]) == [3 * f, 3 * f + 2, 3 * f + 1]
    # A consistent mesh is left alone.
    again = clean_mesh(V, faces)
    assert not any("turned" in n for n in again.notes) and (again.faces == faces).all()


def test_seam_lines_run_straight_on_and_other_edges_seldom_do():
    g = seamed_sheet()
    topo = edge_topology(g.faces)
    turn = np.degrees(edge_continuation(g.vertices, topo.edges))
    seam = np.isclose(g.vertices[:, 0], 0.5)
    inner = topo.face_count == 2
    on_seam = seam[topo.edges].all(axis=1) & inner
    # The seam's end edges turn into the hem at 90 degrees, which the edges up to
    # SEAM_LINE_REACH (3) along the chain see too: all others run straight on.
    assert on_seam.sum() == 30 and (turn[on_seam] < 1.0).sum() == 30 - 2 * (1 + 3)
    assert np.mean(turn[inner & ~on_seam] < 6.0) < 0.02


def test_a_seam_around_a_tube_turns_in_space_but_not_on_the_cloth():
    # A sleeve-thin tube of 24 edges around: each ring edge turns 15 degrees in space
    # and none in the tube's tangent plane (a sleeve or leg seam; see _face_pairs).
    g = tube_garment(radius=5.0, height=20.0, n_around=24, n_up=8)
    topo = edge_topology(g.faces)
    V, F = g.vertices, g.faces
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    normals = np.zeros_like(V)
    np.add.at(normals, F.reshape(-1), np.repeat(cross, 3, axis=0))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    a, b = topo.edges.T
    ring = np.isclose(V[a, 1], V[b, 1]) & (topo.face_count == 2)
    in_space = np.degrees(edge_continuation(V, topo.edges))
    on_cloth = np.degrees(edge_continuation(V, topo.edges, normals=normals))
    assert ring.sum() >= 24 * 5
    assert np.all(in_space[ring] > 14.0)
    assert np.all(on_cloth[ring] < 1.0)

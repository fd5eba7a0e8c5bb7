"""Flattening engine: invariants on procedural meshes and the bundled skirt sample."""

from __future__ import annotations

import re

import numpy as np
import pytest

from garment_studio.flatten import bspline, metrics
from garment_studio.flatten.pattern_file import load_pattern, save_pattern
from garment_studio.flatten.result import to_pattern
from garment_studio.flatten.segments import segments_from_labels
from garment_studio.flatten.solver import Toggles, Weights, prepare, run, solve
from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
from garment_studio.mesh.garment import Garment
from garment_studio.mesh.procedural import flat_panel, tube_garment
from garment_studio.resources import SAMPLES

SKIRT = SAMPLES / "skirt_2002_001"


def _skirt():
    from garment_studio.mesh.io import read_mesh

    return read_mesh(SKIRT / "skirt_2002_001_sim.obj", labels=SKIRT / "skirt_2002_001_face_panels.txt", units="cm")


def _rigid_error(A, B):
    R, t = metrics._kabsch(A, B, reflect=None)
    return float(np.max(np.linalg.norm(A - (B @ R.T + t), axis=1)))


# ------------------------------------------------------------- B-splines
def test_bspline_basis_partition_and_derivative():
    knots = bspline.clamped_knots([0.3, 0.55])
    t = np.linspace(0, 1, 41)
    N = bspline.basis_matrix(knots, t)
    assert np.allclose(N.sum(axis=1), 1.0)
    assert N[0, 0] == pytest.approx(1.0) and N[-1, -1] == pytest.approx(1.0)
    h = 1e-6
    inner = t[1:-1]
    fd = (bspline.basis_matrix(knots, inner + h) - bspline.basis_matrix(knots, inner - h)) / (2 * h)
    assert np.allclose(fd, bspline.basis_matrix(knots, inner, 1), atol=1e-5)


def test_bspline_fit_reproduces_a_cubic_curve_with_clamped_ends():
    t = np.linspace(0, 1, 60)
    pts = np.column_stack([t * 100, 30 * t**3 - 20 * t**2 + 5 * t])
    tt, knots, P = bspline.fit_with_correction(pts, 1)
    assert np.allclose(P[0], pts[0]) and np.allclose(P[-1], pts[-1])
    assert metrics.spline_residual(pts, P, knots) < 0.05


# --------------------------------------------------------------- metrics
def test_stretch_metrics_of_a_scaled_layout():
    g = flat_panel(units="mm")
    V3 = g.vertices
    uv = V3[:, :2] * 0.5  # pattern half size: every 3D step is twice the pattern step
    ru, rv = metrics.stretch_ratios(V3, g.faces, uv)
    assert np.allclose(ru, 2.0) and np.allclose(rv, 2.0)
    assert metrics.stretch_D(V3, g.faces, uv) == pytest.approx(np.sqrt(2.0))
    assert np.allclose(metrics.shear_angles(V3, g.faces, uv), 0.0, atol=1e-9)
    assert metrics.flipped_faces(uv, g.faces) == 0
    assert metrics.flipped_faces(uv * [-1, 1], g.faces) == len(g.faces)


def test_outline_self_intersection_and_straightness():
    bow = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], dtype=float)
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert metrics.outline_self_intersects(bow)
    assert not metrics.outline_self_intersects(square)
    line = np.array([[0, 0], [5, 0.2], [10, 0]])
    assert metrics.straightness(line) == pytest.approx(0.2)


def test_truth_deviation_allows_reflection():
    rng = np.random.default_rng(0)
    truth = rng.random((30, 2)) * 100
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    ours = (truth * [-1, 1]) @ R.T + [5, 7]
    dev = metrics.truth_deviation(ours, truth)
    assert dev["rms_mm"] < 1e-9 and dev["max_share"] < 1e-9


def test_true_seam_length_measures_each_edge_on_its_own_face():
    # Vertex 2 is a dart's mouth: it lies at (10, 10) on face 0 and at (12, 10) on
    # face 1.  The run 1-2-3 is 10 mm along face 0 and 10 mm along face 1.
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    corners = np.array([[[0, 0], [10, 0], [10, 10]], [[0, 0], [12, 10], [2, 10]]], dtype=float)
    assert metrics.true_run_length(faces, corners, np.array([1, 2, 3])) == pytest.approx(20.0)
    # One position per vertex would take the mouth at (10, 10) on both sides: 18 mm.
    positions = metrics.truth_vertex_positions(faces, corners, 4)
    assert metrics.polyline_length(positions[[1, 2, 3]]) == pytest.approx(18.0)
    assert np.isnan(metrics.true_run_length(faces, corners, np.array([1, 3])))  # no face has that edge


def test_seams_true_length_ratio_is_the_specifications():
    # With the garment's own specification as template, every seam's ease is the ratio
    # of its two edges' lengths there; the true pattern's corners must give the same,
    # darts' mouths at seam ends included (tshirt_1001_001's side seams end at one).
    from garment_studio.bench.flatten import _match

    root = default_corpus_root()
    found = [cg for cg in iter_corpus(root) if cg.name == "tshirt_1001_001"] if root.is_dir() else []
    if not found:
        pytest.skip("corpus garment tshirt_1001_001 is not present")
    cg = found[0]
    g = cg.load()
    system = prepare(g, _match(g, "spec", cg))
    pattern = to_pattern(system, run(system, Weights(), Toggles()), Weights(), Toggles())
    seams = metrics.pattern_metrics(pattern, system.garment, cg.pattern_corners_cm())["seams"]
    sewn = [s for s in seams if not s["dart"] and min(s["length_a_mm"], s["length_b_mm"]) > 30]
    assert len(sewn) >= 6
    assert sum(abs(s["ease"] - 1.0) > 0.05 for s in sewn) >= 2  # eased ones among them
    for s in sewn:
        assert s["true_ratio"] == pytest.approx(s["ease"], abs=0.01), (s["a"], s["b"])


# ----------------------------------------------------------------- solver
def test_flat_panel_flattens_to_itself_in_mm_whatever_the_units():
    results = []
    for units, scale in (("cm", 1.0), ("m", 0.01)):
        g = flat_panel(units=units)
        g = g.replace(vertices=g.vertices * scale)
        system = prepare(g)
        step = run(system)
        uv = step.uv
        assert np.all(np.isfinite(uv))
        p = system.panels[0]
        truth_mm = g.vertices_mm[p.vmap][:, :2]
        assert _rigid_error(truth_mm, uv[p.offset : p.offset + p.n]) < 1e-3
        pattern = to_pattern(system, step, Weights(), Toggles())
        m = metrics.pattern_metrics(pattern, g)
        assert m["total"]["D"] < 1e-5 and m["total"]["flipped"] == 0
        # Warp (v) runs along the garment's up axis (Y): the 600 mm side is vertical.
        assert np.ptp(uv[:, 1]) == pytest.approx(600.0, rel=1e-3)
        results.append(step.energies["total"])
    assert results[0] == pytest.approx(results[1], abs=1e-9)


def test_energies_do_not_depend_on_mesh_density():
    energies = []
    for n_around, n_up in ((24, 12), (48, 24)):
        g = tube_garment(n_around=n_around, n_up=n_up)
        step = run(prepare(g), toggles=Toggles.none())
        energies.append(step.energies["rigid"])
        # A half cylinder is developable: it flattens with almost no stretch.
        assert step.energies["rigid"] < 1e-3
    pattern_dense = None
    del pattern_dense
    assert energies[0] == pytest.approx(energies[1], abs=2e-4)


def test_tube_segments_partners_and_straight_side_seams():
    g = tube_garment()
    match = segments_from_labels(g)
    assert set(match.panels) == {"front", "back"}
    for pb in match.panels.values():
        sewn = [s for s in pb.segments if s.partner]
        assert len(sewn) == 2  # two side seams
        assert all(s.kind == "straight" for s in sewn)
        for s in sewn:
            other = match.segment(*s.partner)
            assert set(other.vertices.tolist()) == set(s.vertices.tolist())


def test_solve_is_a_cancellable_generator_with_energies():
    g = tube_garment(n_around=24, n_up=12)
    system = prepare(g)
    gen = solve(system)
    steps = [next(gen) for _ in range(3)]
    gen.close()
    assert [s.stage for s in steps] == [1, 1, 1]
    for s in steps:
        assert s.uv.shape == (system.n_vertices, 2) and np.all(np.isfinite(s.uv))
        assert {"stretch", "rigid", "boundary", "sym", "total"} <= set(s.energies)


def test_weights_parse_and_validate():
    assert Weights.parse("5,5,5,1") == Weights()
    assert Weights.parse("boundary=2, rigid=3").boundary == 2.0
    with pytest.raises(ValueError, match="unknown weight"):
        Weights.parse("bogus=1")
    with pytest.raises(ValueError, match="must be a finite number"):
        Weights(sym=-1)


def test_bad_panels_are_reported_and_the_rest_flattens():
    tube = tube_garment(n_around=24, n_up=12)
    # A third label made of two separate triangles far from each other, and a
    # zero-area panel (its three vertices on one line).
    V = np.vstack(
        [
            tube.vertices,
            [[100, 0, 0], [101, 0, 0], [100, 1, 0], [200, 0, 0], [201, 0, 0], [200, 1, 0]],
            [[300, 0, 0], [301, 0, 0], [302, 0, 0]],
        ]
    )
    n = len(tube.vertices)
    F = np.vstack([tube.faces, [[n, n + 1, n + 2], [n + 3, n + 4, n + 5]], [[n + 6, n + 7, n + 8]]])
    labels = np.concatenate([tube.labels, [2, 2], [3]])
    g = Garment(V, F, labels=labels, label_names=("front", "back", "scraps", "sliver"), units="cm")
    system = prepare(g)
    names = [p.name for p in system.panels]
    assert "front" in names and "back" in names and "scraps" not in names and "sliver" not in names
    text = " ".join(system.problems)
    assert "'scraps'" in text and "pieces" in text
    assert "'sliver'" in text
    step = run(system)
    assert np.all(np.isfinite(step.uv))


def test_degenerate_triangles_do_not_make_nan():
    g = flat_panel(n=6)
    V = np.vstack([g.vertices, g.vertices[:1] + [0.0, 0.0, 0.0]])
    # A face that repeats a position (zero area) glued on the border.
    F = np.vstack([g.faces, [[0, len(V) - 1, 1]]])
    labels = np.zeros(len(F), dtype=np.int64)
    bad = Garment(V, F, labels=labels, label_names=("panel",), units="cm")
    system = prepare(bad)
    step = run(system)
    assert np.all(np.isfinite(step.uv))


# The seam decisions below are made on the drape's own lengths.  With the stretch prior
# the front waistband is cut 0.7 % narrower, which brings the two flattened sides of the
# front waist (421.5 / 462.0 mm in the true pattern) within what a plain seam may differ
# by, so that seam is held at 458.7 mm instead of being left free (456.8 / 465.0 mm).
def test_skirt_sample_constraints_hold_without_flips():
    g = _skirt()
    system = prepare(g, stretch_prior=False)
    off = run(system, toggles=Toggles.none())
    on = run(system)
    truth = np.load(SKIRT / "skirt_2002_001_pattern_corners_cm.npy")
    m_on = metrics.pattern_metrics(to_pattern(system, on, Weights(), Toggles()), g, truth)
    m_off = metrics.pattern_metrics(to_pattern(system, off, Weights(), Toggles.none()), g, truth)
    t_on, t_off = m_on["total"], m_off["total"]
    assert t_on["flipped"] == 0 and not t_on["self_intersecting"]
    assert t_on["straightness_max_mm"] < 0.5
    assert t_on["spline_max_mm"] < 0.5
    assert t_on["seam_mismatch_max_mm"] < 1.0
    assert t_on["D"] < 3 * t_off["D"] + 0.005
    # The constraints must not pull pieces away from the true pattern.
    assert t_on["truth_rms_share_mean"] < 1.25 * t_off["truth_rms_share_mean"] + 0.002
    # The front waist is gathered in truth (the welded mesh hides it): its length is left
    # free and reported, not forced equal.
    pattern_on = to_pattern(system, on, Weights(), Toggles())
    free = [s for s in pattern_on.seams if s.free]
    assert free and all(s.ease == 1.0 for s in free)
    assert any("left free" in p for p in pattern_on.problems)
    # Warm re-solve after a weight change starts from the previous result.
    warm = run(system, Weights(boundary=6.0), start=on)
    assert np.all(np.isfinite(warm.uv))
    assert np.max(np.abs(warm.uv - on.uv)) < 50.0


def test_seams_a_millimetre_apart_are_held_not_taken_for_gathers():
    from garment_studio.pattern.psg import extract_psg

    g = _skirt()
    system = prepare(g, extract_psg(g), stretch_prior=False)
    pattern = to_pattern(system, run(system), Weights(), Toggles())
    gaps = [float(m) for p in pattern.problems for m in re.findall(r"sides differ by ([+-]\d+) mm", p)]
    # The gathered front waist (about 10 mm) is left free; the side seams, 1 mm apart
    # after stage 1 (over 1.5 % on these short seams), are held.
    assert gaps and all(abs(gap) >= 5 for gap in gaps)
    assert sum(s.free for s in pattern.seams) == len(gaps)


def test_pattern_file_round_trip(tmp_path):
    g = tube_garment(n_around=24, n_up=12)
    system = prepare(g)
    step = run(system)
    pattern = to_pattern(system, step, Weights(), Toggles())
    path = tmp_path / "tube.pattern.json"
    save_pattern(pattern, path)
    back = load_pattern(path)
    assert [p.name for p in back.pieces] == [p.name for p in pattern.pieces]
    for a, b in zip(pattern.pieces, back.pieces, strict=True):
        assert np.allclose(a.vertices, b.vertices, atol=1e-5)
        assert np.array_equal(a.faces, b.faces)
        assert [s.name for s in a.segments] == [s.name for s in b.segments]
        assert np.array_equal(a.outline(), b.outline())
    assert back.weights == Weights().as_dict() and back.toggles == Toggles().as_dict()
    assert len(back.seams) == len(pattern.seams) == 2


def test_pattern_file_rejects_newer_versions(tmp_path):
    import json

    from garment_studio.flatten.pattern_file import PatternFileError

    path = tmp_path / "x.pattern.json"
    path.write_text(json.dumps({"format": "garment-studio.pattern", "version": 999, "pieces": []}))
    with pytest.raises(PatternFileError, match="newer"):
        load_pattern(path)
    path.write_text("{}")
    with pytest.raises(PatternFileError):
        load_pattern(path)


def test_cli_flatten_writes_pattern_obj_and_metrics(tmp_path):
    import json

    from garment_studio.cli import main

    out = tmp_path / "skirt"
    rc = main(
        [
            "flatten",
            str(SKIRT / "skirt_2002_001_sim.obj"),
            "--labels",
            str(SKIRT / "skirt_2002_001_face_panels.txt"),
            "--template",
            "none",
            "-o",
            str(out),
        ]
    )
    assert rc == 0
    pattern = load_pattern(tmp_path / "skirt.pattern.json")
    assert len(pattern.pieces) == 4
    report = json.loads((tmp_path / "skirt.json").read_text())
    assert report["total"]["flipped"] == 0 and "truth_rms_share_mean" in report["total"]
    obj = (tmp_path / "skirt.obj").read_text()
    assert obj.count("\nvt ") == 3 * 2068 and obj.count("\ng ") == 4


def test_toggles_default_and_mirror_pairs_found_on_the_shirt_sample():
    from garment_studio.mesh.io import read_mesh

    t = Toggles()
    assert t.as_dict() == {"straight": True, "curve": True, "inner": True, "seam": True, "mirror": True, "bent": False}
    shirt = SAMPLES / "shirt_mean"
    g = read_mesh(shirt / "shirt_mean_sim.obj", labels=shirt / "shirt_mean_face_panels.txt", units="cm")
    match = segments_from_labels(g)
    # Left and right pieces mirror each other through the sagittal plane.
    cross = [p for p in match.symmetric_pairs if not p.inner]
    assert len(cross) >= 8
    assert all(p.a[0].replace("right", "left") == p.b[0] or p.a[0].replace("left", "right") == p.b[0] for p in cross)


def test_straight_lines_constrain_vertices_across_the_line_only():
    # A held straight segment's rows must not pin where its vertices sit along the
    # line (that spacing comes from stage 1 and pulled pieces off their true
    # patterns): sliding a vertex along the chord costs nothing, moving it across does.
    from garment_studio.flatten.solver import _constraint_rows

    g = _skirt()
    system = prepare(g)
    run(system)
    fits = system.cache["fits"]
    _, _, _, Cn, wn = _constraint_rows(system, Weights(), Toggles(), fits)
    assert Cn.shape[0] > 0 and np.all(wn > 0)
    Z = system.cache["fit_layout"]
    n = system.n_unknowns
    checked = 0
    for p in system.panels:
        for s in p.segments:
            fit = fits[(p.name, s.name)]
            if s.kind != "straight" or "skip" in fit or len(s.verts) < 3:
                continue
            nrm = fit["normal"]
            tangent = np.array([nrm[1], -nrm[0]])
            i = p.offset + int(s.verts[len(s.verts) // 2])
            base = Cn @ Z.T.reshape(-1)
            for direction, moves in ((tangent, False), (nrm, True)):
                Z2 = Z.copy()
                Z2[i] += 5.0 * direction
                change = np.abs(Cn @ Z2.T.reshape(-1) - base).max()
                assert (change > 1.0) == moves, (p.name, s.name, direction, change)
            checked += 1
    assert checked >= 3
    assert Cn.shape[1] == 2 * n


def test_plain_seams_equal_in_polyline_length_on_the_shirt_sample():
    # The seam rows are linearised along fixed tangents; without retargeting them
    # every iteration, held plain seams of this sample differ by 0.5 mm.
    from garment_studio.mesh.io import read_mesh

    d = SAMPLES / "shirt_mean"
    g = read_mesh(d / "shirt_mean_sim.obj", labels=d / "shirt_mean_face_panels.txt", units="cm")
    system = prepare(g, segments_from_labels(g))
    step = run(system)
    assert system.cache["held_seams"]
    m = metrics.pattern_metrics(to_pattern(system, step, Weights(), Toggles()), g)
    assert m["total"]["seam_mismatch_max_mm"] < 0.1
    assert m["total"]["flipped"] == 0


def test_enforced_symmetry_residual_counts_only_the_enforced_pairs():
    # A group of mirrored segments often mixes enforced pairs with ones the drape
    # contradicts (left free): the enforced residual must not include the free ones.
    import dataclasses

    from garment_studio.mesh.io import read_mesh

    d = SAMPLES / "shirt_mean"
    g = read_mesh(d / "shirt_mean_sim.obj", labels=d / "shirt_mean_face_panels.txt", units="cm")
    system = prepare(g, segments_from_labels(g))
    step = run(system, toggles=Toggles.none())
    pattern = to_pattern(system, step, Weights(), Toggles.none())
    groups = {}
    for a, b, inner in pattern.symmetry:
        groups.setdefault((a[0], b[0], inner), []).append((a, b))
    key, pairs = max(groups.items(), key=lambda kv: len(kv[1]))
    assert len(pairs) >= 3
    free = [[list(a), list(b)] for a, b in pairs[1:]]
    toggles = dict(Toggles(mirror=True).as_dict())
    marked = dataclasses.replace(pattern, toggles=toggles, extra={**pattern.extra, "unenforced_symmetry": free})
    m = metrics.pattern_metrics(marked, g)
    entry = next(s for s in m["symmetry"] if (s["a"], s["b"], s["inner"]) == key)
    assert entry["enforced"] and entry["enforced_pairs"] == 1
    alone = dataclasses.replace(pattern, symmetry=((pairs[0][0], pairs[0][1], key[2]),), toggles=toggles)
    single = metrics.pattern_metrics(alone, g)["symmetry"][0]["residual_mm"]
    assert entry["enforced_residual_mm"] == pytest.approx(single, abs=1e-9)
    assert entry["enforced_residual_mm"] < entry["residual_mm"]
    assert m["total"]["enforced_symmetry_max_mm"] == pytest.approx(
        max(s["enforced_residual_mm"] for s in m["symmetry"] if s["enforced"])
    )


def test_enforced_symmetry_of_free_curves_counts_their_ends_only():
    # The flattening mirrors only the ends of a curve it did not hold as a spline; the
    # control points reported for it are a fit to its outline, so they must not count.
    import dataclasses

    from garment_studio.mesh.io import read_mesh

    d = SAMPLES / "shirt_mean"
    g = read_mesh(d / "shirt_mean_sim.obj", labels=d / "shirt_mean_face_panels.txt", units="cm")
    system = prepare(g, segments_from_labels(g))
    step = run(system, toggles=Toggles.none())
    pattern = to_pattern(system, step, Weights(), Toggles(mirror=True))
    by_name = {p.name: p for p in pattern.pieces}
    a, b, inner = next(
        (a, b, inner)
        for a, b, inner in pattern.symmetry
        if by_name[a[0]].segment(a[1]).kind == by_name[b[0]].segment(b[1]).kind == "curve"
        and len(by_name[a[0]].segment(a[1]).control_points) > 2
    )

    def one_pair(free: bool):
        pieces = []
        for piece in pattern.pieces:
            segs = [
                dataclasses.replace(sg, constrained=not free) if (piece.name, sg.name) in (tuple(a), tuple(b)) else sg
                for sg in piece.segments
            ]
            pieces.append(dataclasses.replace(piece, segments=segs))
        alone = dataclasses.replace(pattern, pieces=pieces, symmetry=((a, b, inner),))
        return metrics.pattern_metrics(alone, g)["symmetry"][0]

    held, free = one_pair(False), one_pair(True)
    assert held["residual_mm"] == pytest.approx(free["residual_mm"])  # the outline's symmetry, control points too
    assert held["enforced_residual_mm"] == pytest.approx(held["residual_mm"])
    # Two segments' ends always mirror onto each other up to their length difference.
    ends = lambda n: by_name[n[0]].vertices[by_name[n[0]].segment(n[1]).vertices[[0, -1]]]  # noqa: E731
    gap = abs(np.linalg.norm(np.diff(ends(a), axis=0)) - np.linalg.norm(np.diff(ends(b), axis=0)))
    assert free["enforced_residual_mm"] <= gap + 1e-6
    assert free["enforced_residual_mm"] < held["enforced_residual_mm"]


def test_bench_places_specification_corners_in_the_true_pattern_frame():
    # The corner-accuracy benchmark compares detected corners with the specification's
    # vertices, which the corpus's true patterns hold mirrored and shifted.
    from garment_studio.bench.flatten import _true_corners_mm

    spec_cm = np.array([[0.0, 0.0], [-30.0, 0.0], [-30.0, 45.0], [-12.0, 50.0], [0.0, 45.0]])
    truth_mm = spec_cm * 10.0 * np.array([-1.0, 1.0]) + np.array([3.0, 7.0])
    # Dense samples along the outline, as the mesh's face corners are.
    loop = np.vstack([truth_mm, truth_mm[:1]])
    dense = np.concatenate([a + np.linspace(0, 1, 40)[:, None] * (b - a) for a, b in zip(loop[:-1], loop[1:])])
    placed = _true_corners_mm(spec_cm, dense)
    assert np.allclose(placed, truth_mm, atol=1e-6)


def _free_straight(system) -> list:
    kinds = {(p.name, s.name): s.kind for p in system.panels for s in p.segments}
    return [k for k, f in system.cache["solved_fits"].items() if kinds[k] == "straight" and "skip" in f]


def _within_stretch_guard(system, step) -> bool:
    """Every panel that holds a straight line the drape bends past BENT_GUARD_FROM keeps its
    stretch D within BENT_STRETCH_LIMIT times its stage-1 D (a little slack for the flip repair)."""
    from garment_studio.flatten.solver import BENT_STRETCH_LIMIT

    fits = system.cache["solved_fits"]
    Z = np.concatenate([step.uv, step.control])
    stage1 = system.cache["stage1_layout"]
    for p in system.panels:
        holds = any(fits[(p.name, s.name)].get("guarded") and "skip" not in fits[(p.name, s.name)] for s in p.segments)
        block = slice(p.offset, p.offset + p.n)
        D, D1 = metrics.stretch_D(p.V3, p.faces, Z[block]), metrics.stretch_D(p.V3, p.faces, stage1[block])
        if holds and D > BENT_STRETCH_LIMIT * max(D1, 1e-3) * 1.05:
            return False
    return True


@pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
def test_straighten_bent_holds_every_straight_segment_on_its_line():
    """By default a straight side the drape bends by more than STRAIGHT_LIMIT is left free;
    ``Toggles(bent=True)`` holds it (held lines end on their chord: the line normals are refitted
    in stage 2), except on panels whose stretch would rise past BENT_STRETCH_LIMIT times stage 1's;
    the guard also holds when the toggle is turned on in a warm re-solve, as the app does."""
    from garment_studio.pattern.psg import extract_psg

    # Smallest first; every t-shirt is tried so a growing corpus cannot make it skip.
    for cg in sorted(iter_corpus(category="tshirt"), key=lambda c: c.mesh_path.stat().st_size):
        g = cg.load()
        system = prepare(g, extract_psg(g))
        default = run(system)
        free = set(_free_straight(system))
        if free:
            step = run(system, toggles=Toggles(bent=True))
            if len(_free_straight(system)) < len(free):
                break
    else:
        pytest.skip("no corpus t-shirt with a bent straight segment that can be held")
    fits = system.cache["solved_fits"]
    # Turning the toggle on frees nothing the default holds; what it leaves free, the guard released.
    assert set(_free_straight(system)) <= free
    assert all("raised the stretch D" in fits[k]["skip"] for k in free & set(_free_straight(system)))
    assert _within_stretch_guard(system, step)
    m = metrics.pattern_metrics(to_pattern(system, step, Weights(), Toggles(bent=True)), g)["total"]
    assert m["straightness_max_mm"] < 0.5
    assert m["flipped"] == 0
    # A warm re-solve with the toggle off frees them again.
    run(system, Weights(boundary=6.0), start=step)
    assert set(_free_straight(system)) == free
    # Turned on in a warm re-solve of the default result (the app's path), the guard still holds.
    system = prepare(g, extract_psg(g))
    default = run(system)
    warm = run(system, toggles=Toggles(bent=True), start=default)
    assert set(_free_straight(system)) < free
    assert _within_stretch_guard(system, warm)
    # ... and frees nothing the default holds, on every t-shirt (a panel stretched by
    # the bent lines of the panel sewn to it gets those released, not its own).
    for cg in iter_corpus(category="tshirt"):
        g = cg.load()
        system = prepare(g, extract_psg(g))
        default = run(system)
        free = set(_free_straight(system))
        warm = run(system, toggles=Toggles(bent=True), start=default)
        assert set(_free_straight(system)) <= free, cg.name
        assert _within_stretch_guard(system, warm), cg.name


@pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
def test_lines_bent_past_the_limit_are_never_straightened():
    """A "straight" side bent past BENT_MAX (a circle tier's sides that an automatic
    template calls straight) stays free with straighten bent lines on and between
    pinned corners, and turning the toggle on in a warm re-solve keeps every panel's
    stretch near the default's (skirt_1004_001's tier went from D 0.006 to 2.6 when its
    57 % bend was straightened; a 15 mm corner drag took it to 19)."""
    from garment_studio.flatten.metrics import stretch_D
    from garment_studio.flatten.solver import _hold_bent
    from garment_studio.pattern.psg import extract_psg

    def too_bent(system, share=0.25):
        """The straight segments bent past ``share`` in the layout the lines were fitted on."""
        X = system.cache["fit_layout"]
        out = []
        for p in system.panels:
            for seg in p.segments:
                pts = X[p.offset + seg.verts]
                chord = pts[-1] - pts[0]
                length = np.linalg.norm(chord)
                if seg.kind == "straight" and length > 0:
                    bend = np.abs((pts - pts[0]) @ np.array([-chord[1], chord[0]]) / length).max()
                    if bend > share * length:
                        out.append((p.name, seg.name))
        return out

    for cg in sorted(iter_corpus(category="skirt"), key=lambda c: c.mesh_path.stat().st_size):
        g = cg.load()
        system = prepare(g, extract_psg(g))
        default = run(system)
        if too_bent(system):
            break
    else:
        pytest.skip("no corpus skirt with a straight segment bent past 25 %")
    lines = too_bent(system)
    assert all("skip" in _hold_bent(system.cache["fits"], True)[k] for k in lines)
    warm = run(system, toggles=Toggles(bent=True), start=default)
    fits = system.cache["solved_fits"]
    assert all("skip" in fits[k] and "raised the stretch D" not in fits[k]["skip"] for k in lines)
    for p in system.panels:
        block = slice(p.offset, p.offset + p.n)
        D0, D1 = (stretch_D(p.V3, p.faces, s.uv[block]) for s in (default, warm))
        assert D1 < 2.0 * max(D0, 1e-3), p.name
    # Every corner of the panel pinned where it lies: its too-bent sides stay free.
    p = system.panels[system.panel_index(lines[0][0])]
    corners = {p.offset + int(seg.verts[0]) for seg in p.segments}
    run(system, start=default, pins={k: tuple(default.uv[k]) for k in corners})
    fits = system.cache["solved_fits"]
    assert all("skip" in fits[k] for k in lines if k[0] == p.name)


def test_a_garment_past_the_face_limit_is_refused_with_a_message(monkeypatch):
    from garment_studio.flatten import solver

    g = tube_garment()
    monkeypatch.setattr(solver, "MAX_FACES", g.n_faces - 1)
    with pytest.raises(solver.FlattenError, match=f"{g.n_faces:,} faces.*decimate"):
        prepare(g)


def test_jitter_is_left_out_of_bends_but_shape_is_not():
    from garment_studio.flatten.solver import _bend, _without_jitter

    def bend(pts):
        """(judged, raw) bend across the x axis."""
        raw = _bend(pts, np.array([0.0, 1.0]))
        return _without_jitter(pts, lambda q: _bend(q, np.array([0.0, 1.0])), raw), raw

    x = np.arange(30) * 10.0
    zigzag = np.column_stack([x, np.where(np.arange(30) % 2, 1.0, -1.0) * np.r_[0, np.ones(28), 0]])
    judged, raw = bend(zigzag)
    assert raw == pytest.approx(1.0) and judged < 0.5 * raw
    # A real bend (an arc with a 20 mm sagitta) stays, and so does any bend of a short segment.
    arc = np.column_stack([x, 20.0 * (1 - ((x - 145) / 145) ** 2)])
    judged, raw = bend(arc)
    assert judged == pytest.approx(raw, rel=0.05)
    kink = np.array([[0.0, 0.0], [50.0, 12.0], [100.0, 0.0]])
    assert bend(kink) == (12.0, 12.0)
    # Smoothing never takes off more than half an edge.
    spike = np.column_stack([x, np.where(np.arange(30) == 15, 30.0, 0.0)])
    judged, raw = bend(spike)
    assert judged >= raw - 5.0


@pytest.mark.parametrize("name, remeshed", [("pants_1002_001", True), ("skirt_2003_002", False)])
def test_lines_held_for_want_of_jitter_do_not_tear_pieces(name, remeshed, monkeypatch):
    """A seam crossing the triangles zigzags by about an edge; the lines and curves held
    for want of that jitter are checked for what they cost, so no piece tears."""
    pytest.importorskip("gpytoolbox")
    import garment_studio.flatten.solver as solver
    from garment_studio.pattern.labels import canonical_names
    from garment_studio.pattern.psg import extract_psg
    from garment_studio.segment.remesh import isotropic_remesh

    corpus = {cg.name: cg for cg in iter_corpus(default_corpus_root())} if default_corpus_root().is_dir() else {}
    if name not in corpus:
        pytest.skip("../shared/data/garmentcode is not present")
    g = corpus[name].load()
    g = g.with_labels(g.labels, canonical_names(g.label_names, warn=False))
    g = isotropic_remesh(g) if remeshed else g
    match = extract_psg(g)

    def solve_and_measure(passes, toggles=None):
        toggles = toggles or Toggles()
        monkeypatch.setattr(solver, "JITTER_PASSES", passes)
        system = prepare(g, match)
        held = to_pattern(system, run(system, Weights(), toggles), Weights(), toggles)
        free = to_pattern(system, run(system, Weights(), Toggles.none()), Weights(), Toggles.none())
        D_held = metrics.pattern_metrics(held, system.garment)["pieces"]
        D_free = metrics.pattern_metrics(free, system.garment)["pieces"]
        worst = max(D_held[k]["D"] / D_free[k]["D"] for k in D_held)
        flips = sum(m["flipped"] for m in D_held.values())
        return sum("skip" not in f for f in system.cache["fits"].values()), worst, flips

    passes = solver.JITTER_PASSES
    held, worst, flips = solve_and_measure(passes)
    # With the straight lines off, the curves held for want of jitter are still guarded.
    _, worst_curves_only, _ = solve_and_measure(passes, Toggles(straight=False))
    # With the curves off, no curve is released for what holding it would cost.
    system = prepare(g, match)
    run(system, Weights(), Toggles(curve=False))
    kinds = {(p.name, s.name): s.kind for p in system.panels for s in p.segments}
    fits = system.cache["fits"]
    assert not [k for k, f in fits.items() if kinds[k] == "curve" and "raised the stretch" in f.get("skip", "")]
    held_raw, _, _ = solve_and_measure(0)
    # Measured: the remeshed trousers hold 32 of 62 (31 with the jitter counted as bend),
    # their worst piece at 1.95x its unconstrained D, the skirt's waistband at 1.43x.
    # Unguarded, a trouser cuff reached 156x with a flip, the waistband's curves 7.6x.
    assert held > held_raw if remeshed else held >= held_raw
    assert worst < 3.0 and flips == 0
    assert worst_curves_only < 3.0


def test_bench_sorts_seams_by_what_the_true_pattern_does():
    from garment_studio.bench.flatten import _seam_truth_lines

    def seam(la, lb, true_mismatch, free, ease=1.0):
        return {
            "a": ["skirt", "e0"],
            "b": ["waistband", "e1"],
            "garment": "g",
            "dart": False,
            "free": free,
            "ease": ease,
            "length_a_mm": la,
            "length_b_mm": lb,
            "mismatch_mm": la - ease * lb,
            "achieved_ratio": la / lb,
            "true_ratio": (lb + true_mismatch) / lb,
            "true_mismatch_mm": true_mismatch,
        }

    held = [seam(100.0, 100.2, 0.0, False), seam(200.0, 200.0, 5.0, False), seam(300.0, 300.0, -40.0, False)]
    free = [seam(130.0, 100.0, 50.0, True), seam(90.0, 100.0, -20.0, True), seam(104.0, 100.0, 1.0, True)]
    held_line, free_line = _seam_truth_lines(held + free)
    assert "held to their length: 3, within 0.20 mm" in held_line
    assert "1 of them plain" in held_line and "1 eased by 3-10 mm, 1 gathered by more" in held_line
    assert "-40 mm" in held_line  # the largest true difference
    assert "left free" in free_line and "1 of them plain" in free_line and "2 gathered by more" in free_line
    # Both gathered ones come out longer on the true pattern's side, at 60 % and 50 % of it.
    assert "2/2" in free_line and "median 55 %" in free_line
    assert _seam_truth_lines([seam(100.0, 100.0, 0.0, False) | {"dart": True}]) == []

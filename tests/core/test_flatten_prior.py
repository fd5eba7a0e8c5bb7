"""The stretch prior (flatten.prior): panels the drape stretched around the body are cut narrower."""

import numpy as np
import pytest

from garment_studio.flatten.prior import horizontal_stretch
from garment_studio.flatten.result import to_pattern
from garment_studio.flatten.solver import Toggles, Weights, prepare, run
from garment_studio.mesh.garment import Garment
from garment_studio.mesh.procedural import grid

UP_Z = np.array([0.0, 0.0, 1.0])


def _two_panels(tight_columns: int = 12, stretch: float = 1.15, up=None) -> Garment:
    """Two 400 x 600 mm pieces meshed alike (12 x 18 cells) and "draped" flat, apart: the
    ``tight`` one pulled ``stretch`` times wider, its triangles with it.  With
    ``tight_columns`` other than 12 the tight piece is meshed in 3D instead (its
    triangles as wide as the loose piece's): nothing shows it was stretched."""
    uv, faces = grid(12, 18)
    loose = np.column_stack([uv * [400.0, 600.0], np.zeros(len(uv))])
    uv_t, faces_t = grid(tight_columns, 18)
    tight = np.column_stack([uv_t[:, 0] * 400.0 * stretch + 600.0, uv_t[:, 1] * 600.0, np.zeros(len(uv_t))])
    V = np.vstack([loose, tight])
    F = np.vstack([faces, faces_t + len(loose)])
    labels = np.repeat([0, 1], [len(faces), len(faces_t)])
    frame = {}
    if up is not None:  # the same garment standing along +Z: (x, y, z) -> (x, -z, y)
        V = V[:, [0, 2, 1]] * [1.0, -1.0, 1.0]
        frame = {"up": UP_Z, "front": np.array([0.0, -1.0, 0.0])}
    return Garment(V, F, labels=labels, label_names=("loose", "tight"), units="mm", **frame)


def _widths(g: Garment, **options) -> dict[str, float]:
    system = prepare(g, **options)
    pattern = to_pattern(system, run(system, Weights(), Toggles()), Weights(), Toggles())
    # The pieces come out upright (warp along +v): the width is the u extent.
    return {p.name: float(np.ptp(p.vertices[:, 0])) for p in pattern.pieces}, pattern


@pytest.mark.parametrize("up", [None, UP_Z])
def test_a_panel_whose_triangles_the_drape_widened_is_cut_to_its_pattern_width(up):
    g = _two_panels(up=up)
    factor = horizontal_stretch(g.vertices, g.faces, g.labels, g.up)
    assert np.allclose(factor[g.labels == 0], 1.0)
    assert np.allclose(factor[g.labels == 1], 1.15, atol=0.01)
    widths, pattern = _widths(g)
    assert widths["tight"] == pytest.approx(400.0, rel=0.01)
    assert widths["loose"] == pytest.approx(400.0, rel=0.01)
    assert pattern.extra["stretch_prior"]["tight"] == pytest.approx(1.15, abs=0.01)
    # Without the prior the piece is as wide as the drape.
    widths, _ = _widths(g, stretch_prior=False)
    assert widths["tight"] == pytest.approx(460.0, rel=0.01)


def test_a_panel_meshed_evenly_on_the_drape_is_not_narrowed():
    # 14 columns over 460 mm: its triangles are as wide as the loose piece's, as on a
    # scan or an isotropic remesh, so the mesh shows no stretch.
    g = _two_panels(tight_columns=14)
    assert horizontal_stretch(g.vertices, g.faces, g.labels, g.up).max() < 1.02
    widths, _ = _widths(g)
    assert widths["tight"] == pytest.approx(460.0, rel=0.02)


def test_the_narrowing_follows_the_height_and_mirrored_panels_share_it():
    # A panel pulled 1.2x wider at the top than at its hem (a skirt stretched at the waist).
    uv, faces = grid(12, 18)
    widen = 1.0 + 0.2 * uv[:, 1]
    skirt = np.column_stack([(uv[:, 0] - 0.5) * 400.0 * widen, uv[:, 1] * 600.0, np.zeros(len(uv))])
    loose = np.column_stack([uv * [400.0, 600.0] + [700.0, 0.0], np.zeros(len(uv))])
    V = np.vstack([skirt, loose])
    F = np.vstack([faces, faces + len(uv)])
    labels = np.repeat([0, 1], len(faces))
    factor = horizontal_stretch(V, F, labels, [0.0, 1.0, 0.0])
    height = V[F].mean(axis=1)[:, 1]
    top, hem = (labels == 0) & (height > 550), (labels == 0) & (height < 50)
    assert factor[top].mean() == pytest.approx(1.19, abs=0.02) and factor[hem].mean() == pytest.approx(1.01, abs=0.02)
    # A left and a right panel whose triangles read 1.1 and 1.2 are narrowed alike, by
    # their mean, each about its own height (the right one hangs 300 mm lower).
    halves = [
        np.column_stack([uv * [400.0 * k, 600.0] + [800.0 * i, -300.0 * i], np.zeros(len(uv))])
        for i, k in enumerate((1.1, 1.2))
    ]
    V2 = np.vstack([loose, *halves])
    F2 = np.vstack([faces + k * len(uv) for k in range(3)])
    labels2 = np.repeat([0, 1, 2], len(faces))
    alone = horizontal_stretch(V2, F2, labels2, [0.0, 1.0, 0.0])
    paired = horizontal_stretch(V2, F2, labels2, [0.0, 1.0, 0.0], mirror={1: 2, 2: 1})
    assert alone[labels2 == 1].mean() == pytest.approx(1.1, abs=0.01) and alone[labels2 == 2].mean() == pytest.approx(
        1.2, abs=0.01
    )
    assert np.allclose(paired[labels2 == 1], paired[labels2 == 2]) and paired[labels2 == 1].mean() == pytest.approx(
        1.15, abs=0.01
    )


def test_a_panel_lying_flat_across_up_flattens_as_it_is():
    # A lid lying in the horizontal plane beside an upright piece: up has no direction
    # in its plane, so it has no "around" to narrow.
    uv, faces = grid(12, 12)
    lid = np.column_stack([uv[:, 0] * 300.0 + 600.0, np.full(len(uv), 600.0), uv[:, 1] * 300.0])
    upright = np.column_stack([uv * [400.0, 600.0], np.zeros(len(uv))])
    g = Garment(
        np.vstack([upright, lid]),
        np.vstack([faces, faces + len(uv)]),
        labels=np.repeat([0, 1], len(faces)),
        label_names=("upright", "lid"),
        units="mm",
    )
    system = prepare(g)
    pattern = to_pattern(system, run(system, Weights(), Toggles()), Weights(), Toggles())
    lid_piece = next(p for p in pattern.pieces if p.name == "lid")
    X = lid_piece.vertices[lid_piece.faces]
    assert np.all(np.isfinite(X))
    # Its triangles as they are in 3D (the square may lie at any angle: it has no up).
    edges = np.linalg.norm(X[:, [1, 2, 0]] - X, axis=2)
    P = g.vertices[lid_piece.vertex_ids[lid_piece.faces]]
    assert np.allclose(edges, np.linalg.norm(P[:, [1, 2, 0]] - P, axis=2), rtol=0.01)


def _tight_corpus_garments(limit: int):
    """The smallest corpus garments whose true waistband the drape stretched by over 5 % around the body."""
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus

    if not default_corpus_root().is_dir():
        pytest.skip("../shared/data/garmentcode is not present")
    out = []
    for cg in sorted(iter_corpus(default_corpus_root()), key=lambda c: c.mesh_path.stat().st_size):
        g = cg.load()
        truth = cg.pattern_corners_cm() * 10.0 / g.mm_per_unit  # mesh units
        bands = [i for i, n in enumerate(g.label_names) if n.startswith("wb_")]
        for label in bands:
            f = np.flatnonzero(g.labels == label)
            P, Q = truth[f], g.vertices[g.faces[f]]
            # 3D length of a unit step along the pattern's x (around the body), area weighted.
            A2 = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], 2)
            A3 = np.stack([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]], 2)
            ok = np.abs(np.linalg.det(A2)) > 1e-12
            along_x = np.linalg.norm(np.einsum("mij,mj->mi", A3[ok], np.linalg.inv(A2[ok])[:, :, 0]), axis=1)
            if np.average(along_x, weights=np.abs(np.linalg.det(A2[ok]))) > 1.05:
                out.append((cg, g, truth))
                break
        if len(out) == limit:
            return out
    pytest.skip("no corpus garment with a stretched waistband")


def test_corpus_waistbands_the_drape_stretched_come_out_nearer_their_patterns():
    from garment_studio.flatten.metrics import pattern_metrics
    from garment_studio.pattern.psg import extract_psg

    bands = {True: [], False: []}
    for cg, g, _ in _tight_corpus_garments(3):
        match = extract_psg(g)
        rms = {}
        for prior in (True, False):
            system = prepare(g, match, stretch_prior=prior)
            pattern = to_pattern(system, run(system, Weights(), Toggles()), Weights(), Toggles())
            pieces = pattern_metrics(pattern, system.garment, cg.pattern_corners_cm())["pieces"]
            rms[prior] = {k: m["truth"]["rms_mm"] for k, m in pieces.items()}
        for k in rms[True]:
            if k.startswith("waistband"):
                # A narrow strip's triangles show its stretch less well (skirt_1003_001's
                # waistbands: 5 % stretched, none seen), but none comes out farther.
                assert rms[True][k] < rms[False][k] + 0.5, f"{cg.name} {k}: {rms[True][k]:.2f} / {rms[False][k]:.2f} mm"
                bands[True].append(rms[True][k])
                bands[False].append(rms[False][k])
        assert np.mean(list(rms[True].values())) <= np.mean(list(rms[False].values())) + 0.05, cg.name
    assert bands[True] and np.mean(bands[True]) < 0.7 * np.mean(bands[False])


def test_prepare_pairs_left_and_right_by_their_canonical_names_and_keeps_the_weights_normalised():
    # GarmentCode's own names (pant_b_l / pant_b_r: the backs of a pair of trousers),
    # one read 1.1 and the other 1.2 wider than the loose waistband's triangles.
    uv, faces = grid(12, 18)
    parts = [
        np.column_stack([uv * [400.0 * k, 600.0] + [900.0 * i, 0.0], np.zeros(len(uv))])
        for i, k in enumerate((1.0, 1.1, 1.2))
    ]
    g = Garment(
        np.vstack(parts),
        np.vstack([faces + k * len(uv) for k in range(3)]),
        labels=np.repeat([0, 1, 2], len(faces)),
        label_names=("wb_front", "pant_b_l", "pant_b_r"),
        units="mm",
    )
    system = prepare(g)
    narrowed = sorted(system.cache["stretch_prior"].values())
    assert narrowed[0] == pytest.approx(1.0) and narrowed[1] == pytest.approx(narrowed[2]) == pytest.approx(
        1.15, abs=0.01
    )
    # Each panel's stretch weights sum to 1 however much it is narrowed: the weights
    # mean the same on every piece.
    sums = np.bincount(system.face_panel, weights=system.face_weight)
    assert np.allclose(sums, 1.0)


def test_left_and_right_panels_are_found_by_their_canonical_names():
    from garment_studio.flatten.solver import _mirror_of

    names = ["pant_b_l", "pant_b_r", "wb_front", "torso_front_left", "torso_front_right", "left_sleeve_f"]
    assert _mirror_of(names) == {
        "pant_b_l": "pant_b_r",
        "pant_b_r": "pant_b_l",
        "torso_front_left": "torso_front_right",
        "torso_front_right": "torso_front_left",
    }

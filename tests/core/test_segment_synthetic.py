"""Garments assembled from sewing patterns (segment.synthetic): welded where stitched, the pattern's size, open."""

import json

import numpy as np
import pytest

from garment_studio.mesh.corpus import default_corpus_root
from garment_studio.mesh.topology import boundary_loops
from garment_studio.segment.synthetic import assemble, spec_garments

SPECS = default_corpus_root().parent / "garmentcode-specs"
SHIRT = default_corpus_root() / "tshirt" / "shirt_mean" / "shirt_mean_specification.json"


def rim_loops(faces) -> int:
    """Connected pieces of the mesh's rim (edges of one face), orientation aside (a Moebius band has one)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    rim = unique[count == 1]
    nodes, index = np.unique(rim, return_inverse=True)
    index = index.reshape(-1, 2)
    graph = sp.coo_matrix((np.ones(len(rim)), (index[:, 0], index[:, 1])), shape=(len(nodes),) * 2)
    return connected_components(graph, directed=False)[0]


def rectangle(x0, x1, height):
    return [[x0, 0.0], [x1, 0.0], [x1, height], [x0, height]]


def tube_spec(tmp_path, right_wrong=False):
    """A skirt of two 40 x 50 cm rectangles sewn along both sides, placed 30 cm apart.

    The back is drawn the other way round so that both panels run
    counter-clockwise seen from outside, as GarmentCode draws them.
    """
    edges = [{"endpoints": [i, (i + 1) % 4]} for i in range(4)]
    panels = {
        "skirt_front": {
            "vertices": rectangle(-20, 20, 50),
            "edges": edges,
            "translation": [0, 50, 15],
            "rotation": [0, 0, 0],
        },
        "skirt_back": {
            "vertices": rectangle(20, -20, 50),
            "edges": edges,
            "translation": [0, 50, -15],
            "rotation": [0, 0, 0],
        },
    }
    flag = ["right_wrong"] if right_wrong else []
    stitches = [
        [{"panel": "skirt_front", "edge": 1}, {"panel": "skirt_back", "edge": 3}, *flag],
        [{"panel": "skirt_front", "edge": 3}, {"panel": "skirt_back", "edge": 1}],
    ]
    path = tmp_path / "tube_specification.json"
    path.write_text(
        json.dumps({"pattern": {"panels": panels, "stitches": stitches}, "properties": {"units_in_meter": 100}})
    )
    return path


def test_two_rectangles_sewn_on_both_sides_make_an_open_tube(tmp_path):
    g = assemble(tube_spec(tmp_path), spacing=2.5)
    assert g.label_names == ("skirt_front", "skirt_back")
    assert set(np.unique(g.labels)) == {0, 1}
    assert len(boundary_loops(g.faces)) == 2  # waist and hem: both side seams are closed
    # Still open: a tube 80 cm round (25 cm across as a circle), not a flat pillow.
    width, height, depth = np.ptp(g.vertices, axis=0)
    assert 15 < min(width, depth) and max(width, depth) < 35
    assert 45 < height < 55
    # The cloth keeps its pattern's size: 2 x 40 x 50 cm.
    assert g.face_areas.sum() == pytest.approx(4000, rel=0.05)


def test_sewing_right_side_to_wrong_side_joins_the_edges_the_same_way_round(tmp_path):
    """With the flag, a stitch runs both edges the same way round: one side sewn so makes a Moebius band."""
    straight = assemble(tube_spec(tmp_path), spacing=2.5)
    twisted = assemble(tube_spec(tmp_path, right_wrong=True), spacing=2.5)
    assert rim_loops(straight.faces) == 2
    # The front's hem corner sewn to the back's waist corner: the rim becomes one loop.
    assert rim_loops(twisted.faces) == 1


@pytest.mark.skipif(not SHIRT.is_file(), reason="corpus not present")
def test_shirt_mean_assembles_to_its_drapes_layout():
    """The corpus's own shirt: every panel where the draped garment has it, seams closed."""
    from garment_studio.mesh.corpus import iter_corpus

    g = assemble(SHIRT, spacing=3.0)
    assert len(boundary_loops(g.faces)) == 4  # neck, hem, two sleeve ends
    real = next(it for it in iter_corpus() if it.name == "shirt_mean").load()
    for name in real.label_names:
        ours = g.face_centroids[g.labels == g.label_names.index(name)].mean(axis=0)
        theirs = real.face_centroids[real.labels == real.label_names.index(name)].mean(axis=0)
        # Same side of the body (left/right, front/back) and within 12 cm of the drape's panel centre.
        assert np.sign(ours[0]) == np.sign(theirs[0]) and np.sign(ours[2]) == np.sign(theirs[2]), name
        assert np.linalg.norm(ours - theirs) < 12.0, name


def test_a_panel_that_cannot_be_sewn_is_refused_naming_the_file(tmp_path):
    from garment_studio.pattern.spec import SpecError

    path = tube_spec(tmp_path)
    data = json.loads(path.read_text())
    data["pattern"]["panels"]["skirt_front"]["vertices"] = [[-20, 0], [0, 0], [20, 0], [10, 0]]  # no area
    path.write_text(json.dumps(data))
    with pytest.raises(SpecError, match=r"tube_specification.json: panel 'skirt_front' cannot be meshed"):
        assemble(path)
    data = json.loads(tube_spec(tmp_path).read_text())
    data["pattern"]["panels"]["skirt_front"]["edges"][1]["endpoints"] = [2, 3]  # the loop is broken
    path.write_text(json.dumps(data))
    with pytest.raises(SpecError, match="does not end where"):
        assemble(path)


def test_a_panel_drawn_as_a_bow_tie_keeps_both_lobes(tmp_path):
    path = tube_spec(tmp_path)
    data = json.loads(path.read_text())
    data["pattern"]["panels"]["skirt_front"]["vertices"] = [[-20, 0], [20, 50], [20, 0], [-20, 50]]
    path.write_text(json.dumps(data))
    g = assemble(path, spacing=2.5)
    front = g.face_areas[g.labels == 0].sum()
    assert front == pytest.approx(2 * 0.5 * 50 * 20, rel=0.1)  # two triangles 50 high, meeting in the middle
    assert len(np.unique(g.faces)) == g.n_vertices  # no vertex left without a face


@pytest.mark.skipif(not SPECS.is_dir(), reason="../shared/data/garmentcode-specs not present")
def test_spec_garments_keep_the_corpus_categories():
    from garment_studio.pattern.from_spec import garment_type_of
    from garment_studio.pattern.labels import canonical_label
    from garment_studio.pattern.spec import read_spec

    items = spec_garments(SPECS)
    assert items and {it.category for it in items} == {"tshirt", "dress", "skirt", "pants"}
    kinds = {
        p.name.removesuffix("_specification.json"): garment_type_of(
            canonical_label(n, warn=False) for n in read_spec(p).panel_order
        )
        for p in SPECS.glob("*_specification.json")
    }
    # Jumpsuits (and anything else) have no corpus category yet: left out, the rest all in.
    assert {it.name for it in items} == {n for n, k in kinds.items() if k in ("top", "dress", "skirt", "pants")}
    assert "jumpsuit" in kinds.values()


def test_training_learns_the_classes_of_garments_assembled_from_specifications(tmp_path):
    """A corpus skirt without godets plus an assembled garment of godets: the card's skirt classes gain them."""
    from types import SimpleNamespace

    pytest.importorskip("torch")
    from garment_studio.mesh.io import read_mesh
    from garment_studio.resources import SAMPLES
    from garment_studio.segment.synthetic import SpecGarment
    from garment_studio.segment.train import TrainConfig, prepare_synthetic, train

    folder = SAMPLES / "skirt_2002_001"
    skirt = read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")
    item = SimpleNamespace(name="skirt_2002_001", category="skirt", design="2002", split="train", load=lambda: skirt)
    spec = tube_spec(tmp_path)
    text = spec.read_text().replace("skirt_front", "ins_skirt_front_0").replace("skirt_back", "ins_skirt_back_0")
    spec.write_text(text)
    cfg = TrainConfig(
        epochs=2,
        densities=(600,),
        remesh_densities=(),
        height_scales=(),
        proportion_warps=(),
        synthetic_densities=(600,),
        model={"hidden": 16},
    )
    synthetic = prepare_synthetic([SpecGarment("godets", "skirt", spec, spacing=4.0)], cfg, workers=1)
    assert len(synthetic) == 2 and all(len(s.labels) > 300 for s in synthetic)  # decimated and remeshed
    gen = train([item], tmp_path / "m.pt", cfg, log=lambda m: None, synthetic=synthetic)
    rows = []
    try:
        while True:
            rows.append(next(gen))
    except StopIteration as stop:
        card = stop.value
    assert len(rows) == 2
    assert card["training"]["specification_garments"] == 1
    assert {"skirt_front", "skirt_back"} < set(card["category_classes"]["skirt"])
    godets = {"skirt_insert_front_0", "skirt_insert_back_0"}
    assert godets <= set(card["category_classes"]["skirt"])


@pytest.mark.skipif(not SHIRT.is_file(), reason="corpus not present")
def test_train_refuses_a_specs_folder_without_specifications(tmp_path, capsys):
    from garment_studio.cli import main

    assert main(["train", "--specs", str(tmp_path), "-o", str(tmp_path / "m.pt")]) != 0
    assert "no *_specification.json" in capsys.readouterr().err
    assert not (tmp_path / "m.pt").exists()

"""Model files (card checks, refusal of foreign files) and inference (generator, CLI, outputs)."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from garment_studio.mesh.corpus import default_corpus_root, iter_corpus  # noqa: E402
from garment_studio.mesh.io import read_mesh  # noqa: E402
from garment_studio.pattern.labels import canonical_labels  # noqa: E402
from garment_studio.resources import SAMPLES  # noqa: E402
from garment_studio.segment.features import FEATURE_VERSION  # noqa: E402
from garment_studio.segment.model import ModelConfig, SegmentationNet  # noqa: E402
from garment_studio.segment.shipped import (  # noqa: E402
    CARD_FORMAT,
    DEFAULT_MODEL,
    ModelFileError,
    card_path,
    load_model,
    save_model,
)

torch.set_num_threads(1)
SKIRT = SAMPLES / "skirt_2002_001"


@pytest.fixture(scope="module")
def skirt():
    return read_mesh(SKIRT / "skirt_2002_001_sim.obj", labels=SKIRT / "skirt_2002_001_face_panels.txt")


@pytest.fixture()
def tiny(tmp_path):
    classes = canonical_labels()
    cfg = ModelConfig(n_classes=len(classes), hidden=16, heads=2, enc_layers=1, mid_layers=1, dec_layers=1)
    torch.manual_seed(0)
    net = SegmentationNet(cfg)
    card = {
        "format": CARD_FORMAT,
        "feature_version": FEATURE_VERSION,
        "classes": classes,
        "model": cfg.to_dict(),
        "category_classes": {"skirt": ["skirt_front", "skirt_back", "waistband_front", "waistband_back"]},
        "training": {},
    }
    path = tmp_path / "tiny.pt"
    save_model(net, card, path)
    return path


def _edit_card(path, **changes):
    card = json.loads(card_path(path).read_text())
    card.update(changes)
    card_path(path).write_text(json.dumps(card))


def test_round_trip(tiny):
    net, card = load_model(tiny)
    assert card["feature_version"] == FEATURE_VERSION
    assert not net.training


def test_mismatched_card_is_a_clear_error(tiny):
    _edit_card(tiny, feature_version=FEATURE_VERSION + 1)
    with pytest.raises(ModelFileError, match="feature version"):
        load_model(tiny)
    _edit_card(tiny, feature_version=FEATURE_VERSION, classes=["not_a_panel"])
    with pytest.raises(ModelFileError, match="classes unknown"):
        load_model(tiny)


def test_architecture_mismatch(tiny):
    card = json.loads(card_path(tiny).read_text())
    card["model"]["hidden"] = 32
    card_path(tiny).write_text(json.dumps(card))
    with pytest.raises(ModelFileError, match="do not match"):
        load_model(tiny)


def test_corrupted_and_foreign_files_are_refused(tiny, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00garbage" * 100)
    shutil.copy(card_path(tiny), card_path(bad))
    with pytest.raises(ModelFileError, match="not a torch weights file"):
        load_model(bad)
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    evil = tmp_path / "evil.pt"
    torch.save({"w": Evil()}, evil)
    shutil.copy(card_path(tiny), card_path(evil))
    with pytest.raises(ModelFileError, match="refused"):
        load_model(evil)
    assert not marker.exists()  # never unpickled
    nocard = tmp_path / "nocard.pt"
    shutil.copy(tiny, nocard)
    with pytest.raises(ModelFileError, match="no model card"):
        load_model(nocard)


def test_generator_progress_and_cancel(skirt, tiny):
    from garment_studio.segment.infer import segment_garment

    gen = segment_garment(skirt, model=tiny, category="skirt")
    stages = []
    try:
        while True:
            stages.append(next(gen)["stage"])
    except StopIteration as stop:
        result = stop.value
    assert stages[-1] == "done" and "network" in stages and "graphcut" in stages
    assert result.labels.shape == (skirt.n_faces,)
    assert set(result.names) <= {"skirt_front", "skirt_back", "waistband_front", "waistband_back"}
    assert result.labels.min() >= 0 and result.labels.max() < len(result.names)
    assert ((result.confidence > 0) & (result.confidence <= 1)).all()
    # cancel: close after the first yield, nothing else runs
    gen = segment_garment(skirt, model=tiny)
    next(gen)
    gen.close()


def test_unknown_category_is_a_clear_error(skirt, tiny):
    from garment_studio.segment.infer import SegmentationError, segment

    with pytest.raises(SegmentationError, match="no classes for garment type"):
        segment(skirt, model=tiny, category="hat")


def test_shipped_model_segments_the_sample(skirt):
    """The shipped model on a (training-split) sample: a regression check, not a held-out score."""
    from garment_studio.segment.infer import segment
    from garment_studio.segment.train import class_labels

    assert DEFAULT_MODEL.is_file() and card_path(DEFAULT_MODEL).is_file()
    assert DEFAULT_MODEL.stat().st_size < 10e6
    result = segment(skirt)
    truth = np.array(canonical_labels())[class_labels(skirt, canonical_labels())]
    pred = np.array(result.names)[result.labels]
    assert result.category == "skirt"
    assert (pred == truth).mean() > 0.97


def test_cli_writes_labels_confidence_and_obj(tmp_path):
    from garment_studio.cli import main

    out = tmp_path / "labels.txt"
    assert main(["segment", str(SKIRT / "skirt_2002_001_sim.obj"), "-o", str(out)]) == 0
    lines = out.read_text().split()
    n_faces = len((SKIRT / "skirt_2002_001_face_panels.txt").read_text().split())
    assert len(lines) == n_faces
    assert set(lines) <= set(canonical_labels())
    conf = np.loadtxt(tmp_path / "labels.confidence.txt")
    assert conf.shape == (n_faces,)
    obj = tmp_path / "seg.obj"
    assert main(["segment", str(SKIRT / "skirt_2002_001_sim.obj"), "-o", str(obj), "--no-refine"]) == 0
    g = read_mesh(obj)
    assert g.n_faces == n_faces and set(g.label_names) <= set(canonical_labels())
    assert (tmp_path / "seg.confidence.txt").is_file()


def test_restrict_by_template_category_and_mixture():
    from types import SimpleNamespace

    from garment_studio.segment.infer import restrict

    classes = ["a", "b", "c", "d"]
    card = {"classes": classes, "categories": ["x", "y"], "category_classes": {"x": ["a", "b"], "y": ["c", "d"]}}
    graph = SimpleNamespace(area=np.full(3, 1 / 3))
    prob = np.array([[0.4, 0.1, 0.3, 0.2], [0.1, 0.1, 0.1, 0.7], [0.25, 0.25, 0.25, 0.25]])
    p, allowed, cat = restrict(prob, card, graph, category="x")
    assert cat == "x" and allowed.tolist() == [0, 1] and np.allclose(p[:, 2:], 0) and np.allclose(p.sum(1), 1)
    template = SimpleNamespace(
        name="t", garment_type="top", panels=[SimpleNamespace(label="d"), SimpleNamespace(label="zz")]
    )
    p, allowed, cat = restrict(prob, card, graph, template=template)
    assert allowed.tolist() == [3] and np.allclose(p[:, 3], 1) and cat == "top"
    # an unsure garment type mixes the type-conditional probabilities
    p, allowed, cat = restrict(prob, card, graph, category_prob=np.array([0.6, 0.4]))
    assert cat == "x" and allowed.tolist() == [0, 1, 2, 3]
    assert np.allclose(p[0], [0.6 * 0.8, 0.6 * 0.2, 0.4 * 0.6, 0.4 * 0.4])
    # a type under 5 % is dropped
    p, allowed, _ = restrict(prob, card, graph, category_prob=np.array([0.98, 0.02]))
    assert allowed.tolist() == [0, 1]


def test_network_runs_on_a_decimated_copy(skirt, tiny, monkeypatch):
    """The network sees about NETWORK_FACES faces whatever the input; the labels cover every input face."""
    from garment_studio.segment import features, infer

    seen = []
    real = features.face_graph_features

    def recording(garment):
        seen.append(garment.n_faces)
        return real(garment)

    monkeypatch.setattr(features, "face_graph_features", recording)
    monkeypatch.setattr(infer, "NETWORK_FACES", 1000)
    result = infer.segment(skirt, model=tiny, category="skirt")
    assert seen and max(seen) <= 1050 < skirt.n_faces
    assert result.labels.shape == (skirt.n_faces,) and result.confidence.shape == (skirt.n_faces,)
    # the graph cut ran at full resolution: every label is one connected piece of the input mesh
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from garment_studio.segment.features import face_pairs

    pairs = face_pairs(skirt).pairs
    for k in np.unique(result.labels):
        keep = (result.labels[pairs[:, 0]] == k) & (result.labels[pairs[:, 1]] == k)
        faces = np.flatnonzero(result.labels == k)
        p = pairs[keep]
        graph = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(skirt.n_faces,) * 2)
        _, comp = connected_components(graph, directed=False)
        assert len(np.unique(comp[faces])) == 1


def test_not_a_garment_does_not_crash():
    """A sphere: labels for every face, and a note when the model is unsure."""
    from garment_studio.mesh.garment import Garment
    from garment_studio.segment.infer import segment
    from garment_studio.segment.remesh import subdivide

    t = (1 + 5**0.5) / 2
    V = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        float,
    )
    F = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    sphere = subdivide(Garment(vertices=V * 0.3, faces=F, units="m"), 3)
    result = segment(sphere)
    assert result.labels.shape == (sphere.n_faces,)
    assert np.isfinite(result.confidence).all()


def test_boundary_loop_count_rules_out_garment_types():
    from types import SimpleNamespace

    from garment_studio.segment.infer import restrict

    card = {
        "classes": ["a", "b", "c", "d"],
        "categories": ["x", "y"],
        "category_classes": {"x": ["a", "b"], "y": ["c", "d"]},
        "category_loops": {"x": [4], "y": [2]},
    }
    prob = np.full((2, 4), 0.25)
    graph = SimpleNamespace(area=np.full(2, 0.5), loops=2)
    _, allowed, cat = restrict(prob, card, graph, category_prob=np.array([0.9, 0.1]))
    assert cat == "y" and allowed.tolist() == [2, 3]
    # a loop count never seen in training leaves the network's choice alone
    graph = SimpleNamespace(area=np.full(2, 0.5), loops=7)
    _, _, cat = restrict(prob, card, graph, category_prob=np.array([0.9, 0.1]))
    assert cat == "x"


def test_mirror_average_is_mirror_equivariant(skirt):
    """With the mirror average, the mirrored garment gets exactly the mirrored classes."""
    from garment_studio.segment.features import face_graph_features, transform_graph
    from garment_studio.segment.infer import mirror_map, network_probabilities

    net, card = load_model(DEFAULT_MODEL)
    mirror = mirror_map(card)
    names = card["classes"]
    # the shipped card swaps left and right (learnt from the training garments' own geometry)
    assert names[mirror[names.index("torso_front_left")]] == "torso_front_right"
    assert names[mirror[names.index("pants_back_right")]] == "pants_back_left"
    known = mirror >= 0
    assert (mirror[mirror[known]] == np.flatnonzero(known)).all()  # an involution
    # a many-panel skirt's numbered panels mirror to other numbers depending on the count
    assert mirror[names.index("skirt_panel_0")] == -1
    graph = face_graph_features(skirt)
    p = network_probabilities(net, graph, mirror=mirror)
    p_mirrored = network_probabilities(net, transform_graph(graph, 0.0, mirror=True), mirror=mirror)
    # classes with a known mirror image: the same distribution up to the unknown classes' share
    a, b = p_mirrored[:, known], p[:, mirror[known]]
    assert np.allclose(a / a.sum(axis=1, keepdims=True), b / b.sum(axis=1, keepdims=True), atol=1e-6)
    assert (p_mirrored.argmax(axis=1) == mirror[p.argmax(axis=1)]).mean() > 0.999
    # without the average the network alone is not equivariant (else the average would be pointless)
    q = network_probabilities(net, graph)
    q_mirrored = network_probabilities(net, transform_graph(graph, 0.0, mirror=True))
    assert not np.allclose(q_mirrored, q[:, mirror], atol=1e-3)


def test_an_unsure_garment_type_is_reported(skirt, monkeypatch):
    from garment_studio.segment import infer

    sure = infer.segment(skirt)
    assert sure.category == "skirt" and not any("unsure" in n for n in sure.notes)
    monkeypatch.setattr(infer, "UNSURE_TYPE", 1.01)  # any detection counts as unsure
    unsure = infer.segment(skirt)
    assert any(n.startswith("unsure of the garment type (skirt") for n in unsure.notes), unsure.notes
    # a type the user chose is not second-guessed
    assert not any("unsure" in n for n in infer.segment(skirt, category="skirt").notes)


@pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
def test_mirror_average_keeps_the_panels_of_a_many_panel_skirt():
    """A many-panel skirt's panel k mirrors to another number (which depends on the panel
    count), so those classes are left out of the average instead of mixed with
    themselves mirrored (which took the shipped model from 97 to 41 % on skirt_2001_002,
    one of its training garments: this checks the average, not generalisation)."""
    from garment_studio.segment.infer import segment
    from garment_studio.segment.train import class_labels

    gored = [cg for cg in iter_corpus(category="skirt") if "skirt_panel_1" in set(cg.load().label_names)]
    if not gored:
        pytest.skip("no many-panel skirt in the corpus")
    g = min(gored, key=lambda c: c.mesh_path.stat().st_size).load()
    result = segment(g, category="skirt")
    classes = load_model(DEFAULT_MODEL)[1]["classes"]
    names = np.asarray(result.names)[result.labels]
    truth = np.asarray(classes)[class_labels(g, classes)]
    assert np.sum(g.face_areas[names == truth]) > 0.9 * g.face_areas.sum()


def test_a_mesh_past_the_face_limit_is_refused_with_a_message(skirt, monkeypatch):
    from garment_studio.segment import infer

    monkeypatch.setattr(infer, "MAX_SEGMENT_FACES", skirt.n_faces - 1)
    with pytest.raises(infer.SegmentationError, match=f"{skirt.n_faces:,} faces.*decimate"):
        infer.segment(skirt, category="skirt")
    # The app's Refine (the graph cut alone, on hand-edited labels) refuses it too.
    from garment_studio.app import core_bridge as core

    seg = core.Segmentation(np.asarray(skirt.labels), tuple(skirt.label_names))
    with pytest.raises(infer.SegmentationError, match="refinement stops at.*decimate the mesh first"):
        core.refine(skirt, seg)


@pytest.mark.skipif(not default_corpus_root().is_dir(), reason="corpus not present")
def test_held_out_tops_and_dresses_are_told_apart():
    """Tops and dresses both have four boundary loops; the garment-type head took the
    held-out tunic (a sleeveless top as long as a dress) for a dress, and the mesh's
    seam lines overrule it (infer.SEAM_EVIDENCE_PRECISION).  A type the user gives
    is not second-guessed."""
    from garment_studio.mesh.garment import Garment
    from garment_studio.segment.infer import segment

    held_out = [cg for cg in iter_corpus(split="test") if cg.category in ("tshirt", "dress")]
    if not held_out:
        pytest.skip("no held-out top or dress in the corpus")
    for cg in held_out:
        g = cg.load(labels=False)
        result = segment(Garment(vertices=g.vertices, faces=g.faces, units=g.units))
        assert result.category == cg.category, (cg.name, result.notes)
        other = "dress" if cg.category == "tshirt" else "tshirt"
        assert segment(g, category=other).category == other


def test_seam_lines_overrule_the_garment_type_head(monkeypatch):
    """Two garment types with the same loop count: the head is sure of 'x', whose panels
    split the seamed sheet top from bottom, across no seam; 'y' splits it along its seam
    line.  The cut's labelling for 'y' follows the seam, so 'y' wins, with a note."""
    from garment_studio.mesh.procedural import seamed_sheet
    from garment_studio.segment import infer
    from garment_studio.segment.features import face_graph_features

    sheet = seamed_sheet()
    truth = np.asarray(sheet.labels)
    geometry = sheet.with_labels(None, ())
    cen = geometry.face_centroids
    loops = face_graph_features(geometry).loops
    card = {
        "classes": ["x_top", "x_bottom", "y_left", "y_right"],
        "categories": ["x", "y"],
        "category_classes": {"x": ["x_top", "x_bottom"], "y": ["y_left", "y_right"]},
        "category_loops": {"x": [loops], "y": [loops]},
    }
    top = (cen[:, 1] > 0.5).astype(int)
    prob = np.concatenate([np.eye(2)[top] * 0.8 + 0.1, np.eye(2)[truth] * 0.8 + 0.1], axis=1) / 2
    monkeypatch.setattr(infer, "get_model", lambda model=None: (None, card))
    monkeypatch.setattr(
        infer, "network_probabilities", lambda net, graph, with_category, mirror: (prob.copy(), np.array([1.0, 0.0]))
    )

    result = infer.segment(geometry)
    assert result.category == "y"
    names = np.asarray(result.names)[result.labels]
    assert np.mean(names == np.array(["y_left", "y_right"])[truth]) > 0.98
    assert any(
        n.startswith("the network took this for a x, but the mesh's seam lines fit a y's panels") for n in result.notes
    )
    # The confidence is read from the chosen type's probabilities (the head's would give ~0).
    assert result.confidence.mean() > 0.8 and not any(n.startswith("low confidence") for n in result.notes)
    # The head stands: below the evidence bar, without the cut, a type the user gave, an unknown loop count.
    monkeypatch.setattr(infer, "SEAM_EVIDENCE_PRECISION", 0.8)
    assert infer.segment(geometry).category == "x"
    monkeypatch.setattr(infer, "SEAM_EVIDENCE_PRECISION", 0.5)
    assert infer.segment(geometry, refine=False).category == "x"
    assert infer.segment(geometry, category="x").category == "x"
    card.pop("category_loops")
    result = infer.segment(geometry)
    assert result.category == "x" and not any("seam lines" in n for n in result.notes)

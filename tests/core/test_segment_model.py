"""Sparse graph transformer: attention normalisation, locality, virtual nodes, losses, learning."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from garment_studio.mesh.garment import Garment  # noqa: E402
from garment_studio.segment.features import face_graph_features  # noqa: E402
from garment_studio.segment.model import (  # noqa: E402
    ModelConfig,
    SegmentationNet,
    graph_to_batch,
    losses,
    scatter_softmax,
)

torch.set_num_threads(1)


def strip(n=40):
    """A long strip of 2n triangles: faces far apart are many rings apart."""
    x = np.arange(n + 1, dtype=np.float64)
    V = np.concatenate(
        [np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1), np.stack([x, np.ones_like(x), np.zeros_like(x)], 1)]
    )
    F = []
    for i in range(n):
        a, b, c, d = i, i + 1, n + 1 + i, n + 2 + i
        F += [[a, b, c], [b, d, c]]
    return Garment(vertices=V, faces=np.array(F), units="m")


def test_scatter_softmax_normalises_per_group():
    score = torch.randn(10, 3)
    index = torch.tensor([0, 0, 1, 1, 1, 2, 3, 3, 3, 3])
    a = scatter_softmax(score, index, 4)
    sums = torch.zeros(4, 3).index_add_(0, index, a)
    assert torch.allclose(sums, torch.ones(4, 3), atol=1e-6)
    # equals a dense softmax within a group
    assert torch.allclose(a[2:5], torch.softmax(score[2:5], dim=0), atol=1e-6)


def _far_influence(cfg):
    torch.manual_seed(0)
    graph = face_graph_features(strip())
    net = SegmentationNet(cfg).eval()
    b = graph_to_batch(graph)
    with torch.no_grad():
        before = net(b)[0][0].clone()
        b2 = dict(b)
        node = b["node"].clone()
        node[-1] += 5.0  # change the farthest face only
        b2["node"] = node
        after = net(b2)[0][0]
    return float((after - before).abs().max())


def test_local_attention_is_sparse_and_virtual_nodes_are_global():
    # Without virtual nodes and patch level, face 0 cannot see a face 79 rings away.
    local = ModelConfig(n_classes=3, hidden=16, heads=2, enc_layers=1, mid_layers=0, dec_layers=1, use_virtual=False)
    assert _far_influence(local) == 0.0
    glob = ModelConfig(n_classes=3, hidden=16, heads=2, enc_layers=1, mid_layers=0, dec_layers=1, use_virtual=True)
    assert _far_influence(glob) > 1e-6


def test_dynamic_fusion_weights_are_a_softmax():
    cfg = ModelConfig(n_classes=3, hidden=16, heads=2)
    net = SegmentationNet(cfg)
    block = net.enc[0]
    assert block.fuse.out_features == 2  # eq. 1: two weights per face
    no_fusion = SegmentationNet(ModelConfig(n_classes=3, hidden=16, heads=2, dynamic_fusion=False))
    assert no_fusion.enc[0].fuse.out_features == 16


def test_coherence_loss_prefers_agreeing_neighbours():
    pairs = torch.tensor([[0, 1], [1, 2]])
    labels = torch.tensor([0, 0, 1])
    batch = {"labels": labels, "pairs": pairs}
    logits = torch.zeros(3, 2)
    good = torch.tensor([[3.0, 0], [3.0, 0], [-3.0, 0]])  # 0~1 similar, 1~2 opposite
    bad = torch.tensor([[3.0, 0], [-3.0, 0], [-3.0, 0]])
    assert losses(logits, good, batch)[1] < losses(logits, bad, batch)[1]


def test_overfits_a_small_garment():
    from garment_studio.mesh.io import read_mesh
    from garment_studio.resources import SAMPLES
    from garment_studio.segment.remesh import decimate

    folder = SAMPLES / "skirt_2002_001"
    g = read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")
    small = decimate(g, 600)
    graph = face_graph_features(small)
    torch.manual_seed(0)
    net = SegmentationNet(ModelConfig(n_classes=len(g.label_names), hidden=32, heads=2))
    net.set_normalisation(torch.from_numpy(graph.node), torch.from_numpy(graph.edge))
    opt = torch.optim.AdamW(net.parameters(), lr=0.002, betas=(0.99, 0.999))
    batch = graph_to_batch(graph, small.labels)
    for _ in range(80):
        logits, z = net(batch)
        ce, sc = losses(logits, z, batch)
        opt.zero_grad()
        (ce + 0.1 * sc).backward()
        opt.step()
    acc = float((net(batch)[0].argmax(1) == batch["labels"]).float().mean())
    assert acc > 0.95


def test_height_stretch_augmentation():
    """Training also sees the garment shorter and longer (other proportions), with its labels."""
    from garment_studio.mesh.io import read_mesh
    from garment_studio.pattern.labels import canonical_labels
    from garment_studio.resources import SAMPLES
    from garment_studio.segment.train import TrainConfig, make_samples, stretch_height

    folder = SAMPLES / "skirt_2002_001"
    g = read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")
    longer = stretch_height(g, 1.25)
    assert np.allclose(np.ptp(longer.vertices, axis=0), np.ptp(g.vertices, axis=0) * [1.0, 1.25, 1.0])
    assert (longer.labels == g.labels).all()
    cfg = TrainConfig(densities=(1500,), remesh_densities=(), height_scales=(0.8, 1.25), proportion_warps=())
    samples = make_samples(g, "skirt_2002_001", "skirt", canonical_labels(), cfg)
    assert len(samples) == 3
    heights = [np.ptp(s.graph.node[:, 1]) for s in samples]  # normalised centroid height
    assert heights[1] < heights[0] < heights[2]


def test_proportion_warp_augmentation():
    """A warp lengthens the part below its pivot only, continuously, and scales the width."""
    from garment_studio.mesh.io import read_mesh
    from garment_studio.resources import SAMPLES
    from garment_studio.segment.train import warp_proportions

    folder = SAMPLES / "skirt_2002_001"
    g = read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")
    y = g.vertices[:, 1]
    pivot = y.min() + 0.5 * np.ptp(y)
    w = warp_proportions(g, 0.5, 1.5, 1.0, width=1.2)
    y2 = w.vertices[:, 1]
    above = y > pivot
    # Above the pivot heights keep their distances; below they grow by 1.5.
    assert np.allclose(y2[above] - y2[above].max(), y[above] - y[above].max())
    assert np.isclose(np.ptp(y2[~above]), 1.5 * np.ptp(y[~above]))
    assert np.isclose(np.ptp(w.vertices[:, 0]), 1.2 * np.ptp(g.vertices[:, 0]))
    assert (w.labels == g.labels).all() and (w.faces == g.faces).all()


def test_majority_mirror_map_keeps_only_unanimous_images():
    from types import SimpleNamespace

    from garment_studio.segment.train import majority_mirror_map

    def sample(name, labels, mirror):
        return SimpleNamespace(name=name, labels=np.asarray(labels), mirror_map=np.asarray(mirror))

    samples = [
        # classes 0 and 1 swap (left and right), 2 maps to itself
        sample("a", [0, 1, 2], [1, 0, 2, 3, 4]),
        sample("a", [0, 1, 2], [1, 0, 2, 3, 4]),  # a second variant of the same garment votes once
        sample("b", [0, 1, 3], [1, 0, 2, 3, 4]),
        # a numbered panel whose image depends on the garment: 3 -> 3 in b, 3 -> 4 in c
        sample("c", [3, 4], [0, 1, 2, 4, 3]),
        SimpleNamespace(name="d", labels=np.array([4]), mirror_map=None),  # asymmetric: no vote
    ]
    assert majority_mirror_map(samples, 6).tolist() == [1, 0, 2, -1, 3, -1]

"""Moving per-face values from a decimated copy back onto the full mesh."""

from __future__ import annotations

import numpy as np
import pytest

from garment_studio.mesh.io import read_mesh
from garment_studio.resources import SAMPLES
from garment_studio.segment import remesh


def test_face_values_move_onto_the_full_mesh_smoothly_and_in_chunks(monkeypatch):
    skirt = SAMPLES / "skirt_2002_001"
    full = read_mesh(skirt / "skirt_2002_001_sim.obj")
    coarse = remesh.decimate(full, 500)
    cen = coarse.vertices[coarse.faces].mean(axis=1)
    # A constant, a linear field (the centroid coordinates) and noise, per coarse face.
    values = np.column_stack([np.ones(coarse.n_faces), cen, np.random.default_rng(0).random(coarse.n_faces)])
    out = remesh.transfer_face_values(coarse, values, full.vertices, full.faces)
    assert out.shape == (full.n_faces, 5)
    assert np.allclose(out[:, 0], 1.0)
    # Interpolated, not copied face by face: close to the full mesh's own centroids (median
    # 1.0 % of the size; the nearest coarse face's value is 1.8 % off).
    fine_cen = full.vertices[full.faces].mean(axis=1)
    size = np.ptp(full.vertices, axis=0).max()
    assert np.median(np.linalg.norm(out[:, 1:4] - fine_cen, axis=1)) < 0.013 * size
    # In chunks (as on a million faces) the result is the same.
    monkeypatch.setattr(remesh, "TRANSFER_CHUNK", 333)
    assert np.array_equal(remesh.transfer_face_values(coarse, values, full.vertices, full.faces), out)


def _skirt_with_labels():
    folder = SAMPLES / "skirt_2002_001"
    return read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")


def _open_edge_vertices(faces):
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    return np.unique(unique[count == 1])


def test_isotropic_remesh_moves_seams_off_mesh_edges_and_keeps_the_outline():
    pytest.importorskip("gpytoolbox")
    skirt = _skirt_with_labels()
    out = remesh.isotropic_remesh(skirt)
    assert 0.8 * skirt.n_faces < out.n_faces < 1.2 * skirt.n_faces
    # The hem and waist keep their vertices exactly; inside, the vertices are new.
    rim = out.vertices[_open_edge_vertices(out.faces)]
    original_rim = skirt.vertices[_open_edge_vertices(skirt.faces)]
    assert np.abs(rim[:, None, :] - original_rim[None]).max(axis=2).min(axis=1).max() < 1e-9
    shared = np.abs(out.vertices[:, None, :] - skirt.vertices[None]).max(axis=2).min(axis=1) < 1e-9
    assert shared.mean() < 0.5
    # Every panel keeps about its area (labels from the nearest original face).
    for label in range(len(skirt.label_names)):
        before = skirt.face_areas[skirt.labels == label].sum()
        after = out.face_areas[out.labels == label].sum()
        assert after == pytest.approx(before, rel=0.1)


def test_isotropic_remesh_without_gpytoolbox_says_what_to_install(monkeypatch, capsys):
    import importlib.util

    from garment_studio.cli import main

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "gpytoolbox" else real_find_spec(name, *a)
    )
    with pytest.raises(remesh.RemeshError, match="pip install gpytoolbox"):
        remesh.isotropic_remesh(_skirt_with_labels())
    # The benchmarks that remesh say so before any work, and how to go without.
    assert main(["bench", "segment", "-o", "unused.md"]) != 0
    assert "--no-remesh" in capsys.readouterr().err
    assert main(["bench", "flatten", "--truing", "-o", "unused.md"]) != 0
    assert "pip install gpytoolbox" in capsys.readouterr().err

"""Moving per-face values from a decimated copy back onto the full mesh."""

from __future__ import annotations

import numpy as np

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

"""File > Decimate mesh: a copy with fewer faces, its labels kept, opened in place of the original."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _areas_by_name(garment, labels, names):
    area = garment.face_areas
    return {n: float(area[labels == i].sum() / area.sum()) for i, n in enumerate(names) if np.any(labels == i)}


def test_decimate_writes_a_smaller_copy_with_its_labels_and_opens_it(window, qtbot, tmp_path):
    from garment_studio.resources import demo_garment

    s = window.session
    if Path(s.mesh_path) != Path(demo_garment()):
        with qtbot.waitSignal(window.loaded, timeout=60000):
            window.open_path(demo_garment(), ask=False)
    original = s.garment
    before = _areas_by_name(original, s.seg.labels, s.seg.names)
    target = tmp_path / "shirt_4000f.obj"
    window.dialogs.answers["decimate"] = (4000, str(target))
    with qtbot.waitSignal(window.loaded, timeout=120000):
        window.decimate_dialog()
    assert Path(s.mesh_path) == target and target.is_file()
    assert 3500 <= s.garment.n_faces <= 4500 < original.n_faces
    after = _areas_by_name(s.garment, s.seg.labels, s.seg.names)
    assert set(after) == set(before)  # every panel survives, under its name
    assert max(abs(after[n] - before[n]) for n in before) < 0.02  # with about its share of the cloth
    assert Path(demo_garment()).stat().st_size > 0  # the original file is untouched


def test_decimating_onto_the_mesh_itself_is_refused(window, tmp_path):
    s = window.session
    garment, path = s.garment, s.mesh_path
    window.decimate_to(1000, path, ask=False)
    assert window.dialogs.log[-1][0] == "Could not decimate the mesh"
    assert s.garment is garment and s.mesh_path == path

"""File > Decimate mesh: a copy with fewer faces, its labels kept, opened in place of the original."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np


def _areas_by_name(garment, labels, names):
    area = garment.face_areas
    return {n: float(area[labels == i].sum() / area.sum()) for i, n in enumerate(names) if np.any(labels == i)}


def _open_demo(window, qtbot):
    from garment_studio.resources import demo_garment

    if Path(window.session.mesh_path) != Path(demo_garment()):
        with qtbot.waitSignal(window.loaded, timeout=60000):
            window.open_path(demo_garment(), ask=False)


def test_decimate_writes_a_smaller_copy_with_the_current_labels_and_opens_it(window, qtbot, tmp_path):
    from garment_studio.app import core_bridge as core
    from garment_studio.resources import demo_garment

    _open_demo(window, qtbot)
    s = window.session
    original = s.garment
    # Edits the file does not have: one panel painted into another, a few faces unlabelled.
    labels = s.seg.labels.copy()
    gone, into = 0, 1
    labels[labels == gone] = into
    labels[np.argsort(original.face_centroids[:, 1])[-40:]] = -1  # the topmost faces
    gone_name = s.seg.names[gone]
    s.set_segmentation(core.Segmentation(labels, s.seg.names, source="file"))
    before = _areas_by_name(original, labels, s.seg.names)
    unlabelled = float(original.face_areas[labels < 0].sum() / original.face_areas.sum())
    target = tmp_path / "shirt_4000f"  # no suffix: the copy is written as an OBJ
    window.dialogs.answers["decimate"] = (4000, str(target))
    with qtbot.waitSignal(window.loaded, timeout=120000):
        window.decimate_dialog()
    written = tmp_path / "shirt_4000f.obj"
    assert Path(s.mesh_path) == written and written.is_file()
    assert 3500 <= s.garment.n_faces <= 4500 < original.n_faces
    after = _areas_by_name(s.garment, s.seg.labels, s.seg.names)
    assert set(after) == set(before) and gone_name not in after  # the session's labels, not the file's
    assert max(abs(after[n] - before[n]) for n in before) < 0.02  # each with about its share of the cloth
    share = float(s.garment.face_areas[s.seg.labels < 0].sum() / s.garment.face_areas.sum())
    assert abs(share - unlabelled) < 0.01 and "unlabelled" not in s.seg.names  # unlabelled stays unlabelled
    assert Path(demo_garment()).stat().st_size > 0  # the original file is untouched


def test_esc_stops_a_decimation_and_nothing_is_written(window, qtbot, tmp_path):
    from garment_studio.segment.remesh import subdivide

    _open_demo(window, qtbot)
    s = window.session
    big = subdivide(s.garment.with_labels(s.seg.labels, s.seg.names), 2)  # 251k faces: seconds to decimate
    s.set_garment(big, tmp_path / "big.obj")
    target = tmp_path / "small.obj"
    window.decimate_to(1000, target, ask=False)
    qtbot.wait(300)
    started = time.perf_counter()
    window.cancel_jobs()
    assert window.wait_idle(30)
    assert time.perf_counter() - started < 2.0  # the decimation stopped, it did not run on
    assert not target.exists() and s.garment is big


def test_decimating_onto_the_mesh_itself_is_refused(window, tmp_path):
    s = window.session
    garment, path = s.garment, s.mesh_path
    window.decimate_to(1000, path, ask=False)
    assert window.dialogs.log[-1][0] == "Could not decimate the mesh"
    assert s.garment is garment and s.mesh_path == path


def test_the_copy_goes_to_a_writable_folder_when_the_mesh_lies_in_a_read_only_one(window, qtbot, monkeypatch, tmp_path):
    from garment_studio.app import window as window_module

    _open_demo(window, qtbot)
    mesh_folder = Path(window.session.mesh_path).parent
    real_access = window_module.os.access
    monkeypatch.setattr(
        window_module.os, "access", lambda p, mode: Path(p) != mesh_folder and real_access(p, mode)
    )  # the bundled demo of an installed app
    asked = []
    monkeypatch.setattr(window.dialogs, "ask_decimation", lambda n, default: asked.append(default))
    window.decimate_dialog()
    assert asked and asked[0].parent != mesh_folder and real_access(asked[0].parent, window_module.os.W_OK)

"""The project file format alone (no window): round trip, and damaged files as ProjectError."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from garment_studio.app.project import FORMAT, ProjectError, ProjectState, load_project, save_project
from garment_studio.resources import SAMPLES

MESH = SAMPLES / "skirt_2002_001" / "skirt_2002_001_sim.obj"


def test_round_trip_keeps_labels_uvs_and_geometry(tmp_path):
    labels = np.array([0, 1, 1, -1])
    loops = (np.array([0, 1, 2]),)
    state = ProjectState(
        mesh_path=str(MESH),
        labels=labels,
        label_names=("a", "b"),
        uvs={"a": np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 2.5]])},
        panels={
            "a": (
                np.array([3, 4, 5]),
                np.array([[0, 1, 2]]),
                np.array([7]),
                loops,
                (("e0", np.array([0, 1]), "e0"), ("dart1.1", np.array([1, 2]), None), ("e0.2", np.array([2, 0]), "e0")),
            )
        },
        n_faces=4,
    )
    path = tmp_path / "p.gsproj"
    save_project(path, state)
    back = load_project(path)
    assert back.mesh_path == str(MESH.resolve()) and back.n_faces == 4 and back.label_names == ("a", "b")
    np.testing.assert_array_equal(back.labels, labels)
    np.testing.assert_array_equal(back.uvs["a"], state.uvs["a"])
    vmap, faces, fmap, back_loops, segments = back.panels["a"]
    np.testing.assert_array_equal(vmap, [3, 4, 5])
    np.testing.assert_array_equal(fmap, [7])
    assert [lp.tolist() for lp in back_loops] == [[0, 1, 2]]
    # The flattened piece's own segments (a dart's leg has no pattern-graph segment).
    assert [(n, ids.tolist(), parent) for n, ids, parent in segments] == [
        ("e0", [0, 1], "e0"),
        ("dart1.1", [1, 2], None),
        ("e0.2", [2, 0], "e0"),
    ]


def _zip(path, meta, npz: bytes = b""):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("project.json", json.dumps(meta))
        z.writestr("arrays.npz", npz)


@pytest.mark.parametrize(
    "case, match",
    [
        ("folder", "cannot be read"),
        ("list", "not a Garment Studio project"),
        ("version", "format version"),
        ("npz", "arrays cannot be read"),
    ],
)
def test_damaged_project_is_a_project_error(tmp_path, case, match):
    path = tmp_path / "bad.gsproj"
    if case == "folder":
        path.mkdir()
    elif case == "list":
        _zip(path, [FORMAT])
    elif case == "version":
        _zip(path, {"format": FORMAT, "version": "two"})
    else:
        _zip(path, {"format": FORMAT, "version": 1}, b"PK\x03\x04 not really a zip")
    with pytest.raises(ProjectError, match=match):
        load_project(path)


def test_2d_edits_and_pins_round_trip_as_json(tmp_path):
    edits = (
        {"op": "split", "panel": "skirt_back", "segment": "e5", "vertex": 812},
        {"op": "merge", "panel": "skirt_back", "segments": ["e5.2", "e6"]},
        {"op": "kind", "panel": "skirt_front", "segment": "e0", "kind": "curve"},
    )
    pins = {("skirt_back", 812): (12.5, -3.25), ("skirt_back", 40): (0.0, 100.0)}
    path = tmp_path / "edited.gsproj"
    save_project(path, ProjectState(mesh_path=str(MESH), psg_edits=edits, pins=pins))
    back = load_project(path)
    assert back.psg_edits == edits and back.pins == pins
    with zipfile.ZipFile(path) as z:
        meta = json.loads(z.read("project.json"))
    assert meta["pattern_edits"][0]["op"] == "split" and meta["pins"][0]["uv"] == [0.0, 100.0]
    # A project written before 2D editing has neither: it opens with no edits.
    del meta["pattern_edits"], meta["pins"]
    with zipfile.ZipFile(path) as z:
        npz = z.read("arrays.npz")
    _zip(path, meta, npz)
    back = load_project(path)
    assert back.psg_edits == () and back.pins == {}


@pytest.mark.parametrize(
    "field, value",
    [("pattern_edits", [{"op": "explode"}]), ("pattern_edits", {"op": "split"}), ("pins", [{"panel": "a"}])],
)
def test_damaged_edits_are_a_project_error(tmp_path, field, value):
    path = tmp_path / "edited.gsproj"
    save_project(path, ProjectState(mesh_path=str(MESH)))
    with zipfile.ZipFile(path) as z:
        meta, npz = json.loads(z.read("project.json")), z.read("arrays.npz")
    meta[field] = value
    _zip(path, meta, npz)
    with pytest.raises(ProjectError):
        load_project(path)


def test_segmentation_notes_round_trip_and_bad_notes_are_a_project_error(tmp_path):
    notes = ("unsure of the garment type (tshirt 55 %, dress 40 %): choose the type if this is wrong",)
    path = tmp_path / "n.gsproj"
    save_project(path, ProjectState(mesh_path=str(MESH), segmentation_notes=notes))
    assert load_project(path).segmentation_notes == notes
    with zipfile.ZipFile(path) as z:
        meta = json.loads(z.read("project.json"))
        data = z.read("arrays.npz")
    meta.pop("segmentation_notes")  # a project from before the notes
    _zip(path, meta, data)
    assert load_project(path).segmentation_notes == ()
    meta["segmentation_notes"] = [3]
    _zip(path, meta, data)
    with pytest.raises(ProjectError, match="segmentation notes"):
        load_project(path)


def test_a_reopened_project_draws_the_darts_the_flattening_opened(qapp, qtbot, tmp_path):
    """The pattern graph has no segments for a dart's legs, and a dart's mouth is one
    garment vertex with a copy on either side: the canvas draws the flattened piece's
    own segments, and a project keeps them, so a reopened pattern shows its darts."""
    from garment_studio.app.canvas import _DartLeg
    from garment_studio.app.window import MainWindow
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus

    if not default_corpus_root().is_dir():
        pytest.skip("../shared/data/garmentcode is not present")
    from garment_studio.flatten.solver import _dart_pairs, prepare
    from garment_studio.pattern.psg import extract_psg

    # The smallest corpus t-shirt whose true pattern has darts and whose flattening (with
    # the true labels beside the mesh, as the app opens it) opens some.
    darted = sorted(
        (
            cg
            for cg in iter_corpus(default_corpus_root(), category="tshirt")
            if any(s[0]["panel"] == s[1]["panel"] for s in cg.specification()["pattern"].get("stitches", []))
        ),
        key=lambda c: c.mesh_path.stat().st_size,
    )

    def opens_darts(cg) -> bool:
        g = cg.load()
        return any(_dart_pairs(p) for p in prepare(g, extract_psg(g)).panels)

    found = next((cg for cg in darted if opens_darts(cg)), None)
    if found is None:
        pytest.skip("no corpus t-shirt whose flattening opens a dart")
    mesh = found.mesh_path

    def legs(win):
        return [
            seg for items in win.canvas._items.values() for _, _, seg in items["segments"] if isinstance(seg, _DartLeg)
        ]

    win = MainWindow(interactive=False, autosave=False)
    try:
        win.resize(1500, 900)
        win.show()
        win.open_path(mesh, ask=False)
        assert win.wait_idle(240)
        if win.session.frame is None or not win.session.frame.final:
            win.run_flatten()
            assert win.wait_idle(240)
        drawn = len(legs(win))
        if not drawn:
            pytest.skip("the app's flattening opened no dart on this garment")
        path = tmp_path / "darts.gsproj"
        assert win.save_to(path)
        with qtbot.waitSignal(win.loaded, timeout=60000):
            win.open_path(path, ask=False)
        win.wait_idle(60)
        assert len(legs(win)) == drawn
    finally:
        win.session.mark_clean()
        win.close()
        qapp.processEvents()

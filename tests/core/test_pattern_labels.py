"""The canonical panel label table."""

from __future__ import annotations

import json

import pytest

from garment_studio.mesh.corpus import default_corpus_root
from garment_studio.pattern.labels import (
    OTHER,
    UnknownPanelWarning,
    canonical_label,
    canonical_labels,
    canonical_names,
    describe_label,
    label_index,
)

DATA = default_corpus_root().parent  # ../shared/data


def _spec_panel_names(paths):
    names = set()
    for path in paths:
        spec = json.loads(path.read_text())
        names.update(spec["pattern"]["panels"])
    return names


def test_labels_are_unique_and_other_is_last():
    labels = canonical_labels()
    assert len(labels) == len(set(labels))
    assert labels[-1] == OTHER
    assert label_index("left_ftorso") == labels.index("torso_front_left")


def test_instances_stay_distinct():
    names = ["left_ftorso", "right_ftorso", "left_btorso", "right_btorso", "skirt_front_0", "skirt_front_1"]
    labels = [canonical_label(n) for n in names]
    assert len(set(labels)) == len(names)
    assert canonical_label("pant_f_l") != canonical_label("pant_f_r") != canonical_label("pant_b_r")


def test_matching_ignores_case_and_separators():
    assert canonical_label("Left-FTorso") == "torso_front_left"
    assert canonical_label("torso front left") == "torso_front_left"
    assert describe_label("wb_back") == "back waistband"


def test_unknown_name_warns_and_maps_to_other():
    with pytest.warns(UnknownPanelWarning, match="pocket_flap"):
        assert canonical_label("pocket_flap") == OTHER
    assert canonical_label("pocket_flap", warn=False) == OTHER
    assert canonical_names(["a", "b", "left_ftorso"], warn=False) == (OTHER, OTHER + "#2", "torso_front_left")


def test_demo_garment_names_are_known(demo_garment):
    for name in demo_garment.label_names:
        assert canonical_label(name) != OTHER


@pytest.mark.corpus
def test_every_corpus_and_spec_panel_name_is_mapped():
    specs = sorted(DATA.glob("garmentcode/*/*/*_specification.json")) + sorted(
        DATA.glob("garmentcode-specs/*_specification.json")
    )
    if not specs:
        pytest.skip("../shared/data is not present")
    names = _spec_panel_names(specs)
    for folder in DATA.glob("garmentcode/*/*"):
        for faces in folder.glob("*_face_panels.txt"):
            names.update(faces.read_text().split())
    labels = {name: canonical_label(name) for name in names}
    assert OTHER not in labels.values()
    # Distinct names stay distinct labels: no two instances share a label.
    assert len(set(labels.values())) == len(labels)

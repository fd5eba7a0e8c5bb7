"""Template format, validation, GarmentCode import and built-ins."""

from __future__ import annotations

import json

import numpy as np
import pytest

from garment_studio.pattern.from_spec import template_from_spec
from garment_studio.pattern.spec import SpecError, read_spec
from garment_studio.pattern.template import (
    GARMENT_TYPES,
    TemplateError,
    builtin_templates,
    find_template,
    graft,
    load_template,
    template_from_dict,
)


@pytest.fixture(scope="module")
def shirt_template(demo_paths):
    return template_from_spec(demo_paths["spec"])


def test_from_spec_follows_the_specification(demo_paths, shirt_template):
    spec = read_spec(demo_paths["spec"])
    t = shirt_template
    assert t.garment_type == "top"
    assert len(t.panels) == len(spec.panels)
    for pname, edges in spec.panels.items():
        from garment_studio.pattern.labels import canonical_label

        panel = t.panel(canonical_label(pname))
        assert [s.kind for s in panel.segments] == [e.kind for e in edges]
    # Every stitch between two panels is a seam, every other stitch a dart.
    n_seams = sum(not s.is_dart for s in spec.stitches)
    assert len(t.seams) == n_seams and len(t.darts) == len(spec.stitches) - n_seams
    sewn = {ref for s in t.seams for ref in (s.a, s.b)}
    for p in t.panels:
        for s in p.segments:
            assert s.open == ((p.id, s.name) not in sewn and (p.id, s.name) not in t.dart_edges())
    # Left and right halves mirror each other.
    pairs = {(s.a[0], s.b[0]) for s in t.symmetric if s.a[1] is None}
    assert ("sleeve_left_front", "sleeve_right_front") in pairs


def test_round_trip_through_json(tmp_path, shirt_template):
    path = tmp_path / "t.json"
    shirt_template.save(path)
    again = load_template(path)
    assert again.to_dict() == shirt_template.to_dict()


def _minimal():
    return {
        "format": "garment-studio-template",
        "version": 1,
        "name": "tiny",
        "garment_type": "top",
        "panels": [
            {"id": "a", "boundary": [{"name": "e0", "kind": "straight"}, {"name": "e1", "kind": "curve"}]},
            {"id": "b", "boundary": [{"name": "e0", "kind": "straight"}, {"name": "e1", "kind": "straight"}]},
        ],
        "seams": [{"a": "a.e0", "b": "b.e0"}],
    }


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.update(version="one"), "template.version"),
        (lambda d: d.update(version=99), "template.version"),
        (lambda d: d.update(garment_type="hat"), "template.garment_type"),
        (lambda d: d["panels"][0]["boundary"][1].update(kind="wavy"), "panels[0] (a).boundary[1].kind"),
        (lambda d: d["panels"][0]["boundary"][1].update(n_control=2), "panels[0] (a).boundary[1].n_control"),
        (lambda d: d["panels"][1].update(id="a"), "panels[1].id"),
        (lambda d: d["seams"][0].update(b="b.e7"), "seams[0].b"),
        (lambda d: d["seams"][0].update(b="c.e0"), "seams[0].b"),
        (lambda d: d["seams"].append({"a": "a.e0", "b": "b.e1"}), "seams[1].a"),
        (lambda d: d["seams"][0].update(ease=0), "seams[0].ease"),
        (lambda d: d.update(darts=[{"panel": "a", "edges": ["e0"]}]), "darts[0].edges"),
        (lambda d: d["panels"][0].update(grain=[0, 0]), "panels[0] (a).grain"),
        (lambda d: d["panels"][0]["boundary"][0].update(direction=[1, 0, 0]), "panels[0] (a).boundary[0].direction"),
        (lambda d: d["panels"][0]["boundary"][0].update(direction=[3, 4]), "panels[0] (a).boundary[0].direction"),
        (lambda d: d["panels"][0]["boundary"][0].update(direction="up"), "panels[0] (a).boundary[0].direction"),
        (lambda d: d.pop("panels"), "template.panels"),
    ],
)
def test_broken_template_names_the_field(edit, field):
    data = _minimal()
    template_from_dict(data)  # the unedited one is fine
    edit(data)
    with pytest.raises(TemplateError) as info:
        template_from_dict(data)
    message = str(info.value)
    assert message.startswith(field), message
    assert "\n" not in message


def test_version_1_templates_load_without_directions():
    data = _minimal()
    t = template_from_dict(data)
    assert all(s.direction is None for p in t.panels for s in p.segments)
    data["version"] = 2
    data["panels"][0]["boundary"][0]["direction"] = [0.6, -0.8]
    t = template_from_dict(data)
    assert t.panel("a").segment("e0").direction == (0.6, -0.8)
    assert t.to_dict()["version"] == 2
    assert t.to_dict()["panels"][0]["boundary"][0]["direction"] == [0.6, -0.8]


def _square_spec(clockwise: bool):
    verts = [[0, 0], [30, 0], [30, 50], [0, 50]]
    order = [0, 3, 2, 1] if clockwise else [0, 1, 2, 3]
    edges = [{"endpoints": [order[i], order[(i + 1) % 4]]} for i in range(4)]
    return {"pattern": {"panels": {"skirt_front": {"vertices": verts, "edges": edges}}, "stitches": []}}


@pytest.mark.parametrize("clockwise", [False, True])
def test_segment_directions_from_the_specification_run_counter_clockwise(clockwise):
    from garment_studio.pattern.spec import parse_spec

    t = template_from_spec(parse_spec(_square_spec(clockwise)))
    dirs = [s.direction for s in t.panels[0].segments]
    # A clockwise outline (a GarmentCode back panel drawn from the front) is mirrored
    # across its vertical, so it runs counter-clockwise like a flattened piece; +y stays.
    expected = [(0, 1), (-1, 0), (0, -1), (1, 0)] if clockwise else [(1, 0), (0, 1), (-1, 0), (0, -1)]
    assert dirs == [pytest.approx(e) for e in expected]


def test_matched_segments_carry_the_templates_direction(demo_garment, shirt_template):
    from garment_studio.pattern.psg import extract_psg

    match = extract_psg(demo_garment, template=shirt_template)
    n = 0
    for pb in match.panels.values():
        tp = shirt_template.panel_by_label()[pb.panel]
        for s in pb.segments:
            if s.name in {x.name for x in tp.segments}:
                assert s.direction == pytest.approx(tp.segment(s.name).direction, abs=1e-3)
                n += 1
            else:
                assert s.direction is None
    assert n > 0


def test_broken_file_gives_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(TemplateError, match="not valid JSON"):
        load_template(bad)
    with pytest.raises(TemplateError, match="cannot read"):
        load_template(tmp_path / "missing.json")
    bad.write_bytes(b'{"format": "\xff"}')
    with pytest.raises(TemplateError, match="not UTF-8"):
        load_template(bad)
    with pytest.raises(TemplateError, match="built-in templates are"):
        find_template("no_such_template")


def test_bad_specification(tmp_path):
    path = tmp_path / "x_specification.json"
    path.write_text(
        json.dumps({"pattern": {"panels": {"a": {"vertices": [[0, 0]], "edges": [{"endpoints": [0, 5]}]}}}})
    )
    with pytest.raises(SpecError, match=r"pattern.panels.a.edges\[0\].endpoints"):
        read_spec(path)
    assert issubclass(SpecError, TemplateError)
    # a curve without its control points is named when read, not a KeyError when drawn
    edges = [{"endpoints": [0, 1], "curvature": {"type": "quadratic"}}, {"endpoints": [1, 2]}, {"endpoints": [2, 0]}]
    panel = {"vertices": [[0, 0], [1, 0], [0, 1]], "edges": edges}
    path.write_text(json.dumps({"pattern": {"panels": {"a": panel}}}))
    with pytest.raises(SpecError, match=r"pattern.panels.a.edges\[0\].curvature.params"):
        read_spec(path)
    path.write_bytes(b'{"pattern": "\xff"}')
    with pytest.raises(SpecError, match="not UTF-8"):
        read_spec(path)


def test_builtins_cover_the_garment_types():
    templates = {t.name: t for t in builtin_templates()}
    required = ["tshirt", "shirt", "sleeveless_top", "dress", "dress_waistband", "skirt_2_panels", "skirt_4_panels"]
    for name in required + ["pants"]:
        assert name in templates
    assert {t.garment_type for t in templates.values()} <= set(GARMENT_TYPES)
    skirt4 = templates["skirt_4_panels"]
    assert sum(p.label.startswith("skirt") for p in skirt4.panels) == 4
    assert any(p.label.startswith("waistband") for p in skirt4.panels)
    assert any(p.label.startswith("sleeve") for p in templates["shirt"].panels)
    assert not any(p.label.startswith("sleeve") for p in templates["sleeveless_top"].panels)
    assert any(p.label.startswith("waistband") for p in templates["dress_waistband"].panels)
    assert not any(p.label.startswith("waistband") for p in templates["dress"].panels)


def test_builtins_rebuild_from_their_exemplars():
    from garment_studio.pattern.builtins import RECIPES, build_builtin, default_specs_root

    if not default_specs_root().is_dir():
        pytest.skip("../shared/data/garmentcode-specs is not present")
    shipped = {t.name: t for t in builtin_templates()}
    for name in RECIPES:
        assert build_builtin(name).to_dict() == shipped[name].to_dict(), name


def test_graft_sews_the_donors_panels_on_as_the_donor_does(demo_paths):
    from dataclasses import replace

    from garment_studio.pattern.labels import canonical_label

    spec = read_spec(demo_paths["spec"])
    torso = [p for p in spec.panel_order if "torso" in p]
    others = [canonical_label(p) for p in spec.panel_order if p not in torso]
    assert torso and others
    whole = template_from_spec(spec)
    base = template_from_spec(spec, keep=torso)
    assert any(s.open for p in base.panels for s in p.segments if not whole.panel(p.id).segment(s.name).open)
    grafted = graft(base, whole, others, name="grafted")
    assert grafted.name == "grafted"
    assert {p.id: p for p in grafted.panels} == {p.id: p for p in whole.panels}
    assert set(grafted.seams) == set(whole.seams) and set(grafted.darts) == set(whole.darts)
    assert set(grafted.symmetric) == set(whole.symmetric)
    with pytest.raises(TemplateError, match="in the base template already"):
        graft(grafted, whole, others[:1])
    # A donor seam must land on an open segment of the same name.
    seam = next(s for s in whole.seams if (s.a[0] in others) != (s.b[0] in others))
    target = seam.b if seam.a[0] in others else seam.a
    panel = base.panel(target[0])
    sewn = replace(panel, segments=tuple(replace(s, open=s.name != target[1] and s.open) for s in panel.segments))
    with pytest.raises(TemplateError, match="sewn already"):
        graft(replace(base, panels=tuple(sewn if p.id == panel.id else p for p in base.panels)), whole, others)
    # Two donor seams on one base segment sew it twice.
    with pytest.raises(TemplateError, match="sewn already"):
        graft(base, replace(whole, seams=(*whole.seams, seam)), others)
    renamed = replace(panel, segments=tuple(replace(s, name=s.name + "x") for s in panel.segments))
    with pytest.raises(TemplateError, match="no place in the base"):
        graft(replace(base, panels=tuple(renamed if p.id == panel.id else p for p in base.panels)), whole, others)


def test_builtins_cover_every_corpus_panel():
    from garment_studio.mesh.corpus import default_corpus_root
    from garment_studio.pattern.labels import canonical_label

    specs = sorted(default_corpus_root().glob("*/*/*_specification.json"))
    if not specs:
        pytest.skip("../shared/data/garmentcode is not present")
    have = {p.label for t in builtin_templates() for p in t.panels}
    for path in specs:
        for name in json.loads(path.read_text())["pattern"]["panels"]:
            assert canonical_label(name) in have, (path.name, name)


def test_builtin_symmetry_pairs_mirror_through_the_grain_line():
    # Mirrored through the vertical and run the other way round (both outlines
    # counter-clockwise), edge (dx, dy) comes back as (dx, -dy): within a panel
    # symmetric about its grain line and between left and right pieces alike.  A
    # waistband's or a cuff's lengths alone also fit a mirror through its
    # horizontal middle, pairing its top with the bottom.
    checked = {True: 0, False: 0}
    for t in builtin_templates():
        segs = {(p.id, s.name): s for p in t.panels for s in p.segments}
        for pair in t.symmetric:
            if pair.a[1] is None:
                continue
            da, db = segs[pair.a].direction, segs[pair.b].direction
            if da is None or db is None:
                continue
            assert db == pytest.approx((da[0], -da[1]), abs=0.05), (t.name, pair)
            checked[pair.a[0] == pair.b[0]] += 1
    assert checked[True] > 20 and checked[False] > 100


def _outline(points):
    from garment_studio.pattern.spec import SpecEdge

    p = np.asarray(points, dtype=float)
    return tuple(SpecEdge(i, p[i], p[(i + 1) % len(p)], None, None) for i in range(len(p)))


@pytest.mark.parametrize("kept_order", [False, True])
def test_edge_mirror_map_pairs_mirrored_edges_by_direction(kept_order):
    from garment_studio.pattern.from_spec import _edge_mirror_map

    # A band (a rectangle: its lengths also fit a mirror through its horizontal middle)
    # pairs its ends within itself, its top with its top.
    band = _outline([(40, 0), (40, 4), (0, 4), (0, 0)])  # right end, top, left end, bottom
    assert _edge_mirror_map(band, band, directions=(-1,)) == {0: 2, 1: 1, 2: 0, 3: 3}
    # A trapezoid and its mirror image, its outline reversed (as GarmentCode draws the
    # other side) or, as some exporters do, in the same order (then running clockwise):
    # each edge pairs with its own image, never the side seam with the centre front.
    left = _outline([(0, 0), (25, 0), (20, 60), (0, 60)])
    pts = [(-x, y) for x, y in [(0, 0), (25, 0), (20, 60), (0, 60)]]
    right = _outline(pts if kept_order else pts[::-1])
    mapped = _edge_mirror_map(left, right)
    for i, j in mapped.items():
        mirrored = {tuple(np.round([-x, y], 6)) for x, y in (left[i].start, left[i].end)}
        assert {tuple(np.round(q, 6)) for q in (right[j].start, right[j].end)} == mirrored, (i, j)

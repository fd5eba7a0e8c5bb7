"""Export: piece model, seam allowance, notches, pairs, folds, darts, DXF read back per profile."""

from __future__ import annotations

import collections
import json

import numpy as np
import pytest

from garment_studio.export.drawing import draw_pieces
from garment_studio.export.dxf import PROFILES, dxf_text, pattern_dxf, read_dxf_pieces
from garment_studio.export.garmentcode import pieces_from_spec
from garment_studio.export.piece import (
    ExportError,
    Piece,
    Segment,
    allowance_of,
    cut_polygon,
    join_on_fold,
    make_dart,
    mirrored_pairs,
    pair_mirrored,
    place_notches,
    sew_line,
    signed_area,
)
from garment_studio.resources import SAMPLES

SAMPLE_NAMES = ("shirt_mean", "skirt_2002_001")


def _spec(name):
    return json.loads((SAMPLES / name / f"{name}_specification.json").read_text())


def _true_areas_mm2(name):
    """Area of every panel of the sample's true pattern triangulation (mm^2)."""
    corners = np.load(SAMPLES / name / f"{name}_pattern_corners_cm.npy")
    labels = (SAMPLES / name / f"{name}_face_panels.txt").read_text().split()
    areas = collections.defaultdict(float)
    d1 = corners[:, 1] - corners[:, 0]
    d2 = corners[:, 2] - corners[:, 0]
    tri = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) * 100.0
    for a, label in zip(tri, labels, strict=True):
        areas[label] += a
    return areas


@pytest.fixture(scope="module")
def shirt():
    return place_notches(pieces_from_spec(_spec("shirt_mean")))


@pytest.mark.parametrize("name", SAMPLE_NAMES)
def test_spec_outlines_match_the_true_pattern_area(name):
    # The skirt has circle edges, the shirt quadratic and cubic ones: the curve
    # conventions (edge frame, arc direction) decide these areas.
    truth = _true_areas_mm2(name)
    pieces = pieces_from_spec(_spec(name))
    assert {p.name for p in pieces} == set(truth)
    for p in pieces:
        area = signed_area(sew_line(p))
        assert area > 0  # counter-clockwise
        assert abs(area / truth[p.name] - 1) < 1e-3, p.name


def _ideal_distance_check(piece, cut, seam, hem):
    """Away from its corners, every sew-line point lies at least its allowance inside the cut line; straight runs exactly at it."""
    from shapely.geometry import Point

    from garment_studio.export.curves import point_at_fraction

    ring = cut.exterior
    reach = max(seam, hem) + 1.0
    checked = 0
    for s in piece.segments:
        a = allowance_of(s, seam, hem)
        if s.length < 2 * reach + 1:
            continue
        for f in np.linspace(reach / s.length, 1 - reach / s.length, 9):
            p = point_at_fraction(s.points, f)[0]
            d = ring.distance(Point(p))
            assert d >= a - 1e-3, (piece.name, s.name, f)
            if s.kind == "straight":
                assert d == pytest.approx(a, abs=1e-2), (piece.name, s.name, f)
            checked += 1
    assert checked > 0


@pytest.mark.parametrize("seam,hem", [(10.0, 30.0), (15.0, 15.0), (5.0, 40.0)])
def test_cut_line_encloses_sew_line_at_the_allowance(shirt, seam, hem):
    from garment_studio.export.piece import sew_polygon

    for p in shirt:
        cut = cut_polygon(p, seam, hem)
        assert cut.is_valid and cut.contains(sew_polygon(p))
        _ideal_distance_check(p, cut, seam, hem)


def test_cut_corners_are_mitred_on_a_rectangle():
    sq = np.array([[0, 0], [100, 0], [100, 50], [0, 50]], float)
    segs = tuple(Segment(f"s{i}", np.array([sq[i], sq[(i + 1) % 4]]), open_edge=i == 0) for i in range(4))
    piece = Piece("rect", segs)
    cut = cut_polygon(piece, 10, 30)
    lo, hi = np.array(cut.bounds[:2]), np.array(cut.bounds[2:])
    # the hem (bottom) gets 30 mm, the rest 10 mm, corners square
    assert np.allclose(lo, [-10, -30]) and np.allclose(hi, [110, 60])
    assert cut.area == pytest.approx(120 * 90)


def test_fold_segment_has_no_allowance():
    sq = np.array([[0, 0], [100, 0], [100, 50], [0, 50]], float)
    segs = tuple(Segment(f"s{i}", np.array([sq[i], sq[(i + 1) % 4]]), fold=i == 3) for i in range(4))
    cut = cut_polygon(Piece("half", segs), 10, 30)
    assert cut.bounds[0] == pytest.approx(0.0)  # the fold (left side) is the cut line itself


def test_allowance_too_large_collapses_with_a_clear_error(shirt):
    # the skirt's waist is a concave arc: a 200 mm allowance folds over along it
    skirt = pieces_from_spec(_spec("skirt_2002_001"))
    with pytest.raises(ExportError, match="collapses along segment"):
        for p in skirt:
            cut_polygon(p, 200.0, 200.0)
    # an allowance larger than the piece itself
    with pytest.raises(ExportError, match="larger than the whole piece"):
        for p in shirt:
            cut_polygon(p, 600.0, 600.0)
    # an ordinary allowance on the same pieces is fine, as is a slit's tip inside one segment
    for p in skirt + shirt:
        cut_polygon(p, 10.0, 30.0)
    # a narrow V slit inside one segment: bridged and slashed, not a collapse
    rest = [
        np.array([[300, 0], [300, 300]], float),
        np.array([[300, 300], [0, 300]], float),
        np.array([[0, 300], [0, 0]], float),
    ]
    vent = Piece(
        "vent",
        (Segment("hem", np.array([[0, 0], [145, 0], [150, 150], [155, 0], [300, 0]], float), open_edge=True),)
        + tuple(Segment(f"s{i}", r) for i, r in enumerate(rest)),
    )
    cut_polygon(vent, 10.0, 30.0)
    assert len(draw_pieces([vent])[0].slashes) == 1


def test_a_short_step_in_the_outline_is_bridged_not_refused():
    """A segmentation's stair step at a corner comes out as a short segment of its own
    (an L of two 11 mm legs, as on pants_1005_001's cuff with model labels); its 10 mm
    allowance folds, but the neighbours' strips cover it: the cut line bridges it."""
    from shapely.geometry import LineString, Point

    sides = [
        np.array([[0, 0], [200, 0]], float),
        np.array([[200, 0], [200, 11], [211, 11]], float),  # the step
        np.array([[211, 11], [211, 150]], float),
        np.array([[211, 150], [0, 150]], float),
        np.array([[0, 150], [0, 0]], float),
    ]
    piece = Piece("cuff", tuple(Segment(f"s{i}", b) for i, b in enumerate(sides)))
    cut = cut_polygon(piece, 10.0, 30.0)
    sew = LineString(np.concatenate([s[:-1] for s in sides] + [sides[0][:1]]))
    # Every point of the cut line at least one allowance off the sew line.
    assert min(sew.distance(Point(q)) for q in np.asarray(cut.exterior.coords)) > 10.0 - 1e-6
    # A step as long as three allowances and more is no step: its fold is refused.
    long_step = list(sides)
    long_step[1] = np.array([[200, 0], [200, 40], [211, 40]], float)
    long_step[2] = np.array([[211, 40], [211, 150]], float)
    with pytest.raises(ExportError, match="collapses along segment 's1'"):
        cut_polygon(Piece("cuff", tuple(Segment(f"s{i}", b) for i, b in enumerate(long_step))), 10.0, 30.0)
    # A 14 mm zig-zag in a hem with its 30 mm hem allowance: bridged, and no mitre of the
    # zig-zag sticks out past the allowance (a mitred strip reached 62 mm below the hem).
    zigzag = np.array([[100, 0], [103.6, -4.5], [107.2, 2.7], [110.8, -4.5], [114, 0]], float)
    hem = [np.array([[0, 0], [100, 0]], float), zigzag, np.array([[114, 0], [211, 0]], float)]
    rest = [np.array([[211, 0], [211, 150]], float), np.array([[211, 150], [0, 150]], float)]
    rest.append(np.array([[0, 150], [0, 0]], float))
    segments = tuple(Segment(f"h{i}", b, open_edge=True) for i, b in enumerate(hem))
    cut = cut_polygon(Piece("skirt", segments + tuple(Segment(f"s{i}", b) for i, b in enumerate(rest))), 10.0, 30.0)
    lowest = min(y for _, y in cut.exterior.coords)
    assert -34.5 - 1e-6 <= lowest <= -30.0 + 1e-6  # the hem allowance below the zig-zag's lowest point


def test_self_intersecting_outline_is_refused():
    bow = [
        np.array([[0, 0], [100, 100]]),
        np.array([[100, 100], [100, 0]]),
        np.array([[100, 0], [0, 60]]),
        np.array([[0, 60], [0, 0]]),
    ]
    piece = Piece("bow", tuple(Segment(f"s{i}", b) for i, b in enumerate(bow)))
    with pytest.raises(ExportError, match="crosses itself"):
        cut_polygon(piece)


def test_broken_loop_is_refused():
    with pytest.raises(ExportError, match="ends at"):
        Piece("gap", (Segment("a", [[0, 0], [1, 0]]), Segment("b", [[2, 0], [0, 1]]), Segment("c", [[0, 1], [0, 0]])))


def test_notches_match_their_partners(shirt):
    by = {p.name: p for p in shirt}
    n_seams = 0
    for p in shirt:
        for s in p.segments:
            if not s.sewn or s.partner[0] == p.name:
                continue
            n_seams += 1
            other = by[s.partner[0]].segment(s.partner[1])
            mine = sorted(n.fraction for n in p.notches if n.segment == s.name)
            theirs = sorted(n.fraction for n in by[s.partner[0]].notches if n.segment == other.name)
            if s.partner_reversed:
                theirs = sorted(1.0 - f for f in theirs)
            assert len(mine) >= 2 and mine == pytest.approx(theirs), (p.name, s.name)
            # inner notches on long seams
            if max(s.length, other.length) > 300:
                assert len(mine) > 2
            # each notch sits on the sew line at its fraction of length
            for n in p.notches:
                if n.segment == s.name:
                    assert np.linalg.norm(n.position - s.points[0]) <= s.length + 1e-6
    assert n_seams == 2 * len(_spec("shirt_mean")["pattern"]["stitches"])


def _two_panel_skirt(back_rotation, right_wrong=False):
    """Front and back sewn along both sides, both drawn counter-clockwise seen from outside."""
    edges = [{"endpoints": [i, (i + 1) % 4]} for i in range(4)]
    front = {"vertices": [[-20, 0], [20, 0], [20, 50], [-20, 50]], "edges": edges, "translation": [0, 50, 15]}
    back = {"vertices": [[20, 0], [-20, 0], [-20, 50], [20, 50]], "edges": edges, "translation": [0, 50, -15]}
    front["rotation"], back["rotation"] = [0, 0, 0], back_rotation
    flag = ["right_wrong"] if right_wrong else []
    stitches = [
        [{"panel": "skirt_front", "edge": 1}, {"panel": "skirt_back", "edge": 3}, *flag],
        [{"panel": "skirt_front", "edge": 3}, {"panel": "skirt_back", "edge": 1}, *flag],
    ]
    return {"pattern": {"panels": {"skirt_front": front, "skirt_back": back}, "stitches": stitches}}


@pytest.mark.parametrize("back_rotation", [[0, 0, 0], [0, 0, 180]])
def test_seam_direction_comes_from_the_stitch_not_the_placement(back_rotation):
    """Sewn edges run against each other (right_wrong: the same way), wherever the panels are placed.

    With the back placed upside down, the ends of each side seam lie nearer
    crossed, which once decided the direction and got it wrong.
    """
    for right_wrong in (False, True):
        pieces = {p.name: p for p in pieces_from_spec(_two_panel_skirt(back_rotation, right_wrong))}
        for p in pieces.values():
            for s in p.segments:
                if s.partner is None:
                    continue
                other = pieces[s.partner[0]].segment(s.partner[1])
                # In the piece's own frame: the front's side at x = +200 mm runs up, the back's runs down.
                ends = np.array([s.points[0], s.points[-1]])
                theirs = np.array([other.points[0], other.points[-1]])
                theirs = theirs[::-1] if s.partner_reversed else theirs
                assert np.allclose(ends[:, 1], theirs[:, 1]) != right_wrong, (p.name, s.name, right_wrong)


@pytest.mark.parametrize("name", ["shirt_mean", "skirt"])
def test_seam_directions_survive_writing_and_reading_back(name):
    """Written panels run counter-clockwise; seams whose sides then run the same way are marked right_wrong."""
    from garment_studio.export.garmentcode import spec_from_pieces

    spec = _two_panel_skirt([0, 0, 0]) if name == "skirt" else _spec(name)
    before = pieces_from_spec(spec)
    after = {p.name: p for p in pieces_from_spec(spec_from_pieces(before))}
    seams = 0
    for p in before:
        q = after[p.name]
        assert len(q.segments) == len(p.segments)
        for a, b in zip(p.segments, q.segments):
            assert (a.partner is None) == (b.partner is None)
            if a.partner is not None:
                assert a.partner_reversed == b.partner_reversed, (p.name, a.name)
                seams += 1
    assert seams >= 4


def test_mirrored_pairs_export_once(shirt):
    pairs = mirrored_pairs(shirt)
    assert len(pairs) == 4  # torso front/back and sleeve front/back
    paired = pair_mirrored(shirt)
    assert len(paired) == 4 and all(p.quantity == 2 and p.mirrored_pair for p in paired)
    d = draw_pieces(paired)
    assert all("Quantity: 2" in x.text and any("cut 1 pair" in t for t in x.text) for x in d)


def test_halves_join_on_the_fold(shirt):
    # left_ftorso's centre-front edge (x = 0 in the spec, edge 6) is sewn to right_ftorso's
    centre = next(
        s for s in {p.name: p for p in shirt}["left_ftorso"].segments if s.partner and s.partner[0] == "right_ftorso"
    )
    joined = join_on_fold(shirt, "left_ftorso", centre.name)
    names = {p.name for p in joined}
    assert "right_ftorso" not in names and "ftorso" in names
    ftorso = next(p for p in joined if p.name == "ftorso")
    assert ftorso.cut_on_fold
    # every seam that named the dropped half now names an existing segment of the joined piece
    for p in joined:
        for s in p.segments:
            if s.partner and s.partner[0] == "ftorso":
                ftorso.segment(s.partner[1])
    d = draw_pieces([ftorso])[0]
    assert len(d.fold_lines) == 1
    fold = ftorso.segment(centre.name)
    # the cut line runs on the fold line there (zero allowance)
    from shapely.geometry import Point, Polygon

    assert Polygon(d.cut).exterior.distance(Point(0.5 * (fold.points[0] + fold.points[-1]))) < 1e-6
    with pytest.raises(ExportError, match="not sewn"):
        join_on_fold(shirt, "left_ftorso", next(s.name for s in ftorso.segments if s.open_edge))


def _darted_piece():
    # A 200 x 150 rectangle with a 40 mm wide, 80 mm deep dart in its top edge.
    pts = [[0, 0], [200, 0], [200, 150], [120, 150], [100, 70], [80, 150], [0, 150]]
    pts = np.array(pts, float)
    names = ["hem", "side_r", "top_r", "leg_in", "leg_out", "top_l", "side_l"]
    segs = []
    for i, n in enumerate(names):
        partner = {"leg_in": ("dp", "leg_out"), "leg_out": ("dp", "leg_in")}.get(n)
        segs.append(
            Segment(
                n, np.array([pts[i], pts[(i + 1) % 7]]), open_edge=n == "hem", partner=partner, dart=partner is not None
            )
        )
    piece = Piece("dp", tuple(segs))
    return piece.replace(darts=(make_dart(piece, "leg_in", "leg_out"),))


def test_darts_are_restored_as_wedge_legs_and_drill_hole():
    piece = place_notches([_darted_piece()])[0]
    dart = piece.darts[0]
    assert np.allclose(dart.apex, [100, 70])
    assert np.allclose(dart.drill, [100, 80])  # 10 mm from the point, inside the dart
    cut = cut_polygon(piece)
    from shapely.geometry import Point, Polygon

    wedge = Polygon([[120, 150], [100, 70], [80, 150]])
    assert cut.contains(wedge)  # the cut line bridges the dart
    assert cut.bounds[3] == pytest.approx(160)  # straight across at the seam allowance
    dart_notches = [n for n in piece.notches if n.segment in ("leg_in", "leg_out")]
    assert len(dart_notches) == 2
    d = draw_pieces([piece])[0]
    for n in d.notches:
        if n.notch.segment in ("leg_in", "leg_out"):
            assert Polygon(d.cut).exterior.distance(Point(n.reference[0])) < 1.0  # starts on the cut line
    assert len(d.internal_lines) == 2 and d.drill_holes.shape == (1, 2)


@pytest.mark.parametrize("profile", PROFILES)
def test_dxf_reads_back_clean_for_every_profile(tmp_path, profile, shirt):
    pieces = shirt + [place_notches([_darted_piece()])[0]]
    truth = _true_areas_mm2("shirt_mean")
    drawings = draw_pieces(pieces)
    path = tmp_path / f"p_{profile}.dxf"
    text = dxf_text(pattern_dxf(drawings, profile), profile)
    text.encode("ascii")
    path.write_text(text, encoding="ascii")
    back = read_dxf_pieces(path)
    auditor = back.pop("__audit__")
    assert not auditor.has_errors and not auditor.errors and not auditor.fixes
    assert set(back) == {p.name for p in pieces}
    astm = profile != "aama"
    for p, d in zip(pieces, drawings, strict=True):
        blk = back[p.name]
        assert blk["insert"] is not None  # placed by INSERT
        sew = blk["polylines"]["14"][0]
        cut = blk["polylines"]["1"][0]
        area = abs(signed_area(sew))
        reference = truth.get(p.name, abs(signed_area(sew_line(p))))
        assert abs(area / reference - 1) < 1e-3, p.name
        from shapely.geometry import Polygon

        assert Polygon(cut).contains(Polygon(sew))
        assert Polygon(cut).exterior.hausdorff_distance(Polygon(d.cut).exterior) < 1e-6
        # notches: one line per notch, starting on the cut line
        notch_lines = [x for layer in ("4", "80", "81", "82", "83") for x in blk["lines"].get(layer, [])]
        assert len(notch_lines) == len(p.notches)
        for line in notch_lines:
            assert Polygon(cut).exterior.distance(_point(line[0])) < 0.6
        assert len(blk["lines"]["7"]) == 1  # grain line
        assert len(blk["points"]["2"]) >= len(p.segments)  # turn points
        for key in ("Piece Name: ", "Size: ", "Quantity: ", "Material: ", "Category: ", "Units: "):
            assert any(t.startswith(key) for t in blk["texts"]), key
        assert f"Piece Name: {p.name}" in blk["texts"]
        if astm:
            assert np.allclose(blk["polylines"]["84"][0], cut) and np.allclose(blk["polylines"]["87"][0], sew)
        if p.darts:
            assert len(blk["polylines"]["8"]) == 2 and len(blk["points"]["13"]) == 1
    # Notch partners line up in the file too: read each inner notch's position back from its
    # line (projected onto the segment's sew line) and compare fractions across the seam.
    by = {p.name: p for p in pieces}

    def inner_fractions(piece_name, seg_name):
        from shapely.geometry import LineString

        seg = by[piece_name].segment(seg_name)
        line = LineString(seg.points)
        out = []
        for layer in ("4", "80", "81", "82", "83"):
            for ln in back[piece_name]["lines"].get(layer, []):
                base = _point(ln[0])
                f = line.project(base) / line.length
                if 0.05 < f < 0.95 and line.distance(base) < 10.5:
                    out.append(f)
        return sorted(out)

    checked = 0
    for p in pieces:
        for s in p.segments:
            if s.sewn and s.partner[0] != p.name:
                mine = inner_fractions(p.name, s.name)
                theirs = inner_fractions(*s.partner)
                if s.partner_reversed:
                    theirs = sorted(1 - f for f in theirs)
                assert mine == pytest.approx(theirs, abs=2e-3), (p.name, s.name)
                checked += len(mine)
    assert checked > 0


def _point(p):
    from shapely.geometry import Point

    return Point(float(p[0]), float(p[1]))


def test_dxf_astm_puts_notch_kinds_on_their_layers(tmp_path):
    piece = _darted_piece()
    for kind, layer in (("T", "80"), ("castle", "81"), ("check", "82"), ("U", "83"), ("V", "4")):
        d = draw_pieces(place_notches([piece], kind=kind))
        path = tmp_path / f"{kind}.dxf"
        path.write_text(dxf_text(pattern_dxf(d, "astm"), "astm"), encoding="ascii")
        blk = read_dxf_pieces(path)["dp"]
        assert len(blk["lines"][layer]) == len(d[0].notches)
        # aama keeps them all on layer 4
        path.write_text(dxf_text(pattern_dxf(d, "aama"), "aama"), encoding="ascii")
        assert len(read_dxf_pieces(path)["dp"]["lines"]["4"]) == len(d[0].notches)


def test_dxf_units(tmp_path):
    d = draw_pieces([_darted_piece()], units="inch")
    path = tmp_path / "in.dxf"
    path.write_text(dxf_text(pattern_dxf(d, "aama", units="inch"), "aama"), encoding="ascii")
    blk = read_dxf_pieces(path)["dp"]
    sew = blk["polylines"]["14"][0]
    assert abs(signed_area(sew)) == pytest.approx(abs(signed_area(sew_line(_darted_piece()))) / 25.4**2, rel=1e-6)
    assert "Units: inch" in blk["texts"]


def test_text_is_seven_bit_ascii():
    from garment_studio.export.drawing import ascii_text

    assert ascii_text("Ärmel vorne – links") == "Armel vorne ? links"
    piece = _darted_piece().replace(name="Vorderteil ä")
    text = dxf_text(pattern_dxf(draw_pieces([piece]), "aama"))
    text.encode("ascii")
    assert "Piece Name: Vorderteil a" in text


def test_empty_pattern_is_refused():
    with pytest.raises(ExportError, match="no pieces"):
        draw_pieces([])
    with pytest.raises(ExportError, match="no segments"):
        Piece("x", ())


def test_fold_candidates_find_the_centre_seams(shirt):
    from garment_studio.export.piece import fold_candidates

    found = fold_candidates(shirt)
    assert sorted(p.split("_", 1)[1] for p, _ in found) == ["btorso", "ftorso"]
    out = shirt
    for piece, seg in found:
        out = join_on_fold(out, piece, seg)
    assert sorted(p.name for p in out if p.cut_on_fold) == ["btorso", "ftorso"]
    draw_pieces(out)  # every seam partner still resolves


def test_holes_become_internal_cutouts(tmp_path):
    from garment_studio.export.piece import piece_area

    sq = np.array([[0, 0], [300, 0], [300, 200], [0, 200]], float)
    segs = tuple(Segment(f"s{i}", np.array([sq[i], sq[(i + 1) % 4]])) for i in range(4))
    hole = np.array([[100, 50], [100, 150], [200, 150], [200, 50]], float)  # clockwise, as a hole runs
    piece = Piece("holed", segs, cutouts=(hole,))
    assert piece_area(piece) == pytest.approx(300 * 200 - 100 * 100)
    d = draw_pieces([piece])[0]
    ((sew_loop, cut_loop),) = d.cutouts
    assert abs(signed_area(cut_loop)) == pytest.approx(80 * 80)  # shrunk by the 10 mm seam allowance
    path = tmp_path / "h.dxf"
    doc = pattern_dxf([d], "astm")
    used = {e.dxf.layer for b in doc.blocks for e in b} | {e.dxf.layer for e in doc.modelspace()}
    assert used <= {layer.dxf.name for layer in doc.layers}  # every layer in use is declared
    path.write_text(dxf_text(doc, "astm"), encoding="ascii")
    blk = read_dxf_pieces(path)["holed"]
    assert len(blk["polylines"]["11"]) == 1 and len(blk["polylines"]["86"]) == 1
    assert len(blk["polylines"]["14"]) == 2
    bad = Piece("bad", segs, cutouts=(hole + [250, 0],))
    with pytest.raises(ExportError, match="hole"):
        draw_pieces([bad])


def test_fold_puts_the_grain_along_the_fold():
    from garment_studio.export.piece import oriented

    # two mirrored trapezoid halves whose shared centre line leans 10 degrees off the y axis
    lean = np.array([np.sin(np.radians(10)), np.cos(np.radians(10))])
    a, b = np.array([0.0, 0.0]), 400 * lean
    corners = {"left_x": [a, b, b + [-200, 0], a + [-250, 0]]}
    corners["right_x"] = [p * [-1, 1] for p in corners["left_x"]][::-1]
    centre = {"left_x": ("s0", ("right_x", "s3")), "right_x": ("s3", ("left_x", "s0"))}
    pieces = []
    for name, pts in corners.items():
        seg_name, partner = centre[name]
        segs = tuple(
            Segment(f"s{i}", np.array([pts[i], pts[(i + 1) % 4]]), partner=partner if f"s{i}" == seg_name else None)
            for i in range(4)
        )
        pieces.append(oriented(Piece(name, segs)))
    (joined,) = join_on_fold(pieces, "left_x", "s0")
    g = joined.grain[1] - joined.grain[0]
    assert abs(abs(g @ lean) / np.linalg.norm(g) - 1) < 1e-9
    assert joined.cut_on_fold and joined.name == "x"


def test_fit_cubic_recovers_a_cubic_and_stays_tame_on_few_points():
    from garment_studio.export.curves import bezier_points, fit_cubic, point_polyline_distance, sample_bezier

    ctrl = np.array([[0, 0], [30, 80], [120, 90], [150, 10]], float)
    fitted, err = fit_cubic(sample_bezier(ctrl, 2.0))
    assert err < 0.2  # mm, on a 250 mm curve
    dense = bezier_points(ctrl, np.linspace(0, 1, 200))
    assert point_polyline_distance(bezier_points(fitted, np.linspace(0, 1, 200)), dense).max() < 0.2
    few = np.array([[0, 0], [20, 5], [40, 6], [60, 0]], float)
    fitted, err = fit_cubic(few)
    curve = bezier_points(fitted, np.linspace(0, 1, 100))
    assert err < 2.0 and curve[:, 1].max() < 10 and curve[:, 1].min() > -2


def test_arc_conventions():
    from garment_studio.export.curves import abs_to_rel, arc_to_cubics, bezier_points, rel_to_abs, sample_arc

    s, e = np.array([0.0, 0.0]), np.array([100.0, 0.0])
    assert np.allclose(rel_to_abs(s, e, [0.5, 0.2]), [50, 20])  # v runs to the left of the chord
    assert np.allclose(abs_to_rel(s, e, [50, -20]), [0.5, -0.2])
    # right = 1 turns counter-clockwise (measured against the corpus' true patterns): a half
    # circle from (0, 0) to (100, 0) counter-clockwise passes below the chord
    half = sample_arc(s, e, 50.0, False, True, step=1.0)
    assert half[:, 1].min() == pytest.approx(-50, abs=0.01) and half[:, 1].max() < 1e-9
    cubics = arc_to_cubics(s, e, 50.0, False, True)
    pts = np.concatenate([bezier_points(c, np.linspace(0, 1, 50)) for c in cubics])
    assert np.abs(np.linalg.norm(pts - [50, 0], axis=1) - 50).max() < 0.02


def test_narrow_slit_is_bridged_and_slashed(tmp_path):
    pts = np.array([[0, 0], [145, 0], [150, 120], [155, 0], [300, 0], [300, 200], [0, 200]], float)
    segs = tuple(Segment(f"s{i}", np.array([pts[i], pts[(i + 1) % 7]]), open_edge=True) for i in range(7))
    d = draw_pieces([Piece("vent", segs)])[0]
    (slash,) = d.slashes
    assert np.allclose(slash[0], [150, 120]) and np.allclose(slash[1], [150, -30], atol=1e-6)
    path = tmp_path / "v.dxf"
    path.write_text(dxf_text(pattern_dxf([d], "aama")), encoding="ascii")
    assert len(read_dxf_pieces(path)["vent"]["polylines"]["11"]) == 1
    # an ordinary rectangle has no slash
    sq = np.array([[0, 0], [100, 0], [100, 50], [0, 50]], float)
    assert (
        draw_pieces([Piece("r", tuple(Segment(f"s{i}", np.array([sq[i], sq[(i + 1) % 4]])) for i in range(4)))])[
            0
        ].slashes
        == ()
    )


def _ring_piece(gap_mm: float, r_in: float = 120.0, r_out: float = 300.0) -> Piece:
    """A circular tier cut as one piece: a ring open by ``gap_mm`` at its inner edge."""
    gap = gap_mm / r_in
    t = np.linspace(gap / 2, 2 * np.pi - gap / 2, 121)
    outer = np.column_stack([r_out * np.cos(t), r_out * np.sin(t)])
    inner = np.column_stack([r_in * np.cos(t[::-1]), r_in * np.sin(t[::-1])])
    segs = (
        Segment("hem", outer, kind="curve", open_edge=True),
        Segment("end_b", np.array([outer[-1], inner[0]])),
        Segment("waist", inner, kind="curve"),
        Segment("end_a", np.array([inner[-1], outer[0]])),
    )
    return Piece("tier", segs)


def test_allowances_meeting_across_a_ring_gap_are_refused():
    # 12 mm between the ends: two 10 mm allowances overlap and would leave the inner circle uncut.
    with pytest.raises(ExportError, match="meet across a gap"):
        cut_polygon(_ring_piece(12.0), 10, 10)
    from shapely.geometry import Point

    # 40 mm leaves room for both: the cut line goes round the waist too.
    cut = cut_polygon(_ring_piece(40.0), 10, 10)
    assert cut.distance(Point(0.0, 0.0)) > 100.0

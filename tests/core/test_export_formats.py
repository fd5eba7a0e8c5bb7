"""Export formats and the CLI: SVG, PDF (full size, tiled), PNG, GarmentCode JSON round trip, pattern-file adapter, bad input."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon

from garment_studio.export.adapter import load_pieces, pieces_from_pattern
from garment_studio.export.api import ExportOptions, export_pattern, prepare_pieces, render
from garment_studio.export.drawing import draw_pieces
from garment_studio.export.garmentcode import check_spec, pieces_from_spec, spec_from_pieces, to_3d
from garment_studio.export.pdf import PAGE_SIZES_MM, pdf_full_size, pdf_tiled, tile_grid
from garment_studio.export.piece import ExportError, place_notches, sew_line, signed_area
from garment_studio.pattern.builtins import default_specs_root
from garment_studio.resources import SAMPLES

SPECS = default_specs_root()
SHIRT = SAMPLES / "shirt_mean" / "shirt_mean_specification.json"


def _spec(path=SHIRT):
    return json.loads(Path(path).read_text())


@pytest.fixture(scope="module")
def shirt_drawings():
    return draw_pieces(place_notches(pieces_from_spec(_spec())))


# --------------------------------------------------------------------------- a flattened pattern, built by hand


def _flat_piece(name, quad, partners, n=6, id0=0):
    """A quadrilateral piece, each side split into ``n`` chords, fan-triangulated around its centre."""
    from garment_studio.flatten.pattern_file import Piece, Segment

    quad = np.asarray(quad, float)
    names = ("hem", "side_r", "top", "side_l")
    boundary, seg_idx = [], []
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        start = len(boundary)
        for t in np.linspace(0, 1, n, endpoint=False):
            boundary.append(a + t * (b - a))
        seg_idx.append([*range(start, start + n), (start + n) % (4 * n)])
    verts = np.vstack([boundary, quad.mean(0)])
    c = len(verts) - 1
    faces = [[i, (i + 1) % (4 * n), c] for i in range(4 * n)]
    segs = tuple(
        Segment(
            name=names[k],
            kind="straight",
            vertices=seg_idx[k],
            source_vertices=np.asarray(seg_idx[k]) + id0,
            control_points=[verts[seg_idx[k][0]], verts[seg_idx[k][-1]]],
            open_edge=names[k] not in partners,
            partner=partners.get(names[k]),
            reversed_partner=True,
        )
        for k in range(4)
    )
    return Piece(
        name=name,
        label=0,
        vertices=verts,
        faces=faces,
        vertex_ids=np.arange(len(verts)) + id0,
        face_ids=np.arange(len(faces)) + id0,
        corners=[0, n, 2 * n, 3 * n],
        segments=segs,
        grain=[[0, 50], [0, 350]],
    )


def _flat_pattern():
    from garment_studio.flatten.pattern_file import Pattern, Seam

    front = _flat_piece(
        "front",
        [[-250, 0], [250, 0], [220, 400], [-220, 400]],
        {"side_r": ("back", "side_l"), "side_l": ("back", "side_r")},
    )
    back = _flat_piece(
        "back",
        [[-260, 0], [260, 0], [230, 420], [-230, 420]],
        {"side_r": ("front", "side_l"), "side_l": ("front", "side_r")},
        id0=100,
    )
    seams = (Seam(("front", "side_r"), ("back", "side_l")), Seam(("front", "side_l"), ("back", "side_r")))
    return Pattern(pieces=(front, back), seams=seams, source=None)


def test_adapter_keeps_areas_partners_and_placement():
    pattern = _flat_pattern()
    # a 3D garment: the front 120 mm in front of the body, the back behind it, turned round
    g = np.zeros((200, 3))
    f, b = pattern.pieces
    g[f.vertex_ids] = np.c_[f.vertices, np.full(len(f.vertices), 120.0)]
    g[b.vertex_ids] = np.c_[-b.vertices[:, 0], b.vertices[:, 1], np.full(len(b.vertices), -120.0)]
    pieces = pieces_from_pattern(pattern, g, clearance_mm=None)
    for p, src in zip(pieces, pattern.pieces, strict=True):
        assert abs(signed_area(sew_line(p)) / src.area_mm2 - 1) < 1e-3
        assert p.source_area == pytest.approx(src.area_mm2)
        assert np.allclose(to_3d(src.vertices, p.placement), g[src.vertex_ids], atol=1e-6)
    assert pieces[0].segment("side_r").partner == ("back", "side_l")
    assert pieces[0].segment("hem").open_edge
    # pushed clear of the garment along its normal, still parallel to its fit
    cleared = pieces_from_pattern(pattern, g, clearance_mm=30.0)
    z = [to_3d(src.vertices, p.placement)[:, 2] for p, src in zip(cleared, pattern.pieces, strict=True)]
    assert np.allclose(z[0], 150.0) and np.allclose(z[1], -150.0)
    notched = place_notches(pieces)
    assert sum(n.segment == "side_r" for n in notched[0].notches) == sum(
        n.segment == "side_l" for n in notched[1].notches
    )


def _write_pattern(tmp_path, pattern=None):
    from garment_studio.flatten.pattern_file import save_pattern

    path = tmp_path / "flat.pattern.json"
    save_pattern(pattern or _flat_pattern(), path)
    return path


def _cli(*args):
    from garment_studio.cli import main

    return main(["export", *map(str, args)])


@pytest.mark.parametrize("suffix", [".dxf", ".svg", ".pdf", ".json", ".png"])
def test_cli_exports_a_pattern_file(tmp_path, capsys, suffix):
    src = _write_pattern(tmp_path)
    out = tmp_path / f"out{suffix}"
    assert _cli(src, "-o", out) == 0
    assert out.is_file() and out.stat().st_size > 0
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # as open() would make it, not the temp file's 0600
    data = out.read_bytes()
    if suffix == ".dxf":
        from garment_studio.export.dxf import read_dxf_pieces

        back = read_dxf_pieces(out)
        assert not back.pop("__audit__").has_errors and set(back) == {"front", "back"}
    elif suffix == ".json":
        spec = json.loads(data)
        assert check_spec(spec) == [] and set(spec["pattern"]["panels"]) == {"front", "back"}
        assert len(spec["pattern"]["stitches"]) == 2
    elif suffix == ".png":
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
    elif suffix == ".pdf":
        assert data[:5] == b"%PDF-"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_cli_gerber_tiled_pairs_and_fold(tmp_path):
    assert _cli(SHIRT, "-o", tmp_path / "g.dxf", "--profile", "gerber", "--pairs", "--units", "cm") == 0
    assert _cli(SHIRT, "-o", tmp_path / "t.pdf", "--tile", "letter", "--notch", "V") == 0
    pieces, _ = load_pieces(SHIRT)
    centre = next(
        s.name
        for s in {p.name: p for p in pieces}["left_btorso"].segments
        if s.partner and s.partner[0] == "right_btorso"
    )
    assert _cli(SHIRT, "-o", tmp_path / "f.svg", "--fold", f"left_btorso:{centre}") == 0
    assert 'id="piece-btorso"' in (tmp_path / "f.svg").read_text()


def _one_line_error(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("garment-studio: error: ") and "\n" not in err and "Traceback" not in err
    return err


@pytest.mark.parametrize("suffix", [".svg", ".json"])
def test_skip_bad_pieces_leaves_out_a_crossed_outline_and_writes_the_rest(tmp_path, capsys, suffix):
    pattern = _flat_pattern()
    f = pattern.pieces[0]
    v = f.vertices.copy()
    v[[6, 12]] = v[[12, 6]]  # a bow tie (see below)
    bowtie = _write_pattern(
        tmp_path, dataclasses.replace(pattern, pieces=(dataclasses.replace(f, vertices=v), pattern.pieces[1]))
    )
    out = tmp_path / f"out{suffix}"
    assert _cli(bowtie, "-o", out) == 1 and not out.exists()
    capsys.readouterr()
    assert _cli(bowtie, "-o", out, "--skip-bad-pieces") == 0
    captured = capsys.readouterr()
    assert "left out" in captured.err and f.name in captured.err
    assert "1 left out" in captured.out
    text = out.read_text()
    assert pattern.pieces[1].name in text and f.name not in text


def test_cli_bad_input_one_message_and_no_file(tmp_path, capsys):
    from garment_studio.flatten.pattern_file import Pattern

    out = tmp_path / "out.dxf"
    # empty pattern
    empty = _write_pattern(tmp_path, Pattern(pieces=()))
    assert _cli(empty, "-o", out) == 1
    assert "no pieces" in _one_line_error(capsys)
    # self-intersecting outline: swap two corners of the front
    pattern = _flat_pattern()
    f = pattern.pieces[0]
    v = f.vertices.copy()
    v[[6, 12]] = v[[12, 6]]  # the corners (250, 0) and (220, 400) trade places
    bad = dataclasses.replace(f, vertices=v)
    bowtie = _write_pattern(tmp_path, dataclasses.replace(pattern, pieces=(bad, pattern.pieces[1])))
    assert _cli(bowtie, "-o", out) == 1
    assert "crosses itself" in _one_line_error(capsys)
    # unwritable path: the folder is a file
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    assert _cli(SHIRT, "-o", blocker / "out.dxf") == 1
    assert "cannot write" in _one_line_error(capsys)
    # allowance so large that the offset collapses: an existing file is left as it was
    out.write_text("keep me")
    skirt = SAMPLES / "skirt_2002_001" / "skirt_2002_001_specification.json"
    assert _cli(skirt, "-o", out, "--seam-allowance", "200", "--hem-allowance", "200") == 1
    assert "collapses" in _one_line_error(capsys)
    assert out.read_text() == "keep me"
    # not a pattern at all
    junk = tmp_path / "junk.pattern.json"
    junk.write_text("{not json")
    assert _cli(junk, "-o", tmp_path / "j.svg") == 1
    _one_line_error(capsys)
    assert _cli(tmp_path / "missing.pattern.json", "-o", tmp_path / "m.svg") == 1
    _one_line_error(capsys)
    assert _cli(SHIRT, "-o", tmp_path / "x.docx") == 1
    assert ".dxf" in _one_line_error(capsys)
    # a malformed --allowance number
    assert _cli(SHIRT, "-o", tmp_path / "a.svg", "--allowance", "*:*=1.2.3") == 1
    assert "PIECE:SEGMENT=MM" in _one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["out.dxf", "file.txt", "junk.pattern.json", "flat.pattern.json"]
    )


# --------------------------------------------------------------------------- SVG, PDF, PNG


def test_svg_is_one_to_one_in_mm_with_groups(shirt_drawings):
    from garment_studio.export.svg import pattern_svg

    root = ET.fromstring(pattern_svg(shirt_drawings))
    ns = {"s": "http://www.w3.org/2000/svg"}
    vb = [float(x) for x in root.get("viewBox").split()]
    assert root.get("width") == f"{vb[2]:.3f}mm" and root.get("height") == f"{vb[3]:.3f}mm"
    pieces = root.findall("s:g", ns)
    assert len(pieces) == len(shirt_drawings)
    for g, d in zip(pieces, shirt_drawings, strict=True):
        classes = [c.get("class") for c in g.findall("s:g", ns)]
        assert {"cut", "sew", "notch", "grain", "text"} <= set(classes)
        path = g.find("s:g[@class='sew']/s:path", ns).get("d")
        pts = np.array([[float(a), -float(b)] for a, b in re.findall(r"([-\d.]+),([-\d.]+)", path)])
        assert signed_area(pts) == pytest.approx(signed_area(d.sew), rel=1e-4)
        assert len(g.findall("s:g[@class='notch']/s:path", ns)) == len(d.notches)


def _page_streams(pdf: bytes) -> list[bytes]:
    return re.findall(rb"stream\r?\n(.*?)endstream", pdf, flags=re.S)


def _ctm_scale_before(stream: bytes, op_pos: int) -> float:
    scale = 1.0
    for m in re.finditer(rb"([-\d.]+) ([-\d.]+) ([-\d.]+) ([-\d.]+) ([-\d.]+) ([-\d.]+) cm", stream[:op_pos]):
        scale *= float(m.group(1))
    return scale


@pytest.mark.parametrize("page", ["a4", "letter"])
def test_tiled_pdf_test_square_is_100_mm(shirt_drawings, page):
    pdf = pdf_tiled(shirt_drawings, page)
    grid = tile_grid(shirt_drawings, page)
    assert 0 < len(grid.pages) <= grid.rows * grid.cols
    streams = [s for s in _page_streams(pdf) if b" re" in s or b"Tf" in s]
    first = next(s for s in streams if b"Print at 100 %" in s)
    m = re.search(rb"([-\d.]+) ([-\d.]+) ([-\d.]+) ([-\d.]+) re", first)
    scale = _ctm_scale_before(first, m.start())
    w_mm = float(m.group(3)) * scale * 25.4 / 72.0
    h_mm = float(m.group(4)) * scale * 25.4 / 72.0
    assert w_mm == pytest.approx(100.0, abs=1e-3) and h_mm == pytest.approx(100.0, abs=1e-3)
    pw, ph = PAGE_SIZES_MM[page]
    media = re.findall(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", pdf)
    assert media and all(
        abs(float(a) * 25.4 / 72 - pw) < 0.05 and abs(float(b) * 25.4 / 72 - ph) < 0.05 for a, b in media
    )
    labels = set(re.findall(rb"Page ([A-Z]+\d+)", pdf))
    assert len(labels) == len(grid.pages) and len(media) == len(grid.pages) + 1  # blank pages left out


@pytest.mark.skipif(shutil.which("pdftoppm") is None, reason="pdftoppm not installed")
def test_tiled_pdf_renders_and_the_square_measures_10_cm(tmp_path, shirt_drawings):
    from PIL import Image

    path = tmp_path / "t.pdf"
    path.write_bytes(pdf_tiled(shirt_drawings, "a4"))
    subprocess.run(["pdftoppm", "-r", "127", "-f", "1", "-l", "2", "-png", str(path), str(tmp_path / "pg")], check=True)
    pages = sorted(tmp_path.glob("pg-*.png"))
    assert len(pages) == 2
    img = np.asarray(Image.open(pages[0]).convert("L")) < 128  # 5 px per mm
    assert abs(img.shape[0] - 297 * 5) <= 2 and abs(img.shape[1] - 210 * 5) <= 2
    # The square's left edge is at the 10 mm margin, its top 44 mm from the top of the page; the
    # text is above 36 mm and the tile map below 150 mm.  Look down its middle column, then across.
    col = img[:, 10 * 5 + 250]
    row_hits = np.flatnonzero(col)
    rows_in_square = row_hits[(row_hits > 38 * 5) & (row_hits < 148 * 5)]
    top, bottom = rows_in_square.min(), rows_in_square.max()
    assert (bottom - top) / 5 == pytest.approx(100.0, abs=0.8)
    mid = img[(top + bottom) // 2]
    hits = np.flatnonzero(mid[: 10 * 5 + 600])
    assert (hits.max() - hits.min()) / 5 == pytest.approx(100.0, abs=0.8)
    assert np.asarray(Image.open(pages[1]).convert("L")).min() < 128  # the first tile has drawing on it


def test_full_size_pdf_page_per_piece_and_roll(shirt_drawings):
    pdf = pdf_full_size(shirt_drawings)
    media = re.findall(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", pdf)
    assert len(media) == len(shirt_drawings)
    for (w, h), d in zip(media, shirt_drawings, strict=True):
        size = d.bbox[1] - d.bbox[0]
        assert float(w) * 25.4 / 72 == pytest.approx(size[0] + 20, abs=0.05)
        assert float(h) * 25.4 / 72 == pytest.approx(size[1] + 20, abs=0.05)
    roll = pdf_full_size(shirt_drawings, roll_width=1500)
    media = re.findall(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", roll)
    assert len(media) == 1 and float(media[0][0]) * 25.4 / 72 == pytest.approx(1500, abs=0.05)
    with pytest.raises(ExportError, match="wider than"):
        pdf_full_size(shirt_drawings, roll_width=200)


def test_png_preview(shirt_drawings):
    import io

    from PIL import Image

    from garment_studio.export.pdf import png_preview

    img = Image.open(io.BytesIO(png_preview(shirt_drawings)))
    assert img.size[0] > 200 and img.size[1] > 200


# --------------------------------------------------------------------------- GarmentCode JSON


def _round_trip(spec):
    pieces = pieces_from_spec(spec)
    out = spec_from_pieces(pieces)
    assert check_spec(out) == []
    assert set(out["pattern"]["panels"]) == set(spec["pattern"]["panels"])
    position = {(p.name, int(s.name[1:])): j for p in pieces for j, s in enumerate(p.segments)}
    orig = {
        frozenset((d["panel"], position[(d["panel"], d["edge"])]) for d in st[:2]) for st in spec["pattern"]["stitches"]
    }
    new = {frozenset((d["panel"], d["edge"]) for d in st[:2]) for st in out["pattern"]["stitches"]}
    assert orig == new
    again = {p.name: p for p in pieces_from_spec(json.loads(json.dumps(out)))}
    for p in pieces:
        q = again[p.name]
        assert len(q.segments) == len(p.segments)
        assert signed_area(sew_line(q)) == pytest.approx(signed_area(sew_line(p)), rel=1e-4)
        assert np.allclose(q.placement.translation, p.placement.translation)
        assert [s.kind for s in q.segments] == [s.kind for s in p.segments]
    return out


@pytest.mark.parametrize("name", ["shirt_mean", "skirt_2002_001"])
def test_garmentcode_json_round_trip_samples(name):
    _round_trip(_spec(SAMPLES / name / f"{name}_specification.json"))


@pytest.mark.skipif(not SPECS.is_dir(), reason="../shared/data/garmentcode-specs not present")
def test_garmentcode_json_round_trip_all_specs():
    files = sorted(SPECS.glob("*_specification.json"))
    assert files
    for f in files:
        spec = json.loads(f.read_text())
        assert check_spec(spec) == [], f.name
        _round_trip(spec)


def test_garmentcode_json_from_polyline_curves():
    # A flattened pattern knows its curves only as polylines: they become fitted cubics,
    # split alike on both sides of a seam where one cubic would stray more than 0.5 mm.
    pieces = [
        p.replace(segments=tuple(dataclasses.replace(s, beziers=None, arc=None) for s in p.segments))
        for p in pieces_from_spec(_spec(SAMPLES / "skirt_2002_001" / "skirt_2002_001_specification.json"))
        + pieces_from_spec(_spec())
    ]
    out = spec_from_pieces(pieces, tol=0.5)
    assert check_spec(out) == []
    back = {p.name: p for p in pieces_from_spec(out)}
    for p in pieces:
        assert signed_area(sew_line(back[p.name])) == pytest.approx(signed_area(sew_line(p)), rel=5e-3)
    panels = out["pattern"]["panels"]
    for st in out["pattern"]["stitches"]:
        assert all(0 <= d["edge"] < len(panels[d["panel"]]["edges"]) for d in st[:2])
    n_seams = sum(1 for p in pieces for s in p.segments if s.partner) // 2
    assert len(out["pattern"]["stitches"]) >= n_seams


def test_garmentcode_json_keeps_a_bent_line_the_flattening_left_free():
    # A segment the template calls straight but the flattening left free bends: the
    # GarmentCode file must follow it (a straight edge cut 40-150 mm off corpus pieces),
    # while a line within 0.5 mm of its chord stays a straight edge.
    from garment_studio.flatten.pattern_file import Pattern

    piece = _flat_piece("front", [[-250, 0], [250, 0], [220, 400], [-220, 400]], {}, n=12)
    hem = np.asarray(piece.segment("hem").vertices)
    for bow, curved in ((30.0, True), (0.3, False)):
        verts = piece.vertices.copy()
        verts[hem, 1] -= bow * (1 - (verts[hem, 0] / 250.0) ** 2)  # corners stay
        bent = Pattern(pieces=(dataclasses.replace(piece, vertices=verts),), seams=(), source=None)
        pieces = pieces_from_pattern(bent)
        spec = spec_from_pieces(pieces)
        edges = spec["pattern"]["panels"]["front"]["edges"]
        assert sum("curvature" in e for e in edges) == (1 if curved else 0)
        back = pieces_from_spec(spec)[0]
        assert Polygon(sew_line(back)).hausdorff_distance(Polygon(sew_line(pieces[0]))) < (0.5 if curved else 0.31)


def test_check_spec_finds_structural_problems():
    spec = _spec()
    assert check_spec(spec) == []
    broken = json.loads(json.dumps(spec))
    broken["pattern"]["stitches"].append([{"panel": "nope", "edge": 0}, {"panel": "left_ftorso", "edge": 0}])
    panel = broken["pattern"]["panels"]["left_ftorso"]
    panel["edges"][0]["endpoints"] = [0, 3]
    panel["edges"][1]["curvature"] = {"type": "spline", "params": []}
    problems = check_spec(broken)
    assert any("missing edge" in p for p in problems)
    assert any("does not end where" in p for p in problems)
    assert any("unknown curvature" in p for p in problems)
    assert check_spec({"pattern": {"panels": {}}}) == ["'pattern.panels' is missing or empty"]


def test_options_are_checked():
    pieces = pieces_from_spec(_spec())
    for bad in (
        ExportOptions(profile="dwg"),
        ExportOptions(seam_allowance=-1),
        ExportOptions(units="ft"),
        ExportOptions(tile="a3"),
        ExportOptions(notch="W"),
    ):
        with pytest.raises(ExportError):
            export_pattern(pieces, "/tmp/never-written.dxf", bad)
    assert not Path("/tmp/never-written.dxf").exists()
    prepared = prepare_pieces(pieces, ExportOptions(pairs=True))
    assert isinstance(render(prepared, ".svg", ExportOptions()), str)


def test_export_of_a_real_flattened_pattern(tmp_path):
    """The bundled skirt, flattened by the project's own solver, exports with its areas and seams intact."""
    from garment_studio.export.dxf import read_dxf_pieces
    from garment_studio.flatten.pattern_file import save_pattern
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import prepare, run
    from garment_studio.mesh.io import read_mesh

    folder = SAMPLES / "skirt_2002_001"
    garment = read_mesh(folder / "skirt_2002_001_sim.obj", labels=folder / "skirt_2002_001_face_panels.txt")
    system = prepare(garment)
    pattern = dataclasses.replace(to_pattern(system, run(system)), source=str(folder / "skirt_2002_001_sim.obj"))
    src = tmp_path / "skirt.pattern.json"
    save_pattern(pattern, src)
    pieces, _ = load_pieces(src)
    assert all(p.placement is not None for p in pieces)  # placed from the 3D mesh
    from garment_studio.export.piece import sew_polygon

    for p in pieces:
        sew_polygon(p)  # the solver's skirt outlines are valid: raises ExportError if not
    assert _cli(src, "-o", tmp_path / "s.dxf", "--profile", "astm") == 0
    back = read_dxf_pieces(tmp_path / "s.dxf")
    assert not back.pop("__audit__").has_errors
    from shapely.geometry import Polygon

    notched = {p.name: p for p in place_notches(pieces)}
    for p in pattern.pieces:
        blk = back[p.name]
        sew = blk["polylines"]["14"][0]
        assert abs(abs(signed_area(sew)) / abs(p.area_mm2) - 1) < 1e-3, p.name
        assert Polygon(blk["polylines"]["1"][0]).contains(Polygon(sew))
        notch_lines = sum(len(blk["lines"].get(layer, [])) for layer in ("4", "80", "81", "82", "83"))
        assert notch_lines == len(notched[p.name].notches)
    for seam in pattern.seams:
        a = sum(n.segment == seam.a[1] for n in notched[seam.a[0]].notches)
        b = sum(n.segment == seam.b[1] for n in notched[seam.b[0]].notches)
        assert a == b >= 2
    assert _cli(src, "-o", tmp_path / "s.json") == 0
    spec = json.loads((tmp_path / "s.json").read_text())
    assert check_spec(spec) == [] and len(spec["pattern"]["stitches"]) >= len(pattern.seams)
    again = {p.name: p for p in pieces_from_spec(spec)}
    for p in pieces:
        assert signed_area(sew_line(again[p.name])) == pytest.approx(signed_area(sew_line(p)), rel=5e-3)


def test_per_segment_allowance_size_and_material():
    from shapely.geometry import Point, Polygon

    from garment_studio.export.curves import point_at_fraction

    pieces = pieces_from_spec(_spec())
    options = ExportOptions(allowances=(("*", "*", 15.0), ("left_ftorso", "e0", 40.0)), size="M", material="denim")
    prepared = {p.name: p for p in prepare_pieces(pieces, options)}
    d = {x.piece.name: x for x in draw_pieces(list(prepared.values()), options.seam_allowance, options.hem_allowance)}
    ring = Polygon(d["left_ftorso"].cut).exterior
    hem = prepared["left_ftorso"].segment("e0")
    assert ring.distance(Point(point_at_fraction(hem.points, 0.5)[0])) == pytest.approx(40.0, abs=1e-3)
    side = prepared["right_ftorso"].segment("e6")
    assert ring is not None and Polygon(d["right_ftorso"].cut).exterior.distance(
        Point(point_at_fraction(side.points, 0.5)[0])
    ) == pytest.approx(15.0, abs=1e-3)
    assert "Size: M" in d["left_ftorso"].text and "Material: denim" in d["left_ftorso"].text
    with pytest.raises(ExportError, match="segments are"):
        prepare_pieces(pieces, ExportOptions(allowances=(("left_ftorso", "e99", 5.0),)))

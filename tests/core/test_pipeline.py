"""`garment-studio run`: the whole headless pipeline on the small bundled skirt."""

import json

import ezdxf

from garment_studio.cli import main
from garment_studio.flatten.pattern_file import load_pattern
from garment_studio.resources import SAMPLES


def test_run_writes_every_output(tmp_path):
    folder = SAMPLES / "skirt_2002_001"
    mesh = folder / "skirt_2002_001_sim.obj"
    labels = folder / "skirt_2002_001_face_panels.txt"
    assert main(["run", str(mesh), "--labels", str(labels), "-o", str(tmp_path)]) == 0
    stem = tmp_path / "skirt_2002_001"
    pattern = load_pattern(f"{stem}.pattern.json")
    assert len(pattern.pieces) == 4
    metrics = json.loads((tmp_path / "skirt_2002_001.json").read_text())
    assert 0 < metrics["total"]["D"] < 0.1
    doc = ezdxf.readfile(f"{stem}.dxf")
    assert len([b for b in doc.blocks if not b.name.startswith("*")]) == 4
    for suffix in (".svg", ".pdf", "_tiled_a4.pdf", "_garmentcode.json", ".png", "_astm.dxf", ".obj"):
        assert (tmp_path / f"skirt_2002_001{suffix}").stat().st_size > 0, suffix


def test_run_output_that_is_a_file_is_one_line_error(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("not a folder")
    mesh = SAMPLES / "skirt_2002_001" / "skirt_2002_001_sim.obj"
    assert main(["run", str(mesh), "-o", str(taken)]) == 1
    err = capsys.readouterr().err
    assert "cannot make the output folder" in err and "Traceback" not in err
    assert taken.read_text() == "not a folder"


def test_run_refuses_a_garment_too_big_to_flatten_before_segmenting_it(tmp_path, capsys, monkeypatch):
    from garment_studio.flatten import solver

    monkeypatch.setattr(solver, "MAX_FACES", 1000)  # the small skirt has 2068 faces
    mesh = SAMPLES / "skirt_2002_001" / "skirt_2002_001_sim.obj"
    assert main(["run", str(mesh), "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "flattening stops at 1,000" in err and "Traceback" not in err
    assert "== segment" not in err and not list(tmp_path.iterdir())  # nothing was segmented


def test_export_can_leave_out_a_piece_that_cannot_be_cut(tmp_path, capsys):
    """One sliver piece must not stop the headless pipeline from cutting the others."""
    from garment_studio.export.adapter import load_pieces
    from garment_studio.export.api import ExportOptions, drop_uncuttable

    spec = SAMPLES / "skirt_2002_001" / "skirt_2002_001_specification.json"
    pieces, _ = load_pieces(spec)
    options = ExportOptions(seam_allowance=10.0)
    kept, problems = drop_uncuttable(pieces, options)
    assert len(kept) == len(pieces) and not problems
    # The waistband is a few cm tall: a 300 mm allowance folds over itself there.
    kept, problems = drop_uncuttable(pieces, ExportOptions(seam_allowance=300.0, hem_allowance=300.0))
    assert len(kept) < len(pieces) and len(problems) == len(pieces) - len(kept)
    assert all("left out" in p and "collapses" in p for p in problems)
    out = tmp_path / "p.svg"
    assert main(["export", str(spec), "-o", str(out), "--seam-allowance", "300", "--hem-allowance", "300"]) == 1
    assert not out.exists()

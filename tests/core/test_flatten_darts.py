"""Opening darts (flatten.darts): a welded dart's line is found on the mesh, cut open,
and the flattened piece gets the dart's wedge."""

from __future__ import annotations

import numpy as np
import pytest

from garment_studio.flatten.darts import angle_deficit, cut_open, dart_line, free_dart_lines, open_darts
from garment_studio.mesh.topology import boundary_loops

DART = np.deg2rad(20.0)


def _cone(rings: int = 12, sectors: int = 48, radius: float = 200.0, flat: bool = False):
    """A cone (mm) whose point lacks DART of its angle, meshed by a polar grid: every
    radial grid line from the rim to the point is a welded dart's line."""
    sin_a = 1.0 if flat else 1.0 - DART / (2 * np.pi)
    phi = np.linspace(0.0, 2 * np.pi, sectors, endpoint=False)
    r = radius * np.arange(1, rings + 1) / rings
    R, P = np.meshgrid(r, phi, indexing="ij")
    ring = np.column_stack(
        [(R * sin_a * np.cos(P)).ravel(), (R * sin_a * np.sin(P)).ravel(), (-R * np.sqrt(1 - sin_a**2)).ravel()]
    )
    V = np.vstack([[0.0, 0.0, 0.0], ring])
    idx = lambda i, j: 1 + i * sectors + j % sectors  # noqa: E731
    F = [[0, idx(0, j), idx(0, j + 1)] for j in range(sectors)]
    for i in range(rings - 1):
        for j in range(sectors):
            a, b, c, d = idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)
            F += [[a, d, c], [a, c, b]]
    return V, np.asarray(F, dtype=np.int64)


def _rim_segments(F, mouth: int = 1 + 11 * 48):
    """The outline starting at ``mouth`` (by default the rim vertex at angle 0 of the
    default cone), and the rim as two segments meeting there."""
    outline = boundary_loops(F)[0]
    outline = np.roll(outline, -int(np.flatnonzero(outline == mouth)[0]))
    return outline, {"before": np.append(outline[1:], outline[0]), "after": outline[:2]}


def _opening_deg(X, first, second):
    point = X[first[-1]]
    a, b = X[first[0]] - point, X[second[-1]] - point
    return abs(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def test_the_dart_line_runs_from_the_mouth_to_the_point():
    V, F = _cone()
    assert np.degrees(angle_deficit(V, F)[0]) == pytest.approx(20.0, abs=0.5)
    outline, _ = _rim_segments(F)
    line = dart_line(V, F, outline, int(outline[0]), length=200.0)
    assert line is not None
    assert line[-1] == 0  # the point
    assert line[0] in outline[[0, 1, 2, -1, -2]]
    assert len(line) == 13  # straight in along a radial grid line, one vertex per ring


def test_no_dart_is_found_where_the_cloth_lacks_no_angle():
    V, F = _cone(flat=True)
    outline, _ = _rim_segments(F)
    assert dart_line(V, F, outline, int(outline[0]), length=200.0) is None


def test_the_cut_cone_flattens_with_the_darts_wedge():
    import igl

    V, F = _cone()
    outline, segments = _rim_segments(F)
    cut = open_darts(V, F, segments, [(int(outline[0]), ("in", "out"), 200.0)], find_more=False)
    assert not cut.missing and len(cut.darts) == 1 and cut.points == [0]
    # A template dart whose mouth is no corner (its two segments merged) is missing, and says why.
    merged = {"rim": np.append(outline, outline[0])}
    inside = open_darts(V, F, merged, [(int(outline[5]), ("in", "out"), 200.0)], find_more=False)
    assert inside.missing == [(("in", "out"), "corner")] and not inside.darts
    (first, a), (second, b) = cut.darts[0]
    assert (first, second) == ("in", "out")
    V2 = np.vstack([V, V[cut.copied]])
    # One outline through both legs: before -> into the point -> back out -> after.
    loop = boundary_loops(cut.faces)
    assert len(loop) == 1 and len(loop[0]) == len(outline) + 2 * 12
    assert cut.segments["before"][-1] == a[0] and a[-1] == b[0] == 0 and b[-1] == cut.segments["after"][0]
    assert np.array_equal(V2[a], V2[b[::-1]])  # the two legs are the same line in 3D
    # The development of a cone is a sector: conformal flattening opens exactly the dart.
    fixed = np.array([1, 1 + 6 * 48 + 24])
    uv, _ = igl.lscm(V2, cut.faces, fixed, (V2[fixed] - V2[0])[:, :2])
    assert _opening_deg(uv, a, b) == pytest.approx(20.0, abs=1.0)


def test_a_dart_the_template_does_not_name_is_found_and_cuts_its_segment_in_two():
    import igl

    V, F = _cone()
    lines = free_dart_lines(V, F, boundary_loops(F)[0])
    assert len(lines) == 1 and lines[0][-1] == 0  # one dart (every radial line would do), ending at the point
    # The rim in two segments, the dart's mouth inside the first.
    outline, _ = _rim_segments(F, mouth=int(lines[0][0]))
    outline = np.roll(outline, 10)
    segments = {"rim": outline[:21], "rest": np.append(outline[20:], outline[0])}
    cut = open_darts(V, F, segments, [])
    assert len(cut.darts) == 1 and cut.points == [0]
    (first, a), (second, b) = cut.darts[0]
    assert (first, second) == ("dart1.1", "dart1.2")
    # The rim is cut at the mouth: its first part ends on one copy, the second starts on the other.
    assert list(cut.segments) == ["rim", "rim.2", "rest"] and cut.parents == {"rim.2": "rim"}
    assert cut.segments["rim"][-1] == a[0] and b[-1] == cut.segments["rim.2"][0]
    V2 = np.vstack([V, V[cut.copied]])
    fixed = np.array([1, 1 + 6 * 48 + 24])
    uv, _ = igl.lscm(V2, cut.faces, fixed, (V2[fixed] - V2[0])[:, :2])
    assert _opening_deg(uv, a, b) == pytest.approx(20.0, abs=1.0)
    # Only the darts ending at the points given open.
    assert open_darts(V, F, segments, [], only=set()).darts == []
    # An outline of one segment runs from one copy of the mouth round to the other.
    loop, _ = _rim_segments(F, mouth=int(lines[0][0]))
    whole = open_darts(V, F, {"rim": np.append(loop, loop[0])}, [])
    (_, a), (_, b) = whole.darts[0]
    assert list(whole.segments) == ["rim"] and whole.segments["rim"][0] == b[-1] and whole.segments["rim"][-1] == a[0]


def test_a_line_shorter_than_a_dart_is_not_taken_for_one():
    # The same cone, shorter from point to rim than a dart the template does not name can be.
    # (FREE_MIN_LENGTH_MM: 90 mm.)
    V, F = _cone(radius=60.0)
    assert free_dart_lines(V, F, boundary_loops(F)[0]) == []
    V, F = _cone(radius=135.0)
    assert len(free_dart_lines(V, F, boundary_loops(F)[0])) == 1


def test_every_face_at_the_cut_keeps_to_one_side_of_it():
    V, F = _cone()
    outline, _ = _rim_segments(F)
    line = dart_line(V, F, outline, int(outline[0]), length=200.0)
    F2, copies = cut_open(F, len(V), line)
    assert len(copies) == len(line) - 1
    uses_copy = np.isin(F2, copies).any(axis=1)
    uses_line = np.isin(F2, line[:-1]).any(axis=1)
    assert uses_copy.any() and uses_line.any()
    assert not np.any(np.isin(F2, copies).any(axis=1) & np.isin(F2, line[:-1]).any(axis=1))


def test_a_dart_whose_legs_cross_has_a_negative_opening():
    from garment_studio.flatten.solver import _dart_opening, _segment_data

    # A dart in a piece's top edge, the piece below: the outline runs counter-clockwise,
    # right to left along the top, so into the point from the right-hand mouth and out
    # to the left-hand one.
    V3 = np.zeros((3, 3))
    first = _segment_data(V3, "in", "straight", [0, 2])
    second = _segment_data(V3, "out", "straight", [2, 1])
    open_ = np.array([[10.0, 100.0], [-10.0, 100.0], [0.0, 0.0]])
    crossed = open_[[1, 0, 2]]
    assert np.degrees(_dart_opening(open_, first, second)) == pytest.approx(11.4, abs=0.1)
    assert np.degrees(_dart_opening(crossed, first, second)) == pytest.approx(-11.4, abs=0.1)


# ------------------------------------------------------------------ the corpus
def _true_dart_vertices(cg, garment):
    """Vertices with two true pattern positions within one panel: on a welded dart."""
    corners = np.round(cg.pattern_corners_cm(), 2)
    seen: dict = {}
    for f, face in enumerate(garment.faces):
        for k in range(3):
            seen.setdefault((int(face[k]), int(garment.labels[f])), set()).add(tuple(corners[f, k]))
    out = np.zeros(garment.n_vertices, dtype=bool)
    out[[v for (v, _), pts in seen.items() if len(pts) > 1]] = True
    return out


def _darted_corpus(limit: int):
    """The smallest corpus garments (true labels) whose true pattern has darts."""
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
    from garment_studio.pattern.labels import canonical_label
    from garment_studio.pattern.psg import extract_psg

    if not default_corpus_root().is_dir():
        pytest.skip("../shared/data/garmentcode is not present")
    out = []
    for cg in sorted(iter_corpus(default_corpus_root()), key=lambda c: c.mesh_path.stat().st_size):
        stitches = cg.specification()["pattern"].get("stitches", [])
        if not any(s[0]["panel"] == s[1]["panel"] for s in stitches):
            continue
        g = cg.load()
        g = g.with_labels(g.labels, tuple(canonical_label(n, warn=False) for n in g.label_names))
        out.append((cg, g, extract_psg(g)))
        if len(out) == limit:
            break
    if not out:
        pytest.skip("no corpus garment with darts in its pattern")
    return out


def test_corpus_darts_open_on_their_true_lines_and_bring_the_pieces_nearer_their_patterns():
    from garment_studio.export.adapter import pieces_from_pattern
    from garment_studio.export.garmentcode import check_spec, spec_from_pieces
    from garment_studio.flatten.metrics import pattern_metrics
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import Toggles, Weights, _dart_opening, _dart_pairs, prepare, run

    opened_any = closed_any = free_any = parts_paired = 0
    with_darts, without = [], []
    for cg, g, match in _darted_corpus(5):
        on_dart = _true_dart_vertices(cg, g)
        rms = {}
        for open_darts_ in (False, True):
            system = prepare(g, match, open_darts=open_darts_)
            step = run(system, Weights(), Toggles())
            pattern = to_pattern(system, step, Weights(), Toggles())
            metrics = pattern_metrics(pattern, system.garment, cg.pattern_corners_cm())["pieces"]
            rms[open_darts_] = {k: m["truth"]["rms_mm"] for k, m in metrics.items()}
        darted = {piece for piece, _ in pattern.darts}
        # Mirrored segments pair part by part where darts' mouths cut them: every pair
        # names two flattened segments of about the same length on the drape.
        drape_mm = {
            (piece.name, s.name): float(np.linalg.norm(np.diff(g.vertices[s.source_vertices], axis=0), axis=1).sum())
            for piece in pattern.pieces
            for s in piece.segments
        }
        template_pairs = {(tuple(sp.a), tuple(sp.b)) for sp in match.symmetric_pairs}
        for a, b, _ in pattern.symmetry:
            if (a, b) not in template_pairs:
                parts_paired += 1
                assert abs(drape_mm[a] - drape_mm[b]) < 0.1 * max(drape_mm[a], drape_mm[b]), f"{cg.name} {a} {b}"
        opened_any += len(pattern.darts)
        closed_any += sum("closes up when flattened" in m or "stay mirror images" in m for m in system.problems)
        free_any += sum(a.startswith("dart") for _, (a, _) in pattern.darts)
        # Sewn segments cut at a dart's mouth are sewn part to part: a valid GarmentCode pattern.
        assert check_spec(spec_from_pieces(pieces_from_pattern(pattern))) == [], cg.name
        # Every piece keeps the stretch prior, those cut again after their darts closed too.
        assert all(p.narrow is not None for p in system.panels), cg.name
        for p in system.panels:
            X = step.uv[p.offset : p.offset + p.n]
            # A dart stays open only where its wedge opens: the others are closed again.
            assert all(_dart_opening(X, a, b) > 0 for a, b in _dart_pairs(p)), f"{cg.name} {p.name}"
            legs = [s for s in p.segments if s.dart]
            assert len(legs) == 2 * sum(piece == p.name for piece, _ in pattern.darts)
            for s in legs:
                assert on_dart[p.vmap[s.verts[1:-1]]].all(), f"{cg.name} {p.name} {s.name} is off the true dart"
        for piece in darted:
            assert not metrics[piece]["self_intersects"] and metrics[piece]["flipped"] == 0
            # Its legs are sewn to each other: straight and equally long.
            for a, b in (d[1] for d in pattern.darts if d[0] == piece):
                la, lb = metrics[piece]["segments"][a], metrics[piece]["segments"][b]
                assert abs(la["length_mm"] - lb["length_mm"]) < 1.0, f"{cg.name} {piece} {a}"
                assert max(la["straightness_mm"], lb["straightness_mm"]) < 0.5, f"{cg.name} {piece} {a}"
            # Left and right pieces keep the same darts.
            mirror = piece.replace("left", "right") if "left" in piece else piece.replace("right", "left")
            if mirror in metrics:
                assert sum(d[0] == mirror for d in pattern.darts) == sum(d[0] == piece for d in pattern.darts)
        with_darts += [rms[True][k] for k in darted]
        without += [rms[False][k] for k in darted]
    assert opened_any > 0 and closed_any > 0 and free_any > 0 and parts_paired > 0
    # Nearer the true patterns on the whole.
    assert np.mean(with_darts) < 0.9 * np.mean(without)


def test_no_dart_opens_on_remeshed_garments_that_have_none():
    """An isotropic remesh offers straight lines of edges anywhere (its lattice); without
    a cone point at their end they are not darts (skirt_1003_001 and dress_1003_001
    opened 1 and 2 such darts before the concentration rules)."""
    pytest.importorskip("gpytoolbox")
    from garment_studio.flatten.solver import _dart_pairs, prepare
    from garment_studio.mesh.corpus import default_corpus_root, iter_corpus
    from garment_studio.pattern.labels import canonical_label
    from garment_studio.pattern.psg import extract_psg
    from garment_studio.segment.remesh import isotropic_remesh

    if not default_corpus_root().is_dir():
        pytest.skip("../shared/data/garmentcode is not present")
    checked = 0
    for cg in sorted(iter_corpus(default_corpus_root()), key=lambda c: c.mesh_path.stat().st_size):
        stitches = cg.specification()["pattern"].get("stitches", [])
        if any(s[0]["panel"] == s[1]["panel"] for s in stitches):
            continue
        g = cg.load()
        g = isotropic_remesh(g.with_labels(g.labels, tuple(canonical_label(n, warn=False) for n in g.label_names)))
        system = prepare(g, extract_psg(g))
        assert [p.name for p in system.panels if _dart_pairs(p)] == [], cg.name
        checked += 1
        if checked == 6:
            break
    assert checked


def test_a_pin_on_a_dart_mouth_holds_the_copy_nearest_its_target():
    from garment_studio.flatten.edits import pin_unknowns
    from garment_studio.flatten.solver import Weights, _dart_pairs, prepare, run

    for _, g, match in _darted_corpus(5):
        system = prepare(g, match)
        darted = [p for p in system.panels if _dart_pairs(p)]
        if darted:
            break
    else:
        pytest.skip("no dart opens on the smallest darted corpus garments")
    p = darted[0]
    first, second = _dart_pairs(p)[0]
    a, b = int(first.verts[0]), int(second.verts[-1])  # the mouth's two copies
    vertex = int(p.vmap[a])
    assert int(p.vmap[b]) == vertex and a != b
    uv = run(system, Weights()).uv
    for copy in (a, b):
        target = tuple(uv[p.offset + copy] + 0.5)
        pins, notes = pin_unknowns(system, {(p.name, vertex): target}, uv)
        assert not notes and list(pins) == [p.offset + copy]
    # Without a layout, the first copy.
    assert list(pin_unknowns(system, {(p.name, vertex): (0.0, 0.0)})[0]) == [p.offset + min(a, b)]

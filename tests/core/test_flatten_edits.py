"""2D editing in core: dragged corners as solver pins, splitting and merging segments (no Qt)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from garment_studio.flatten import edits, metrics
from garment_studio.flatten.solver import prepare, run
from garment_studio.resources import SAMPLES

SKIRT = SAMPLES / "skirt_2002_001"


@pytest.fixture(scope="module")
def skirt():
    from garment_studio.mesh.io import read_mesh

    return read_mesh(SKIRT / "skirt_2002_001_sim.obj", labels=SKIRT / "skirt_2002_001_face_panels.txt", units="cm")


@pytest.fixture(scope="module")
def skirt_psg(skirt):
    from garment_studio.pattern.psg import extract_psg

    return extract_psg(skirt)


def _flips(system, step) -> list[int]:
    return [metrics.flipped_faces(step.uv[p.offset : p.offset + p.n], p.faces) for p in system.panels]


def _drag(system, step, panel_index: int, mm: float):
    """Pins for dragging the panel's first corner ``mm`` away from the panel's centre (the app's policy)."""
    p = system.panels[panel_index]
    uv = step.uv[p.offset : p.offset + p.n]
    local = {int(g): i for i, g in enumerate(p.vmap)}
    corner_uv = {v: uv[local[v]] for v in edits.corners(system.match, p.name)}
    vertex = next(iter(corner_uv))
    away = corner_uv[vertex] - uv.mean(axis=0)
    target = corner_uv[vertex] + mm * away / np.linalg.norm(away)
    pins = edits.pins_after_drag({}, corner_uv, p.name, vertex, target)
    return pins, (p.name, vertex), target


@pytest.mark.parametrize("warm", [True, False], ids=["warm", "cold"])
def test_a_dragged_corner_lands_on_its_target_and_nothing_folds(skirt, skirt_psg, warm):
    system = prepare(skirt, skirt_psg)
    base = run(system)
    i = int(np.argmax([p.area for p in system.panels]))
    pins, key, target = _drag(system, base, i, 15.0)
    unknowns, notes = edits.pin_unknowns(system, pins)
    assert not notes and len(unknowns) == len(edits.corners(skirt_psg, key[0])) >= 3
    step = run(system, start=base if warm else None, pins=unknowns)
    dragged = next(k for k, v in unknowns.items() if np.allclose(v, target))
    # Measured: 1e-4 mm on every pin, 15 mm from where the corner was.
    assert np.linalg.norm(step.uv[dragged] - target) < 0.5
    assert max(np.linalg.norm(step.uv[k] - np.array(v)) for k, v in unknowns.items()) < 0.5
    assert np.linalg.norm(step.uv[dragged] - base.uv[dragged]) > 14.5
    assert _flips(system, step) == [0] * len(system.panels)
    assert np.all(np.isfinite(step.uv)) and not step.energies["failed_panels"]
    # The edit breaks the piece's symmetry and sets its seams' lengths: both are reported, not forced.
    assert any("pinned corners" in n for n in system.cache["seam_problems"])


@pytest.mark.parametrize("warm", [True, False], ids=["warm", "cold"])
def test_straight_lines_between_pinned_corners_are_held_unless_the_drape_bends_them(skirt, skirt_psg, warm):
    """Between dragged and pinned corners a straight side is held on the line between
    the pins (left free, a guard-freed side bent 5.9 mm under a drag where it had bent
    1.0), unless it bends by more than PIN_LINE_LIMIT where the drag starts: forcing
    those straight took a waistband's stretch D from 0.003 to 7 under a 15 mm drag
    (dress_1001_001), and they stay as free as without the drag."""
    from garment_studio.flatten.metrics import stretch_D
    from garment_studio.flatten.result import to_pattern
    from garment_studio.flatten.solver import PIN_LINE_LIMIT

    system = prepare(skirt, skirt_psg)
    base = run(system)
    fits = system.cache["fits"]
    freed = {
        (p.name, s.name)
        for p in system.panels
        for s in p.segments
        if s.kind == "straight" and "skip" in fits[(p.name, s.name)]
    }
    # The panel with the most freed straight lines.
    i = max(range(len(system.panels)), key=lambda k: sum(key[0] == system.panels[k].name for key in freed))
    p = system.panels[i]
    assert any(key[0] == p.name for key in freed)
    pins, _key, _target = _drag(system, base, i, 15.0)
    unknowns, _ = edits.pin_unknowns(system, pins)
    step = run(system, start=base if warm else None, pins=unknowns)
    X0 = base.uv[p.offset : p.offset + p.n]
    X = step.uv[p.offset : p.offset + p.n]
    lines = [s for s in p.segments if s.kind == "straight"]
    assert all(p.offset + s.verts[0] in unknowns and p.offset + s.verts[-1] in unknowns for s in lines)

    def bend(Y, s):
        return metrics.straightness(Y[s.verts]) / np.linalg.norm(Y[s.verts[-1]] - Y[s.verts[0]])

    held = [s for s in lines if bend(X0, s) <= PIN_LINE_LIMIT]
    bent = [s for s in lines if bend(X0, s) > PIN_LINE_LIMIT]
    assert held and max(metrics.straightness(X[s.verts]) for s in held) < 0.5
    piece = next(pc for pc in to_pattern(system, step).pieces if pc.name == p.name)
    constrained = {sg.name for sg in piece.segments if sg.constrained}
    assert {s.name for s in held} <= constrained and not {s.name for s in bent} & constrained
    assert stretch_D(p.V3, p.faces, X) < 0.1  # 0.025 here; 7 on the waistband above
    assert _flips(system, step) == [0] * len(system.panels)
    # The pins held them for that solve only: without pins the drape's bend is free again.
    again = run(system, start=step)
    piece = next(pc for pc in to_pattern(system, again).pieces if pc.name == p.name)
    assert {sg.name for sg in piece.segments if sg.kind == "straight" and not sg.constrained} == {
        name for q, name in freed if q == p.name
    }


def test_without_pins_the_corner_stays(skirt, skirt_psg):
    system = prepare(skirt, skirt_psg)
    base = run(system)
    pins, _, target = _drag(system, base, 0, 15.0)
    unknowns, _ = edits.pin_unknowns(system, pins)
    dragged = next(k for k, v in unknowns.items() if np.allclose(v, target))
    step = run(system, start=base)
    assert np.linalg.norm(step.uv[dragged] - base.uv[dragged]) < 2.0


def test_after_a_pinned_solve_the_seams_are_the_unpinned_ones_again(skirt, skirt_psg):
    # A pinned solve leaves the seams of its pinned panel free; an unpinned warm re-solve
    # that reuses a cached factor must report (and guard with) its own seams, not those.
    system = prepare(skirt, skirt_psg)
    base = run(system)
    held = list(system.cache["held_seams"])
    warm = run(system, start=base)
    i = int(np.argmax([p.area for p in system.panels]))
    pins, _, _ = _drag(system, warm, i, 15.0)
    unknowns, _ = edits.pin_unknowns(system, pins)
    run(system, start=warm, pins=unknowns)
    assert len(system.cache["held_seams"]) < len(held)
    run(system, start=warm)
    assert len(system.cache["held_seams"]) == len(held)
    assert not [n for n in system.cache["seam_problems"] if "pinned" in n]


def test_pins_are_validated_and_stale_pins_reported(skirt, skirt_psg):
    system = prepare(skirt, skirt_psg)
    with pytest.raises(ValueError, match="pins"):
        run(system, pins={system.n_vertices + 5: (0.0, 0.0)})
    with pytest.raises(ValueError, match="finite"):
        run(system, pins={0: (np.nan, 0.0)})
    p = system.panels[0]
    outside = int(np.setdiff1d(np.arange(skirt.n_vertices), p.vmap)[0])
    unknowns, notes = edits.pin_unknowns(system, {(p.name, outside): (0, 0), ("no such panel", 1): (0, 0)})
    assert unknowns == {} and len(notes) == 2


def _loop(boundary) -> list[int]:
    out = []
    for s in boundary.segments:
        out += [int(v) for v in s.vertices[:-1]]
    return out


def test_split_a_seam_splits_both_sides_and_merge_restores(skirt, skirt_psg):
    psg = skirt_psg
    pname, seg = next((n, s) for n, b in psg.panels.items() for s in b.segments if s.partner and len(s.vertices) > 20)
    qname, tname = seg.partner
    vertex = int(seg.vertices[len(seg.vertices) // 2])
    split = edits.split_segment(psg, pname, seg.name, vertex)
    for name in (pname, qname):
        assert len(split.panels[name].segments) == len(psg.panels[name].segments) + 1
        assert _loop(split.panels[name]) == _loop(psg.panels[name])  # the outline is covered once, as before
    halves = [s for s in split.panels[pname].segments if s.name.startswith(seg.name + ".")]
    assert [int(h.vertices[-1]) for h in halves][:1] == [vertex] and int(halves[1].vertices[0]) == vertex
    for h in halves:  # sewn half to half, both ways
        q, t = h.partner
        assert q == qname and split.segment(q, t).partner == (pname, h.name)
        assert len(np.intersect1d(h.vertices, split.segment(q, t).vertices)) == len(h.vertices)
    assert vertex in edits.corners(split, pname) and vertex not in edits.corners(psg, pname)
    system = prepare(skirt, split)
    assert len(system.seam_pairs) == len(prepare(skirt, psg).seam_pairs) + 1
    assert _flips(system, run(system)) == [0] * len(system.panels)
    merged = edits.merge_segments(split, pname, halves[1].name, halves[0].name)  # either order
    for name in (pname, qname):
        a, b = merged.panels[name].segments, psg.panels[name].segments
        assert [(s.name, s.kind, s.partner) for s in a] == [(s.name, s.kind, s.partner) for s in b]
        assert all(np.array_equal(s.vertices, t.vertices) for s, t in zip(a, b, strict=True))


def test_merge_refuses_what_cannot_be_one_segment(skirt_psg):
    psg = skirt_psg
    pname, boundary = next((n, b) for n, b in psg.panels.items() if len(b.segments) >= 4)
    segs = boundary.segments
    with pytest.raises(ValueError, match="share a corner"):
        edits.merge_segments(psg, pname, segs[0].name, segs[2].name)
    mixed = next(
        (a, b)
        for b_ in psg.panels.values()
        for a, b in zip(b_.segments, b_.segments[1:] + b_.segments[:1], strict=True)
        if (a.partner is None) != (b.partner is None)
    )
    with pytest.raises(ValueError, match="sewn"):
        edits.merge_segments(psg, mixed[0].panel, mixed[0].name, mixed[1].name)
    with pytest.raises(ValueError, match="inside"):
        edits.split_segment(psg, pname, segs[0].name, int(segs[0].vertices[0]))  # a corner is no split point


def test_two_unsewn_neighbours_merge_into_one(skirt, skirt_psg):
    psg = skirt_psg
    pname, a, b = next(
        (n, a, b)
        for n, bd in psg.panels.items()
        for a, b in zip(bd.segments, bd.segments[1:], strict=False)
        if a.partner is None and b.partner is None
    )
    merged = edits.merge_segments(psg, pname, a.name, b.name)
    assert len(merged.panels[pname].segments) == len(psg.panels[pname].segments) - 1
    one = merged.segment(pname, f"{a.name}+{b.name}")
    assert one.kind == ("straight" if a.kind == b.kind == "straight" else "curve")
    assert int(a.vertices[-1]) not in edits.corners(merged, pname)
    system = prepare(skirt, merged)
    assert _flips(system, run(system)) == [0] * len(system.panels)


def test_edits_replay_and_round_trip_as_json(skirt_psg):
    psg = skirt_psg
    pname, seg = next((n, s) for n, b in psg.panels.items() for s in b.segments if len(s.vertices) > 20)
    history = [
        {"op": "split", "panel": pname, "segment": seg.name, "vertex": int(seg.vertices[10])},
        {"op": "kind", "panel": pname, "segment": seg.name + ".1", "kind": "curve"},
        {"op": "merge", "panel": pname, "segments": ["no such", seg.name + ".2"]},  # does not apply
    ]
    history = edits.check_edits(json.loads(json.dumps(history)))
    out, notes = edits.apply_edits(psg, history)
    assert out.segment(pname, seg.name + ".1").kind == "curve"
    assert len(notes) == 1 and "skipped" in notes[0] and "no such" in notes[0]
    assert edits.apply_edits(psg, [])[0] is psg
    with pytest.raises(ValueError):
        edits.check_edits([{"op": "explode"}])
    pins = {(pname, 12): (1.5, -2.25), (pname, 3): (0.0, 4.0)}
    assert edits.pins_from_json(json.loads(json.dumps(edits.pins_to_json(pins)))) == pins
    with pytest.raises(ValueError):
        edits.pins_from_json([{"panel": pname, "vertex": 1, "uv": [float("nan"), 0]}])


def test_replaying_a_split_and_its_merge_gives_back_the_symmetry_pairs(skirt_psg):
    psg = skirt_psg
    pair = next(p for p in psg.symmetric_pairs if len(psg.segment(*p.a).vertices) > 4)
    panel, name = pair.a
    seg = psg.segment(panel, name)
    split = [{"op": "split", "panel": panel, "segment": name, "vertex": int(seg.vertices[len(seg.vertices) // 2])}]
    halves, _ = edits.apply_edits(psg, split)
    assert pair not in halves.symmetric_pairs
    merged, notes = edits.apply_edits(
        psg, [*split, {"op": "merge", "panel": panel, "segments": [f"{name}.1", f"{name}.2"]}]
    )
    assert not notes
    (back,) = [p for p in merged.symmetric_pairs if p.b == pair.b and p.inner == pair.inner]
    assert np.array_equal(merged.segment(*back.a).vertices, seg.vertices)

"""Symmetry pairs across 2D edits: a split drops the pairs of the split segment, a merge that restores it restores them."""

from __future__ import annotations

import numpy as np
import pytest

from garment_studio.app import core_bridge as core


def _sample_match(pattern: str):
    from garment_studio.resources import SAMPLES

    garment = core.load_garment(next(iter(sorted(SAMPLES.glob(pattern)))))
    psg, _ = core.pattern_graph(garment, core.file_segmentation(garment))
    assert psg.symmetric_pairs
    return psg


@pytest.fixture(scope="module")
def skirt_match():
    """The bundled skirt's template match from its file labels (inner symmetry on waistband and skirt panels)."""
    return _sample_match("skirt*/*_sim.obj")


@pytest.fixture(scope="module")
def shirt_match():
    """The bundled shirt's: left and right pieces mirror each other, open hems included."""
    return _sample_match("shirt*/*_sim.obj")


@pytest.fixture
def session(qapp):
    from garment_studio.app.session import Session

    s = Session()
    yield s
    s.undo_stack.blockSignals(True)  # the stack outlives the session's Python side while both are deleted


def _pair_naming(psg, panel: str, sewn: bool):
    for pair in psg.symmetric_pairs:
        seg = psg.segment(*pair.a)
        if pair.a[0] == panel and len(seg.vertices) >= 5 and (seg.partner is not None) == sewn:
            return pair, seg
    raise AssertionError(f"no symmetry pair on {panel} (sewn={sewn})")


@pytest.mark.parametrize(
    ("sample", "panel", "sewn"),
    [
        ("skirt_match", "waistband_back", True),
        ("skirt_match", "skirt_front", True),
        ("shirt_match", "torso_back_left", False),
    ],
)
def test_merge_restoring_a_split_segment_restores_its_symmetry_pairs(request, session, sample, panel, sewn):
    match = request.getfixturevalue(sample)
    session.set_psg(match)
    pair, seg = _pair_naming(match, panel, sewn)
    middle = int(seg.vertices[len(seg.vertices) // 2])
    session.edit("split", {"op": "split", "panel": panel, "segment": seg.name, "vertex": middle})
    assert not session.psg_notes
    assert pair not in session.psg.symmetric_pairs  # a half has no mirror image
    halves = [s.name for s in session.psg.panels[panel].segments if s.name.startswith(seg.name + ".")]
    assert halves == [f"{seg.name}.1", f"{seg.name}.2"]
    # A new edit, not an undo: the merge gives back the segment, and with it the pair.
    session.edit("merge", {"op": "merge", "panel": panel, "segments": halves})
    assert not session.psg_notes
    merged = session.psg.segment(panel, seg.name)
    assert np.array_equal(merged.vertices, seg.vertices)
    assert set(session.psg.symmetric_pairs) == set(match.symmetric_pairs)
    if sewn:
        assert merged.partner == seg.partner
    # Undo of the merge goes back to the split graph without the pair; undo again to the match itself.
    session.undo_stack.undo()
    assert pair not in session.psg.symmetric_pairs
    session.undo_stack.undo()
    assert session.psg is match


def test_merged_segment_under_another_name_gets_its_pairs_back(skirt_match):
    """Vertices decide, not names: the pair follows the restored segment whatever the merge called it."""
    import dataclasses

    from garment_studio.flatten.edits import merge_segments, restore_symmetry_pairs, split_segment

    pair, seg = _pair_naming(skirt_match, "waistband_back", True)
    panel = pair.a[0]
    split = split_segment(skirt_match, panel, seg.name, int(seg.vertices[len(seg.vertices) // 2]))
    renamed = dict(split.panels)
    renamed[panel] = dataclasses.replace(
        split.panels[panel],
        segments=tuple(
            dataclasses.replace(s, name={f"{seg.name}.1": "h1", f"{seg.name}.2": "h2"}.get(s.name, s.name))
            for s in split.panels[panel].segments
        ),
    )
    merged = merge_segments(dataclasses.replace(split, panels=renamed), panel, "h1", "h2")
    assert pair not in merged.symmetric_pairs
    restored = restore_symmetry_pairs(skirt_match, merged)
    (back,) = [p for p in restored.symmetric_pairs if p.b == pair.b and p.inner == pair.inner]
    assert back.a == (panel, "h1+h2")
    assert np.array_equal(restored.segment(*back.a).vertices, seg.vertices)
    # Nothing to restore: the graph itself comes back.
    assert restore_symmetry_pairs(skirt_match, split) is split


def test_edited_segments_names_splits_merges_and_kind_changes(skirt_match):
    from garment_studio.flatten.edits import set_segment_kind, split_segment

    # An open segment: splitting a sewn one splits its partner too.
    seg = next(s for s in skirt_match.panels["waistband_back"].segments if s.partner is None and len(s.vertices) >= 5)
    split = split_segment(skirt_match, "waistband_back", seg.name, int(seg.vertices[len(seg.vertices) // 2]))
    assert core.edited_segments(skirt_match, split) == {
        ("waistband_back", f"{seg.name}.1"),
        ("waistband_back", f"{seg.name}.2"),
    }
    other = next(s for s in skirt_match.panels["skirt_front"].segments)
    kind = "curve" if other.kind == "straight" else "straight"
    assert core.edited_segments(skirt_match, set_segment_kind(skirt_match, "skirt_front", other.name, kind)) == {
        ("skirt_front", other.name)
    }
    assert core.edited_segments(skirt_match, skirt_match) == set()

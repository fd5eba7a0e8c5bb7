"""The grain check against a true pattern: our warp (+v) against the truth's +y."""

from __future__ import annotations

import numpy as np
import pytest

from garment_studio.flatten import metrics


def _rotate(X, deg):
    th = np.radians(deg)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return X @ R.T


@pytest.mark.parametrize(
    ("deg", "mirror", "expected"), [(0, False, 0), (30, False, 30), (180, False, 0), (25, True, 25)]
)
def test_truth_deviation_reports_the_grain_angle(deg, mirror, expected):
    rng = np.random.default_rng(3)
    truth = rng.random((40, 2)) * [300.0, 800.0]
    ours = _rotate(truth * ([-1.0, 1.0] if mirror else 1.0), deg) + [40.0, -7.0]
    dev = metrics.truth_deviation(ours, truth)
    assert dev["rms_mm"] < 1e-9
    assert dev["grain_deg"] == pytest.approx(expected, abs=1e-6)


# ------------------------------------------------- grain from the template's segment directions
def _panel_with_template_directions(turn_deg, wrong=None):
    """The 40 x 60 cm flat panel (up axis +Y) whose segments carry template directions: the
    chords as they lie in 3D turned by ``turn_deg``, so the template's grain is ``turn_deg``
    away from the up axis.  ``wrong``: (segment index, extra degrees) for one bad direction."""
    import dataclasses

    from garment_studio.flatten.segments import segments_from_labels
    from garment_studio.mesh.procedural import flat_panel

    g = flat_panel()
    match = segments_from_labels(g)
    ((name, pb),) = match.panels.items()
    segs = []
    for i, s in enumerate(pb.segments):
        chord = (g.vertices[s.vertices[-1]] - g.vertices[s.vertices[0]])[:2]
        extra = wrong[1] if wrong is not None and wrong[0] == i else 0.0
        d = _rotate(chord[None] / np.linalg.norm(chord), turn_deg + extra)[0]
        segs.append(dataclasses.replace(s, direction=(float(d[0]), float(d[1]))))
    panels = {name: dataclasses.replace(pb, segments=tuple(segs))}
    return g, dataclasses.replace(match, panels=panels)


def _turn_from_3d_deg(g, system, step):
    """The rotation (degrees) from the panel's 3D XY layout to its flattened layout."""
    p = system.panels[0]
    xy = g.vertices_mm[p.vmap][:, :2]
    R, _t = metrics._kabsch(step.uv[p.offset : p.offset + p.n], xy, reflect=False)
    return float(np.degrees(np.arctan2(R[1, 0], R[0, 0])))


@pytest.mark.parametrize(("turn", "expected"), [(0.0, 0.0), (35.0, 35.0), (-60.0, -60.0), (150.0, -30.0)])
def test_pieces_turn_so_their_segments_point_the_templates_way(turn, expected):
    from garment_studio.flatten.solver import prepare, run

    g, match = _panel_with_template_directions(turn)
    system = prepare(g, match)
    step = run(system)
    # The template's grain line; of its two ways, the one nearer the garment's up axis
    # (150 degrees would put the piece upside down, so it comes out at -30).
    assert _turn_from_3d_deg(g, system, step) == pytest.approx(expected, abs=0.5)


def test_one_disagreeing_template_segment_does_not_turn_the_piece():
    from garment_studio.flatten.solver import prepare, run

    # The 40 cm bottom edge's template direction is 25 degrees off the other three's (a
    # template of another design, whose hem slants): the longer majority decides.
    g, match = _panel_with_template_directions(35.0, wrong=(0, 25.0))
    system = prepare(g, match)
    assert _turn_from_3d_deg(g, system, run(system)) == pytest.approx(35.0, abs=0.5)


def test_without_template_directions_the_warp_follows_the_up_axis():
    import dataclasses

    from garment_studio.flatten.solver import prepare, run

    g, match = _panel_with_template_directions(35.0)
    # Directions on less than half the outline (one 40 cm side of 200 cm): the up axis decides.
    ((name, pb),) = match.panels.items()
    segs = tuple(s if i == 0 else dataclasses.replace(s, direction=None) for i, s in enumerate(pb.segments))
    match = dataclasses.replace(match, panels={name: dataclasses.replace(pb, segments=segs)})
    system = prepare(g, match)
    assert _turn_from_3d_deg(g, system, run(system)) == pytest.approx(0.0, abs=0.5)


def test_a_centre_line_sets_the_grain_alone():
    import dataclasses

    from garment_studio.flatten.solver import prepare, run

    # The panel is a right bodice half whose left 60 cm side is its centre line (sewn to
    # the left half).  The template's other segments, another design's hem and sides,
    # point 20 degrees away from it: the centre line decides, as a pattern maker sets
    # the grain parallel to centre front.
    g, match = _panel_with_template_directions(35.0)
    ((name, pb),) = match.panels.items()
    lengths = [np.linalg.norm(np.diff(g.vertices[s.vertices], axis=0), axis=1).sum() for s in pb.segments]
    side = int(np.argmax(lengths))
    segs = []
    for i, s in enumerate(pb.segments):
        if i == side:
            s = dataclasses.replace(s, partner=("torso_front_left", "e0"))
        else:
            d = _rotate(np.array([s.direction]), 20.0)[0]
            s = dataclasses.replace(s, direction=(float(d[0]), float(d[1])))
        segs.append(s)
    panel = dataclasses.replace(pb, segments=tuple(segs))
    match = dataclasses.replace(match, panels={"torso_front_right": panel})
    system = prepare(g, match)
    assert _turn_from_3d_deg(g, system, run(system)) == pytest.approx(35.0, abs=0.5)

    def turn(**change):
        alt = list(segs)
        alt[side] = dataclasses.replace(segs[side], **change)
        panels = {"torso_front_right": dataclasses.replace(pb, segments=tuple(alt))}
        system = prepare(g, dataclasses.replace(match, panels=panels))
        return _turn_from_3d_deg(g, system, run(system))

    # Not sewn to its mirror image, or a curve (a trouser piece's crotch), the side is one
    # vote among the others.
    assert turn(partner=("sleeve_right_front", "e0")) == pytest.approx(55.0, abs=0.5)
    assert turn(kind="curve", n_control=4) == pytest.approx(55.0, abs=0.5)


def test_a_short_centre_line_is_one_vote_among_the_others(monkeypatch):
    import dataclasses

    from garment_studio.flatten import solver

    # The centre line is 30 % of the outline: under CENTRE_LINE_SHARE (a V neck's short
    # centre front) the other segments outvote it.
    monkeypatch.setattr(solver, "CENTRE_LINE_SHARE", 0.35)
    g, match = _panel_with_template_directions(35.0)
    ((_, pb),) = match.panels.items()
    lengths = [np.linalg.norm(np.diff(g.vertices[s.vertices], axis=0), axis=1).sum() for s in pb.segments]
    side = int(np.argmax(lengths))
    segs = [
        dataclasses.replace(s, partner=("torso_front_left", "e0"))
        if i == side
        else dataclasses.replace(s, direction=tuple(float(v) for v in _rotate(np.array([s.direction]), 20.0)[0]))
        for i, s in enumerate(pb.segments)
    ]
    panels = {"torso_front_right": dataclasses.replace(pb, segments=tuple(segs))}
    system = solver.prepare(g, dataclasses.replace(match, panels=panels))
    assert _turn_from_3d_deg(g, system, solver.run(system)) == pytest.approx(55.0, abs=0.5)


@pytest.mark.parametrize(
    ("name", "turn", "expected"),
    [
        ("skirt_front", 30.0, 0.0),
        ("skirt_back", 12.0, 0.0),
        ("skirt_panel_3", -30.0, 0.0),
        ("skirt_front", 8.0, 8.0),
        ("torso_front_right", 30.0, 30.0),
    ],
)
def test_a_skirt_piece_hangs_plumb_unless_the_template_nearly_agrees(name, turn, expected):
    import dataclasses

    from garment_studio.flatten.solver import prepare, run

    # A skirt hangs from the waist: a template turning it 30 degrees off the up axis is
    # another design's outline matched badly; 8 degrees is the template's finer grain.
    g, match = _panel_with_template_directions(turn)
    ((_, pb),) = match.panels.items()
    system = prepare(g, dataclasses.replace(match, panels={name: pb}))
    assert _turn_from_3d_deg(g, system, run(system)) == pytest.approx(expected, abs=0.5)

"""Edits a pattern maker makes in 2D, as pure functions (no Qt).

Segment edits work on the pattern graph (:class:`~garment_studio.pattern.model.PSGMatch`)
and return a new one, which :func:`garment_studio.flatten.solver.prepare` then
flattens with the edited segments:

- :func:`set_segment_kind`: a segment becomes straight or curved;
- :func:`split_segment`: a segment becomes two at one of its boundary vertices
  (which becomes a corner); a sewn segment's other side is split at the same
  vertex, so the seam becomes two seams;
- :func:`merge_segments`: two segments of one panel that share a corner become
  one (their partners too, when both are sewn to one other panel).

Every edit is also a JSON-able dict (``{"op": "split", "panel": ..., ...}``) so a
session can replay its edits on a freshly matched graph (:func:`apply_edits`) and
a project file can store them.

Dragged corners are *pins*: ``{(panel, garment vertex): (u, v) mm}``.
:func:`pins_after_drag` holds the dragged panel's other corners where they are
(one pin alone would only slide the piece: the flattening energy does not care
where a piece lies), and :func:`pin_unknowns` turns pins into the solver's
``{unknown: (u, v)}``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

KINDS = ("straight", "curve")


def _segments(psg, panel: str) -> list:
    if panel not in psg.panels:
        raise KeyError(f"the pattern has no panel {panel!r}")
    return list(psg.panels[panel].segments)


def _index(segments: list, name: str, panel: str) -> int:
    for i, s in enumerate(segments):
        if s.name == name:
            return i
    raise KeyError(f"panel {panel!r} has no segment {name!r}")


def _with_panels(psg, changed: dict, drop_pairs: set | None = None):
    """``psg`` with the panels in ``changed`` (name -> segment list) replaced, and pairs naming dropped segments left out."""
    panels = dict(psg.panels)
    for name, segments in changed.items():
        panels[name] = dataclasses.replace(panels[name], segments=tuple(segments))
    pairs = psg.symmetric_pairs
    if drop_pairs:
        pairs = tuple(p for p in pairs if tuple(p.a) not in drop_pairs and tuple(p.b) not in drop_pairs)
    return dataclasses.replace(psg, panels=panels, symmetric_pairs=pairs)


def _check_not_dart(psg, panel: str, names) -> None:
    for dart in psg.darts:
        if dart.panel == panel and set(dart.edges) & set(names):
            raise ValueError(f"{panel} / {', '.join(names)}: a dart edge cannot be split or merged")


def _unique(name: str, taken: set) -> str:
    out, k = name, 2
    while out in taken:
        out, k = f"{name}~{k}", k + 1
    return out


def corners(psg, panel: str) -> list[int]:
    """Garment vertex ids of a panel's corners (segment ends), in loop order."""
    out: list[int] = []
    for s in _segments(psg, panel):
        for v in (int(s.vertices[0]), int(s.vertices[-1])):
            if v not in out:
                out.append(v)
    return out


# ------------------------------------------------------------------ kinds
def set_segment_kind(psg, panel: str, segment: str, kind: str):
    """A copy of ``psg`` where ``panel`` / ``segment`` is ``kind`` ("straight" or "curve")."""
    if kind not in KINDS:
        raise ValueError(f"The parameter `kind` must be 'straight' or 'curve', got {kind!r}")
    segments = _segments(psg, panel)
    i = _index(segments, segment, panel)
    # A cubic B-spline needs at least 4 control points; keep the template's count when it had one.
    n_control = max(segments[i].n_control, 4) if kind == "curve" else 0
    segments[i] = dataclasses.replace(segments[i], kind=kind, n_control=n_control)
    return _with_panels(psg, {panel: segments})


# ------------------------------------------------------------------ split
def _half_controls(seg) -> int:
    # Half the curve, about half its interior knots.
    return 0 if seg.kind != "curve" else 4 + int(np.ceil(max(seg.n_control - 4, 0) / 2))


def _split_one(segments: list, i: int, vertex: int, taken: set) -> None:
    """Replace ``segments[i]`` by its two halves at garment vertex ``vertex`` (at ``i`` and ``i + 1``)."""
    seg = segments[i]
    where = np.flatnonzero(np.asarray(seg.vertices) == vertex)
    inner = [int(k) for k in where if 0 < k < len(seg.vertices) - 1]
    if not inner:
        raise ValueError(f"{seg.panel} / {seg.name}: vertex {vertex} is not inside the segment")
    k = inner[0]
    names = (_unique(f"{seg.name}.1", taken), _unique(f"{seg.name}.2", taken | {f"{seg.name}.1"}))
    halves = [
        dataclasses.replace(
            seg,
            name=name,
            vertices=np.array(part, dtype=np.int64),
            n_control=_half_controls(seg),
            partner=None,
            # A straight half runs the template's way; a curve's half has another chord.
            direction=seg.direction if seg.kind == "straight" else None,
        )
        for name, part in zip(names, (seg.vertices[: k + 1], seg.vertices[k:]), strict=True)
    ]
    segments[i : i + 1] = halves


def split_segment(psg, panel: str, segment: str, vertex: int):
    """Split ``panel`` / ``segment`` at garment vertex ``vertex`` (inside it) into ``<name>.1`` and ``<name>.2``.

    A sewn segment's partner is split at the same vertex and the halves are sewn
    half to half; a partner that does not run through the vertex is an error
    (the seam could not be divided consistently).  Symmetry pairs naming the
    segment are dropped (a half has no mirror image in the template).
    """
    vertex = int(vertex)
    _check_not_dart(psg, panel, [segment])
    segments = _segments(psg, panel)
    i = _index(segments, segment, panel)
    seg = segments[i]
    if vertex not in [int(v) for v in seg.vertices[1:-1]]:
        raise ValueError(f"{panel} / {segment}: vertex {vertex} is not inside the segment")
    changed = {}
    j = None
    if seg.partner is not None:
        qname, tname = seg.partner
        if qname == panel:
            raise ValueError(f"{panel} / {segment}: it is sewn to its own panel; split is not supported there")
        _check_not_dart(psg, qname, [tname])
        other = _segments(psg, qname)
        j = _index(other, tname, qname)
        if vertex not in [int(v) for v in other[j].vertices[1:-1]]:
            raise ValueError(
                f"{panel} / {segment}: its seam partner {qname} / {tname} does not run through vertex {vertex}, "
                "so the seam cannot be split there"
            )
        _split_one(other, j, vertex, {s.name for s in other})
        changed[qname] = other
    _split_one(segments, i, vertex, {s.name for s in segments})
    changed[panel] = segments
    if j is not None:
        # Pair the halves that share an edge (they share every vertex of the seam).
        for k in (i, i + 1):
            for m in (j, j + 1):
                h, t = segments[k], other[m]
                if len(np.intersect1d(h.vertices, t.vertices)) >= 2:
                    segments[k] = dataclasses.replace(h, partner=(qname, t.name))
                    other[m] = dataclasses.replace(t, partner=(panel, h.name))
    drop = {(panel, segment)} | ({tuple(seg.partner)} if seg.partner else set())
    return _with_panels(psg, changed, drop)


# ------------------------------------------------------------------ merge
def _merged_name(a: str, b: str, taken: set) -> str:
    """``x`` again for the halves ``x.1`` + ``x.2`` of a split (when free), else ``a+b``."""
    if a.endswith(".1") and b.endswith(".2") and a[:-2] == b[:-2] and a[:-2] not in taken:
        return a[:-2]
    return _unique(f"{a}+{b}", taken)


def _ordered_pair(segments: list, a: str, b: str, panel: str) -> tuple[int, int]:
    """Indices (first, second) of the two segments in loop order: first ends where second starts."""
    i, j = _index(segments, a, panel), _index(segments, b, panel)
    if i == j:
        raise ValueError(f"{panel} / {a}: a segment cannot be merged with itself")
    if len(segments) < 3:
        raise ValueError(f"{panel}: a panel needs at least two segments; it has {len(segments)}")
    si, sj = segments[i], segments[j]
    if int(si.vertices[-1]) == int(sj.vertices[0]):
        return i, j
    if int(sj.vertices[-1]) == int(si.vertices[0]):
        return j, i
    raise ValueError(f"{panel} / {a} and {b} do not share a corner; only neighbouring segments merge")


def _merge_one(segments: list, first: int, second: int, taken: set) -> int:
    """Replace the two segments by one (kept at the first's place in the loop); its index."""
    s, t = segments[first], segments[second]
    both_straight = s.kind == t.kind == "straight"
    n_of = lambda g: max(g.n_control, 4)  # noqa: E731 - a straight run counts as a minimal curve
    merged = dataclasses.replace(
        s,
        name=_merged_name(s.name, t.name, taken - {s.name, t.name}),
        kind="straight" if both_straight else "curve",
        vertices=np.concatenate([np.asarray(s.vertices), np.asarray(t.vertices)[1:]]).astype(np.int64),
        n_control=0 if both_straight else max(4, n_of(s) + n_of(t) - 4),
        open_edge=bool(s.open_edge and t.open_edge),
        partner=None,
        direction=None,  # the template has no chord for the two together
        ease=float(
            (s.ease * (len(s.vertices) - 1) + t.ease * (len(t.vertices) - 1)) / (len(s.vertices) + len(t.vertices) - 2)
        ),
    )
    segments[first] = merged
    del segments[second]
    return first - (second < first)


def merge_segments(psg, panel: str, a: str, b: str):
    """Merge two segments of ``panel`` that share a corner into one.

    Straight + straight stays straight; anything with a curve becomes a curve.
    Both unsewn: the result is unsewn.  Both sewn to neighbouring segments of
    one other panel: those merge too and stay sewn to it.  Any other mix (one
    sewn, one not; partners on two panels) is an error in words, as the merged
    segment could not be sewn consistently.  Symmetry pairs naming either are dropped.
    """
    _check_not_dart(psg, panel, [a, b])
    segments = _segments(psg, panel)
    first, second = _ordered_pair(segments, a, b, panel)
    s, t = segments[first], segments[second]
    changed = {}
    drop = {(panel, a), (panel, b)}
    m = None
    if (s.partner is None) != (t.partner is None):
        sewn, free = (s, t) if s.partner is not None else (t, s)
        raise ValueError(f"{panel} / {sewn.name} is sewn and {free.name} is not; they cannot become one segment")
    if s.partner is not None:
        (qa, ta), (qb, tb) = s.partner, t.partner
        if qa != qb or qa == panel:
            raise ValueError(
                f"{panel} / {s.name} and {t.name} are sewn to different panels ({qa}, {qb}); "
                "they cannot become one segment"
            )
        _check_not_dart(psg, qa, [ta, tb])
        other = _segments(psg, qa)
        p_first, p_second = _ordered_pair(other, ta, tb, qa)
        m = _merge_one(other, p_first, p_second, {g.name for g in other})
        changed[qa] = other
        drop |= {(qa, ta), (qa, tb)}
    k = _merge_one(segments, first, second, {g.name for g in segments})
    changed[panel] = segments
    if m is not None:
        segments[k] = dataclasses.replace(segments[k], partner=(qa, other[m].name))
        other[m] = dataclasses.replace(other[m], partner=(panel, segments[k].name))
    return _with_panels(psg, changed, drop)


def neighbour(psg, panel: str, segment: str, step: int = 1) -> str:
    """The segment after (``step=1``) or before (``-1``) ``segment`` in the panel's loop."""
    segments = _segments(psg, panel)
    return segments[(_index(segments, segment, panel) + step) % len(segments)].name


# ------------------------------------------------------------------ replay
def apply_edit(psg, edit: dict):
    """One edit dict: ``{"op": "kind", "panel", "segment", "kind"}``, ``{"op": "split", "panel",
    "segment", "vertex"}`` or ``{"op": "merge", "panel", "segments": [a, b]}``."""
    op = edit.get("op")
    if op == "kind":
        return set_segment_kind(psg, edit["panel"], edit["segment"], edit["kind"])
    if op == "split":
        return split_segment(psg, edit["panel"], edit["segment"], int(edit["vertex"]))
    if op == "merge":
        a, b = edit["segments"]
        return merge_segments(psg, edit["panel"], a, b)
    raise ValueError(f"unknown pattern edit {op!r}")


def describe(edit: dict) -> str:
    """A pattern maker's words for an edit (undo menu, notes)."""
    op = edit.get("op")
    if op == "kind":
        return f"Make {edit['panel']} / {edit['segment']} a {edit['kind']}"
    if op == "split":
        return f"Split {edit['panel']} / {edit['segment']}"
    if op == "merge":
        return f"Merge {edit['panel']} / {' + '.join(edit['segments'])}"
    return str(op)


def apply_edits(psg, edits):
    """Replay ``edits`` in order on ``psg``: (edited graph, notes on edits that no longer apply).

    An edit that does not apply (the labels changed, so the segment it names
    is gone) is skipped with a note; the rest still apply.  No edits: ``psg``
    itself.
    """
    base, notes = psg, []
    for edit in edits or ():
        try:
            psg = apply_edit(psg, edit)
        except (KeyError, ValueError, TypeError) as exc:
            notes.append(f"{describe(edit)}: skipped ({str(exc).strip(chr(34) + chr(39))})")
    # A merge that gives back a split segment gives back its symmetry pairs too.
    return restore_symmetry_pairs(base, psg), notes


def _same_segment(base, edited, ref) -> str | None:
    """The name in ``edited`` of the segment with the vertices ``ref`` (panel, segment) has in ``base``, or None."""
    panel, name = ref
    try:
        vertices = np.asarray(base.segment(panel, name).vertices)
    except KeyError:
        return None
    if panel not in edited.panels:
        return None
    for seg in edited.panels[panel].segments:
        if np.array_equal(np.asarray(seg.vertices), vertices):
            return seg.name
    return None


def restore_symmetry_pairs(base, edited):
    """``edited`` with the symmetry pairs of ``base`` whose two segments it has again.

    A split drops the symmetry pairs naming the split segment (a half has no
    mirror image in the template).  A later merge that gives back the
    original segment (same vertices, whatever its name) should give back its
    pairs too; a single edit cannot know that, the replay of the whole
    history against the template match (:func:`apply_edits`) can.
    """
    if base is None or edited is None or edited is base:
        return edited
    have = set(edited.symmetric_pairs)
    pairs = []
    for pair in base.symmetric_pairs:
        if pair in have:
            pairs.append(pair)
            continue
        a, b = _same_segment(base, edited, pair.a), _same_segment(base, edited, pair.b)
        if a is not None and b is not None:
            pairs.append(dataclasses.replace(pair, a=(pair.a[0], a), b=(pair.b[0], b)))
    pairs += [p for p in edited.symmetric_pairs if p not in set(pairs)]
    if tuple(pairs) == tuple(edited.symmetric_pairs):
        return edited
    return dataclasses.replace(edited, symmetric_pairs=tuple(pairs))


# ------------------------------------------------------------------ pins
def pins_after_drag(pins: dict, corner_uv: dict, panel: str, vertex: int, target) -> dict:
    """The pins once ``panel``'s corner ``vertex`` is dragged to ``target`` (u, v) mm.

    ``corner_uv`` maps each of the panel's corners (garment vertex) to where it
    is drawn now; corners of the panel without a pin are pinned there, so the
    drag moves one corner against the rest of the piece.
    """
    out = dict(pins)
    for v, uv in corner_uv.items():
        out.setdefault((panel, int(v)), (float(uv[0]), float(uv[1])))
    out[(panel, int(vertex))] = (float(target[0]), float(target[1]))
    return out


def pin_unknowns(system, pins: dict, layout: np.ndarray | None = None) -> tuple[dict, list[str]]:
    """``{(panel, garment vertex): (u, v)}`` as the solver's ``{unknown: (u, v)}``, and notes on pins that do not apply.

    A vertex on an opened dart's line has a copy on either side (flatten.darts): the
    pin holds the copy that lies nearest its target in ``layout`` (the last solve's
    (n_vertices, 2) UVs; without one, the first copy), so a dragged dart mouth moves
    the corner the user took hold of.
    """
    out, notes = {}, []
    panels = {p.name: p for p in system.panels}
    copies: dict[str, dict] = {}
    for (panel, vertex), uv in pins.items():
        p = panels.get(panel)
        if p is None:
            notes.append(f"pin on panel {panel!r}: the panel is not flattened; ignored")
            continue
        if panel not in copies:
            copies[panel] = {}
            for i, g in enumerate(p.vmap):
                copies[panel].setdefault(int(g), []).append(i)
        ids = copies[panel].get(int(vertex))
        if ids is None:
            notes.append(f"pin on panel {panel!r}: vertex {vertex} is not in the panel; ignored")
            continue
        i = ids[0]
        if len(ids) > 1 and layout is not None and len(layout) >= p.offset + p.n:
            here = np.asarray(layout[p.offset + np.asarray(ids)], dtype=np.float64)
            i = ids[int(np.argmin(np.linalg.norm(here - np.asarray(uv, dtype=np.float64), axis=1)))]
        out[p.offset + i] = (float(uv[0]), float(uv[1]))
    return out, notes


def pins_to_json(pins: dict) -> list[dict]:
    return [{"panel": p, "vertex": int(v), "uv": [float(uv[0]), float(uv[1])]} for (p, v), uv in sorted(pins.items())]


def pins_from_json(data) -> dict:
    out = {}
    for item in data or ():
        uv = [float(x) for x in item["uv"]]
        if len(uv) != 2 or not all(np.isfinite(uv)):
            raise ValueError(f"a pin must hold two finite numbers, got {item['uv']!r}")
        out[(str(item["panel"]), int(item["vertex"]))] = (uv[0], uv[1])
    return out


def check_edits(data) -> list[dict]:
    """Edits read from a file: a list of dicts with a known ``op`` (raises ValueError otherwise)."""
    if data is None:
        return []
    if not isinstance(data, list) or not all(isinstance(e, dict) for e in data):
        raise ValueError("the pattern edits must be a list of objects")
    for e in data:
        if e.get("op") not in ("kind", "split", "merge"):
            raise ValueError(f"unknown pattern edit {e.get('op')!r}")
    return [dict(e) for e in data]

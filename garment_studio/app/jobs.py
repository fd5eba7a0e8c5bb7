"""Long jobs as they run inside the worker process (no Qt here).

Each job is ``fn(state, *args)``: a generator over the core's progress that
returns its result.  ``state`` is the worker process's memory between jobs:
the garment last sent, and the prepared flattening of the current labels, so
a weight change re-solves without preparing again and without resending the
mesh.
"""

from __future__ import annotations

import dataclasses

from garment_studio.app import core_bridge as core


def segment_job(state: dict, garment_type: str):
    return (yield from core.segment(state["garment"], garment_type))


def flatten_job(state: dict, key, seg, psg, settings, warm: bool, pins=None):
    """Flatten; frames carry the panel outlines only when they change (they are large and constant)."""
    if state.get("flatten_key") != key or "flatten_ctx" not in state:
        # New labels or template match: keep the first copies so the context recognises them.
        state["flatten_key"], state["flatten_seg"], state["flatten_psg"] = key, seg, psg
        state["flatten_ctx"] = core.FlattenContext()
        state["outlines_sent"] = None
    ctx = state["flatten_ctx"]
    gen = core.flatten(ctx, state["garment"], state["flatten_seg"], state["flatten_psg"], settings, warm, pins)
    while True:
        try:
            item = next(gen)
        except StopIteration as stop:
            return _lean(state, stop.value)
        yield _lean(state, item) if isinstance(item, core.FlattenFrame) else item


def _lean(state: dict, frame):
    if frame is None or frame.outlines is None:
        return frame
    if state.get("outlines_sent") is frame.outlines:
        return dataclasses.replace(frame, outlines=None)
    state["outlines_sent"] = frame.outlines
    return frame

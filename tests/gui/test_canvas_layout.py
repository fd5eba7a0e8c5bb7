"""The pattern canvas lays pieces out apart, small pieces (cuff slivers) and their name labels included."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6 import QtCore

from garment_studio.app import core_bridge as core


def _square_outline(name: str, label: int, first_vertex: int) -> core.PanelOutline:
    vmap = np.arange(first_vertex, first_vertex + 4, dtype=np.int64)
    faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    return core.PanelOutline(name, label, vmap, faces, np.array([2 * label, 2 * label + 1]), (np.arange(4),))


def _square(width: float, height: float, at=(0.0, 0.0)) -> np.ndarray:
    x, y = at
    return np.array([[x, y], [x + width, y], [x + width, y + height], [x, y + height]], dtype=np.float64)


# Four body pieces (about 500 mm) and three slivers of a few mm, as a wrong segmentation leaves at the sleeve ends.
PIECES = {
    "torso_front": (520.0, 700.0),
    "torso_back": (520.0, 720.0),
    "sleeve_left": (330.0, 260.0),
    "sleeve_right": (330.0, 260.0),
    "sleeve_cuff_left_back": (9.0, 4.0),
    "sleeve_cuff_right_back": (12.0, 3.0),
    "sleeve_cuff_right_front": (6.0, 5.0),
}


def _canvas_with_pieces(qtbot, suspect=()):
    """A shown canvas holding PIECES' outlines (``suspect``: pieces the segmentation notes flag)."""
    from garment_studio.app.canvas import PatternCanvas

    view = PatternCanvas()
    qtbot.addWidget(view)
    view.resize(520, 560)
    view.show()
    qtbot.waitExposed(view)
    names = tuple(PIECES)
    outlines = {n: _square_outline(n, i, 4 * i) for i, n in enumerate(names)}
    view.suspect = set(suspect)
    view.set_geometry(None, outlines, None, names)
    return view


@pytest.fixture
def canvas(qtbot):
    view = _canvas_with_pieces(qtbot)
    # Every piece in the solver's frame around the origin: the layout alone must keep them apart.
    uvs = {n: _square(w, h, at=(-w / 2, -h / 2)) for n, (w, h) in PIECES.items()}
    view.set_frame(core.FlattenFrame(0, uvs, final=True))
    return view


def _view_rect(view, item) -> QtCore.QRectF:
    """Where an item is drawn, in view pixels (labels ignore the zoom, so map through the device transform)."""
    return item.deviceTransform(view.viewportTransform()).mapRect(item.boundingRect())


def _overlaps(rects: dict) -> list[tuple[str, str]]:
    names = sorted(rects)
    return [(a, b) for i, a in enumerate(names) for b in names[i + 1 :] if rects[a].intersects(rects[b])]


def test_pieces_and_labels_do_not_overlap(canvas, screenshots):
    labels = {n: _view_rect(canvas, items["label"]) for n, items in canvas._items.items()}
    pieces = {n: _view_rect(canvas, items["fill"]) for n, items in canvas._items.items()}
    canvas.grab().save(str(screenshots / "canvas_small_pieces_layout.png"))
    assert set(labels) == set(PIECES)
    assert _overlaps(pieces) == []
    assert _overlaps(labels) == []
    # A label does not lie on another piece either.
    on_other = [(a, b) for a, r in labels.items() for b, q in pieces.items() if a != b and r.intersects(q)]
    assert on_other == []
    # Everything is in view after the fit.
    viewport = QtCore.QRectF(canvas.viewport().rect())
    assert all(viewport.contains(r) for r in (*labels.values(), *pieces.values()))


def test_small_pieces_come_last_with_their_label_under_them(canvas):
    small = {n for n, (w, h) in PIECES.items() if w < 20}
    tops = {n: _view_rect(canvas, items["fill"]).top() for n, items in canvas._items.items()}
    assert min(tops[n] for n in small) > max(tops[n] for n in PIECES if n not in small)
    for n in small:
        label, piece = _view_rect(canvas, canvas._items[n]["label"]), _view_rect(canvas, canvas._items[n]["fill"])
        assert label.top() >= piece.bottom(), n
    big = _view_rect(canvas, canvas._items["torso_front"]["label"])
    assert _view_rect(canvas, canvas._items["torso_front"]["fill"]).contains(big)


def test_fitted_pattern_keeps_its_view_size(canvas, qtbot):
    """Scroll bars that came after the fit took their width off the view and cut the pieces at its edge."""
    size = canvas.viewport().size()
    canvas.fit()
    qtbot.wait(10)
    assert canvas.viewport().size() == size
    viewport = QtCore.QRectF(canvas.viewport().rect())
    assert all(viewport.contains(_view_rect(canvas, items["fill"])) for items in canvas._items.values())
    assert all(viewport.contains(_view_rect(canvas, items["label"])) for items in canvas._items.values())
    canvas.scale(3, 3)  # zoomed in: the view keeps its size too
    qtbot.wait(10)
    assert canvas.viewport().size() == size


def test_pieces_the_notes_call_stray_are_marked_and_laid_out_last(qtbot):
    view = _canvas_with_pieces(qtbot, suspect={"sleeve_left"})  # a piece of ordinary size the notes flag
    view.set_frame(core.FlattenFrame(0, {n: _square(w, h) for n, (w, h) in PIECES.items()}, final=True))
    assert view._items["sleeve_left"]["label"].text() == "⚠ sleeve_left"
    assert view._items["sleeve_right"]["label"].text() == "sleeve_right"
    tops = {n: _view_rect(view, items["fill"]).top() for n, items in view._items.items()}
    assert tops["sleeve_left"] > max(tops[n] for n in ("torso_front", "torso_back", "sleeve_right"))

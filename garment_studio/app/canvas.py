"""The 2D pattern canvas: every flattened panel with its segments, seams, axes, grain and notches."""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from garment_studio.app.palette import CURVE_RGB, OPEN_RGB, STRAIGHT_RGB, panel_rgb

_SEAM_COLORS = [QtGui.QColor.fromHsv(int(h), 200, 170) for h in np.linspace(0, 330, 12)]
# Layout: a piece whose slot covers less than this share of the largest one's is "small" and goes last.
SMALL_PIECE_SHARE = 0.05
LAYOUT_ROUNDS = 8  # at most this many rounds of layout and fit to find the zoom that sizes the labels
LABEL_PAD_PX = 10.0  # room around a name label, in view pixels
DOT_PX = 8.0  # a corner dot's diameter, in view pixels
FIT_MARGIN_MM = 25.0  # room around the pattern when it is fitted in the view
SCENE_MARGIN_MM = 50.0  # the scene rect around the pieces (room to pan past the fitted view)


class _DartLeg:
    """A dart's leg on a flattened piece: drawn like a straight seam, not in the pattern graph."""

    kind = "straight"
    open_edge = False
    partner = None

    def __init__(self, name: str):
        self.name = name


def _label_font() -> QtGui.QFont:
    font = QtGui.QFont()
    font.setPointSize(8)
    return font


def _path(points: np.ndarray, closed: bool, max_points: int | None = None) -> QtGui.QPainterPath:
    """A polyline path (y flipped: the pattern's v axis points up); ``max_points`` thins it for animation frames."""
    path = QtGui.QPainterPath()
    # Non-finite points (a failed panel) would hang Qt's rasteriser: leave them out.
    points = points[np.isfinite(points).all(axis=1)] if len(points) else points
    if len(points) == 0:
        return path
    if max_points is not None and len(points) > max_points:
        keep = np.unique(np.linspace(0, len(points) - 1, max_points).round().astype(np.int64))
        points = points[keep]
    poly = QtGui.QPolygonF([QtCore.QPointF(x, -y) for x, y in points.tolist()])
    path.addPolygon(poly)
    if closed:
        path.closeSubpath()
    return path


def _pack(names, slots: dict, gap: float, row_width: float, first_small=None):
    """Shelf packing of the slots in rows no wider than ``row_width``: (slot corners, width, height).

    ``slot corners`` maps each panel to the (x, y) of its slot's top-left
    corner (scene y down).  The small pieces, from ``first_small`` on, start
    a row of their own.  Plain floats: it runs for every candidate row width
    on every animation frame.
    """
    corners, x, y, row_h, width = {}, 0.0, 0.0, 0.0, 0.0
    for name in names:
        w, h = slots[name]
        if x > 0 and (x + w > row_width + 1e-9 or name == first_small):
            x, y, row_h = 0.0, y + row_h + gap, 0.0
        corners[name] = (x, y)
        x += w + gap
        width = max(width, x - gap)
        row_h = max(row_h, h)
    return corners, width, y + row_h


class PatternCanvas(QtWidgets.QGraphicsView):
    """QGraphicsView of the pattern; wheel zooms, drag pans, ``fit()`` frames all panels.

    ``panel_clicked(name)`` when a panel is clicked (None on empty space).
    Editing: drag a corner (the dots) to move it; right-click a segment for its
    kind, split and merge (S and M do the same for the segment under the mouse).
    """

    panel_clicked = QtCore.Signal(object)
    measured = QtCore.Signal(float)  # millimetres, from the measuring tool (Shift + drag)
    segment_kind_requested = QtCore.Signal(str, str, str)  # PSG panel, segment, new kind
    # Outline (label) name, garment vertex, target (u, v) mm in the solver's frame of that panel.
    corner_dragged = QtCore.Signal(str, int, float, float)
    split_requested = QtCore.Signal(str, str, int)  # PSG panel, segment, garment vertex
    merge_requested = QtCore.Signal(str, str, str)  # PSG panel, segment, its neighbour
    release_pins_requested = QtCore.Signal(str)  # PSG panel

    def _segment_hit(self, pos: QtCore.QPoint):
        """(outline name, PSG panel, segment, local vertex ids) of the outline segment under view pixel ``pos``."""
        for item in self.items(QtCore.QRect(pos.x() - 4, pos.y() - 4, 9, 9)):
            name, seg_name, pname = item.data(0), item.data(1), item.data(2)
            if isinstance(pname, str) and isinstance(seg_name, str) and name in self._items:
                for seg_item, ids, seg in self._items[name]["segments"]:
                    if seg_item is item:
                        return name, pname, seg, ids
        return None

    def segment_at(self, pos: QtCore.QPoint):
        """(PSG panel, segment name, kind) of the outline segment under view pixel ``pos``, or None."""
        hit = self._segment_hit(pos)
        if hit is None or self.psg is None:
            return None
        _, pname, seg, _ = hit
        try:
            return pname, seg.name, self.psg.segment(pname, seg.name).kind
        except KeyError:
            return None

    def split_vertex_at(self, pos: QtCore.QPoint):
        """(PSG panel, segment, garment vertex): the inner boundary vertex of the segment under ``pos`` nearest to it."""
        hit = self._segment_hit(pos)
        if hit is None:
            return None
        name, pname, seg, ids = hit
        if len(ids) < 3 or name not in self.placed:
            return None
        p = self.mapToScene(pos)
        inner = np.asarray(ids[1:-1])
        k = int(np.argmin(np.linalg.norm(self.placed[name][inner] - [p.x(), -p.y()], axis=1)))
        return pname, seg.name, int(self.outlines[name].vertex_map[inner[k]])

    def segment_actions(self, pos: QtCore.QPoint) -> list[tuple[str, object]]:
        """The edits offered for the segment under view pixel ``pos``: (text, callable) pairs."""
        from garment_studio.flatten.edits import neighbour

        hit = self.segment_at(pos)
        if hit is None:
            return []
        pname, seg_name, kind = hit
        other = "curve" if kind == "straight" else "straight"
        actions = [
            (f"Make {pname} / {seg_name} a {other}", lambda: self.segment_kind_requested.emit(pname, seg_name, other))
        ]
        split = self.split_vertex_at(pos)
        if split is not None:
            actions.append((f"Split {pname} / {seg_name} here (S)", lambda: self.split_requested.emit(*split)))
        for step, label in ((1, "next"), (-1, "previous")):
            nb = neighbour(self.psg, pname, seg_name, step)
            if nb != seg_name:
                actions.append(
                    (
                        f"Merge {pname} / {seg_name} with the {label} segment {nb}" + (" (M)" if step == 1 else ""),
                        lambda nb=nb: self.merge_requested.emit(pname, seg_name, nb),
                    )
                )
        if any(p == pname for p, _ in self.pins):
            actions.append((f"Release the pinned corners of {pname}", lambda: self.release_pins_requested.emit(pname)))
        return actions

    def contextMenuEvent(self, event):  # noqa: N802
        actions = self.segment_actions(event.pos())
        if not actions:
            return
        menu = QtWidgets.QMenu(self)
        for text, fn in actions:
            menu.addAction(text).triggered.connect(fn)
        menu.exec(event.globalPos())

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setScene(QtWidgets.QGraphicsScene(self))
        self.setRenderHint(QtGui.QPainter.Antialiasing)
        self.setDragMode(QtWidgets.QGraphicsView.ScrollHandDrag)
        self.setTransformationAnchor(QtWidgets.QGraphicsView.AnchorUnderMouse)
        self.setBackgroundBrush(QtGui.QColor(250, 250, 248))
        self.setMinimumWidth(300)
        # Scroll bars always shown: bars that came and went with the scene rect changed the view's
        # size after a fit (cutting pieces at its edge) and moved the pattern under the mouse.
        self.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOn)
        self.setVerticalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOn)
        self.show_seams = True
        self.show_axes = True
        self.show_grain = True
        self.show_notches = True
        self._items: dict[str, dict] = {}
        self._slots: dict[str, tuple[float, float]] = {}  # panel -> (slot width, slot height), never shrinks
        self._label_below: dict[str, bool] = {}  # panel -> its name label is drawn under it (a small piece)
        self._layout_rect: QtCore.QRectF | None = None  # scene rect of the slots of the last layout
        self._row_width: float | None = None  # the last layout's row width (mm), kept while it fits well
        self._label_sizes: dict[str, tuple[float, float]] = {}  # name -> label (width, height) px
        # Pieces (label names) the segmentation notes call likely stray bits: laid out last, marked.
        self.suspect: set[str] = set()
        self._message = None
        self._psg_name: dict[str, str] = {}
        self._auto_fit = True
        self.selected: str | None = None
        self.garment = None
        self.outlines = {}
        self.names: tuple[str, ...] = ()
        self.psg = None
        self.placed: dict[str, np.ndarray] = {}  # panel -> (k, 2) uv as drawn (mm, layout offset applied)
        self.offsets: dict[str, np.ndarray] = {}  # panel -> solver uv minus drawn uv
        # Panels whose offset stays as it was when a corner was dragged, so the corner lands where it was dropped.
        self._held_offsets: dict[str, np.ndarray] = {}
        self.pins: set[tuple[str, int]] = set()  # (PSG panel, garment vertex) of pinned corners
        self._drag = None
        self.set_message("Open a garment to start")

    # ------------------------------------------------------------ API
    def set_message(self, text: str | None) -> None:
        if self._message is not None:
            self.scene().removeItem(self._message)
            self._message = None
        if text:
            self._message = self.scene().addText(text)
            self._message.setDefaultTextColor(QtGui.QColor(90, 90, 90))
            font = self._message.font()
            font.setPointSize(12)
            self._message.setFont(font)
            self._message.setFlag(QtWidgets.QGraphicsItem.ItemIgnoresTransformations)
            if not self._items:
                self.resetTransform()
                self.centerOn(self._message)

    def clear_pattern(self) -> None:
        if getattr(self, "_ruler", None) is not None:
            self.scene().removeItem(self._ruler)
            self.scene().removeItem(self._ruler_text)
            self._ruler = None
        for items in self._items.values():
            for item in items["all"]:
                self.scene().removeItem(item)
        self._items = {}
        self._slots = {}
        self._layout_rect = None
        self._row_width = None
        self.placed = {}
        self.offsets = {}
        self._held_offsets = {}
        self._auto_fit = True

    def set_geometry(self, garment, outlines: dict, psg, names=None, keep_layout: bool = False) -> None:
        """New panels (after segmentation or label edits): drop the drawing and the layout.

        ``names`` is the full label name table, so colours match the 3D view's.
        ``keep_layout``: the same panels with new segments (a 2D edit): they stay where they are drawn.
        """
        layout = (self._slots, self._held_offsets, self._auto_fit, self._row_width)
        self.clear_pattern()
        if keep_layout:
            self._slots, self._held_offsets, self._auto_fit, self._row_width = layout
        self.names = tuple(names) if names is not None else tuple(outlines)
        self.garment, self.outlines, self.psg = garment, outlines, psg
        from garment_studio.app.core_bridge import psg_panel_names

        self._psg_name = psg_panel_names(psg, outlines)

    def set_frame(self, frame) -> None:
        """Draw a flattening frame; called for every iteration while a solve runs."""
        if frame is None:
            self.clear_pattern()
            return
        self.set_message(None)
        # Antialiased repaints of every outline cost more than the animation is worth.
        self.setRenderHint(QtGui.QPainter.Antialiasing, bool(frame.final))
        names = [
            n for n in sorted(frame.uvs) if n in self.outlines and len(frame.uvs[n]) == len(self.outlines[n].vertex_map)
        ]
        table = self.names if set(names) <= set(self.names) else tuple(names)
        colors = dict(zip(table, panel_rgb(table), strict=True))
        offsets = self._layout(frame, names)
        offsets.update({n: o for n, o in self._held_offsets.items() if n in offsets})
        self.offsets = offsets
        for name in names:
            uv = np.asarray(frame.uvs[name], dtype=np.float64)
            placed = uv - offsets[name]
            self.placed[name] = placed
            self._draw_panel(name, placed, colors[name], final=frame.final)
        for name in [n for n in self._items if n not in names]:
            for item in self._items.pop(name)["all"]:
                self.scene().removeItem(item)
        self._draw_seams(frame.final)
        rect = self.scene().itemsBoundingRect()
        if self._layout_rect is not None:
            rect = rect.united(self._layout_rect)
        rect = rect.adjusted(-SCENE_MARGIN_MM, -SCENE_MARGIN_MM, SCENE_MARGIN_MM, SCENE_MARGIN_MM)
        if self._auto_fit:
            self.scene().setSceneRect(rect)
            self.fit()
        else:
            # Hold the view still while the pieces change under it (a dragged corner's
            # piece re-flattening a few mm wider re-centred a scene that fitted the view).
            visible = self.mapToScene(self.viewport().rect()).boundingRect()
            centre = visible.center()
            self.scene().setSceneRect(rect.united(visible))
            self.centerOn(centre)

    def set_selected(self, name: str | None) -> None:
        self.selected = name
        for panel, items in self._items.items():
            self._style_panel(panel, items)

    def fit(self) -> None:
        rect = self.scene().itemsBoundingRect()
        if self._layout_rect is not None and self.placed:
            rect = rect.united(self._layout_rect)
        if rect.isValid() and rect.width() > 0:
            m = FIT_MARGIN_MM
            self.fitInView(rect.adjusted(-m, -m, m, m), QtCore.Qt.KeepAspectRatio)

    def outline_signature(self) -> np.ndarray:
        """All drawn outlines concatenated (for tests: did the panels change?)."""
        return np.concatenate([self.placed[n] for n in sorted(self.placed)]) if self.placed else np.zeros((0, 2))

    # ---------------------------------------------------------- layout
    def display_name(self, name: str) -> str:
        """The name a piece is shown by: the pattern graph's (as in the metrics, seam report and menus).

        A piece the segmentation notes call a likely stray bit gets a warning sign before it.
        """
        return ("⚠ " if name in self.suspect else "") + self._psg_name.get(name, name)

    def _label_px(self, name: str) -> tuple[float, float]:
        """Width and height in view pixels of a panel's name label (it ignores the zoom)."""
        size = self._label_sizes.get(name)
        if size is None:
            metrics = QtGui.QFontMetricsF(_label_font())
            size = self._label_sizes[name] = (metrics.horizontalAdvance(name), metrics.height())
        return size

    def _layout(self, frame, names) -> dict[str, np.ndarray]:
        """Offsets packing the panels in shelves (rows), each in a slot that only grows.

        Slots never shrink, so pieces do not jump while a solve animates.
        Names sort left/right and front/back pairs next to each other; small
        pieces (often stray bits of a wrong segmentation, e.g. cuff slivers)
        come last.  The row width is the one (rows of 1, 2, ... pieces) that
        gives the closest fit in the view.

        Name labels and corner dots keep their size in pixels whatever the
        zoom, so a slot is also at least as wide as its label at the zoom the
        fit will give (found by a few rounds of layout and fit); a piece too
        small to hold its label gets the label under it, in its own slot.
        """
        sizes = {}
        for name in names:
            uv = np.asarray(frame.uvs[name])
            ok = np.isfinite(uv).all(axis=1)
            lo, hi = (uv[ok].min(axis=0), uv[ok].max(axis=0)) if ok.any() else (np.zeros(2), np.ones(2))
            sw, sh = self._slots.get(name, (0.0, 0.0))
            self._slots[name] = (max(sw, (hi - lo)[0]), max(sh, (hi - lo)[1]))
            sizes[name] = (lo, hi)
        self._label_below = {}
        if not names:
            return {}
        largest = max(self._slots[n][0] * self._slots[n][1] for n in names)
        small = {n for n in names if self._slots[n][0] * self._slots[n][1] < SMALL_PIECE_SHARE * largest}
        small |= self.suspect & set(names)
        names = sorted(names, key=lambda n: n in small)  # stable: the name order within each group
        first_small = next((n for n in names if n in small), None)
        view = self.viewport().size()  # the scroll bars are always on: this is the size fit() fills
        vw, vh = max(view.width(), 1), max(view.height(), 1)
        label_px = {n: self._label_px(self.display_name(n)) for n in names}
        extent = {n: tuple(float(d) for d in sizes[n][1] - sizes[n][0]) for n in names}
        px_per_mm = None  # unknown before the first round: no room for labels yet
        for _ in range(LAYOUT_ROUNDS):
            slots, below = {}, {}
            for n in names:
                w, h = self._slots[n]
                if px_per_mm is not None:
                    lw, lh = (label_px[n][0] + LABEL_PAD_PX) / px_per_mm, (label_px[n][1] + LABEL_PAD_PX) / px_per_mm
                    dot = 2 * DOT_PX / px_per_mm
                    # The label fits inside the piece (as drawn now) only when the piece is clearly bigger than it.
                    pw, ph = extent[n]
                    below[n] = pw < lw or ph < 3 * lh
                    w, h = max(w, lw, dot), max(h, dot) + (lh if below[n] else 0.0)
                slots[n] = (w, h)
            gap = 0.06 * max(max(slots[n]) for n in names)
            if px_per_mm is not None:
                gap = max(gap, LABEL_PAD_PX / px_per_mm)
            # The row width that gives the closest fit in this view, among rows of 1, 2, ... pieces;
            # the last one stays while it is within 5 % of the best, so pieces do not reflow every frame.
            candidates = {max(slots[n][0] for n in names)}
            x = 0.0
            for n in names:
                x += slots[n][0] + (gap if x else 0.0)
                candidates.add(x)
            if self._row_width is not None:
                candidates.add(self._row_width)
            packed = {r: _pack(names, slots, gap, r, first_small) for r in candidates}
            scale = {
                r: min(vw / (p[1] + 2 * FIT_MARGIN_MM), vh / (p[2] + 2 * FIT_MARGIN_MM)) for r, p in packed.items()
            }
            row_width = max(scale, key=scale.get)
            if self._row_width in scale and scale[self._row_width] >= 0.95 * scale[row_width]:
                row_width = self._row_width
            corners, width, height = packed[row_width]
            # What fit() will give: the layout with its margins in the viewport.
            fitted = min(vw / (width + 2 * FIT_MARGIN_MM), vh / (height + 2 * FIT_MARGIN_MM))
            if px_per_mm is not None and fitted >= px_per_mm:
                break  # the labels were sized for this zoom or a closer one: they fit
            # Only ever zoom out, so the rounds settle (the rows reflow as slots grow).
            px_per_mm = fitted if px_per_mm is None else min(fitted, px_per_mm)
        self._row_width = row_width
        self._label_below = below
        offsets = {}
        for name, (x, y) in corners.items():
            lo, hi = sizes[name]
            # Centred in its slot; at the top of it when its label goes under it.
            top = y + ((hi[1] - lo[1]) / 2 if below.get(name) else slots[name][1] / 2)
            offsets[name] = (lo + hi) / 2 - np.array([x + slots[name][0] / 2, -top])
        # The slots, labels under small pieces included (their size in the scene's bounding rect is in pixels).
        self._layout_rect = QtCore.QRectF(0.0, 0.0, width, height)
        return offsets

    # --------------------------------------------------------- drawing
    def _build_panel(self, name: str, rgb) -> dict:
        """Create a panel's items once per geometry; frames only move them (see :meth:`_draw_panel`)."""
        outline = self.outlines[name]
        scene = self.scene()
        fill = scene.addPath(QtGui.QPainterPath())
        fill.setData(0, name)
        fill.setZValue(0)
        label = scene.addSimpleText(self.display_name(name))
        if name in self.suspect:
            label.setToolTip(f"{name}: may be a stray bit of a wrong segmentation (see the Segmentation notes)")
            label.setBrush(QtGui.QColor(138, 75, 0))
        elif self.display_name(name) != name:
            label.setToolTip(f"{self.display_name(name)} (label {name!r} in the mesh)")
        label.setFont(_label_font())
        label.setFlag(QtWidgets.QGraphicsItem.ItemIgnoresTransformations)
        label.setZValue(5)
        items = {
            "fill": fill,
            "label": label,
            "segments": [],
            "dots": [],
            "extras": [],
            "all": [fill, label],
            "rgb": rgb,
        }
        # Garment vertex -> panel vertex, as an array (vertex_map is sorted by construction or not: argsort it).
        order = np.argsort(outline.vertex_map)
        sorted_map = outline.vertex_map[order]

        def local(vertices):
            v = np.asarray(vertices, dtype=np.int64)
            pos = np.clip(np.searchsorted(sorted_map, v), 0, len(sorted_map) - 1)
            ok = sorted_map[pos] == v
            return order[pos[ok]]

        items["local"] = local
        pname = self._psg_name.get(name)
        boundary = self.psg.panels.get(pname) if pname is not None else None
        items["boundary"], items["pname"] = boundary, pname
        if boundary is not None:
            by_name = {seg.name: seg for seg in boundary.segments}
            if outline.segments:  # the flattened piece's own, darts' legs included
                drawn = [(by_name.get(parent) or _DartLeg(name), ids) for name, ids, parent in outline.segments]
            else:
                drawn = [(seg, local(seg.vertices)) for seg in boundary.segments]
            for seg, ids in drawn:
                if len(ids) < 2:
                    continue
                rgb_k = OPEN_RGB if seg.open_edge else (CURVE_RGB if seg.kind == "curve" else STRAIGHT_RGB)
                pen = QtGui.QPen(QtGui.QColor(*rgb_k), 2.5)
                pen.setCosmetic(True)
                if seg.open_edge:
                    pen.setStyle(QtCore.Qt.DashLine)
                item = scene.addPath(QtGui.QPainterPath(), pen)
                item.setZValue(2)
                item.setData(0, name)
                # A dart's leg is not in the pattern graph: nothing to edit, no seam to number.
                item.setData(1, None if isinstance(seg, _DartLeg) else seg.name)
                item.setData(2, pname)
                item.setToolTip(f"{name} / {seg.name}: {seg.kind}{' (open edge)' if seg.open_edge else ''}")
                items["segments"].append((item, ids, seg))
                for end in (ids[0], ids[-1]):
                    dot = scene.addEllipse(-4, -4, 8, 8, QtGui.QPen(QtCore.Qt.black), QtGui.QBrush(QtCore.Qt.white))
                    dot.setFlag(QtWidgets.QGraphicsItem.ItemIgnoresTransformations)
                    dot.setZValue(4)
                    dot.setData(0, name)
                    dot.setData(3, int(end))  # panel-local vertex: a corner to drag
                    dot.setCursor(QtCore.Qt.SizeAllCursor)
                    dot.setToolTip(f"{name}: corner (drag to move it)")
                    items["dots"].append((dot, int(end)))
        else:
            pen = QtGui.QPen(QtGui.QColor(40, 40, 40), 1.5)
            pen.setCosmetic(True)
            for loop in outline.loops:
                item = scene.addPath(QtGui.QPainterPath(), pen)
                item.setZValue(2)
                items["segments"].append((item, np.append(loop, loop[:1]), None))
        items["all"].extend([it for it, _, _ in items["segments"]] + [d for d, _ in items["dots"]])
        return items

    def _draw_panel(self, name: str, uv: np.ndarray, rgb, final: bool = True) -> None:
        """Move a panel's items to ``uv``; notches, grain and axes are redrawn on the final frame only."""
        outline = self.outlines[name]
        items = self._items.get(name)
        if items is None:
            items = self._items[name] = self._build_panel(name, rgb)
        path = QtGui.QPainterPath()
        path.setFillRule(QtCore.Qt.OddEvenFill)
        thin = None if final else 120  # animation frames: fewer points, same shape
        for loop in outline.loops:
            path.addPath(_path(uv[loop], closed=True, max_points=None if final else 240))
        items["fill"].setPath(path)
        for item, ids, _ in items["segments"]:
            item.setPath(_path(uv[ids], closed=False, max_points=thin))
        pname = items["pname"]
        for dot, vid in items["dots"]:
            dot.setPos(float(uv[vid, 0]), float(-uv[vid, 1]))
            pinned = (pname, int(outline.vertex_map[vid])) in self.pins
            dot.setBrush(QtGui.QBrush(QtGui.QColor(210, 30, 30) if pinned else QtCore.Qt.white))
        for item in items["extras"]:
            self.scene().removeItem(item)
            items["all"].remove(item)
        items["extras"] = []
        if final:
            boundary = items["boundary"]
            if boundary is not None:
                if self.show_notches:
                    items["extras"].extend(
                        self._notch(uv[ids]) for _, ids, seg in items["segments"] if not seg.open_edge
                    )
                if self.show_axes:
                    items["extras"].extend(self._symmetry_axes(items["pname"], uv, items["local"]))
            if self.show_grain and self.garment is not None:
                items["extras"].append(self._grain(name, uv))
            items["all"].extend(items["extras"])
        width = items["label"].boundingRect().width()
        if self._label_below.get(name):
            # Too small to hold its name: the label goes under the piece (the layout left room there).
            ok = np.isfinite(uv).all(axis=1)
            pts = uv[ok] if ok.any() else np.zeros((1, 2))
            center = np.array([(pts[:, 0].min() + pts[:, 0].max()) / 2, pts[:, 1].min()])
            items["label"].setPos(float(center[0]), float(-center[1]))
            items["label"].setTransform(QtGui.QTransform.fromTranslate(-width / 2, LABEL_PAD_PX / 2))
        else:
            center = uv[outline.loops[0]].mean(axis=0) if outline.loops else uv.mean(axis=0)
            items["label"].setPos(float(center[0]), float(-center[1]))
            items["label"].setTransform(QtGui.QTransform.fromTranslate(-width / 2, -6))
        self._style_panel(name, items)

    def _style_panel(self, name: str, items: dict) -> None:
        r, g, b = (int(c) for c in items["rgb"])
        selected = self.selected == name
        dim = self.selected is not None and not selected
        fill = QtGui.QColor(r, g, b, 60 if dim else (200 if selected else 130))
        pen = QtGui.QPen(QtGui.QColor(0, 0, 0) if selected else QtGui.QColor(r, g, b).darker(150), 3 if selected else 1)
        pen.setCosmetic(True)
        items["fill"].setBrush(QtGui.QBrush(fill))
        items["fill"].setPen(pen)

    def _notch(self, pts: np.ndarray):
        """A notch tick at the middle of a sewn segment (matched on both sides of the seam)."""
        length = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        half = length[-1] / 2
        i = int(np.clip(np.searchsorted(length, half), 1, len(pts) - 1))
        t = (half - length[i - 1]) / max(length[i] - length[i - 1], 1e-12)
        p = pts[i - 1] + t * (pts[i] - pts[i - 1])
        d = pts[i] - pts[i - 1]
        n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12)
        a, b = p - 6 * n, p + 6 * n
        pen = QtGui.QPen(QtCore.Qt.black, 2)
        pen.setCosmetic(True)
        item = self.scene().addLine(float(a[0]), float(-a[1]), float(b[0]), float(-b[1]), pen)
        item.setZValue(3)
        return item

    def _grain(self, name: str, uv: np.ndarray):
        # The solver turns every piece so that its warp runs along +v (the garment's
        # up axis, or the template's grain); the pattern file and the exports draw
        # the grain line there, and so does the canvas.
        d = np.array([0.0, 1.0])
        center = uv.mean(axis=0)
        extent = float(np.ptp(uv @ d)) * 0.35
        a, b = center - extent * d, center + extent * d
        path = QtGui.QPainterPath(QtCore.QPointF(a[0], -a[1]))
        path.lineTo(b[0], -b[1])
        side = np.array([-d[1], d[0]])
        for tip, sign in ((b, -1), (a, 1)):
            for s in (-1, 1):
                q = tip + sign * 0.06 * extent * 2 * d + s * 0.03 * extent * 2 * side
                path.moveTo(tip[0], -tip[1])
                path.lineTo(q[0], -q[1])
        pen = QtGui.QPen(QtGui.QColor(60, 60, 60), 1.2)
        pen.setCosmetic(True)
        item = self.scene().addPath(path, pen)
        item.setToolTip(f"{name}: grain line")
        item.setZValue(1)
        return item

    def _symmetry_axes(self, name: str, uv: np.ndarray, local) -> list:
        """Mirror axes of inner symmetric segment pairs: the perpendicular bisector of their centroids."""
        out = []
        if self.psg is None:
            return out
        for pair in self.psg.symmetric_pairs:
            if not pair.inner or pair.a[0] != name:
                continue
            try:
                sa, sb = self.psg.segment(*pair.a), self.psg.segment(*pair.b)
            except KeyError:
                continue
            ia = local(sa.vertices)
            ib = local(sb.vertices)
            if len(ia) == 0 or len(ib) == 0:
                continue
            ca, cb = uv[ia].mean(axis=0), uv[ib].mean(axis=0)
            mid = (ca + cb) / 2
            d = cb - ca
            n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12)
            # Across the piece and no further (a longer line ran into the pieces laid out beside it).
            across = uv @ n
            a, b = mid + (across.min() - mid @ n) * n, mid + (across.max() - mid @ n) * n
            pen = QtGui.QPen(QtGui.QColor(150, 0, 150), 1.5, QtCore.Qt.DashDotLine)
            pen.setCosmetic(True)
            item = self.scene().addLine(float(a[0]), float(-a[1]), float(b[0]), float(-b[1]), pen)
            item.setToolTip(f"{name}: symmetry axis ({pair.a[1]} / {pair.b[1]})")
            item.setZValue(1)
            out.append(item)
        return out

    def _draw_seams(self, final: bool = True) -> None:
        """Number every seam and write it beside both of its sides in one colour."""
        for items in self._items.values():
            for item in items.get("seam_labels", []):
                self.scene().removeItem(item)
                items["all"].remove(item)
            items["seam_labels"] = []
        if self.psg is None or not self.show_seams or not final:
            return
        seen = {}
        for items in self._items.values():
            for seg_item, _, _ in items["segments"]:
                panel, seg_name = seg_item.data(2), seg_item.data(1)
                if seg_name is None or panel is None:
                    continue
                seg = self.psg.segment(panel, seg_name)
                if seg.partner is None:
                    continue
                key = tuple(sorted([(panel, seg_name), tuple(seg.partner)]))
                number = seen.setdefault(key, len(seen) + 1)
                color = _SEAM_COLORS[(number - 1) % len(_SEAM_COLORS)]
                text = self.scene().addSimpleText(f"S{number}")
                font = text.font()
                font.setPointSize(7)
                text.setFont(font)
                text.setBrush(color)
                text.setFlag(QtWidgets.QGraphicsItem.ItemIgnoresTransformations)
                path = seg_item.path()
                mid = path.pointAtPercent(0.5)
                text.setPos(mid)
                text.setZValue(6)
                text.setToolTip(f"sewn to {seg.partner[0]} / {seg.partner[1]}")
                items["seam_labels"].append(text)
                items["all"].append(text)

    # ------------------------------------------------------------ events
    def wheelEvent(self, event):  # noqa: N802
        self._auto_fit = False
        factor = 1.15 if event.angleDelta().y() > 0 else 1 / 1.15
        self.scale(factor, factor)

    def measure(self, a: QtCore.QPointF, b: QtCore.QPointF) -> float:
        """Draw the measuring line between scene points ``a`` and ``b``; its length in mm."""
        if getattr(self, "_ruler", None) is None:
            pen = QtGui.QPen(QtGui.QColor(200, 0, 0), 1.5, QtCore.Qt.DashLine)
            pen.setCosmetic(True)
            self._ruler = self.scene().addLine(0, 0, 0, 0, pen)
            self._ruler.setZValue(10)
            self._ruler_text = self.scene().addSimpleText("")
            self._ruler_text.setBrush(QtGui.QColor(200, 0, 0))
            self._ruler_text.setFlag(QtWidgets.QGraphicsItem.ItemIgnoresTransformations)
            self._ruler_text.setZValue(10)
        self._ruler.setLine(QtCore.QLineF(a, b))
        length = float(np.hypot(b.x() - a.x(), b.y() - a.y()))  # scene units are pattern mm
        self._ruler_text.setText(f"{length:.1f} mm")
        self._ruler_text.setPos((a + b) / 2)
        return length

    def corner_at(self, pos: QtCore.QPoint):
        """(outline name, panel-local vertex, dot item) of the corner under view pixel ``pos``, or None."""
        for item in self.items(QtCore.QRect(pos.x() - 5, pos.y() - 5, 11, 11)):
            name, vid = item.data(0), item.data(3)
            if isinstance(name, str) and isinstance(vid, int) and name in self.offsets:
                return name, vid, item
        return None

    def corner_scene_pos(self, name: str, vertex: int) -> QtCore.QPointF:
        """Where garment vertex ``vertex`` of panel ``name`` is drawn (scene coordinates)."""
        local = int(np.flatnonzero(self.outlines[name].vertex_map == vertex)[0])
        u, v = self.placed[name][local]
        return QtCore.QPointF(float(u), float(-v))

    def _finish_drag(self, pos: QtCore.QPoint, cancel: bool = False) -> None:
        name, vid, dot, start, line = self._drag
        self._drag = None
        self.scene().removeItem(line)
        self.setDragMode(QtWidgets.QGraphicsView.ScrollHandDrag)
        end = self.mapToScene(pos)
        if cancel or (self.mapFromScene(end) - self.mapFromScene(start)).manhattanLength() < 3:
            dot.setPos(start)  # a click on a corner, not a drag
            return
        # Solver frame = drawn + offset; the panel keeps this offset so the corner stays where it was dropped.
        offset = self.offsets[name]
        self._held_offsets[name] = offset.copy()
        self._auto_fit = False  # refitting the view would move the corner away from under the mouse
        target = np.array([end.x(), -end.y()]) + offset
        self.corner_dragged.emit(name, int(self.outlines[name].vertex_map[vid]), float(target[0]), float(target[1]))

    def mousePressEvent(self, event):  # noqa: N802
        if event.button() == QtCore.Qt.LeftButton and event.modifiers() & QtCore.Qt.ShiftModifier:
            self._measure_from = self.mapToScene(event.position().toPoint())
            self._press = None
            return
        self._measure_from = None
        corner = self.corner_at(event.position().toPoint()) if event.button() == QtCore.Qt.LeftButton else None
        if corner is not None:
            name, vid, dot = corner
            pen = QtGui.QPen(QtGui.QColor(210, 30, 30), 1.5, QtCore.Qt.DashLine)
            pen.setCosmetic(True)
            line = self.scene().addLine(QtCore.QLineF(dot.pos(), dot.pos()), pen)
            line.setZValue(9)
            self._drag = (name, vid, dot, dot.pos(), line)
            self._press = None
            self.setDragMode(QtWidgets.QGraphicsView.NoDrag)
            event.accept()
            return
        if event.button() == QtCore.Qt.LeftButton:
            self._press = event.position()
        super().mousePressEvent(event)

    def mouseMoveEvent(self, event):  # noqa: N802
        if self._drag is not None:
            p = self.mapToScene(event.position().toPoint())
            _, _, dot, start, line = self._drag
            dot.setPos(p)
            line.setLine(QtCore.QLineF(start, p))
            return
        start = getattr(self, "_measure_from", None)
        if start is not None:
            self.measure(start, self.mapToScene(event.position().toPoint()))
            return
        super().mouseMoveEvent(event)

    def mouseReleaseEvent(self, event):  # noqa: N802
        if self._drag is not None:
            self._finish_drag(event.position().toPoint())
            return
        start = getattr(self, "_measure_from", None)
        if start is not None:
            self._measure_from = None
            self.measured.emit(self.measure(start, self.mapToScene(event.position().toPoint())))
            return
        super().mouseReleaseEvent(event)
        press = getattr(self, "_press", None)
        if (
            event.button() == QtCore.Qt.LeftButton
            and press is not None
            and (event.position() - press).manhattanLength() <= 4
        ):
            self.panel_clicked.emit(self.panel_at(event.position().toPoint()))
        if press is not None and (event.position() - press).manhattanLength() > 4:
            self._auto_fit = False

    def panel_at(self, pos: QtCore.QPoint) -> str | None:
        for item in self.items(pos):
            name = item.data(0)
            if isinstance(name, str):
                return name
        return None

    def keyPressEvent(self, event):  # noqa: N802
        if event.key() == QtCore.Qt.Key_F:
            self._auto_fit = True
            self.fit()
            return
        if event.key() == QtCore.Qt.Key_Escape and self._drag is not None:
            self._finish_drag(QtCore.QPoint(), cancel=True)
            return
        if event.key() in (QtCore.Qt.Key_S, QtCore.Qt.Key_M) and not event.modifiers():
            # On the segment under the mouse: S splits it there, M merges it with the next one.
            pos = self.viewport().mapFromGlobal(QtGui.QCursor.pos())
            wanted = "Split" if event.key() == QtCore.Qt.Key_S else "Merge"
            for text, fn in self.segment_actions(pos):
                if text.startswith(wanted):
                    fn()
                    return
        super().keyPressEvent(event)

"""The control dock: segmentation, QA tools, PSG problems, flattening weights and metrics."""

from __future__ import annotations

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from garment_studio.app import core_bridge as core

SLIDER_STEPS_PER_UNIT = 10  # slider resolution 0.1
SEAM_COLUMNS = ("side A", "side B", "A mm", "B mm", "ease", "A - ease·B mm", "seam")
SEAM_OFF_MM = 1.0  # a seam whose sides differ by more than this (after the ease) is flagged in the report


def _unavailable(label: QtWidgets.QLabel, reason: str | None) -> None:
    label.setVisible(bool(reason))
    label.setText(f"<i>Not available yet: {reason}</i>" if reason else "")


class SegmentationPanel(QtWidgets.QGroupBox):
    run_requested = QtCore.Signal()
    refine_requested = QtCore.Signal()
    absorb_requested = QtCore.Signal()  # paint the very small pieces into their neighbours

    def __init__(self, parent=None):
        super().__init__("Segmentation", parent)
        form = QtWidgets.QFormLayout(self)
        self.type_combo = QtWidgets.QComboBox()
        self.type_combo.setToolTip("Garment type for the model and template; auto detects it")
        form.addRow("Garment type", self.type_combo)
        row = QtWidgets.QHBoxLayout()
        self.run_button = QtWidgets.QPushButton("Segment")
        self.run_button.setToolTip("Run the shipped segmentation model (Ctrl+R)")
        self.run_button.clicked.connect(self.run_requested)
        self.refine_button = QtWidgets.QPushButton("Refine")
        self.refine_button.setToolTip("Re-run graph-cut refinement on the current labels")
        self.refine_button.clicked.connect(self.refine_requested)
        row.addWidget(self.run_button)
        row.addWidget(self.refine_button)
        form.addRow(row)
        self.source_label = QtWidgets.QLabel("No garment")
        self.source_label.setWordWrap(True)
        form.addRow(self.source_label)
        self.warnings = QtWidgets.QLabel()
        self.warnings.setWordWrap(True)
        self.warnings.setTextFormat(QtCore.Qt.RichText)
        self.warnings.setStyleSheet("QLabel { color: #8a4b00; }")
        self.warnings.setVisible(False)
        form.addRow(self.warnings)
        self.absorb_button = QtWidgets.QPushButton("Paint small pieces into their neighbours")
        self.absorb_button.setToolTip(
            "Give each very small piece's faces to the piece it shares the longest border with (one undo step)"
        )
        self.absorb_button.setVisible(False)
        self.absorb_button.clicked.connect(self.absorb_requested)
        form.addRow(self.absorb_button)
        self.note = QtWidgets.QLabel()
        self.note.setWordWrap(True)
        form.addRow(self.note)

    def set_warnings(self, warnings, small_pieces: int = 0) -> None:
        """What to check in the labels (the model's notes, suspiciously small pieces), one paragraph each."""
        import html

        self.absorb_button.setVisible(small_pieces > 0)

        self.warnings.setVisible(bool(warnings))
        self.warnings.setText("".join(f"<p style='margin:2px 0'>⚠ {html.escape(w)}</p>" for w in warnings))

    def set_capability(self, segmentation: str | None, refine: str | None) -> None:
        self.run_button.setEnabled(segmentation is None)
        self.refine_button.setEnabled(refine is None)
        reasons = [r for r in (segmentation, refine) if r]
        _unavailable(self.note, "; ".join(reasons) if reasons else None)


class QAPanel(QtWidgets.QGroupBox):
    tool_changed = QtCore.Signal(str)
    radius_changed = QtCore.Signal(float)
    label_changed = QtCore.Signal(int)
    problem_selected = QtCore.Signal(str)

    def __init__(self, undo_stack: QtGui.QUndoStack, parent=None):
        super().__init__("Segmentation QA", parent)
        form = QtWidgets.QFormLayout(self)
        tools = QtWidgets.QHBoxLayout()
        self.tool_buttons = {}
        group = QtWidgets.QButtonGroup(self)
        for tool, text, key in (("navigate", "Navigate", "N"), ("brush", "Brush", "B"), ("fill", "Fill", "G")):
            button = QtWidgets.QToolButton()
            button.setText(text)
            button.setCheckable(True)
            button.setToolTip(f"{text} ({key})")
            button.setShortcut(QtGui.QKeySequence(key))
            button.toggled.connect(lambda on, t=tool: on and self.tool_changed.emit(t))
            group.addButton(button)
            tools.addWidget(button)
            self.tool_buttons[tool] = button
        self.tool_buttons["navigate"].setChecked(True)
        form.addRow("Tool", tools)
        self.radius = QtWidgets.QDoubleSpinBox()
        self.radius.setRange(0.1, 100.0)
        self.radius.setValue(3.0)
        self.radius.setSingleStep(0.5)
        self.radius.setToolTip("Brush radius in the garment's units")
        self.radius.valueChanged.connect(self.radius_changed)
        form.addRow("Radius", self.radius)
        self.label_combo = QtWidgets.QComboBox()
        self.label_combo.setToolTip("Panel the brush and fill assign (only the template's panels)")
        self.label_combo.currentIndexChanged.connect(lambda i: i >= 0 and self.label_changed.emit(i))
        form.addRow("Paint as", self.label_combo)
        undo_row = QtWidgets.QHBoxLayout()
        for action, text in ((undo_stack.undo, "Undo"), (undo_stack.redo, "Redo")):
            button = QtWidgets.QPushButton(text)
            button.clicked.connect(action)
            undo_row.addWidget(button)
            setattr(self, f"{text.lower()}_button", button)
        undo_stack.canUndoChanged.connect(self.undo_button.setEnabled)
        undo_stack.canRedoChanged.connect(self.redo_button.setEnabled)
        self.undo_button.setEnabled(False)
        self.redo_button.setEnabled(False)
        form.addRow(undo_row)
        form.addRow(QtWidgets.QLabel("Template match problems"))
        self.problems = QtWidgets.QListWidget()
        self.problems.setMaximumHeight(150)
        # Problems are sentences: wrap them instead of cutting them off at the dock's edge.
        self.problems.setWordWrap(True)
        self.problems.setResizeMode(QtWidgets.QListView.Adjust)
        self.problems.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
        self.problems.setVerticalScrollMode(QtWidgets.QAbstractItemView.ScrollPerPixel)
        self.problems.itemClicked.connect(lambda item: self.problem_selected.emit(item.text()))
        form.addRow(self.problems)
        self.note = QtWidgets.QLabel()
        self.note.setWordWrap(True)
        form.addRow(self.note)

    def set_labels(self, names) -> None:
        current = self.label_combo.currentText()
        self.label_combo.blockSignals(True)
        self.label_combo.clear()
        self.label_combo.addItems(list(names))
        index = self.label_combo.findText(current)
        self.label_combo.setCurrentIndex(max(index, 0))
        self.label_combo.blockSignals(False)
        if self.label_combo.count():
            self.label_changed.emit(self.label_combo.currentIndex())

    def set_problems(self, problems, note: str | None) -> None:
        self.problems.clear()
        for p in problems:
            item = QtWidgets.QListWidgetItem(p)
            item.setToolTip(f"{p}\n(click to select the faces concerned)")
            self.problems.addItem(item)
        if not problems and note is None:
            self.problems.addItem("No problems: the segmentation matches the template")
        self.note.setVisible(bool(note))
        self.note.setText(f"<i>{note}</i>" if note else "")


class WeightRow(QtCore.QObject):
    """A slider and spin box bound together for one weight."""

    changed = QtCore.Signal(str, float)

    def __init__(self, name: str, parent=None):
        super().__init__(parent)
        self.name = name
        lo, hi = core.WEIGHT_RANGES[name]
        self.slider = QtWidgets.QSlider(QtCore.Qt.Horizontal)
        self.slider.setRange(int(lo * SLIDER_STEPS_PER_UNIT), int(hi * SLIDER_STEPS_PER_UNIT))
        self.spin = QtWidgets.QDoubleSpinBox()
        self.spin.setRange(lo, hi)
        self.spin.setDecimals(1)
        self.spin.setSingleStep(0.5)
        self.spin.setKeyboardTracking(False)
        self.slider.valueChanged.connect(self._from_slider)
        self.spin.valueChanged.connect(self._from_spin)

    def set_value(self, value: float) -> None:
        for w in (self.slider, self.spin):
            w.blockSignals(True)
        self.slider.setValue(int(round(value * SLIDER_STEPS_PER_UNIT)))
        self.spin.setValue(value)
        for w in (self.slider, self.spin):
            w.blockSignals(False)

    def _from_slider(self, v: int) -> None:
        value = v / SLIDER_STEPS_PER_UNIT
        self.spin.blockSignals(True)
        self.spin.setValue(value)
        self.spin.blockSignals(False)
        self.changed.emit(self.name, value)

    def _from_spin(self, value: float) -> None:
        self.slider.blockSignals(True)
        self.slider.setValue(int(round(value * SLIDER_STEPS_PER_UNIT)))
        self.slider.blockSignals(False)
        self.changed.emit(self.name, value)


class FlattenPanel(QtWidgets.QGroupBox):
    """Constraint toggles, weights, presets; emits ``settings_changed(FlattenSettings)``."""

    settings_changed = QtCore.Signal(object)
    flatten_requested = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__("Flattening", parent)
        self.settings = core.FlattenSettings()
        form = QtWidgets.QFormLayout(self)
        self.toggles = {}
        for name in core.TOGGLE_NAMES:
            box = QtWidgets.QCheckBox(core.TOGGLE_LABELS[name])
            box.setChecked(core.TOGGLE_DEFAULTS[name])
            if name == "straighten_bent":
                box.setToolTip(
                    "Also hold the straight sides that the drape bends by 5-25 %,\n"
                    "except on pieces whose stretch that would raise by half.\n"
                    "Right when the template is this garment's own; where a template calls a\n"
                    "curved side straight it pulls the piece out of shape."
                )
            if name == "true_seams":
                box.setToolTip(
                    "Before flattening, move panel boundaries that zigzag through the triangles\n"
                    "(model labels, brush strokes, scans) onto smooth curves on the surface.\n"
                    "Boundaries along mesh edges, folds and gathers never move."
                )
            if name == "stretch_prior":
                box.setToolTip(
                    "Where the mesh shows the drape stretched a panel around the body (its\n"
                    "triangles wider than the garment's loosest panels'), cut the piece that much\n"
                    "narrower, as its pattern was: a waistband stretched around the waist comes\n"
                    "out shorter, and the stretch map shows it stretched on the body.\n"
                    "Meshes with even triangles in 3D (scans, remeshes) get little."
                )
            box.toggled.connect(lambda on, n=name: self._emit(self.settings.with_toggle(n, on)))
            form.addRow(box)
            self.toggles[name] = box
        self.weights = {}
        for name in core.WEIGHT_NAMES:
            row = WeightRow(name, self)
            row.changed.connect(lambda n, v: self._emit(self.settings.with_weight(n, v)))
            line = QtWidgets.QHBoxLayout()
            line.addWidget(row.slider, 1)
            line.addWidget(row.spin)
            form.addRow(name, line)
            self.weights[name] = row
        presets = QtWidgets.QHBoxLayout()
        self.preset_combo = QtWidgets.QComboBox()
        self.preset_combo.addItems(list(core.PRESETS))
        self.preset_button = QtWidgets.QPushButton("Apply")
        self.preset_button.clicked.connect(lambda: self._emit(core.PRESETS[self.preset_combo.currentText()]))
        self.reset_button = QtWidgets.QPushButton("Reset")
        self.reset_button.setToolTip("Back to the paper's defaults")
        self.reset_button.clicked.connect(lambda: self._emit(core.FlattenSettings()))
        presets.addWidget(self.preset_combo, 1)
        presets.addWidget(self.preset_button)
        presets.addWidget(self.reset_button)
        form.addRow("Preset", presets)
        buttons = QtWidgets.QHBoxLayout()
        self.flatten_button = QtWidgets.QPushButton("Flatten")
        self.flatten_button.setToolTip("Flatten every panel (Ctrl+L)")
        self.flatten_button.clicked.connect(self.flatten_requested)
        self.live_check = QtWidgets.QCheckBox("Live")
        self.live_check.setChecked(True)
        self.live_check.setToolTip("Re-optimise on every change")
        buttons.addWidget(self.flatten_button)
        buttons.addWidget(self.live_check)
        form.addRow(buttons)
        self.note = QtWidgets.QLabel()
        self.note.setWordWrap(True)
        form.addRow(self.note)
        self.show_settings(self.settings)

    def show_settings(self, settings: core.FlattenSettings) -> None:
        self.settings = settings
        for name, value in settings.weight.items():
            self.weights[name].set_value(value)
        for name, on in settings.toggle.items():
            box = self.toggles[name]
            box.blockSignals(True)
            box.setChecked(on)
            box.blockSignals(False)

    def _emit(self, settings: core.FlattenSettings) -> None:
        if settings == self.settings:
            return
        self.show_settings(settings)
        self.settings_changed.emit(settings)

    def set_capability(self, reason: str | None) -> None:
        self.flatten_button.setEnabled(reason is None)
        _unavailable(self.note, reason)


class Histogram(QtWidgets.QWidget):
    """A small bar chart of per-face stretch (percent), drawn with QPainter."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setMinimumHeight(110)
        self.counts = np.zeros(0)
        self.edges = np.zeros(0)
        self.title = "Stretch per face (%)"

    def set_values(self, values_percent, weights=None) -> None:
        values = np.asarray(values_percent, dtype=np.float64)
        ok = np.isfinite(values)
        if not ok.any():
            self.counts = np.zeros(0)
        else:
            # Long tails (a few collapsed faces) would squash the bars: clip into a last "or more" bin.
            hi = float(np.clip(1.5 * np.percentile(values[ok], 95), 10.0, 50.0))
            w = None if weights is None else np.asarray(weights)[ok]
            self.counts, self.edges = np.histogram(np.clip(values[ok], 0, hi), bins=30, range=(0, hi), weights=w)
        self.update()

    def paintEvent(self, event):  # noqa: N802
        p = QtGui.QPainter(self)
        p.fillRect(self.rect(), QtGui.QColor(255, 255, 255))
        r = self.rect().adjusted(30, 18, -8, -18)
        p.setPen(QtGui.QColor(60, 60, 60))
        p.drawText(self.rect().adjusted(4, 2, 0, 0), QtCore.Qt.AlignLeft | QtCore.Qt.AlignTop, self.title)
        if len(self.counts) == 0 or self.counts.max() <= 0:
            p.drawText(r, QtCore.Qt.AlignCenter, "no pattern yet")
            return
        top = self.counts.max()
        bw = r.width() / len(self.counts)
        for i, c in enumerate(self.counts):
            h = r.height() * c / top
            color = QtGui.QColor(200, 60, 40) if self.edges[i] >= 5.0 else QtGui.QColor(60, 110, 190)
            p.fillRect(QtCore.QRectF(r.left() + i * bw, r.bottom() - h, max(bw - 1, 1), h), color)
        p.drawLine(r.bottomLeft(), r.bottomRight())
        p.drawText(QtCore.QPointF(r.left(), r.bottom() + 14), "0")
        p.drawText(QtCore.QPointF(r.left() + r.width() * 5.0 / self.edges[-1] - 4, r.bottom() + 14), "5")
        p.drawText(QtCore.QPointF(r.right() - 34, r.bottom() + 14), f"≥{self.edges[-1]:.0f}")
        p.end()


class MetricsPanel(QtWidgets.QGroupBox):
    seam_selected = QtCore.Signal(str, str)  # PSG panels of a seam report row's sides A and B

    def __init__(self, parent=None):
        super().__init__("", parent)
        layout = QtWidgets.QHBoxLayout(self)
        self.table = QtWidgets.QTableWidget(0, 0)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        self.table.verticalHeader().setVisible(False)
        self.table.setMinimumHeight(150)
        self.seams = QtWidgets.QTableWidget(0, len(SEAM_COLUMNS))
        self.seams.setHorizontalHeaderLabels(list(SEAM_COLUMNS))
        self.seams.setToolTip(
            f"Every sewn pair, the worst first; rows off by more than {SEAM_OFF_MM:g} mm are red, "
            "rows of segments you edited (split, merged, kind, moved corners) are marked ✎"
        )
        self.seams.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        self.seams.setSelectionBehavior(QtWidgets.QAbstractItemView.SelectRows)
        self.seams.cellClicked.connect(self._seam_clicked)
        self.seams.verticalHeader().setVisible(False)
        self.tabs = QtWidgets.QTabWidget()
        self.tabs.addTab(self.table, "Panels")
        self.tabs.addTab(self.seams, "Seams")
        layout.addWidget(self.tabs, 3)
        right = QtWidgets.QVBoxLayout()
        self.histogram = Histogram()
        self.histogram.setMinimumWidth(260)
        right.addWidget(self.histogram, 1)
        self.note = QtWidgets.QLabel()
        self.note.setWordWrap(True)
        right.addWidget(self.note)
        layout.addLayout(right, 1)

    def set_metrics(self, rows: list[dict]) -> None:
        """``rows``: one dict per panel (and a "total" row), column name -> value."""
        columns = []
        for row in rows:
            for k in row:
                if k not in columns:
                    columns.append(k)
        self.table.setColumnCount(len(columns))
        self.table.setHorizontalHeaderLabels(columns)
        self.table.setRowCount(len(rows))
        for i, row in enumerate(rows):
            for j, k in enumerate(columns):
                text = _metric_text(k, row.get(k, ""))
                self.table.setItem(i, j, QtWidgets.QTableWidgetItem(text))
        self.table.resizeColumnsToContents()

    def set_capability(self, reason: str | None) -> None:
        _unavailable(self.note, reason)

    def _seam_clicked(self, row: int, _column: int) -> None:
        item = self.seams.item(row, 0)
        sides = item.data(QtCore.Qt.UserRole) if item is not None else None
        if sides:
            self.seam_selected.emit(*sides)

    def set_seams(self, seams: list[dict], edited=(), moved=()) -> None:
        """The seam report: every sewn pair with both lengths, the ease and the mismatch, the worst first.

        ``edited``: (panel, segment) of segments a 2D edit made; ``moved``:
        panels with dragged corners.  Their rows say so, and rows off by
        more than :data:`SEAM_OFF_MM` are red, so the effect of an edit on
        the seams is seen at once.  The tab title counts the rows off.
        """
        edited, moved = {tuple(e) for e in edited}, set(moved)
        nan = float("nan")

        def off(sm):
            value = abs(sm.get("mismatch_mm", nan))
            return value if value == value else -1.0

        rows = sorted(seams, key=off, reverse=True)
        self.seams.setRowCount(len(rows))
        bad = 0
        red, yellow = QtGui.QColor(255, 215, 210), QtGui.QColor(255, 245, 200)
        for i, sm in enumerate(rows):
            a, b = tuple(sm.get("a", ())), tuple(sm.get("b", ()))
            status = ["dart" if sm.get("dart") else ("left free" if sm.get("free") else "held")]
            ratio = sm.get("achieved_ratio")
            if sm.get("free") and ratio is not None and np.isfinite(ratio):
                status[0] += f" (ratio {ratio:.3f})"
            changed = [side for side in (a, b) if side in edited]
            if changed:
                status.append("edited: " + ", ".join(" / ".join(c) for c in changed))
            corners = sorted({side[0] for side in (a, b) if side and side[0] in moved})
            if corners:
                status.append("corner moved on " + ", ".join(corners))
            is_off = off(sm) > SEAM_OFF_MM
            bad += is_off
            mark = lambda side: ("✎ " if side in edited else "") + " / ".join(side)  # noqa: E731
            values = [
                mark(a),
                mark(b),
                f"{sm.get('length_a_mm', nan):.1f}",
                f"{sm.get('length_b_mm', nan):.1f}",
                f"{sm.get('ease', 1.0):.3f}",
                f"{sm.get('mismatch_mm', nan):+.2f}",
                "; ".join(status),
            ]
            for j, text in enumerate(values):
                item = QtWidgets.QTableWidgetItem(text)
                item.setToolTip(text)
                if is_off:
                    item.setBackground(red)
                elif changed or corners:
                    item.setBackground(yellow)
                if j == 5 and is_off:
                    font = item.font()
                    font.setBold(True)
                    item.setFont(font)
                item.setData(QtCore.Qt.UserRole, (a[0] if a else "", b[0] if b else ""))
                self.seams.setItem(i, j, item)
        self.seams.resizeColumnsToContents()
        index = self.tabs.indexOf(self.seams)
        self.tabs.setTabText(index, f"Seams ({bad} off > {SEAM_OFF_MM:g} mm)" if bad else "Seams")
        self.seams_off = bad


def _metric_text(column: str, value) -> str:
    """A metric as a pattern maker reads it: mm and degrees to 0.01, D to 4 decimals, shares in %."""
    if not isinstance(value, float):
        return str(value)
    if value != value:  # NaN: not measured for this row
        return "–"
    if column.endswith("mm") or column.endswith("°"):
        return f"{value:.2f}"
    if column.endswith("%"):
        return f"{100 * value:.1f} %"
    if column == "D":
        return f"{value:.4f}"
    return f"{value:.4g}"

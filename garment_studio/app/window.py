"""The main window: 3D view | 2D pattern in a splitter, the control dock, menus and workers."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import textwrap
import time
from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui, QtWidgets

from garment_studio import __version__
from garment_studio.app import core_bridge as core
from garment_studio.app import project as projfile
from garment_studio.app.canvas import PatternCanvas
from garment_studio.app.controls import SEAM_OFF_MM, FlattenPanel, MetricsPanel, QAPanel, SegmentationPanel
from garment_studio.app.procworker import HEARTBEAT
from garment_studio.app.session import Session
from garment_studio.app.view3d import MeshView, picking_structures
from garment_studio.app.workers import JobRunner
from garment_studio.resources import ICONS

ORG, APP = "garment-studio", "Garment Studio"
MAX_RECENT = 8
AUTOSAVE_MS = 60_000
# The decimation dialog suggests half the faces, at most this many (well under the
# flattening's 500k limit; a 300k-face garment flattens in about 40 s).
DECIMATE_DEFAULT = 200_000
FRAME_MS = 250  # redraw the pattern at most 4 times a second while a solve streams frames (a repaint costs ~30 ms)


def settings_store() -> QtCore.QSettings:
    return QtCore.QSettings(ORG, APP)


def autosave_dir() -> Path:
    base = QtCore.QStandardPaths.writableLocation(QtCore.QStandardPaths.AppDataLocation) or str(
        Path.home() / ".garment-studio"
    )
    path = Path(base) / "autosave"
    path.mkdir(parents=True, exist_ok=True)
    return path


class Dialogs:
    """Every question and error goes through here, so tests and screenshot mode can answer without a modal."""

    def __init__(self, window: QtWidgets.QWidget, interactive: bool = True):
        self.window = window
        self.interactive = interactive
        self.log: list[tuple[str, str]] = []
        self.answers: dict[str, str] = {}

    def error(self, title: str, text: str, details: str | None = None) -> None:
        self.log.append((title, text))
        if not self.interactive:
            return
        box = QtWidgets.QMessageBox(QtWidgets.QMessageBox.Warning, title, text, QtWidgets.QMessageBox.Ok, self.window)
        if details:
            box.setDetailedText(details)
        box.exec()

    def ask_save(self) -> str:
        """'save', 'discard' or 'cancel'."""
        if not self.interactive:
            return self.answers.get("save", "discard")
        answer = QtWidgets.QMessageBox.question(
            self.window, "Unsaved changes", "The session has unsaved changes. Save them to a project first?",
            QtWidgets.QMessageBox.Save | QtWidgets.QMessageBox.Discard | QtWidgets.QMessageBox.Cancel,
        )  # fmt: skip
        return {QtWidgets.QMessageBox.Save: "save", QtWidgets.QMessageBox.Discard: "discard"}.get(answer, "cancel")

    def ask_decimation(self, n_faces: int, default_path: Path) -> tuple[int, Path] | None:
        """(faces to keep, where to write the copy), or None when the user cancels."""
        if not self.interactive:
            answer = self.answers.get("decimate")
            return None if answer is None else (int(answer[0]), Path(answer[1]))
        default = min(max(n_faces // 2, 1000), DECIMATE_DEFAULT)
        target, ok = QtWidgets.QInputDialog.getInt(
            self.window, "Decimate mesh",
            f"The mesh has {n_faces:,} faces. Faces to keep (segmentation works up to 4M,\n"
            "flattening up to 500k; a pattern needs far fewer):",
            default, 100, max(n_faces - 1, 100), 1000,
        )  # fmt: skip
        if not ok:
            return None
        stem = re.sub(r"(_\d+f)+$", "", default_path.stem)  # a copy of a copy is not named x_4000f_2000f
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self.window, "Save the decimated mesh", str(default_path.with_name(f"{stem}_{target}f.obj")),
            "OBJ mesh (*.obj)",
        )  # fmt: skip
        return (target, Path(path)) if path else None

    def ask_recover(self, paths) -> bool:
        if not self.interactive:
            return self.answers.get("recover", "no") == "yes"
        answer = QtWidgets.QMessageBox.question(
            self.window, "Recover session",
            "Garment Studio did not close cleanly last time. Recover the autosaved session?",
        )  # fmt: skip
        return answer == QtWidgets.QMessageBox.Yes


class MainWindow(QtWidgets.QMainWindow):
    loaded = QtCore.Signal()  # a garment or project finished loading
    segmentation_done = QtCore.Signal()
    flatten_done = QtCore.Signal()

    def __init__(self, interactive: bool = True, autosave: bool = True):
        super().__init__()
        self.setWindowTitle(APP)
        self.setAcceptDrops(True)
        # Bundled builds carry the icon in resources/icons/; a source checkout has the original in packaging/icons/.
        for icon in (ICONS / "garment-studio.svg", ICONS.parent.parent / "packaging" / "icons" / "garment-studio.svg"):
            if icon.is_file():
                self.setWindowIcon(QtGui.QIcon(str(icon)))
                break
        self.dialogs = Dialogs(self, interactive)
        self.session = Session(self)
        self.caps = core.capabilities()
        self.outlines: dict = {}
        self._pending_frame = None
        self._last_stroke_label = 0
        self._restore_uvs: dict | None = None
        self._recovering: Path | None = None  # the crashed session's autosave being opened
        # Segmentation and flattening run in a lower-priority worker process (see procworker).
        from garment_studio.app.procworker import WorkerProcess

        self.worker = WorkerProcess()
        self.worker.start()
        self._garment_serial = 0
        self._seg_serial = 0
        self._psg_serial = 0
        self._remote_outlines = None
        # Warm re-solve after a weight change: measured on the demo shirt with the current
        # solver, 0.16 s against 0.42 s cold, with the same D (0.00730 both).
        self.warm_start = True
        self._flatten_after_psg = False
        self._outlines_seg = None

        # ---------------------------------------------------------- views
        self.view3d = MeshView()
        self.canvas = PatternCanvas()
        self.splitter = QtWidgets.QSplitter(QtCore.Qt.Horizontal)
        self.splitter.addWidget(self.view3d)
        self.splitter.addWidget(self.canvas)
        self.splitter.setSizes([600, 600])
        self.setCentralWidget(self.splitter)

        # ---------------------------------------------------------- dock
        self.seg_panel = SegmentationPanel()
        self.qa_panel = QAPanel(self.session.undo_stack)
        self.flat_panel = FlattenPanel()
        self.metrics_panel = MetricsPanel()
        holder = QtWidgets.QWidget()
        column = QtWidgets.QVBoxLayout(holder)
        for w in (self.seg_panel, self.qa_panel, self.flat_panel):
            column.addWidget(w)
        column.addStretch(1)
        scroll = QtWidgets.QScrollArea()
        scroll.setWidget(holder)
        scroll.setWidgetResizable(True)
        scroll.setMinimumWidth(330)
        self.dock = QtWidgets.QDockWidget("Controls", self)
        self.dock.setObjectName("controls")
        self.dock.setWidget(scroll)
        self.addDockWidget(QtCore.Qt.RightDockWidgetArea, self.dock)
        self.metrics_dock = QtWidgets.QDockWidget("Metrics", self)
        self.metrics_dock.setObjectName("metrics")
        self.metrics_dock.setWidget(self.metrics_panel)
        self.addDockWidget(QtCore.Qt.BottomDockWidgetArea, self.metrics_dock)
        self.resizeDocks([self.metrics_dock], [190], QtCore.Qt.Vertical)

        # ---------------------------------------------------------- status
        self.status_label = QtWidgets.QLabel("Ready")
        self.progress = QtWidgets.QProgressBar()
        self.progress.setMaximumWidth(220)
        self.progress.setVisible(False)
        self.cancel_button = QtWidgets.QPushButton("Cancel")
        self.cancel_button.setToolTip("Cancel the running job (Esc)")
        self.cancel_button.setVisible(False)
        self.cancel_button.clicked.connect(self.cancel_jobs)
        # Notes on the segmentation stay in the status bar after later messages replace the text.
        self.seg_notes_button = QtWidgets.QToolButton()
        self.seg_notes_button.setAutoRaise(True)
        self.seg_notes_button.setStyleSheet("QToolButton { color: #8a4b00; }")
        self.seg_notes_button.setVisible(False)
        self.seg_notes_button.clicked.connect(self._show_seg_notes)
        self.seg_warnings: list[str] = []
        self.statusBar().addWidget(self.status_label, 1)
        self.statusBar().addPermanentWidget(self.seg_notes_button)
        self.statusBar().addPermanentWidget(self.progress)
        self.statusBar().addPermanentWidget(self.cancel_button)

        # ---------------------------------------------------------- workers
        self.load_runner = JobRunner("load", 0, self)
        self.seg_runner = JobRunner("segmentation", 0, self)
        self.psg_runner = JobRunner("template match", 0, self)
        self.flat_runner = JobRunner("flatten", 150, self)
        self.psg_runner.finished.connect(self._on_psg_done)
        self.psg_runner.failed.connect(lambda m, d: self.session.set_psg(None, f"Template match failed: {m}"))
        self.load_runner.progress.connect(self._set_progress)
        self.load_runner.finished.connect(self._on_loaded)
        self._load_failure = "Could not open the file"  # or "Could not decimate the mesh"
        self.load_runner.failed.connect(lambda m, d: self._job_failed(self._load_failure, m, d))
        self.seg_runner.progress.connect(self._on_seg_progress)
        self.seg_runner.finished.connect(self._on_seg_done)
        self.seg_runner.failed.connect(lambda m, d: self._job_failed("Segmentation failed", m, d))
        self.flat_runner.progress.connect(self._on_flat_progress)
        self.flat_runner.finished.connect(self._on_flat_done)
        self.flat_runner.failed.connect(self._flatten_failed)
        self.runners = (self.load_runner, self.seg_runner, self.psg_runner, self.flat_runner)
        for runner in self.runners:
            runner.busy.connect(self._update_busy)
        self._frame_timer = QtCore.QTimer(self)
        self._frame_timer.setSingleShot(True)
        self._frame_timer.setInterval(FRAME_MS)
        self._frame_timer.timeout.connect(self._draw_pending_frame)
        self._psg_timer = QtCore.QTimer(self)
        self._psg_timer.setSingleShot(True)
        self._psg_timer.setInterval(300)
        self._psg_timer.timeout.connect(self._labels_settled)

        # ---------------------------------------------------------- wiring
        s = self.session
        s.garment_changed.connect(self._on_garment_changed)
        s.labels_changed.connect(self._on_labels_changed)
        s.segmentation_changed.connect(self._on_segmentation_changed)
        s.psg_changed.connect(self._on_psg_changed)
        s.pattern_changed.connect(self._on_pattern_changed)
        s.selection_changed.connect(self._on_selection_changed)
        s.face_selection_changed.connect(self.view3d.set_highlight_faces)
        s.dirty_changed.connect(lambda _d: self._update_title())
        self.view3d.face_clicked.connect(lambda f: s.select_panel(s.panel_of_face(f)))
        self.view3d.stroke.connect(self._on_stroke)
        self.canvas.panel_clicked.connect(s.select_panel)
        self.canvas.segment_kind_requested.connect(self.change_segment_kind)
        self.canvas.corner_dragged.connect(self.drag_corner)
        self.canvas.split_requested.connect(self.split_segment)
        self.canvas.merge_requested.connect(self.merge_segments)
        self.canvas.release_pins_requested.connect(self.release_pins)
        s.pattern_edited.connect(self._on_pattern_edited)
        self.canvas.measured.connect(lambda mm: self.status(f"Measured {mm:.1f} mm (Shift + drag on the pattern)"))
        self.seg_panel.run_requested.connect(self.run_segmentation)
        self.seg_panel.refine_requested.connect(self.run_refine)
        self.seg_panel.absorb_requested.connect(self.absorb_small_pieces)
        self.qa_panel.tool_changed.connect(self.view3d.set_tool)
        self.qa_panel.radius_changed.connect(lambda r: setattr(self.view3d, "brush_radius", r))
        self.qa_panel.label_changed.connect(self._on_brush_label)
        self.qa_panel.problem_selected.connect(self._on_problem_selected)
        self.metrics_panel.seam_selected.connect(self._on_seam_selected)
        self.flat_panel.settings_changed.connect(self._on_settings_changed)
        self.flat_panel.flatten_requested.connect(lambda: self.run_flatten(debounce=False))

        self._build_actions()
        self.seg_panel.type_combo.addItems(core.garment_types())
        self.seg_panel.set_capability(self.caps["segmentation"], self.caps["refine"])
        self.flat_panel.set_capability(self.caps["flatten"])
        self.metrics_panel.set_capability(self.caps["metrics"])
        self.resize(1500, 900)
        self._restore_geometry()

        self._autosave_path = autosave_dir() / f"autosave-{os.getpid()}{projfile.SUFFIX}" if autosave else None
        self._autosave_timer = QtCore.QTimer(self)
        self._autosave_timer.setInterval(AUTOSAVE_MS)
        self._autosave_timer.timeout.connect(self.autosave)
        if autosave:
            self._autosave_timer.start()
        self._update_title()

    # ================================================================ actions
    def _action(self, text, slot, shortcut=None, tip=None, menu=None, toolbar=None, icon=None) -> QtGui.QAction:
        action = QtGui.QAction(text, self)
        if shortcut:
            action.setShortcut(QtGui.QKeySequence(shortcut))
        if tip:
            action.setStatusTip(tip)
            action.setToolTip(tip)
        if icon is not None:
            action.setIcon(self.style().standardIcon(icon))
        action.triggered.connect(slot)
        if menu is not None:
            menu.addAction(action)
        if toolbar is not None:
            toolbar.addAction(action)
        return action

    def _build_actions(self) -> None:
        bar = self.menuBar()
        tools = self.addToolBar("Main")
        tools.setObjectName("main_toolbar")
        sp = QtWidgets.QStyle.StandardPixmap
        m = bar.addMenu("&File")
        self.open_action = self._action(
            "&Open…",
            self.open_dialog,
            QtGui.QKeySequence.Open,
            "Open a garment mesh or project",
            m,
            tools,
            sp.SP_DialogOpenButton,
        )
        self.recent_menu = m.addMenu("Open &recent")
        self._action("Open &demo garment", self.open_demo, None, "Open the bundled demo garment", m)
        self._action(
            "&Decimate mesh…",
            self.decimate_dialog,
            None,
            "Save a copy of the mesh with fewer faces (its labels kept) and open it: for scans and huge exports",
            m,
        )
        m.addSeparator()
        self.save_action = self._action(
            "&Save project",
            self.save,
            QtGui.QKeySequence.Save,
            "Save the session as a project",
            m,
            tools,
            sp.SP_DialogSaveButton,
        )
        self._action("Save project &as…", self.save_as, QtGui.QKeySequence.SaveAs, None, m)
        m.addSeparator()
        self.export_action = self._action(
            "&Export pattern…", self.export_dialog, "Ctrl+E", "Export cutting files", m, tools
        )
        self._action("Export &screenshot…", self.screenshot_dialog, "Ctrl+Shift+S", "Save an image of the window", m)
        m.addSeparator()
        self._action("&Quit", self.close, QtGui.QKeySequence.Quit, None, m)
        m = bar.addMenu("&Edit")
        undo = self.session.undo_stack.createUndoAction(self, "&Undo")
        undo.setShortcut(QtGui.QKeySequence.Undo)
        redo = self.session.undo_stack.createRedoAction(self, "&Redo")
        redo.setShortcut(QtGui.QKeySequence.Redo)
        m.addAction(undo)
        m.addAction(redo)
        tools.addAction(undo)
        tools.addAction(redo)
        m = bar.addMenu("&Segmentation")
        self.segment_action = self._action(
            "&Segment garment", self.run_segmentation, "Ctrl+R", "Run the segmentation model", m, tools
        )
        self._action("Re&fine boundaries", self.run_refine, None, "Graph-cut refinement of the current labels", m)
        m = bar.addMenu("&Pattern")
        self.flatten_action = self._action(
            "&Flatten", lambda: self.run_flatten(debounce=False), "Ctrl+L", "Flatten every panel", m, tools
        )
        self._action("Fit &pattern view", self.canvas.fit, "F", "Fit the pattern in view", m)
        self.cancel_action = self._action(
            "&Cancel job", self.cancel_jobs, "Esc", "Cancel the running job", m, tools, sp.SP_BrowserStop
        )
        m = bar.addMenu("&View")
        for name, key in (("reset", "Home"), ("front", "1"), ("back", "2"), ("left", "3"), ("right", "4")):
            self._action(f"Camera: {name}", lambda _=False, n=name: self.view3d.camera(n), key, None, m)
        m.addSeparator()
        for mode in ("panel", "confidence", "stretch"):
            self._action(f"Colour by {mode}", lambda _=False, md=mode: self.view3d.set_color_mode(md), None, None, m)
        m.addSeparator()
        m.addAction(self.dock.toggleViewAction())
        m.addAction(self.metrics_dock.toggleViewAction())
        m = bar.addMenu("&Help")
        self._action("&About", self.about, None, None, m)
        self._update_recent_menu()

    # ================================================================ files
    def open_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            self, "Open garment or project", self._last_dir(), core.mesh_file_filter()
        )
        if path:
            self.open_path(path)

    def open_demo(self) -> None:
        from garment_studio.resources import demo_garment

        self.open_path(demo_garment())

    def _last_dir(self) -> str:
        recent = self.recent_files()
        return str(Path(recent[0]).parent) if recent else str(Path.home())

    def open_path(self, path, ask: bool = True) -> None:
        """Open a mesh or ``.gsproj`` in a worker; the current session stays until it has loaded."""
        path = Path(path)
        if ask and not self.maybe_save():
            return
        self.cancel_jobs()
        self._psg_timer.stop()
        self._load_failure = "Could not open the file"
        self.status(f"Opening {path.name}…")

        def job(path=path):
            yield core.Progress(None, f"Reading {path.name}")
            state = None
            if path.suffix.lower() == projfile.SUFFIX:
                state = projfile.load_project(path)
                garment = core.load_garment(state.mesh_path)
            else:
                garment = core.load_garment(path)
            yield core.Progress(None, "Building topology")
            # Derived data the views need, computed here rather than on the GUI thread.
            _ = (garment.face_adjacency, garment.face_centroids, garment.face_areas)
            picking_structures(garment)
            return path, garment, state

        self.load_runner.submit(job, debounce=False)

    def decimate_dialog(self) -> None:
        s = self.session
        if s.garment is None:
            self.status("Open a garment first")
            return
        source = Path(s.mesh_path or Path.home() / "garment.obj")
        if not os.access(source.parent, os.W_OK):  # the bundled demo in an installed app
            folders = [Path(p).parent for p in self.recent_files()] + [Path.home()]
            source = next((d for d in folders if os.access(d, os.W_OK)), Path.home()) / source.name
        answer = self.dialogs.ask_decimation(s.garment.n_faces, source)
        if answer is not None:
            self.decimate_to(*answer)

    def decimate_to(self, n_faces: int, path, ask: bool = True) -> None:
        """Write the garment decimated to about ``n_faces`` faces (the current labels moved
        to the nearest face, as OBJ groups) to ``path`` and open that; the current session
        stays until it has loaded, and the original file is never touched."""
        s = self.session
        path = Path(path)
        if path.suffix.lower() != ".obj":
            path = path.with_name(path.name + ".obj")  # the copy is always an OBJ
        if s.garment is None:
            return
        if s.mesh_path is not None and path.resolve() == Path(s.mesh_path).resolve():
            self._job_failed("Could not decimate the mesh", "choose another file than the mesh itself", None)
            return
        if ask and not self.maybe_save():
            return
        garment = s.garment if s.seg is None else s.garment.with_labels(s.seg.labels, s.seg.names)
        self.cancel_jobs()
        self._psg_timer.stop()
        self._load_failure = "Could not decimate the mesh"
        self.status(f"Decimating {garment.n_faces:,} faces to about {n_faces:,}…")

        def job(garment=garment, n_faces=n_faces, path=path):
            yield core.Progress(None, f"Decimating {garment.n_faces:,} faces to about {n_faces:,}")
            with contextlib.closing(core.write_decimated(garment, n_faces, path)) as steps:
                for _ in steps:
                    yield HEARTBEAT  # Esc stops the decimation here (closing the steps kills it)
            yield core.Progress(None, f"Reading {path.name}")
            small = core.load_garment(path)
            _ = (small.face_adjacency, small.face_centroids, small.face_areas)
            picking_structures(small)
            return path, small, None

        self.load_runner.submit(job, debounce=False)

    def _on_loaded(self, result) -> None:
        path, garment, state = result
        try:
            if state is not None:
                self._apply_project(path, garment, state)
            else:
                self.session.set_garment(garment, path)
        except (ValueError, projfile.ProjectError) as exc:
            self._recovering = None
            self._job_failed("Could not open the project", str(exc), None)
            return
        if self._recovering is not None and Path(path) == self._recovering:
            self._finish_recovery(Path(path))
        else:
            self.add_recent(path)
        notes = "; ".join(garment.problems[:2])
        self.status(
            f"Opened {Path(path).name}: {garment.n_faces} faces, {garment.n_vertices} vertices"
            + (f" ({notes})" if notes else "")
        )
        self._update_title()
        self.loaded.emit()

    def _apply_project(self, path, garment, state: projfile.ProjectState) -> None:
        if state.n_faces is not None and state.n_faces != garment.n_faces:
            raise projfile.ProjectError(
                f"the mesh {state.mesh_path} has {garment.n_faces} faces, the project expects {state.n_faces}"
            )
        self.session.set_garment(garment, Path(state.mesh_path))
        # Before the template match of the labels comes back, so it is replayed on it.
        self.session.set_edits(state.psg_edits, state.pins)
        if state.labels is not None:
            seg = core.Segmentation(
                np.asarray(state.labels),
                state.label_names,
                state.confidence,
                None,
                state.label_source,
                notes=state.segmentation_notes,
            )
            self.session.set_segmentation(seg, undoable=False)
        self.session.garment_type = state.garment_type
        self.session.template = state.template
        index = self.seg_panel.type_combo.findText(state.garment_type)
        if index >= 0:
            self.seg_panel.type_combo.setCurrentIndex(index)
        self.flat_panel.show_settings(state.settings)
        self.session.settings = state.settings
        # The saved pattern is shown once the panel outlines are rebuilt (see _on_psg_done).
        self._restore_uvs = (dict(state.uvs), dict(state.panels)) if state.uvs else None
        self.session.project_path = Path(path)
        self.session.mark_clean()

    def project_state(self) -> projfile.ProjectState:
        s = self.session
        frame = s.frame
        return projfile.ProjectState(
            mesh_path=str(s.mesh_path),
            labels=None if s.seg is None else s.seg.labels,
            label_names=() if s.seg is None else s.seg.names,
            confidence=None if s.seg is None else s.seg.confidence,
            label_source="file" if s.seg is None else s.seg.source,
            garment_type=self.seg_panel.type_combo.currentText() or "auto",
            template=s.template,
            settings=s.settings,
            uvs={} if frame is None else dict(frame.uvs),
            n_faces=None if s.garment is None else s.garment.n_faces,
            panels={}
            if frame is None or frame.outlines is None
            else {n: (o.vertex_map, o.faces, o.face_map, o.loops, o.segments) for n, o in frame.outlines.items()},
            psg_edits=s.psg_edits,
            pins=dict(s.pins),
            segmentation_notes=() if s.seg is None else s.seg.notes,
        )

    def save(self) -> bool:
        if self.session.project_path is None:
            return self.save_as()
        return self.save_to(self.session.project_path)

    def save_as(self) -> bool:
        if self.session.garment is None:
            return False
        start = str(self.session.mesh_path.with_suffix(projfile.SUFFIX)) if self.session.mesh_path else ""
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Save project", start, f"Projects (*{projfile.SUFFIX})")
        if not path:
            return False
        if not path.endswith(projfile.SUFFIX):
            path += projfile.SUFFIX
        return self.save_to(path)

    def save_to(self, path) -> bool:
        try:
            projfile.save_project(path, self.project_state())
        except OSError as exc:
            self.dialogs.error("Could not save the project", f"{path}: {exc.strerror or exc}")
            self.status(f"Saving failed: {exc}")
            return False
        self.session.project_path = Path(path)
        self.session.mark_clean()
        self.add_recent(path)
        self.status(f"Saved {Path(path).name}")
        self._update_title()
        return True

    def maybe_save(self) -> bool:
        """Ask about unsaved changes; False when the user cancels."""
        if not self.session.dirty or self.session.garment is None:
            return True
        answer = self.dialogs.ask_save()
        if answer == "save":
            return self.save()
        return answer == "discard"

    def autosave(self) -> None:
        if self._autosave_path is None or not self.session.dirty or self.session.garment is None:
            return
        try:
            projfile.save_project(self._autosave_path, self.project_state())
        except OSError as exc:
            self.status(f"Autosave failed: {exc}")

    def recover_autosave(self) -> bool:
        """Offer the newest autosave left by a session that did not close cleanly."""
        mine = self._autosave_path
        stale = []
        for p in autosave_dir().glob(f"autosave-*{projfile.SUFFIX}"):
            if p == mine:
                continue
            try:
                pid = int(p.stem.split("-")[1])
                os.kill(pid, 0)
                continue  # that session is still running
            except (ValueError, IndexError):
                pass
            except ProcessLookupError:
                pass
            except PermissionError:
                continue
            stale.append(p)
        if not stale:
            return False
        newest = max(stale, key=lambda p: p.stat().st_mtime)
        if self.dialogs.ask_recover(stale):
            # Opening is asynchronous: _on_loaded finishes the recovery (_finish_recovery).
            self._recovering = newest
            self.open_path(newest, ask=False)
            recovered = True
        else:
            recovered = False
        for p in stale:
            if p != newest or not recovered:
                p.unlink(missing_ok=True)
        return recovered

    def _finish_recovery(self, path: Path) -> None:
        """The crashed session's autosave has loaded: it is unsaved work, kept as this session's autosave.

        Without this the session would belong to the dead session's autosave file (Save would write
        there, it would be listed as a recent file) and that file would be offered again at every start.
        """
        self._recovering = None
        self.session.project_path = None
        self.session.mark_dirty()
        self.autosave()
        if self._autosave_path is not None and self._autosave_path.is_file():
            path.unlink(missing_ok=True)

    # --------------------------------------------------------- recent
    def recent_files(self) -> list[str]:
        value = settings_store().value("recent", [])
        if isinstance(value, str):
            value = [value]
        return [str(v) for v in (value or [])]

    def add_recent(self, path) -> None:
        path = str(Path(path).resolve())
        recent = [p for p in self.recent_files() if p != path]
        settings_store().setValue("recent", [path, *recent][:MAX_RECENT])
        self._update_recent_menu()

    def _update_recent_menu(self) -> None:
        self.recent_menu.clear()
        recent = self.recent_files()
        for i, path in enumerate(recent):
            action = self.recent_menu.addAction(f"&{i + 1} {Path(path).name}")
            action.setToolTip(path)
            action.triggered.connect(lambda _=False, p=path: self.open_path(p))
        self.recent_menu.setEnabled(bool(recent))

    # --------------------------------------------------------- drag & drop
    def dragEnterEvent(self, event):  # noqa: N802
        if event.mimeData().hasUrls():
            event.acceptProposedAction()

    def dropEvent(self, event):  # noqa: N802
        urls = [u.toLocalFile() for u in event.mimeData().urls() if u.isLocalFile()]
        if urls:
            event.acceptProposedAction()
            self.open_path(urls[0])

    # ================================================================ jobs
    def status(self, text: str) -> None:
        self.status_label.setText(text)

    def _update_busy(self, *_):
        busy = any(r.is_busy() for r in self.runners)
        self.progress.setVisible(busy)
        self.cancel_button.setVisible(busy)
        if not busy:
            self.progress.setRange(0, 100)

    def cancel_jobs(self) -> None:
        was = [r for r in self.runners if r.is_busy()]
        for r in was:
            r.cancel()
        if was:
            self.status("Cancelled " + ", ".join(r.name for r in was) + "; the session is unchanged")
        self._update_busy()

    def _job_failed(self, title: str, message: str, details: str | None) -> None:
        if "decimate the mesh first" in message:  # a mesh too big for the job: the app has the tool
            message += " (File > Decimate mesh…)"
        self.status(f"{title}: {message}")
        self.dialogs.error(title, f"{message}\n\nThe session is unchanged.", details)
        self._update_busy()

    def _flatten_failed(self, message: str, details: str | None) -> None:
        self._job_failed("Flattening failed", message, details)
        if self.session.frame is None:  # no pattern to keep showing: say why there is none
            self.canvas.set_message("Flattening failed:\n" + textwrap.fill(message, 60))

    def _set_progress(self, progress: core.Progress) -> None:
        self.progress.setVisible(True)
        if progress.fraction is None:
            self.progress.setRange(0, 0)
        else:
            self.progress.setRange(0, 100)
            self.progress.setValue(int(round(100 * progress.fraction)))
        self.status(progress.message)

    # ---------------------------------------------------- segmentation
    def run_segmentation(self) -> None:
        if self.session.garment is None:
            return
        reason = self.caps["segmentation"]
        if reason:
            self.status(f"Segmentation is not available yet: {reason}")
            return
        garment, gkey, worker = self.session.garment, self._garment_serial, self.worker
        gtype = self.seg_panel.type_combo.currentText() or "auto"
        self.seg_runner.submit(
            lambda: worker.run("garment_studio.app.jobs:segment_job", (gtype,), garment, gkey), debounce=False
        )
        self.status("Segmenting…")

    def _on_seg_progress(self, item) -> None:
        self._set_progress(item)

    def _on_seg_done(self, seg: core.Segmentation) -> None:
        self.session.set_segmentation(seg)
        share = "" if seg.confidence is None else f", mean confidence {float(np.mean(seg.confidence)):.2f}"
        first = f". {self.seg_warnings[0]}" if self.seg_warnings else ""
        self.status(f"Segmented into {len(set(seg.labels.tolist()) - {-1})} panels{share}{first}")
        if seg.confidence is not None:
            # A new actor with a colour map and bar: its own event-loop turn.
            QtCore.QTimer.singleShot(0, lambda: self.view3d.set_color_mode("confidence"))
        self.segmentation_done.emit()

    def run_refine(self) -> None:
        s = self.session
        if s.garment is None or s.seg is None:
            return
        if self.caps["refine"]:
            self.status(f"Refinement is not available yet: {self.caps['refine']}")
            return
        garment, seg = s.garment, s.seg

        def job():
            yield core.Progress(None, "Refining boundaries")
            return core.refine(garment, seg)

        self.seg_runner.submit(job, debounce=False)

    # --------------------------------------------------------- labels
    def _on_brush_label(self, index: int) -> None:
        self._last_stroke_label = index
        if self.session.seg is not None and index < len(self.session.seg.names):
            from garment_studio.app.palette import panel_rgb

            self.view3d.brush_rgb = panel_rgb(self.session.seg.names)[index]

    def _on_stroke(self, faces, fill: bool) -> None:
        s = self.session
        if s.seg is None:
            self.status("Segment the garment first: there are no panels to paint")
            return
        label = self.qa_panel.label_combo.currentIndex()
        if label < 0:
            return
        name = s.seg.names[label]
        if s.relabel(faces, label, "Fill region" if fill else "Paint"):
            self.status(f"{'Filled' if fill else 'Painted'} {len(faces)} faces as {name}")

    def _on_garment_changed(self) -> None:
        self._garment_serial += 1
        g = self.session.garment
        self.view3d.set_garment(g)
        self.canvas.set_geometry(g, {}, None)
        self.canvas.set_message("Segment the garment, then flatten" if g is not None else "Open a garment to start")

    def _on_segmentation_changed(self) -> None:
        seg = self.session.seg
        self.qa_panel.set_labels(() if seg is None else seg.names)
        if seg is None:
            text = "No labels: run segmentation"
        elif seg.source == "file":
            text = f"Labels from the file ({len(seg.names)} panels); not a model result"
        elif seg.source == "project":
            text = "Labels from the project"
        else:
            text = f"Model segmentation ({seg.garment_type or 'auto'})"
        self.seg_panel.source_label.setText(text)
        self._update_seg_warnings()

    def _update_seg_warnings(self) -> None:
        """The model's notes and suspiciously small pieces: in the dock and behind a status-bar button."""
        s = self.session
        self.seg_warnings = core.segmentation_warnings(s.garment, s.seg)
        small = core.small_pieces(s.garment, s.seg)
        self.seg_panel.set_warnings(self.seg_warnings, len(small))
        self.canvas.suspect = {s.seg.names[k] for k in small}
        n = len(self.seg_warnings)
        self.seg_notes_button.setVisible(n > 0)
        self.seg_notes_button.setText(f"⚠ {n} note{'s' if n != 1 else ''} on the segmentation")
        self.seg_notes_button.setToolTip("\n\n".join(self.seg_warnings))

    def absorb_small_pieces(self) -> int:
        """Paint every very small piece into the piece it shares the longest border with; one undo step.

        The model leaves slivers (cuffs at the sleeve ends) that are not pieces
        of the garment; this is the brush work a pattern maker would do by hand.
        Returns the number of pieces painted away.
        """
        s = self.session
        done, names = 0, []
        if not any(core.neighbour_label(s.garment, s.seg, k) is not None for k in core.small_pieces(s.garment, s.seg)):
            self.status("No small piece has a neighbour to paint it into")
            return 0
        s.undo_stack.beginMacro("Paint small pieces into their neighbours")
        try:
            # Smallest first, against the labels as they are after each one (a sliver next to a sliver).
            for _ in range(len(core.small_pieces(s.garment, s.seg))):
                pieces = core.small_pieces(s.garment, s.seg)
                target = next(
                    ((k, t) for k in pieces if (t := core.neighbour_label(s.garment, s.seg, k)) is not None), None
                )
                if target is None:
                    break
                label, into = target
                faces = np.flatnonzero(s.seg.labels == label)
                names.append(f"{s.seg.names[label]} into {s.seg.names[into]}")
                s.relabel(faces, into, f"Paint {s.seg.names[label]} into {s.seg.names[into]}")
                done += 1
        finally:
            s.undo_stack.endMacro()
        self.status("Painted " + "; ".join(names))
        return done

    def _show_seg_notes(self) -> None:
        self.dock.show()
        self.dock.raise_()
        self.dock.widget().ensureWidgetVisible(self.seg_panel)
        if self.seg_warnings:
            self.status(self.seg_warnings[0])

    def _on_labels_changed(self, faces) -> None:
        seg = self.session.seg
        g = self.session.garment
        if g is None:
            return
        self.view3d.set_labels(
            None if seg is None else seg.labels,
            () if seg is None else seg.names,
            None if seg is None else seg.confidence,
        )
        self._seg_serial += 1
        # A running flatten or template match is for the old labels: drop it.
        for runner in (self.flat_runner, self.psg_runner):
            if runner.is_busy():
                runner.cancel()
        self._pending_frame = None
        self.outlines = {}
        self.canvas.set_geometry(g, {}, None)
        if faces is not None:
            self._update_seg_warnings()  # a brush stroke may have painted a stray piece away
        if seg is not None:
            self._psg_timer.start()

    def _labels_settled(self) -> None:
        """Labels stopped changing: match the template in a worker, then re-flatten when live."""
        s = self.session
        if s.garment is None or s.seg is None:
            return
        garment, seg, template = s.garment, s.seg, s.template
        no_psg = self.caps["psg"] and self.caps["psg_fallback"]

        def job():
            yield core.Progress(None, "Panel outlines")
            outlines = core.panel_outlines(garment, seg)
            if no_psg:
                return seg, outlines, None, f"Not available yet: {self.caps['psg']}"
            yield core.Progress(None, "Matching the template")
            return (seg, outlines, *core.pattern_graph(garment, seg, template))

        self.psg_runner.submit(job, debounce=False)

    def _on_psg_done(self, result) -> None:
        seg, outlines, psg, note = result
        if seg is not self.session.seg:
            return  # built for labels that have changed since
        self.outlines = outlines
        self._outlines_seg = seg
        self._psg_serial += 1
        # The session replays its 2D edits on the new match; the canvas draws the edited graph.
        self.session.set_psg(psg, note)
        psg = self.session.psg
        self.canvas.set_geometry(
            self.session.garment, outlines, psg, self.session.seg.names if self.session.seg else None
        )
        if self._restore_uvs is not None:
            saved, geometry = self._restore_uvs
            seg = self.session.seg
            restored = dict(outlines)
            for name, (vmap, faces, fmap, loops, segments) in geometry.items():
                if seg is not None and name in seg.names:
                    restored[name] = core.PanelOutline(
                        name, seg.names.index(name), vmap, faces, fmap, tuple(loops), segments
                    )
            uvs = {n: uv for n, uv in saved.items() if n in restored and len(uv) == len(restored[n].vertex_map)}
            outlines = {n: restored[n] for n in uvs}
            self._restore_uvs = None
            dirty = self.session.dirty
            labels = getattr(psg, "labels", None)
            labels = labels if labels is not None else (seg.labels if seg is not None else None)
            if not self.session.settings.toggle["true_seams"]:
                labels = None  # flattened as labelled: measure on the garment as it is
            self.session.set_frame(core.finished_frame(self.session.garment, outlines, uvs, labels))
            if not dirty:
                self.session.mark_clean()
            return
        if psg is not None and not psg.problems:
            self.status(f"Pattern graph: {len(psg.panels)} panels" + (f" ({note})" if note else ""))
        # A finished pattern of these very labels (restored from a project) needs no re-solve.
        current = self.session.frame is not None and self.session.frame.final
        if (
            (self.flat_panel.live_check.isChecked() or self._flatten_after_psg)
            and self.caps["flatten"] is None
            and not current
        ):
            self._flatten_after_psg = False
            self.run_flatten(debounce=True)

    # ------------------------------------------------------ 2D edits
    def _segment_edit(self, edit: dict) -> bool:
        """Push a segment edit (kind, split, merge) when it applies; else say why in the status bar."""
        from garment_studio.flatten.edits import apply_edit, describe

        s = self.session
        if s.psg is None:
            return False
        try:
            apply_edit(s.psg, edit)
        except (KeyError, ValueError) as exc:
            self.status(f"{describe(edit)}: {str(exc).strip(chr(34) + chr(39))}")
            return False
        s.edit(describe(edit), edit)
        return True

    def change_segment_kind(self, panel: str, segment: str, kind: str) -> bool:
        """Edit in 2D: make a segment straight or curved; undoable, and the pattern re-solves with it."""
        return self._segment_edit({"op": "kind", "panel": panel, "segment": segment, "kind": kind})

    def split_segment(self, panel: str, segment: str, vertex: int) -> bool:
        """Edit in 2D: split a segment at one of its boundary vertices (a new corner); undoable, re-solves."""
        return self._segment_edit({"op": "split", "panel": panel, "segment": segment, "vertex": int(vertex)})

    def merge_segments(self, panel: str, a: str, b: str) -> bool:
        """Edit in 2D: merge two neighbouring segments of a panel; undoable, re-solves."""
        return self._segment_edit({"op": "merge", "panel": panel, "segments": [a, b]})

    def drag_corner(self, name: str, vertex: int, u: float, v: float) -> bool:
        """Edit in 2D: corner ``vertex`` of panel ``name`` moves to (u, v) mm and is pinned there.

        The panel's other corners are pinned where they are drawn now, so the drag
        moves this corner against the rest of the piece; undoable, re-solves.
        """
        from garment_studio.flatten.edits import corners, pins_after_drag

        s = self.session
        frame = s.frame
        pname = core.psg_panel_names(s.psg, self.outlines).get(name)
        if pname is None or frame is None or name not in frame.uvs or name not in self.outlines:
            self.status(f"Flatten {name} before moving its corners")
            return False
        vmap = self.outlines[name].vertex_map
        # A dart's mouth has a copy either side; the corner drawn is the first (see pin_unknowns).
        local = {}
        for i, g in enumerate(vmap):
            local.setdefault(int(g), i)
        corner_uv = {c: frame.uvs[name][local[c]] for c in corners(s.psg, pname) if c in local}
        if int(vertex) not in local:
            return False
        pins = pins_after_drag(s.pins, corner_uv, pname, int(vertex), (u, v))
        s.edit(f"Move a corner of {pname}", pins=pins)
        return True

    def release_pins(self, panel: str) -> None:
        s = self.session
        if any(p == panel for p, _ in s.pins):
            s.edit(f"Release the corners of {panel}", pins={k: uv for k, uv in s.pins.items() if k[0] != panel})

    def _on_pattern_edited(self, graph_changed: bool) -> None:
        """A 2D edit was done or undone: draw the edited segments and pins, then re-flatten with them."""
        s = self.session
        self.canvas.pins = set(s.pins)
        if graph_changed:
            self._psg_serial += 1  # the worker prepares the flattening again with the edited graph
            self.canvas.set_geometry(s.garment, self.outlines, s.psg, s.seg.names if s.seg else None, keep_layout=True)
        self.canvas.set_frame(s.frame)
        if self.caps["flatten"] is None:
            self.run_flatten(debounce=False)

    def _on_psg_changed(self) -> None:
        s = self.session
        psg = s.psg
        self.qa_panel.set_problems(() if psg is None else psg.problems, s.psg_error)
        self.canvas.psg = psg
        self.canvas.pins = set(s.pins)
        if s.psg_notes:
            self.status("Pattern edits: " + "; ".join(s.psg_notes))

    def _on_problem_selected(self, text: str) -> None:
        s = self.session
        if s.seg is None:
            return
        faces = core.problem_faces(text, s.garment, s.seg, s.psg)
        s.select_faces(faces)
        self.status(f"{len(faces)} faces concern: {text}")

    def _on_seam_selected(self, panel_a: str, panel_b: str) -> None:
        """A seam report row was clicked: select its side A's piece in both views."""
        by_psg = {p: n for n, p in core.psg_panel_names(self.session.psg, self.outlines).items()}
        name = by_psg.get(panel_a)
        if name is not None:
            self.session.select_panel(name)
            self.status(f"Seam between {panel_a} and {panel_b}: {panel_a} selected")

    def _on_selection_changed(self, name) -> None:
        seg = self.session.seg
        label = None if (name is None or seg is None or name not in seg.names) else seg.names.index(name)
        self.view3d.set_selected_label(label)
        self.canvas.set_selected(name)
        if name:
            self.status(f"Panel {name}")

    # --------------------------------------------------------- flatten
    def _on_settings_changed(self, settings: core.FlattenSettings) -> None:
        self.session.set_settings(settings)
        if self.flat_panel.live_check.isChecked() and self.session.seg is not None and self.caps["flatten"] is None:
            self.run_flatten(debounce=True)

    def run_flatten(self, debounce: bool = False) -> None:
        s = self.session
        if s.garment is None or s.seg is None:
            self.status("Nothing to flatten: segment the garment first")
            return
        if self.caps["flatten"]:
            self.status(f"Flattening is not available yet: {self.caps['flatten']}")
            return
        if not self.outlines or self._outlines_seg is not s.seg or self._psg_timer.isActive():
            self._flatten_after_psg = True  # the outlines and PSG of the current labels come first
            return
        garment, seg, psg, settings, warm = s.garment, s.seg, s.psg, s.settings, self.warm_start
        key, gkey, worker, pins = (self._seg_serial, self._psg_serial), self._garment_serial, self.worker, dict(s.pins)
        self.flat_runner.submit(
            lambda: worker.run(
                "garment_studio.app.jobs:flatten_job", (key, seg, psg, settings, warm, pins), garment, gkey
            ),
            debounce=debounce,
        )

    def _with_outlines(self, frame):
        """The worker sends a panel's outlines once per preparation; re-attach them to later frames."""
        if frame is None:
            return None
        if frame.outlines is None:
            return dataclasses.replace(frame, outlines=self._remote_outlines)
        self._remote_outlines = frame.outlines
        return frame

    def _on_flat_progress(self, item) -> None:
        if isinstance(item, core.FlattenFrame):
            item = self._with_outlines(item)
            self._pending_frame = item
            if not self._frame_timer.isActive():
                self._frame_timer.start()
        else:
            self._set_progress(item)

    def _draw_pending_frame(self) -> None:
        frame, self._pending_frame = self._pending_frame, None
        if frame is not None:
            self.session.set_frame(frame)
            self.status(
                f"Flattening: iteration {frame.iteration}"
                + ("" if frame.energy is None else f", energy {frame.energy:.4g}")
            )

    def _on_flat_done(self, frame) -> None:
        if frame is None:
            return
        frame = self._with_outlines(frame)
        self._frame_timer.stop()
        self._pending_frame = None
        self.session.set_frame(frame)
        self.session.mark_dirty()
        truing = (frame.metrics or {}).get("truing") or {}
        trued = (
            f"; seams trued ({truing['vertices_moved']} boundary vertices moved, at most {truing['max_move_mm']:.1f} mm)"
            if truing.get("vertices_moved")
            else ""
        )
        self.status("Flattened" + ("" if frame.energy is None else f": energy {frame.energy:.4g}") + trued)
        self.flatten_done.emit()

    def _on_pattern_changed(self) -> None:
        frame = self.session.frame
        if frame is not None and frame.outlines is not None and frame.outlines is not self.canvas.outlines:
            # The solver's panels (it may leave out stray islands) define what is drawn.
            self.outlines = frame.outlines
            names = self.session.seg.names if self.session.seg else None
            old = self.canvas.outlines
            same = set(old) == set(frame.outlines) and all(
                len(old[n].vertex_map) == len(o.vertex_map) for n, o in frame.outlines.items()
            )
            self.canvas.set_geometry(self.session.garment, frame.outlines, self.session.psg, names, keep_layout=same)
        self.canvas.set_frame(frame)
        if frame is not None and frame.final:
            # Tables, histogram and heat map in the next event-loop turn, so no single turn does it all.
            QtCore.QTimer.singleShot(0, lambda f=frame: self._show_metrics(f))

    def _show_metrics(self, frame) -> None:
        if frame is not self.session.frame:
            return
        if frame.face_stretch is not None:
            self.view3d.set_stretch(frame.face_stretch)
            self.metrics_panel.histogram.set_values(100 * frame.face_stretch, self.session.garment.face_areas)
        if frame.metrics:
            self.metrics_panel.set_metrics(frame.metrics.get("rows", []))
            seams = frame.metrics.get("seams", [])
            s = self.session
            edited = core.edited_segments(s.psg_base, s.psg)
            moved = {panel for panel, _ in s.pins}
            self.metrics_panel.set_seams(seams, edited, moved)
            touched = [
                sm
                for sm in seams
                if ({tuple(sm["a"]), tuple(sm["b"])} & edited or {sm["a"][0], sm["b"][0]} & moved)
                and abs(sm.get("mismatch_mm", 0.0)) > SEAM_OFF_MM
            ]
            if touched:
                worst = max(touched, key=lambda sm: abs(sm["mismatch_mm"]))
                self.status(
                    f"{len(touched)} seam{'s' if len(touched) > 1 else ''} of the edited pieces "
                    f"off by more than {SEAM_OFF_MM:g} mm (worst {' / '.join(worst['a'])} against "
                    f"{' / '.join(worst['b'])}: {worst['mismatch_mm']:+.1f} mm); see Metrics > Seams"
                )
            problems = frame.metrics.get("problems", [])
            if problems:
                self.status("; ".join(problems))

    # ================================================================ export
    def export_dialog(self) -> None:
        if self.caps["export"]:
            self.dialogs.error("Export", f"Export is not available yet: {self.caps['export']}")
            return
        if self.session.frame is None or self.session.frame.pattern is None:
            self.dialogs.error("Export", "There is no finished pattern to export yet: flatten the garment first.")
            return
        from garment_studio.app.export_dialog import ExportDialog

        base = self.session.project_path or self.session.mesh_path or Path.home() / "pattern"
        dialog = ExportDialog(self, Path(base).with_suffix(".dxf"))
        if dialog.exec() == QtWidgets.QDialog.Accepted:
            self.export_to(dialog.path(), **dialog.options())

    def export_to(self, path, **options) -> bool:
        """Export the current pattern; failures are reported and leave the session as it was."""
        try:
            out = core.export(self.session.frame, self.session.garment, path, **options)
        except core.NotAvailable as exc:
            self.dialogs.error("Export", str(exc))
            return False
        except (ValueError, OSError) as exc:  # ExportError is a ValueError
            self.dialogs.error("Export failed", f"{exc}\n\nNothing was written; the session is unchanged.")
            self.status(f"Export failed: {exc}")
            return False
        self.status(f"Exported {Path(out).name}")
        return True

    def screenshot_dialog(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self, "Export screenshot", str(Path.home() / "garment-studio.png"), "PNG images (*.png)"
        )
        if path:
            self.save_screenshot(path)

    def save_screenshot(self, path) -> bool:
        self.view3d.render_now()
        QtWidgets.QApplication.processEvents()
        ok = self.grab().save(str(path))
        if not ok:
            self.dialogs.error("Screenshot", f"Could not write {path}")
        else:
            self.status(f"Saved screenshot {Path(path).name}")
        return ok

    # ================================================================ misc
    def about(self) -> None:
        QtWidgets.QMessageBox.about(
            self, APP, f"<b>{APP}</b> {__version__}<br>From draped 3D garments to sewing patterns."
        )

    def _update_title(self) -> None:
        s = self.session
        name = s.project_path.name if s.project_path else (s.mesh_path.name if s.mesh_path else "")
        self.setWindowTitle(f"{name}{'*' if s.dirty else ''} — {APP}" if name else APP)

    def _restore_geometry(self) -> None:
        store = settings_store()
        geometry = store.value("geometry")
        if geometry is not None:
            self.restoreGeometry(geometry)
        state = store.value("window_state")
        if state is not None:
            self.restoreState(state)

    def closeEvent(self, event):  # noqa: N802
        if not self.maybe_save():
            event.ignore()
            return
        store = settings_store()
        store.setValue("geometry", self.saveGeometry())
        store.setValue("window_state", self.saveState())
        for runner in self.runners:
            runner.shutdown()
        self.worker.stop()
        for timer in (self._autosave_timer, self._frame_timer, self._psg_timer):
            timer.stop()
        if self._autosave_path is not None:
            self._autosave_path.unlink(missing_ok=True)
        self.view3d.close()
        event.accept()

    def wait_idle(self, timeout_s: float = 60.0) -> bool:
        """Process events until no job runs or is about to (screenshot mode, benchmarks, tests)."""
        end = time.monotonic() + timeout_s
        app = QtWidgets.QApplication.instance()
        quiet = 0
        while time.monotonic() < end:
            app.processEvents(QtCore.QEventLoop.AllEvents, 50)
            busy = any(r.is_busy() for r in self.runners) or self._psg_timer.isActive() or self._frame_timer.isActive()
            # Idle twice in a row: a finished job's result may start the next one.
            quiet = 0 if busy else quiet + 1
            if quiet >= 2:
                return True
            time.sleep(0.01)
        return False

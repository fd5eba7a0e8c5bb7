"""The session: one validated model of what the user is working on.

Widgets read from it and change it through its methods; it emits signals
that the views follow.  Label edits go through :class:`RelabelCommand` on
the session's QUndoStack, 2D pattern edits (segment kinds, splits, merges,
dragged corners) through :class:`PatternEditCommand`.

The pattern graph the user sees is the template match of the current labels
(``psg_base``) with the session's segment edits replayed on it
(``psg_edits``, JSON-able dicts, see :mod:`garment_studio.flatten.edits`), so
the edits survive a label change where they still apply and a project stores
them as they are.  Dragged corners are ``pins``: ``{(panel, garment vertex): (u, v) mm}``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6 import QtCore, QtGui

from garment_studio.app import core_bridge as core
from garment_studio.flatten import edits as pattern_edits
from garment_studio.mesh.garment import Garment


class Session(QtCore.QObject):
    garment_changed = QtCore.Signal()
    labels_changed = QtCore.Signal(object)  # (faces,) int64 changed face ids, or None for all
    segmentation_changed = QtCore.Signal()  # names / confidence / source changed
    psg_changed = QtCore.Signal()
    pattern_edited = QtCore.Signal(bool)  # a 2D edit was done or undone; True when the segments changed
    pattern_changed = QtCore.Signal()  # a new flatten frame
    settings_changed = QtCore.Signal()
    selection_changed = QtCore.Signal(object)  # panel name or None
    face_selection_changed = QtCore.Signal(object)  # (faces,) ids or None
    dirty_changed = QtCore.Signal(bool)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.undo_stack = QtGui.QUndoStack(self)
        self.undo_stack.cleanChanged.connect(lambda clean: self._set_dirty(not clean or self._dirty_other))
        self.garment: Garment | None = None
        self.mesh_path: Path | None = None
        self.project_path: Path | None = None
        self.seg: core.Segmentation | None = None
        self.psg = self.psg_base = None
        self.psg_edits: tuple[dict, ...] = ()
        self.psg_notes: list[str] = []  # edits that do not apply to the current match
        self.pins: dict = {}
        self.psg_error: str | None = None
        self.frame: core.FlattenFrame | None = None
        self.settings = core.FlattenSettings()
        self.template: str | None = None
        self.garment_type = "auto"
        self.selected_panel: str | None = None
        self._dirty_other = False
        self.dirty = False

    # ------------------------------------------------------------ state
    def _set_dirty(self, value: bool) -> None:
        if value != self.dirty:
            self.dirty = value
            self.dirty_changed.emit(value)

    def mark_dirty(self) -> None:
        self._dirty_other = True
        self._set_dirty(True)

    def mark_clean(self) -> None:
        self._dirty_other = False
        self.undo_stack.setClean()
        self._set_dirty(False)

    def set_garment(self, garment: Garment, path: Path | None) -> None:
        self.garment = garment
        self.mesh_path = None if path is None else Path(path)
        self.project_path = None
        self.seg = core.file_segmentation(garment)
        self.psg = self.psg_base = None
        self.psg_edits, self.psg_notes, self.pins = (), [], {}
        self.psg_error = None
        self.frame = None
        self.selected_panel = None
        self.undo_stack.clear()
        self.garment_changed.emit()
        self.segmentation_changed.emit()
        self.labels_changed.emit(None)
        self.psg_changed.emit()
        self.pattern_changed.emit()
        self.mark_clean()

    def set_segmentation(self, seg: core.Segmentation, undoable: bool = True) -> None:
        """Replace the labels (a model run or a refinement); undoable as one step."""
        if undoable and self.seg is not None:
            self.undo_stack.push(SegmentationCommand(self, self.seg, seg))
        else:
            self._apply_segmentation(seg)
            self.mark_dirty()

    def _apply_segmentation(self, seg: core.Segmentation) -> None:
        self.seg = seg
        self.psg = self.psg_base = None
        self.psg_error = None
        self.frame = None
        self.segmentation_changed.emit()
        self.labels_changed.emit(None)
        self.psg_changed.emit()
        self.pattern_changed.emit()

    def set_psg(self, psg, error: str | None = None) -> None:
        """A new template match; the session's segment edits are replayed on it."""
        self.psg_base = psg
        self.psg_error = error
        self._replay()
        self.psg_changed.emit()

    def _replay(self) -> None:
        if self.psg_base is None:
            self.psg, self.psg_notes = None, []
        else:
            self.psg, self.psg_notes = pattern_edits.apply_edits(self.psg_base, self.psg_edits)

    def set_edits(self, psg_edits, pins) -> bool:
        """Install segment edits and pins (an undo step's state); True when the graph changed."""
        psg_edits = tuple(psg_edits)
        changed = psg_edits != self.psg_edits
        self.psg_edits, self.pins = psg_edits, dict(pins)
        if changed:
            self._replay()
            self.psg_changed.emit()
        return changed

    def edit(self, text: str, psg_edit: dict | None = None, pins: dict | None = None) -> None:
        """Push one 2D edit: a segment edit appended to the history and/or new pins."""
        old = (self.psg_edits, dict(self.pins))
        new = (self.psg_edits + ((dict(psg_edit),) if psg_edit else ()), dict(self.pins if pins is None else pins))
        self.undo_stack.push(PatternEditCommand(self, old, new, text))

    def set_frame(self, frame: core.FlattenFrame | None) -> None:
        self.frame = frame
        self.pattern_changed.emit()

    def set_settings(self, settings: core.FlattenSettings) -> None:
        if settings != self.settings:
            self.settings = settings
            self.mark_dirty()
            self.settings_changed.emit()

    def select_panel(self, name: str | None) -> None:
        if name != self.selected_panel:
            self.selected_panel = name
            self.selection_changed.emit(name)

    def select_faces(self, faces) -> None:
        self.face_selection_changed.emit(None if faces is None else np.asarray(faces, dtype=np.int64))

    def panel_of_face(self, face: int) -> str | None:
        if self.seg is None or face < 0 or face >= len(self.seg.labels):
            return None
        label = int(self.seg.labels[face])
        return self.seg.names[label] if 0 <= label < len(self.seg.names) else None

    # ---------------------------------------------------------- labels
    def relabel(self, faces, label: int, text: str = "Paint faces") -> bool:
        """Reassign ``faces`` to ``label`` as one undo step; False when nothing changes."""
        if self.seg is None:
            return False
        faces = np.unique(np.asarray(faces, dtype=np.int64))
        if not (0 <= label < len(self.seg.names)):
            raise ValueError(f"The parameter `label` must index the template's panels, got {label}")
        faces = faces[self.seg.labels[faces] != label]
        if len(faces) == 0:
            return False
        self.undo_stack.push(RelabelCommand(self, faces, self.seg.labels[faces].copy(), label, text))
        return True

    def _write_labels(self, faces: np.ndarray, values) -> None:
        labels = self.seg.labels.copy()
        labels[faces] = values
        labels.setflags(write=False)
        s = self.seg
        self.seg = core.Segmentation(labels, s.names, s.confidence, s.garment_type, s.source, s.probabilities, s.notes)
        self.psg = self.psg_base = None
        self.psg_error = None
        self.frame = None  # the pattern no longer matches the labels
        self.labels_changed.emit(faces)
        self.psg_changed.emit()
        self.pattern_changed.emit()


class RelabelCommand(QtGui.QUndoCommand):
    def __init__(self, session: Session, faces: np.ndarray, old: np.ndarray, new: int, text: str):
        super().__init__(f"{text} ({len(faces)} faces)")
        self.session, self.faces, self.old, self.new = session, faces, old, int(new)

    def redo(self) -> None:
        self.session._write_labels(self.faces, self.new)

    def undo(self) -> None:
        self.session._write_labels(self.faces, self.old)


class SegmentationCommand(QtGui.QUndoCommand):
    def __init__(self, session: Session, old: core.Segmentation, new: core.Segmentation):
        super().__init__("Segmentation" if new.source == "model" else "Replace labels")
        self.session, self.old, self.new = session, old, new

    def redo(self) -> None:
        self.session._apply_segmentation(self.new)

    def undo(self) -> None:
        self.session._apply_segmentation(self.old)


with_segment_kind = pattern_edits.set_segment_kind


class PatternEditCommand(QtGui.QUndoCommand):
    """A 2D edit (segment kind, split, merge, dragged corner): ``old`` and ``new`` are (segment edits, pins).

    The session emits ``pattern_edited(graph_changed)`` on every redo and undo;
    the window re-flattens from it.
    """

    def __init__(self, session: Session, old, new, text: str):
        super().__init__(text)
        self.session, self.old, self.new = session, old, new

    def redo(self) -> None:
        self.session.pattern_edited.emit(self.session.set_edits(*self.new))

    def undo(self) -> None:
        self.session.pattern_edited.emit(self.session.set_edits(*self.old))

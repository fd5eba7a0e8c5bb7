"""GUI tests: pytest-qt on the real window under Xvfb (pytest-xvfb starts one)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

pytest.importorskip("pytestqt")
pytest.importorskip("pyvistaqt")

SCREENSHOTS = Path(__file__).resolve().parents[2] / "test-artifacts" / "screenshots"


@pytest.fixture(scope="session", autouse=True)
def _isolated_qt_settings(tmp_path_factory):
    """Keep recent files, window state and autosaves out of the user's real settings."""
    from PySide6 import QtCore

    root = tmp_path_factory.mktemp("qt-settings")
    QtCore.QStandardPaths.setTestModeEnabled(True)
    QtCore.QSettings.setDefaultFormat(QtCore.QSettings.IniFormat)
    QtCore.QSettings.setPath(QtCore.QSettings.IniFormat, QtCore.QSettings.UserScope, str(root))
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "false")
    yield


@pytest.fixture(scope="session")
def screenshots() -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    return SCREENSHOTS


@pytest.fixture(scope="module")
def window(qapp):
    """One real main window per test module, on the demo garment."""
    import torch

    torch.set_num_threads(1)
    from garment_studio.app.window import MainWindow
    from garment_studio.resources import demo_garment

    win = MainWindow(interactive=False, autosave=False)
    win.resize(1500, 900)
    win.show()
    win.open_path(demo_garment(), ask=False)
    assert win.wait_idle(120), "the demo garment did not load"
    yield win
    win.session.mark_clean()
    win.close()
    qapp.processEvents()


@pytest.fixture(scope="module")
def flattened_skirt(window):
    """The module's window on the bundled skirt (small, every constraint family), flattened, live re-solves on."""
    from garment_studio.resources import SAMPLES

    assert not window.caps["flatten"], window.caps["flatten"]
    skirt = next(iter(sorted(SAMPLES.glob("skirt*/*_sim.obj"))))
    window.flat_panel.live_check.setChecked(True)
    window.open_path(skirt, ask=False)
    assert window.wait_idle(180)
    if window.session.frame is None or not window.session.frame.final:
        window.run_flatten()
        assert window.wait_idle(180)
    assert window.session.frame is not None and window.session.frame.final, window.dialogs.log
    return window

"""The Qt application the windows run in, with a clear error where there is no display."""

from __future__ import annotations

import os
import subprocess
import sys

import pyqtgraph as pg
from PySide6.QtWidgets import QApplication

from effmass.app.errors import ConfigError

_DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")
# Qt aborts the process (exit 134) when its platform plugin cannot load (a missing system
# library, an unreachable display); a child process tries first, so this one can say why.
_PROBE = "from PySide6.QtWidgets import QApplication; QApplication(['effmass-probe'])"
_PROBE_TIMEOUT_S = 30.0


def qt_application() -> QApplication:
    """The process's QApplication, created on first use.

    Raises
    ------
    ConfigError
        On Linux without a display: Qt would otherwise abort the whole process (the
        sweep included) instead of raising.
    """
    app = QApplication.instance()
    if app is not None:
        return app
    if sys.platform.startswith("linux") and not any(map(os.environ.get, _DISPLAY_VARIABLES)):
        raise ConfigError("no display for the effmass windows (DISPLAY and WAYLAND_DISPLAY are "
                          "not set); run on the lab desktop, log in with `ssh -X`, or leave "
                          "out the live view")
    _probe_qt()
    app = pg.mkQApp("effmass")
    _collect_garbage_on_the_gui_thread()
    return app


_collector = None


def _collect_garbage_on_the_gui_thread() -> None:
    # Python's collector runs in whichever thread happens to allocate: a sweep worker or an
    # emulator thread destroying a Qt object of a dead cycle deadlocks against the GUI thread
    # (seen: a window test hung with an emulator thread in ~QObject waiting for the GIL
    # the GUI thread held while it waited for Qt's lock). Collect only on the GUI thread.
    global _collector
    if _collector is None:
        from pyqtgraph.util.garbage_collector import GarbageCollector
        _collector = GarbageCollector(interval=1.0)


def _probe_qt() -> None:
    """Raise ConfigError if a QApplication cannot start in this environment."""
    try:
        done = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                              timeout=_PROBE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        raise ConfigError(f"Qt did not start within {_PROBE_TIMEOUT_S:g} s (display not "
                          "answering?); check DISPLAY or run on the lab desktop") from None
    if done.returncode != 0:
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        why = next((line for line in lines if "qt." in line or "Error" in line or
                    "could not" in line), lines[-1] if lines else f"exit {done.returncode}")
        raise ConfigError(f"Qt cannot start ({why.strip()}); install the missing system "
                          "library it names (e.g. apt install libxcb-cursor0 libegl1), check "
                          "DISPLAY, or set QT_QPA_PLATFORM=offscreen for headless use")

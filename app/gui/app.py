"""The Qt application the windows run in, with a clear error where there is no display."""

from __future__ import annotations

import os
import sys

import pyqtgraph as pg
from PySide6.QtWidgets import QApplication

from effmass.app.errors import ConfigError

_DISPLAY_VARIABLES = ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")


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
    return pg.mkQApp("effmass")

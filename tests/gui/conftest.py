"""The window tests collect Python's garbage on the GUI thread only (as the application does)."""

import gc

import pytest


@pytest.fixture(autouse=True)
def _garbage_collected_on_the_gui_thread():
    # A worker or emulator thread that happens to run the collector would destroy the Qt
    # objects of an earlier test's cycles off the GUI thread and can deadlock against it
    # (app/gui/app.py collects the same way).
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.collect()
        gc.enable()

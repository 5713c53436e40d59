"""GUI tests run offscreen (no display): the platform must be chosen before Qt starts."""

import os
import threading

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest

from effmass.app.commands.wiring import open_rig


@pytest.fixture(autouse=True)
def no_leaked_threads():
    """Every sweep worker and dispatch thread a test started has ended when it returns."""
    before = set(threading.enumerate())
    yield
    leaked = [t.name for t in threading.enumerate() if t not in before]
    assert not leaked, f"threads left running: {leaked}"


@pytest.fixture
def sim(simulated_rig, simulated_rig_config):
    """(simulated rig, opened app.rig.Rig) for a real SweepRunner."""
    with open_rig(simulated_rig_config) as rig:
        yield simulated_rig, rig

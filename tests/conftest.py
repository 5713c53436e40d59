"""Fixtures shared by every test layer, and the guard every test runs under.

``no_leaks`` (autouse): a test must end every thread it started, close every socket it
opened and reap every process it started. The threads (``threading.enumerate()``), open socket
descriptors (Linux: ``/proc/self/fd`` links ``socket:[inode]``) and child processes after the
test are compared with those before it, after a short grace for threads that are finishing;
anything new fails the test, named (`tests.leaks`).

``start_simulated_rig(**kwargs)``: start a `simulators.launcher.SimulatedRig` (keyword
arguments as its constructor's: preset, fast, seed, replay, ...; ``timing="ideal"`` unless
given) with its generator,
digitizer, press and control servers on free localhost ports; every rig started is stopped
(threads joined, sockets closed) after the test, whatever happened in it.

``simulated_rig``: the default one (tungsten preset, seed 0, fast virtual time). Use
``rig.resources`` for the resource strings, ``rig.plant`` for the truth
(``rig.plant.true_mass(f_hz)``, ``rig.plant.stress_pa``), ``rig.clock`` for the simulated time
and ``rig.servers[name].stop()`` to make an instrument disappear mid-test.

``simulated_rig_config``: the path of ``rig.toml`` (with ``sensors.toml`` next to it) for
that rig, written into the test's ``tmp_path``; ``[clock]`` is ``simulated`` with the rig's
control port.

``open_rig_on(simulated)``: an `app.rig.Rig` opened through the real drivers on a started
simulated rig (its config written under ``tmp_path``, opened by the composition root
``app.commands.wiring.open_rig``); closed after the test, before the simulated rig stops.
``sim``: ``(simulated_rig, open_rig_on(simulated_rig))``.

``packing_demo_campaign`` (session): the campaign folder of ``effmass demo --sample
packing:tungsten:100 --stresses 2 --step-hz 200``, its packings in a cache of its own, made once
for the tests that only read it (a demo on 100 grains takes seconds).
"""

import contextlib
import gc
import os
import time

# GUI tests run offscreen (no display): the platform must be chosen before Qt starts.
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest

from tests.leaks import leaks_since, snapshot

# Threads that are finishing (a server's accept loop noticing its stop flag, a worker after
# its last event) get this long to end; a thread still alive then is a leak, not a slow exit.
LEAK_GRACE_S = 2.0


@pytest.fixture(scope="session")
def packing_demo_campaign(tmp_path_factory):
    from effmass.app.cli import main

    root = tmp_path_factory.mktemp("packing_demo")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("EFFMASS_PACKING_CACHE", str(root / "packings"))
        assert main(["demo", "--out", str(root / "demo"), "--sample", "packing:tungsten:100",
                     "--stresses", "2", "--step-hz", "200"]) == 0
    return root / "demo" / "campaign"


@pytest.fixture(autouse=True)
def no_leaks():
    """Fail the test if it leaves a thread running, a socket open or a child process (named)."""
    before = snapshot()
    yield
    deadline = time.monotonic() + LEAK_GRACE_S
    leaked = leaks_since(before)
    while leaked and time.monotonic() < deadline:
        # A socket left unreachable in a reference cycle is closed by the collector, not by
        # refcount (its ResourceWarning is an error then). A collection walks the whole heap
        # (numpy, Qt, HDF5 objects), so it runs only when something is left over.
        gc.collect()
        time.sleep(0.02)
        leaked = leaks_since(before)
    if leaked:
        pytest.fail("leaked by this test:\n  " + "\n  ".join(leaked), pytrace=False)


@pytest.fixture
def start_simulated_rig():
    # Imported here so that collecting other layers' tests never needs the simulators.
    from effmass.simulators.launcher import SimulatedRig

    with contextlib.ExitStack() as started:
        # Unit tests run on the ideal timing profile (answers at once) unless they ask.
        yield lambda **kwargs: started.enter_context(
            SimulatedRig(**{"timing": "ideal", **kwargs}))


@pytest.fixture
def simulated_rig(start_simulated_rig):
    return start_simulated_rig(preset="tungsten", fast=True, seed=0)


@pytest.fixture
def simulated_rig_config(simulated_rig, tmp_path):
    return simulated_rig.write_config(tmp_path / "simulated-rig")


@pytest.fixture
def open_rig_on(start_simulated_rig, tmp_path):
    from effmass.app.commands.wiring import open_rig

    with contextlib.ExitStack() as opened:
        def open_(simulated):
            folder = tmp_path / f"rig-{simulated.resources['control'].rsplit(':', 1)[-1]}"
            return opened.enter_context(open_rig(simulated.write_config(folder)))

        yield open_


@pytest.fixture
def sim(simulated_rig, open_rig_on):
    return simulated_rig, open_rig_on(simulated_rig)

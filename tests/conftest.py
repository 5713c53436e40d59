"""Fixtures shared by every test layer.

``simulated_rig``: a `simulators.launcher.SimulatedRig` (tungsten preset, seed 0, fast
virtual time) with its generator, digitizer, press and control servers on free localhost
ports, started for one test and stopped (threads joined, sockets closed) after it. Use
``rig.resources`` for the resource strings, ``rig.plant`` for the truth
(``rig.plant.true_mass(f_hz)``, ``rig.plant.stress_pa``), ``rig.clock`` for the simulated time
and ``rig.servers[name].stop()`` to make an instrument disappear mid-test.

``simulated_rig_config``: the path of ``rig.toml`` (with ``sensors.toml`` next to it) for
that rig, written into the test's ``tmp_path``; ``[clock]`` is ``simulated`` with the rig's
control port.
"""

import pytest


@pytest.fixture
def simulated_rig():
    # Imported here so that collecting other layers' tests never needs the simulators.
    from effmass.simulators.launcher import SimulatedRig

    with SimulatedRig(preset="tungsten", fast=True, seed=0) as rig:
        yield rig


@pytest.fixture
def simulated_rig_config(simulated_rig, tmp_path):
    return simulated_rig.write_config(tmp_path / "simulated-rig")

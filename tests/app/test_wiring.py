"""The composition root wires the simulator's clock; the rig alone never reaches for it."""

import pytest

from effmass.app.clock import SimulatedClock
from effmass.app.commands.wiring import clock_for, open_rig
from effmass.app.config import RigConfig
from effmass.app.errors import ConfigError
from effmass.app.rig import Rig


def test_the_rig_refuses_the_simulated_clock_unless_it_is_given(simulated_rig_config):
    with pytest.raises(ConfigError, match=r"asks for the 'simulated' clock"):
        Rig.open(RigConfig.load(simulated_rig_config))


def test_open_rig_runs_a_simulated_config_on_the_simulators_time(simulated_rig, simulated_rig_config):
    with open_rig(simulated_rig_config) as rig:
        assert isinstance(rig.clock, SimulatedClock)
        before = simulated_rig.clock.now()
        rig.clock.sleep(2.0)
        assert simulated_rig.clock.now() == pytest.approx(before + 2.0)


def test_clock_for_a_simulated_config_speaks_to_the_control_port(simulated_rig, simulated_rig_config):
    with clock_for(RigConfig.load(simulated_rig_config)) as clock:
        assert clock.now() == pytest.approx(simulated_rig.clock.now())

"""The rig's safe path is bounded and verifies the output by reading it back (finding 2)."""

from __future__ import annotations

from effmass.app.commands.wiring import open_rig
from effmass.simulators.faults import Fault


def test_safe_reaches_a_generator_that_refuses_for_a_moment(simulated_rig, simulated_rig_config):
    with open_rig(simulated_rig_config) as rig:
        rig.shaker.set_drive(1000.0, 0.5)
        assert simulated_rig.generator.output_on
        simulated_rig.faults["generator"].add(Fault("refuse", match="OUTP", at=1, duration_s=0.5))
        assert rig.safe() is True
        assert not simulated_rig.generator.output_on and rig.output_off_verified


def test_safe_gives_up_within_its_bound_when_the_generator_is_gone(simulated_rig, simulated_rig_config,
                                                                   caplog):
    with open_rig(simulated_rig_config) as rig:
        rig.shaker.set_drive(1000.0, 0.5)
        simulated_rig.servers["generator"].stop()
        assert rig.safe() is False  # returns (bounded), and says it could not verify
    assert "could not be verified off" in caplog.text

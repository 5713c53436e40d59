"""The rig's safe path is bounded and verifies the output by reading it back (finding 2)."""

from __future__ import annotations

import threading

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


def test_a_silent_digitizer_has_the_drive_switched_off_before_its_timeout(simulated_rig,
                                                                          simulated_rig_config):
    """Finding 4 / the 1 s target: an overdue reply switches the output off while the link
    still waits (for the diagnosis); the reply that comes after all is not used, and the
    step is measured again, so the run completes."""
    from effmass.app.events import LogMessage, PointMeasured
    from effmass.app.plan import FrequencyPlan, SweepSettings
    from effmass.app.runner import SweepRunner

    plan = FrequencyPlan(1000.0, 1100.0, 20.0)
    settings = SweepSettings(acquisition="step")
    seen_off = threading.Event()
    release = threading.Event()

    def silence():
        with simulated_rig.digitizer.lock:      # connected, but answers nothing
            for _ in range(3000):
                if not simulated_rig.generator.output_on:
                    seen_off.set()
                    break
                release.wait(0.01)

    holder = threading.Thread(target=silence)
    events = []

    def hook(event):
        events.append(event)
        if isinstance(event, PointMeasured) and event.index == 1 and not holder.is_alive():
            holder.start()

    try:
        with open_rig(simulated_rig_config) as rig:
            runner = SweepRunner(rig, plan, settings, cup_mass=simulated_rig.plant.cup_mass_kg,
                                 clock=rig.clock, subscribers=[hook])
            summary = runner.run()
    finally:
        release.set()
        if holder.ident is not None:
            holder.join(30)
    assert seen_off.is_set()                    # off while the digitizer was silent
    assert summary.status == "completed"
    points = [e for e in events if isinstance(e, PointMeasured)]
    assert [p.index for p in points] == list(range(plan.n_points))
    assert any(isinstance(e, LogMessage) and "measuring again" in e.text for e in events)
    assert not simulated_rig.generator.output_on


def test_an_error_an_earlier_controller_left_queued_does_not_fail_the_next_open(
        simulated_rig, simulated_rig_config):
    """Seen in the fault campaign: a sweep stopped inside a query leaves -410 in the
    generator's queue; the next process's first checked setting must not inherit it."""
    simulated_rig.generator.errors.push(-410, "Query INTERRUPTED")
    with open_rig(simulated_rig_config) as rig:
        rig.shaker.set_drive(1000.0, 0.5)
        assert simulated_rig.generator.output_on
    assert not simulated_rig.generator.output_on

"""Block (instrument-timed) acquisition: the plan's blocks (pure) and the runner measuring
them on the emulated rig (fast mode, ideal timing, short plans)."""

import numpy as np
import pytest

from effmass.app.blocks import MAX_BLOCK_POINTS, MAX_SPAN, plan_blocks
from effmass.app.errors import PlanError
from effmass.app.events import PointMeasured, RunStop
from effmass.app.plan import MIN_SAMPLES_PER_CYCLE, FrequencyPlan, SweepSettings
from effmass.app.runner import SweepRunner
from tests.app.test_runner import Recorder

SETTINGS = SweepSettings()


@pytest.mark.parametrize("plan, blocked", [
    (FrequencyPlan(), True), (FrequencyPlan(direction="down"), True),
    (FrequencyPlan(300.0, 9000.0, spacing="log", points_per_decade=40), False)])  # 6 % steps
def test_blocks_cover_the_plan_in_order_within_the_instruments_limits(plan, blocked):
    f = plan.frequencies()
    blocks = plan_blocks(f, SETTINGS)
    assert [b.start for b in blocks] == [0] + [b.stop for b in blocks[:-1]]
    assert blocks[-1].stop == f.size
    for b in blocks:
        part = f[b.start:b.stop]
        assert 1 <= b.size <= MAX_BLOCK_POINTS
        assert b.settle_s >= float(np.max(SETTINGS.settle_s(part))) * (1 - 1e-12)
        assert b.duration_s >= float(np.max(SETTINGS.measure_s(part))) * (1 - 1e-12)
        assert b.points >= MIN_SAMPLES_PER_CYCLE * b.duration_s * part.max()
        if b.size > 1:
            assert part.max() <= MAX_SPAN * part.min()
            assert b.dwell_s > b.settle_s + b.duration_s
    assert (max(b.size for b in blocks) > 10) is blocked   # steps wider than MAX_SPAN: single


def test_acquisition_mode_is_checked():
    with pytest.raises(PlanError, match="acquisition = 'list'; use 'block' or 'step'"):
        SweepSettings(acquisition="list")


def _run(sim, plan, settings, rec):
    simulated, rig = sim
    runner = SweepRunner(rig, plan, settings, cup_mass=simulated.plant.cup_mass_kg,
                         clock=rig.clock, subscribers=[rec])
    before = rig.round_trips()
    summary = runner.run()
    return runner, summary, rig.round_trips() - before


def test_block_mode_measures_like_step_mode_with_one_transfer_per_channel_per_block(sim):
    simulated, rig = sim
    plan = FrequencyPlan(6000.0, 6600.0, 10.0)
    results = {}
    for acquisition in ("step", "block"):
        rec = Recorder()
        runner, summary, trips = _run(sim, plan, SweepSettings(acquisition=acquisition), rec)
        points = rec.of(PointMeasured)
        assert summary.status == "completed" and [p.index for p in points] == list(range(61))
        f = np.array([p.frequency_hz for p in points])
        z = np.abs(np.array([p.mass for p in points]) - simulated.plant.true_mass(f)) / \
            np.array([p.mass_std for p in points])
        results[acquisition] = (np.median(z), trips / plan.n_points)
    assert results["block"][0] < 2.0 and results["step"][0] < 2.0
    # Per step: *OPC? x 2 + a transfer per channel; per block they are shared by its points.
    assert results["block"][1] < results["step"][1] / 3
    assert not simulated.generator.output_on


def test_abort_takes_effect_between_blocks_with_every_measured_point_published(sim):
    simulated, rig = sim
    plan = FrequencyPlan(6000.0, 7000.0, 10.0)
    runner = None

    def abort_on_first_block_point(event):
        if isinstance(event, PointMeasured) and event.index == 2:
            runner.abort("operator")

    rec = Recorder(abort_on_first_block_point)
    runner = SweepRunner(rig, plan, SETTINGS, cup_mass=simulated.plant.cup_mass_kg,
                         clock=rig.clock, subscribers=[rec])
    blocks = runner._blocks
    summary = runner.run()
    stop = rec.of(RunStop)[0]
    assert summary.status == "aborted" and stop.status == "aborted"
    indices = [p.index for p in rec.of(PointMeasured)]
    assert indices == list(range(len(indices)))
    # The abort lands after whole blocks: the points end on a block boundary.
    assert len(indices) in {b.stop for b in blocks}
    assert len(indices) < plan.n_points
    assert not simulated.generator.output_on


def test_resume_in_the_middle_of_a_block_measures_the_rest(sim):
    plan = FrequencyPlan(6000.0, 6300.0, 10.0)
    rec = Recorder()
    simulated, rig = sim
    runner = SweepRunner(rig, plan, SETTINGS, cup_mass=simulated.plant.cup_mass_kg,
                         clock=rig.clock, subscribers=[rec])
    summary = runner.run(start_index=7)
    assert summary.status == "completed"
    assert [p.index for p in rec.of(PointMeasured)] == list(range(7, plan.n_points))

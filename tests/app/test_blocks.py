"""Block (instrument-timed) acquisition: the plan's blocks (pure) and the runner measuring
them on the emulated rig (fast mode, ideal timing, short plans)."""

import time

import numpy as np
import pytest

from effmass.app.blocks import (
    FIRST_SPAN,
    LEVEL_DRIFT_DB,
    MAX_BLOCK_POINTS,
    MAX_SPAN,
    MIN_SLOPE_DB,
    level_stop,
    list_design,
    plan_blocks,
)
from effmass.app.errors import PlanError
from effmass.app.events import BlockMeasured, LogMessage, PointMeasured, RunStop
from effmass.app.plan import MIN_SAMPLES_PER_CYCLE, FrequencyPlan, SweepSettings
from effmass.app.recording import RunRecorder
from effmass.app.runner import SweepRunner
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample
from tests.app.test_runner import Recorder

SETTINGS = SweepSettings()
SAMPLE = Sample(material="tungsten", static_mass_kg=0.1)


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
    summary = runner.run()
    stop = rec.of(RunStop)[0]
    assert summary.status == "aborted" and stop.status == "aborted"
    indices = [p.index for p in rec.of(PointMeasured)]
    assert indices == list(range(len(indices)))
    # The abort lands after whole blocks: the points end on a measured block's boundary.
    blocks = rec.of(BlockMeasured)
    assert blocks and blocks[0].start <= 2 < blocks[0].stop
    assert len(indices) == blocks[-1].stop < plan.n_points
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


@pytest.mark.parametrize("slope_db", [None, 0.0, 5.0, -40.0, 80.0])
def test_a_block_ends_where_the_gain_slope_predicts_more_level_drift_than_allowed(slope_db):
    f = FrequencyPlan(5000.0, 9000.0, 10.0).frequencies()
    stop = level_stop(f, 10, 138, slope_db)
    assert 10 < stop <= 138
    limit = np.log(FIRST_SPAN) if slope_db is None else \
        LEVEL_DRIFT_DB / max(abs(slope_db), MIN_SLOPE_DB)
    assert np.log(f[stop - 1] / f[10]) <= limit
    assert stop == 138 or np.log(f[stop] / f[10]) > limit


def test_a_list_design_serves_every_frequency_it_holds():
    f = np.array([3010.0, 3050.0, 3120.0])
    design = list_design(f, SETTINGS, start=7, settle_s=0.02)
    assert (design.start, design.stop, design.settle_s) == (7, 10, 0.02)
    assert design.duration_s >= float(np.max(SETTINGS.measure_s(f)))
    assert design.points >= MIN_SAMPLES_PER_CYCLE * design.duration_s * f.max()
    assert design.dwell_s > design.settle_s + design.duration_s
    assert list_design(f, SETTINGS).settle_s == float(SETTINGS.settle_s(f.min()))


def test_every_point_of_a_block_is_stored_before_the_next_block_starts(sim, tmp_path):
    simulated, rig = sim
    plan = FrequencyPlan(6000.0, 6800.0, 10.0)
    writer = RunFileWriter(tmp_path / "run.h5", SAMPLE)
    seen = []

    def check(event):
        if isinstance(event, BlockMeasured):
            # The recorder before this subscriber has flushed the block, and the rig does not
            # move on while the subscribers hold it: its virtual time stands still.
            t = simulated.clock.now()
            time.sleep(0.05)
            seen.append((event.stop, writer.completed_points, simulated.clock.now() - t))

    rec = Recorder(check)
    summary = SweepRunner(rig, plan, SETTINGS, cup_mass=simulated.plant.cup_mass_kg,
                          clock=rig.clock, subscribers=[RunRecorder(writer), rec]).run()
    assert summary.status == "completed"
    assert not [e for e in rec.of(LogMessage) if e.level == "error"]
    assert len(seen) >= 2 and seen[-1][0] == plan.n_points
    assert all(stored == stop and moved == 0 for stop, stored, moved in seen)


def test_failed_segments_are_measured_again_in_lists_not_one_by_one(sim):
    # 2-2.6 kHz on the loose tungsten sample: many segments are not settled after 10 cycles
    # (sharp modes), some clip as the force grows towards a mode.
    simulated, rig = sim
    plan = FrequencyPlan(2000.0, 2600.0, 10.0)
    rec = Recorder()
    summary = SweepRunner(rig, plan, SETTINGS, cup_mass=simulated.plant.cup_mass_kg,
                          clock=rig.clock, subscribers=[rec]).run()
    points = rec.of(PointMeasured)
    assert summary.status == "completed" and [p.index for p in points] == list(range(61))
    costs = summary.timing.blocks
    retried = sum(p.quality.retries > 0 for p in points)
    assert retried > 5 and costs.points > plan.n_points
    assert costs.lists > len(rec.of(BlockMeasured)) and costs.remeasured < retried / 2
    f = np.array([p.frequency_hz for p in points])
    z = np.abs(np.array([p.mass for p in points]) - simulated.plant.true_mass(f)) / \
        np.array([p.mass_std for p in points])
    assert np.median(z) < 2.0

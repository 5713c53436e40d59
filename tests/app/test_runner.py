"""The sweep runner against the emulated rig (fast mode, short plans)."""

import _thread
import io
import threading

import numpy as np
import pytest

from effmass.app.clock import RealClock, SimulatedClock
from effmass.app.commands.wiring import clock_for, open_rig
from effmass.app.config import RigConfig
from effmass.app.errors import PlanError, RunStateError, SubscriberFailed
from effmass.app.events import LogMessage, PointMeasured, RunPaused, RunResumed, RunStart, RunStop
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.progress import ProgressBar
from effmass.app.run_state import RunState
from effmass.app.runner import SweepRunner
from effmass.drivers.errors import InstrumentError, InstrumentTimeout

# Log spacing: big steps, so the settle must be long enough for the sample's modes (Q ~ 8).
PLAN = FrequencyPlan(200.0, 14000.0, spacing="log", points_per_decade=14)
SETTINGS = SweepSettings(settle_cycles=100, measure_cycles=10, record_quantum=0.05)


class Recorder:
    """Subscriber keeping every event; optional hook(event) runs on the dispatch thread."""

    def __init__(self, hook=None):
        self.events = []
        self.hook = hook

    def __call__(self, event):
        self.events.append(event)
        if self.hook is not None:
            self.hook(event)

    def of(self, kind):
        return [e for e in self.events if isinstance(e, kind)]


def _runner(sim, recorder, plan=PLAN, settings=SETTINGS, **kw):
    simulated, rig = sim
    return SweepRunner(rig, plan, settings, cup_mass=simulated.plant.cup_mass_kg, clock=rig.clock,
                       subscribers=[recorder], **kw)


def _output_on(simulated) -> bool:
    return bool(simulated.generator.output_on)


def test_sweep_recovers_the_true_mass_within_the_reported_uncertainty(sim):
    simulated, rig = sim
    rec = Recorder()
    summary = _runner(sim, rec).run(metadata={"operator": "test"})
    assert summary.status == "completed" and summary.n_points == PLAN.n_points
    points = rec.of(PointMeasured)
    assert [p.index for p in points] == list(range(PLAN.n_points))
    f = np.array([p.frequency_hz for p in points])
    np.testing.assert_array_equal(f, PLAN.frequencies())
    mass = np.array([p.mass for p in points])
    std = np.array([p.mass_std for p in points])
    z = np.abs(mass - simulated.plant.true_mass(f)) / std
    assert np.all(z < 4.0), z
    assert 0.5 < np.median(z) < 1.5          # the reported std is the actual scatter
    for p in points:                          # the level loop holds the target
        assert abs(p.quality.level_error_db) < SETTINGS.alarm_db
        a = (p.accel1 + p.accel2) / 2
        assert p.mass == pytest.approx(p.force / a - simulated.plant.cup_mass_kg)
        assert p.quality.snr_db["force"] > 20 and 0.8 < p.quality.accel_ratio < 1.25
    start, stop = rec.events[0], rec.events[-1]
    assert isinstance(start, RunStart) and start.metadata == {"operator": "test"}
    assert start.instruments["generator"].startswith("Agilent Technologies,33522B")
    assert stop == RunStop("completed", "all points measured", PLAN.n_points)
    assert not _output_on(simulated)


def test_displacement_target_holds_w2x(sim):
    rec = Recorder()
    plan = FrequencyPlan(500.0, 2000.0, spacing="log", points_per_decade=8)
    settings = SweepSettings(settle_cycles=100, level_kind="displacement", level_value=2e-7)
    assert _runner(sim, rec, plan, settings).run().status == "completed"
    for p in rec.of(PointMeasured)[1:]:
        x = abs((p.accel1 + p.accel2) / 2) / (2 * np.pi * p.frequency_hz) ** 2
        assert 20 * np.log10(x / 2e-7) == pytest.approx(p.quality.level_error_db)
        assert abs(p.quality.level_error_db) < 3.0


def test_pause_ramps_down_and_resume_continues_at_the_same_point(sim):
    simulated, rig = sim
    seen_off = threading.Event()

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 5:
            runner.pause()
        elif isinstance(event, RunPaused):
            if not _output_on(simulated):
                seen_off.set()
            runner.resume()

    rec = Recorder(hook)
    runner = _runner(sim, rec)
    assert runner.run().status == "completed"
    assert seen_off.is_set()
    paused, resumed = rec.of(RunPaused), rec.of(RunResumed)
    # Listeners run on their own thread, so the runner may be a point or two further on.
    assert len(paused) == 1 and 6 <= paused[0].index == resumed[0].index < PLAN.n_points
    assert [p.index for p in rec.of(PointMeasured)] == list(range(PLAN.n_points))


def test_abort_ramps_down_and_leaves_the_output_off(sim):
    simulated, rig = sim
    amplitudes = []

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 4:
            amplitudes.append(simulated.generator.emf_vpp)
            runner.abort("operator pressed stop")

    rec = Recorder(hook)
    runner = _runner(sim, rec)
    summary = runner.run()
    assert summary.status == "aborted" and summary.reason == "operator pressed stop"
    assert rec.events[-1] == RunStop("aborted", "operator pressed stop", summary.n_points)
    assert 5 <= summary.n_points < PLAN.n_points
    assert not _output_on(simulated)
    assert rig.generator.query("OUTP?") == "0"
    assert simulated.generator.emf_vpp < amplitudes[0] / 10   # ramped down before output off
    rec.hook = None
    resumed = runner.run(start_index=summary.n_points)         # the abort left no state behind
    assert resumed.status == "completed"
    assert resumed.n_points == PLAN.n_points - summary.n_points


def _refused(call) -> str:
    """The message of the RunStateError ``call()`` raises ("" if it does not)."""
    try:
        call()
    except RunStateError as exc:
        return str(exc)
    return ""


def test_requests_the_run_state_does_not_allow_are_refused_with_a_clear_error(sim):
    refused = {}

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 2:
            refused["resume while running"] = _refused(runner.resume)
            refused["second run"] = _refused(runner.run)
            runner.pause()
        elif isinstance(event, RunPaused):
            refused["second pause"] = _refused(runner.pause)
            runner.resume()

    rec = Recorder(hook)
    runner = _runner(sim, rec, FrequencyPlan(1000.0, 1100.0, 10.0))
    assert runner.run().status == "completed" and runner.state is RunState.COMPLETED
    assert refused == {"resume while running": "cannot resume the run: it is running; pause or abort it",
                       "second run": "cannot start the run: it is running; pause or abort it",
                       "second pause": "cannot pause the run: it is paused already; resume or abort it"}
    assert len(rec.of(RunPaused)) == len(rec.of(RunResumed)) == 1
    assert "has completed" in _refused(runner.pause) and "has completed" in _refused(runner.resume)
    runner.abort("too late")                                   # the run is over: no effect
    assert runner.state is RunState.COMPLETED


def test_pause_after_an_abort_is_refused(sim):
    refused = []

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 2:
            runner.abort("operator pressed stop")
            refused.append(_refused(runner.pause))

    runner = _runner(sim, Recorder(hook))
    assert runner.run().status == "aborted" and runner.state is RunState.ABORTED
    assert refused == ["cannot pause the run: it is stopping after an abort; wait for it to end"]
    assert "was aborted" in _refused(runner.pause)


def test_an_abort_while_paused_ends_the_run_without_resuming(sim):
    simulated, rig = sim

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 2:
            runner.pause()
        elif isinstance(event, RunPaused):
            runner.abort("stopped while paused")

    rec = Recorder(hook)
    runner = _runner(sim, rec)
    summary = runner.run()
    assert summary.status == "aborted" and summary.reason == "stopped while paused"
    assert len(rec.of(RunPaused)) == 1 and rec.of(RunResumed) == []
    assert summary.n_points == rec.of(RunPaused)[0].index and runner.state is RunState.ABORTED
    assert not _output_on(simulated)


def test_an_abort_before_the_start_stops_the_run_before_it_drives(sim):
    simulated, rig = sim
    rec = Recorder()
    runner = _runner(sim, rec)
    untouched = simulated.generator.frequency_hz
    runner.abort("the window was closed as the run started")
    summary = runner.run()
    assert summary.status == "aborted" and summary.n_points == 0
    assert summary.reason == "the window was closed as the run started"
    assert rec.of(PointMeasured) == [] and rec.events[-1].status == "aborted"
    assert simulated.generator.frequency_hz == untouched and not _output_on(simulated)
    assert runner.run(start_index=PLAN.n_points - 2).status == "completed"   # a fresh start


def test_resume_from_index_k_measures_only_the_rest(sim):
    rec = Recorder()
    summary = _runner(sim, rec).run(start_index=20)
    assert summary.n_points == PLAN.n_points - 20
    assert rec.of(RunStart)[0].resume_index == 20
    assert [p.index for p in rec.of(PointMeasured)] == list(range(20, PLAN.n_points))
    with pytest.raises(PlanError, match="start_index"):
        _runner(sim, Recorder()).run(start_index=PLAN.n_points)


def test_instrument_stopping_mid_sweep_fails_the_run_safely(sim):
    simulated, rig = sim

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 3:
            simulated.servers["digitizer"].stop()

    rec = Recorder(hook)
    with pytest.raises(InstrumentError) as err:
        _runner(sim, rec).run()
    assert "digitizer" in str(err.value)
    stop = rec.events[-1]
    assert isinstance(stop, RunStop) and stop.status == "failed" and "digitizer" in stop.reason
    points = rec.of(PointMeasured)
    assert [p.index for p in points] == list(range(len(points))) and len(points) >= 4
    assert stop.n_points == len(points)
    assert not _output_on(simulated)


def test_ctrl_c_makes_the_shaker_safe_and_reports_an_aborted_run(sim):
    simulated, rig = sim

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 2:
            _thread.interrupt_main()

    rec = Recorder(hook)
    with pytest.raises(KeyboardInterrupt):
        _runner(sim, rec).run()
    assert rec.events[-1].status == "aborted" and "Ctrl-C" in rec.events[-1].reason
    assert not _output_on(simulated)


def test_dry_check_refuses_before_anything_is_driven(sim):
    simulated, rig = sim
    rec = Recorder()
    too_hard = SweepSettings(level_kind="displacement", level_value=1e-6)
    with pytest.raises(PlanError, match="m/s\\^2"):
        _runner(sim, rec, FrequencyPlan(100.0, 15000.0, 100.0), too_hard).run()
    assert rec.events == [] and not _output_on(simulated)


def test_overload_ranges_up_and_measures_again(sim):
    rec = Recorder()
    settings = SweepSettings(settle_cycles=100, initial_range_v=0.01)
    plan = FrequencyPlan(1000.0, 1040.0, 10.0)
    assert _runner(sim, rec, plan, settings).run().status == "completed"
    warnings = [m.text for m in rec.of(LogMessage) if "overload" in m.text]
    assert warnings and "ranged up" in warnings[0]
    first = rec.of(PointMeasured)[0]
    assert first.quality.retries >= 1 and not any(first.quality.overload.values())


def test_unreachable_level_aborts_with_a_level_alarm(sim):
    simulated, rig = sim
    rec = Recorder()
    settings = SweepSettings(settle_cycles=50, level_value=300.0, max_drive_vpp=0.5,
                             max_level_retries=3)
    summary = _runner(sim, rec, FrequencyPlan(1000.0, 1100.0, 10.0), settings).run()
    assert summary.status == "aborted" and "abort window" in summary.reason
    assert not _output_on(simulated)


def test_a_failing_subscriber_fails_the_run(sim):
    def broken(event):
        if isinstance(event, PointMeasured):
            raise OSError("disk full")

    simulated, rig = sim
    runner = SweepRunner(rig, PLAN, SETTINGS, cup_mass=simulated.plant.cup_mass_kg,
                         clock=rig.clock, subscribers=[broken])
    with pytest.raises(SubscriberFailed, match="disk full"):
        runner.run()
    assert not _output_on(simulated)


def test_cup_mass_may_be_a_table_over_frequency(sim):
    simulated, rig = sim
    rec = Recorder()
    plan = FrequencyPlan(1000.0, 1050.0, 10.0)
    table = simulated.plant.cup_mass_kg + 1e-3 * np.arange(plan.n_points)
    SweepRunner(rig, plan, SETTINGS, cup_mass=table, clock=rig.clock, subscribers=[rec]).run()
    for p, mc in zip(rec.of(PointMeasured), table):
        assert p.mass == pytest.approx(p.force / ((p.accel1 + p.accel2) / 2) - mc)
    with pytest.raises(PlanError, match="cup mass table"):
        SweepRunner(rig, plan, SETTINGS, cup_mass=table[:-1], clock=rig.clock)


def test_steps_cost_few_round_trips(sim):
    simulated, rig = sim
    plan = FrequencyPlan(5000.0, 5400.0, 10.0)
    runner = _runner(sim, Recorder(), plan)
    before = rig.round_trips()
    summary = runner.run()
    per_step = (rig.round_trips() - before) / summary.timing.records
    # digitize (*OPC?) + one DATA? per channel + the generator's *OPC? before the virtual
    # time moves, plus an occasional record or level change.
    assert per_step < 1 + len(rig.channels) + 1 + 1.0


def test_simulated_clock_advances_virtual_time(sim):
    simulated, rig = sim
    clock = clock_for(rig.config)
    assert isinstance(clock, SimulatedClock)
    with clock:
        t0 = clock.now()
        assert clock.sleep(12.5) == pytest.approx(t0 + 12.5)
        assert simulated.clock.now() == pytest.approx(t0 + 12.5)
        assert clock.settle(clock.mark(), 0.5) == pytest.approx(t0 + 13.0)


def test_real_clock_settle_counts_time_already_spent():
    clock = RealClock()
    mark = clock.mark()
    clock.sleep(0.02)
    t = clock.settle(mark, 0.03)
    assert 0.03 <= t - mark < 0.2
    with pytest.raises(PlanError):
        clock.sleep(float("nan"))


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_draws_rate_limited_and_reports_the_end(sim):
    out = _Terminal()
    rec = Recorder(ProgressBar(out, interval_s=3600.0))
    _runner(sim, rec).run()
    text = out.getvalue()
    draws = text.count("\r[")
    # The first point, the last, and the first point after each group of warning lines.
    assert 2 <= draws <= 2 + text.count("warning: ")
    last = f"{PLAN.n_points:>5}/{PLAN.n_points}  {PLAN.frequencies()[-1] / 1e3:7.3f} kHz  0:00 left"
    assert last in text
    assert text.endswith(f"run completed: {PLAN.n_points} points (all points measured)\n")


def test_progress_into_a_log_is_one_line_per_tenth(sim):
    out = io.StringIO()
    _runner(sim, Recorder(ProgressBar(out))).run()
    lines = [line for line in out.getvalue().splitlines() if line.startswith("[")]
    assert "\r" not in out.getvalue() and len(lines) == min(10, PLAN.n_points)
    assert lines[-1].startswith("[" + "#" * 30 + "]")


def test_adaptive_settle_waits_longer_near_a_sharp_mode(sim):
    simulated, rig = sim
    plan = FrequencyPlan(650.0, 760.0, 10.0)    # across the Q ~ 70 mode near 700 Hz
    worst = {}
    for adaptive in (False, True):
        rec = Recorder()
        settings = SweepSettings(settle_cycles=10, measure_cycles=10, adaptive_settle=adaptive,
                                 acquisition="step")   # the settle of single records
        _runner(sim, rec, plan, settings).run()
        points = rec.of(PointMeasured)[1:]     # the first point carries the initial levelling
        f = np.array([p.frequency_hz for p in points])
        z = np.abs(np.array([p.mass for p in points]) - simulated.plant.true_mass(f)) / np.array(
            [p.mass_std for p in points])
        worst[adaptive] = z.max()
        settle = [p.quality.settle_s for p in points]
        if adaptive:
            assert max(settle) > 2 * min(settle) and max(settle) <= settings.settle_max_s
            assert sum(p.quality.retries for p in points) > 3
    assert worst[True] < worst[False] / 2


def test_rig_opens_from_the_config_and_names_what_is_wrong(sim, simulated_rig_config, tmp_path):
    simulated, rig = sim
    ids = rig.identities()
    assert ids["digitizer"].startswith("KEYSIGHT TECHNOLOGIES,DSO")
    assert set(ids) >= {"generator", "digitizer", "force", "accel1", "accel2"}
    assert rig.channels == {"force": 1, "accel1": 2, "accel2": 3, "drive": 4}
    limits = rig.limits()
    assert limits.shaker.max_acceleration_ms2 == simulated.plant.shaker.max_acceleration_ms2
    assert rig.press is rig.press and "press" in rig.identities()   # opened once, on demand
    text = simulated_rig_config.read_text()
    port = simulated.servers["generator"].port
    dead = tmp_path / "dead.toml"
    dead.write_text(text.replace(f"::{port}::", "::1::"))
    (tmp_path / "sensors.toml").write_text((simulated_rig_config.parent / "sensors.toml").read_text())
    rig.close()  # the dead config shares the digitizer: one rig holds a resource at a time
    with pytest.raises(InstrumentError) as err:
        open_rig(dead)
    assert err.value.instrument == "waveform generator" and "::1::SOCKET" in str(err.value)


def test_the_same_runner_drives_the_emulators_in_real_time(tmp_path, start_simulated_rig):
    plan = FrequencyPlan(10000.0, 10060.0, 10.0)
    simulated = start_simulated_rig(preset="tungsten", fast=False, seed=0)
    config = RigConfig.load(simulated.write_config(tmp_path))
    assert config.clock.kind == "real"
    with open_rig(config) as rig:
        assert isinstance(rig.clock, RealClock)
        rec = Recorder()
        summary = SweepRunner(rig, plan, SweepSettings(), cup_mass=simulated.plant.cup_mass_kg,
                              clock=rig.clock, subscribers=[rec]).run()
        assert summary.status == "completed" and summary.n_points == plan.n_points
        points = rec.of(PointMeasured)
        t = np.array([p.time_s for p in points])
        physics = SweepSettings().measure_s(10000.0) + SweepSettings().settle_s(10000.0)
        assert np.all(np.diff(t) > 0.9 * physics)     # records really wait for the physics
        f = np.array([p.frequency_hz for p in points])
        z = np.abs(np.array([p.mass for p in points]) - simulated.plant.true_mass(f)) / \
            np.array([p.mass_std for p in points])
        assert np.median(z) < 2.0
    assert not simulated.generator.output_on


def test_a_silent_instrument_times_out_into_a_failed_run(simulated_rig, simulated_rig_config):
    # A thread holding the emulator's command lock keeps it connected but silent (a hung scope).
    text = simulated_rig_config.read_text().replace("timeout_s = 5.0", "timeout_s = 0.3")
    simulated_rig_config.write_text(text)
    release = threading.Event()

    def hold():
        with simulated_rig.digitizer.lock:
            release.wait(10.0)

    holder = threading.Thread(target=hold)

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 2:
            holder.start()

    rec = Recorder(hook)
    try:
        with open_rig(simulated_rig_config) as rig:
            runner = SweepRunner(rig, PLAN, SETTINGS, cup_mass=simulated_rig.plant.cup_mass_kg,
                                 clock=rig.clock, subscribers=[rec])
            with pytest.raises(InstrumentTimeout, match="digitizer.* did not (answer|complete)"):
                runner.run()
            assert not simulated_rig.generator.output_on
    finally:
        release.set()
        if holder.is_alive():
            holder.join()
    stop = rec.events[-1]
    assert stop.status == "failed" and "InstrumentTimeout" in stop.reason
    assert stop.n_points == len(rec.of(PointMeasured)) >= 3


def test_dry_check_counts_the_sample_with_the_cup(sim):
    simulated, rig = sim
    limits = rig.limits()
    accel = float(np.max(SETTINGS.target_acceleration(PLAN.frequencies())))
    cup = simulated.plant.cup_mass_kg
    assert accel * cup < limits.shaker.max_force_n   # the cup alone passes
    heavy = 2 * limits.shaker.max_force_n / accel
    rec = Recorder()
    with pytest.raises(PlanError, match=f"about .* N .* for {cup + heavy:g} kg"):
        _runner(sim, rec, sample_mass_kg=heavy).run()
    assert rec.events == [] and not _output_on(simulated)

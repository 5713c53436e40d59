"""The live sweep window against the real runner on the simulated rig (fast mode)."""

import _thread
import time

import numpy as np
import pytest
from PySide6.QtCore import Qt

from effmass.app.errors import PlanError
from effmass.app.events import LogMessage, PointMeasured
from effmass.app.gui.live_view import LiveSweepWindow, run_with_live_view
from effmass.app.gui.pacing import GUI_CPU_SHARE
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import RunRecorder
from effmass.app.runner import SweepRunner
from effmass.app.storage.reader import read_run
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import LoadState, Sample
from effmass.simulators.faults import Fault

SHORT = FrequencyPlan(200.0, 14000.0, spacing="log", points_per_decade=14)
# Long enough that the GUI acts on it while it runs; the tests abort it after a few points.
LONG = FrequencyPlan(1000.0, 11000.0, 10.0)
SETTINGS = SweepSettings(settle_cycles=100, measure_cycles=10, record_quantum=0.05)
SAMPLE = Sample(material="tungsten", static_mass_kg=0.1)


class Recorder:
    """Subscriber keeping the points; ``hook(event)`` runs on the runner's dispatch thread."""

    def __init__(self, hook=None):
        self.points = []
        self.hook = hook

    def __call__(self, event):
        if isinstance(event, PointMeasured):
            self.points.append(event)
        if self.hook is not None:
            self.hook(event)


def _runner(sim, plan, *subscribers):
    simulated, rig = sim
    return SweepRunner(rig, plan, SETTINGS, cup_mass=simulated.plant.cup_mass_kg,
                       clock=rig.clock, subscribers=subscribers)


def _window(qtbot, runner):
    window = LiveSweepWindow(runner, redraw_hz=20.0, stop_timeout_s=5.0)
    qtbot.addWidget(window)
    window.show()
    return window


def _curve(window, name):
    curve = window.plots.curves[name]    # the data given, before clipping and downsampling
    return curve.xData, curve.yData


def test_the_window_plots_every_point_the_runner_measured(qtbot, sim):
    rec = Recorder()
    runner = _runner(sim, SHORT, rec)
    window = _window(qtbot, runner)
    with qtbot.waitSignal(window.run_finished, timeout=5000):
        window.start(metadata={"operator": "test"})
    summary = window.result()
    assert summary.status == "completed" and summary.n_points == SHORT.n_points
    assert runner.subscribers == [rec]          # the bridge leaves with the run
    f = np.array([p.frequency_hz for p in rec.points])
    mass = np.array([p.mass for p in rec.points])
    expected = {"M1": mass.real, "M2": mass.imag,
                "accel_ratio": [p.quality.accel_ratio for p in rec.points]}
    channels = rec.points[0].quality.snr_db
    assert {"force", "accel1", "accel2"} <= set(channels)
    expected.update({f"snr_db_{c}": [p.quality.snr_db[c] for p in rec.points] for c in channels})
    for name, values in expected.items():
        x, y = _curve(window, name)
        np.testing.assert_array_equal(x, f)
        np.testing.assert_array_equal(y, values)
    std = np.array([p.mass_std for p in rec.points])
    band = window.plots.bands["M2"]
    np.testing.assert_allclose(band.upper.getData()[1] - band.lower.getData()[1], 2 * std)
    x, y = _curve(window, "M2")
    assert y[np.argmin(np.abs(x - 5800.0))] > 0          # a damped mode: M2 > 0 at its peak
    axes = {name: plot.getAxis("left").labelText for name, plot in window.plots.plots.items()}
    assert axes["M1"] == "M1 (kg)" and axes["M2"] == "M2 (kg)" and axes["snr_db"] == "SNR (dB)"
    assert window.plots.plots["M1"].getAxis("bottom").labelText == "frequency (Hz)"
    first, last = SHORT.frequencies()[[0, -1]]
    for plot in window.plots.plots.values():        # the plan's span on every x axis
        low, high = plot.viewRange()[0]
        assert low < first and last < high and high - low < 1.1 * (last - first)
    status = window.status_label.text()
    assert "completed" in status and f"point {SHORT.n_points} of {SHORT.n_points}" in status
    assert not window.pause_button.isEnabled() and not window.abort_button.isEnabled()


def test_pause_resume_and_abort_buttons_drive_the_runner(qtbot, sim):
    simulated, rig = sim
    window = _window(qtbot, _runner(sim, LONG))
    window.start()
    qtbot.waitUntil(lambda: window.trace.measured >= 2, timeout=3000)
    qtbot.mouseClick(window.pause_button, Qt.MouseButton.LeftButton)
    assert window.pause_button.text() == "Resume"
    qtbot.waitUntil(lambda: window.run_status.startswith("paused"), timeout=3000)
    assert not simulated.generator.output_on        # ramped down and off while paused
    held = window.trace.measured
    qtbot.wait(200)
    assert window.trace.measured == held
    qtbot.mouseClick(window.pause_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: window.trace.measured > held, timeout=3000)
    assert window.run_status == "running" and window.pause_button.text() == "Pause"
    qtbot.waitUntil(lambda: " left" in window.status_label.text(), timeout=2000)
    assert f"of {LONG.n_points}" in window.status_label.text()
    with qtbot.waitSignal(window.run_finished, timeout=5000):
        qtbot.mouseClick(window.abort_button, Qt.MouseButton.LeftButton)
    summary = window.result()
    assert summary.status == "aborted" and summary.reason == "aborted by the operator (live view)"
    assert held < summary.n_points < LONG.n_points
    assert not simulated.generator.output_on


def test_pause_pressed_as_the_run_ends_shows_the_refusal_and_keeps_the_window(qtbot, sim):
    window = _window(qtbot, _runner(sim, SHORT))
    with qtbot.waitSignal(window.run_finished, timeout=5000):
        window.start()
    window._toggle_pause()                  # the click that raced the run's end
    assert window.log_label.text() == "error: cannot pause the run: it has completed; start a new run"
    assert window.pause_button.text() == "Pause"


def test_log_messages_show_under_the_plots(qtbot, sim):
    window = _window(qtbot, _runner(sim, SHORT))
    window.bridge.subscriber(LogMessage("warning", "point 3 (1000 Hz): overload on force"))
    qtbot.waitUntil(lambda: window.log_label.text() != "", timeout=2000)
    assert window.log_label.text() == "warning: point 3 (1000 Hz): overload on force"


def test_redraws_slow_down_when_drawing_takes_the_gui_thread_too_long(qtbot):
    window = LiveSweepWindow(None, redraw_hz=20.0)
    qtbot.addWidget(window)
    pacer = window._pacer
    pacer.start()
    pacer.stop()
    start = time.thread_time()
    while time.thread_time() - start < 0.03:   # a frame costing 30 ms of CPU
        pass
    pacer.tick()
    assert 0.03 / GUI_CPU_SHARE <= pacer.timer.interval() / 1000 <= 1.0
    pacer.tick()                                           # a cheap frame: back to 20 Hz
    assert pacer.timer.interval() == 50


def test_closing_mid_sweep_aborts_safely_and_storage_keeps_every_point(qtbot, sim, tmp_path):
    simulated, rig = sim
    path = tmp_path / "run.h5"
    window = _window(qtbot, _runner(sim, LONG, RunRecorder(RunFileWriter(path, SAMPLE, LoadState()))))
    window.start()
    qtbot.waitUntil(lambda: window.trace.measured >= 3, timeout=3000)
    window.close()
    assert not window.running and not window.isVisible()
    summary = window.result()
    assert summary.status == "aborted" and "closed" in summary.reason
    assert 3 <= summary.n_points < LONG.n_points
    assert not simulated.generator.output_on
    assert rig.generator.query("OUTP?") == "0"
    stored = read_run(path)
    assert stored.status == "aborted" and stored.completed_points == summary.n_points


def test_closing_while_an_instrument_hangs_keeps_the_window_until_the_sweep_stopped(qtbot, sim):
    simulated, rig = sim
    window = _window(qtbot, _runner(sim, LONG))
    window.start()
    qtbot.waitUntil(lambda: window.trace.measured >= 3, timeout=3000)
    window.stop_timeout_s = 0.2
    stall = Fault("stall", match=".", at=1, duration_s=2.0)
    simulated.faults["digitizer"].add(stall)
    qtbot.waitUntil(lambda: bool(stall.fired), timeout=3000)
    window.close()          # the runner is waiting for the digitizer's answer
    assert window.isVisible() and window.running
    assert window.status_label.text().startswith(
        "still stopping after 0.2 s (an instrument not answering?); close again to keep waiting")
    qtbot.waitUntil(lambda: not window.running, timeout=30_000)
    window.close()
    assert not window.isVisible() and not simulated.generator.output_on


def test_run_with_live_view_returns_the_summary_and_closes(qtbot, sim):
    rec = Recorder()
    summary = run_with_live_view(_runner(sim, SHORT, rec), start_index=10)
    assert summary.status == "completed" and summary.n_points == SHORT.n_points - 10
    assert [p.index for p in rec.points] == list(range(10, SHORT.n_points))


def test_run_with_live_view_reraises_what_the_runner_raised(qtbot, sim):
    simulated, rig = sim
    too_hard = SweepSettings(level_kind="displacement", level_value=1e-6)
    runner = SweepRunner(rig, FrequencyPlan(100.0, 15000.0, 100.0), too_hard,
                         cup_mass=simulated.plant.cup_mass_kg, clock=rig.clock)
    with pytest.raises(PlanError, match="m/s\\^2"):
        run_with_live_view(runner)
    assert not simulated.generator.output_on


def test_ctrl_c_during_the_live_view_aborts_the_sweep(qtbot, sim):
    simulated, rig = sim

    def hook(event):
        if isinstance(event, PointMeasured) and event.index == 3:
            _thread.interrupt_main()

    summary = run_with_live_view(_runner(sim, LONG, Recorder(hook)))
    assert summary.status == "aborted" and "Ctrl-C" in summary.reason
    assert summary.n_points < LONG.n_points
    assert not simulated.generator.output_on

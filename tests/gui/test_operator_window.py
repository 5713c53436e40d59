"""The operator's window driving a campaign on the fast simulated rig, as an operator would."""

import contextlib
import os
import signal
import time

import numpy as np
import pyqtgraph as pg
import pytest
from PySide6.QtCore import QPoint, Qt, QTimer
from PySide6.QtTest import QTest
from PySide6.QtWidgets import QApplication

from effmass.app.calibration.cup_mass import CupMassCalibration
from effmass.app.campaign import Campaign
from effmass.app.gui.analysis_views import FIGURES, plus_minus
from effmass.app.gui.main_window import OperatorWindow
from effmass.app.gui.stop_signals import window_stops_on_signals
from effmass.app.multisine_sweep import MultisineOptions
from effmass.app.plan import MODES
from effmass.app.records import CalibrationRecord
from effmass.app.storage.reader import read_run
from effmass.simulators.control import ControlClient
from effmass.simulators.faults import Fault
from tests.gui.operator import PLAN, prepared_campaign, save_screenshot

# Generous: the machine may be loaded (a wait ends as soon as its condition holds).
WAIT_MS = 30_000
FINISH_MS = 120_000


@contextlib.contextmanager
def window_on(simulated, rig):
    """The operator's window on ``rig``, the simulator's control port as the operator's hands;
    any sweep still running at the end is aborted and waited for before the window closes."""
    with ControlClient.from_address(simulated.resources["control"]) as hands:
        window = OperatorWindow(rig, hands=hands, stop_timeout_s=10.0)
        window.show()
        try:
            yield window
        finally:
            # Not qtbot.addWidget: pytest-qt closes its widgets before the fixtures' teardown,
            # and closing mid-sweep asks the operator (a modal box no test would answer).
            window.worker.abort("test ended")
            assert window.worker.wait(30.0), "the sweep did not stop within 30 s of an abort"
            window.close()
            window.deleteLater()


@pytest.fixture
def operator(qtbot, sim, tmp_path):
    """(window, simulated rig, campaign folder): the window on the rig, no campaign open."""
    simulated, rig = sim
    folder = tmp_path / "campaign"
    prepared_campaign(folder, simulated, rig)
    with window_on(simulated, rig) as window:
        yield window, simulated, folder


def _type(qtbot, field, text):
    field.edit.clear()
    qtbot.keyClicks(field.edit, text)


def _click(qtbot, button):
    qtbot.mouseClick(button, Qt.MouseButton.LeftButton)


def _finish(qtbot, window, action):
    with qtbot.waitSignal(window.worker.finished, timeout=FINISH_MS):
        action()
    return window.last_result


def _answer_soon(key):
    """Answer the question the window is about to ask (a modal box) with the key of a
    button's mnemonic, as an operator may (not ``box.button(...).click()``: the static
    QMessageBox.question makes its buttons in C++, and a Python wrapper of an earlier box's
    deleted button at the same address can come back for them)."""
    QTimer.singleShot(50, lambda: QTest.keyClick(QApplication.activeModalWidget(), key))


def _assert_left_axes_clear_of_their_labels(figure):
    """Every left axis of ``figure`` (drawn) is as wide as its widest tick label, the tick's
    offset and its axis label need (pyqtgraph's own sum): the label overlaps no tick text."""
    for item in figure.ci.items:
        if isinstance(item, pg.PlotItem):
            axis = item.getAxis("left")
            needed = (axis.textWidth + axis.style["tickTextOffset"][0]
                      + max(0, axis.style["tickLength"]) + 0.8 * axis.label.boundingRect().height())
            assert axis.textWidth > 0 and axis.width() >= needed, (axis.labelText, axis.width(),
                                                                   needed)


def _start_at_one_turn(qtbot, window, folder):
    """Open the campaign, start a run at 1 cap turn and wait for its first points."""
    window.campaign_panel.open_campaign(folder)
    _type(qtbot, window.campaign_panel.turns, "1")
    _click(qtbot, window.start_button)
    qtbot.waitUntil(lambda: window.live.trace.measured >= 3, timeout=WAIT_MS)


def _cell(table, row, col):
    return table.item(row, col).text()


def test_an_operator_runs_a_campaign_from_the_window(qtbot, operator):
    window, simulated, folder = operator
    panel = window.campaign_panel
    assert not window.start_button.isEnabled()
    assert window.why_label.text() == "cannot start: open or create a campaign first (Campaign tab)"
    save_screenshot(window, "instruments")
    table = window.instruments.table
    rows = {_cell(table, r, 0): r for r in range(table.rowCount())}
    assert _cell(table, rows["generator"], 2).startswith("Agilent Technologies,335")
    assert _cell(table, rows["generator"], 3) == "off"
    assert _cell(table, rows["generator"], 4) == "empty"
    # The stand has no *IDN?: its identity names it, its status and the gauge's force unit.
    assert _cell(table, rows["press"], 2) == ("Mark-10 ESM303 stand + force gauge (status SC: "
                                              "stopped, PC control; gauge in N)")

    assert panel.turns.message.text() == "" and panel.turns.problem   # not edited yet
    _type(qtbot, panel.turns, "1")
    assert panel.turns.problem == "open or create a campaign first"
    assert panel.turns.message.text() == panel.turns.problem
    panel.folder_edit.setText(str(folder))
    _click(qtbot, panel.open_button)
    window.tabs.setCurrentWidget(panel)
    assert panel.runs_table.rowCount() == 0
    _type(qtbot, panel.turns, "one")
    assert panel.turns.message.text() == "'one' is not a number of turns"
    assert not window.start_button.isEnabled()
    assert window.why_label.text() == "cannot start: cap turns: 'one' is not a number of turns"
    _type(qtbot, panel.turns, "50")
    assert "outside the calibrated range" in panel.turns.message.text()
    _type(qtbot, panel.turns, "1")
    campaign = Campaign.open(folder)
    load = campaign.load_for_turns(1.0)
    assert panel.turns.message.text() == f"-> {load.stress_pa / 1e3:.1f} kPa on the load branch"
    assert window.start_button.isEnabled() and window.why_label.text() == ""
    save_screenshot(window, "campaign")

    # Start, watch points arrive, pause (shaker off, nothing measured), resume, abort.
    _click(qtbot, window.start_button)
    trace = window.live.trace
    qtbot.waitUntil(lambda: trace.measured >= 5, timeout=WAIT_MS)
    assert simulated.plant.cap_turns == pytest.approx(1.0)   # the simulated hand turned the cap
    _click(qtbot, window.pause_button)
    assert window.pause_button.text() == "Resume"
    qtbot.waitUntil(lambda: window.run_status.startswith("paused"), timeout=WAIT_MS)
    assert not simulated.generator.output_on
    held, left = trace.measured, trace.seconds_left()
    qtbot.wait(300)
    assert trace.measured == held
    assert trace.seconds_left() == pytest.approx(left)        # a pause does not count as time left
    # The progress bar shows the redraw after the points it counts (up to a second later).
    qtbot.waitUntil(lambda: window.progress.value() == held, timeout=WAIT_MS)
    assert f"{held} of 301 points" in window.progress.format()
    _click(qtbot, window.pause_button)
    qtbot.waitUntil(lambda: trace.measured > held, timeout=WAIT_MS)
    entry = _finish(qtbot, window, lambda: _click(qtbot, window.abort_button))
    assert entry.status == "aborted" and held < entry.completed_points < PLAN.n_points
    assert not simulated.generator.output_on
    stored = read_run(folder / entry.file)
    assert stored.completed_points == entry.completed_points == trace.measured
    assert _cell(panel.runs_table, 0, 4) == "aborted"
    assert window.start_button.text() == "Continue run 1" and window.start_button.isEnabled()
    save_screenshot(window, "live_sweep_aborted")

    # Start again: the aborted run is finished from its stored points.
    entry = _finish(qtbot, window, lambda: _click(qtbot, window.start_button))
    assert entry.status == "completed" and entry.completed_points == PLAN.n_points
    stored = read_run(folder / entry.file)
    curves = window.live.plots.curves
    measured = np.isfinite(stored.mass.real)
    np.testing.assert_array_equal(curves["M1"].xData[-10:], stored.f_hz[measured][-10:])
    np.testing.assert_array_equal(curves["M2"].yData[-10:], stored.mass.imag[measured][-10:])

    # A second cap setting, over the first run.
    _type(qtbot, panel.turns, "2")
    second = _finish(qtbot, window, lambda: _click(qtbot, window.start_button))
    assert second.status == "completed" and second.index == 2
    stored = read_run(folder / second.file)
    np.testing.assert_array_equal(curves["M1"].xData, stored.f_hz)
    np.testing.assert_array_equal(curves["M1"].yData, stored.mass.real)
    upper = window.live.plots.bands["M2"].upper.getData()[1]
    np.testing.assert_allclose(upper, stored.mass.imag + stored.mass_std)
    [(label, m1, _)] = window.live.plots.overlays
    assert label == f"{campaign.stress_for_turns(1.0) / 1e3:.0f} kPa"
    assert m1.xData.size == PLAN.n_points
    assert window.live.context_label.text().startswith(f"file {folder / second.file}")
    assert "cap 2 turns" in window.live.context_label.text()
    assert window.live.scope.curves["force"].xData.size > 10
    axes = {n: p.getAxis("left").labelText for n, p in window.live.plots.plots.items()}
    assert axes["M1"] == "M1 (kg)" and axes["M2"] == "M2 (kg)"
    assert [_cell(panel.runs_table, r, 4) for r in range(2)] == ["completed", "completed"]
    save_screenshot(window, "live_sweep")

    # The analysis views of the two stored runs; a click on a run shows its fit.
    window.tabs.setCurrentWidget(window.analysis)
    _click(qtbot, window.analysis.analyse_button)
    analysis = window.analysis.analysis
    assert window.analysis.message.text() == "2 runs analysed, std with the free damping model"
    assert window.analysis.run_list.count() == 2
    assert set(window.analysis.views) == {"spectra", "fit", "poles", "scaling", "collapse", "paths"}
    window.analysis.run_list.setCurrentRow(1)
    fit_view = window.analysis.views["fit"]
    selected = window.analysis.runs[1]
    assert selected.spectrum.stress_pa == pytest.approx(second.stress_pa)
    model = [c for c in fit_view.ci.getItem(1, 0).listDataItems() if c.name() == "M2 model"]
    np.testing.assert_array_equal(model[0].yData, selected.fit.reconstructed.imag)
    assert analysis.scaling is not None
    characteristic = analysis.scaling.characteristic
    table = window.analysis.views["scaling"].ci.getItem(0, 0).text
    assert "<td style='padding: 0 12px'>this campaign (2 runs, r² " in table
    assert plus_minus(characteristic.omega_prime, characteristic.omega_prime_std) in table
    for name in window.analysis.views:
        window.analysis.tabs.setCurrentWidget(window.analysis.views[name])
        save_screenshot(window, f"analysis_{name}")
        _assert_left_axes_clear_of_their_labels(window.analysis.views[name])
    for make in FIGURES.values():      # as `effmass figures` lays them out
        figure = make(analysis)
        figure.show()
        QApplication.processEvents()
        figure.grab()
        _assert_left_axes_clear_of_their_labels(figure)
        figure.close()
        figure.deleteLater()

    # The same views as files, headless, from the campaign folder.
    from effmass.app.cli import main
    out = folder.parent / "figures"
    assert main(["figures", str(folder), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {f"{n}.{s}" for n in window.analysis.views for s in ("png", "svg")}
    assert all((out / n).stat().st_size > 1000 for n in names)
    assert (out / "poles.svg").read_text().lstrip().startswith("<?xml")
    assert "(damping: free)" in (out / "fit.svg").read_text()     # the model the std is of


def test_closing_mid_sweep_asks_then_stops_safely_with_every_point_kept(qtbot, operator):
    window, simulated, folder = operator
    _start_at_one_turn(qtbot, window, folder)
    _answer_soon(Qt.Key.Key_N)
    window.close()
    assert window.isVisible() and window.worker.running       # "No": the sweep goes on
    _answer_soon(Qt.Key.Key_Y)
    window.close()
    assert not window.isVisible() and not window.worker.running
    assert not simulated.generator.output_on
    stored = read_run(folder / Campaign.open(folder).runs[0].file)
    assert stored.status == "aborted" and stored.completed_points >= 3


def test_closing_while_an_instrument_hangs_keeps_the_window_until_the_sweep_stopped(qtbot, operator):
    window, simulated, folder = operator
    _start_at_one_turn(qtbot, window, folder)
    window.stop_timeout_s = 0.2
    stall = Fault("stall", match=".", at=1, duration_s=2.0)
    simulated.faults["digitizer"].add(stall)
    qtbot.waitUntil(lambda: bool(stall.fired), timeout=WAIT_MS)
    _answer_soon(Qt.Key.Key_Y)
    window.close()          # the runner is waiting for the digitizer's answer
    assert window.isVisible() and window.worker.running
    assert window.status_label.text().startswith(
        "still stopping after 0.2 s (an instrument not answering?); close again to keep waiting")
    qtbot.waitUntil(lambda: not window.worker.running, timeout=FINISH_MS)
    window.close()
    assert not window.isVisible() and not simulated.generator.output_on
    assert Campaign.open(folder).runs[0].completed_points >= 3


def test_calibrations_from_the_window_then_a_new_campaign_from_them(qtbot, sim, tmp_path):
    simulated, rig = sim
    with window_on(simulated, rig) as window:
        cal = window.calibrations
        window.tabs.setCurrentWidget(cal)
        assert not cal.cup_button.isEnabled()
        assert "calibrations folder: enter the folder" in cal.why_label.text()
        assert cal.folder.message.text() == ""      # nothing typed yet: no red beside it
        _click(qtbot, cal.cup_button)               # pressed although disabled: it says why
        assert cal.folder.message.text() == cal.folder.problem == ("enter the folder the "
                                                                  "calibration records go to")
        _type(qtbot, cal.folder, str(tmp_path / "cal"))
        assert cal.cup_button.isEnabled() and not cal.mass_button.isEnabled()
        assert "sweep the empty cup first" in cal.why_label.text()

        _finish(qtbot, window, lambda: _click(qtbot, cal.cup_button))
        assert cal.cup is not None and (tmp_path / "cal" / "cup_mass.json").exists()
        assert cal.results["cup"].text().startswith(f"M_c = {cal.cup.mass_kg * 1e3:.3f} +- ")
        assert cal.cup.mass_kg == pytest.approx(simulated.plant.cup_mass_kg, rel=0.01)
        assert window.live.trace.measured == 149          # the sweep was drawn live
        written = CupMassCalibration.from_record(CalibrationRecord.load(tmp_path / "cal" / "cup_mass.json"))
        assert written.mass_kg == cal.cup.mass_kg and written.std_kg == cal.cup.std_kg
        swept = read_run(tmp_path / "cal" / "cup_empty.h5")
        assert swept.status == "completed" and swept.completed_points == 149
        np.testing.assert_array_equal(window.live.plots.curves["M1"].yData, swept.mass.real)
        drawn = [c for c in cal.plots["cup"].listDataItems() if c.xData.size > 2]
        np.testing.assert_array_equal(drawn[0].yData, swept.mass.real)

        _finish(qtbot, window, lambda: _click(qtbot, cal.mass_button))
        assert cal.check.passed and cal.results["mass"].text().startswith("PASSED: worst ")
        [band] = [i for i in cal.plots["mass"].items if type(i).__name__ == "FillBetweenItem"]
        low, high = (c.getData()[1] for c in (band.curves[0], band.curves[1]))
        m = cal.known_mass.value
        np.testing.assert_allclose([low.min(), high.max()], [m * 0.98, m * 1.02])
        check = CalibrationRecord.load(tmp_path / "cal" / "known_mass.json")
        assert check.kind == "sensor_check" and check == cal.check.record
        assert read_run(tmp_path / "cal" / "known_mass.h5").completed_points == 149
        with ControlClient.from_address(simulated.resources["control"]) as look:
            assert look.query("SAMPle:LOAD?") == "PRES"      # the sample is back in the cup

        # The abort button stops a press cycle too: the stand stops, nothing is saved.
        # (pressed at once: on simulated time a whole cycle can end before a frame is drawn)
        stopped = _finish(qtbot, window, lambda: (_click(qtbot, cal.press_button),
                                                  _click(qtbot, window.abort_button)))
        assert "press cycle stopped (aborted by the operator" in str(stopped)
        assert window.status_label.text().startswith("stopped: press cycle stopped")
        assert simulated.press.direction == 0 and not (tmp_path / "cal" / "press.json").exists()

        _type(qtbot, cal.force_limit, "2500")
        _finish(qtbot, window, lambda: _click(qtbot, cal.press_button))
        assert cal.results["press"].text().startswith(f"alpha = {cal.press.alpha:.4f} +- ")
        x, stress = cal._press_curve.xData, cal._press_curve.yData
        assert x.size > 20 and stress.max() > 0.9 * 2500 / (np.pi * 0.0127**2)
        press = CalibrationRecord.load(tmp_path / "cal" / "press.json")
        assert press == cal.press.record and press.kind == "press"
        drawn = cal.plots["press"].listDataItems()
        assert cal._press_curve not in drawn          # the live curve gave way to the fit's
        np.testing.assert_array_equal(drawn[0].yData, press.array("load_stress_pa"))
        np.testing.assert_array_equal(drawn[1].xData, press.array("unload_displacement_m"))
        window.tabs.setCurrentWidget(cal)
        save_screenshot(window, "calibrations")

        panel = window.campaign_panel
        window.tabs.setCurrentWidget(panel)
        assert panel.cup_file.value == tmp_path / "cal" / "cup_mass.json"
        assert panel.press_file.value == tmp_path / "cal" / "press.json"
        assert not panel.create_button.isEnabled()
        assert panel.create_reason.text() == ("cannot create yet: enter the campaign folder "
                                             "above")
        empty = [f for f in panel.create_fields if f.problem]
        assert [f.label for f in empty] == ["material", "static mass M0 (kg)"]
        assert [f.message.text() for f in empty] == ["", ""]      # not edited yet
        _click(qtbot, panel.create_button)
        assert [f.message.text() for f in empty] == [f.problem for f in empty]
        panel.folder_edit.setText(str(tmp_path / "new"))
        _type(qtbot, panel.material, "tungsten powder")
        _type(qtbot, panel.static_mass, "-1")
        assert panel.static_mass.message.text() == "-1 kg: must be a positive number"
        _type(qtbot, panel.static_mass, "0.1019")
        _type(qtbot, panel.step_hz, "500")
        assert panel.create_button.isEnabled()
        _click(qtbot, panel.create_button)
        made = Campaign.open(tmp_path / "new")
        assert made.plan.step_hz == 500.0 and made.sample.static_mass_kg == 0.1019
        assert made.cup_mass.mass_kg == cal.cup.mass_kg
        assert panel.campaign is not None and panel.runs_table.rowCount() == 0
        window.close()


def test_the_campaign_tab_measures_the_next_run_in_the_mode_chosen(qtbot, operator):
    window, simulated, folder = operator
    panel = window.campaign_panel
    panel.open_campaign(folder)
    window.tabs.setCurrentWidget(panel)
    assert [panel.mode.itemText(i) for i in range(panel.mode.count())] == list(MODES)
    assert panel.mode.currentText() == "standard" and panel.mode_note.text() == MODES["standard"]
    assert not panel.target.isEnabled() and not panel.budget.isEnabled()
    QApplication.processEvents()
    # Each form's entries line up (their captions are as wide as the widest).
    for entries in ([f.edit for f in panel.create_fields],
                    [panel.turns.edit, panel.mode, panel.target.edit, panel.budget.edit]):
        assert len({e.mapTo(panel, QPoint(0, 0)).x() for e in entries}) == 1
    _type(qtbot, panel.turns, "1")
    panel.mode.setCurrentText("adaptive")
    assert panel.target.isEnabled() and panel.budget.isEnabled()
    assert not window.start_button.isEnabled()
    assert window.why_label.text() == ("cannot start: adaptive mode: an adaptive sweep needs a "
                                       "target uncertainty (--target-uncertainty) or a time "
                                       "budget (--time-budget-s)")
    _type(qtbot, panel.target, "2")
    assert panel.target.message.text() == ("2: a relative std of |omega*| is between 0 and 1 "
                                           "(0.002: 0.2 %)")
    assert window.why_label.text().startswith("cannot start: adaptive mode: target uncertainty")
    _type(qtbot, panel.target, "0.002")
    assert panel.target.message.text() == "0.20% of |f*|"
    assert window.start_button.isEnabled()
    save_screenshot(window, "campaign_adaptive")
    _type(qtbot, panel.budget, "20")

    # The fields each mode takes are MODE_OPTIONS'; a disabled field's text is not used.
    panel.mode.setCurrentText("combined")
    assert panel.target.isEnabled() and not panel.budget.isEnabled()
    assert panel.sweep_mode() == {"mode": "combined",
                                  "options": MultisineOptions(target_rel_std=0.002)}
    assert panel.next_run_fields() == (panel.turns, panel.target)
    panel.mode.setCurrentText("multisine")
    assert panel.target.isEnabled() and panel.budget.isEnabled()
    _type(qtbot, panel.target, "0.5")
    assert panel.sweep_mode() == {"mode": "multisine", "options": MultisineOptions(
        target_rel_std=0.5, time_budget_s=20.0)}
    assert window.start_button.isEnabled()
    # A multisine cannot pause: Pause is refused (and said so) during its records.
    with qtbot.waitSignal(window.worker.finished, timeout=FINISH_MS):
        _click(qtbot, window.start_button)
        qtbot.waitUntil(lambda: "multisine record" in window.log_label.text(), timeout=WAIT_MS)
        _click(qtbot, window.pause_button)
        refusal, pause = window.log_label.text(), window.pause_button.text()
    assert refusal.startswith("error: a multisine cannot pause"), refusal
    assert pause == "Pause"
    entry = window.last_result
    assert entry.mode == "multisine" and entry.status == "completed"
    assert Campaign.open(folder).runs[0].mode == "multisine"
    stored = read_run(folder / entry.file)
    assert stored.plan["mode"] == "multisine"
    # The target and budget typed are the multisine's, in the run file beside the std reached.
    meta = stored.run["metadata"]
    assert (meta["target_rel_std"], meta["time_budget_s"]) == (0.5, 20.0)
    assert 0 < meta["achieved_rel_std"] <= 0.5 and meta["target_stop"] == "target reached"
    assert _cell(panel.runs_table, 0, 6) == "multisine"
    assert not simulated.generator.output_on

    panel.mode.setCurrentText("adaptive")      # the options typed before are kept
    _type(qtbot, panel.target, "0.002")
    _type(qtbot, panel.turns, "2")
    entry = _finish(qtbot, window, lambda: _click(qtbot, window.start_button))
    assert entry.mode == "adaptive" and entry.status == "completed" and entry.index == 2
    assert _cell(panel.runs_table, 1, 6) == "adaptive"
    assert not simulated.generator.output_on


def test_an_instrument_that_drops_out_pauses_the_sweep_with_its_points_kept(qtbot, operator):
    window, simulated, folder = operator
    window.campaign_panel.open_campaign(folder)
    _type(qtbot, window.campaign_panel.turns, "1")
    # The scope reboots at its 40th waveform transfer and refuses connections meanwhile.
    simulated.faults["digitizer"].add(Fault("refuse", match="DATA", at=40, duration_s=600.0))
    failed = _finish(qtbot, window, lambda: _click(qtbot, window.start_button))
    assert "digitizer" in str(failed)
    assert window.status_label.text().startswith("paused: an instrument stopped answering")
    assert "restart" not in window.status_label.text()     # it says 'Continue run 1' below
    assert not simulated.generator.output_on
    run = Campaign.open(folder).runs[0]
    kept = read_run(folder / run.file)
    assert 0 < kept.completed_points < PLAN.n_points
    assert window.log_label.text() == (f"{kept.completed_points} points of run 1 are kept in "
                                       f"{folder / run.file}; fix the cause, then press "
                                       "'Continue run 1'")
    assert window.start_button.text() == "Continue run 1" and window.start_button.isEnabled()
    save_screenshot(window, "live_sweep_instrument_dropped")

    simulated.faults["digitizer"].clear()       # the scope is back
    entry = _finish(qtbot, window, lambda: _click(qtbot, window.start_button))
    assert entry.status == "completed" and entry.completed_points == PLAN.n_points
    stored = read_run(folder / entry.file)
    n = kept.completed_points
    np.testing.assert_array_equal(stored.mass[:n], kept.mass[:n])   # the kept points, unchanged
    assert np.isfinite(stored.mass).all() and not simulated.generator.output_on


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_a_stop_signal_stops_the_sweep_safely_and_closes_the_window(qtbot, operator, signum):
    window, simulated, folder = operator
    window.campaign_panel.open_campaign(folder)
    _type(qtbot, window.campaign_panel.turns, "1")
    before = signal.getsignal(signum)
    with window_stops_on_signals(window):
        _click(qtbot, window.start_button)
        qtbot.waitUntil(lambda: window.live.trace.measured >= 3, timeout=WAIT_MS)
        os.kill(os.getpid(), signum)
        qtbot.waitUntil(lambda: not window.isVisible(), timeout=FINISH_MS)
    assert window.signalled == signum.name and not window.worker.running
    assert not simulated.generator.output_on
    stored = read_run(folder / Campaign.open(folder).runs[0].file)
    assert stored.status == "aborted" and stored.completed_points >= 3
    assert signal.getsignal(signum) == before     # the handler before the block is back


def test_abort_stops_a_multisine_run_with_the_output_read_back_off(qtbot, operator):
    """Abort while the multisine's records are measured: the drive goes off at once (the
    reply guard cuts it during a record's wait), the safe path reads the output back off, the
    run file and the campaign say "aborted" and so does the window."""
    window, simulated, folder = operator
    window.campaign_panel.open_campaign(folder)
    window.campaign_panel.mode.setCurrentText("multisine")
    _type(qtbot, window.campaign_panel.turns, "1")
    _click(qtbot, window.start_button)
    qtbot.waitUntil(lambda: simulated.generator.output_on
                    and "multisine record" in window.log_label.text(), timeout=WAIT_MS)
    with qtbot.waitSignal(window.worker.finished, timeout=FINISH_MS):
        _click(qtbot, window.abort_button)
        t_abort = time.monotonic()
        # Polled on the test's thread: the window's own thread is not needed for the drive off.
        while simulated.generator.output_on and time.monotonic() - t_abort < 10.0:
            time.sleep(0.002)
        off_s = time.monotonic() - t_abort
    entry = window.last_result
    assert not simulated.generator.output_on and window.rig.output_off_verified
    assert off_s < 1.0, f"the output went off {off_s:.2f} s after Abort"
    assert entry.status == "aborted" and entry.mode == "multisine"
    stored = read_run(folder / entry.file)
    assert stored.status == "aborted"
    assert stored.run["metadata"]["stop_reason"] == "aborted by the operator (window)"
    assert window.status_label.text() == f"run 1: {entry.file} aborted ({entry.completed_points} points)"

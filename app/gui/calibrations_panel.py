"""The Calibrations panel: the empty-cup sweep and its M_c, the press load/unload cycle with
its power-law fit and alpha, and the known-mass check with its tolerance band.

The sweeps are the same calibration sweeps as ``effmass calibrate-cup`` and ``check-mass``
(:func:`app.recording.calibration_sweep`), run on the window's worker and drawn live on the
Live sweep tab; the press cycle is :func:`app.calibration.press_data.record_press_cycle`,
each reading drawn here as it arrives. Records are saved as JSON in the chosen folder, and
the new-campaign form is filled with them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtWidgets import QGridLayout, QLabel, QPushButton, QVBoxLayout, QWidget

from effmass.app.calibration.cup_mass import CupMassCalibration, cup_mass_from_run
from effmass.app.calibration.press import CUP_INNER_DIAMETER_M, calibrate_press
from effmass.app.calibration.press_data import PressProcedure, record_press_cycle
from effmass.app.calibration.sensor_check import check_known_mass
from effmass.app.errors import CalibrationError, StorageError
from effmass.app.gui.fields import CheckedField, align_captions, positive_number, reveal_on_press
from effmass.app.gui.sweep_plots import fast_curve, plain_axes
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import calibration_sweep
from effmass.app.records import CalibrationRecord
from effmass.common.stress_path import LoadBranch

PRESS_AXIS_LIVE = "crosshead travel from the start of the cycle (m)"
PRESS_AXIS_DONE = "displacement from first contact (m)"

#: Relative tolerance of the known-mass check (as ``effmass check-mass``).
KNOWN_MASS_TOLERANCE = 0.02


def _folder(text: str) -> tuple[Path, str]:
    if not text:
        raise ValueError("enter the folder the calibration records go to")
    return Path(text), ""


def _new_file(path: Path) -> Path:
    if path.exists():
        raise StorageError(f"{path} exists already; choose a new calibrations folder (results "
                           "are never overwritten)")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


class CalibrationsPanel(QWidget):
    """Buttons, fields and result plots of the three calibrations.

    Parameters
    ----------
    window : OperatorWindow
        Runs the jobs (:meth:`OperatorWindow.run_job`); gives the rig, the simulated
        operator's hands (None on hardware) and the event subscriber.

    Attributes
    ----------
    cup : CupMassCalibration or None
    check : SensorCheck or None
    press : PressCalibration or None
    plots : dict of str -> PlotItem
        "cup", "mass", "press".
    """

    _reading = Signal(float, float)

    def __init__(self, window, parent=None):
        super().__init__(parent)
        self.window = window
        self.cup = self.check = self.press = None
        self.folder = CheckedField("calibrations folder", _folder)
        self.step_hz = CheckedField("sweep step (Hz)", positive_number("Hz"), "100")
        self.known_mass = CheckedField("known mass (kg)", positive_number("kg"), "0.1")
        self.force_limit = CheckedField("press turn-around force (N)", positive_number("N"), "2500")
        self.cup_button = QPushButton("Sweep the empty cup")
        self.mass_button = QPushButton("Check the known mass")
        self.press_button = QPushButton("Press load/unload cycle")
        self.cup_button.clicked.connect(self.start_cup)
        self.mass_button.clicked.connect(self.start_known_mass)
        self.press_button.clicked.connect(self.start_press)
        self.fields = (self.folder, self.step_hz, self.known_mass, self.force_limit)
        align_captions(f.caption for f in self.fields)
        for button in (self.cup_button, self.mass_button, self.press_button):
            reveal_on_press(button, lambda: self.fields)
        self.results = {name: QLabel("not measured in this session") for name in ("cup", "mass", "press")}
        plots = pg.GraphicsLayoutWidget()
        plots.setBackground("#101010")
        self.plots = {}
        for col, (name, left, bottom) in enumerate((
                ("cup", "M1 of the empty cup (kg)", "frequency (Hz)"),
                ("mass", "M1 of the known mass (kg)", "frequency (Hz)"),
                ("press", "stress (Pa)", PRESS_AXIS_DONE))):
            self.plots[name] = plots.addPlot(row=0, col=col)
            plain_axes(self.plots[name], left, bottom)
            self.plots[name].getAxis("left").setWidth(85)   # room for 0.05512-style ticks
        self._press_curve = fast_curve(self.plots["press"], pg.mkPen("#f0c040", width=2))
        self._readings: list[tuple[float, float]] = []
        self._press_timer = QTimer(self)
        self._press_timer.setInterval(100)
        self._press_timer.timeout.connect(self._draw_readings)
        self._reading.connect(self._on_reading, Qt.ConnectionType.QueuedConnection)
        grid = QGridLayout()
        for row, field in enumerate(self.fields):
            grid.addWidget(field, row, 0, 1, 3)
            field.changed.connect(self.update_buttons)
        for col, (button, name) in enumerate(((self.cup_button, "cup"), (self.mass_button, "mass"),
                                              (self.press_button, "press"))):
            grid.addWidget(button, 4, col)
            grid.addWidget(self.results[name], 5, col)
            self.results[name].setWordWrap(True)
        self.why_label = QLabel("")
        layout = QVBoxLayout(self)
        layout.addLayout(grid)
        layout.addWidget(self.why_label)
        layout.addWidget(plots, stretch=1)
        self.update_buttons()

    # -- state ----------------------------------------------------------------------------------
    def _cup_record(self) -> CupMassCalibration | None:
        if self.cup is not None:
            return self.cup
        path = self.folder.value / "cup_mass.json" if self.folder.value else None
        if path is not None and path.exists():
            return CupMassCalibration.from_record(CalibrationRecord.load(path))
        return None

    def update_buttons(self) -> None:
        problems = [f"{f.label}: {f.problem}" for f in self.fields if f.problem]
        if self.window.worker.running:
            problems.insert(0, "a sweep or cycle is running")
        for button in (self.cup_button, self.mass_button, self.press_button):
            button.setEnabled(not problems)
        if not problems and self._cup_record() is None:
            self.mass_button.setEnabled(False)
            problems.append("the known-mass check needs the cup mass: sweep the empty cup first")
        self.why_label.setText("; ".join(problems))

    def _plan(self) -> FrequencyPlan:
        campaign_plan = FrequencyPlan()
        return FrequencyPlan(start_hz=campaign_plan.start_hz, stop_hz=campaign_plan.stop_hz,
                             step_hz=self.step_hz.value)

    # -- the three calibrations -----------------------------------------------------------------
    def start_cup(self) -> None:
        folder, plan, rig, hands = self.folder.value, self._plan(), self.window.rig, self.window.hands
        progress = self.window.bridge.subscriber

        def job(execute):
            if hands is not None:
                hands.load_empty_cup()
            path = _new_file(folder / "cup_empty.h5")
            run = calibration_sweep(rig, path, "empty cup", plan, SweepSettings(),
                                    progress=progress, execute=execute)
            cup = cup_mass_from_run(run)
            cup.record.save(folder / "cup_mass.json")
            return cup, run

        self.window.run_job(job, f"empty-cup calibration sweep -> {folder / 'cup_empty.h5'}",
                            self._cup_done)

    def _cup_done(self, result) -> str:
        self.cup, run = result
        plot = self.plots["cup"]
        plot.clear()
        plot.plot(run.f_hz, run.mass.real, pen=pg.mkPen("#f0c040", width=2))
        level = pg.InfiniteLine(self.cup.mass_kg, angle=0, pen=pg.mkPen("#ffffff", style=Qt.PenStyle.DashLine))
        plot.addItem(level)
        text = f"M_c = {self.cup.mass_kg * 1e3:.3f} +- {self.cup.std_kg * 1e3:.3f} g"
        self.results["cup"].setText(f"{text}; record {self.folder.value / 'cup_mass.json'}")
        self.window.campaign_panel.cup_file.edit.setText(str(self.folder.value / "cup_mass.json"))
        return text

    def start_known_mass(self) -> None:
        folder, plan, rig, hands = self.folder.value, self._plan(), self.window.rig, self.window.hands
        cup, mass_kg = self._cup_record(), self.known_mass.value
        progress = self.window.bridge.subscriber

        def job(execute):
            if hands is not None:
                hands.load_solid_mass(mass_kg)
            try:
                path = _new_file(folder / "known_mass.h5")
                run = calibration_sweep(rig, path, "solid mass", plan, SweepSettings(),
                                        cup_mass=cup.mass_at, calibrations=(cup.record,),
                                        static_mass_kg=mass_kg, progress=progress,
                                        execute=execute)
            finally:
                if hands is not None:
                    hands.load_preset_sample()
            check = check_known_mass(run.f_hz, run.mass, mass_kg, KNOWN_MASS_TOLERANCE,
                                     source=str(path))
            check.record.save(folder / "known_mass.json")
            return check, run

        self.window.run_job(job, f"known-mass check ({mass_kg * 1e3:g} g) -> "
                                 f"{folder / 'known_mass.h5'}", self._mass_done)

    def _mass_done(self, result) -> str:
        self.check, run = result
        m, tol = self.check.known_mass_kg, self.check.tolerance
        plot = self.plots["mass"]
        plot.clear()
        f = run.f_hz[np.isfinite(run.f_hz)]
        low = pg.PlotCurveItem(f, np.full(f.size, m * (1 - tol)))
        high = pg.PlotCurveItem(f, np.full(f.size, m * (1 + tol)))
        plot.addItem(pg.FillBetweenItem(low, high, brush=(90, 200, 90, 70)))
        plot.plot(run.f_hz, run.mass.real, pen=pg.mkPen("#f0c040", width=2))
        verdict = "PASSED" if self.check.passed else "FAILED"
        text = (f"{verdict}: worst {self.check.max_relative_error:.2%} at "
                f"{self.check.worst_frequency_hz:g} Hz (tolerance {tol:.0%}, band shaded)")
        self.results["mass"].setText(text)
        self.results["mass"].setStyleSheet("color: #60d060;" if self.check.passed else "color: #ff6060;")
        return text

    def start_press(self) -> None:
        folder, rig, hands = self.folder.value, self.window.rig, self.window.hands
        procedure = PressProcedure(force_limit_n=self.force_limit.value)
        emit, worker = self._reading.emit, self.window.worker
        self._readings = []

        def on_reading(travel_m, force_n):
            emit(travel_m, force_n)
            if worker.abort_reason is not None:  # the cycle stops the stand on its way out
                raise CalibrationError(f"press cycle stopped ({worker.abort_reason}); the "
                                       "plunger was stopped and nothing was saved")

        def job(execute):
            if hands is not None:
                hands.load_preset_sample()
            path = _new_file(folder / "press.json")
            press = calibrate_press(record_press_cycle(rig.press, rig.clock, procedure,
                                                       on_reading=on_reading))
            press.record.save(path)
            return press

        self.plots["press"].setLabel("bottom", PRESS_AXIS_LIVE)
        self._press_timer.start()
        self.window.run_job(job, "press load/unload cycle", self._press_done)

    def _on_reading(self, travel_m: float, force_n: float) -> None:
        self._readings.append((travel_m, force_n))

    def _draw_readings(self) -> None:
        if self._readings:
            x, f = np.array(self._readings).T
            # Live: the stand's force over the plug area, against travel from the start.
            area = np.pi * (CUP_INNER_DIAMETER_M / 2) ** 2
            self._press_curve.setData(np.abs(x - x[0]), np.abs(f) / area)

    def _press_done(self, press) -> str:
        self._press_timer.stop()
        self._draw_readings()   # the last readings (a fast cycle can end between two frames)
        self.press = press
        plot = self.plots["press"]
        # The live curve (travel from the cycle's start, approach included) gives way to the
        # branches the fit used, against displacement from first contact.
        plot.clear()
        plot.setLabel("bottom", PRESS_AXIS_DONE)
        r = press.record
        for branch, colour in ((LoadBranch.LOAD, "#f0c040"), (LoadBranch.UNLOAD, "#e8574c")):
            name = branch.value
            plot.plot(r.array(f"{name}_displacement_m"), r.array(f"{name}_stress_pa"),
                      pen=pg.mkPen(colour, width=2))
        x = r.array("load_displacement_m")
        x = x[x > 0]
        fit = r.number("prefactor_load") * x ** r.number("alpha_load")
        plot.plot(x, fit, pen=pg.mkPen("#ffffff", width=1.5, style=Qt.PenStyle.DashLine))
        text = (f"alpha = {press.alpha:.4f} +- {press.alpha_std:.2g} (load: yellow, unload: red, "
                "fit: dashed)")
        self.results["press"].setText(text)
        self.window.campaign_panel.press_file.edit.setText(str(self.folder.value / "press.json"))
        return text

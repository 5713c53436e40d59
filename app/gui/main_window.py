"""The operator's window (``effmass gui``): instruments, campaign, live sweep and analysis.

It drives the same campaign, runner and storage as ``effmass campaign turn``: a sweep is the
campaign's ``run_turn`` (or ``resume_incomplete``) on a worker thread
(:class:`~app.gui.sweep_worker.SweepWorker`), the window subscribes to the runner's events
through an :class:`~app.gui.bridge.EventBridge` and redraws on a timer at the display rate,
never per point, and less often when drawing takes more than :data:`GUI_CPU_SHARE` of the
GUI thread. The abort button is outside the tabs, always visible, always enabled.
"""

from __future__ import annotations

import datetime
from pathlib import Path

from PySide6.QtCore import Qt
from PySide6.QtWidgets import (
    QHBoxLayout,
    QLabel,
    QMainWindow,
    QMessageBox,
    QProgressBar,
    QPushButton,
    QTabWidget,
    QVBoxLayout,
    QWidget,
)

from effmass.app.errors import EffmassError, StorageError
from effmass.app.events import LogMessage, PointMeasured, RunPaused, RunResumed, RunStart, RunStop, StepRecord
from effmass.app.gui.analysis_panel import AnalysisPanel
from effmass.app.gui.bridge import EventBridge
from effmass.app.gui.calibrations_panel import CalibrationsPanel
from effmass.app.gui.campaign_panel import CampaignPanel
from effmass.app.gui.closing import stopped_in_time
from effmass.app.gui.fields import reveal_on_press
from effmass.app.gui.instruments_panel import InstrumentsPanel
from effmass.app.gui.live_panel import LivePanel
from effmass.app.gui.pacing import RedrawPacer
from effmass.app.gui.sweep_worker import SweepWorker, toggle_pause
from effmass.app.storage.reader import read_mass_curve, read_run
from effmass.drivers.errors import InstrumentError


class OperatorWindow(QMainWindow):
    """One window for a whole campaign on ``rig``.

    Parameters
    ----------
    rig : app.rig.Rig
        The opened rig (closed by the caller after the window).
    hands : optional
        The simulated operator's hands (the simulator's control client: ``cap_turns``,
        ``load_empty_cup()``, ``load_solid_mass(kg)``, ``load_preset_sample()``), used on the
        worker thread before each sweep; None on the real rig, where the operator acts.
    redraw_hz : float
        Highest redraw rate.
    stop_timeout_s : float
        How long closing the window waits for an aborted sweep to be safe, s.
    """

    def __init__(self, rig, *, hands=None,
                 redraw_hz: float = 30.0, stop_timeout_s: float = 30.0, parent=None):
        super().__init__(parent)
        self.rig = rig
        self.hands = hands
        self.stop_timeout_s = stop_timeout_s
        self._min_interval_s = 1.0 / redraw_hz
        self.setWindowTitle("effmass")
        self.bridge = EventBridge(self)
        self.bridge.events.connect(self._on_events)   # emitted on this thread (EventBridge)
        self.worker = SweepWorker(self)
        self.worker.finished.connect(self._on_finished)
        self.instruments = InstrumentsPanel(rig)
        self.campaign_panel = CampaignPanel()
        self.live = LivePanel()
        self.tabs = QTabWidget()
        self.tabs.addTab(self.instruments, "Instruments")
        self.calibrations = CalibrationsPanel(self)
        self.tabs.addTab(self.calibrations, "Calibrations")
        self.tabs.addTab(self.campaign_panel, "Campaign")
        self.tabs.addTab(self.live, "Live sweep")
        self.analysis = AnalysisPanel(self._campaign_analysis)
        self.tabs.addTab(self.analysis, "Analysis")

        self.start_button = QPushButton("Start")
        # Room for its longest text: "Continue run 1" was clipped to "ontinue run 1".
        self.start_button.setMinimumWidth(
            self.start_button.fontMetrics().horizontalAdvance("Continue run 000") + 24)
        self.pause_button = QPushButton("Pause")
        self.abort_button = QPushButton("ABORT")
        self.abort_button.setStyleSheet("background-color: #b02020; color: white; font-weight: bold;")
        self.why_label = QLabel("")
        self.progress = QProgressBar()
        self.progress.setTextVisible(True)
        self.status_label = QLabel("ready")
        self.status_label.setWordWrap(True)   # a long fault message must not widen the window
        self.log_label = QLabel("")
        self.log_label.setWordWrap(True)
        self.log_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.start_button.clicked.connect(self.start_sweep)
        reveal_on_press(self.start_button, self.campaign_panel.next_run_fields)
        self.pause_button.clicked.connect(self._toggle_pause)
        self.abort_button.clicked.connect(lambda: self.abort("aborted by the operator (window)"))
        bar = QHBoxLayout()
        for widget in (self.start_button, self.pause_button):
            bar.addWidget(widget)
        bar.addWidget(self.progress, stretch=1)
        bar.addWidget(self.abort_button)
        layout = QVBoxLayout()
        layout.addWidget(self.tabs, stretch=1)
        layout.addLayout(bar)
        layout.addWidget(self.why_label)
        layout.addWidget(self.status_label)
        layout.addWidget(self.log_label)
        central = QWidget()
        central.setLayout(layout)
        self.setCentralWidget(central)
        self.resize(1400, 950)

        self._pacer = RedrawPacer(self, self._min_interval_s, self.redraw)
        self.redraws = 0
        # Completed runs never change: each is read once for the overlays, not at every start
        # (reading a campaign's runs held the interpreter for ~80 ms per run as a sweep began).
        self._completed_runs: dict = {}
        # The campaign whose run the live plots' ranges were last held for (None: not one).
        self._ranges_of: Path | None = None
        self.run_status = "ready"
        self._paused = False
        self._stop: RunStop | None = None
        self._context: str | None = None
        self._on_done = self._campaign_run_done
        self.last_result = None
        #: The stop signal that closed the window (None: none did).
        self.signalled: str | None = None
        self.campaign_panel.turns_changed.connect(self._update_controls)
        self.campaign_panel.campaign_changed.connect(self._update_controls)
        self._update_controls()

    def _campaign_analysis(self, fit_options):
        campaign = self.campaign_panel.campaign
        if campaign is None:
            raise StorageError("no campaign is open; open one on the Campaign tab")
        return campaign.analysis(fit_options)

    # -- controls -------------------------------------------------------------------------------
    def start_blocker(self) -> str:
        """Why Start cannot be pressed now ("" if it can)."""
        panel = self.campaign_panel
        if self.worker.running:
            return "a sweep is running"
        if panel.campaign is None:
            return "open or create a campaign first (Campaign tab)"
        if panel.campaign.incomplete_run() is not None:
            return ""
        return panel.next_run_problem()

    def _update_controls(self) -> None:
        blocker = self.start_blocker()
        campaign = self.campaign_panel.campaign
        incomplete = campaign.incomplete_run() if campaign is not None else None
        self.start_button.setText(f"Continue run {incomplete.index}" if incomplete and not
                                  self.worker.running else "Start")
        self.start_button.setEnabled(not blocker)
        self.start_button.setToolTip(blocker)
        self.why_label.setText(f"cannot start: {blocker}" if blocker else "")
        self.pause_button.setEnabled(self.worker.running)
        self.pause_button.setText("Resume" if self._paused else "Pause")

    def start_sweep(self) -> None:
        """Start the next run at the typed turn count (or continue the incomplete one)."""
        if self.start_blocker():
            return
        campaign = self.campaign_panel.campaign
        turns = self.campaign_panel.turns.value
        sweep_mode = self.campaign_panel.sweep_mode()
        progress, hands, rig = self.bridge.subscriber, self.hands, self.rig
        if campaign.incomplete_run() is not None:
            def job(execute):
                return campaign.resume_incomplete(rig, progress=progress, execute=execute)
        else:
            def job(execute):
                if hands is not None:
                    hands.cap_turns = turns
                return campaign.run_turn(rig, turns, progress=progress, execute=execute,
                                         **sweep_mode)
        self.run_job(job, None, self._campaign_run_done)

    def run_job(self, job, context: str | None, on_done) -> None:
        """Run ``job(execute)`` on the worker (a sweep or a press cycle); ``context`` labels
        its live plots (None: the campaign's current run); ``on_done(result)`` returns the
        status line after it succeeded."""
        self._paused = False
        self._stop = None
        self._context = context
        self._on_done = on_done
        self.log_label.setText("")
        self.run_status = "starting"
        self.worker.start(job)
        self.instruments.set_sweeping(True)
        self.calibrations.update_buttons()
        if context is None or "sweep" in context or "check" in context:
            self.tabs.setCurrentWidget(self.live)
        self._pacer.start()
        self._update_controls()
        self._update_status()

    def abort(self, reason: str) -> None:
        """Stop the sweep before its next record: ramp down, output off, points kept."""
        if not self.worker.running:
            self.log_label.setText("nothing to abort: no sweep is running (the output is off)")
            return
        self.worker.abort(reason)
        self.run_status = "aborting"
        self._update_status()

    def _toggle_pause(self) -> None:
        self._paused, refusal = toggle_pause(self.worker, self._paused)
        if refusal:
            self.log_label.setText(refusal)
        self._update_controls()

    # -- events (GUI thread) --------------------------------------------------------------------
    def _on_events(self, events: list) -> None:
        for event in events:
            self._on_event(event)

    def _on_event(self, event) -> None:
        if isinstance(event, PointMeasured):
            self.live.on_point(event)
        elif isinstance(event, StepRecord):
            self.live.on_record(event)
        elif isinstance(event, RunStart):
            self._begin(event)
        elif isinstance(event, RunPaused):
            self.live.trace.pause()
            self.run_status = f"paused before point {event.index} (shaker off)"
        elif isinstance(event, RunResumed):
            self.live.trace.resume()
            self.run_status = "running"
        elif isinstance(event, LogMessage):
            self.log_label.setText(f"{event.level}: {event.text}")
        elif isinstance(event, RunStop):
            self._stop = event
            self.live.trace.pause()
            self.run_status = f"{event.status}: {event.reason}"

    def _begin(self, event: RunStart) -> None:
        if self._context is not None:
            self.live.begin(event, self._context)
            self._ranges_of = None
        else:
            folder = self.campaign_panel.campaign.folder
            self.live.begin(event, *self._campaign_context(), keep_ranges=folder == self._ranges_of)
            self._ranges_of = folder
        self.progress.setRange(0, max(self.live.trace.to_measure, 1))
        self.run_status = "running"

    def _campaign_context(self):
        """The current campaign run's context line and the earlier completed runs."""
        campaign = self.campaign_panel.campaign
        entry = campaign.runs[-1]
        earlier = []
        for run in sorted((r for r in campaign.runs[:-1] if r.status == "completed"),
                          key=lambda r: r.stress_pa):
            path = campaign.folder / run.file
            key = (path, path.stat().st_mtime_ns)
            curve = self._completed_runs.get(key)
            if curve is None:
                curve = self._completed_runs[key] = read_mass_curve(path)
            earlier.append((f"{run.stress_pa / 1e3:.0f} kPa", *curve))
        s = campaign.sample
        return (f"file {campaign.folder / entry.file}  |  sample {s.material}, M0 "
                f"{s.static_mass_kg * 1e3:g} g  |  stress {entry.stress_pa / 1e3:.1f} kPa  |  "
                f"cap {entry.turns:g} turns  |  {entry.branch.value} branch"), earlier

    def redraw(self) -> None:
        """Draw the points received since the last redraw and refresh progress and status."""
        self.live.redraw()
        self.redraws += 1
        self._update_status()

    def _update_status(self) -> None:
        t = self.live.trace
        self.progress.setValue(t.measured)
        parts = []
        if t.last is not None:
            parts.append(f"{t.last.frequency_hz:.1f} Hz")
        parts.append(f"{t.measured} of {t.to_measure} points")
        left = t.seconds_left()
        if left is not None and self.worker.running:
            parts.append(f"{datetime.timedelta(seconds=round(left))} left")
        self.progress.setFormat("  |  ".join(parts))
        self.status_label.setText(self.run_status)

    def _on_finished(self, result) -> None:
        self._pacer.stop()
        self.live.finish()
        self.last_result = result
        self._paused = False
        if isinstance(result, BaseException):
            campaign = self.campaign_panel.campaign
            held = campaign is not None and campaign.incomplete_run() is not None
            # An instrument that dropped out leaves the run paused, not lost: its points are
            # in the file and 'Continue' reconnects and goes on from the first one missing.
            self.run_status = (f"paused: {_explain(result)}" if held and isinstance(result, InstrumentError)
                               else f"stopped: {_explain(result)}")
            self.log_label.setText(self._kept_note())
        else:
            self.run_status = self._on_done(result)
        if self.campaign_panel.campaign is not None:
            self.campaign_panel.refresh_runs()
        self.instruments.set_sweeping(False)
        self.calibrations.update_buttons()
        self._update_controls()
        self._update_status()

    @staticmethod
    def _campaign_run_done(entry) -> str:
        return f"run {entry.index}: {entry.file} {entry.status} ({entry.completed_points} points)"

    def _kept_note(self) -> str:
        campaign = self.campaign_panel.campaign
        run = campaign.incomplete_run() if campaign is not None else None
        if run is None:
            return "nothing was stored"
        path = Path(campaign.folder) / run.file
        kept = read_run(path).completed_points if path.exists() else 0
        return (f"{kept} points of run {run.index} are kept in {path}; fix the cause, then "
                f"press 'Continue run {run.index}'")

    # -- closing --------------------------------------------------------------------------------
    def stop_on_signal(self, name: str) -> None:
        """A stop signal (``name``: SIGTERM, ...): abort the sweep, wait for the safe path
        (ramp down, output off, points kept) and close without asking."""
        self.signalled = name
        if self.worker.running:
            self.worker.abort(f"interrupted ({name})")
            self.worker.wait(self.stop_timeout_s)
        self.close()

    def closeEvent(self, event) -> None:
        if self.worker.running and self.signalled is None:
            answer = QMessageBox.question(
                self, "effmass: a sweep is running",
                "A sweep is running. Stop it (shaker ramped down, output off, every point "
                "kept) and close the window?")
            if answer != QMessageBox.StandardButton.Yes:
                event.ignore()
                return
            self.worker.abort("the window was closed during the sweep")
            if not stopped_in_time(self, event, self.worker.wait):
                return
        self._pacer.stop()
        super().closeEvent(event)


def _explain(error: BaseException) -> str:
    if isinstance(error, InstrumentError):
        return f"an instrument stopped answering or refused a command: {error}"
    if isinstance(error, EffmassError):
        return str(error)
    return f"{type(error).__name__}: {error}"

"""The Campaign panel: open or create a campaign, its runs, and the next run: the cap-turn
count with the stress it maps to (through the campaign's own press map, as ``campaign turn``
shows it) and the sweep mode with the options the mode uses (as ``campaign turn --mode``)."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (
    QCheckBox,
    QComboBox,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from effmass.app.calibration.cup_mass import CupMassCalibration
from effmass.app.calibration.press import PressCalibration
from effmass.app.campaign import Campaign
from effmass.app.errors import EffmassError
from effmass.app.gui.fields import (
    CheckedField,
    align_captions,
    optional,
    positive_number,
    reveal_on_press,
)
from effmass.app.mode_options import mode_options
from effmass.app.plan import MODE_OPTIONS, MODES, FrequencyPlan, SweepSettings
from effmass.app.records import CalibrationRecord
from effmass.app.storage.sample import Sample

RUN_COLUMNS = ("run", "turns", "stress (kPa)", "branch", "status", "points", "mode", "file")


def _existing_file(text: str) -> tuple[Path, str]:
    if not text:
        raise ValueError("enter the path of the calibration record (JSON)")
    path = Path(text)
    if not path.is_file():
        raise ValueError(f"{path} does not exist; run the calibration first or correct the path")
    return path, ""


def _relative_std(text: str) -> tuple[float, str]:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"'{text}' is not a number; enter a relative std such as 0.002") from None
    if not 0 < value < 1:
        raise ValueError(f"{text}: a relative std of |omega*| is between 0 and 1 (0.002: 0.2 %)")
    return value, f"{value:.2%} of |f*|"


class CampaignPanel(QWidget):
    """Campaign folder, runs table, new-campaign form and the next turn count.

    Signals
    -------
    campaign_changed
        A campaign was opened or created (:attr:`campaign`), or its runs changed.
    turns_changed
        A field of the next run was edited (:attr:`turns`, the mode or its options; see
        :meth:`next_run_problem`).
    """

    campaign_changed = Signal()
    turns_changed = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.campaign: Campaign | None = None
        self.folder_edit = QLineEdit()
        self.folder_edit.setPlaceholderText("campaign folder")
        self.open_button = QPushButton("Open")
        self.open_button.clicked.connect(lambda: self.open_campaign(self.folder_edit.text().strip()))
        self.status_label = QLabel("no campaign open")
        self.status_label.setWordWrap(True)
        top = QHBoxLayout()
        top.addWidget(QLabel("campaign"))
        top.addWidget(self.folder_edit, stretch=1)
        top.addWidget(self.open_button)

        self.material = CheckedField("material", self._material)
        self.static_mass = CheckedField("static mass M0 (kg)", positive_number("kg"))
        self.cup_file = CheckedField("cup-mass record", _existing_file, placeholder="cup_mass.json")
        self.press_file = CheckedField("press record", _existing_file, placeholder="press.json")
        self.start_hz = CheckedField("start (Hz)", positive_number("Hz"), f"{FrequencyPlan.start_hz:g}")
        self.stop_hz = CheckedField("stop (Hz)", positive_number("Hz"), f"{FrequencyPlan.stop_hz:g}")
        self.step_hz = CheckedField("step (Hz)", positive_number("Hz"), f"{FrequencyPlan.step_hz:g}")
        self.create_fields = (self.material, self.static_mass, self.cup_file, self.press_file,
                              self.start_hz, self.stop_hz, self.step_hz)
        self.raw_records = QCheckBox("keep each step's raw record in the run files (compressed, "
                                     "about 2 MB more per 1490-point sweep; for the scope view offline)")
        self.create_button = QPushButton("Create the campaign in this folder")
        self.create_button.clicked.connect(self.create_campaign)
        reveal_on_press(self.create_button, lambda: self.create_fields)
        self.create_reason = QLabel("")
        form = QVBoxLayout()
        for field in self.create_fields:
            form.addWidget(field)
            field.changed.connect(self._update_create)
        form.addWidget(self.raw_records)
        form.addWidget(self.create_button)
        form.addWidget(self.create_reason)
        self.create_box = QGroupBox("new campaign (sample, calibrations, plan)")
        self.create_box.setLayout(form)
        self.folder_edit.textChanged.connect(self._update_create)

        self.runs_table = QTableWidget(0, len(RUN_COLUMNS))
        self.runs_table.setHorizontalHeaderLabels(RUN_COLUMNS)
        self.runs_table.horizontalHeader().setStretchLastSection(True)
        self.turns = CheckedField("cap turns from first contact", self._turns,
                                  placeholder="e.g. 0.5")
        self.turns.changed.connect(self.turns_changed)
        self.mode = QComboBox()
        for name, what in MODES.items():
            self.mode.addItem(name)
            self.mode.setItemData(self.mode.count() - 1, what, Qt.ItemDataRole.ToolTipRole)
        self.mode_note = QLabel(MODES["standard"])
        self.target = CheckedField("target uncertainty (relative std of |f*|)",
                                   optional(_relative_std, "none: the time budget ends it"),
                                   placeholder="e.g. 0.002")
        self.budget = CheckedField("time budget (s)",
                                   optional(positive_number("s"), "none: the standard plan's time"),
                                   placeholder="e.g. 600")
        #: The mode option fields by the option each enters (``MODE_OPTIONS``' names).
        self.option_fields = {"target_uncertainty": self.target, "time_budget_s": self.budget}
        self.mode.currentTextChanged.connect(self._mode_changed)
        for field in self.option_fields.values():
            field.changed.connect(self.turns_changed)
        mode_caption = QLabel("sweep mode")
        align_captions([f.caption for f in self.create_fields])
        align_captions([self.turns.caption, mode_caption,
                        *(f.caption for f in self.option_fields.values())])
        mode_row = QHBoxLayout()
        mode_row.addWidget(mode_caption)
        mode_row.addWidget(self.mode)
        mode_row.addWidget(self.mode_note, stretch=1)
        layout = QVBoxLayout(self)
        layout.addLayout(top)
        layout.addWidget(self.status_label)
        layout.addWidget(self.create_box)
        layout.addWidget(QLabel("runs"))
        layout.addWidget(self.runs_table, stretch=1)
        layout.addWidget(self.turns)
        layout.addLayout(mode_row)
        for field in self.option_fields.values():
            layout.addWidget(field)
        self._mode_changed(self.mode.currentText())
        self._update_create()

    # -- field checks ---------------------------------------------------------------------------
    @staticmethod
    def _material(text: str) -> tuple[str, str]:
        if not text:
            raise ValueError("name the sample's material")
        return text, ""

    def _turns(self, text: str) -> tuple[float, str]:
        if self.campaign is None:
            raise ValueError("open or create a campaign first")
        if not text:
            raise ValueError("enter the cap turns as set on the cup")
        try:
            turns = float(text)
        except ValueError:
            raise ValueError(f"'{text}' is not a number of turns") from None
        try:
            load = self.campaign.load_for_turns(turns)
        except EffmassError as exc:
            raise ValueError(str(exc)) from None
        return turns, f"-> {load.stress_pa / 1e3:.1f} kPa on the {load.branch.value} branch"

    def _mode_changed(self, mode: str) -> None:
        self.mode_note.setText(MODES[mode])
        for name, field in self.option_fields.items():
            field.setEnabled(name in MODE_OPTIONS[mode])
        self.turns_changed.emit()

    def _mode_fields(self) -> dict[str, CheckedField]:
        """The option fields the chosen mode takes (``MODE_OPTIONS``), by option name."""
        takes = MODE_OPTIONS[self.mode.currentText()]
        return {name: f for name, f in self.option_fields.items() if name in takes}

    def sweep_mode(self) -> dict:
        """The mode chosen for the next run with its options, as the keywords of
        ``Campaign.run_turn`` (built as ``campaign turn --mode`` builds them).

        Raises
        ------
        ValueError
            An option's text not acceptable (the field says why), or options the mode cannot
            use (e.g. the adaptive mode without a target uncertainty or a time budget).
        """
        mode, fields = self.mode.currentText(), self._mode_fields()
        for field in fields.values():
            if field.problem:
                raise ValueError(f"{field.label}: {field.problem}")
        options = mode_options(mode, **{name: f.value for name, f in fields.items()})
        return {"mode": mode, "options": options}

    def next_run_problem(self) -> str:
        """Why the next run cannot start with what is typed ("" if it can)."""
        if self.turns.value is None:
            return f"cap turns: {self.turns.problem}"
        try:
            self.sweep_mode()
        except (ValueError, EffmassError) as exc:
            return f"{self.mode.currentText()} mode: {exc}"
        return ""

    def next_run_fields(self) -> tuple[CheckedField, ...]:
        """The fields the next run needs (their problems shown when Start is pressed)."""
        return (self.turns, *self._mode_fields().values())

    def _update_create(self) -> None:
        problems = [f"{f.label}: {f.problem}" for f in self.create_fields if f.problem]
        if not self.folder_edit.text().strip():
            problems.insert(0, "enter the campaign folder above")
        self.create_button.setEnabled(not problems)
        self.create_reason.setText("cannot create yet: " + problems[0] if problems else "")

    # -- actions --------------------------------------------------------------------------------
    def open_campaign(self, folder) -> None:
        """Open the campaign in ``folder`` (a bad folder is said in the status line)."""
        try:
            self._set_campaign(Campaign.open(folder))
        except EffmassError as exc:
            self.status_label.setText(f"cannot open the campaign: {exc}")

    def create_campaign(self) -> None:
        try:
            plan = FrequencyPlan(start_hz=self.start_hz.value, stop_hz=self.stop_hz.value,
                                 step_hz=self.step_hz.value)
            records = [CupMassCalibration.from_record(CalibrationRecord.load(self.cup_file.value)),
                       PressCalibration.from_record(CalibrationRecord.load(self.press_file.value))]
            campaign = Campaign.create(self.folder_edit.text().strip(),
                                       Sample(material=self.material.value,
                                              static_mass_kg=self.static_mass.value),
                                       records, plan,
                                       SweepSettings(keep_raw_records=self.raw_records.isChecked()))
        except EffmassError as exc:
            self.status_label.setText(f"cannot create the campaign: {exc}")
            return
        self._set_campaign(campaign)

    def _set_campaign(self, campaign: Campaign) -> None:
        self.campaign = campaign
        self.folder_edit.setText(str(campaign.folder))
        self.refresh_runs()
        self.turns.check()

    def refresh_runs(self) -> None:
        """Show the campaign's runs (after a sweep changed them)."""
        c = self.campaign
        s = c.sample
        self.status_label.setText(
            f"campaign {c.folder}: {s.material}, M0 = {s.static_mass_kg * 1e3:g} g, "
            f"{c.plan.n_points} points per sweep, cap map 0 to {c.cap.max_turns:.3f} turns")
        self.runs_table.setRowCount(len(c.runs))
        for r, run in enumerate(c.runs):
            cells = (run.index, f"{run.turns:g}", f"{run.stress_pa / 1e3:.1f}", run.branch.value,
                     run.status, run.completed_points, run.mode, run.file)
            for col, text in enumerate(cells):
                self.runs_table.setItem(r, col, QTableWidgetItem(str(text)))
        self.runs_table.resizeColumnsToContents()
        self.turns.check()
        self.campaign_changed.emit()

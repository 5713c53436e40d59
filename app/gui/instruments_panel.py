"""The Instruments panel: the rig config in force, each instrument's identity, output and
error queue, and the sensor file.

The instruments are asked only while no sweep runs (the runner owns their links then); during
a sweep the panel says the output is driven by the sweep.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (
    QLabel,
    QPlainTextEdit,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from effmass.drivers.errors import InstrumentError

COLUMNS = ("instrument", "resource", "identity", "output", "error queue")


def _read_text(path: Path) -> str:
    try:
        return path.read_text()
    except OSError as exc:
        return f"cannot read {path}: {exc.strerror}"


def _ask(question) -> str:
    """An instrument's answer, or what went wrong asking it."""
    try:
        return question()
    except InstrumentError as exc:
        return f"error: {exc}"


class InstrumentsPanel(QWidget):
    """What the rig is: config, instruments, sensors (see the module docstring).

    Parameters
    ----------
    rig : app.rig.Rig
        The opened rig.
    """

    def __init__(self, rig, parent=None):
        super().__init__(parent)
        self.rig = rig
        config = rig.config
        sensors_path = (Path(config.path).parent / config.sensors.file)
        self.config_label = QLabel(f"rig config in force: {config.path}  (clock: {config.clock.kind})")
        self.table = QTableWidget(0, len(COLUMNS))
        self.table.setHorizontalHeaderLabels(COLUMNS)
        self.table.horizontalHeader().setStretchLastSection(True)
        self.refresh_button = QPushButton("Ask the instruments again")
        self.refresh_button.clicked.connect(self.refresh)
        self.config_text = QPlainTextEdit(_read_text(Path(config.path)))
        self.config_text.setReadOnly(True)
        self.sensors_label = QLabel(f"sensor file: {sensors_path}")
        self.sensors_text = QPlainTextEdit(_read_text(sensors_path))
        self.sensors_text.setReadOnly(True)
        layout = QVBoxLayout(self)
        for widget in (self.config_label, self.table, self.refresh_button, self.config_text,
                       self.sensors_label, self.sensors_text):
            layout.addWidget(widget)
        self.refresh()

    def _rows(self, sweeping: bool):
        config = self.rig.config
        generator = self.rig.generator
        if sweeping:
            output, errors = "driven by the sweep", "asked after the sweep"
        else:
            output = _ask(lambda: "on" if generator.output else "off")
            errors = _ask(lambda: generator.check_errors() or "empty")
        yield ("generator", config.generator.resource, generator.identity, output, errors)
        digitizer = self.rig.digitizer
        errors = "asked after the sweep" if sweeping else _ask(
            lambda: digitizer.check_errors() or "empty")
        yield ("digitizer", config.digitizer.resource, digitizer.identity, "-", errors)
        if config.press is not None:
            yield ("press", config.press.resource, self.rig.identities().get("press", "opened on first use"),
                   "-", "-")
        for role in ("force", "accel1", "accel2"):
            sensor = getattr(self.rig.sensors, role)
            yield (role, f"scope channel {self.rig.channels[role]}",
                   f"{sensor.model} s/n {sensor.serial}", "-", "-")

    def refresh(self, sweeping: bool = False) -> None:
        """Fill the table (asking the instruments unless ``sweeping``)."""
        rows = list(self._rows(sweeping))
        self.table.setRowCount(len(rows))
        for r, row in enumerate(rows):
            for c, text in enumerate(row):
                self.table.setItem(r, c, QTableWidgetItem(str(text)))
        self.table.resizeColumnsToContents()

    def set_sweeping(self, sweeping: bool) -> None:
        self.refresh_button.setEnabled(not sweeping)
        self.refresh(sweeping)

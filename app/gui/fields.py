"""Entry fields that check what is typed and say next to the field what is wrong."""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QLineEdit, QWidget

_ERROR_STYLE = "color: #ff6060;"
_NOTE_STYLE = "color: #a0d0a0;"


class CheckedField(QWidget):
    """A line edit whose text ``parse`` turns into a value or rejects with a message.

    ``parse(text)`` returns ``(value, note)`` or raises ``ValueError`` whose message is shown
    beside the field (the note is shown when the value is good, e.g. the stress a turn count
    maps to). :attr:`value` is None while the text is not acceptable.

    Signals
    -------
    changed
        After every edit, once :attr:`value` and :attr:`problem` are up to date.
    """

    changed = Signal()

    def __init__(self, label: str, parse: Callable[[str], tuple[object, str]], text: str = "",
                 placeholder: str = "", parent=None):
        super().__init__(parent)
        self.label = label
        self._parse = parse
        self.edit = QLineEdit(text)
        self.edit.setPlaceholderText(placeholder)
        self.message = QLabel("")
        self.message.setWordWrap(True)
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(QLabel(label))
        layout.addWidget(self.edit, stretch=1)
        layout.addWidget(self.message, stretch=2)
        self.value = None
        self.problem = ""
        self.edit.textChanged.connect(self.check)
        self.check()

    def check(self) -> None:
        """Parse the text again (also when what it depends on changed)."""
        try:
            self.value, note = self._parse(self.edit.text().strip())
            self.problem = ""
            self.message.setStyleSheet(_NOTE_STYLE)
            self.message.setText(note)
        except ValueError as exc:
            self.value, self.problem = None, str(exc)
            self.message.setStyleSheet(_ERROR_STYLE)
            self.message.setText(self.problem)
        self.changed.emit()


def positive_number(unit: str) -> Callable[[str], tuple[float, str]]:
    """A parser of a finite positive number of ``unit``."""
    def parse(text: str) -> tuple[float, str]:
        if not text:
            raise ValueError(f"enter a number of {unit}")
        try:
            value = float(text)
        except ValueError:
            raise ValueError(f"'{text}' is not a number; enter a number of {unit}") from None
        if not (value > 0 and value < float("inf")):
            raise ValueError(f"{text} {unit}: must be a positive number")
        return value, ""
    return parse

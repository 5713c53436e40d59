"""Entry fields that check what is typed and say next to the field what is wrong.

A field says what is wrong only once the operator has edited it, or has pressed a button
that needs it (:meth:`CheckedField.reveal`): a new form is not a wall of red before anything
was typed. The buttons still say why they are disabled (their labels use
:attr:`CheckedField.problem`, which is kept up to date from the start).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from PySide6.QtCore import QEvent, QObject, Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QLineEdit, QWidget

_ERROR_STYLE = "color: #ff6060;"
_NOTE_STYLE = "color: #a0d0a0;"


class CheckedField(QWidget):
    """A line edit whose text ``parse`` turns into a value or rejects with a message.

    ``parse(text)`` returns ``(value, note)`` or raises ``ValueError`` whose message is shown
    beside the field once the field was edited or :meth:`reveal` was called (the note, e.g.
    the stress a turn count maps to, is shown whenever the value is good). :attr:`value` is
    None while the text is not acceptable; :attr:`problem` says why. :attr:`caption` is the
    label in front of the entry.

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
        self.caption = QLabel(label)
        layout.addWidget(self.caption)
        layout.addWidget(self.edit, stretch=1)
        layout.addWidget(self.message, stretch=2)
        self.value = None
        self.problem = ""
        #: True once the text was changed (by the operator or filled in) or :meth:`reveal`
        #: was called: from then on a problem is shown beside the field.
        self.touched = False
        self.edit.textChanged.connect(self._edited)
        self.check()

    def _edited(self) -> None:
        self.touched = True
        self.check()

    def reveal(self) -> None:
        """Show the problem, if any, beside the field (a button needing it was pressed)."""
        self.touched = True
        self._show()

    def check(self) -> None:
        """Parse the text again (also when what it depends on changed)."""
        try:
            self.value, self._note = self._parse(self.edit.text().strip())
            self.problem = ""
        except ValueError as exc:
            self.value, self.problem, self._note = None, str(exc), ""
        self._show()
        self.changed.emit()

    def _show(self) -> None:
        if self.problem:
            self.message.setStyleSheet(_ERROR_STYLE)
            self.message.setText(self.problem if self.touched else "")
        else:
            self.message.setStyleSheet(_NOTE_STYLE)
            self.message.setText(self._note)


def align_captions(captions: Iterable[QLabel]) -> None:
    """Give ``captions`` (the :attr:`CheckedField.caption` of a form's fields, and any label
    in front of another entry of the form) the width of the widest, so the entries line up."""
    captions = list(captions)
    width = max(c.sizeHint().width() for c in captions)
    for caption in captions:
        caption.setMinimumWidth(width)


class _RevealOnPress(QObject):
    """Event filter: a press on the watched (disabled) button reveals the fields' problems."""

    def __init__(self, button, fields: Callable[[], Iterable[CheckedField]]):
        super().__init__(button)
        self._fields = fields

    def eventFilter(self, watched, event) -> bool:
        if event.type() == QEvent.Type.MouseButtonPress and not watched.isEnabled():
            for field in self._fields():
                field.reveal()
        return False


def reveal_on_press(button, fields: Callable[[], Iterable[CheckedField]]) -> None:
    """Pressing ``button`` while it is disabled shows the problems of ``fields()`` beside
    them (a disabled button gets no clicks, but its event filter sees the press)."""
    button.installEventFilter(_RevealOnPress(button, fields))


def _number(text: str, unit: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"'{text}' is not a number; enter a number of {unit}") from None


def positive_number(unit: str) -> Callable[[str], tuple[float, str]]:
    """A parser of a finite positive number of ``unit``."""
    def parse(text: str) -> tuple[float, str]:
        if not text:
            raise ValueError(f"enter a number of {unit}")
        value = _number(text, unit)
        if not (value > 0 and value < float("inf")):
            raise ValueError(f"{text} {unit}: must be a positive number")
        return value, ""
    return parse


def optional(parse: Callable[[str], tuple[object, str]], empty_note: str
             ) -> Callable[[str], tuple[object, str]]:
    """``parse``, but an empty text is accepted as None (with ``empty_note``)."""
    def parse_optional(text: str) -> tuple[object, str]:
        if not text:
            return None, empty_note
        return parse(text)
    return parse_optional

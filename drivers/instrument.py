"""Instrument base classes and the ``control`` descriptor.

``Instrument`` owns a transport (see :mod:`drivers.transport`), checks the identity of
what answers, and is a context manager whose exit always calls :meth:`Instrument.safe`.
``ScpiInstrument`` adds the IEEE 488.2 common commands and the SCPI error queue.
Drivers declare their settings as data with :class:`control`, in the spirit of
PyMeasure's ``Instrument.control``, so each driver stays a table of commands.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

from effmass.drivers.errors import (
    IdentityMismatch,
    InstrumentError,
    InstrumentReportedError,
    LimitError,
    MalformedReply,
)

log = logging.getLogger(__name__)

#: Bound on SYST:ERR? reads: the 33500B queue holds 20 entries, InfiniiVision 30.
MAX_ERROR_READS = 32

_SCPI_ERROR = re.compile(r'^\s*([+-]?\d+)\s*,\s*"?(.*?)"?\s*$')


class Instrument:
    """Base of every driver.

    Subclasses set ``NAME`` (operator-facing), ``IDENTITY_QUERY``,
    ``IDENTITY_PATTERN`` (a regular expression the reply must match) and
    ``EXPECTED`` (how to describe a matching reply to an operator), and implement
    ``_open_transport``.

    Parameters
    ----------
    transport : VisaTransport or SerialTransport (or a look-alike)
        The link, already open; the instrument closes it.
    """

    NAME: ClassVar[str] = "instrument"
    IDENTITY_QUERY: ClassVar[str] = "*IDN?"
    IDENTITY_PATTERN: ClassVar[re.Pattern[str]] = re.compile(".")
    EXPECTED: ClassVar[str] = "an identity string"

    def __init__(self, transport):
        self.transport = transport
        self.identity = ""
        self._settings: dict[str, Any] = {}

    @classmethod
    def _open_transport(cls, resource: str, timeout_s: float):
        raise NotImplementedError

    @classmethod
    def open(cls, resource: str, timeout_s: float = 2.0, **options):
        """Open ``resource``, check the identity and bring the instrument to a known state.

        Parameters
        ----------
        resource : str
            VISA resource string or pyserial URL from the rig config.
        timeout_s : float
            Reply timeout, s.
        **options
            Passed to the constructor.

        Raises
        ------
        ConnectionFailed, InstrumentTimeout, IdentityMismatch
        """
        return cls.connect(cls._open_transport(resource, timeout_s), **options)

    @classmethod
    def connect(cls, transport, **options):
        """Wrap an open transport: identity check and initial configuration.

        The transport is closed again if either fails.
        """
        instrument = cls(transport, **options)
        try:
            instrument.identify()
            instrument._configure()
        except BaseException:
            transport.close()
            raise
        return instrument

    def identify(self) -> str:
        """Query the identity and check it against ``IDENTITY_PATTERN``.

        Returns
        -------
        str
            The identity reply.

        Raises
        ------
        IdentityMismatch
            The reply does not match; names what answered and what was expected.
        """
        reply = self.query(self.IDENTITY_QUERY)
        if not self.IDENTITY_PATTERN.search(reply):
            raise IdentityMismatch(
                self.NAME,
                f"the {self.NAME} at {self.transport.resource_name} answered "
                f"{self.IDENTITY_QUERY} with {reply!r}, but {self.EXPECTED} was expected. "
                "Check that the resource in the rig config points to the right instrument.",
                answered=reply, expected=self.EXPECTED)
        self.identity = reply
        return reply

    def _configure(self) -> None:
        """Bring the instrument into the state the driver assumes (hook, default none)."""

    def write(self, command: str) -> None:
        self.transport.write(command)

    def query(self, command: str) -> str:
        return self.transport.query(command)

    def check_errors(self, command: str = "") -> None:
        """Raise if the instrument reports an error for ``command`` (hook, default none)."""

    def malformed(self, command: str, reply: str, why: str) -> MalformedReply:
        """A MalformedReply for ``reply`` to ``command`` naming this instrument."""
        return MalformedReply(
            self.NAME,
            f"the {self.NAME} answered {command!r} with {reply!r}, which {why}. Check that "
            "the resource points to the right instrument and its firmware is supported.",
            reply=reply)

    def safe(self) -> None:
        """Put the instrument where it cannot harm the rig (default: nothing to do)."""

    def close(self) -> None:
        self.transport.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.safe()
        except InstrumentError:
            if exc is None:
                raise
            # The original failure is what the operator must see; the failed
            # safe() is logged so it is not lost either.
            log.exception("%s: safe() failed while handling %r", self.NAME, exc)
        finally:
            self.close()


class ScpiInstrument(Instrument):
    """An instrument with IEEE 488.2 common commands and a SCPI error queue."""

    ERROR_QUERY: ClassVar[str] = "SYST:ERR?"

    def check_errors(self, command: str = "") -> None:
        """Read ``SYST:ERR?`` until ``+0,"No error"`` and raise if anything was queued.

        Parameters
        ----------
        command : str
            The command that was just sent, named in the error.

        Raises
        ------
        InstrumentReportedError
            Carrying the first code and the instrument's own message(s).
        MalformedReply
            An error-queue entry is not ``<code>,"<text>"``.
        """
        entries: list[tuple[int, str]] = []
        for _ in range(MAX_ERROR_READS):
            reply = self.query(self.ERROR_QUERY)
            match = _SCPI_ERROR.match(reply)
            if match is None:
                raise self.malformed(self.ERROR_QUERY, reply, 'is not <code>,"<message>"')
            code, text = int(match.group(1)), match.group(2)
            if code == 0:
                break
            entries.append((code, text))
        else:
            entries.append((0, f"error queue still not empty after {MAX_ERROR_READS} reads"))
        if entries:
            listed = "; ".join(f"{code},{text}" for code, text in entries)
            after = f" after {command}" if command else ""
            raise InstrumentReportedError(
                self.NAME,
                f"the {self.NAME} reported{after}: {listed}. Correct the setting (see the "
                "instrument's manual for the code) or reset the instrument.",
                code=entries[0][0], instrument_message=listed, command=command)

    def reset(self) -> None:
        """``*RST`` then ``*OPC?``: factory defaults, waiting until applied."""
        self.write("*RST")
        self.wait_complete()
        self._settings.clear()

    def clear_status(self) -> None:
        """``*CLS``: empty the error queue and status registers."""
        self.write("*CLS")

    def wait_complete(self) -> None:
        """``*OPC?``: block until pending operations are complete."""
        reply = self.query("*OPC?")
        if reply.lstrip("+") != "1":
            raise self.malformed("*OPC?", reply, "is not 1")


Validator = Callable[[Any, Instrument], Any]


class control:
    """A setting of an instrument declared as data (a data descriptor).

    Parameters
    ----------
    get_cmd : str or None
        Query that reads the value; ``None`` for write-only settings.
    set_cmd_fmt : str or None
        ``str.format`` pattern with one field for the value; ``None`` for read-only.
    doc : str
        Docstring of the property (say the unit).
    validator : callable(value, instrument) -> value, optional
        Checks (and may normalise) a value before anything is sent; raises LimitError.
    map_values : mapping, optional
        Python value -> instrument token (e.g. ``{True: "ON", False: "OFF"}``);
        replies are mapped back, also from the numeric SCPI booleans ``1``/``0``.
    parse : callable(str) -> value
        Converts a reply when ``map_values`` is not given (default ``float``).
    token : callable(value) -> str, optional
        Spells a validated value for the instrument when ``map_values`` is not given.
    check_errors : bool
        Read the error queue after every set (off only for the fast path).

    The last value set or read is kept per instance; :meth:`last` returns it without
    a round trip.
    """

    _BOOLEAN_REPLIES = {"1": "ON", "0": "OFF"}

    def __init__(self, get_cmd: str | None, set_cmd_fmt: str | None, doc: str, *,
                 validator: Validator | None = None, map_values: Mapping | None = None,
                 parse: Callable[[str], Any] = float,
                 token: Callable[[Any], str] | None = None, check_errors: bool = True):
        self.get_cmd = get_cmd
        self.set_cmd_fmt = set_cmd_fmt
        self.__doc__ = doc
        self.validator = validator
        self.map_values = dict(map_values) if map_values is not None else None
        self.parse = parse
        self.token = token
        self.check = check_errors
        self.name = ""

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, instrument: Instrument | None, owner=None):
        if instrument is None:
            return self
        if self.get_cmd is None:
            raise AttributeError(f"{self.name} of the {instrument.NAME} is write-only")
        reply = instrument.query(self.get_cmd)
        value = self._from_reply(instrument, reply)
        instrument._settings[self.name] = value
        return value

    def __set__(self, instrument: Instrument, value) -> None:
        self.send(instrument, value)

    def validate(self, instrument: Instrument, value):
        """Check ``value`` as the setter would, without sending anything.

        Raises
        ------
        LimitError
            Outside the range or not one of ``map_values``.
        AttributeError
            The setting is read-only.
        """
        if self.set_cmd_fmt is None:
            raise AttributeError(f"{self.name} of the {instrument.NAME} is read-only")
        checked = self.validator(value, instrument) if self.validator else value
        if self.map_values is not None and checked not in self.map_values:
            allowed = ", ".join(repr(key) for key in self.map_values)
            raise LimitError(instrument.NAME, f"{self.name} of the {instrument.NAME} "
                             f"cannot be {value!r}; use one of {allowed}.")
        return checked

    def send(self, instrument: Instrument, value, check_errors: bool | None = None) -> None:
        """Validate, write and remember ``value``; read the error queue if asked.

        Parameters
        ----------
        check_errors : bool, optional
            Override the descriptor's ``check_errors`` (False for a fast path).
        """
        checked = self.validate(instrument, value)
        if self.map_values is not None:
            token = self.map_values[checked]
        else:
            token = self.token(checked) if self.token else checked
        command = self.set_cmd_fmt.format(token)
        instrument.write(command)
        instrument._settings[self.name] = checked
        if self.check if check_errors is None else check_errors:
            try:
                instrument.check_errors(command)
            except InstrumentError:
                # The instrument may have clipped or refused the value: forget it.
                instrument._settings.pop(self.name, None)
                raise

    def last(self, instrument: Instrument):
        """The value last set or read, querying the instrument only the first time."""
        if self.name in instrument._settings:
            return instrument._settings[self.name]
        return self.__get__(instrument)

    def _from_reply(self, instrument: Instrument, reply: str):
        if self.map_values is None:
            try:
                return self.parse(reply)
            except ValueError:
                raise instrument.malformed(self.get_cmd, reply,
                                           f"is not a valid {self.name}") from None
        token = reply.strip().strip('"').upper()
        token = self._BOOLEAN_REPLIES.get(token, token)
        for value, mapped in self.map_values.items():
            if str(mapped).upper() == token:
                return value
        raise instrument.malformed(self.get_cmd, reply,
                                   f"is none of {sorted(map(str, self.map_values.values()))}")


def in_range(low: float, high: float, unit: str, what: str) -> Validator:
    """Validator accepting finite numbers in ``[low, high]`` (in ``unit``) for ``what``."""

    def check(value, instrument: Instrument) -> float:
        return checked_number(value, low, high, unit, instrument.NAME, what)

    return check


def checked_number(value, low: float, high: float, unit: str, instrument: str,
                   what: str) -> float:
    """Return ``float(value)`` or raise LimitError if it is not finite or not in range."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise LimitError(instrument, f"{what} for the {instrument} must be a number in "
                         f"{unit}, got {value!r}.") from None
    if not math.isfinite(number) or not low <= number <= high:
        raise LimitError(instrument, f"{what} {number:g} {unit} is outside the range of the "
                         f"{instrument} ({low:g} to {high:g} {unit}); choose a value inside it.")
    return number

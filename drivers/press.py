r"""Mark-10 ESM303 motorised test stand with a Series 5/7 force gauge, over pyserial.

Link: ``serial.serial_for_url(url, baudrate=115200, 8N1)``; ``url`` is a device
(``/dev/ttyUSB0``, ``COM3``) or ``socket://127.0.0.1:PORT`` (emulator). Every command
is ASCII ending with CR (``\r``); every command gets exactly one reply line ending
with CR LF (``\r\n``). The exchanges this driver uses, with the reply formats it
accepts (emulators must produce exactly these):

- ``p`` -> ``<dir><mode>``, e.g. ``SC``: status; dir U (moving up), D (down),
  S (stopped); mode C (computer control), L (stopped at a travel limit), M (manual)
- ``u`` / ``d`` -> ``R``: move up / down at the set speed
- ``s`` -> ``R``: stop
- ``e<mm/min>`` -> ``R``: set the speed, 2 decimals, e.g. ``e10.00``
- ``g<mm>`` / ``h<mm>`` -> ``R``: set the lower / upper travel limit, e.g. ``g5.00``
- ``z`` -> ``R``: zero the travel reading
- ``x`` -> ``<value> <unit>``: travel, e.g. ``12.345 mm`` (unit mm or in)
- ``n`` -> ``<travel> <unit>,<force> <unit>``, e.g. ``12.345 mm,-18.78 lbF``
- ``/?\`` -> ``<value> <unit>``: gauge force, e.g. ``-18.78 lbF``

Force units: N, kN, mN, lbF, kgF, gF, ozF; length units: mm, in (also m, cm, um);
case-insensitive, spaces between number and unit optional. Any command may instead be answered
``*<code>`` (e.g. ``*10``: invalid command), raised as InstrumentReportedError.

Identity: the stand has no ``*IDN?``. :meth:`Press.identify` requires that ``p``
answers a valid status and that the gauge answers ``/?\`` with a force reading; the
identity it records names the stand, the status it answered and the gauge's force unit,
e.g. ``Mark-10 ESM303 stand + force gauge (status SC: stopped, PC control; gauge in lbF)``
(the status letters alone, "SC", named nothing).
"""

from __future__ import annotations

import re

from effmass.drivers.errors import IdentityMismatch, InstrumentReportedError, LimitError, MalformedReply
from effmass.drivers.instrument import Instrument, checked_number
from effmass.drivers.transport import SerialTransport
from effmass.drivers.units import si_factor

#: ESM303 speed range, mm/min.
SPEED_MM_PER_MIN = (0.5, 1100.0)
#: Travel range of the stand for limit settings, m.
TRAVEL_M = (0.0, 0.5)
GAUGE_READ = "/?\\"
_STATUS = re.compile(r"^[UDS][CLM]$")
_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z\u00b5]+)\s*$")
_ERROR = re.compile(r"^\*(\d+)$")
_ERROR_MEANINGS = {10: "invalid command", 11: "invalid parameter", 12: "not allowed now"}
_DIRECTIONS = {"U": "moving up", "D": "moving down", "S": "stopped"}
_MODES = {"C": "PC control", "L": "stopped at a travel limit", "M": "manual control"}


def parse_quantity(text: str, kind: str) -> float:
    """Parse ``"<number> <unit>"`` into SI.

    Parameters
    ----------
    text : str
        E.g. ``"-18.78 lbF"`` or ``"12.345 mm"``.
    kind : {"force", "length"}

    Returns
    -------
    float
        Value in N (force) or m (length).

    Raises
    ------
    ValueError
        Not a number followed by a known unit of that kind.
    """
    match = _QUANTITY.match(text)
    if match is None:
        raise ValueError(f"{text!r} is not '<number> <unit>'")
    factor = si_factor(match.group(2), kind)
    if factor is None:
        raise ValueError(f"{match.group(2)!r} is not a {kind} unit")
    return float(match.group(1)) * factor


class Press(Instrument):
    """ESM303 stand + gauge: travel, force, motion."""

    NAME = "press"
    IDENTITY_QUERY = "p"
    IDENTITY_PATTERN = _STATUS
    EXPECTED = ("a Mark-10 ESM303 status (direction U/D/S and mode C/L/M, e.g. 'SC') and "
                "a gauge force reading")

    @classmethod
    def _open_transport(cls, resource: str, timeout_s: float, baudrate: int = 115200):
        return SerialTransport.open(resource, instrument=cls.NAME, timeout_s=timeout_s,
                                    baudrate=baudrate)

    @classmethod
    def open(cls, resource: str, timeout_s: float = 1.0, baudrate: int = 115200) -> Press:
        """Open the stand at ``resource`` (pyserial URL or device) and check it answers."""
        return cls.connect(cls._open_transport(resource, timeout_s, baudrate))

    def identify(self) -> str:
        """Check the stand's status reply and that a gauge answers with a force.

        Returns
        -------
        str
            The identity (module docstring), also in :attr:`identity`.

        Raises
        ------
        IdentityMismatch
            The status is not ``<U|D|S><C|L|M>`` or the gauge reply is not a force.
        """
        status = super().identify()
        try:
            reading = self.ask(GAUGE_READ)
            self._quantity(GAUGE_READ, reading, "force")
        except MalformedReply as exc:
            raise self._no_gauge(exc.reply) from exc
        except InstrumentReportedError as exc:
            raise self._no_gauge(exc.instrument_message) from exc
        unit = _QUANTITY.match(reading).group(2)
        self.identity = (f"Mark-10 ESM303 stand + force gauge (status {status}: "
                         f"{_DIRECTIONS[status[0]]}, {_MODES[status[1]]}; gauge in {unit})")
        return self.identity

    def _no_gauge(self, answered: str) -> IdentityMismatch:
        """The stand answers but its gauge answered ``answered`` (maybe nothing) instead of a force."""
        expected = "a force reading such as '-18.78 lbF'"
        return IdentityMismatch(
            self.NAME, f"the press at {self.transport.resource_name} answers as an ESM303 but its "
            f"gauge answered '{GAUGE_READ}' with {answered!r} instead of {expected}. Check that the "
            "force gauge is connected to the stand and switched on.",
            answered=answered, expected=expected)

    def ask(self, command: str) -> str:
        """Send ``command`` and return its reply, raising on ``*<code>``."""
        reply = self.query(command)
        match = _ERROR.match(reply)
        if match:
            code = int(match.group(1))
            meaning = _ERROR_MEANINGS.get(code, "error")
            raise InstrumentReportedError(
                self.NAME, f"the press answered {command!r} with {reply} ({meaning}). "
                "Check that the stand is in PC mode and the command is supported.",
                code=code, instrument_message=reply, command=command)
        return reply

    def _do(self, command: str) -> None:
        reply = self.ask(command)
        if reply != "R":
            raise self.malformed(command, reply, "is not the acknowledgement 'R'")

    def _quantity(self, command: str, reply: str, kind: str) -> float:
        try:
            return parse_quantity(reply, kind)
        except ValueError as exc:
            raise self.malformed(command, reply, f"is not a {kind} reading ({exc})") from None

    def status(self) -> str:
        """Status letters, e.g. ``SC`` (see the module docstring)."""
        reply = self.ask("p")
        if not _STATUS.match(reply):
            raise self.malformed("p", reply, "is not a status like 'SC'")
        return reply

    def read_force(self) -> float:
        """Gauge force, N."""
        return self._quantity(GAUGE_READ, self.ask(GAUGE_READ), "force")

    def read_travel(self) -> float:
        """Stand travel, m."""
        return self._quantity("x", self.ask("x"), "length")

    def read_travel_force(self) -> tuple[float, float]:
        """Travel (m) and force (N) read together with ``n``."""
        reply = self.ask("n")
        travel, sep, force = reply.partition(",")
        if not sep:
            raise self.malformed("n", reply, "is not '<travel> <unit>,<force> <unit>'")
        return self._quantity("n", travel, "length"), self._quantity("n", force, "force")

    def move(self, direction: str, speed_mm_per_min: float) -> None:
        """Move ``"up"`` or ``"down"`` at ``speed_mm_per_min`` (0.5 to 1100 mm/min)."""
        letters = {"up": "u", "down": "d"}
        if direction not in letters:
            raise self.limit_error(f"direction must be 'up' or 'down', got {direction!r}")
        speed = checked_number(speed_mm_per_min, *SPEED_MM_PER_MIN, "mm/min", self.NAME,
                               "speed")
        self._do(f"e{speed:.2f}")
        self._do(letters[direction])

    def set_travel_limits(self, lower_m: float, upper_m: float) -> None:
        """Lower (``g``) and upper (``h``) travel limits, m (sent in mm)."""
        lower = checked_number(lower_m, *TRAVEL_M, "m", self.NAME, "lower travel limit")
        upper = checked_number(upper_m, *TRAVEL_M, "m", self.NAME, "upper travel limit")
        if lower >= upper:
            raise self.limit_error(f"lower travel limit {lower:g} m must be below the upper "
                                   f"{upper:g} m")
        self._do(f"g{lower * 1e3:.2f}")
        self._do(f"h{upper * 1e3:.2f}")

    def limit_error(self, what: str) -> LimitError:
        """A LimitError for a refused request (nothing sent)."""
        return LimitError(self.NAME, f"{what}; nothing was sent to the press.")

    def stop(self) -> None:
        """Stop the crosshead."""
        self._do("s")

    def zero(self) -> None:
        """Zero the travel reading at the present position."""
        self._do("z")

    def safe(self) -> None:
        """Stop."""
        self.stop()

r"""Mark-10 ESM303 test stand with a Series 5 force gauge, over TCP (pyserial ``socket://``).

Commands end with CR (a following LF is ignored); every command gets one reply line ending
with CR LF, in the formats :mod:`drivers.press` documents:

=================  ==========================  ===============================================
command            reply                       effect
=================  ==========================  ===============================================
``p``              ``<dir><mode>``, e.g. ``SC``  dir U (moving up), D (down), S (stopped);
                                               mode C (PC control), L (stopped by a travel
                                               limit or the gauge overload)
``u`` / ``d``      ``R``                       move up / down at the set speed
``s``              ``R``                       stop
``e<mm/min>``      ``R``                       speed, 0.5 .. 1100 mm/min (``e10.00``)
``g<mm>``          ``R``                       lower travel limit: an upward move stops there
``h<mm>``          ``R``                       upper travel limit: a downward move stops there
``z``              ``R``                       zero the travel reading here
``x``              ``<travel> mm``             travel reading, 0.001 mm, e.g. ``12.345 mm``
``n``              ``<travel> mm,<force> N``   travel and force together
``/?\`` or ``?``   ``<force> N``               gauge reading, 0.1 N, e.g. ``123.4 N``
``/Z\`` or ``Z``   ``R``                       tare the gauge
=================  ==========================  ===============================================

An unknown command answers ``*10``; a bad or out-of-range parameter ``*11``. With the gauge
unplugged (``gauge_connected = False``, a fault for tests) the stand relays an empty line for
every gauge command and ``n`` answers without its force field.

Conventions (those of :class:`simulators.plant.press.StandFixture` and the press
calibration): the travel reading increases **downwards**, towards the sample, so ``g``/``h``
bound the reading from below/above; the force is **compression positive**. The crosshead
moves at the set speed in simulated time (positions are brought up to date at each command),
pushes the plunger into the plug once past the fixture's contact travel, and the plug + sample
answer with :class:`simulators.plant.press.PressPlant` (load/unload hysteresis). Like the real
overload protection, a downward move stops where the force reaches the gauge capacity
(default 5 kN, an M5-1000; the stand's own 1.5 kN rating is not enforced so that the paper's
6.39 MPa (3.2 kN) can be calibrated). The gauge has no noise (the plant's law is smooth).
"""

from __future__ import annotations

import re
import threading

from effmass.simulators.clock import SimClock
from effmass.simulators.plant.press import PressPlant, StandFixture

SPEED_MM_PER_MIN = (0.5, 1100.0)
TRAVEL_LIMIT_MM = 1000.0        # |limit| accepted by g/h
GAUGE_CAPACITY_N = 5000.0
ACK = "R"
INVALID_COMMAND = "*10"
INVALID_PARAMETER = "*11"
_NUMBER = re.compile(r"^[+-]?(?:\d+\.?\d*|\.\d+)$")


class PressEmulator:
    """Stand + gauge state over a press plant.

    Parameters
    ----------
    press : PressPlant
        Plug + sample in the cup under the plunger (its own instance: the press calibration
        runs on a cup that is not on the shaker).
    clock : SimClock
        Simulated time for the crosshead motion.
    fixture : StandFixture, optional
        Travel at which the plunger meets the plug.
    gauge_capacity_n : float
        Force at which a downward move stops.

    Attributes
    ----------
    gauge_connected : bool
        False: the gauge is unplugged from the stand (see the module docstring).
    """

    def __init__(self, press: PressPlant, clock: SimClock, fixture: StandFixture | None = None,
                 gauge_capacity_n: float = GAUGE_CAPACITY_N) -> None:
        self.press = press
        self.clock = clock
        self.fixture = fixture or StandFixture()
        self.gauge_capacity_n = float(gauge_capacity_n)
        self.lock = threading.Lock()
        self.travel_m = 0.0              # crosshead travel, down positive (absolute)
        self.direction = 0               # +1 down, -1 up, 0 stopped
        self.stopped_by_limit = False
        self.speed_m_per_s = 10.0e-3 / 60.0
        self.limits_m = (-TRAVEL_LIMIT_MM * 1e-3, TRAVEL_LIMIT_MM * 1e-3)
        self.zero_m = 0.0
        self.tare_n = 0.0
        self.gauge_connected = True
        self._t = clock.now()
        self._force_n = self.press.move_to(self.fixture.displacement_m(0.0))

    def session(self):
        """A per-connection request handler for `LineServer` (terminator CR)."""
        return self.execute

    def execute(self, line: bytes) -> bytes:
        text = line.decode("ascii", errors="replace").strip()
        with self.lock:
            self._update()
            reply = self._reply(text)
        return reply.encode("ascii") + b"\r\n"

    # ------------------------------------------------------------ motion

    def _update(self) -> None:
        """Bring the crosshead to where it is now; stop at a limit or at overload."""
        now = self.clock.now()
        dt, self._t = now - self._t, now
        if self.direction == 0 or dt <= 0:
            return
        target = self.travel_m + self.direction * self.speed_m_per_s * dt
        low, high = self.limits_m[0] + self.zero_m, self.limits_m[1] + self.zero_m
        overload = self.fixture.contact_travel_m + self.press.displacement_for_stress(
            self.gauge_capacity_n / self.press.area_m2)
        stop_at = min(high, overload) if self.direction > 0 else low
        if (target - stop_at) * self.direction >= 0:
            # A limit already behind the crosshead stops it where it is.
            beyond = (self.travel_m - stop_at) * self.direction >= 0
            target = self.travel_m if beyond else stop_at
            self.direction, self.stopped_by_limit = 0, True
        self._move(target)

    def _move(self, travel_m: float) -> None:
        self.travel_m = travel_m
        self._force_n = self.press.move_to(self.fixture.displacement_m(travel_m))

    def _start(self, direction: int) -> str:
        self.direction = direction
        self.stopped_by_limit = False
        self._update()                      # already at the limit: stop at once
        return ACK

    # ------------------------------------------------------------ readings

    def _travel_text(self) -> str:
        return f"{(self.travel_m - self.zero_m) * 1e3:.3f} mm"

    def _force_text(self) -> str:
        if not self.gauge_connected:
            return ""
        return f"{self._force_n - self.tare_n:.1f} N"

    def _status(self) -> str:
        direction = {1: "D", -1: "U", 0: "S"}[self.direction]
        return direction + ("L" if self.stopped_by_limit else "C")

    # ------------------------------------------------------------ commands

    def _reply(self, text: str) -> str:
        if text.startswith("/") and text.endswith("\\") and len(text) >= 2:
            return self._gauge(text[1:-1].strip())
        if text in ("?", "Z"):
            return self._gauge(text)
        letter, argument = text[:1], text[1:].strip()
        simple = {"p": self._status, "x": self._travel_text,
                  "n": lambda: f"{self._travel_text()},{self._force_text()}",
                  "u": lambda: self._start(-1), "d": lambda: self._start(1),
                  "s": self._stop, "z": self._zero}
        if letter in simple and not argument:
            return simple[letter]()
        if letter == "e":
            return self._speed(argument)
        if letter in ("g", "h"):
            return self._limit(letter, argument)
        return INVALID_COMMAND

    def _gauge(self, command: str) -> str:
        if not self.gauge_connected:
            return ""
        if command == "?":
            return self._force_text()
        if command == "Z":
            self.tare_n = self._force_n
            return ACK
        return INVALID_COMMAND

    def _stop(self) -> str:
        self.direction = 0
        return ACK

    def _zero(self) -> str:
        self.zero_m = self.travel_m
        return ACK

    def _speed(self, argument: str) -> str:
        if not _NUMBER.match(argument):
            return INVALID_PARAMETER
        speed = float(argument)
        if not SPEED_MM_PER_MIN[0] <= speed <= SPEED_MM_PER_MIN[1]:
            return INVALID_PARAMETER
        self.speed_m_per_s = speed * 1e-3 / 60.0
        return ACK

    def _limit(self, letter: str, argument: str) -> str:
        if not _NUMBER.match(argument) or abs(float(argument)) > TRAVEL_LIMIT_MM:
            return INVALID_PARAMETER
        value = float(argument) * 1e-3
        self.limits_m = (value, self.limits_m[1]) if letter == "g" else (self.limits_m[0], value)
        return ACK

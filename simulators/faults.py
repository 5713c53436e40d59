"""Fault injection for the emulators: what a real rig does to a controller on a bad day.

A `FaultPlan` belongs to one emulator's `LineServer`; it holds scheduled `Fault` s and is asked
at three places: when a connection is accepted (`on_accept`), when a request line arrives
(`on_request`, before the device executes it) and when its reply goes out (`on_reply`).
Each fault fires at the k-th request matching its pattern (``at=k``, counting from 1) or
with probability ``p`` per matching request (seeded), up to ``count`` times.

Kinds (what the controller sees):

- ``drop``: the connection is closed instead of answering (the request is not executed);
- ``refuse``: for ``duration_s`` every new connection is reset at once, and the connection
  that met the fault is dropped (an instrument rebooting, a cable pulled and replugged);
- ``delay``: the reply leaves ``duration_s`` late (past the controller's timeout);
- ``garble``: the reply's text is replaced by bytes that are not an answer;
- ``truncate``: the reply loses its second half and its terminator;
- ``truncate_block``: an IEEE 488.2 block reply is cut short (a lost segment);
- ``error``: an entry is pushed to the device's error queue (``-350`` ... as a real
  instrument queues them), the request is executed normally;
- ``overload``: a block reply's first tenth is set to the clipped-high code 0xFF;
- ``reset``: the device is reset to its defaults (``*RST``: generator output off) behind
  the controller's back, then the request is executed;
- ``stall``: the device stops answering for ``duration_s`` (a press stand that hangs).

The emulator process being killed is not a fault of this module: the fault campaign
(``bench/fault_campaign.py``) kills a simulator process by its pid. Traffic stays on the
interface the servers listen on (127.0.0.1).
"""

from __future__ import annotations

import random
import re
import threading
import time
from dataclasses import dataclass, field

from effmass.simulators.errors import SimulatorConfigError

KINDS = ("drop", "refuse", "delay", "garble", "truncate", "truncate_block", "error", "overload",
         "reset", "stall")


@dataclass
class Fault:
    """One scheduled fault.

    Parameters
    ----------
    kind : str
        One of `KINDS`.
    match : str
        Regular expression (case-insensitive) a request line must match to count.
    at : int, optional
        Fire at the ``at``-th matching request (from 1).
    probability : float
        Otherwise fire with this probability per matching request.
    count : int
        How many times it may fire.
    duration_s : float
        For ``refuse``, ``delay`` and ``stall``.
    """

    kind: str
    match: str = "."
    at: int | None = None
    probability: float = 0.0
    count: int = 1
    duration_s: float = 0.0
    seen: int = field(default=0, init=False)
    fired: list[float] = field(default_factory=list, init=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise SimulatorConfigError(f"unknown fault kind {self.kind!r}; use one of {', '.join(KINDS)}")
        if self.at is None and not 0.0 <= self.probability <= 1.0:
            raise SimulatorConfigError(f"fault probability {self.probability} is not in [0, 1]")
        self._pattern = re.compile(self.match, re.IGNORECASE)

    def due(self, line: bytes, rng: random.Random) -> bool:
        if len(self.fired) >= self.count or not self._pattern.search(line.decode("latin-1")):
            return False
        self.seen += 1
        if self.at is not None:
            return self.seen == self.at
        return rng.random() < self.probability


class FaultPlan:
    """The faults of one emulator (thread-safe; shared by all its connections).

    Parameters
    ----------
    device : object, optional
        The emulated device (``errors`` queue and ``reset()``) for ``error`` and ``reset``.
    seed : int
        Seeds the probability draws.
    """

    def __init__(self, device=None, seed: int = 0):
        self.device = device
        self._rng = random.Random(seed)
        self._faults: list[Fault] = []
        self._guard = threading.Lock()
        self._refusing_until = 0.0
        self._stalled_until = 0.0

    def add(self, fault: Fault) -> Fault:
        """Schedule ``fault``; returns it (its ``fired`` lists the monotonic firing times)."""
        with self._guard:
            self._faults.append(fault)
        return fault

    def clear(self) -> None:
        """Withdraw every fault and end a refusal or stall in progress."""
        with self._guard:
            self._faults.clear()
            self._refusing_until = self._stalled_until = 0.0

    @property
    def fired(self) -> list[tuple[str, float]]:
        """(kind, monotonic time) of every firing so far, in order."""
        with self._guard:
            return sorted(((f.kind, t) for f in self._faults for t in f.fired), key=lambda e: e[1])

    # -- the line server's hooks ----------------------------------------------------------

    def on_accept(self) -> bool:
        """False while connections are refused."""
        return time.monotonic() >= self._refusing_until

    def on_request(self, line: bytes) -> Fault | None:
        """The fault that fires for this request, after acting on the device for it."""
        with self._guard:
            fault = next((f for f in self._faults if f.due(line, self._rng)), None)
            if fault is None:
                return None
            now = time.monotonic()
            fault.fired.append(now)
            if fault.kind == "refuse":
                self._refusing_until = now + fault.duration_s
            elif fault.kind == "stall":
                self._stalled_until = now + fault.duration_s
        if fault.kind == "error" and self.device is not None:
            self.device.errors.push(-350, "Queue overflow")
        elif fault.kind == "reset" and self.device is not None:
            self.device.inject_reset()
        return fault

    def stalled(self) -> bool:
        return time.monotonic() < self._stalled_until

    def on_reply(self, fault: Fault | None, reply: bytes) -> bytes | None:
        """The bytes that go out for ``reply`` (None: nothing)."""
        if fault is None or not reply:
            return reply
        kind = fault.kind
        if kind == "delay":
            time.sleep(fault.duration_s)
            return reply
        if kind == "garble":
            return b"\x15#?" + bytes(reversed(reply[:-1]))[:8] + reply[-1:]
        if kind == "truncate":
            return reply[: max(1, len(reply) // 2)]
        if kind == "truncate_block" and reply.startswith(b"#"):
            return reply[: max(3, len(reply) // 2)]
        if kind == "overload" and reply.startswith(b"#"):
            digits = int(reply[1:2])
            start = 2 + digits
            size = int(reply[2:start])
            span = max(2, size // 10) // 2 * 2
            return reply[:start] + b"\xff" * span + reply[start + span:]
        return reply

    def drops(self, fault: Fault | None) -> bool:
        """Does this fault close the connection instead of answering?"""
        return fault is not None and fault.kind in ("drop", "refuse")

"""How long the emulated instruments take: timing profiles and their per-device clocks.

A profile is one table of figures; `DeviceTiming` draws from it (seeded) for one emulated
instrument and charges the time in the rig's simulated time (`SimClock`): in fast mode the
instrument's own "busy until" time moves and a client waiting for a reply sees the virtual
clock advance to the reply; in real time the server thread sleeps.

Profiles: ``ideal`` answers at once (what the emulators did before profiles existed; unit
tests use it), ``realistic`` (the default of the simulated rig and the benchmarks) carries
the planning figures of ``shared/reference/instrument-timing.md``. Every range is drawn
uniformly per exchange. Tags: **D** vendor-documented, **M** measured by a third party,
**C** read in driver/library source, **E** an estimate with no source behind the number.
The estimates must be replaced by figures measured on the rig.

=========================  =====================  ===  ==========================================
figure (realistic)         value                  tag  source
=========================  =====================  ===  ==========================================
query round trip           1-3 ms per message     E    33500B/InfiniiVision LAN planning value;
                                                       anchors: TDK Genesys *OPC? 3-4 ms (D,
                                                       other vendor), "<5 ms" data-sheet claims
command processing         0.05-0.2 ms / command  E    parse + execute of one header
frequency change (33500B)  2-10 ms after receipt  E    data-sheet programming times not found
relay-range change         +20 ms, output blanked E    ranges 4-60, 60.1-199.9, 200-599.9,
(33500B amplitude)                                     600-2000, 2001-6000, 6001-20000 mVpp
                                                       (C: Fixate keysight_33500b.py)
:DIGitize arm              10-30 ms               E    arm->trigger->complete 20-60 ms at 1-8
:DIGitize complete         10-30 ms               E    kpts with the display on, split evenly
                                                       (anchors: Rigol 3.6 wfm/s, DHO 12-44 wfm/s)
:WAVeform:DATA? fixed      2-5 ms per query       E    model from scope LAN throughput rows
transfer rate              4 MB/s                 E    Rigol 1.7 MB/s, Siglent ~5 MB/s (M)
slow reply                 0.5 % of queries,      E    "occasional slow responses" (M, Mark-10
                           +20-100 ms                  driver doc); no vendor figure
connect (first reply)      0.5-2 s                M    QCoDeS: 33522B connect + *IDN? 1.85 s
interrupted query          -410 "Query            D    4000X PG p.77: another command before
                           INTERRUPTED"                the reply is read clears it, an error
=========================  =====================  ===  ==========================================

The ideal profile has every figure 0 and no interrupted-query error (a second query before
the first reply is read is answered in turn, as before).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from effmass.simulators.clock import SimClock
from effmass.simulators.errors import SimulatorConfigError

#: 33500B output relay ranges of the amplitude, Vpp at high impedance (upper bounds).
RELAY_RANGE_TOPS_VPP = (0.060, 0.1999, 0.5999, 2.000, 6.000, 20.000)


@dataclass(frozen=True)
class Span:
    """A duration drawn uniformly from ``[low_s, high_s]`` (s)."""

    low_s: float = 0.0
    high_s: float = 0.0

    def draw(self, rng: np.random.Generator) -> float:
        if self.high_s <= self.low_s:
            return self.low_s
        return float(rng.uniform(self.low_s, self.high_s))


def _ms(low: float, high: float | None = None) -> Span:
    return Span(low * 1e-3, (low if high is None else high) * 1e-3)


@dataclass(frozen=True)
class TimingProfile:
    """The figures of one profile (module docstring: values and sources)."""

    name: str
    round_trip: Span = Span()
    command: Span = Span()
    frequency_change: Span = Span()
    relay_change: Span = Span()
    digitize_arm: Span = Span()
    digitize_complete: Span = Span()
    transfer_fixed: Span = Span()
    transfer_bytes_per_s: float = float("inf")
    slow_reply_probability: float = 0.0
    slow_reply: Span = Span()
    connect: Span = Span()
    interrupt_queries: bool = False


PROFILES = {
    "ideal": TimingProfile("ideal"),
    "realistic": TimingProfile(
        "realistic", round_trip=_ms(1, 3), command=_ms(0.05, 0.2),
        frequency_change=_ms(2, 10), relay_change=_ms(20), digitize_arm=_ms(10, 30),
        digitize_complete=_ms(10, 30), transfer_fixed=_ms(2, 5), transfer_bytes_per_s=4e6,
        slow_reply_probability=0.005, slow_reply=_ms(20, 100), connect=_ms(500, 2000),
        interrupt_queries=True),
}
DEFAULT_PROFILE = "realistic"


def profile(name: str | TimingProfile) -> TimingProfile:
    """The profile called ``name`` (a TimingProfile is returned as it is)."""
    if isinstance(name, TimingProfile):
        return name
    try:
        return PROFILES[str(name).lower()]
    except KeyError:
        raise SimulatorConfigError(f"unknown timing profile {name!r}; use one of "
                                   f"{', '.join(PROFILES)}") from None


def relay_range(vpp: float) -> int:
    """Index of the 33500B output relay range holding ``vpp`` (high-impedance Vpp)."""
    for index, top in enumerate(RELAY_RANGE_TOPS_VPP):
        if vpp <= top:
            return index
    return len(RELAY_RANGE_TOPS_VPP) - 1


class DeviceTiming:
    """The time one emulated instrument spends, drawn from a profile.

    Commands execute one after another: each starts when the previous one is done (or when
    it arrives, if later). :attr:`now` is the simulated time at which the current command
    acts (a generator's new frequency takes effect then); a query's reply leaves at
    :meth:`reply`.

    Parameters
    ----------
    timing : TimingProfile or str
    clock : SimClock
    seed : int or tuple of int
        Seeds the jitter; each instrument gets its own stream.
    """

    def __init__(self, timing: TimingProfile | str, clock: SimClock, seed=0) -> None:
        self.profile = profile(timing)
        self.clock = clock
        self._rng = np.random.default_rng(seed)
        self._busy_until = clock.now()
        self._now = self._busy_until
        self._guard = threading.Lock()

    @property
    def now(self) -> float:
        """Simulated time at which the command being executed acts, s."""
        return self._now

    def draw(self, span: Span) -> float:
        with self._guard:
            return span.draw(self._rng)

    def spend(self, seconds: float) -> float:
        """The instrument works ``seconds`` on the current command; return :attr:`now`."""
        if self.clock.fast:
            self._now = self._busy_until = max(self.clock.now(), self._busy_until) + seconds
        else:
            if seconds > 0:
                time.sleep(seconds)
            self._now = self.clock.now()
        return self._now

    def busy_until(self, t: float) -> float:
        """The instrument is busy until simulated time ``t`` (a record window); return now."""
        if self.clock.fast:
            self._now = self._busy_until = max(self._busy_until, t)
            return self._now
        self._now = self.clock.sleep_until(t)
        return self._now

    def begin_command(self) -> float:
        """Charge the processing of one command header; return :attr:`now`."""
        return self.spend(self.draw(self.profile.command))

    def receive(self, nbytes: int) -> None:
        """A request of ``nbytes`` comes in at the transfer rate before it is executed."""
        self.spend(nbytes / self.profile.transfer_bytes_per_s)

    def reply(self, nbytes: int) -> None:
        """Let the reply of ``nbytes`` leave: the client waits for it (round trip, bytes at
        the transfer rate, now and then a slow reply)."""
        p = self.profile
        seconds = self.draw(p.round_trip) + nbytes / p.transfer_bytes_per_s
        if p.slow_reply_probability > 0:
            with self._guard:
                slow = self._rng.random() < p.slow_reply_probability
            if slow:
                seconds += self.draw(p.slow_reply)
        if self.clock.fast:
            self._busy_until = max(self.clock.now(), self._busy_until) + seconds
            self._now = self.clock.sleep_until(self._busy_until)
        elif seconds > 0:
            time.sleep(seconds)

    def connect_delay(self) -> float:
        """Time from accepting a connection to the first reply, s (drawn)."""
        return self.draw(self.profile.connect)

    def wait(self, seconds: float) -> None:
        """A client waits ``seconds`` (connect time): virtual in fast mode, slept otherwise."""
        if seconds > 0:
            self.clock.advance(seconds)

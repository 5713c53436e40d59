"""A text progress bar for the terminal: a run subscriber that writes to stderr.

It redraws at most ``interval_s`` apart (a 1490-point fast sweep must not spend its time
printing), always draws the last point, and prints warnings and the run's end on their
own lines. Into a file or a pipe (a log, CI) it writes one plain line per tenth of the
run instead of carriage-return redraws.
"""

from __future__ import annotations

import sys
import time

from effmass.app.events import LogMessage, PointMeasured, RunPaused, RunResumed, RunStart, RunStop


def _clock_text(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Subscriber drawing ``[#####.....]  412/1490  4.21 kHz  0:37 left`` on one line.

    Parameters
    ----------
    stream : text file
        Where to write (default ``sys.stderr``).
    width : int
        Characters of the bar.
    interval_s : float
        Minimum time between redraws, s.
    """

    def __init__(self, stream=None, width: int = 30, interval_s: float = 0.2):
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.interval_s = interval_s
        self._total = 0
        self._done = 0
        self._started = 0.0
        self._drawn = -float("inf")
        self._terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self._tenths = 0

    def __call__(self, event) -> None:
        if isinstance(event, RunStart):
            self._total = event.plan.n_points - event.resume_index
            self._done = 0
            self._tenths = 0
            self._started = time.monotonic()
        elif isinstance(event, PointMeasured):
            self._done += 1
            now = time.monotonic()
            if not self._terminal:
                tenths = 10 * self._done // max(self._total, 1)
                if tenths > self._tenths:
                    self._tenths = tenths
                    self.stream.write(self._status(event.frequency_hz, now) + "\n")
                    self.stream.flush()
            elif now - self._drawn >= self.interval_s or self._done == self._total:
                self._draw(event.frequency_hz, now)
        elif isinstance(event, LogMessage) and event.level != "info":
            self._line(f"{event.level}: {event.text}")
        elif isinstance(event, RunPaused):
            self._line(f"paused before point {event.index}")
        elif isinstance(event, RunResumed):
            self._line(f"resumed at point {event.index}")
        elif isinstance(event, RunStop):
            self._line(f"run {event.status}: {event.n_points} points ({event.reason})")

    def _status(self, frequency_hz: float, now: float) -> str:
        fraction = self._done / self._total if self._total else 1.0
        filled = int(round(fraction * self.width))
        left = (now - self._started) / self._done * (self._total - self._done)
        return (f"[{'#' * filled}{'.' * (self.width - filled)}] {self._done:>5}/{self._total}"
                f"  {frequency_hz / 1e3:7.3f} kHz  {_clock_text(left)} left")

    def _draw(self, frequency_hz: float, now: float) -> None:
        self._drawn = now
        self.stream.write("\r" + self._status(frequency_hz, now))
        self.stream.flush()

    def _line(self, text: str) -> None:
        self.stream.write(("\n" if self._drawn > -float("inf") else "") + text + "\n")
        self.stream.flush()
        self._drawn = -float("inf")

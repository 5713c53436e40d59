"""Blocks of a plan for instrument-timed acquisition: which neighbouring points one
frequency list and one segmented record serve.

In block mode the generator steps through a block's frequencies on its own clock (one dwell
for every point) and each step triggers one segment of the scope, so a block shares one
timebase (record length and points), one trigger delay (the settle) and one dwell. The dwell
is set by the block's lowest frequency; higher frequencies in the block get more cycles than
they need. :func:`plan_blocks` chooses the blocks that minimise the estimated sweep time:
per block ``n * dwell + BLOCK_OVERHEAD_S``, a point measured on its own
``settle + record + STEP_OVERHEAD_S``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from effmass.app.plan import MIN_SAMPLES_PER_CYCLE, FrequencyPlan, SweepSettings

#: Points of one frequency list (33500B LIST:FREQuency).
MAX_BLOCK_POINTS = 128
#: Overheads used to choose blocks, s, as measured on the emulators' realistic profile
#: (simulators/timing.py; bench/sweep_bench.py modes, docs/bench/sweep.md): a list costs its
#: start delay, one :DIGitize complete, one transfer per channel (with its preamble) and the
#: error queue, about 0.13 s with the bytes of a block; a point measured on its own (again,
#: after a failed segment) about 0.1 s.
BLOCK_OVERHEAD_S = 0.13
STEP_OVERHEAD_S = 0.10
#: The scope must be armed before the first step: the list starts this long after it is
#: loaded, the first point settling meanwhile. The :DIGitize sent once the list's start is
#: confirmed arms within ARM_ALLOWANCE_S (the 10-30 ms arm time of the realistic profile
#: and a round trip, estimates); a confirmation later than the difference restarts the list.
LIST_START_DELAY_S = 0.05
ARM_ALLOWANCE_S = 0.035
#: Dwell beyond settle + record: the segment must end before the next step, s (relative).
DWELL_MARGIN = 0.005
#: Highest over lowest frequency of a planned block. The drive is one amplitude for the
#: whole list, so the level of its points drifts with the rig's gain; the runner ends a
#: block early where the gain slope measured on the last block predicts more than
#: LEVEL_DRIFT_DB across it (FIRST_SPAN before any block was measured).
MAX_SPAN = 1.5
LEVEL_DRIFT_DB = 2.0
FIRST_SPAN = 1.05
#: The least gain slope assumed, dB per unit of ln f: the slope bends between blocks (the
#: shaker's and the cup's resonances), a flat block says little about the next one.
MIN_SLOPE_DB = 10.0


@dataclass(frozen=True)
class Block:
    """Plan points ``start .. stop - 1`` measured in one frequency list.

    Attributes
    ----------
    start, stop : int
        Plan indices (stop excluded).
    settle_s : float
        Trigger delay of each segment after its step (the settle of the lowest frequency), s.
    duration_s : float
        Record length of each segment, s.
    points : int
        Samples per segment.
    dwell_s : float
        Time at each list point, s.
    """

    start: int
    stop: int
    settle_s: float
    duration_s: float
    points: int
    dwell_s: float

    @property
    def size(self) -> int:
        return self.stop - self.start


@lru_cache(maxsize=8)
def blocks_for(plan: FrequencyPlan, settings: SweepSettings) -> tuple[Block, ...]:
    """:func:`plan_blocks` of a plan, kept for the next sweep of the same plan and settings
    (a campaign runs one per stress)."""
    return plan_blocks(plan.frequencies(), settings)


def plan_blocks(frequencies_hz: np.ndarray, settings: SweepSettings, *,
                block_overhead_s: float = BLOCK_OVERHEAD_S,
                step_overhead_s: float = STEP_OVERHEAD_S) -> tuple[Block, ...]:
    """Split the plan into blocks (and single points, blocks of size 1) of least total time.

    A dynamic programme over the plan order: the best split of the first ``stop`` points is
    the best over the last block's start of (best split before it) + (the block's cost).

    Parameters
    ----------
    frequencies_hz : ndarray
        The plan's frequencies in sweep order, Hz.
    settings : SweepSettings
    block_overhead_s, step_overhead_s : float
        Fixed cost of one list and of one point measured on its own, s.

    Returns
    -------
    tuple of Block
        Consecutive, covering every index once, in plan order.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    n = f.size
    records = [settings.record(x) for x in f]
    settle = np.asarray(settings.settle_s(f), float)
    duration = np.array([r.duration_s for r in records])
    points = np.array([r.points for r in records])
    single = settle + np.asarray(settings.measure_s(f), float) + step_overhead_s
    dwell = (settle + duration) * (1 + DWELL_MARGIN)
    best = np.full(n + 1, np.inf)
    best[0] = 0.0
    last_start = list(range(-1, n))          # start of the last block of the best split
    low_of = [0] * (n + 1)                   # index of that block's lowest frequency
    for stop in range(1, n + 1):
        best[stop] = best[stop - 1] + single[stop - 1]
        last_start[stop] = stop - 1
        lo = hi = stop - 1
        for start in range(stop - 2, max(-1, stop - 1 - MAX_BLOCK_POINTS), -1):
            lo = start if f[start] < f[lo] else lo
            hi = start if f[start] > f[hi] else hi
            if f[hi] > MAX_SPAN * f[lo] or _points(settings, points[lo], duration[lo],
                                                   f[hi]) is None:
                break
            cost = best[start] + (stop - start) * dwell[lo] + block_overhead_s
            if cost < best[stop]:
                best[stop], last_start[stop], low_of[stop] = cost, start, lo
    blocks, stop = [], n
    while stop > 0:
        start = last_start[stop]
        lo = low_of[stop] if stop - start > 1 else start
        hi = start + int(np.argmax(f[start:stop]))
        blocks.append(Block(start, stop, float(settle[lo]), float(duration[lo]),
                            int(_points(settings, points[lo], duration[lo], f[hi])),
                            float(dwell[lo]) if stop - start > 1 else 0.0))
        stop = start
    return tuple(reversed(blocks))


def level_stop(frequencies_hz: Sequence[float], start: int, stop: int,
               slope_db: float | None) -> int:
    """Where a block from ``start`` must end (before ``stop``) to keep the level drift of its
    one drive within :data:`LEVEL_DRIFT_DB`.

    Parameters
    ----------
    frequencies_hz : sequence of float
        The plan's frequencies in sweep order, Hz.
    start, stop : int
        The planned block (plan indices, stop excluded).
    slope_db : float or None
        Gain of the rig (acceleration per drive volt) against ln f, dB per unit of ln f, as
        measured on the last block; None before any block (then :data:`FIRST_SPAN`).

    Returns
    -------
    int
        The block's new stop, ``start + 1 .. stop``.
    """
    f = np.asarray(frequencies_hz[start:stop], dtype=float)
    spread = np.abs(np.log(f / f[0]))
    limit = math.log(FIRST_SPAN) if slope_db is None else \
        LEVEL_DRIFT_DB / max(abs(slope_db), MIN_SLOPE_DB)
    inside = np.flatnonzero(spread > limit)
    return start + int(inside[0]) if inside.size else stop


def with_settle(block: Block, settle_s: float) -> Block:
    """``block`` with another trigger delay (settle) after each step, its dwell to match."""
    return replace(block, settle_s=float(settle_s),
                   dwell_s=(float(settle_s) + block.duration_s) * (1 + DWELL_MARGIN))


def list_design(frequencies_hz, settings: SweepSettings, start: int = 0,
                settle_s: float | None = None) -> Block:
    """The block of plan points ``start ..`` at ``frequencies_hz`` (a part of a planned
    block, or the points of one measured again in one list).

    Parameters
    ----------
    frequencies_hz : array_like
        Their frequencies.
    settings : SweepSettings
    start : int
        Plan index of the first (the block's ``stop`` is ``start + n``).
    settle_s : float, optional
        Trigger delay after each step, s: by default the lowest frequency's settle; for
        points measured again the steady time a record taken again on its own would have
        had (the first settle plus one record).

    Returns
    -------
    Block
        One timebase for all (the lowest frequency's record, the highest one's samples per
        cycle); its dwell holds the settle and the record.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    lo, hi = int(np.argmin(f)), int(np.argmax(f))
    record = settings.record(float(f[lo]))
    # Part of one planned block: its timebase serves them (never None).
    points = _points(settings, record.points, record.duration_s, float(f[hi]))
    settle = float(settings.settle_s(f[lo])) if settle_s is None else settle_s
    return with_settle(Block(start, start + f.size, 0.0, record.duration_s, int(points), 0.0),
                       settle)


def _points(settings: SweepSettings, points: int, duration_s: float, highest_hz: float):
    """Samples per segment so that the highest frequency keeps its samples per cycle (capped
    at max_points); None when the cap leaves too few to resolve its harmonics."""
    need = max(int(points), math.ceil(settings.samples_per_cycle * duration_s * highest_hz))
    chosen = min(need, settings.max_points)
    return None if chosen < MIN_SAMPLES_PER_CYCLE * duration_s * highest_hz else chosen

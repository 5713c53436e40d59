"""A plan of given frequencies: the stages of an adaptive sweep (a non-uniform grid).

:class:`PointPlan` has the interface the runner, the block split, the dry check and the
recorder use from :class:`~app.plan.FrequencyPlan` (``frequencies()``, ``n_points``,
``describe()``), so a stage chosen by the design is executed, paused, resumed and stored
exactly like the standard plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.app.errors import PlanError
from effmass.app.plan import MAX_PLAN_POINTS


@dataclass(frozen=True)
class PointPlan:
    """Frequencies measured in the given order.

    Parameters
    ----------
    frequencies_hz : tuple of float
        Distinct positive frequencies in Hz, in sweep order (at least one).
    """

    frequencies_hz: tuple

    def __post_init__(self):
        f = np.asarray(self.frequencies_hz, dtype=float)
        if f.ndim != 1 or f.size == 0:
            raise PlanError("a point plan needs at least one frequency (Hz)")
        if f.size > MAX_PLAN_POINTS:
            raise PlanError(f"a point plan of {f.size} frequencies is longer than "
                            f"{MAX_PLAN_POINTS}; split it")
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise PlanError("every frequency of a point plan must be a positive number of Hz")
        if np.unique(f).size != f.size:
            raise PlanError("a point plan lists a frequency twice; each point is measured once "
                            "(a longer record is the way to measure it better)")
        object.__setattr__(self, "frequencies_hz", tuple(float(x) for x in f))

    @property
    def n_points(self) -> int:
        return len(self.frequencies_hz)

    def frequencies(self) -> np.ndarray:
        """The frequencies in Hz, in sweep order."""
        return np.array(self.frequencies_hz, dtype=float)

    def describe(self) -> str:
        f = self.frequencies_hz
        return f"{len(f)} points, {min(f):g}-{max(f):g} Hz (given frequencies)"

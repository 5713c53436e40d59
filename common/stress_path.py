"""The branch of the stress path a run is measured on (paper Fig. up-down).

One type for storage, calibration, campaign and analysis. Each file format spells it its own
way, and only that format's reader and writer translate: run files and ``campaign.json`` store
``"load"``/``"unload"`` (the member values, ``""`` when unknown), the analysis text format
writes ``# direction: up``/``down`` (``analysis.textio``).
"""

from __future__ import annotations

from enum import Enum


class LoadBranch(Enum):
    """Loading (stress increasing from first contact) or unloading (after the turn-around).

    The press map gives a different stress for the same cap turns on each branch, and the
    analysis fits the characteristic power law on the load branch only, comparing the two
    where both span two stresses. ``None`` stands for an unknown branch.
    """

    LOAD = "load"
    UNLOAD = "unload"

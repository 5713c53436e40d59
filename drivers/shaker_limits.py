"""The shaker's hard limits, a value the rig config, the plan's dry check and the driver share.

Kept apart from :mod:`effmass.drivers.shaker` so that checking a plan needs no VISA layer
(``effmass analyze`` and the dry checks start without importing pyvisa).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

from effmass.common.checks import positive
from effmass.drivers.errors import LimitError

NAME = "shaker"


#: No shaker rig driven by a 33500B comes near these (its 20 Vpp EMF and 30 MHz; a metre of
#: stroke, 1e6 m/s^2, 1 MN): a larger limit is a typing slip, not a rating.
PLAUSIBLE_MAX = {"max_drive_vpp": 20.0, "max_displacement_m": 1.0, "max_acceleration_ms2": 1e6,
                 "max_force_n": 1e6, "min_frequency_hz": 30e6, "max_frequency_hz": 30e6}


@dataclass(frozen=True)
class ShakerLimits:
    """Hard limits of the shaker and its drive (amplitudes, not peak-to-peak, unless Vpp).

    Attributes
    ----------
    max_drive_vpp : float
        Maximum generator amplitude, V peak-to-peak.
    max_displacement_m : float
        Stroke limit (displacement amplitude), m.
    max_acceleration_ms2 : float
        Table acceleration amplitude limit, m/s^2.
    max_force_n : float
        Force rating (amplitude), N.
    min_frequency_hz, max_frequency_hz : float
        Allowed drive frequencies, Hz.
    """

    max_drive_vpp: float
    max_displacement_m: float
    max_acceleration_ms2: float
    max_force_n: float
    min_frequency_hz: float
    max_frequency_hz: float

    def __post_init__(self) -> None:
        for field in fields(self):
            object.__setattr__(self, field.name, positive(
                getattr(self, field.name), f"shaker limit {field.name}", lambda m: LimitError(NAME, m),
                hint="fix the [shaker] section of the rig config"))
        for name, top in PLAUSIBLE_MAX.items():
            if getattr(self, name) > top:
                raise LimitError(NAME, f"shaker limit {name} = {getattr(self, name):g} is beyond "
                                 f"any rig of this kind ({top:g}); fix the [shaker] section of "
                                 "the rig config.")
        if self.min_frequency_hz >= self.max_frequency_hz:
            raise LimitError(NAME, f"shaker min_frequency_hz ({self.min_frequency_hz:g}) must "
                             f"be below max_frequency_hz ({self.max_frequency_hz:g}); fix the "
                             "[shaker] section of the rig config.")

    @classmethod
    def from_config(cls, section: Mapping[str, float]) -> ShakerLimits:
        """Limits from the rig config's ``[shaker]`` table (other keys are ignored).

        Raises
        ------
        LimitError
            A key is missing or its value is not a positive number.
        """
        missing = [f.name for f in fields(cls) if f.name not in section]
        if missing:
            raise LimitError(NAME, f"the [shaker] section of the rig config lacks "
                             f"{', '.join(missing)}; add them (see docs/CONFIG_FORMATS.md).")
        return cls(**{f.name: section[f.name] for f in fields(cls)})

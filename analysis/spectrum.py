"""One measured effective-mass spectrum ``M(f)`` as the analysis receives it.

Storage readers, the text importer, the plant and the synthetic generators all produce a
:class:`Spectrum`; the pole extractors consume it through :func:`analysis.prepare.prepare`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from effmass.analysis.errors import InvalidSpectrumError
from effmass.common.checks import non_negative, positive
from effmass.common.stress_path import LoadBranch


def _frozen_array(values, dtype, name):
    try:
        arr = np.array(values, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise InvalidSpectrumError(
            f"{name} cannot be read as an array of {np.dtype(dtype).name}: {exc}; "
            "pass a 1-D sequence of numbers"
        ) from None
    if arr.ndim != 1:
        raise InvalidSpectrumError(f"{name} must be 1-D, got shape {arr.shape}; flatten it first")
    arr.setflags(write=False)
    return arr


def _optional_scalar(value, name, allow_zero, unit):
    if value is None:
        return None
    check = non_negative if allow_zero else positive
    return check(value, name, InvalidSpectrumError, unit=unit)


@dataclass(frozen=True)
class Spectrum:
    """A measured effective mass ``M(f) = F/a - M_c`` (paper Eq. meff), ``exp(-i omega t)`` phasors.

    Parameters
    ----------
    f_hz : array_like of float, shape (n,)
        Drive frequencies in Hz, finite and > 0, any order (the analysis sorts them).
    mass : array_like of complex, shape (n,)
        Effective mass in kg; NaN marks a missing point (dropped by ``prepare``).
    mass_std : array_like of float, shape (n,), or float, or None
        Standard deviation of the complex noise per point in kg, ``E|noise|^2 = mass_std^2``
        (each of the real and imaginary parts has variance ``mass_std^2 / 2``). ``None``: unknown,
        the fit estimates it from its residual.
    stress_pa : float or None
        Uniaxial stress of the run in Pa.
    static_mass_kg : float or None
        Static mass ``M0`` of the sample in kg; used as ``M(0) = M0`` (paper Sec. rf).
    source : str
        Where the data came from (file name, run id, generator name).
    metadata : dict
        Free-form attributes carried along (not interpreted by the analysis).
    branch : LoadBranch or None
        Branch of the stress path (None: unknown). The characteristic power law is fitted
        on the load branch (and unknown); load and unload are compared.
    """

    f_hz: np.ndarray
    mass: np.ndarray
    mass_std: np.ndarray | None = None
    stress_pa: float | None = None
    static_mass_kg: float | None = None
    source: str = ""
    metadata: dict = field(default_factory=dict)
    branch: LoadBranch | None = None

    def __post_init__(self):
        f_hz = _frozen_array(self.f_hz, float, "f_hz")
        mass = _frozen_array(self.mass, complex, "mass")
        if mass.shape != f_hz.shape:
            raise InvalidSpectrumError(
                f"mass has {mass.size} values but f_hz has {f_hz.size}; pass one mass per frequency"
            )
        if not np.all(np.isfinite(f_hz)):
            raise InvalidSpectrumError(
                f"f_hz holds {np.count_nonzero(~np.isfinite(f_hz))} non-finite frequencies; "
                "remove those points (missing data belongs in mass as NaN)"
            )
        if np.any(f_hz <= 0):
            raise InvalidSpectrumError(
                f"f_hz must be > 0 (lowest is {f_hz.min():g} Hz); the analysis adds f = 0 and "
                "the negative frequencies itself from the reflection property"
            )
        object.__setattr__(self, "f_hz", f_hz)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "mass_std", self._checked_std(f_hz.size))
        object.__setattr__(self, "stress_pa", _optional_scalar(self.stress_pa, "stress_pa", True, "Pa"))
        object.__setattr__(
            self, "static_mass_kg", _optional_scalar(self.static_mass_kg, "static_mass_kg", False, "kg")
        )
        object.__setattr__(self, "source", str(self.source))
        object.__setattr__(self, "metadata", dict(self.metadata))
        if self.branch is not None and not isinstance(self.branch, LoadBranch):
            raise InvalidSpectrumError(
                f"branch = {self.branch!r}; pass LoadBranch.LOAD, LoadBranch.UNLOAD or None (unknown)"
            )

    def _checked_std(self, n):
        if self.mass_std is None:
            return None
        std = np.broadcast_to(np.asarray(self.mass_std, dtype=float), (n,))
        std = _frozen_array(std, float, "mass_std")
        known = np.isfinite(self.mass) & np.isfinite(std)
        if np.any(std[known] <= 0):
            raise InvalidSpectrumError(
                "mass_std must be > 0 wherever mass is given; pass None if the noise is unknown"
            )
        return std

    @property
    def omega(self):
        """Angular frequencies ``2 pi f_hz`` in rad/s."""
        return 2.0 * np.pi * self.f_hz

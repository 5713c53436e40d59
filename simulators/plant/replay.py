"""A sample that replays a recorded effective mass M(f) through the simulated rig.

The offline replay runs a recorded spectrum (a run file read into an
``analysis.spectrum.Spectrum``, or the analysis text format) through the same emulators,
with the plant's fresh noise, distortion and shaker. It has the sample interface of
``SampleModel`` but no poles: the plant answers in steady state only (no sample transient
after a frequency step; the shaker's own transient remains). ``M`` is interpolated linearly
in real and imaginary part between recorded points; below the first point it runs linearly
to ``M(0) = static_mass_kg`` when that is known (else it holds the first value), above the
last point it holds the last value (the harmonics of a 15 kHz drive land there). The
recorded stress is the stress of the replay: the cap turns do not change ``M``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from effmass.analysis.errors import AnalysisError
from effmass.analysis.textio import read_spectrum_text
from effmass.common.checks import positive
from effmass.simulators.plant.checks import finite_frequencies
from effmass.simulators.plant.errors import PlantParameterError, ReplayError


@dataclass(frozen=True, eq=False)
class ReplaySample:
    """Recorded ``M(f)`` (kg, ``exp(-i omega t)`` convention) on a sorted frequency grid (Hz)."""

    f_hz: np.ndarray
    mass: np.ndarray
    stress_pa: float | None = None
    static_mass_kg: float | None = None
    source: str = ""
    metadata: dict = field(default_factory=dict)

    material = "replay"
    flat_mass_kg = 0.0

    @classmethod
    def from_arrays(cls, f_hz, mass, stress_pa=None, static_mass_kg=None, source="arrays",
                    metadata=None) -> ReplaySample:
        """Replay ``mass`` (complex kg) recorded at ``f_hz`` (Hz); NaN points are dropped.

        Parameters
        ----------
        f_hz : array_like of float
            Recorded frequencies, Hz (> 0, distinct, any order).
        mass : array_like of complex
            ``M = M1 + i M2`` at those frequencies, kg.
        stress_pa, static_mass_kg : float, optional
            The recording's stress (Pa) and static mass ``M0`` (kg).
        source : str
            Where the data came from, for messages.

        Returns
        -------
        ReplaySample

        Raises
        ------
        ReplayError
            Shapes differ, frequencies are not positive and distinct, fewer than 2 points.
        """
        try:
            f = np.asarray(f_hz, dtype=float).ravel()
            m = np.asarray(mass, dtype=complex).ravel()
        except (TypeError, ValueError) as exc:
            raise ReplayError(f"{source}: cannot read f_hz/mass as numbers ({exc})") from None
        if f.shape != m.shape:
            raise ReplayError(f"{source}: {f.size} frequencies but {m.size} mass values; "
                              "give one M per frequency")
        if not np.all(np.isfinite(f)) or np.any(f <= 0):
            raise ReplayError(f"{source}: frequencies must be finite and > 0 Hz")
        good = np.isfinite(m)
        f, m = f[good], m[good]
        order = np.argsort(f)
        f, m = f[order], m[order]
        if f.size < 2:
            raise ReplayError(f"{source}: needs at least 2 valid points to interpolate, has {f.size}")
        if np.any(np.diff(f) == 0):
            raise ReplayError(f"{source}: repeated frequency {f[np.flatnonzero(np.diff(f) == 0)[0]]} Hz; "
                              "average the duplicates first")
        m0 = None if static_mass_kg is None else positive(static_mass_kg, f"{source}: static_mass_kg",
                                                          ReplayError, unit="kg")
        f.setflags(write=False)
        m.setflags(write=False)
        return cls(f, m, None if stress_pa is None else float(stress_pa), m0, str(source),
                   dict(metadata or {}))

    @classmethod
    def from_spectrum(cls, spectrum) -> ReplaySample:
        """Replay any object with ``f_hz``, ``mass`` and ``stress_pa`` (an analysis Spectrum)."""
        try:
            f, m = spectrum.f_hz, spectrum.mass
        except AttributeError:
            raise ReplayError(f"{type(spectrum).__name__} has no f_hz/mass; pass a Spectrum, "
                              "a run read by app.storage.reader, or use from_arrays") from None
        return cls.from_arrays(f, m, getattr(spectrum, "stress_pa", None),
                               getattr(spectrum, "static_mass_kg", None),
                               getattr(spectrum, "source", "") or type(spectrum).__name__,
                               getattr(spectrum, "metadata", None))

    @classmethod
    def from_csv(cls, path) -> ReplaySample:
        """Replay a spectrum in the analysis text format (``analysis.textio``: f_hz,M1_kg,M2_kg)."""
        try:
            spectrum = read_spectrum_text(path)
        except AnalysisError as exc:
            raise ReplayError(f"cannot replay {path}: {exc}") from exc
        return cls.from_spectrum(spectrum)

    def poles_residues(self, stress_pa=None):
        """No modes are known: two empty arrays (the plant then answers in steady state)."""
        return np.zeros(0, dtype=complex), np.zeros(0, dtype=complex)

    def effective_mass(self, f_hz, stress_pa=None) -> np.ndarray:
        """Interpolated ``M(|f|)`` in kg (conjugated for negative ``f``: the reflection).

        ``stress_pa`` is accepted for the sample interface and ignored (see module docstring).
        """
        try:
            f = finite_frequencies(f_hz)
        except PlantParameterError as exc:
            raise ReplayError(str(exc)) from None
        grid, values = self.f_hz, self.mass
        if self.static_mass_kg is not None:
            grid = np.concatenate([[0.0], grid])
            values = np.concatenate([[complex(self.static_mass_kg)], values])
        a = np.abs(f)
        out = np.interp(a, grid, values.real) + 1j * np.interp(a, grid, values.imag)
        return np.where(f < 0, np.conj(out), out)

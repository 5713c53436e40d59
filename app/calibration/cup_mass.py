"""Cup mass M_c of paper Eq. (meff) from a sweep of the empty cup (where M = 0, so F/a = M_c).

Either a constant (mean and spread of Re F/a over the sweep) or a table of F/a over
frequency, which also takes out the cup's own small frequency dependence. The imaginary
part of F/a (zero for a rigid cup) is stored for diagnosis, not subtracted. ``a`` is the mean
of the two accelerometers, as for the sample runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from effmass.app.errors import CalibrationError
from effmass.app.records import CalibrationRecord

KINDS = ("constant", "table")


@dataclass(frozen=True)
class CupMassCalibration:
    """The empty cup's mass, constant or tabulated over frequency (build with
    :func:`calibrate_cup_mass` or :meth:`from_record`)."""

    record: CalibrationRecord

    @property
    def mass_kg(self) -> float:
        """Mean of Re(F/a) over the calibration sweep, kg."""
        return self.record.number("mass_kg")

    @property
    def std_kg(self) -> float:
        """Spread (standard deviation) of Re(F/a) over the sweep, kg."""
        return self.record.number("std_kg")

    @property
    def is_table(self) -> bool:
        return self.record.values.get("form") == "table"

    def mass_at(self, frequency_hz) -> np.ndarray:
        """``M_c`` in kg at ``frequency_hz`` (real: Re F/a; a table is interpolated linearly).

        This is the ``cup_mass`` callable the sweep runner takes.

        Raises
        ------
        CalibrationError
            If a table calibration is asked outside the frequencies it covers.
        """
        f = np.asarray(frequency_hz, dtype=float)
        if not self.is_table:
            return np.full(f.shape, self.mass_kg)
        f_cal = self.record.array("table_frequency_hz")
        lo, hi = f_cal[0], f_cal[-1]
        if np.any(~np.isfinite(f)) or np.any(f < lo * (1 - 1e-9)) or np.any(f > hi * (1 + 1e-9)):
            raise CalibrationError(f"cup-mass table {self.record.id} covers {lo:g}..{hi:g} Hz, "
                                   "not the requested frequencies; calibrate the empty cup over "
                                   "the plan's range or use a constant cup mass")
        return np.interp(f, f_cal, self.record.array("table_mass_re_kg"))

    @classmethod
    def from_record(cls, record: CalibrationRecord) -> CupMassCalibration:
        if record.kind != "cup_mass":
            raise CalibrationError(f"calibration {record.id} is a {record.kind} record, "
                                   "not a cup-mass calibration")
        record.number("mass_kg")
        return cls(record)


def calibrate_cup_mass(frequency_hz, force_n, accel1_ms2, accel2_ms2, form: str = "constant",
                       source: str = "") -> CupMassCalibration:
    """Cup mass from an empty-cup sweep: ``M_c(f) = F / ((a1 + a2)/2)`` (paper Eq. meff, M = 0).

    Parameters
    ----------
    frequency_hz : array_like, shape (n,)
        Sweep frequencies in Hz.
    force_n, accel1_ms2, accel2_ms2 : array_like of complex, shape (n,)
        Force (N) and acceleration (m/s^2) phasors of the empty cup.
    form : {"constant", "table"}
        Store the mean (with its spread) only, or also the complex table over frequency.
    source : str
        The sweep it came from (run file path or run id).

    Returns
    -------
    CupMassCalibration
    """
    if form not in KINDS:
        raise CalibrationError(f"cup-mass form {form!r}; use one of {KINDS}")
    f = np.asarray(frequency_hz, dtype=float)
    arrays = [np.asarray(v, dtype=complex) for v in (force_n, accel1_ms2, accel2_ms2)]
    if f.ndim != 1 or any(a.shape != f.shape for a in arrays):
        raise CalibrationError("cup-mass sweep: frequency, force and accelerations must be "
                               "1-D arrays of one length")
    force, a1, a2 = arrays
    accel = 0.5 * (a1 + a2)
    good = np.isfinite(f) & np.isfinite(force) & np.isfinite(accel) & (np.abs(accel) > 0)
    if np.count_nonzero(good) < 2:
        raise CalibrationError(f"cup-mass sweep {source!r} has {np.count_nonzero(good)} usable "
                               "points (finite force, non-zero acceleration); repeat the sweep")
    order = np.argsort(f[good])
    f, m = f[good][order], (force[good] / accel[good])[order]
    mean = float(np.mean(m.real))
    if not mean > 0:
        raise CalibrationError(f"empty-cup sweep {source!r} gives a cup mass of {mean:.4g} kg; "
                               "check the force gauge and accelerometer signs and sensitivities")
    values = {"form": form, "mass_kg": mean, "std_kg": float(np.std(m.real, ddof=1)),
              "mean_imag_kg": float(np.mean(m.imag)), "n_points": float(f.size),
              "min_frequency_hz": float(f[0]), "max_frequency_hz": float(f[-1])}
    if form == "table":
        values.update(table_frequency_hz=f, table_mass_re_kg=m.real, table_mass_im_kg=m.imag)
    units = {k: ("Hz" if k.endswith("_hz") else "kg" if k.endswith("_kg") else "1")
             for k in values if k != "form"}
    return CupMassCalibration(CalibrationRecord(kind="cup_mass", values=values, units=units,
                                                source=source))


def cup_mass_from_run(run, form: str = "constant") -> CupMassCalibration:
    """:func:`calibrate_cup_mass` from an empty-cup run (``app.storage.reader.RunData``)."""
    return calibrate_cup_mass(run.f_hz, run.force, run.accel1, run.accel2, form=form,
                              source=run.path)

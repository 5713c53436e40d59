"""Force gauge, accelerometers and drive monitor: physical signals -> volts at the scope.

Volts = physical value x sensitivity x conditioner gain (docs/CONFIG_FORMATS.md), plus white
Gaussian noise of a given rms at the conditioner output. The certificate written to the sensor
file may differ from the true sensitivity by ``certificate_error`` (relative), which is what a
known-mass calibration has to find; by default it is exact.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from effmass.simulators.plant.checks import non_negative, positive

G_N = 9.80665   # m/s^2 per g, for certificates quoted in mV/g


@dataclass(frozen=True)
class Sensor:
    """One ICP sensor on its conditioner channel.

    Parameters
    ----------
    model, serial : str
        As on the calibration certificate.
    sensitivity_v_per_unit : float
        True sensitivity in V/N (force) or V/(m/s^2) (acceleration).
    conditioner_gain : float
        V/V of the conditioner channel.
    noise_v : float
        White noise rms at the conditioner output, V.
    certificate_error : float
        Relative error of the certificate value written to the sensor file.
    """

    model: str
    serial: str
    sensitivity_v_per_unit: float
    conditioner_gain: float = 1.0
    noise_v: float = 2e-4
    certificate_error: float = 0.0

    def __post_init__(self):
        positive(self.sensitivity_v_per_unit, f"{self.serial} sensitivity", "V per SI unit")
        positive(self.conditioner_gain, f"{self.serial} conditioner_gain", "V/V")
        non_negative(self.noise_v, f"{self.serial} noise_v", "V rms")

    @property
    def volts_per_unit(self) -> float:
        """Overall V per N or per m/s^2 at the scope input."""
        return self.sensitivity_v_per_unit * self.conditioner_gain

    def certificate_mv_per_unit(self) -> float:
        """The sensitivity as the certificate states it, mV per SI unit."""
        return 1e3 * self.sensitivity_v_per_unit * (1.0 + self.certificate_error)


def _default_force() -> Sensor:
    return Sensor("PCB 208C01", "LW12345", 112.4e-3, 1.0)


def _default_accel(serial: str, mv_per_g: float) -> Sensor:
    return Sensor("PCB 352C23", serial, mv_per_g / G_N * 1e-3, 10.0)


@dataclass(frozen=True)
class SensorSuite:
    """The three transducers and the drive monitor (generator output, 1 V/V)."""

    force: Sensor = field(default_factory=_default_force)
    accel1: Sensor = field(default_factory=lambda: _default_accel("LW23456", 5.0))
    accel2: Sensor = field(default_factory=lambda: _default_accel("LW23457", 5.1))
    drive_noise_v: float = 1e-4

    def __post_init__(self):
        non_negative(self.drive_noise_v, "drive_noise_v", "V rms")

    def sensor_file_dict(self) -> dict[str, dict]:
        """The sensor file's tables (docs/CONFIG_FORMATS.md) from the certificates."""
        def entry(s: Sensor, key: str):
            return {"model": s.model, "serial": s.serial, key: s.certificate_mv_per_unit(),
                    "conditioner_gain": s.conditioner_gain}
        return {"force": entry(self.force, "sensitivity_mv_per_n"),
                "accel1": entry(self.accel1, "sensitivity_mv_per_ms2"),
                "accel2": entry(self.accel2, "sensitivity_mv_per_ms2")}

    def with_noise(self, scale: float) -> SensorSuite:
        """The same sensors with every noise floor multiplied by ``scale`` (0 = noiseless)."""
        k = non_negative(scale, "noise scale", "(factor)")
        return replace(self, force=replace(self.force, noise_v=self.force.noise_v * k),
                       accel1=replace(self.accel1, noise_v=self.accel1.noise_v * k),
                       accel2=replace(self.accel2, noise_v=self.accel2.noise_v * k),
                       drive_noise_v=self.drive_noise_v * k)

"""The shaker: waveform generator + power amplifier + the rig's safety limits.

Every drive request is checked against :class:`ShakerLimits` before anything is sent;
measured responses are checked with :meth:`Shaker.check_response` (displacement
amplitude from acceleration: ``x = a / omega**2``, ``omega = 2 pi f``). The generator
drives the amplifier's high-impedance input, so :meth:`Shaker.prepare` sets
``OUTP:LOAD INF`` and the amplitude unit to Vpp: the set amplitude is then the
amplifier's input voltage.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping

import numpy as np

from effmass.drivers.errors import LimitError
from effmass.drivers.instrument import checked_number
from effmass.drivers.shaker_limits import ShakerLimits
from effmass.drivers.waveform_generator import WaveformGenerator, amplitude_range_vpp

log = logging.getLogger(__name__)

NAME = "shaker"


class Shaker:
    """Drive the shaker within its limits.

    Parameters
    ----------
    generator : WaveformGenerator
        Open generator (the shaker does not close it).
    limits : ShakerLimits
        Hard limits.
    amplifier_gain : float
        Power-amplifier voltage gain, V/V (recorded; the limits apply to the generator).
    sleep : callable(seconds)
        Used between ramp-down steps (pass the run's clock for simulated time).
    """

    def __init__(self, generator: WaveformGenerator, limits: ShakerLimits,
                 amplifier_gain: float = 1.0, sleep: Callable[[float], None] = time.sleep):
        self.generator = generator
        self.limits = limits
        self.amplifier_gain = checked_number(amplifier_gain, 1e-9, math.inf, "V/V", NAME,
                                             "amplifier gain")
        self._sleep = sleep
        self._prepared = False
        self.frequency_hz: float | None = None
        self.amplitude_vpp: float | None = None
        self.output_on = False
        self.listing = False
        self.waveform = False

    @classmethod
    def from_config(cls, generator: WaveformGenerator, section: Mapping[str, float],
                    sleep: Callable[[float], None] = time.sleep) -> Shaker:
        """A shaker from the rig config's ``[shaker]`` table (``amplifier_gain`` + limits)."""
        gain = section.get("amplifier_gain", 1.0)
        return cls(generator, ShakerLimits.from_config(section), gain, sleep)

    def prepare(self) -> None:
        """Output off, sine, Vpp units, high-impedance load, sync output on (for the scope)."""
        gen = self.generator
        gen.output_off()
        self.output_on = False
        gen.function = "SIN"
        gen.amplitude_unit = "VPP"
        gen.load = math.inf
        gen.sync = True
        self._prepared = True

    def check_drive(self, frequency_hz: float, amplitude_vpp: float) -> tuple[float, float]:
        """Validate a drive request against the limits; nothing is sent.

        Returns
        -------
        (frequency_hz, amplitude_vpp) : tuple of float

        Raises
        ------
        LimitError
        """
        lim = self.limits
        f = checked_number(frequency_hz, lim.min_frequency_hz, lim.max_frequency_hz, "Hz",
                           NAME, "drive frequency")
        vpp = checked_number(amplitude_vpp, 0.0, lim.max_drive_vpp, "Vpp", NAME,
                             "drive amplitude")
        if vpp == 0.0:
            raise LimitError(NAME, "a drive amplitude of 0 Vpp cannot be set; use "
                             "ramp_down() or safe() to stop the drive.")
        return f, vpp

    def set_drive(self, frequency_hz: float, amplitude_vpp: float) -> None:
        """Drive at ``frequency_hz`` with ``amplitude_vpp`` (generator output, Vpp).

        Checks the limits first; sends the frequency as a single write (phase-continuous
        stepped sine), the amplitude and output state only when they change.

        Raises
        ------
        LimitError
            Beyond a limit; nothing was sent.
        """
        f, vpp = self.check_drive(frequency_hz, amplitude_vpp)
        if not self._prepared:
            self.prepare()
        if self.listing:
            self.generator.end_list()
            self.listing = False
        if self.waveform:
            self.generator.function = "SIN"
            self.waveform = False
        self.generator.set_frequency(f)
        self.frequency_hz = f
        self._level_and_on(vpp)

    def _level_and_on(self, vpp: float) -> None:
        """The amplitude and the output on, each only if it changes."""
        if vpp != self.amplitude_vpp:
            self.generator.amplitude = vpp
            self.amplitude_vpp = vpp
        if not self.output_on:
            self.generator.output = True
            self.output_on = True

    def step_list(self, frequencies_hz, amplitude_vpp: float, dwell_s: float,
                  delay_s: float) -> None:
        """Drive a block of frequencies stepped by the generator's own clock at one amplitude
        (see :meth:`WaveformGenerator.run_list`); the next :meth:`set_drive` ends the list.

        Raises
        ------
        LimitError
            A frequency or the amplitude beyond a limit; nothing was sent.
        """
        checked = [self.check_drive(f, amplitude_vpp) for f in frequencies_hz]
        if not self._prepared:
            self.prepare()
        self._level_and_on(checked[0][1])
        self.listing = True
        self.generator.run_list([f for f, _ in checked], dwell_s, delay_s)
        self.frequency_hz = checked[-1][0]

    def play_waveform(self, name: str, samples, sample_rate: float, amplitude_vpp: float,
                      band_hz: tuple[float, float]) -> None:
        """Drive a periodic arbitrary waveform (one period in ``samples``, -1..+1) at
        ``amplitude_vpp`` full scale; ``band_hz`` (its lowest and highest line) must lie in
        the shaker's range. The next :meth:`set_drive` goes back to the sine.

        Raises
        ------
        LimitError
            The band or the amplitude beyond a limit; nothing was sent.
        """
        lo, vpp = self.check_drive(band_hz[0], amplitude_vpp)
        self.check_drive(band_hz[1], vpp)
        if not self._prepared:
            self.prepare()
        if self.listing:
            self.generator.end_list()
            self.listing = False
        if self.output_on:
            self.generator.output_off()
            self.output_on = False
        self.generator.load_arbitrary(name, samples)
        self.generator.play_arbitrary(name, sample_rate, vpp)
        self.waveform = True
        self.amplitude_vpp = vpp
        self.output_on = True
        self.frequency_hz = None

    def set_waveform_amplitude(self, amplitude_vpp: float) -> None:
        """Change the amplitude of the playing waveform (full scale, Vpp).

        Raises
        ------
        LimitError
            No waveform plays, or the amplitude is beyond the limit; nothing was sent.
        """
        if not self.waveform:
            raise LimitError(NAME, "no arbitrary waveform plays; start one with play_waveform")
        vpp = checked_number(amplitude_vpp, 1e-9, self.limits.max_drive_vpp, "Vpp", NAME,
                             "drive amplitude")
        self._level_and_on(vpp)

    def stop_waveform(self) -> None:
        """Output off, then back to the sine (the arbitrary waveform ends at once)."""
        self.generator.output_off()
        self.output_on = False
        if self.waveform:
            self.generator.function = "SIN"
            self.waveform = False

    def check_response(self, frequency_hz: float, accel_ms2: complex | float,
                       force_n: complex | float) -> None:
        """Refuse a measured response beyond the displacement, acceleration or force limit.

        Parameters
        ----------
        frequency_hz : float
            Drive frequency, Hz.
        accel_ms2, force_n : complex or float
            Measured amplitudes (phasors accepted; their modulus is used), m/s^2 and N.

        Raises
        ------
        LimitError
            Naming the quantity, the measured value and the limit.
        """
        lim = self.limits
        f = checked_number(frequency_hz, lim.min_frequency_hz, lim.max_frequency_hz, "Hz",
                           NAME, "response frequency")
        accel = float(np.abs(accel_ms2))
        force = float(np.abs(force_n))
        displacement = accel / (2.0 * math.pi * f) ** 2
        for what, value, limit, unit in (
                ("acceleration", accel, lim.max_acceleration_ms2, "m/s^2"),
                ("displacement", displacement, lim.max_displacement_m, "m"),
                ("force", force, lim.max_force_n, "N")):
            if not value <= limit:
                raise LimitError(NAME, f"measured {what} amplitude {value:.4g} {unit} at "
                                 f"{frequency_hz:g} Hz exceeds the shaker limit {limit:g} "
                                 f"{unit}; lower the drive amplitude.")

    def ramp_down(self, steps: int = 10, duration_s: float = 0.5) -> None:
        """Lower the amplitude geometrically to the generator minimum in ``steps``, then off.

        Parameters
        ----------
        steps : int
            Amplitude steps before the output is switched off (0: off at once).
        duration_s : float
            Total time of the ramp, s.
        """
        try:
            checked_number(duration_s, 0.0, 60.0, "s", NAME, "ramp-down duration")
            if self.output_on and self.amplitude_vpp is not None and steps > 0:
                low = amplitude_range_vpp(math.inf)[0]
                for vpp in np.geomspace(self.amplitude_vpp, low, steps + 1)[1:]:
                    # No error-queue round trip per step: the ramp must end quickly, and
                    # output_off() below reads the queue once.
                    WaveformGenerator.amplitude.send(self.generator, float(vpp), check_errors=False)
                    self.amplitude_vpp = float(vpp)
                    self._sleep(duration_s / steps)
        finally:
            # Whatever interrupted the ramp, the drive must end up off.
            self.generator.output_off()
            self.output_on = False

    def safe(self) -> None:
        """Output off. Never raises: a failure is logged and the caller carries on."""
        try:
            self.generator.output_off()
            self.output_on = False
        # The safety path must survive anything, also a closed or broken link.
        except Exception:
            log.exception("could not switch the shaker drive off; switch the "
                          "generator output off by hand")

    def switch_off(self, attempts: int = 2) -> bool:
        """Output off and read back: True only when the generator reports the output off.

        Never raises. Each attempt is one write and one query, so it is bounded by the link
        timeout; a failed attempt leaves the link stale and the next one reconnects.
        """
        for attempt in range(attempts):
            try:
                WaveformGenerator.output.send(self.generator, False, check_errors=False)
                if WaveformGenerator.output.__get__(self.generator) is False:
                    self.output_on = False
                    return True
            # The safety path must survive anything, also a closed or broken link.
            except Exception:
                log.warning("switching the shaker drive off failed (attempt %d of %d)",
                            attempt + 1, attempts, exc_info=True)
        return False

    def __enter__(self) -> Shaker:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.safe()

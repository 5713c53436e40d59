"""The scope's own physics: its sample clock and the noise at its converter.

A scope's sample clock is not the generator's: each instrument runs from its own reference
oscillator, so a record the scope takes at ``dt`` apart is really ``dt / (1 + error)`` apart
in the generator's time (the simulation's time here). A waveform exactly periodic in the
generator's time is then not periodic in the scope's samples: ``n`` samples of a period are
``n (1 + error)`` of the scope's, and its lines sit ``k error`` bins off the record's grid.
The converter adds its own noise before it quantises; that noise dithers the quantiser, so
its error does not repeat period after period even where the clocks agree.

Figures [E]: a reference oscillator without an ovenised option keeps within 1-2 ppm of nominal
(the 33500B and InfiniiVision 3000T data-sheet figures were not at hand), so the scope's
error against the generator is the difference of two draws within +-1.5 ppm; a 12-bit
converter's own noise of about half an LSB rms (an effective resolution near 11.3 bits).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from effmass.simulators.plant.checks import finite, non_negative
from effmass.simulators.plant.errors import PlantParameterError

ADC_LEVELS = 4096
"""Codes over the full range of the 12-bit converter (an LSB is ``range / ADC_LEVELS``)."""
OSCILLATOR_PPM = 1.5
"""Half-width of each instrument's reference-oscillator error, ppm [E]."""
ADC_NOISE_LSB = 0.5
"""The converter's own noise, rms, in LSB of the 12-bit code [E]."""


@dataclass
class ScopeFrontEnd:
    """The scope's sample clock error and converter noise.

    Parameters
    ----------
    clock_error : float
        Relative frequency error of the scope's sample clock against the generator's
        (0: locked to it; 1e-6 is 1 ppm fast).
    adc_noise_lsb : float
        Converter noise, rms, in LSB of the 12-bit code (0: none).
    seed : int or tuple
        Seeds the converter noise.
    """

    clock_error: float = 0.0
    adc_noise_lsb: float = 0.0
    seed: int | tuple = 0
    _rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self):
        self.clock_error = finite(self.clock_error, "scope clock error", "1")
        if abs(self.clock_error) >= 1e-3:
            raise PlantParameterError(f"scope clock error {self.clock_error!r}: an oscillator is within "
                             "1e-3 of its nominal frequency")
        self.adc_noise_lsb = non_negative(self.adc_noise_lsb, "ADC noise", "LSB")
        self._rng = np.random.default_rng(self.seed)

    @classmethod
    def realistic(cls, seed: int) -> ScopeFrontEnd:
        """Two free-running oscillators (the generator's and the scope's) and the converter's
        noise, drawn from ``seed`` (module docstring)."""
        rng = np.random.default_rng((seed, 7))
        generator, scope = rng.uniform(-OSCILLATOR_PPM, OSCILLATOR_PPM, 2) * 1e-6
        return cls(clock_error=float((1 + scope) / (1 + generator) - 1),
                   adc_noise_lsb=ADC_NOISE_LSB, seed=(seed, 8))

    def sample_interval(self, nominal_s: float) -> float:
        """The generator-time interval between samples the scope takes ``nominal_s`` apart."""
        return nominal_s / (1.0 + self.clock_error)

    def digitise(self, volts: np.ndarray, range_v: float) -> np.ndarray:
        """``volts`` at the converter's input plus its own noise (a new array)."""
        out = np.array(volts, dtype=float)
        if self.adc_noise_lsb > 0:
            out += self._rng.standard_normal(out.shape) * (self.adc_noise_lsb * range_v
                                                           / ADC_LEVELS)
        return out

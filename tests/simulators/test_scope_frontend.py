"""The scope's front end: a sample clock off the generator's by a few ppm and the
converter's own noise, drawn per seed."""

import numpy as np
import pytest

from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.scope_frontend import (
    ADC_LEVELS,
    ADC_NOISE_LSB,
    OSCILLATOR_PPM,
    ScopeFrontEnd,
)


def test_two_free_running_oscillators_differ_by_ppm_and_differ_per_seed():
    errors = [ScopeFrontEnd.realistic(seed).clock_error for seed in range(50)]
    assert np.max(np.abs(errors)) <= 2 * OSCILLATOR_PPM * 1e-6 * (1 + 1e-6)
    assert np.std(errors) > 0.5 * OSCILLATOR_PPM * 1e-6
    assert ScopeFrontEnd.realistic(3).clock_error == ScopeFrontEnd.realistic(3).clock_error


def test_a_fast_scope_clock_samples_closer_in_the_generators_time():
    fe = ScopeFrontEnd(clock_error=2e-6)
    assert fe.sample_interval(1e-4) == pytest.approx(1e-4 / (1 + 2e-6), rel=1e-15)
    assert ScopeFrontEnd().sample_interval(1e-4) == 1e-4


def test_the_converter_adds_its_noise_in_lsb_of_the_range():
    fe = ScopeFrontEnd(adc_noise_lsb=ADC_NOISE_LSB, seed=1)
    volts = np.full(200_000, 0.3)
    out = fe.digitise(volts, 8.0)
    assert np.std(out) == pytest.approx(ADC_NOISE_LSB * 8.0 / ADC_LEVELS, rel=0.02)
    assert np.mean(out) == pytest.approx(0.3, abs=1e-4) and np.all(volts == 0.3)
    np.testing.assert_array_equal(ScopeFrontEnd().digitise(volts, 8.0), volts)


@pytest.mark.parametrize("kwargs, words", [({"clock_error": 1e-3}, "within 1e-3"),
                                           ({"clock_error": float("nan")}, "finite"),
                                           ({"adc_noise_lsb": -1.0}, "ADC noise")])
def test_an_impossible_front_end_is_refused(kwargs, words):
    with pytest.raises(PlantParameterError, match=words):
        ScopeFrontEnd(**kwargs)

from types import SimpleNamespace

import numpy as np
import pytest

from effmass.app.gui.analysis_views import _second, plus_minus


def test_the_second_mode_is_drawn_with_the_size_of_its_complex_std():
    # pole_std holds std(Re) + i std(Im) per pole (analysis.result.PoleFit); the scaling view
    # failed on every campaign with a second mode by unpacking it as a pair.
    fit = SimpleNamespace(poles=np.array([6e4 - 2e3j, 9e4 - 4e3j]),
                          pole_std=np.array([3 + 4j, 30 + 40j]))
    run = SimpleNamespace(fit=fit, second_mode_index=1)
    assert _second(run) == (9e4 - 4e3j, 50.0)
    assert _second(SimpleNamespace(fit=fit, second_mode_index=None)) is None


@pytest.mark.parametrize("value, std, text", [
    (1.23456, 0.0021, "1.2346 ± 0.0021"),
    (10.5, 2e-5, "10.500000 ± 0.000020"),     # not "10.5000 ± 0.0000"
    (1234.7, 12.0, "1235 ± 12"),
    (0.5, 0.0, "0.5 ± 0"),                    # no std to round to
    (0.5, float("nan"), "0.5 ± nan"),
])
def test_values_are_printed_to_the_decimals_of_their_std(value, std, text):
    assert plus_minus(value, std) == text

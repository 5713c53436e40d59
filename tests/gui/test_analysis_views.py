from types import SimpleNamespace

import numpy as np

from effmass.app.gui.analysis_views import _second


def test_the_second_mode_is_drawn_with_the_size_of_its_complex_std():
    # pole_std holds std(Re) + i std(Im) per pole (analysis.result.PoleFit); the scaling view
    # failed on every campaign with a second mode by unpacking it as a pair.
    fit = SimpleNamespace(poles=np.array([6e4 - 2e3j, 9e4 - 4e3j]),
                          pole_std=np.array([3 + 4j, 30 + 40j]))
    run = SimpleNamespace(fit=fit, second_mode_index=1)
    assert _second(run) == (9e4 - 4e3j, 50.0)
    assert _second(SimpleNamespace(fit=fit, second_mode_index=None)) is None

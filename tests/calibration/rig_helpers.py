"""Short plans and replayed reference masses for calibration and campaign sweeps on the simulated rig.

The rig itself comes from the root conftest (``start_simulated_rig``, ``open_rig_on``).
"""

import numpy as np

from effmass.analysis.spectrum import Spectrum
from effmass.app.plan import FrequencyPlan, SweepSettings

# Short plans keep each sweep well under a second in fast mode.
PLAN = FrequencyPlan(start_hz=500.0, stop_hz=2400.0, step_hz=100.0)
SETTINGS = SweepSettings()


def flat_mass(mass_kg: float) -> Spectrum:
    """A frequency-independent M = mass_kg to replay: 0 is the empty cup, > 0 a solid mass."""
    f = np.linspace(10.0, 20000.0, 200)
    return Spectrum(f, np.full(f.size, complex(mass_kg)), source=f"flat {mass_kg} kg")


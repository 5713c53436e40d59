"""A fast simulated rig opened through the real drivers, for calibration and campaign tests."""

import contextlib

import numpy as np

from effmass.analysis.spectrum import Spectrum
from effmass.app.commands.wiring import open_rig
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.simulators.launcher import SimulatedRig

# Short plans keep each sweep well under a second in fast mode.
PLAN = FrequencyPlan(start_hz=500.0, stop_hz=2400.0, step_hz=100.0)
SETTINGS = SweepSettings()


def flat_mass(mass_kg: float) -> Spectrum:
    """A frequency-independent M = mass_kg to replay: 0 is the empty cup, > 0 a solid mass."""
    f = np.linspace(10.0, 20000.0, 200)
    return Spectrum(f, np.full(f.size, complex(mass_kg)), source=f"flat {mass_kg} kg")


@contextlib.contextmanager
def open_simulated_rig(folder, replay=None, seed=0):
    """Yield ``(simulator, rig)`` (tungsten, or ``replay``'s M(f)); closed and stopped after."""
    with SimulatedRig(fast=True, seed=seed, replay=replay) as simulator:
        with open_rig(simulator.write_config(folder)) as rig:
            yield simulator, rig

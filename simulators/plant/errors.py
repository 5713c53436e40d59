"""Typed errors of the simulated plant: each names what is wrong and what to do.

They derive from ``simulators.errors.SimulatorError`` so the launcher catches them with the
rest of the simulator's errors.
"""

from effmass.simulators.errors import SimulatorError


class PlantError(SimulatorError, ValueError):
    """Base class for every error the simulated plant raises on a bad argument or file."""


class PlantParameterError(PlantError):
    """A physical parameter (stress, frequency, mass, drive, geometry) is out of range."""


class ReplayError(PlantError):
    """A recorded effective mass cannot be replayed (bad file, bad arrays, wrong shape)."""

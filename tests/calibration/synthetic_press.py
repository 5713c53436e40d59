"""A synthetic press cycle with a known exponent, for the press and cap tests."""

import math

import numpy as np

from effmass.app.calibration.press import CUP_INNER_DIAMETER_M, PressCycle

AREA_M2 = math.pi * CUP_INNER_DIAMETER_M**2 / 4
ALPHA = 1.15
TRAVEL_M = 1.3e-3
CONTACT_M = 0.3e-3
SET_M = 0.25e-3
PEAK_PA = 250e3


def load_stress(x):
    """Load branch: sigma = PEAK (x / TRAVEL)^ALPHA, x from first contact (m)."""
    return PEAK_PA * (np.clip(x, 0, None) / TRAVEL_M) ** ALPHA


def unload_stress(x):
    """Unload branch from the turning point down to the residual set ``SET_M``."""
    return PEAK_PA * (np.clip(x - SET_M, 0, None) / (TRAVEL_M - SET_M)) ** ALPHA


def press_cycle(noise_n=0.2, n=300, seed=0):
    """Travel from the press zero (contact at CONTACT_M) to TRAVEL_M beyond contact and back."""
    x_load = np.linspace(0.0, TRAVEL_M, n)
    x_unload = np.linspace(TRAVEL_M, 0.1e-3, n)[1:]
    stress = np.concatenate([load_stress(x_load), unload_stress(x_unload)])
    force = stress * AREA_M2 + np.random.default_rng(seed).normal(0, noise_n, stress.size)
    x = np.concatenate([x_load, x_unload]) + CONTACT_M
    return PressCycle(x, force, source="synthetic")

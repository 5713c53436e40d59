"""Synthetic campaigns with known scaling, shared by the command and report tests."""

import dataclasses

import numpy as np

from effmass.analysis.model import oscillator_pole
from effmass.analysis.synthetic import XI_S, noisy_spectrum
from effmass.common.stress_path import LoadBranch

GRID_HZ = np.arange(100.0, 15000.0, 20.0)
PREFACTOR_KHZ = 3.27
OMEGA_PRIME = 0.15
META = {"material": "tungsten powder", "size": "150 um", "shape": "irregular", "damping": "coating"}


def campaign(stresses_pa, *, branch=LoadBranch.LOAD, omega_prime=OMEGA_PRIME, noise_rel=1e-3, seed=0, upper=()):
    """Spectra of a main mode on ``|f*| = 3.27 sigma^Omega'`` (kHz, kPa) and a second mode at 1.5 |f*|
    with a sixth of its residue, both on the damping parabola of ``XI_S`` (Hz reading), plus
    ``upper`` modes given as ``(ratio to |f*|, residue divisor)``."""
    out = []
    for k, stress in enumerate(stresses_pa):
        f_star = 1e3 * PREFACTOR_KHZ * (stress / 1e3) ** omega_prime
        shape = [(1.0, 1.0), (1.5, 6.0), *upper]
        modes = [oscillator_pole(0.06, r * f_star, 1.0 / (XI_S * r * f_star)) for r, _ in shape]
        modes = [(p, a / d) for (p, a), (_, d) in zip(modes, shape)]
        spectrum, _ = noisy_spectrum(GRID_HZ, [m[0] for m in modes], [m[1] for m in modes], noise_rel,
                                     seed=seed + k, source=f"{branch.value}{k}.csv")
        out.append(dataclasses.replace(spectrum, stress_pa=float(stress), metadata=META, branch=branch))
    return out

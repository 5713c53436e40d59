"""A packing as the plant's sample: M(omega; sigma) and its exact poles at any cap stress.

The sample interface of ``simulators/plant/sample.py`` (``poles_residues``, ``effective_mass``,
``flat_mass_kg``, ``omega_star``) over one packing: it is prepared once at ``base_stress_pa``
(``compress.prepare``) and every stress is reached from it by ``compress.restress`` along a
ladder of stresses (deterministic: the same stress gives the same packing whatever was asked
before). Packings go
to the disk cache. ``M(omega)`` and the plant's poles are the Krylov model (Gauss quadrature,
``krylov.py``); ``exact_poles_residues`` are its nodes in the band, which are the packing's
own modes there (within each node's Ritz bound, ``KrylovModel.bound``; 1e-10 for the main mode,
tested against ARPACK), the
truth an analysis is compared with. (ARPACK for every mode below 20 kHz takes 20 s at N = 200
and grows with the number of modes: docs/bench/packing.md.)
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from effmass.analysis.result import characteristic_index
from effmass.simulators.plant.checks import finite_frequencies, positive
from effmass.simulators.plant.packing.cache import PackingCache
from effmass.simulators.plant.packing.compress import prepare, restress
from effmass.simulators.plant.packing.dynamics import LinearSystem, packing_system
from effmass.simulators.plant.packing.geometry import Packing, PackingSpec
from effmass.simulators.plant.packing.krylov import KrylovModel, krylov_model
from effmass.simulators.plant.packing.modes import Modes

BASE_STRESS_PA = 40e3         # preparation stress: the bottom of the paper's series
BAND_TOP_HZ = 20e3            # the Krylov model converges up to here; exact modes kept up to here
DEFAULT_GRAINS = 1000
STANDARD_BAND_HZ = np.arange(100.0, 14991.0, 10.0)     # the standard plan, where omega* is looked for
LADDER_RATIO = 2.0            # stress ratio of the ladder's rungs (PackingSample.packing)
# Wall time at N = 1000 of a stress step with its Krylov model, and of the first compression,
# on the shared 2-core machine at load 13, and the powers of N they grow with (N = 200, 1000,
# 3000 in one run: docs/bench/packing.md). The wait a client grants is SETTLE_MARGIN times
# the cost, between MIN_SETTLE_S and MAX_SETTLE_S.
STEP_S_AT_1000, STEP_POWER = 7.5, 1.7
PREPARE_S_AT_1000, PREPARE_POWER = 45.0, 2.7
SETTLE_MARGIN = 5.0
MIN_SETTLE_S = 30.0
MAX_SETTLE_S = 1800.0


@dataclass(frozen=True, eq=False)
class StressState:
    """Everything the sample knows at one stress."""

    packing: Packing
    system: LinearSystem
    model: KrylovModel
    modes: Modes

    @property
    def omega_star(self) -> complex:
        """The characteristic pole, rad/s: by the analysis' own rule
        (``analysis.result.characteristic_index``: the largest residue among the resonant modes
        under the half-maximum of M2's main peak in the standard band), on the exact modes."""
        poles, residues = self.modes.poles_residues()
        omega = 2.0 * np.pi * STANDARD_BAND_HZ
        m2 = self.model.effective_mass(omega).imag
        return complex(poles[characteristic_index(poles, residues, omega, m2)])


class PackingSample:
    """The plant's sample made of one packing (see the module docstring).

    Parameters
    ----------
    spec : PackingSpec
    base_stress_pa : float
        Stress of the first compression (40 kPa); also the least stress the grains feel with
        the cap loose (``min_stress_pa``), the compaction's residue.
    cache : PackingCache, optional
        Where packings are kept (default folder: ``cache.default_folder()``).
    band_top_hz : float
        Top of the band of ``exact_poles_residues`` and of the Krylov check.
    """

    flat_mass_kg = 0.0
    alpha = 1.5        # Hertz contacts: the press law's exponent (paper Eq. hertzNL)
    shape = "sphere"
    coating = "none"

    def __init__(self, spec: PackingSpec, base_stress_pa: float = BASE_STRESS_PA,
                 cache: PackingCache | None = None, band_top_hz: float = BAND_TOP_HZ):
        self.spec = spec
        self.base_stress_pa = positive(base_stress_pa, "base stress", "Pa")
        self.cache = cache or PackingCache()
        self.band_top_hz = positive(band_top_hz, "band top", "Hz")
        self._states: dict[float, StressState] = {}
        self._lock = threading.Lock()

    @classmethod
    def preset(cls, name: str, n_grains: int = DEFAULT_GRAINS, seed: int = 0, **options) -> PackingSample:
        """A packing of ``n_grains`` spheres of the preset material ``name`` (tungsten, glass, steel)."""
        return cls(PackingSpec(n_grains, name, seed=seed), **options)

    @property
    def material(self) -> str:
        """What the sample is: the grain material and the packing's size."""
        return f"{self.spec.mat.name} spheres (simulated packing, N = {self.spec.n_grains}, seed {self.spec.seed})"

    @property
    def size_m(self) -> float:
        """Grain diameter, m."""
        return 2.0 * self.spec.radius_m

    @property
    def static_mass_kg(self) -> float:
        """``M0``: the mass of the grains in the cup (the preparation's rattlers taken out), kg."""
        return self.packing(self.base_stress_pa).n_grains * self.spec.grain_mass_kg

    @property
    def min_stress_pa(self) -> float:
        """The least stress of the packing (its preparation stress), Pa."""
        return self.base_stress_pa

    def packing(self, stress_pa: float) -> Packing:
        """The packing in equilibrium at ``stress_pa`` (from the cache when it is there).

        Stresses are reached along a fixed ladder ``base * 2^k`` (k > 0 above the base,
        k < 0 below): a stress is restressed from the rung next to it on the base's side, each
        rung from the one before. So a stress gives the same packing whatever was asked
        before, and a series reuses the rungs of the stresses under it (one FIRE + Newton
        per new stress and per new rung).
        """
        stress = positive(stress_pa, "stress", "Pa")
        if stress == self.base_stress_pa:
            found = self.cache.load(self.spec, self.base_stress_pa, self.base_stress_pa)
            if found is None:
                found = prepare(self.spec, self.base_stress_pa)
                self.cache.store(found, self.base_stress_pa)
            return found
        found = self.cache.load(self.spec, self.base_stress_pa, stress)
        if found is None:
            found = restress(self.packing(self._rung_before(stress)), stress)
            self.cache.store(found, self.base_stress_pa)
        return found

    def _rung_before(self, stress: float) -> float:
        """The ladder's rung nearest ``stress`` on the base's side (the base itself if none)."""
        steps = math.log2(stress / self.base_stress_pa)
        k = math.ceil(abs(steps)) - 1
        rung = self.base_stress_pa * LADDER_RATIO ** math.copysign(k, steps)
        while k > 0 and abs(math.log2(rung / self.base_stress_pa)) >= abs(steps):
            k -= 1          # rounding put the rung on the stress or beyond it
            rung = self.base_stress_pa * LADDER_RATIO ** math.copysign(k, steps)
        return rung

    @property
    def change_wait_s(self) -> float:
        """The most wall time a new stress or the first use may take here, s (the simulator's
        ``SAMPle:SETTle?``): a new stress costs a ladder rung and the stress itself (FIRE,
        Newton, the Krylov model), the first use the first compression too; measured on 2
        loaded cores (docs/bench/packing.md), times a margin, bounded."""
        n = self.spec.n_grains / 1000.0
        wait = 2.0 * STEP_S_AT_1000 * n**STEP_POWER
        if self.cache.load(self.spec, self.base_stress_pa, self.base_stress_pa) is None:
            wait += PREPARE_S_AT_1000 * n**PREPARE_POWER
        return float(min(max(SETTLE_MARGIN * wait, MIN_SETTLE_S), MAX_SETTLE_S))

    def state(self, stress_pa: float) -> StressState:
        """Packing, linear system, Krylov model and band modes at ``stress_pa`` (kept in memory)."""
        stress = positive(stress_pa, "stress", "Pa")
        with self._lock:
            if stress not in self._states:
                packing = self.packing(stress)
                system = packing_system(packing)
                model = krylov_model(system, self.band_top_hz)
                self._states[stress] = StressState(packing, system, model, model.band(self.band_top_hz))
            return self._states[stress]

    def poles_residues(self, stress_pa: float):
        """The Krylov model's poles (rad/s) and residues (kg rad/s): all of M(omega)."""
        return self.state(stress_pa).model.poles_residues()

    def exact_poles_residues(self, stress_pa: float):
        """The packing's own modes up to ``band_top_hz``: poles (rad/s) and residues (kg rad/s)."""
        return self.state(stress_pa).modes.poles_residues()

    def effective_mass(self, f_hz, stress_pa: float) -> np.ndarray:
        """``M(f)`` in kg at frequencies ``f_hz`` (Hz) and the cap stress ``stress_pa``."""
        f = finite_frequencies(f_hz)
        return self.state(stress_pa).model.effective_mass(2.0 * np.pi * f)

    def omega_star(self, stress_pa: float) -> complex:
        """The characteristic pole at ``stress_pa``, rad/s (truth for tests)."""
        return self.state(stress_pa).omega_star

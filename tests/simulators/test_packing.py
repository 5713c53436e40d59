"""The packing simulator: equilibrium, linear dynamics, Krylov model, exact poles (small N)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from effmass.analysis.model import pole_expansion, static_mass
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.packing.cache import PackingCache
from effmass.simulators.plant.packing.compress import MIN_CONTACTS, prepare, restress
from effmass.simulators.plant.packing.contacts import cap_force, find_contacts
from effmass.simulators.plant.packing.dynamics import direct_effective_mass, linear_system, packing_system
from effmass.simulators.plant.packing.ensemble import coverage_case
from effmass.simulators.plant.packing.geometry import PackingSpec
from effmass.simulators.plant.packing.krylov import krylov_model
from effmass.simulators.plant.packing.modes import all_modes, band_modes, modal_effective_mass
from effmass.simulators.plant.packing.sample import MAX_SETTLE_S, MIN_SETTLE_S, PackingSample

STRESS_PA = 44.8e3


@pytest.fixture(scope="module")
def packing():
    return prepare(PackingSpec(60, "tungsten", seed=3), STRESS_PA)


@pytest.fixture(scope="module")
def system(packing):
    return packing_system(packing)


@pytest.fixture(scope="module")
def model(system):
    return krylov_model(system)


def _contacts(packing):
    s = packing.spec
    return find_contacts(packing.positions_m, s.radius_m, s.cup_radius_m, packing.cap_height_m)


def test_packing_is_in_equilibrium_under_the_cap(packing):
    spec = packing.spec
    contacts = _contacts(packing)
    assert cap_force(contacts, spec.mat.k_n, spec.radius_m) / spec.cup_area_m2 == pytest.approx(STRESS_PA, rel=1e-6)
    assert 0.45 < packing.packing_fraction < 0.66
    active = contacts.restricted(packing.active)
    assert np.all(active.counts(packing.n_active) >= MIN_CONTACTS)
    assert packing.n_active == packing.n_grains >= 0.8 * spec.n_grains   # rattlers taken out


def test_static_mass_is_exact(system, model):
    m0 = system.static_mass_kg
    assert m0 == pytest.approx(system.mass[2::6].sum(), rel=1e-15)
    assert model.effective_mass(0.0) == pytest.approx(m0, rel=1e-14, abs=0)
    assert direct_effective_mass(system, [0.0])[0] == pytest.approx(m0, rel=1e-12, abs=0)
    poles, residues = model.poles_residues()
    assert static_mass(poles, residues) == pytest.approx(m0, rel=1e-12)


def test_rigid_motion_stores_no_energy(system):
    k1 = system.stiffness @ system.rigid_z
    scale = np.max(np.abs(system.wall_drive))
    assert np.max(np.abs(k1 - system.wall_drive)) < 1e-13 * scale
    assert np.max(np.abs(system.stiffness - system.stiffness.T)) < 1e-13 * np.max(np.abs(system.stiffness))


def test_krylov_model_matches_direct_solves(system, model):
    omega = 2 * np.pi * np.array([100.0, 1000.0, 4000.0, 6000.0, 9000.0, 12000.0, 14990.0])
    direct = direct_effective_mass(system, omega)
    assert np.max(np.abs(model.effective_mass(omega) - direct)) < 1e-10 * np.max(np.abs(direct))
    poles, residues = model.poles_residues()
    assert np.all(poles.imag < 0)
    assert np.max(np.abs(pole_expansion(omega, poles, residues) - direct)) < 1e-10 * np.max(np.abs(direct))


def test_krylov_nodes_in_band_are_the_modes(system, model):
    # Nodes converge as far as they show in M (close modes may share one, within its Ritz bound);
    # the main one fully.
    exact = band_modes(system, 15e3)
    lam = exact.lam[np.argmax(exact.weight)]
    assert np.min(np.abs(model.modes.lam - lam)) < 1e-10 * lam
    band = model.band(15e3)
    shown = band.weight > 1e-3 * system.static_mass_kg
    for node, bound in zip(band.lam[shown], model.bound[: band.lam.size][shown]):
        assert np.min(np.abs(exact.lam - node)) / node <= max(bound, 1e-12)


def test_main_peak_has_positive_m2_and_a_damped_pole(system):
    modes = band_modes(system, 20e3)
    poles, residues = modes.poles_residues()
    star = poles[np.argmax(np.abs(residues))]
    assert star.imag < 0 < star.real
    m = modal_effective_mass(abs(star), modes.lam, modes.weight, modes.tau_s)
    assert m.imag > 0


def test_poles_from_modes_are_the_roots_of_det_h():
    packing = prepare(PackingSpec(24, "glass", seed=1), STRESS_PA)
    system = packing_system(packing)
    # det H = det M det(-w^2 + (1 - i w tau) K_hat): the roots of the mass-scaled problem, from the
    # companion linearisation of the quadratic eigenproblem (non-symmetric QZ, no modes used).
    d = 1.0 / np.sqrt(system.mass)
    k = d[:, None] * system.stiffness.toarray() * d[None, :]
    n = k.shape[0]
    scale = np.sqrt(np.max(np.abs(k)))           # balances the pencil (w ~ sqrt(K_hat))
    ks = k / scale**2
    a_lin = np.block([[np.zeros((n, n)), np.eye(n)], [ks, -1j * system.tau_s * scale * ks]])
    roots = scale * scipy.linalg.eigvals(a_lin)
    modes = all_modes(system)
    poles, _ = modes.poles_residues()
    under = poles.real > 0
    expected = np.concatenate([poles[under], -np.conj(poles[under]), poles[~under]])
    assert expected.size == 2 * n
    top = np.max(np.abs(expected))
    for p in expected:
        assert np.min(np.abs(roots - p)) < 1e-11 * top
    star = poles[under][0]
    sv = scipy.linalg.svdvals(system.dynamical_matrix(star).toarray())
    assert sv[-1] < 1e-9 * sv[0]
    omega = 2 * np.pi * np.array([500.0, 7000.0, 13000.0])
    direct = direct_effective_mass(system, omega)
    assert np.max(np.abs(modal_effective_mass(omega, modes.lam, modes.weight, modes.tau_s) - direct)) \
        < 1e-10 * np.max(np.abs(direct))


def test_affine_stress_series_gives_one_sixth(packing):
    spec = packing.spec
    contacts = _contacts(packing).restricted(packing.active)
    mat = spec.mat
    stresses, frequencies = [], []
    for factor in np.geomspace(1.0, 30.0, 6):
        scaled = contacts.scaled(factor)
        stress = cap_force(scaled, mat.k_n, spec.radius_m) / spec.cup_area_m2
        system = linear_system(scaled, spec.radius_m, spec.grain_mass_kg, mat.k_n, mat.k_t, mat.tau_s, stress)
        modes = band_modes(system, 30e3)
        poles, residues = modes.poles_residues()
        stresses.append(stress)
        frequencies.append(abs(poles[np.argmax(np.abs(residues))]))
    slope = np.polyfit(np.log(stresses), np.log(frequencies), 1)[0]
    assert slope == pytest.approx(1.0 / 6.0, abs=1e-6)


def test_restress_raises_the_stress_and_the_frequencies(packing):
    higher = restress(packing, 4 * STRESS_PA)
    spec = packing.spec
    assert cap_force(_contacts(higher), spec.mat.k_n, spec.radius_m) / spec.cup_area_m2 \
        == pytest.approx(4 * STRESS_PA, rel=1e-6)
    assert higher.cap_height_m < packing.cap_height_m
    f0 = band_modes(packing_system(packing), 15e3).frequencies_hz[0]
    f1 = band_modes(packing_system(higher), 20e3).frequencies_hz[0]
    assert f1 > f0


def test_sample_caches_packings_and_answers_like_the_plant_expects(tmp_path):
    sample = PackingSample(PackingSpec(30, "steel", seed=2), cache=PackingCache(tmp_path))
    f = np.array([200.0, 5000.0, 14000.0])
    m = sample.effective_mass(f, 80e3)
    poles, residues = sample.poles_residues(80e3)
    np.testing.assert_allclose(pole_expansion(2 * np.pi * f, poles, residues), m, rtol=1e-12)
    assert len(list(tmp_path.glob("packing-*.npz"))) == 2          # the base and 80 kPa
    again = PackingSample(PackingSpec(30, "steel", seed=2), cache=PackingCache(tmp_path))
    np.testing.assert_array_equal(again.packing(80e3).positions_m, sample.packing(80e3).positions_m)
    star = sample.omega_star(80e3)
    exact, _ = sample.exact_poles_residues(80e3)
    assert star in exact and star.imag < 0


@pytest.mark.parametrize("bad", [dict(n_grains=2), dict(n_grains=10, material="gold"),
                                 dict(n_grains=10, radius_m=-1.0), dict(n_grains=10, radius_m=0.01)])
def test_bad_specifications_are_refused(bad):
    with pytest.raises(PlantParameterError):
        PackingSpec(**bad)


def test_bad_stress_is_refused(packing):
    with pytest.raises(PlantParameterError, match="stress"):
        restress(packing, -1.0)


def test_sample_reaches_stresses_along_its_ladder_of_cached_rungs(tmp_path):
    cache = PackingCache(tmp_path)
    sample = PackingSample(PackingSpec(30, "steel", seed=2), cache=cache)
    sample.packing(200e3)                       # from the rungs 80 and 160 kPa (base 40 kPa)
    assert len(list(tmp_path.glob("packing-*.npz"))) == 4
    for rung in (80e3, 160e3):
        assert cache.load(sample.spec, 40e3, rung) is not None
    sample.packing(170e3)                       # one more step, from the 160 kPa rung
    sample.packing(20e3)                        # below the base: from the base
    assert len(list(tmp_path.glob("packing-*.npz"))) == 6
    again = PackingSample(PackingSpec(30, "steel", seed=2), cache=PackingCache(tmp_path / "fresh"))
    np.testing.assert_array_equal(again.packing(200e3).positions_m, sample.packing(200e3).positions_m)


def test_settling_bound_grows_with_the_packing_and_covers_the_first_compression(tmp_path):
    small = PackingSample(PackingSpec(30, "steel", seed=2), cache=PackingCache(tmp_path))
    first = small.change_wait_s
    small.packing(40e3)
    assert MIN_SETTLE_S <= small.change_wait_s <= first <= MAX_SETTLE_S
    big = PackingSample(PackingSpec(3000, "steel"), cache=PackingCache(tmp_path))
    assert small.change_wait_s < big.change_wait_s <= MAX_SETTLE_S


def test_static_mass_is_one_number_over_a_series(tmp_path):
    sample = PackingSample(PackingSpec(40, "tungsten", seed=5), cache=PackingCache(tmp_path))
    for stress in (40e3, 200e3, 1e6):
        assert sample.effective_mass(0.0, stress) == pytest.approx(sample.static_mass_kg, rel=1e-13)


def test_an_ensemble_case_scores_the_fit_against_the_exact_modes(tmp_path):
    case = coverage_case(40, "tungsten", 5, 200e3, 1e-3, 0, str(tmp_path))
    assert case["noise_rel"] == 1e-3 and "error" not in case
    star = case["star"]
    assert star["re_std"] > 0 and star["im_std"] > 0 and np.isfinite(star["re_error"])
    assert isinstance(case["star_identified"], bool)
    assert all(s["re_std"] > 0 for s in case["secondary"])
    # No estimator's std beats the bound with omega* alone free; with its neighbours free it
    # is larger still, or singular (None).
    floor = case["crb_star_alone"]
    assert 0 < floor["re"] <= star["re_std"] and 0 < floor["im"] <= star["im_std"]
    assert case["crb_star"] is None or case["crb_star"]["re"] >= floor["re"] * (1 - 1e-9)

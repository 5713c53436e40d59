"""The sample pole model: static mass, pole locations, stress scaling, reproducibility."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.analysis.model import pole_expansion, static_mass
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.sample import PRESETS, EmptyCup, SampleModel, SolidMass

STRESSES_PA = np.geomspace(44.8e3, 6.39e6, 13)   # the paper's 13 stresses
BAND_HZ = np.arange(100.0, 15000.0, 10.0)


@pytest.fixture(scope="module", params=sorted(PRESETS))
def model(request):
    return SampleModel.preset(request.param)


def test_static_mass_is_exact_at_every_stress(model):
    for sigma in STRESSES_PA:
        poles, residues = model.poles_residues(sigma)
        assert static_mass(poles, residues) == pytest.approx(model.static_mass_kg, rel=1e-12)
        assert model.effective_mass(0.0, sigma).real == pytest.approx(model.static_mass_kg, rel=1e-12)
        assert abs(model.effective_mass(0.0, sigma).imag) < 1e-15


def test_default_static_masses_follow_density_and_packing():
    masses = {name: SampleModel.preset(name).static_mass_kg for name in PRESETS}
    assert masses["tungsten"] == pytest.approx(0.100, rel=0.05)   # the paper's ~100 g
    assert masses["glass"] < masses["steel"] < masses["tungsten"]


def test_poles_lie_in_lower_half_plane_near_the_circle(model):
    poles, _ = model.poles_residues(44.8e3)
    assert np.all(poles.imag < 0)
    f = poles / (2 * np.pi)
    under = f.real > 0
    # |Im f| / ((xi/2) Re f^2) scatters around 1 (paper Eq. quadratic, Hz reading)
    ratio = -f.imag[under] / (0.5 * model.xi_s * f.real[under] ** 2)
    in_band = f.real[under] < 15e3
    assert np.exp(np.median(np.log(ratio[in_band]))) == pytest.approx(1.0, abs=0.15)
    assert np.all((ratio[in_band] > 0.3) & (ratio[in_band] < 3.5))


def test_characteristic_pole_follows_the_paper_numbers():
    w = SampleModel.preset("tungsten")
    f_low, f_high = abs(w.omega_star(44.8e3)) / (2 * np.pi), abs(w.omega_star(6.39e6)) / (2 * np.pi)
    assert f_low == pytest.approx(5.78e3, rel=0.01)
    assert f_high == pytest.approx(12.2e3, rel=0.01)
    q = w.omega_star(44.8e3).real / (-2 * w.omega_star(44.8e3).imag)
    assert q == pytest.approx(1 / (2.2e-5 * 5.78e3), rel=0.02)       # Q = 1/(xi f) ~ 7.8


def test_characteristic_frequency_follows_the_preset_power_law(model):
    f = np.array([abs(model.omega_star(s)) for s in STRESSES_PA]) / (2 * np.pi)
    slope, intercept = np.polyfit(np.log(STRESSES_PA / 1e3), np.log(f), 1)
    assert slope == pytest.approx(model.omega_prime, rel=1e-9)
    assert np.exp(intercept) == pytest.approx(model.prefactor_hz, rel=1e-9)
    assert 3e3 < f.min() and f.max() < 14e3                        # inside the band throughout


def test_main_peak_dominates_and_residues_are_oscillator_like(model):
    poles, residues = model.poles_residues(44.8e3)
    mass = model.effective_mass(BAND_HZ, 44.8e3)
    peak_f = BAND_HZ[np.argmax(mass.imag)]
    assert peak_f == pytest.approx(poles[0].real / (2 * np.pi), rel=0.01)
    under = poles.real > 0
    assert np.all(residues[under].real < 0)
    assert np.all(np.abs(np.angle(-residues[under])) < 0.4)
    assert np.all(mass.imag > 0)                                   # passive: M2 >= 0


def test_second_mode_is_in_band_at_low_stress_and_leaves_at_high_stress():
    w = SampleModel.preset("tungsten")
    second = 4    # secondaries follow mode 0; the 4th is the strong "second peak"
    low = w.poles_residues(44.8e3)
    high = w.poles_residues(6.39e6)
    assert low[0][second].real / (2 * np.pi) < 15e3 < high[0][second].real / (2 * np.pi)
    ratio = abs(low[1][0]) / abs(low[1][second])
    assert 3 <= ratio <= 30


def test_same_seed_same_sample_other_seed_other_remainder():
    a = SampleModel.preset("glass", seed=3).effective_mass(BAND_HZ, 1e5)
    b = SampleModel.preset("glass", seed=3).effective_mass(BAND_HZ, 1e5)
    c = SampleModel.preset("glass", seed=4).effective_mass(BAND_HZ, 1e5)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-4 * np.max(np.abs(a))


def test_poles_move_smoothly_with_stress():
    w = SampleModel.preset("tungsten")
    p1, _ = w.poles_residues(100e3)
    p2, _ = w.poles_residues(101e3)
    assert np.max(np.abs(p2 / p1 - 1)) < 0.01


def test_static_mass_override_scales_everything():
    base = SampleModel.preset("steel")
    heavy = SampleModel.preset("steel", static_mass_kg=2 * base.static_mass_kg)
    np.testing.assert_allclose(heavy.effective_mass(BAND_HZ, 3e5),
                               2 * base.effective_mass(BAND_HZ, 3e5), rtol=1e-12)


def test_effective_mass_uses_the_shared_pole_expansion(model):
    poles, residues = model.poles_residues(2e5)
    np.testing.assert_allclose(model.effective_mass(BAND_HZ, 2e5),
                               pole_expansion(2 * np.pi * BAND_HZ, poles, residues), rtol=1e-14)


def test_reference_samples():
    assert np.all(EmptyCup().effective_mass(BAND_HZ, 1e5) == 0)
    solid = SolidMass(0.0512)
    assert np.all(solid.effective_mass(BAND_HZ, 1e5) == 0.0512)
    assert solid.static_mass_kg == 0.0512 and solid.poles_residues(1e5)[0].size == 0


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "x"])
def test_bad_stress_is_refused(bad):
    with pytest.raises(PlantParameterError, match="stress_pa"):
        SampleModel.preset("tungsten").effective_mass(1e3, bad)


def test_bad_inputs_are_refused():
    with pytest.raises(PlantParameterError, match="choose one of"):
        SampleModel.preset("sand")
    with pytest.raises(PlantParameterError, match="NaN"):
        SampleModel.preset("tungsten").effective_mass([1e3, np.nan], 1e5)
    with pytest.raises(PlantParameterError, match="mass_kg"):
        SolidMass(-1.0)


@settings(deadline=None, max_examples=30)
@given(f=st.floats(1.0, 2e4), sigma=st.floats(1e3, 1e7))
def test_reflection_holds(f, sigma):
    w = SampleModel.preset("tungsten")
    assert w.effective_mass(-f, sigma) == pytest.approx(np.conj(w.effective_mass(f, sigma)), rel=1e-12)

"""Building blocks of the default extractor: Jacobian, refinement, CRB, PoleFit, dispatch."""

import dataclasses
import threading
import time

import numpy as np
import pytest

from effmass.analysis import poles as poles_module
from effmass.analysis.crb import cramer_rao
from effmass.analysis.errors import AnalysisError, DegenerateModelError, FitError
from effmass.analysis.model import oscillator_pole, pole_expansion
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.poles import DEFAULTS, _fit_from_start
from effmass.analysis.prepare import noise_level, prepare
from effmass.analysis.refine import _stack, _weighted, mode_jacobian, physical_jacobian, refine
from effmass.analysis.result import assemble_fit, characteristic_index
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import noisy_spectrum, standard_grid_hz, tungsten_case


def test_mode_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    w = np.linspace(-9e4, 9e4, 57)
    p = np.array([3.0e4 - 2.0e3j, 6.0e4 - 9.0e3j])
    a = np.array([-1.2e3 + 40.0j, 300.0 - 90.0j])
    jac = mode_jacobian(w, p, a)
    params = np.column_stack([p.real, p.imag, a.real, a.imag]).ravel()
    steps = np.abs(params) * 1e-7 + 1e-3
    for k in rng.permutation(params.size)[:8]:
        hi, lo = params.copy(), params.copy()
        hi[k] += steps[k]
        lo[k] -= steps[k]
        unpack = lambda x: (x[0::4] + 1j * x[1::4], x[2::4] + 1j * x[3::4])  # noqa: E731
        numeric = (pole_expansion(w, *unpack(hi)) - pole_expansion(w, *unpack(lo))) / (2 * steps[k])
        np.testing.assert_allclose(jac[:, k], numeric, rtol=1e-5, atol=1e-9 * np.abs(numeric).max())


def test_compiled_jacobian_is_the_stacked_mode_jacobian():
    # The fits use analysis.kernels; mode_jacobian is the reference the test above checks.
    case = tungsten_case(1e-3, seed=2, remainder=3)
    prepared = prepare(case.spectrum)
    w, _, wt, has_zero = _weighted(prepared)
    for constant in (False, True):
        expected = -_stack(mode_jacobian(w, case.poles, case.residues), wt, has_zero)
        if constant:
            expected = np.hstack([expected, -_stack(np.ones(w.size, dtype=complex), wt, has_zero)[:, None]])
        got = physical_jacobian(prepared, case.poles, case.residues, constant)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())


def test_noiseless_oscillator_is_recovered_exactly():
    p, a = oscillator_pole(0.08, 5800.0, 8.0)
    f = standard_grid_hz()
    spectrum = Spectrum(f, pole_expansion(2 * np.pi * f, [p], [a]), static_mass_kg=0.08)
    fit = fit_poles(spectrum)
    assert fit.poles.size == 1
    assert abs(fit.omega_star - p) < 1e-8 * abs(p)
    assert abs(fit.residues[0] - a) < 1e-7 * abs(a)
    assert fit.rms_residual < 1e-10
    assert fit.background_poles.size == 0


def test_refine_converges_from_a_perturbed_start_and_reports_the_crb():
    case = tungsten_case(1e-3, seed=4)
    prepared = prepare(case.spectrum)
    start = case.poles * (1.0 + 0.004 - 0.01j)
    refined = refine(prepared, start)
    bound = cramer_rao(prepared, refined.poles, refined.residues)
    assert refined.n_iterations < 30
    # Gauss-Markov covariance at the solution is the Fisher bound of the same model.
    np.testing.assert_allclose(refined.covariance, bound.covariance, rtol=1e-6, atol=0)
    err = refined.poles - case.poles
    assert np.all(np.abs(err.real) < 5 * bound.pole_std.real)
    assert np.all(np.abs(err.imag) < 5 * bound.pole_std.imag)


def test_refine_refuses_undamped_or_coinciding_poles():
    case = tungsten_case(1e-3, seed=0)
    prepared = prepare(case.spectrum)
    with pytest.raises(FitError, match="damped"):
        refine(prepared, [case.poles[0].conjugate()])
    with pytest.raises(FitError, match="coincide|degenerate"):
        refine(prepared, [case.poles[1], case.poles[1]])


def test_a_degenerate_converged_model_says_where_it_converged():
    # Two broad pairs far above the band look alike in it: the refinement converges, the
    # covariance cannot be formed, and the error carries the poles a repair starts from.
    case = tungsten_case(1e-3, seed=0)
    far = [5e5 - 4e5j, 5.5e5 - 4e5j]
    with pytest.raises(DegenerateModelError, match="degenerate") as caught:
        refine(prepare(case.spectrum), np.append(case.poles, far))
    converged = caught.value.poles
    assert converged.size == case.poles.size + 2 and np.all(converged.imag < 0)
    main = converged[np.argmin(np.abs(converged - case.omega_star))]
    assert abs(main - case.omega_star) < abs(case.omega_star.imag) / 10


def test_crb_scales_with_the_noise_and_needs_it():
    case = tungsten_case(1e-3, seed=0)
    low = cramer_rao(prepare(case.spectrum), case.poles, case.residues)
    loud, _ = noisy_spectrum(case.spectrum.f_hz, case.poles, case.residues, 1e-2)
    high = cramer_rao(prepare(loud), case.poles, case.residues)
    ratio = high.star(case.star_index)[0].real / low.star(case.star_index)[0].real
    assert ratio == pytest.approx(10.0, rel=0.02)
    quiet = tungsten_case(1e-3, give_std=False)
    with pytest.raises(AnalysisError, match="mass_std"):
        cramer_rao(prepare(quiet.spectrum), case.poles, case.residues)


def test_characteristic_pole_is_the_largest_residue_at_the_main_peak():
    w = np.linspace(1e3, 9e4, 900)
    big = oscillator_pole(0.06, 5800.0, 8.0)
    near_small = oscillator_pole(0.004, 6000.0, 30.0)  # sharper, so its peak is higher
    far = oscillator_pole(0.02, 12000.0, 4.0)
    poles = np.array([near_small[0], big[0], far[0]])
    residues = np.array([near_small[1], big[1], far[1]])
    m2 = pole_expansion(w, poles, residues).imag
    assert characteristic_index(poles, residues, w, m2) == 1


def test_pole_fit_is_frozen_and_consistent():
    case = tungsten_case(1e-3, seed=2)
    fit = fit_poles(case.spectrum)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.omega_star = 0j
    with pytest.raises(ValueError):
        fit.poles[0] = 0j
    assert np.all(np.diff(fit.poles.real) > 0) and np.all(fit.poles.imag < 0)
    assert fit.poles[fit.star_index] == fit.omega_star
    assert fit.omega_star_std == fit.pole_std[fit.star_index]
    np.testing.assert_allclose(fit.remainder, case.spectrum.mass - fit.reconstructed)
    assert fit.covariance.shape == (4 * fit.poles.size,) * 2
    assert 0.5 < fit.chi2_reduced < 1.5
    assert fit.noise_sigma == pytest.approx(case.noise_sigma)
    assert fit.abs_omega_star == pytest.approx(abs(case.omega_star), rel=1e-4)
    assert 0 < fit.abs_omega_star_std < abs(fit.omega_star_std)
    assert fit.f_star_hz == pytest.approx(fit.abs_omega_star / (2 * np.pi))
    assert fit.source == case.spectrum.source and fit.method.startswith("default")


def test_unknown_noise_is_estimated_from_the_data():
    case = tungsten_case(3e-3, seed=5, give_std=False)
    prepared = prepare(case.spectrum)
    assert noise_level(prepared) == pytest.approx(case.noise_sigma, rel=0.1)
    fit = fit_poles(case.spectrum)
    assert fit.noise_sigma == pytest.approx(case.noise_sigma, rel=0.05)
    assert any("estimated" in note for note in fit.notes)
    err = fit.omega_star - case.omega_star
    assert abs(err.real) < 4 * fit.omega_star_std.real and abs(err.imag) < 4 * fit.omega_star_std.imag


def test_assemble_fit_rejects_what_it_cannot_vouch_for():
    prepared = prepare(tungsten_case(1e-3).spectrum)
    with pytest.raises(FitError, match="no resonance"):
        assemble_fit(prepared, [], [], method="t")
    with pytest.raises(FitError, match="Im >= 0"):
        assemble_fit(prepared, [1e4 + 10j], [1.0], method="t")
    with pytest.raises(FitError, match="non-finite"):
        assemble_fit(prepared, [np.nan - 1j], [1.0], method="t")


def test_dispatch_refuses_unknown_methods_and_options():
    spectrum = tungsten_case(1e-3).spectrum
    with pytest.raises(AnalysisError, match="unknown pole-extraction method 'magic'"):
        fit_poles(spectrum, method="magic")
    with pytest.raises(AnalysisError, match="unknown option"):
        fit_poles(spectrum, aaa_degree=3)
    assert set(DEFAULTS) >= {"aaa_terms", "min_snr", "max_iter"}


def test_a_fit_the_default_start_cannot_vouch_for_is_made_again_from_fewer_aaa_terms():
    # A merged cluster at the main peak (two modes 4 Hz apart among four within 9 %), as on
    # packings: from AAA's 20-term start the refinement stays near-degenerate and omega*'s
    # residue is 1.2 std from zero, a resonance 1e4 times above the noise.
    modes = [oscillator_pole(m, f, 8.0 * 5000.0 / f) for m, f in
             ((0.00826, 5777.5), (0.0185, 5957.3), (0.0182, 5953.6), (0.00853, 6299.9))]
    modes += [oscillator_pole(0.01, 9000.0, 8.0 * 5000.0 / 9000.0), oscillator_pole(0.02, 13000.0, 3.0)]
    spectrum, _ = noisy_spectrum(standard_grid_hz(), [p for p, _ in modes], [a for _, a in modes], 1e-3, seed=16)
    options = {k: v for k, v in DEFAULTS.items() if k != "aaa_terms"}
    with pytest.raises(FitError, match="no resonance"):
        _fit_from_start(prepare(spectrum), aaa_terms=20, **options)
    fit = fit_poles(spectrum)
    assert any("refitted from a 12-term start" in note for note in fit.notes)
    assert fit.omega_star == fit_poles(spectrum, aaa_terms=12).omega_star
    # The pair at 5.95 kHz, the largest residue, is within the std.
    assert abs(fit.omega_star - modes[1][0]) < 3 * abs(fit.omega_star_std)


def test_aaa_warning_stays_silenced_when_two_threads_fit_at_once(monkeypatch):
    """Thread B enters the silenced block while A is in it; A leaves before B's AAA warns.

    Without the lock A's exit restores the strict filters under B, and B's fit fails.
    """
    real_aaa = poles_module.AAA
    a_inside, a_done = threading.Event(), threading.Event()

    def paced_aaa(*args, **kwargs):
        if threading.current_thread().name == "A":
            a_inside.set()
            time.sleep(0.3)  # B, unless held back, is now inside the block too
        else:
            a_done.wait(timeout=5)
        return real_aaa(*args, **kwargs)

    monkeypatch.setattr(poles_module, "AAA", paced_aaa)
    rng = np.random.default_rng(0)
    omega = np.linspace(600.0, 9e4, 300)
    noise = 0.1 + 1e-3 * (rng.standard_normal(omega.size) + 1j * rng.standard_normal(omega.size))
    errors = []

    def fit(then=None):
        try:
            poles_module._aaa_poles(omega, noise, 1e4, 1e-13, 20, 300)  # warns: rtol not reached
        except Exception as exc:  # the failure under test
            errors.append(exc)
        if then is not None:
            then.set()

    a = threading.Thread(target=fit, args=(a_done,), name="A")
    b = threading.Thread(target=fit, name="B")
    a.start()
    assert a_inside.wait(timeout=5)
    b.start()
    a.join(timeout=10)
    b.join(timeout=10)
    assert not a.is_alive() and not b.is_alive()
    assert errors == []

"""The combined mode's choice after the multisine (app.combined_sweep.choose_stepped): the
stepped sine only where the distortion costs information about omega*, and there under its
peak; lines of a known pole model with a stated noise, a distortion put in one band."""

from types import SimpleNamespace

import numpy as np
import pytest

from effmass.app.adaptive_sweep import coarse_frequencies
from effmass.app.combined_sweep import choose_stepped, confirm_bands
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.simulators.plant.sample import SampleModel

GRID = np.sort(FrequencyPlan().frequencies())
STRESS_PA = 1e5
EDGES = list(np.geomspace(105.0, 14985.0 * (1 + 1e-9), 9))


def _lines(distortion_to_noise, seed=0):
    """What a multisine run file holds (the fields choose_stepped reads): M per odd line of
    5 Hz with noise 1e-4 M0, 1 m/s^2 per line, and the D/N per band."""
    sample = SampleModel.preset("tungsten", seed=seed)
    f = np.arange(105.0, 14990.0, 10.0)
    sigma = np.full(f.size, 1e-4 * sample.static_mass_kg)
    rng = np.random.default_rng(seed)
    noise = sigma * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    meta = {"distortion_band_edges_hz": EDGES, "distortion_to_noise": distortion_to_noise}
    lines = SimpleNamespace(
        f_hz=f, mass=sample.effective_mass(f, STRESS_PA) + noise, mass_std=sigma,
        accel1=np.ones(f.size, complex), accel2=np.ones(f.size, complex), path="lines.h5",
        run={"metadata": meta, "run_id": "synthetic"}, status="completed",
        completed_points=f.size, branch=None,
        sample={"static_mass_kg": sample.static_mass_kg, "stress_pa": STRESS_PA})
    return lines, sample.omega_star(STRESS_PA) / (2 * np.pi)


def _choose(ratio):
    lines, star = _lines(ratio)
    bands = confirm_bands(EDGES, ratio)
    return choose_stepped(lines, bands, GRID, SweepSettings(), record_s=0.8), bands, star


def test_a_distortion_far_from_omega_star_leaves_the_multisine_as_the_result():
    (f, _, decision), bands, star = _choose([1e4, 1, 1, 1, 1, 1, 1, 1])
    assert bands and not bands[0][0] <= star.real < bands[0][1]
    assert f.size == 0 and "the multisine" in decision["rule"]
    assert decision["predicted_rel_std_trusted"] <= decision["target_rel_std"]


def test_a_distortion_at_omega_star_is_measured_by_the_stepped_sine_under_its_peak():
    ratio = [1, 1, 1, 1, 1, 1, 1, 1]
    band = next(k for k in range(8) if EDGES[k] <= _lines(ratio)[1].real < EDGES[k + 1])
    ratio[band] = 1e6
    (f, cycles, decision), bands, star = _choose(ratio)
    assert bands == [(EDGES[band], EDGES[band + 1])]
    assert decision["predicted_rel_std_trusted"] > decision["target_rel_std"]
    assert decision["predicted_rel_std_after"] <= decision["target_rel_std"]
    assert f.size and np.all(np.isin(f, GRID)) and np.all((f >= bands[0][0]) & (f < bands[0][1]))
    # The information about omega* is under its peak, not spread over the band.
    inside = GRID[(GRID >= bands[0][0]) & (GRID < bands[0][1])]
    assert f.size < inside.size
    assert np.median(np.abs(f - star.real)) <= 2 * abs(star.imag)
    # ... the grid across the peak among them (as the adaptive plan's peak stage).
    assert decision["peak_points"] >= 10 and f.size >= decision["peak_points"]
    # ... and the adaptive plan's minimum density in the band, whose lines are left out.
    floor = np.intersect1d(coarse_frequencies(GRID, 8), inside)
    assert floor.size == decision["minimum_density_points"] > 0 and np.all(np.isin(floor, f))
    assert cycles in (10.0, 20.0, 40.0)


@pytest.mark.parametrize("ratio", [[1, 1, 1, 1, 1, 1, 1, 1], [5, 9, 1, 1, 1, 1, 1, 1]])
def test_no_band_above_the_confirm_ratio_needs_no_stepped_sine(ratio):
    (f, _, decision), bands, _ = _choose(ratio)
    assert not bands and f.size == 0 and decision["rule"] == "no band distorted"

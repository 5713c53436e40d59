"""The adaptive sweep's parts: its point plans, minimum density, final check and options."""

import numpy as np
import pytest

from effmass.analysis.design import PoleModel, design_stage, predicted_covariance, relative_std
from effmass.analysis.synthetic import parabola_mode
from effmass.app.adaptive_sweep import (
    BROADEST_XI_S,
    COARSE_RATIO,
    SECONDARY_SHARE,
    AdaptiveOptions,
    coarse_frequencies,
    fill_frequencies,
    point_cost_s,
    star_led,
    z_limit,
)
from effmass.app.blocks import BLOCK_OVERHEAD_S, DWELL_MARGIN, MAX_BLOCK_POINTS, MAX_SPAN, plan_blocks
from effmass.app.errors import PlanError
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.point_plan import PointPlan

GRID = FrequencyPlan().frequencies()


def test_a_point_plan_keeps_its_order_and_splits_into_blocks():
    plan = PointPlan((3000.0, 3010.0, 3020.0, 120.0))
    assert plan.n_points == 4 and list(plan.frequencies()) == [3000.0, 3010.0, 3020.0, 120.0]
    blocks = plan_blocks(plan.frequencies(), SweepSettings())
    assert blocks[0].start == 0 and blocks[-1].stop == 4
    assert hash(plan) == hash(PointPlan((3000, 3010, 3020, 120)))


@pytest.mark.parametrize("frequencies, words", [((), "at least one"), ((100.0, 100.0), "twice"),
                                                ((100.0, -5.0), "positive"),
                                                ((float("nan"),), "positive")])
def test_a_bad_point_plan_is_refused(frequencies, words):
    with pytest.raises(PlanError, match=words):
        PointPlan(frequencies)


@pytest.mark.parametrize("every", [6, 8])
def test_the_coarse_pass_covers_the_band_at_the_minimum_density(every):
    coarse = coarse_frequencies(GRID, every)
    assert coarse[0] == GRID[0] and coarse[-1] == GRID[-1]
    assert np.all(np.isin(coarse, GRID)) and np.all(np.diff(coarse) > 0)
    # Above f_r the stride is within the narrowest half-power width of the broadest law
    # there; below, neighbours are COARSE_RATIO apart (the first grid point beyond).
    split = np.sqrt(every * 10.0 / BROADEST_XI_S)
    high = coarse[coarse >= split]
    assert np.max(np.diff(high)) <= every * 10.0 + 1e-9
    assert np.all(np.diff(high) <= BROADEST_XI_S * high[:-1] ** 2 + 1e-9)
    low = coarse[coarse <= high[0]]
    # (the lowest pair may be closer: the lowest grid point ends the pass)
    assert np.all(low[2:] / low[1:-1] >= COARSE_RATIO - 1e-12)
    assert np.all(low[1:] / (low[:-1] + 10.0) < COARSE_RATIO)
    assert coarse.size < GRID.size / every + 1


def test_points_cost_their_settle_and_record_and_a_share_of_the_overhead():
    block, step = SweepSettings(), SweepSettings(acquisition="step")
    f = np.array([100.0, 5000.0])
    cost = point_cost_s(f, 20.0, block, 10.0)
    shared = min(max((MAX_SPAN - 1) * 100.0 / 10.0, 1), MAX_BLOCK_POINTS)
    assert cost[0] == pytest.approx(30.0 / 100.0 * (1 + DWELL_MARGIN) + BLOCK_OVERHEAD_S / shared,
                                    rel=1e-9)
    assert cost[1] < point_cost_s(f, 20.0, step, 10.0)[1]
    assert np.all(point_cost_s(f, 40.0, block, 10.0) > cost)


def test_noise_alone_rarely_fails_the_final_check():
    n = 500
    rng = np.random.default_rng(1)
    z = np.abs(rng.standard_normal((2000, n)) + 1j * rng.standard_normal((2000, n))) / np.sqrt(2)
    failed = np.mean(np.any(z > z_limit(n), axis=1))
    assert failed == pytest.approx(0.01, abs=0.01)


def test_the_fill_in_measures_the_grid_around_an_unexplained_point():
    fill = fill_frequencies([3005.0], GRID, measured_hz=[3000.0], neighbours=1)
    assert list(fill) == [2990.0, 3010.0]


@pytest.mark.parametrize("options, words", [
    ({}, "needs a target"), ({"target_rel_std": 2.0}, "between 0 and 1"),
    ({"time_budget_s": -1.0}, "positive"), ({"time_budget_s": 5.0, "coarse_every": 0}, ">= 1"),
    ({"time_budget_s": 5.0, "cycle_options": ()}, "positive measure cycles"),
])
def test_bad_adaptive_options_are_refused(options, words):
    with pytest.raises(PlanError, match=words):
        AdaptiveOptions(**options)


def _two_modes(f1_hz, weak_ratio):
    """omega* at 3 kHz and a secondary mode at ``f1_hz`` ``weak_ratio`` times weaker, measured
    at every 8th grid point with 1e-4 kg of noise."""
    (p0, a0), (p1, a1) = parabola_mode(3000.0, 1.0), parabola_mode(f1_hz, weak_ratio)
    model = PoleModel(np.array([p0, p1]), np.array([a0, a1]), np.array([1.0, 0.05]), 0)
    f = GRID[::8]
    sigma = np.full(f.size, 1e-4)
    return model, f, sigma, predicted_covariance(model, 2 * np.pi * f, sigma)


def test_an_ill_determined_secondary_mode_does_not_hold_the_design():
    model, f, sigma, cov = _two_modes(11000.0, 3000.0)
    var = [relative_std(model, cov, n) ** 2 for n in (0, 1)]
    assert 0.05 * var[1] > 100 * var[0]          # as given, the secondary holds the objective
    led = star_led(model, cov)
    assert led.weights[0] == 1.0
    assert led.weights[1] * var[1] == pytest.approx(SECONDARY_SHARE * var[0], rel=1e-9)
    # The same budget buys more of omega*'s std with the led model.
    candidates = GRID[~np.isin(GRID, f)]
    after = [design_stage(m, f, sigma, 10.0 / f, candidates,
                          lambda x, c: point_cost_s(x, c, SweepSettings(), 10.0),
                          cycle_options=(10.0, 40.0), budget_s=1.0,
                          target_rel_std=0.0).rel_std_after for m in (model, led)]
    assert after[1] < 0.8 * after[0]


def test_well_determined_secondary_modes_keep_their_weight():
    model, _, _, cov = _two_modes(1500.0, 0.3)      # sharper and stronger than omega*
    assert relative_std(model, cov, 1) < relative_std(model, cov, 0)
    assert np.array_equal(star_led(model, cov).weights, model.weights)

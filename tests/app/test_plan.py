import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from effmass.app.errors import PlanError
from effmass.app.plan import DeviceLimits, FrequencyPlan, SweepSettings, check_plan, estimate_duration
from effmass.drivers.shaker_limits import ShakerLimits

SHAKER = ShakerLimits(min_frequency_hz=5.0, max_frequency_hz=20000.0, max_drive_vpp=4.0,
                      max_acceleration_ms2=400.0, max_displacement_m=2e-3, max_force_n=100.0)
LIMITS = DeviceLimits(shaker=SHAKER, max_sample_rate_hz=5e6, max_record_points=100000)


def test_standard_plan_has_1490_points_on_a_10_hz_grid():
    plan = FrequencyPlan()
    f = plan.frequencies()
    assert plan.n_points == 1490 == f.size
    assert f[0] == 100.0 and f[-1] == 14990.0
    assert np.all(np.diff(f) == 10.0)


def test_plan_describes_itself_for_the_operator():
    assert FrequencyPlan().describe() == "1490 points, 100-14990 Hz in 10 Hz steps, up"
    log = FrequencyPlan(100.0, 1000.0, spacing="log", points_per_decade=50, direction="down")
    assert log.describe() == "51 points, 100-1000 Hz at 50 points per decade, down"


def test_down_sweep_reverses_and_log_plan_hits_decades():
    down = FrequencyPlan(direction="down").frequencies()
    assert down[0] == 14990.0 and down[-1] == 100.0
    log = FrequencyPlan(100.0, 10000.0, spacing="log", points_per_decade=20)
    f = log.frequencies()
    assert log.n_points == 41
    assert f[20] == pytest.approx(1000.0) and f[-1] == pytest.approx(10000.0)


def test_stop_off_the_grid_keeps_points_below_stop():
    plan = FrequencyPlan(100.0, 125.0, 10.0)
    assert plan.frequencies().tolist() == [100.0, 110.0, 120.0]


@pytest.mark.parametrize("kwargs, words", [
    (dict(step_hz=0.0), "step_hz"),
    (dict(step_hz=-10.0), "step_hz"),
    (dict(start_hz=2000.0, stop_hz=1000.0), "not below"),
    (dict(start_hz=math.nan), "not finite"),
    (dict(stop_hz=math.inf), "not finite"),
    (dict(start_hz=0.0), "positive"),
    (dict(spacing="log"), "points_per_decade"),
    (dict(direction="sideways"), "direction"),
])
def test_invalid_plans_raise_plan_error_naming_the_field(kwargs, words):
    with pytest.raises(PlanError, match=words):
        FrequencyPlan(**kwargs)


@pytest.mark.parametrize("kwargs, words", [
    (dict(measure_cycles=0), "measure_cycles"),
    (dict(settle_cycles=-1), "settle_cycles"),
    (dict(level_kind="velocity"), "level_kind"),
    (dict(alarm_db=6.0, abort_db=3.0), "alarm_db"),
    (dict(samples_per_cycle=8), "samples_per_cycle"),
    (dict(initial_drive_vpp=5.0, max_drive_vpp=2.0), "initial_drive_vpp"),
    (dict(level_value=math.nan), "level_value"),
])
def test_invalid_settings_raise_plan_error(kwargs, words):
    with pytest.raises(PlanError, match=words):
        SweepSettings(**kwargs)


def test_settle_and_measure_take_the_larger_of_cycles_and_floor():
    s = SweepSettings(settle_cycles=10, settle_min_s=0.01, measure_cycles=10, measure_min_s=0.02,
                      record_quantum=0.0)
    assert s.settle_s(100.0) == pytest.approx(0.1)        # cycles win at low frequency
    assert s.settle_s(10000.0) == pytest.approx(0.01)     # the floor wins at high frequency
    assert s.measure_s(10000.0) == pytest.approx(0.02)
    rec = s.record(1234.5)                                # whole cycles, at least the floor
    assert rec.cycles == math.ceil(0.02 * 1234.5)
    assert rec.duration_s == pytest.approx(rec.cycles / 1234.5)
    assert rec.points == min(s.max_points, max(s.min_points, s.samples_per_cycle * rec.cycles))


def test_record_quantum_shares_timebases_between_neighbouring_frequencies():
    s = SweepSettings(measure_cycles=10, record_quantum=0.05)
    f = FrequencyPlan().frequencies()
    exact = 10 / f
    got = s.measure_s(f)
    assert np.all(got >= exact * (1 - 1e-12)) and np.all(got <= exact * 1.05 * (1 + 1e-12))
    records = {s.record(x) for x in f}
    assert len(records) < 120                       # instead of 1490 different timebases
    assert {r.points for r in records} == {math.ceil(16 * 10 * 1.05)}


def test_duration_estimate_of_the_standard_plan_is_0506_s_per_cycle_plus_overhead():
    s = SweepSettings(settle_cycles=10, measure_cycles=10, record_quantum=0.0)
    est = estimate_duration(FrequencyPlan(), s, overhead_per_step_s=0.002)
    per_cycle = est.signal_s / 20
    assert per_cycle == pytest.approx(np.sum(1 / FrequencyPlan().frequencies()), rel=1e-12)
    assert per_cycle == pytest.approx(0.506, abs=1e-3)
    assert est.overhead_s == pytest.approx(1490 * 0.002)
    assert "1490 points" in str(est)


def test_dry_check_accepts_the_standard_plan():
    check_plan(FrequencyPlan(), SweepSettings(level_value=10.0), LIMITS)


def test_dry_check_refuses_1um_displacement_at_15_khz():
    s = SweepSettings(level_kind="displacement", level_value=1e-6)
    with pytest.raises(PlanError) as err:
        check_plan(FrequencyPlan(100.0, 15000.0, 10.0), s, LIMITS)
    assert "8.88e+03 m/s^2 at 15000 Hz" in str(err.value)


def test_dry_check_lists_every_violation_at_once():
    s = SweepSettings(level_value=500.0, max_drive_vpp=5.0, samples_per_cycle=400,
                      max_points=200000)
    limits = dataclasses.replace(LIMITS, moving_mass_kg=0.5)
    with pytest.raises(PlanError) as err:
        check_plan(FrequencyPlan(1.0, 30000.0, 10.0), s, limits)
    text = str(err.value)
    for words in ("rig range", "max_drive_vpp", "m/s^2", "stroke", "N", "Sa/s", "record"):
        assert words in text
    assert text.count("\n  - ") == 7


def test_dry_check_refuses_records_too_long_for_max_points():
    s = SweepSettings(measure_min_s=1.0, max_points=1000)
    with pytest.raises(PlanError, match="samples per cycle"):
        check_plan(FrequencyPlan(), s, LIMITS)


@settings(deadline=None, max_examples=60)
@given(start=st.floats(1.0, 1e4), span=st.floats(1e-3, 2e4), step=st.floats(0.25, 5e3),
       down=st.booleans())
def test_linear_plans_are_exact_grids_within_their_bounds(start, span, step, down):
    plan = FrequencyPlan(start, start + span, step, direction="down" if down else "up")
    f = plan.frequencies()
    assert f.size == plan.n_points >= 1
    up = np.sort(f)
    np.testing.assert_allclose(up, start + step * np.arange(f.size), rtol=1e-12)
    assert up[-1] <= (start + span) * (1 + 1e-9) and up[-1] + step > start + span - 1e-9 * span
    assert (f[0] > f[-1]) == (down and f.size > 1)

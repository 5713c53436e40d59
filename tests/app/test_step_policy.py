"""The runner's decisions as pure functions: no instrument, no socket, no clock."""

from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from effmass.app.level_control import ABORT, ADJUST, ALARM, OK
from effmass.app.plan import SweepSettings
from effmass.app.step_policy import (
    Action,
    Observation,
    Settle,
    StepState,
    after_pause,
    first_step,
    follow_ranges,
    judge,
    moves_ahead,
    range_up,
    settle,
    steady_after,
)
from effmass.drivers.digitizer import RANGE_V

ROLES = ("force", "accel1", "accel2", "drive")
S = SweepSettings()
FIXED = SweepSettings(adaptive_settle=False)


def _step(**kw) -> StepState:
    base = dict(index=3, drive_vpp=0.5, ranges={r: 1.0 for r in ROLES}, retries=0,
                levelling=False, settled_at_once=True)
    base.update(kw)
    return StepState(**base)


def _seen(**kw) -> Observation:
    """A clean record at 1000 Hz, the generator already moved on to 1010 Hz."""
    base = dict(frequency_hz=1000.0, next_frequency_hz=1010.0, moved_ahead=True, overloaded=(),
                level_status=OK, level_error_db=0.1, next_drive_vpp=0.5, retry_drive_vpp=0.5,
                unsettled=False, settle_s=0.01, peak_v={r: 0.3 for r in ROLES})
    base.update(kw)
    return Observation(**base)


# -- the state between records ---------------------------------------------------------------

def test_a_run_starts_at_the_initial_drive_and_ranges_and_levels_quietly():
    step = first_step(S, ROLES, 7)
    assert step == StepState(7, S.initial_drive_vpp, {r: S.initial_range_v for r in ROLES},
                             retries=0, levelling=True, settled_at_once=True)


def test_the_state_is_immutable_and_owns_its_ranges():
    ranges = {r: 1.0 for r in ROLES}
    step = _step(ranges=ranges)
    ranges["force"] = 40.0
    assert step.ranges["force"] == 1.0
    with pytest.raises(TypeError):
        step.ranges["force"] = 2.0
    with pytest.raises(AttributeError):
        step.index = 4


def test_after_a_pause_the_drive_is_found_again_quietly():
    step = _step(retries=2)
    assert after_pause(step) == replace(step, levelling=True)


# -- settle -----------------------------------------------------------------------------------

def test_settle_arms_one_cycle_early_and_counts_steady_time_already_spent():
    s = SweepSettings(settle_cycles=10)
    f = 1000.0
    assert settle(s, f, 0.0) == Settle(pytest.approx(9e-3), pytest.approx(9e-3))
    assert settle(s, f, 4e-3) == Settle(pytest.approx(5e-3), pytest.approx(9e-3))
    assert settle(s, f, 0.02) == Settle(0.0, 0.02)            # steady long enough already


def test_settle_shorter_than_a_cycle_waits_for_nothing_but_the_trigger():
    assert settle(SweepSettings(settle_cycles=0.5), 100.0, 0.0) == Settle(0.0, 0.0)


@given(cycles=st.floats(0.0, 500.0), f=st.floats(20.0, 20e3), steady=st.floats(0.0, 2.0))
def test_settle_never_waits_a_negative_time_and_steady_covers_the_wait(cycles, f, steady):
    plan = settle(SweepSettings(settle_cycles=cycles), f, steady)
    assert plan.wait_s >= 0 and plan.steady_s >= steady
    assert plan.steady_s == pytest.approx(max(plan.wait_s + steady, steady))


def test_steady_time_carries_over_only_while_the_generator_stays():
    wait = Settle(0.0, 0.02)
    assert steady_after(wait, moved=True, signal_s=0.01) == 0.0
    assert steady_after(wait, moved=False, signal_s=0.01) == pytest.approx(0.03)


# -- moving ahead while the record is fetched --------------------------------------------------

def test_fixed_settle_always_moves_ahead_but_never_past_the_last_point():
    assert moves_ahead(FIXED, _step(settled_at_once=False, retries=2), True)
    assert not moves_ahead(FIXED, _step(), False)


def test_adaptive_settle_moves_ahead_only_on_a_first_record_after_a_point_that_settled_at_once():
    assert moves_ahead(S, _step(settled_at_once=True), True)
    assert not moves_ahead(S, _step(settled_at_once=False), True)
    assert not moves_ahead(S, _step(settled_at_once=True, retries=1), True)
    assert not moves_ahead(S, _step(settled_at_once=True), False)


# -- ranges -----------------------------------------------------------------------------------

def test_range_up_is_a_decade_for_the_overloaded_channels_only_capped_at_the_maximum():
    ranges = {"force": 1.0, "accel1": 8.0, "accel2": 40.0, "drive": 1.0}
    assert range_up(ranges, ("force", "accel1", "accel2"), 40.0) == \
        {"force": 10.0, "accel1": 40.0, "accel2": 40.0, "drive": 1.0}
    assert ranges["force"] == 1.0                            # the input is left alone


def test_follow_ranges_goes_up_at_once_and_down_only_with_margin():
    ranges = {"force": 1.0}
    assert follow_ranges(ranges, {"force": 0.45}, 40.0) == {"force": 2.0}   # 2.5 x 0.45 > 1
    assert follow_ranges(ranges, {"force": 0.39}, 40.0) == {"force": 1.0}   # fits: stays
    assert follow_ranges(ranges, {"force": 0.17}, 40.0) == {"force": 1.0}   # 0.425 V: not < 0.4
    assert follow_ranges(ranges, {"force": 0.1}, 40.0) == {"force": 0.5}    # 2.5 times smaller fits
    assert follow_ranges(ranges, {"force": 100.0}, 40.0) == {"force": 40.0}
    assert follow_ranges(ranges, {"force": 0.0}, 40.0) == {"force": 0.01}  # smallest 1-2-5 above 8 mV


@given(start=st.sampled_from([0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0]),
       peak=st.floats(0.0, 100.0))
def test_followed_ranges_hold_the_peak_and_do_not_toggle(start, peak):
    new = follow_ranges({"force": start}, {"force": peak}, 40.0)["force"]
    assert RANGE_V[0] < new <= 40.0
    assert new == 40.0 or 2.5 * peak <= new * (1 + 1e-9)
    assert follow_ranges({"force": new}, {"force": peak}, 40.0)["force"] == new


# -- judging a record ---------------------------------------------------------------------------

def test_a_clean_record_advances_and_the_generator_already_moved_is_left_alone():
    step = _step()
    d = judge(S, step, _seen())
    assert d.action is Action.ADVANCE and not d.action.retries
    assert d.drive is None and d.warnings == () and d.reason == ""
    assert d.step == StepState(4, 0.5, follow_ranges(step.ranges, _seen().peak_v, S.max_range_v),
                               retries=0, levelling=False, settled_at_once=True)


def test_advance_sets_the_drive_when_it_changes_or_the_generator_stayed():
    assert judge(S, _step(), _seen(next_drive_vpp=0.6)).drive == (1010.0, 0.6)
    assert judge(S, _step(), _seen(moved_ahead=False)).drive == (1010.0, 0.5)


def test_after_the_last_point_nothing_is_driven():
    d = judge(S, _step(), _seen(next_frequency_hz=None, moved_ahead=False, next_drive_vpp=0.7))
    assert d.action is Action.ADVANCE and d.drive is None and d.step.index == 4


def test_a_point_that_needed_a_second_record_stops_the_next_one_moving_ahead():
    d = judge(S, _step(retries=1), _seen())
    assert not d.step.settled_at_once and not moves_ahead(S, d.step, True)
    assert judge(FIXED, _step(retries=1), _seen()).step.settled_at_once


def test_overload_ranges_up_and_measures_again_back_at_the_same_frequency():
    step = _step()
    d = judge(S, step, _seen(overloaded=("force",), retry_drive_vpp=0.5))
    assert d.action is Action.RANGE_UP and d.action.retries
    assert d.step == replace(step, ranges={**step.ranges, "force": 10.0}, retries=1)
    assert d.drive == (1000.0, 0.5)                          # the generator had moved on
    assert d.warnings == ("point 3 (1000 Hz): overload on force; ranged up, measuring again",)


def test_overload_at_the_largest_range_keeps_the_point_flagged():
    step = _step(ranges={r: 40.0 for r in ROLES})
    d = judge(S, step, _seen(overloaded=("force", "accel1")))
    assert d.action is Action.ADVANCE
    assert d.warnings == ("point 3 (1000 Hz): overload on force, accel1 persists at range 40 V; "
                          "point kept, flagged",)


def test_overload_after_the_last_retry_still_ranges_up_but_keeps_the_point():
    step = _step(retries=S.max_overload_retries)
    d = judge(S, step, _seen(overloaded=("force",), peak_v={}))
    assert d.action is Action.ADVANCE and d.step.ranges["force"] == 10.0
    assert "persists at range 10 V" in d.warnings[0]


def test_level_beyond_the_alarm_window_is_measured_again_at_the_corrected_drive():
    seen = _seen(level_status=ALARM, level_error_db=-4.2, retry_drive_vpp=0.8)
    d = judge(S, _step(), seen)
    assert d.action is Action.RELEVEL and d.drive == (1000.0, 0.8)
    assert d.step.drive_vpp == 0.8 and d.step.retries == 1 and d.step.index == 3
    assert d.warnings == ("point 3 (1000 Hz): level -4.2 dB off target; re-levelling",)
    assert judge(S, _step(levelling=True), seen).warnings == ()   # finding the drive: quiet


def test_a_level_inside_the_alarm_window_is_not_a_reason_to_measure_again():
    d = judge(S, _step(), _seen(level_status=ADJUST, level_error_db=2.0, next_drive_vpp=0.4))
    assert d.action is Action.ADVANCE and d.step.drive_vpp == 0.4 and d.warnings == ()


def test_an_alarm_after_the_last_retry_keeps_the_point_with_a_warning():
    d = judge(S, _step(retries=S.max_level_retries), _seen(level_status=ALARM, level_error_db=3.5))
    assert d.action is Action.ADVANCE
    assert d.warnings == ("point 3 (1000 Hz): level alarm +3.5 dB; point kept",)


def test_a_level_beyond_the_abort_window_aborts_once_the_retries_are_spent():
    seen = _seen(level_status=ABORT, level_error_db=-9.0)
    assert judge(S, _step(), seen).action is Action.RELEVEL
    step = _step(retries=S.max_level_retries)
    d = judge(S, step, seen)
    assert d.action is Action.ABORT and d.step == step and d.drive is None
    assert d.reason == ("level at 1000 Hz is -9.0 dB from the target (abort window ±6 dB) at drive "
                        "0.5 Vpp; check the accelerometers, the amplifier and max_drive_vpp")


def test_an_overload_that_persists_and_a_level_alarm_are_both_reported_in_order():
    step = _step(ranges={r: 40.0 for r in ROLES})
    d = judge(S, step, _seen(overloaded=("force",), level_status=ALARM, level_error_db=4.0))
    assert d.action is Action.RELEVEL
    assert [w.split(": ")[1].split(" ")[0] for w in d.warnings] == ["overload", "level"]


def test_an_unsettled_record_is_recorded_again_while_the_drive_time_allows():
    s = SweepSettings(settle_max_s=0.5)
    m = float(s.measure_s(1000.0))
    again = judge(s, _step(), _seen(unsettled=True, settle_s=0.5 - 2 * m, moved_ahead=False))
    assert again.action is Action.RERECORD and again.warnings == ()
    assert again.drive is None                                # the drive stays steady
    late = judge(s, _step(), _seen(unsettled=True, settle_s=0.5 - 2 * m + 1e-6))
    assert late.action is Action.ADVANCE


def test_a_record_taken_again_for_its_halves_keeps_the_drive_the_level_loop_would_change():
    d = judge(S, _step(), _seen(unsettled=True, retry_drive_vpp=0.8))
    assert d.action is Action.RERECORD and d.step.drive_vpp == 0.5
    assert d.drive == (1000.0, 0.5)                           # only back from the next frequency
    assert judge(S, _step(), _seen(unsettled=True, retry_drive_vpp=0.8, moved_ahead=False)).drive is None


@st.composite
def _cases(draw):
    settings = SweepSettings(adaptive_settle=draw(st.booleans()),
                             max_overload_retries=draw(st.integers(0, 4)),
                             max_level_retries=draw(st.integers(0, 9)))
    ranges = {r: draw(st.sampled_from([0.01, 0.1, 1.0, 10.0, 40.0])) for r in ROLES}
    step = StepState(draw(st.integers(0, 1000)), draw(st.floats(0.01, 2.0)), ranges,
                     retries=draw(st.integers(0, 10)), levelling=draw(st.booleans()),
                     settled_at_once=draw(st.booleans()))
    last = draw(st.booleans())
    seen = Observation(
        frequency_hz=1000.0, next_frequency_hz=None if last else 1010.0,
        moved_ahead=not last and draw(st.booleans()),
        overloaded=tuple(draw(st.lists(st.sampled_from(ROLES), unique=True, max_size=4))),
        level_status=draw(st.sampled_from([OK, ADJUST, ALARM, ABORT])),
        level_error_db=draw(st.floats(-20.0, 20.0)), next_drive_vpp=draw(st.floats(0.01, 2.0)),
        retry_drive_vpp=draw(st.floats(0.01, 2.0)), unsettled=draw(st.booleans()),
        settle_s=draw(st.floats(0.0, 1.0)), peak_v={r: draw(st.floats(0.0, 50.0)) for r in ROLES})
    return settings, step, seen


@hsettings(max_examples=300)
@given(case=_cases())
def test_every_decision_leaves_a_consistent_state(case):
    settings, step, seen = case
    d = judge(settings, step, seen)
    assert all(d.step.ranges[r] >= min(step.ranges[r], RANGE_V[0]) for r in ROLES)
    assert all(d.step.ranges[r] <= max(step.ranges[r], settings.max_range_v) for r in ROLES)
    if d.action is Action.ABORT:
        assert d.step == step and d.drive is None and "abort window" in d.reason
        assert seen.level_status == ABORT and step.retries >= settings.max_level_retries
    elif d.action.retries:
        assert d.step.index == step.index and d.step.retries == step.retries + 1
        drive = step.drive_vpp if d.action is Action.RERECORD else seen.retry_drive_vpp
        assert d.step.drive_vpp == drive
        assert d.drive is None or d.drive == (seen.frequency_hz, drive)
        if seen.moved_ahead:                                  # back to the point's frequency
            assert d.drive == (seen.frequency_hz, drive)
    else:
        assert d.step.index == step.index + 1 and d.step.retries == 0 and not d.step.levelling
        assert d.step.drive_vpp == seen.next_drive_vpp
        if seen.next_frequency_hz is None:
            assert d.drive is None
        elif not seen.moved_ahead:
            assert d.drive == (seen.next_frequency_hz, seen.next_drive_vpp)
    if d.action is Action.RANGE_UP:
        assert step.retries < settings.max_overload_retries and d.step.ranges != step.ranges
    if d.action is Action.RELEVEL:
        assert seen.level_status in (ALARM, ABORT) and step.retries < settings.max_level_retries
    if d.action is Action.RERECORD:
        assert seen.unsettled
        assert seen.settle_s + 2 * float(settings.measure_s(1000.0)) <= settings.settle_max_s


@st.composite
def _adversary(draw):
    """Settings and an endless supply of bad records: any mix of overload, level trouble,
    disagreeing halves and a level loop that changes the drive every time."""
    settings = SweepSettings(adaptive_settle=draw(st.booleans()),
                             max_overload_retries=draw(st.integers(0, 4)),
                             max_level_retries=draw(st.integers(0, 9)),
                             settle_max_s=draw(st.floats(0.0, 0.5)))
    records = draw(st.lists(st.tuples(
        st.lists(st.sampled_from(ROLES), unique=True, max_size=2).map(tuple),
        st.sampled_from([OK, ADJUST, ALARM, ABORT]), st.floats(0.01, 2.0), st.booleans()),
        min_size=1, max_size=8))
    return settings, records


@hsettings(max_examples=150, deadline=None)
@given(case=_adversary())
def test_every_point_ends_after_a_bounded_number_of_records(case):
    """The runner's loop at one point, on the pure functions: however bad the records, the
    point is kept or the run aborts after at most (range-ups + re-levels + 2) settles of at
    most settle_max_s each. Setting the drive restarts the settle clock, as in the runner."""
    settings, records = case
    f = 1000.0
    signal = float(settings.measure_s(f))
    bound = (settings.max_overload_retries + settings.max_level_retries + 2) * (
        int(settings.settle_max_s / signal) + 2)
    step, steady = first_step(settings, ROLES, 0), 0.0
    for n in range(bound + 1):
        overloaded, status, retry_drive, unsettled = records[n % len(records)]
        wait = settle(settings, f, steady)
        moved = moves_ahead(settings, step, True)
        steady = steady_after(wait, moved, signal)
        seen = Observation(f, 1010.0, moved, overloaded, status, -7.0, 0.5, retry_drive,
                           settings.adaptive_settle and (unsettled or n % 2 == 0),
                           wait.steady_s, {r: 0.1 for r in ROLES})
        d = judge(settings, step, seen)
        if d.drive is not None:
            steady = 0.0
        if not d.action.retries:
            return
        step = d.step
    pytest.fail(f"point still not kept after {bound + 1} records: {step}")

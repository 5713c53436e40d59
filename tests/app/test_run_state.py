"""The run state's transition table and the control shared by runner and operator."""

import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from effmass.app.errors import EffmassError, RunStateError
from effmass.app.run_state import END_REQUESTS, TRANSITIONS, Request, RunControl, RunState, transition
from effmass.app.step_policy import Action, before_point

R, Q = RunState, Request
IN_PROGRESS = (R.RUNNING, R.PAUSING, R.PAUSED, R.STOPPING)
ENDED = (R.COMPLETED, R.ABORTED, R.FAILED)


@pytest.mark.parametrize("state", list(RunState))
@pytest.mark.parametrize("request_", list(Request))
def test_every_pair_is_either_in_the_table_or_refused_with_what_the_state_allows(state, request_):
    if (state, request_) in TRANSITIONS:
        assert transition(state, request_) is TRANSITIONS[state, request_]
        return
    with pytest.raises(RunStateError) as err:
        transition(state, request_)
    assert err.value.state == state.value and err.value.request == request_.value
    assert str(err.value).startswith(f"cannot {request_.value} the run: ")
    assert "\n" not in str(err.value)
    assert isinstance(err.value, EffmassError)             # the CLI prints it on one line


@pytest.mark.parametrize("state", [R.READY, R.RUNNING, R.STOPPING, *ENDED])
def test_resume_is_refused_unless_the_run_is_paused_or_pausing(state):
    with pytest.raises(RunStateError, match="cannot resume the run"):
        transition(state, Q.RESUME)


def test_resume_while_running_says_to_pause_first():
    with pytest.raises(RunStateError, match="it is running; pause or abort it"):
        transition(R.RUNNING, Q.RESUME)


@pytest.mark.parametrize("state", [R.STOPPING, *ENDED, R.READY, R.CANCELLED])
def test_pause_is_refused_after_a_stop_and_without_a_run(state):
    with pytest.raises(RunStateError, match="cannot pause the run"):
        transition(state, Q.PAUSE)


@pytest.mark.parametrize("state", [R.PAUSING, R.PAUSED])
def test_a_second_pause_is_refused(state):
    with pytest.raises(RunStateError, match="resume or abort it"):
        transition(state, Q.PAUSE)


def test_pause_then_resume_returns_to_running_before_or_after_the_runner_held():
    assert transition(transition(R.RUNNING, Q.PAUSE), Q.RESUME) is R.RUNNING   # withdrawn
    assert transition(transition(R.PAUSING, Q.HOLD), Q.RESUME) is R.RUNNING


@pytest.mark.parametrize("state", list(RunState))
def test_abort_is_never_refused(state):
    new = transition(state, Q.ABORT)
    if state in ENDED:
        assert new is state                                  # over already: the shaker is safe
    elif state in (R.READY, R.CANCELLED):
        assert new is R.CANCELLED
    else:
        assert new is R.STOPPING


@pytest.mark.parametrize("state", IN_PROGRESS)
def test_a_second_run_cannot_start_while_one_is_in_progress(state):
    with pytest.raises(RunStateError, match="cannot start the run"):
        transition(state, Q.START)


@pytest.mark.parametrize("state", [R.READY, *ENDED])
def test_a_run_starts_from_ready_or_after_any_end(state):
    assert transition(state, Q.START) is R.RUNNING


def test_a_run_aborted_before_it_started_starts_stopping():
    assert transition(transition(R.READY, Q.ABORT), Q.START) is R.STOPPING


@pytest.mark.parametrize("state", IN_PROGRESS)
@pytest.mark.parametrize("status", ["aborted", "failed"])
def test_a_run_in_progress_can_always_end_aborted_or_failed(state, status):
    assert transition(state, END_REQUESTS[status]).value == status


def test_only_a_running_run_completes():
    assert [s for s in RunState if (s, Q.COMPLETE) in TRANSITIONS] == [R.RUNNING, R.PAUSING, R.STOPPING]


def test_before_a_point_the_runner_records_pauses_or_aborts():
    assert before_point(R.RUNNING) is Action.RECORD
    assert before_point(R.PAUSING) is before_point(R.PAUSED) is Action.PAUSE
    assert before_point(R.STOPPING) is before_point(R.CANCELLED) is Action.ABORT


# -- the control shared by two threads -------------------------------------------------------

def test_abort_keeps_the_first_reason_until_the_next_start():
    control = RunControl()
    control.request(Q.START)
    control.request(Q.ABORT, "operator pressed stop")
    control.request(Q.ABORT, "window closed")
    assert control.state is R.STOPPING and control.reason == "operator pressed stop"
    control.request(Q.STOP)
    control.request(Q.ABORT, "late")                          # after the end: no effect
    assert control.state is R.ABORTED and control.reason == "operator pressed stop"
    control.request(Q.START)
    assert control.state is R.RUNNING and control.reason == ""


def test_a_refused_request_changes_nothing():
    control = RunControl()
    control.request(Q.START)
    with pytest.raises(RunStateError):
        control.request(Q.RESUME)
    assert control.state is R.RUNNING and control.reason == ""


def test_checkpoint_takes_a_pending_pause_and_leaves_other_states_alone():
    control = RunControl()
    control.request(Q.START)
    assert control.checkpoint() is R.RUNNING
    control.request(Q.PAUSE)
    assert control.checkpoint() is R.PAUSED and control.state is R.PAUSED
    assert control.checkpoint() is R.PAUSED


@pytest.mark.parametrize(("request_", "woken"), [(Q.RESUME, R.RUNNING), (Q.ABORT, R.STOPPING)])
def test_the_paused_runner_wakes_on_resume_or_abort_from_another_thread(request_, woken):
    control = RunControl()
    control.request(Q.START)
    control.request(Q.PAUSE)
    control.checkpoint()
    seen = []
    waiter = threading.Thread(target=lambda: seen.append(control.wait_while_paused(10.0)))
    waiter.start()
    control.request(request_, "stop")
    waiter.join(10.0)
    assert not waiter.is_alive() and seen == [woken]


def test_waiting_while_not_paused_returns_at_once():
    control = RunControl()
    assert control.wait_while_paused() is R.READY


@given(st.lists(st.sampled_from(list(Request)), max_size=40), st.lists(st.text(max_size=5), min_size=40,
                                                                       max_size=40))
def test_any_sequence_of_requests_follows_the_table(requests, reasons):
    control = RunControl()
    first_abort = ""
    for request, reason in zip(requests, reasons):
        before = control.state
        if (before, request) not in TRANSITIONS:
            with pytest.raises(RunStateError):
                control.request(request, reason)
            assert control.state is before
            continue
        control.request(request, reason)
        assert control.state is TRANSITIONS[before, request]
        if request is Q.START and control.state is R.RUNNING:
            first_abort = ""
        elif request is Q.ABORT and control.state is not before:
            first_abort = reason
        assert control.reason == first_abort

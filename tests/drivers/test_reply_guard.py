"""The reply guard acts once when an exchange passes its due time, never otherwise."""

from __future__ import annotations

import threading

import pytest

from effmass.drivers.reply_guard import ReplyGuard


@pytest.fixture
def acting():
    calls = []
    seen = threading.Event()

    def act():
        calls.append(threading.current_thread().name)
        seen.set()
        return True

    guard = ReplyGuard(act, margin_s=0.0, name="test-guard")
    yield guard, calls, seen
    guard.close()
    assert not guard._thread.is_alive()


def test_an_exchange_past_its_due_time_is_acted_on_once_on_the_guards_thread(acting):
    guard, calls, seen = acting
    with guard.armed(0.0):
        assert seen.wait(30)
    assert guard.acted and calls == ["test-guard"]


def test_an_exchange_done_in_time_is_left_alone():
    calls = []
    guard = ReplyGuard(lambda: calls.append(1) or True, margin_s=60.0)
    try:
        for _ in range(20):
            with guard.armed(0.0):
                pass
            assert not guard.acted
    finally:
        guard.close()
    assert calls == []


def test_leaving_the_exchange_waits_for_an_action_in_progress():
    started, release, finished = threading.Event(), threading.Event(), threading.Event()

    def slow():
        started.set()
        release.wait(30)
        finished.set()
        return True

    guard = ReplyGuard(slow, margin_s=0.0)
    try:
        releaser = threading.Thread(target=lambda: started.wait(30) and release.set())
        releaser.start()
        with guard.armed(0.0):
            assert started.wait(30)
        assert finished.is_set() and guard.acted  # never used the instruments meanwhile
        releaser.join(30)
    finally:
        guard.close()


def test_an_action_that_fails_counts_as_acted_and_the_guard_lives_on(caplog):
    guard = ReplyGuard(lambda: 1 / 0, margin_s=0.0)
    try:
        with guard.armed(0.0):
            for _ in range(3000):
                if "overdue reply failed" in caplog.text:
                    break
                threading.Event().wait(0.01)
        assert guard.acted
    finally:
        guard.close()


def test_act_now_acts_at_once_on_an_armed_exchange_and_not_otherwise():
    calls = []
    seen = threading.Event()
    guard = ReplyGuard(lambda: calls.append(1) or seen.set() or True, margin_s=60.0)
    try:
        guard.act_now()                     # nothing armed: nothing to act on
        with guard.armed(60.0):
            guard.act_now()
            assert seen.wait(30)            # long before its due time
        assert guard.acted and calls == [1]
        with guard.armed(0.0):
            pass
        assert not guard.acted and calls == [1]
    finally:
        guard.close()

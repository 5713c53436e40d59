"""The event bus: in-order delivery, failing listeners kept apart, a bounded close."""

from __future__ import annotations

import threading

from effmass.app.events import EventBus, LogMessage


def test_close_delivers_every_queued_event_in_order():
    seen = []
    with EventBus([seen.append]) as bus:
        for i in range(50):
            bus.publish(LogMessage("info", str(i)))
    assert [e.text for e in seen] == [str(i) for i in range(50)]
    assert bus.failures == []


def test_a_listener_stuck_at_close_is_reported_not_waited_for_forever():
    release = threading.Event()
    entered = threading.Event()

    def stuck(event):
        entered.set()
        release.wait(30)

    bus = EventBus([stuck], close_timeout_s=0.2)
    bus.__enter__()
    thread = bus._thread
    bus.publish(LogMessage("info", "x"))
    assert entered.wait(30)
    try:
        bus.close()
        assert any(isinstance(f, TimeoutError) for f in bus.failures)
        assert "did not take their last events" in str(bus.failures[-1])
    finally:
        release.set()
        thread.join(30)
    assert not thread.is_alive()

"""The bridge hands events from a non-Qt thread to the GUI thread, in order, at once."""

import threading

from effmass.app.events import LogMessage
from effmass.app.gui.bridge import EventBridge


def test_events_from_a_worker_thread_arrive_in_order_on_the_gui_thread(qtbot):
    bridge = EventBridge()
    received, threads = [], set()

    def slot(event):
        received.append(event)
        threads.add(threading.current_thread())

    bridge.event.connect(slot)
    events = [LogMessage("info", f"message {i}") for i in range(500)]
    worker = threading.Thread(target=lambda: [bridge.subscriber(e) for e in events])
    worker.start()
    # The GUI thread is not processing events here, so a subscriber that waited on its
    # receivers could not finish: the worker must be done long before the deliveries.
    worker.join(timeout=2.0)
    assert not worker.is_alive()
    assert received == []
    qtbot.waitUntil(lambda: len(received) == len(events), timeout=2000)
    assert received == events
    assert threads == {threading.main_thread()}

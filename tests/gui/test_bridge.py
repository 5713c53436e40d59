"""The bridge hands events from a non-Qt thread to the GUI thread, in order, at once."""

import threading
import time

from PySide6.QtCore import QObject, Qt, Signal

from effmass.app.events import LogMessage, StepRecord
from effmass.app.gui.bridge import BATCH_HZ, EventBridge


class Done(QObject):
    """A signal the worker thread posts after its events (as SweepWorker posts its end)."""

    signal = Signal()


def test_events_from_a_worker_thread_arrive_in_order_on_the_gui_thread(qtbot):
    bridge = EventBridge()
    received, threads = [], set()

    def slot(batch):
        received.extend(batch)
        threads.add(threading.current_thread())

    bridge.events.connect(slot)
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


def _records(n):
    return [StepRecord(index=i, dt=1e-5, volts={}) for i in range(n)]


def test_step_events_arrive_in_few_batches_and_a_stop_before_what_the_worker_signals_next(qtbot):
    # A fast sweep's two events per step wake the GUI thread once per batch, not per event;
    # an urgent event (here the log line that ends the burst) is delivered before a signal
    # the worker posts after it, as the worker's end follows the run's stop.
    bridge, done = EventBridge(), Done()
    received, batches, order = [], [], []

    def slot(batch):
        batches.append(bridge._delivered_s)
        received.extend(batch)

    bridge.events.connect(slot)
    done.signal.connect(lambda: order.append(len(received)), Qt.ConnectionType.QueuedConnection)
    events = _records(3000) + [LogMessage("info", "stop")]

    def work():
        for i, event in enumerate(events):
            bridge.subscriber(event)
            if i % 100 == 0:
                time.sleep(0.002)      # ~0.1 s of steps at a fast sweep's pace
        done.signal.emit()
    worker = threading.Thread(target=work)
    worker.start()
    qtbot.waitUntil(lambda: bool(order), timeout=5000)
    worker.join(timeout=2.0)
    assert received == events
    assert order == [len(events)]
    # Steps are delivered at most BATCH_HZ times a second (Qt's coarse timer may fire a
    # few per cent early), plus the first batch and the urgent one: far fewer than the
    # 3001 events.
    span_s = batches[-1] - batches[0]
    assert len(batches) <= 2 + 1.2 * BATCH_HZ * span_s, (len(batches), span_s)
    assert len(batches) < len(events) / 10, len(batches)


def test_a_lone_step_event_is_delivered_without_a_later_event(qtbot):
    bridge, received = EventBridge(), []
    bridge.events.connect(received.extend)
    for batch in (_records(1), _records(2)):
        worker = threading.Thread(target=lambda b=batch: [bridge.subscriber(e) for e in b])
        worker.start()
        worker.join(timeout=2.0)
        qtbot.waitUntil(lambda b=batch: received[-len(b):] == b, timeout=2000)

"""``effmass safe``: switch every output of a rig off and report the state read back.

The generator is the only instrument of the rig that drives anything: its output is switched
off and ``OUTP?`` read back; the press stand, if configured, is told to stop. The rig lock is
taken first, so a running sweep is not disturbed (it makes the rig safe itself when stopped
with ``kill PID``); ``--force`` acts anyway, for an emergency.
"""

from __future__ import annotations

from pathlib import Path

from effmass.app.config import RigConfig
from effmass.app.rig import SAFE_TIMEOUT_S, config_resources
from effmass.app.rig_lock import RigBusy, RigLock
from effmass.app.watchdog import switch_off
from effmass.drivers.errors import InstrumentError

#: How long ``effmass safe`` keeps trying to reach the generator, s.
RETRY_FOR_S = 2.0


def _stop_press(resource: str, baudrate: int) -> str:
    from effmass.drivers.press import Press
    try:
        with Press.open(resource, baudrate=baudrate) as press:  # its exit stops the stand too
            press.stop()
            return f"press stand at {resource}: stopped ({press.status()})"
    except InstrumentError as exc:
        return f"press stand at {resource}: could NOT be stopped ({exc})"


def run(args) -> int:
    config = RigConfig.load(Path(args.rig))
    lock = RigLock(config_resources(config))
    try:
        lock.acquire()
    except RigBusy:
        if not args.force:
            raise
        lock = None
    try:
        verified, report = switch_off(config.generator.resource, SAFE_TIMEOUT_S, RETRY_FOR_S)
        print(report)
        if config.press is not None:
            print(_stop_press(config.press.resource, config.press.baudrate))
    finally:
        if lock is not None:
            lock.release()
    return 0 if verified else 2

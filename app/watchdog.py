"""A watchdog process that switches the generator output off when its controller dies.

No handler runs when the controlling process is killed (SIGKILL), crashes in native code or
loses power to its terminal, and the 33500B keeps driving whatever it was last told. The
controller therefore starts this process with a pipe on its stdin and its own connection
details: the kernel closes the pipe when the controller dies, however it dies, and the
watchdog then opens its own connection to the generator, switches the output off and reads
it back. A controller that ends normally (after its own safe path) writes ``release`` first,
and the watchdog leaves without touching the instrument.

Run as ``python -m effmass.app.watchdog --resource R --timeout-s T``; :class:`Watchdog` starts
and releases it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import time

RELEASE = b"release\n"
#: How long the watchdog keeps trying to reach the generator after the controller died, s.
RETRY_FOR_S = 5.0


class Watchdog:
    """The watchdog of one generator, started for the lifetime of a rig.

    Parameters
    ----------
    resource : str
        The generator's resource string.
    timeout_s : float
        Reply timeout of the watchdog's own link, s.
    """

    def __init__(self, resource: str, timeout_s: float = 1.0):
        self.process = subprocess.Popen(
            [sys.executable, "-m", "effmass.app.watchdog", "--resource", resource,
             "--timeout-s", repr(float(timeout_s)), "--controller", str(os.getpid())],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.process.pid

    def release(self, wait_s: float = 3.0) -> None:
        """The controller made the rig safe itself: let the watchdog go without acting."""
        with contextlib.suppress(OSError):
            self.process.stdin.write(RELEASE)
            self.process.stdin.close()
        try:
            self.process.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            self.process.kill()  # by its own pid
            self.process.wait(timeout=wait_s)


def switch_off(resource: str, timeout_s: float, retry_for_s: float = RETRY_FOR_S) -> tuple[bool, str]:
    """Open ``resource``, switch the output off and read it back.

    Returns
    -------
    (verified, report) : (bool, str)
        True when the generator read back its output as off; a one-line report.
    """
    from effmass.drivers.errors import InstrumentError
    from effmass.drivers.waveform_generator import WaveformGenerator

    deadline = time.monotonic() + retry_for_s
    while True:
        try:
            with WaveformGenerator.open(resource, timeout_s) as gen:  # its exit: output off again
                gen.clear_status()  # the dead controller's queued errors are not a refusal
                gen.output = False
                if gen.output is False:
                    return True, f"generator output switched OFF (read back) at {resource}"
        except InstrumentError as exc:
            if time.monotonic() >= deadline:
                return False, (f"could NOT switch the generator at {resource} off ({exc}); switch the "
                        "output off at the generator's front panel (Output key)")
        time.sleep(0.1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="effmass-watchdog")
    parser.add_argument("--resource", required=True)
    parser.add_argument("--timeout-s", type=float, default=1.0)
    parser.add_argument("--controller", type=int, default=0)
    args = parser.parse_args(argv)
    # Ctrl-C, a closed terminal or a stray TERM aimed at the controller must not take the
    # watchdog with it: it ends when its pipe says so.
    for signum in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)
    # Loaded before the wait, so that acting costs no import time.
    import effmass.drivers.waveform_generator  # noqa: F401

    message = sys.stdin.buffer.readline()
    if message == RELEASE:
        return 0
    t0 = time.monotonic()
    _, report = switch_off(args.resource, args.timeout_s)
    print(f"effmass watchdog: controlling process {args.controller} ended without releasing the "
          f"rig; {report} after {time.monotonic() - t0:.2f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

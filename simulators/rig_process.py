"""The simulated rig in a process of its own, so the emulators run on another core.

In one interpreter the emulators' threads (plant synthesis, SCPI handling) and the runner
take turns on one GIL; in a child process they run beside it. Nothing else changes: the
drivers reach the emulators over the same 127.0.0.1 sockets, and the virtual time of fast
mode lives where it always lived, in the child's `SimClock`, next to the emulators that
charge their timing profile to it; the runner reads and advances it over the control port
(app/clock.py's SimulatedClock), as it does for an in-process rig. The child never shares
the parent's memory, so no copy of the time exists that could drift.

>>> with RigProcess(preset="tungsten", fast=True, config_dir=tmp) as sim:     # doctest: +SKIP
...     sim.pid, sim.resources["control"], sim.config_path, sim.facts.cup_mass_kg

The parent hands the child its options on stdin (pickled: a replay spectrum is an object)
and reads one JSON line from its stdout: the servers' resources (the child binds free ports
itself and reports what it bound, so no port is picked by one process and taken by another
meanwhile), the rig config written, the facts of the rig (`launcher.RigFacts`), or the error
that kept the rig from starting (re-raised here as the same type, e.g. an unknown sample). The child then waits for its
stdin to close: `stop` closes it, and so does the parent's death, so a child never outlives
the program that started it. The child runs in a session of its own: a Ctrl-C at the
terminal reaches the runner, which ramps the shaker down through the still-running
emulators, not the emulators themselves. Its stderr goes to a file whose last lines
`RigProcess.stopped` quotes when the child died.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from effmass.simulators import errors
from effmass.simulators.errors import SimulatorError
from effmass.simulators.launcher import RigFacts, SimulatedRig

#: How long the child may take to build its sample and start its servers (a packing of
#: 1000 grains is computed before the first reply; docs/bench/packing.md).
READY_TIMEOUT_S = 900.0
#: How long `stop` waits for the child after closing its stdin, then after SIGTERM.
STOP_WAIT_S = 5.0
#: How long `stopped` waits for a child whose sockets just closed to be reaped.
DEATH_WAIT_S = 2.0


class SimulatedRigStopped(SimulatorError):
    """The simulated rig's process ended while the program still needed it."""


class RigProcess:
    """A `SimulatedRig` in a child process; a context manager (start on enter, stop on exit).

    Parameters
    ----------
    config_dir : path, optional
        Where the child writes ``rig.toml`` and ``sensors.toml`` (`SimulatedRig.write_config`);
        `config_path` is then that file.
    **rig_options
        What `SimulatedRig` takes (``preset``, ``fast``, ``seed``, ``replay``, ``timing``,
        ``ports`` ...), sent to the child.

    Attributes
    ----------
    pid : int
        The child's process id (ended by it, never by name).
    resources : dict
        Resource strings by server name, as `SimulatedRig.resources`.
    facts : RigFacts
        The rig's constants (sample description, cup mass, press area).
    config_path : Path or None
    """

    def __init__(self, config_dir=None, **rig_options) -> None:
        self._options = {"rig": rig_options,
                         "config_dir": None if config_dir is None else str(config_dir)}
        self._child: subprocess.Popen | None = None
        self._stderr = None
        self.resources: dict[str, str] = {}
        self.facts: RigFacts | None = None
        self.config_path: Path | None = None

    @property
    def pid(self) -> int | None:
        return None if self._child is None else self._child.pid

    def start(self) -> RigProcess:
        """Start the child and wait until its servers answer (or raise its error)."""
        self._stderr = tempfile.TemporaryFile()
        try:
            self._child = subprocess.Popen(
                [sys.executable, "-m", "effmass.simulators.rig_process"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr,
                start_new_session=True)
            self._child.stdin.write(pickle.dumps(self._options))
            self._child.stdin.flush()
            ready = self._ready_line()
        except BaseException:
            self.stop()
            raise
        if "error" in ready:
            self.stop()
            kind = getattr(errors, ready["error"], SimulatorError)
            raise kind(ready["message"])
        self.resources = ready["resources"]
        self.facts = RigFacts(**ready["facts"])
        self.config_path = None if ready["config"] is None else Path(ready["config"])
        return self

    def _ready_line(self) -> dict:
        stdout = self._child.stdout
        deadline = time.monotonic() + READY_TIMEOUT_S
        while time.monotonic() < deadline:
            # Polled, so a child that dies before answering is seen at once.
            if select.select([stdout], [], [], 0.2)[0]:
                line = stdout.readline()
                if line:
                    return json.loads(line)
            if self._child.poll() is not None:
                raise SimulatedRigStopped(f"the simulated rig did not start: {self._how()}")
        raise SimulatedRigStopped(f"the simulated rig (process {self.pid}) did not start within "
                                  f"{READY_TIMEOUT_S:.0f} s; check the machine's load")

    def stopped(self, wait_s: float = DEATH_WAIT_S) -> str | None:
        """None while the child runs; else what became of it (``wait_s``: grace for a child
        whose sockets have just closed to be reaped)."""
        if self._child is None:
            return None
        with contextlib.suppress(subprocess.TimeoutExpired):
            self._child.wait(timeout=wait_s)
        return None if self._child.returncode is None else self._how()

    def _how(self) -> str:
        code = self._child.returncode
        if code is not None and code < 0:
            how = f"process {self.pid} was killed by signal {_signal_name(-code)}"
        else:
            how = f"process {self.pid} exited with code {code}"
        last = self._last_words()
        return f"{how}{f'; its last words: {last}' if last else ''}"

    def _last_words(self) -> str:
        if self._stderr is None or self._stderr.closed:
            return ""
        self._stderr.seek(0)
        lines = self._stderr.read().decode(errors="replace").strip().splitlines()
        return lines[-1].strip() if lines else ""

    def stop(self) -> None:
        """End the child: close its stdin (it stops its servers and exits), then SIGTERM and
        SIGKILL by its pid if it does not; always reaped."""
        child, self._child = self._child, None
        if child is not None:
            with contextlib.suppress(OSError):
                child.stdin.close()
            for end in (None, child.terminate, child.kill):
                if end is not None:
                    with contextlib.suppress(OSError):
                        end()
                try:
                    child.wait(timeout=STOP_WAIT_S)
                    break
                except subprocess.TimeoutExpired:
                    continue
            child.stdout.close()
        if self._stderr is not None:
            self._stderr.close()

    def __enter__(self) -> RigProcess:
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.stop()


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return str(number)


def _serve(stdin, stdout) -> int:
    """The child: build and start the rig, report, serve until stdin closes."""
    options = pickle.load(stdin)
    try:
        rig = SimulatedRig(**options["rig"]).start()
    except SimulatorError as exc:
        _send(stdout, {"error": type(exc).__name__, "message": str(exc)})
        return 1
    try:
        config = options["config_dir"] and str(rig.write_config(options["config_dir"]))
        _send(stdout, {"resources": rig.resources, "facts": rig.facts.as_dict(),
                       "config": config})
        while stdin.read(4096):   # nothing more is sent: this returns at EOF
            pass
    except SimulatorError as exc:
        _send(stdout, {"error": type(exc).__name__, "message": str(exc)})
        return 1
    finally:
        rig.stop()
    return 0


def _send(stdout, message: dict) -> None:
    stdout.write(json.dumps(message).encode() + b"\n")
    stdout.flush()


if __name__ == "__main__":
    # The parent ends this process (stdin closed, or SIGTERM/SIGKILL by pid); a stray SIGINT
    # must not take the emulators away from a runner that is making the shaker safe.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The reply line gets a descriptor of its own; whatever else writes to stdout goes to
    # stderr (the parent's file) instead of filling a pipe nobody reads after the reply.
    reply = os.fdopen(os.dup(sys.stdout.fileno()), "wb", buffering=0)
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    sys.exit(_serve(sys.stdin.buffer, reply))

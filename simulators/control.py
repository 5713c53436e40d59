"""Simulator control port: the simulated operator's hands and the simulated time.

Not an instrument: a line protocol (SCPI syntax, ``\\n`` terminated) on its own TCP port.

==================  ============================================================
``TIME?``           seconds of simulated time
``TIME:ADVance s``  fast mode: advance the virtual clock by s; real mode: sleep s
``TIME:UNTil t``    wait until simulated time t (never moves the time back)
``CAP:TURNs n``     set the cap turns from first contact (the operator's hand)
``CAP:TURNs?``      the cap turns
``SAMPle:STRess?``  the true axial stress in Pa (truth for tests only)
``SAMPle:PRESet?``  the sample preset name, quoted
``SAMPle:POLes?``   the sample's exact poles at the current stress, one JSON line (truth)
``SAMPle:SETTle?``  the most wall time, s, the preset sample may take to answer a new
                    stress or to be loaded (a packing computes its equilibrium; 0 for
                    a pole model): how long clients wait for ``CAP:TURNs`` and
                    ``SAMPle:LOAD PRESet``
``SAMPle:LOAD what`` what is in the cup: ``EMPTY``, ``MASS,<kg>`` (a solid mass) or
                    ``PRESet`` (the preset sample); ``SAMPle:LOAD?`` answers the same
``*IDN?``           ``effmass,simulator,<preset>,<fast|real>``
==================  ============================================================

plus ``SYSTem:ERRor?`` and the other common commands of `ScpiDevice`.
`ControlClient` is the client used by ``app/clock.py``'s SimulatedClock and by tests.
"""

from __future__ import annotations

import json
import socket

from effmass.common.checks import finite, non_negative
from effmass.simulators.clock import SimClock
from effmass.simulators.errors import SimulatorConnectionError, SimulatorError
from effmass.simulators.scpi_parser import Call, Command, ScpiDevice, ScpiError, parse_number


class ControlDevice(ScpiDevice):
    """Control-port commands over a plant and its clock.

    Parameters
    ----------
    plant : Plant
        Has ``cap_turns`` (settable) and ``stress_pa``.
    clock : SimClock
        The simulated time.
    preset : str
        Reported by ``SAMPle:PRESet?`` and ``*IDN?``.
    """

    def __init__(self, plant, clock: SimClock, preset: str) -> None:
        self.plant = plant
        self.clock = clock
        self.preset = preset
        self.idn = f"effmass,simulator,{preset},{'fast' if clock.fast else 'real'}"
        self._preset_sample = plant.sample
        self._contents = "PRES"
        super().__init__()

    def _advance(self, call: Call) -> None:
        dt = parse_number(call.arg())
        if dt < 0:
            raise ScpiError(-222, f"TIME:ADVance {dt:g}: time only moves forward")
        self.clock.advance(dt)

    def _until(self, call: Call) -> None:
        self.clock.sleep_until(parse_number(call.arg()))

    def _cap(self, call: Call) -> None:
        turns = parse_number(call.arg())
        try:
            self.plant.cap_turns = turns
        except ValueError as exc:  # the plant's own range check names the limit
            raise ScpiError(-222, str(exc)) from exc

    def _load(self, call: Call) -> None:
        from effmass.simulators.plant.sample import EmptyCup, SolidMass

        what = call.arg().upper()
        if what == "EMPTY":
            sample, contents = EmptyCup(), "EMPTY"
        elif what == "MASS":
            mass = parse_number(call.arg(1))
            try:
                sample = SolidMass(mass)
            except ValueError as exc:
                raise ScpiError(-222, str(exc)) from exc
            contents = f"MASS,{mass!r}"
        elif what in ("PRES", "PRESET"):
            sample, contents = self._preset_sample, "PRES"
        else:
            raise ScpiError(-224, f"SAMPle:LOAD {what}: use EMPTY, MASS,<kg> or PRESet")
        self.plant.load_sample(sample)
        self._contents = contents

    def _poles(self, call: Call) -> str:
        """``{"stress_pa", "poles_rad_s", "residues_kg_rad_s", "omega_star_rad_s"}`` as one line.

        Poles ``[re, im]`` in rad/s (``Im < 0``, one per mirrored pair, analysis.model's
        convention) and residues ``[re, im]`` in kg rad/s of the sample in the cup at the stress
        its modes follow: a packing's modes up to 20 kHz, a pole model's every pole. A cup
        without granular sample has none (``omega_star_rad_s`` null).
        """
        stress = self.plant.sample_stress_pa
        sample = self.plant.sample
        exact = getattr(sample, "exact_poles_residues", None) or sample.poles_residues
        poles, residues = exact(stress)
        star = sample.omega_star(stress) if hasattr(sample, "omega_star") else None
        return json.dumps({
            "stress_pa": float(stress),
            "poles_rad_s": [[float(p.real), float(p.imag)] for p in poles],
            "residues_kg_rad_s": [[float(a.real), float(a.imag)] for a in residues],
            "omega_star_rad_s": None if star is None else [float(star.real), float(star.imag)],
        })

    def commands(self) -> list[Command]:
        return [
            Command("SAMPle:POLes?", self._poles),
            Command("SAMPle:SETTle?", lambda c: repr(float(getattr(self._preset_sample, "change_wait_s", 0.0)))),
            Command("TIME?", lambda c: repr(self.clock.now())),
            Command("TIME:ADVance", self._advance, 1),
            Command("TIME:UNTil", self._until, 1),
            Command("CAP:TURNs", self._cap, 1),
            Command("CAP:TURNs?", lambda c: repr(float(self.plant.cap_turns))),
            Command("SAMPle:STRess?", lambda c: repr(float(self.plant.stress_pa))),
            Command("SAMPle:PRESet?", lambda c: f'"{self.preset}"'),
            Command("SAMPle:LOAD", self._load, 2),
            Command("SAMPle:LOAD?", lambda c: self._contents),
        ]


class ControlClient:
    """Client of the simulator control port.

    Parameters
    ----------
    host, port : str, int
        Address of the control port (``SimulatedRig.resources["control"]``).
    timeout_s : float
        Socket timeout for each reply; a real-mode ``advance`` waits longer (its duration
        is added).

    Raises
    ------
    SimulatorConnectionError
        If the port cannot be reached.
    """

    def __init__(self, host: str, port: int, timeout_s: float = 5.0) -> None:
        self.address = f"{host}:{port}"
        self.timeout_s = float(timeout_s)
        try:
            self._sock = socket.create_connection((host, int(port)), timeout=self.timeout_s)
        except OSError as exc:
            raise SimulatorConnectionError(
                f"cannot reach the simulator control port {self.address}: "
                f"{exc.strerror or exc}. Start the simulator (effmass simulate) and check "
                "[clock] control in the rig config.") from exc
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._buffer = b""

    @classmethod
    def from_address(cls, address: str, timeout_s: float = 5.0) -> ControlClient:
        """Connect to ``"host:port"`` (the ``[clock] control`` value of a rig config)."""
        host, sep, port = address.strip().rpartition(":")
        if not sep or not host or not port.isdigit():
            raise SimulatorError(f"control address {address!r} is not host:port; "
                                 "write it like 127.0.0.1:5028")
        return cls(host, int(port), timeout_s)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> ControlClient:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def query(self, command: str, extra_wait_s: float = 0.0) -> str:
        """Send ``command`` (a query) and return the reply line without terminator."""
        try:
            self._sock.settimeout(self.timeout_s + extra_wait_s)
            self._sock.sendall(command.encode("ascii") + b"\n")
            while b"\n" not in self._buffer:
                chunk = self._sock.recv(4096)
                if not chunk:
                    raise OSError("the simulator closed the connection")
                self._buffer += chunk
        except OSError as exc:
            raise SimulatorConnectionError(
                f"simulator control port {self.address} did not answer {command!r}: "
                f"{exc}. Check that the simulator is still running.") from exc
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line.decode("ascii")

    def _checked(self, command: str, extra_wait_s: float = 0.0) -> None:
        """Send a command and raise if the simulator queued an error for it."""
        error = self.query(f"{command};:SYSTem:ERRor?", extra_wait_s)
        if not error.startswith("+0,"):
            raise SimulatorError(f"simulator refused {command!r}: {error}")

    def settle_wait_s(self) -> float:
        """The most wall time the sample says it takes to answer a change (``SAMPle:SETTle?``), s."""
        return float(self.query("SAMPle:SETTle?"))

    def _changed(self, command: str) -> None:
        """A stress or sample change: waits as long as the sample says it may take (a packing
        computes its new equilibrium before the simulator answers), and says so if it did not."""
        wait = self.settle_wait_s()
        try:
            self._checked(command, wait)
        except SimulatorConnectionError as exc:
            if wait <= 0.0:
                raise
            raise SimulatorConnectionError(
                f"the simulated sample did not reach its new equilibrium for {command!r} within "
                f"{self.timeout_s + wait:.0f} s, the most its size should take ({exc}). The machine may be "
                "heavily loaded: restart the simulator and repeat the step (packings already computed are "
                "cached), or simulate a packing with fewer grains.") from None

    def now(self) -> float:
        """Simulated time in s."""
        return float(self.query("TIME?"))

    def advance(self, dt: float) -> float:
        """Let ``dt`` s of simulated time pass (returns when it has); return the new time."""
        dt = non_negative(dt, "simulated time step", SimulatorError, unit="s")
        # One round trip: the sweep loop calls this for every settle wait.
        error, _, now = self.query(f"TIME:ADVance {dt!r};:SYSTem:ERRor?;:TIME?",
                                   extra_wait_s=dt).rpartition(";")
        if not error.startswith("+0,"):
            raise SimulatorError(f"simulator refused TIME:ADVance {dt!r}: {error}")
        return float(now)

    def until(self, t: float) -> float:
        """Wait until simulated time ``t`` (s); return the time then (never earlier than now)."""
        t = finite(t, "wait until t", SimulatorError, unit="s")
        error, _, now = self.query(f"TIME:UNTil {t!r};:SYSTem:ERRor?;:TIME?").rpartition(";")
        if not error.startswith("+0,"):
            raise SimulatorError(f"simulator refused TIME:UNTil {t!r}: {error}")
        return float(now)

    @property
    def cap_turns(self) -> float:
        return float(self.query("CAP:TURNs?"))

    @cap_turns.setter
    def cap_turns(self, turns: float) -> None:
        self._changed(f"CAP:TURNs {float(turns)!r}")

    def stress_pa(self) -> float:
        """True axial stress of the sample, Pa (for tests)."""
        return float(self.query("SAMPle:STRess?"))

    def preset(self) -> str:
        return self.query("SAMPle:PRESet?").strip('"')

    def sample_poles(self) -> dict:
        """The sample's exact poles at the current stress (``SAMPle:POLes?``, decoded JSON)."""
        return json.loads(self.query("SAMPle:POLes?"))

    def load_empty_cup(self) -> None:
        """The operator empties the cup (for the cup-mass calibration)."""
        self._checked("SAMPle:LOAD EMPTY")

    def load_solid_mass(self, mass_kg: float) -> None:
        """The operator puts a solid mass of ``mass_kg`` in the cup (known-mass check)."""
        self._checked(f"SAMPle:LOAD MASS,{float(mass_kg)!r}")

    def load_preset_sample(self) -> None:
        """The operator fills the cup with the preset's granular sample."""
        self._changed("SAMPle:LOAD PRESet")

    def identify(self) -> str:
        return self.query("*IDN?")

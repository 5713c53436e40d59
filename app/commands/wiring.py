"""The composition root: the one place that wires the simulated rig into the application.

Acquisition, storage and the GUI never import the simulators. A rig config whose ``[clock]``
is ``simulated`` gets the simulator's virtual time here (its control-port client inside a
:class:`~app.clock.SimulatedClock`), and the control port plays the operator's hands; on
real hardware both are absent and the rig runs on the wall clock.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from effmass.app.clock import RealClock, SimulatedClock
from effmass.app.config import RigConfig
from effmass.app.rig import Rig


def clock_for(config: RigConfig) -> RealClock | SimulatedClock:
    """The clock ``config`` asks for (``[clock] kind``, checked when the config was read)."""
    if config.clock.kind == "simulated":
        from effmass.simulators.control import ControlClient

        return SimulatedClock(ControlClient.from_address(config.clock.control))
    return RealClock()


def open_rig(config, watchdog: bool = False) -> Rig:
    """Open every instrument of ``config`` (a RigConfig or the path of one) on the clock it
    asks for; a context manager that closes the clock with the rig. The commands that drive
    the shaker ask for the ``watchdog`` (see :mod:`app.watchdog`)."""
    if not isinstance(config, RigConfig):
        config = RigConfig.load(Path(config))
    return Rig.open(config, clock_for(config), owns_clock=True, watchdog=watchdog)


def simulated_operator(rig):
    """The simulator's control port, which plays the operator's hands on the simulated rig
    (emptying the cup, turning the cap), as a context manager; it gives None on real
    hardware, where the operator acts."""
    from effmass.simulators.control import ControlClient

    address = rig.config.clock.control
    return ControlClient.from_address(address) if address else contextlib.nullcontext()


@contextlib.contextmanager
def simulated_session(config_dir, process: bool = False, **rig_options):
    """The simulated rig, opened through the real drivers as on hardware.

    Yields ``(sim, hands, rig)``: the simulated rig (``sim.facts``: its sample, cup and
    press; ``sim.resources``), the control port playing the operator's hands, and the
    opened :class:`app.rig.Rig`; ``config_dir`` receives the rig config the drivers read.

    ``process`` runs the rig in a child process (`simulators.rig_process`: the emulators
    then run beside the runner instead of taking turns with it on one interpreter). It is
    not the default: the runner and the emulators take turns anyway (each waits for the
    other's reply), and a reply that wakes another process costs more than one that wakes
    a thread of this one (docs/bench/sweep.md, section 5). A child that dies while the session runs ends the
    command with ``SimulatedRigStopped`` ("the simulated rig stopped ..."), not with the
    instrument fault its vanished sockets cause.
    """
    from effmass.simulators.control import ControlClient

    with _simulated_rig(config_dir, process, rig_options) as (sim, config_path):
        try:
            config = RigConfig.load(config_path)
            with ControlClient.from_address(sim.resources["control"]) as hands, \
                    open_rig(config) as rig:
                yield sim, hands, rig
        except Exception as exc:
            how = sim.stopped() if process else None
            if how is None:
                raise
            from effmass.simulators.rig_process import SimulatedRigStopped
            raise SimulatedRigStopped(
                f"the simulated rig stopped ({how}); its instruments went with it, so the "
                f"command ended there ({type(exc).__name__}: {exc}). Points measured so far "
                "are in the run files; run the command again") from exc


@contextlib.contextmanager
def _simulated_rig(config_dir, process: bool, rig_options: dict):
    """The simulated rig and the path of the rig config it wrote into ``config_dir``."""
    if process:
        from effmass.simulators.rig_process import RigProcess

        with RigProcess(config_dir=config_dir, **rig_options) as sim:
            yield sim, sim.config_path
    else:
        from effmass.simulators.launcher import SimulatedRig

        with SimulatedRig(**rig_options) as sim:
            yield sim, sim.write_config(config_dir)

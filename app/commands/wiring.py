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
def simulated_session(config_dir, **rig_options):
    """The simulated rig in this process, opened through the real drivers as on hardware.

    Yields ``(sim, hands, rig)``: the ``SimulatedRig`` (its plant is the truth), the control
    port playing the operator's hands, and the opened :class:`app.rig.Rig`; ``config_dir``
    receives the rig config the drivers read.
    """
    from effmass.simulators.control import ControlClient
    from effmass.simulators.launcher import SimulatedRig

    with SimulatedRig(**rig_options) as sim:
        config = RigConfig.load(sim.write_config(config_dir))
        with ControlClient.from_address(sim.resources["control"]) as hands, open_rig(config) as rig:
            yield sim, hands, rig

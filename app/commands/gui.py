"""``effmass gui``: the operator's window on a rig config, or with ``--sim`` on the simulated rig."""

from __future__ import annotations

import contextlib
import signal
import tempfile

from effmass.app.commands.wiring import open_rig, simulated_operator, simulated_session


def open_window(rig, hands, campaign=None):
    """The operator's window on the opened ``rig``; ``hands`` (the simulator's control port,
    or None on hardware) turns the cap and changes the cup's contents before each sweep."""
    from effmass.app.gui.main_window import OperatorWindow

    window = OperatorWindow(rig, hands=hands)
    if campaign is not None:
        window.campaign_panel.open_campaign(campaign)
    return window


@contextlib.contextmanager
def _session(args):
    """``(rig, hands)`` for the window: the simulated rig in this process, or the config's."""
    if args.sim:
        with contextlib.ExitStack() as stack:
            folder = args.config_dir or stack.enter_context(tempfile.TemporaryDirectory())
            _, hands, rig = stack.enter_context(simulated_session(
                folder, preset=args.preset, fast=not args.realtime, seed=args.seed))
            yield rig, hands
    else:
        # The window drives the shaker: a watchdog switches it off if this process dies.
        with open_rig(args.rig, watchdog=True) as rig, simulated_operator(rig) as hands:
            yield rig, hands


def run(args) -> int:
    # Qt is tried first: a Qt that cannot start is an error message, not an aborted process.
    from effmass.app.gui.app import qt_application

    app = qt_application()
    from effmass.app.gui.stop_signals import window_stops_on_signals

    with _session(args) as (rig, hands):
        window = open_window(rig, hands, args.campaign)
        window.show()
        with window_stops_on_signals(window):
            app.exec()
    # A signal that closed the window ends the program as it ends a CLI sweep: 128 + signum.
    return 0 if window.signalled is None else 128 + signal.Signals[window.signalled].value

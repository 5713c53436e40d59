"""``effmass simulate``: the simulated rig on localhost until Ctrl-C."""

from __future__ import annotations

from pathlib import Path

from effmass.simulators.launcher import serve_forever


def replay_source(path):
    """What ``SimulatedRig(replay=...)`` takes for a run file or a text spectrum."""
    if path is None:
        return None
    if Path(path).suffix.lower() in (".h5", ".hdf5"):
        from effmass.app.spectra import spectrum_of
        from effmass.app.storage.reader import read_run
        return spectrum_of(read_run(path))
    return path


def run(args) -> int:
    serve_forever(preset=args.preset, fast=not args.realtime, seed=args.seed,
                  config_dir=args.config_dir, replay=replay_source(args.replay),
                  cap_turns=args.turns)
    return 0

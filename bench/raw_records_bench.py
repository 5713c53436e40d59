"""What keeping the raw records costs in disk space: one standard sweep with and without.

    python -m bench.raw_records_bench      # prints the table for docs/bench/raw_records.md

One sweep of the standard plan (1490 points, 100 Hz..15 kHz) on the fast simulated rig
(tungsten preset, seed 0, every signal role recorded: force, accel1, accel2, drive), stored
once with ``keep_raw_records`` off and once on; the file sizes, the raw samples stored and
the bytes per sample after compression (float32, shuffle + gzip 4).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import h5py

from effmass.app.commands.wiring import simulated_session
from effmass.app.plan import FrequencyPlan, SweepSettings
from effmass.app.recording import sweep_to_file
from effmass.app.storage import layout
from effmass.app.storage.runfile import RunFileWriter
from effmass.app.storage.sample import Sample


def sizes() -> list[tuple[str, int, int, int]]:
    """(settings, points, file bytes, raw samples stored) per stored sweep."""
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        with simulated_session(folder / "rig", preset="tungsten", fast=True, seed=0) as (sim, _, rig):
            for keep in (False, True):
                path = folder / f"raw_{keep}.h5"
                sweep_to_file(rig, RunFileWriter(path, Sample("tungsten powder", 0.1)),
                              FrequencyPlan(), SweepSettings(keep_raw_records=keep),
                              cup_mass=sim.plant.cup_mass_kg)
                with h5py.File(path, "r") as f:
                    n = int(f[layout.COMPLETED_POINTS][()])
                    samples = sum(f[layout.raw_channel(r)].shape[0]
                                  for r in f[layout.RAW].attrs["roles"]) if layout.RAW in f else 0
                rows.append(("keep_raw_records" if keep else "default", n, path.stat().st_size,
                             samples))
    return rows


def main() -> None:
    rows = sizes()
    base = rows[0][2]
    print("| settings | points | file size | raw samples | raw bytes per sample |")
    print("|---|---|---|---|---|")
    for name, n, size, samples in rows:
        per = f"{(size - base) / samples:.2f}" if samples else "-"
        print(f"| {name} | {n} | {size / 1e6:.2f} MB | {samples} | {per} |")


if __name__ == "__main__":
    main()

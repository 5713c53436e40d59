"""Where the simulated rig runs: in the runner's process or in its own (simulators/rig_process.py).

    python -m bench.placement_bench [--runs 3]

In one run, the placement alternating from one measurement to the next so both see the same
load of the shared machine:

1. the round trip of one query (``FREQ?`` to the generator emulator, ideal profile), also
   with the whole program held on one core (``os.sched_setaffinity``, inherited by the child);
2. ``effmass demo`` (13 stresses, fast mode, realistic profile): the times its last line prints;
3. the standard sweep of ``python -m bench.sweep_bench modes``, per-step and block on both
   timing profiles.

Stores docs/bench/placement_results.json; ``python -m bench.sweep_bench report`` shows it as
section 5 of docs/bench/sweep.md. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np
import pyvisa

from bench import sweep_bench
from effmass.app.plan import SweepSettings
from effmass.simulators.launcher import SimulatedRig
from effmass.simulators.rig_process import RigProcess

RESULTS = sweep_bench.OUT / "placement_results.json"
QUERIES = 2000
PLACEMENTS = ("in-process", "rig process")
DEMO_DONE = re.compile(r"demo done: acquisition ([\d.]+) s, total ([\d.]+) s")

NOTES = """- The simulated totals agree between the placements (block against `realistic` within
  a slow reply: which reply is slow depends on how the emulators' threads interleave with
  the control port's, in one process as in two): the virtual clock stays with the
  emulators in the child, charged by them, and the runner reads and advances it over the
  control port as it does in-process. Efficiency and error do not depend on the placement.
- The wall time does: the rig in its own process is slower, per sweep and for the demo.
  The runner and the emulators take turns (the runner waits for each reply, an emulator
  has nothing to do until the next request), so the second process overlaps nothing but
  adds a wake-up of another process to every exchange, and on this 2-core machine shared by
  8 engineers the other core is seldom free when the reply is sent (docs/bench/notes.md:
  cross-process round trips 2.4-12x the in-process ones at load 5-10, equal when both are
  held on one core). In-process stays the default; `--rig-process` is for machines whose
  cores are free, and for a rig whose death must be told apart from an instrument fault.
- The demo's 60 s target: 37.5 s on a quiet machine (load 0.3, before the compiled plant
  synthesis), 82-98 s in-process at load 12-16 (table above): the demo is CPU-bound
  (32 s of user CPU of 37.5 s), so under load it stretches with the share of the 2 cores it
  gets. Where its CPU goes: docs/bench/notes.md."""


def _load() -> float:
    return os.getloadavg()[0]


def _query_us(rig) -> float:
    rm = pyvisa.ResourceManager("@py")
    generator = rm.open_resource(rig.resources["generator"], read_termination="\n",
                                 write_termination="\n")
    try:
        generator.query("*IDN?")
        t = time.perf_counter()
        for _ in range(QUERIES):
            generator.query("FREQ?")
        return (time.perf_counter() - t) / QUERIES * 1e6
    finally:
        generator.close()


def round_trips(runs: int) -> list[dict]:
    """Median-free raw figures: one row per (round, placement, cores)."""
    rows = []
    everywhere = os.sched_getaffinity(0)
    one = {min(everywhere)}
    for k in range(runs):
        for cores in (everywhere, one):
            os.sched_setaffinity(0, cores)
            try:
                for placement in PLACEMENTS:
                    rig = RigProcess(timing="ideal") if placement == "rig process" \
                        else SimulatedRig(timing="ideal")
                    load = _load()
                    with rig:
                        us = _query_us(rig)
                    rows.append({"round": k, "placement": placement, "cores": len(cores),
                                 "load": load, "query_us": us})
            finally:
                os.sched_setaffinity(0, everywhere)
    return rows


def demos(runs: int) -> list[dict]:
    rows = []
    for k in range(runs):
        for placement in PLACEMENTS:
            with tempfile.TemporaryDirectory() as d:
                command = [sys.executable, "-m", "effmass.app.cli", "demo", "--out", f"{d}/demo"]
                if placement == "rig process":
                    command.append("--rig-process")
                load = _load()
                t = time.perf_counter()
                done = subprocess.run(command, capture_output=True, text=True, check=True)
                wall = time.perf_counter() - t
            acquisition, total = map(float, DEMO_DONE.search(done.stderr).groups())
            rows.append({"round": k, "placement": placement, "load": load,
                         "acquisition_s": acquisition, "total_s": total, "wall_s": wall})
    return rows


def sweeps(settings: SweepSettings) -> list[dict]:
    rows = []
    for label, acquisition in (("per-step", "step"), ("block", "block")):
        for placement in PLACEMENTS:
            load = _load()
            with sweep_bench.rig_placement(placement == "rig process"):
                figures = sweep_bench._modes_of(replace(settings, acquisition=acquisition))
            for timing, r in figures.items():
                rows.append({"mode": label, "placement": placement, "profile": timing,
                             "load": load, **{k: v for k, v in r.items() if k != "blocks"}})
    return rows


def report_section() -> list[str]:
    """Section 5 of sweep.md from the stored results (empty when there are none)."""
    if not RESULTS.exists():
        return []
    r = json.loads(RESULTS.read_text())
    lines = ["## 5. The simulated rig in its own process", "",
             f"`python -m bench.placement_bench --runs {r['runs']}` ({r['seconds']:.0f} s, "
             f"load average {r['load'][0]:.1f} at the start, {r['load'][1]:.1f} at the end), "
             "one run, the placement alternating between measurements. In-process: the "
             "emulators' threads share the runner's interpreter (the default); rig process: "
             "`--rig-process`, simulators/rig_process.py.", "",
             "Round trip of one `FREQ?` query (median over the rounds, µs):", "",
             "| placement | any core | both on one core |", "|---|---|---|"]
    for placement in PLACEMENTS:
        cells = [np.median([x["query_us"] for x in r["round_trips"]
                            if x["placement"] == placement and x["cores"] == n])
                 for n in (max(x["cores"] for x in r["round_trips"]), 1)]
        lines.append(f"| {placement} | {cells[0]:.0f} | {cells[1]:.0f} |")
    lines += ["", "`effmass demo` (13 stresses x 1490 points, fast mode, realistic profile), the "
              "times it prints:", "", "| round | placement | load | acquisition (s) | total (s) |",
              "|---|---|---|---|---|"]
    for x in r["demos"]:
        lines.append(f"| {x['round']} | {x['placement']} | {x['load']:.1f} | "
                     f"{x['acquisition_s']:.1f} | {x['total_s']:.1f} |")
    medians = {p: np.median([x["total_s"] for x in r["demos"] if x["placement"] == p])
               for p in PLACEMENTS}
    lines += ["", f"Median total: in-process {medians['in-process']:.1f} s, rig process "
              f"{medians['rig process']:.1f} s.", "",
              "The standard sweep per acquisition mode, profile and placement "
              "(`bench.sweep_bench._modes_of`; total = simulated time):", "",
              "| mode | profile | placement | load | total (s) | efficiency | records | "
              "round trips/record | rms error (g) | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for x in sorted(r["sweeps"], key=lambda x: (x["mode"], x["profile"], x["placement"])):
        lines.append(f"| {x['mode']} | {x['profile']} | {x['placement']} | {x['load']:.1f} | "
                     f"{x['virtual_s']:.1f} | {x['efficiency']:.3f} | {x['records']} | "
                     f"{x['round_trips']:.2f} | {x['rms_error_g']:.3f} | {x['wall_s']:.1f} |")
    return lines + ["", NOTES, ""]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="rounds of each comparison")
    args = parser.parse_args(argv)
    t, load = time.perf_counter(), _load()
    results = {"runs": args.runs, "round_trips": round_trips(args.runs),
               "demos": demos(args.runs), "sweeps": sweeps(SweepSettings())}
    results.update(seconds=time.perf_counter() - t, load=[load, _load()])
    RESULTS.write_text(json.dumps(results, indent=1))
    print("\n".join(report_section()))


if __name__ == "__main__":
    main()

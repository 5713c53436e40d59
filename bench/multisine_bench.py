"""The multisine mode against the standard plan, and the arbitrary waveform's upload, on the
simulated rig (fast mode, realistic instrument timing; the scope on its own clock with its
converter's noise).

    python -m bench.multisine_bench [--plants tungsten glass steel] [--repeats 2] [--uploads 5]

For each plant (a preset, or ``packing:<material>:<grains>``) and repeat (plant seed), in one
run: the standard plan, then the multisine asked for its std(|omega*|)/|omega*| on the
linear plant and on the amplitude-dependent one (``softening`` 0.02), each measured as
bench/modes_bench.py measures them (instrument-clock time, std(|omega*|)/|omega*| of the same
pole fit, error against the plant's exact omega*), and the scope's clock offset the multisine
found against the one the emulator drew. And the multisine's 20000-point waveform uploaded
to the emulated 33500B through the driver (pyvisa-py over a localhost socket), as ASCII codes
and as a binary block, alternately: wall time per upload (the socket, both parsers) and the
instrument clock's (the bytes at the profile's transfer rate). Writes docs/bench/multisine.md
and docs/bench/multisine_results.json. Not part of the test suite.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.modes_bench import SOFTENING, _measure
from effmass.analysis.multisine import minimise_crest_factor, odd_multisine
from effmass.app.commands.wiring import simulated_session
from effmass.app.multisine_sweep import MultisineOptions

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench"


def modes(plants, repeats) -> list[dict]:
    rows = []
    for plant in plants:
        for seed in range(repeats):
            with tempfile.TemporaryDirectory() as d:
                std = _measure(plant, seed, "standard", Path(d))
                rows.append({**std, "softening": 0.0})
                for softening in (0.0, SOFTENING):
                    ms = _measure(plant, seed, "multisine", Path(d), target=std["rel_std"],
                                  softening=softening)
                    rows.append({**ms, "mode": "multisine", "ratio": ms["sweep_s"] / std["sweep_s"],
                                 "reached": bool(ms["rel_std"] <= std["rel_std"])})
                    print(f"{plant} {seed} softening {softening:g}: {ms['sweep_s']:.2f} s "
                          f"({rows[-1]['ratio']:.3f}), rel std {ms['rel_std']:.2e} (standard "
                          f"{std['rel_std']:.2e}), periods {ms['periods']}", flush=True)
    return rows


def uploads(count: int) -> dict:
    opts = MultisineOptions()
    ms = minimise_crest_factor(odd_multisine(100.0, 14990.0, opts.f0_hz, seed=opts.seed))
    wave = ms.samples(int(round(opts.arb_rate_sa_s / opts.f0_hz)))
    times = {"ascii": [], "binary": []}
    with tempfile.TemporaryDirectory() as d:
        with simulated_session(Path(d) / "rig", preset="tungsten", fast=True, seed=0,
                               timing="realistic") as (sim, _, rig):
            gen = rig.shaker.generator
            for _ in range(count):
                for kind in times:
                    t_wall, t_sim = time.perf_counter(), sim.clock.now()
                    gen.load_arbitrary("EFFMS", wave, binary=kind == "binary")
                    times[kind].append((time.perf_counter() - t_wall, sim.clock.now() - t_sim))
            assert np.allclose(sim.generator.arbs["EFFMS"], np.round(wave * 32767) / 32767)
    return {"points": int(wave.size), **{k: np.array(v).tolist() for k, v in times.items()}}


def report(rows, up, command: str) -> str:
    today = datetime.date.today().isoformat()
    lines = ["# Multisine mode", "",
             f"Reading of {today}, written by `{command}` (bench/multisine_bench.py); machine: "
             f"{platform.machine()}, CPython {platform.python_version()}, 2 cores shared with "
             "other work (wall times indicative). Time = instrument clock (virtual s); the "
             "multisine is asked for the standard run's std(|omega*|)/|omega*| "
             "(MultisineOptions.target_rel_std) and the error is against the plant's exact "
             "omega* (on the softening plant: its small-amplitude pole).", "",
             "| plant | seed | mode | softening | sweep time (s) | time / standard | "
             "std(|w*|)/|w*| | standard's reached | error / std | periods | clock offset found "
             "(ppm) | drawn (ppm) | flagged bands | D/N per band |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["mode"] == "standard":
            lines.append(f"| {r['plant']} | {r['seed']} | standard | | {r['sweep_s']:.1f} | 1 | "
                         f"{r['rel_std']:.2e} | | {r['z']:+.2f} | | | | | |")
            continue
        lines.append(
            f"| {r['plant']} | {r['seed']} | multisine | {r['softening']:g} | {r['sweep_s']:.2f} "
            f"| {r['ratio']:.3f} | {r['rel_std']:.2e} | {'yes' if r['reached'] else 'no'} | "
            f"{r['z']:+.2f} | {r['periods']} | {r['clock_error'] * 1e6:.5f} +- "
            f"{r['clock_error_std'] * 1e6:.5f} | {r['clock_error_true'] * 1e6:.5f} | "
            f"{len(r['flagged_bands'])} of {len(r['distortion_to_noise'])} | "
            f"{r['distortion_to_noise']} |")
    linear = [r for r in rows if r["mode"] == "multisine" and not r["softening"]]
    soft = [r for r in rows if r["mode"] == "multisine" and r["softening"]]
    ratio = [r["ratio"] for r in linear]
    lines += ["", f"- linear plant: multisine time / standard time median {np.median(ratio):.3f}, "
              f"max {np.max(ratio):.3f} (target <= 0.1); standard's uncertainty reached in "
              f"{sum(r['reached'] for r in linear)} of {len(linear)}; |error| within 1 std in "
              f"{sum(abs(r['z']) <= 1 for r in linear)} of {len(linear)}, within 2 in "
              f"{sum(abs(r['z']) <= 2 for r in linear)}; bands flagged (false: no distortion) "
              f"{sum(len(r['flagged_bands']) for r in linear)} of "
              f"{sum(len(r['distortion_to_noise']) for r in linear)}; clock offset found within "
              f"3 std of the drawn one in "
              f"{sum(abs(r['clock_error'] - r['clock_error_true']) <= 3 * r['clock_error_std'] for r in linear)}"
              f" of {len(linear)}",
              f"- softening plant: bands flagged {sum(len(r['flagged_bands']) for r in soft)} of "
              f"{sum(len(r['distortion_to_noise']) for r in soft)}"]
    a, b = np.array(up["ascii"]), np.array(up["binary"])
    lines += ["", f"Upload of the {up['points']}-point waveform (driver `load_arbitrary` and its "
              f"error check, {len(a)} of each, alternating): ASCII median "
              f"{np.median(a[:, 0]) * 1e3:.0f} ms wall, {np.median(a[:, 1]) * 1e3:.1f} ms "
              f"instrument clock; binary block median {np.median(b[:, 0]) * 1e3:.0f} ms wall, "
              f"{np.median(b[:, 1]) * 1e3:.1f} ms instrument clock (wall ASCII / binary "
              f"{np.median(a[:, 0]) / np.median(b[:, 0]):.1f}). The instrument clock counts the "
              "bytes at the timing profile's 4 MB/s and the round trips; the 33500B's own time to "
              "parse 20000 ASCII numbers is not modelled (no figure at hand): measure it on the rig."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", nargs="+", default=["tungsten", "glass", "steel"])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--uploads", type=int, default=5)
    args = parser.parse_args()
    command = (f"python -m bench.multisine_bench --plants {' '.join(args.plants)} "
               f"--repeats {args.repeats} --uploads {args.uploads}")
    up = uploads(args.uploads)
    rows = modes(args.plants, args.repeats)
    (OUT / "multisine_results.json").write_text(json.dumps({"rows": rows, "uploads": up},
                                                           indent=1, default=float))
    (OUT / "multisine.md").write_text(report(rows, up, command))
    print((OUT / "multisine.md").read_text())


if __name__ == "__main__":
    main()

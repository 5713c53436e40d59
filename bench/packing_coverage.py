"""Coverage of the analysis' stated uncertainty on packing ensembles, run as tasks on Dask.

Cases: packings (N grains, several seeds) x stresses x noise levels x noise seeds; each case
(``simulators.plant.packing.ensemble.coverage_case``) fits a noisy M(f) of the packing's
Krylov model on the standard 1490-point grid and scores omega* (and the secondary poles with
|A| >= 0.1 |A*|, against the nearest exact mode) in units of the stated std. Results are
gathered into one table: the fraction of errors (Re and Im separately) within 1, 2 and 3
stated std, and rms(error) / rms(std). Writes the "coverage" section of
``docs/bench/packing.md`` and ``docs/bench/packing_coverage.json``.

Run: ``python -m bench.packing_coverage [--scheduler ADDRESS] [--grains 100] [--seeds 6]``.
Without ``--scheduler`` a LocalCluster of 2 single-threaded worker processes runs the tasks
and is closed at the end; the whole run is bounded by ``--timeout-s``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import itertools
import json
import pathlib
import time

import numpy as np
from dask.distributed import Client, LocalCluster, wait

from bench.packing_bench import DOCS, _write_section
from effmass.simulators.plant.packing.ensemble import coverage_case


def _coverage(scored) -> dict:
    if not scored:
        return {"n": 0}
    errors = np.array([[s["re_error"], s["im_error"]] for s in scored]).ravel()
    stds = np.array([[s["re_std"], s["im_std"]] for s in scored]).ravel()
    ok = np.isfinite(stds) & (stds > 0)
    z = np.abs(errors[ok] / stds[ok])
    return {"n": int(z.size), "within_1": float(np.mean(z <= 1)), "within_2": float(np.mean(z <= 2)),
            "within_3": float(np.mean(z <= 3)), "max_z": float(z.max()),
            "rms_error_over_rms_std": float(np.sqrt(np.mean(errors[ok] ** 2)) / np.sqrt(np.mean(stds[ok] ** 2))),
            "no_std": int((~ok).sum())}


def run(args) -> dict:
    cases = list(itertools.product(range(args.seeds), args.stresses, args.noise, range(args.noise_seeds)))
    cluster = None
    started = time.perf_counter()
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        futures = [client.submit(coverage_case, args.grains, args.material, seed, stress, noise, nseed,
                                 args.cache, pure=False)
                   for seed, stress, noise, nseed in cases]
        done, not_done = wait(futures, timeout=args.timeout_s)
        for f in not_done:
            f.cancel()
        results = [f.result() for f in futures if f in done and f.status == "finished"]
        task_errors = [str(f.exception()) for f in futures if f in done and f.status == "error"]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return summarise(args, cases, results, task_errors, time.perf_counter() - started)


def summarise(args, cases, results, task_errors, elapsed_s) -> dict:
    """The table's numbers from the gathered case results."""
    fits = [r for r in results if "star" in r]
    by_noise = {}
    for noise in args.noise:
        rows = [r for r in fits if r["noise_rel"] == noise]
        by_noise[str(noise)] = {"star": _coverage([r["star"] for r in rows]),
                                "secondary": _coverage([s for r in rows for s in r["secondary"]])}
    return {"cases": len(cases), "finished": len(results), "failed_fits": [r for r in results if "error" in r],
            "task_errors": task_errors, "unfinished": len(cases) - len(results) - len(task_errors),
            "elapsed_s": elapsed_s, "grains": args.grains, "material": args.material,
            "seeds": args.seeds, "stresses": args.stresses, "noise": args.noise, "noise_seeds": args.noise_seeds,
            "identified": float(np.mean([r["star_identified"] for r in fits])) if fits else None,
            "identified_star": _coverage([r["star"] for r in fits if r["star_identified"]]),
            "all": {"star": _coverage([r["star"] for r in fits]),
                    "secondary": _coverage([s for r in fits for s in r["secondary"]])},
            "by_noise": by_noise, "results": results}


def markdown(s: dict) -> str:
    lines = ["## Coverage of the stated std on packing ensembles (Dask)", "",
             f"Command: `python -m bench.packing_coverage --grains {s['grains']} --seeds {s['seeds']}` "
             f"({s['material']}, N = {s['grains']}, {s['seeds']} packings x stresses "
             f"{', '.join(f'{x / 1e3:g} kPa' for x in s['stresses'])} x noise {s['noise']} x {s['noise_seeds']} "
             f"noise seeds = {s['cases']} cases on a 2-worker LocalCluster, {s['elapsed_s']:.0f} s; "
             f"{s['finished']} finished, {len(s['failed_fits'])} fits refused, {len(s['task_errors'])} task errors, "
             f"{s['unfinished']} not finished in time).", "",
             "Errors of Re and Im counted separately, in units of the analysis' stated std. Target: >= 90 % "
             "within 2, >= 99 % within 3, rms error / rms std between 0.5 and 1.", "",
             "| noise | poles | n | within 1 | within 2 | within 3 | max |err|/std | rms err / rms std |",
             "|---|---|---|---|---|---|---|---|"]
    groups = [("all", s["all"])] + list(s["by_noise"].items())
    for name, group in groups:
        for kind in ("star", "secondary"):
            c = group[kind]
            if not c["n"]:
                lines.append(f"| {name} | {kind} | 0 | | | | | |")
                continue
            lines.append(f"| {name} | {kind} | {c['n']} | {c['within_1']:.2f} | {c['within_2']:.2f} "
                         f"| {c['within_3']:.3f} | {c['max_z']:.1f} | {c['rms_error_over_rms_std']:.2f} |")
    c = s["identified_star"]
    if c["n"]:
        lines += ["", f"The fit took the same mode as the simulator's omega* (same rule, exact modes) in "
                  f"{s['identified'] * 100:.0f} % of the fits; on those alone omega* is within 1/2/3 std in "
                  f"{c['within_1']:.2f}/{c['within_2']:.2f}/{c['within_3']:.3f} (max {c['max_z']:.1f} std, "
                  f"rms err / rms std {c['rms_error_over_rms_std']:.2f})."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    parser.add_argument("--grains", type=int, default=100)
    parser.add_argument("--material", default="tungsten")
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--stresses", type=float, nargs="+", default=[44.8e3, 400e3])
    parser.add_argument("--noise", type=float, nargs="+", default=[1e-4, 1e-3, 3e-3])
    parser.add_argument("--noise-seeds", type=int, default=2)
    parser.add_argument("--cache", default=None, help="packing cache folder (default: the user cache)")
    parser.add_argument("--timeout-s", type=float, default=1500.0)
    parser.add_argument("--render", action="store_true",
                        help="only rewrite the table from docs/bench/packing_coverage.json")
    args = parser.parse_args(argv)
    if args.render:
        old = json.loads((pathlib.Path(DOCS) / "packing_coverage.json").read_text())
        for key in ("grains", "material", "seeds", "stresses", "noise", "noise_seeds"):
            setattr(args, key.replace("-", "_"), old[key])
        s = summarise(args, [None] * old["cases"], old["results"], old["task_errors"], old["elapsed_s"])
    else:
        s = run(args)
    out = pathlib.Path(DOCS)
    (out / "packing_coverage.json").write_text(json.dumps(s, indent=1) + "\n")
    _write_section("coverage", markdown(s))


if __name__ == "__main__":
    main()

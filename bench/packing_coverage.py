"""Coverage of the analysis' stated uncertainty on packing ensembles, run as tasks on Dask.

Three sets of cases, each packings (N grains, several structure seeds) x stresses x noise
levels x noise seeds: the *training* set, on which the analysis' constants for packings were
chosen (``analysis.poles.RIVAL_SHARE``, ``MIX_FULL_SHARE``, ``ENVELOPE_STD``,
``analysis.result.BROAD_RATIO``; docs/bench/packing.md), a *test* set of other packings and
other noise draws (seen while the estimator was changed, so not independent of it), and a
*holdout* set of further packings and draws, run only for the verdict. Each set is fitted
with the default method as it stands and with ``proportional_damping`` (the sample's damping
proportional to its stiffness, as in the packings). Each case
(``simulators.plant.packing.ensemble.coverage_case``) fits a noisy M(f) of the packing's
Krylov model on the standard 1490-point grid and scores omega* against the simulator's omega*
(the analysis' own rule on the exact modes: the largest residue among the resonant modes at
the main peak), and the secondary poles (|A| >= 0.1 |A*|) against the nearest exact mode, in
units of the stated std. Results are gathered into one table per set: the fraction of errors
(Re and Im pooled) within 1, 2 and 3 stated std with its binomial std (counted over cases: the
Re and Im errors of one fit are not independent; a case whose fit was refused counts as a
miss, strict scoring), rms(error) / rms(std) over the fits, how often the fit's
omega* is the simulator's mode, and the stated std against the Cramer-Rao bound. Writes the
"coverage" section of ``docs/bench/packing.md`` and ``docs/bench/packing_coverage.json`` at
N = 100; at any other N its own, "coverage-N" and ``packing_coverage_N.json``, so one size's
table does not replace another's.

A second scoring of omega* (``--rescore``, also done after each run) measures what the fit
tracks where the simulator's mode has near-degenerate neighbours: the same fitted omega* and
stated std scored against the first moment of omega*'s cluster of exact modes
(``cluster_centroid``), with the cluster's spread in stated std; from the stored json and the
cached packings (the exact modes are recomputed, nothing is refitted), into the json's
``"centroid"`` and the section "coverage[-N]-centroid". A diagnostic of the fit, not a truth
the analysis is held to.

Run: ``python -m bench.packing_coverage [--scheduler ADDRESS] [--grains 100] [--rescore]``.
Without ``--scheduler`` a LocalCluster of 2 single-threaded worker processes runs the tasks
and is closed at the end; the whole run is bounded by ``--timeout-s``. Each packing's stresses
are prepared first, one task per packing, and its cases wait for it (two workers taking two
cases of a new packing at once would both compress it).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import datetime
import itertools
import json
import pathlib
import sys
import time

import numpy as np
from dask.distributed import Client, LocalCluster, wait

from bench.packing_bench import DOCS, _write_section
from effmass.simulators.plant.packing.cache import PackingCache
from effmass.simulators.plant.packing.ensemble import coverage_case
from effmass.simulators.plant.packing.geometry import PackingSpec
from effmass.simulators.plant.packing.sample import PackingSample

SETS = ("train", "test", "holdout")
VARIANTS = {"default": {}, "proportional damping": {"proportional_damping": True},
            "hidden modes": {"hidden_modes": True},
            "proportional damping, hidden modes": {"proportional_damping": True, "hidden_modes": True}}
"""Fit options of each variant of the analysis (``analysis.poles.DEFAULTS``)."""
FIRST_VARIANTS = ("default", "proportional damping")   # what a run fits unless --variants says
FIRST_TABLE_GRAINS = 100      # the size whose table is the "coverage" section (the first one made)
LISTED_MISSES = 8             # omega*'s misses beyond 3 std listed per set in the docs (all in the json)
CLUSTER_SHARE = 0.1           # exact modes near omega* holding this share of its residue join its cluster
SPREAD_PERCENTILE = 90        # the cluster's spread is reported by its median and this percentile


def outputs(grains: int, tag: str | None = None) -> tuple[str, str]:
    """The docs section and json file name of the table at ``grains`` grains (``tag``: of a
    run of other variants, kept beside that size's first table)."""
    if grains == FIRST_TABLE_GRAINS and tag is None:
        return "coverage", "packing_coverage.json"
    suffix = f"{grains}" if tag is None else f"{grains}-{tag}"
    return f"coverage-{suffix}", f"packing_coverage_{suffix.replace('-', '_')}.json"


def prepare_packing(n_grains, material, seed, stresses, cache_folder) -> int:
    """Compress one packing to every stress into the cache (the cases then load it)."""
    sample = PackingSample(PackingSpec(n_grains, material, seed=seed), cache=PackingCache(cache_folder))
    for stress in sorted(stresses):
        sample.packing(stress)
    return seed


def case_after(prepared, *args):
    """``coverage_case(*args)`` once its packing is ``prepared`` (a future's result)."""
    return coverage_case(*args)


def _coverage(scored, n_fits=None, misses=0) -> dict:
    """Coverage of ``scored`` errors; ``misses`` refused fits count as errors beyond any std."""
    if not scored and not misses:
        return {"n": 0}
    errors = np.array([[s["re_error"], s["im_error"]] for s in scored]).ravel()
    stds = np.array([[s["re_std"], s["im_std"]] for s in scored]).ravel()
    ok = np.isfinite(stds) & (stds > 0)
    z = np.abs(errors[ok] / stds[ok])
    n_fits = (len(scored) if n_fits is None else n_fits) + misses
    out = {"n": int(z.size), "fits": n_fits, "misses": misses, "max_z": float(z.max(initial=0.0)), "no_std": int((~ok).sum()),
           "rms_error_over_rms_std": float(np.sqrt(np.mean(errors[ok] ** 2)) / np.sqrt(np.mean(stds[ok] ** 2)))
           if z.size else None}
    for k in (1, 2, 3):
        p = float(np.sum(z <= k)) / (z.size + 2 * misses)
        out[f"within_{k}"] = p
        out[f"within_{k}_std"] = float(np.sqrt(max(p * (1 - p), 1.0 / n_fits) / n_fits))
    return out


def _against_bound(fits) -> dict:
    """Median stated std and |error| over the Cramer-Rao bound of omega* alone free, on the
    identified fits, and how many bounds with the comparable modes free were singular."""
    rows = [r for r in fits if r["star_identified"] and r["crb_star_alone"]]
    singular = sum(r["crb_star"] is None for r in fits)
    if not rows:
        return {"n": 0, "singular_with_neighbours_free": singular}
    std = [np.hypot(r["star"]["re_std"], r["star"]["im_std"]) / np.hypot(*r["crb_star_alone"].values()) for r in rows]
    err = [np.hypot(r["star"]["re_error"], r["star"]["im_error"]) / np.hypot(*r["crb_star_alone"].values())
           for r in rows]
    return {"n": len(rows), "median_std_over_crb": float(np.median(std)), "median_error_over_crb": float(np.median(err)),
            "singular_with_neighbours_free": singular, "cases": len(fits)}


def _cases(seeds, stresses, noise, noise_seeds):
    return list(itertools.product(seeds, stresses, noise, noise_seeds))


def run(args) -> dict:
    variants = {name: VARIANTS[name] for name in args.variants}
    sets = {name: _cases(getattr(args, f"{name}_seeds"), args.stresses, args.noise, getattr(args, f"{name}_noise_seeds"))
            for name in SETS}
    cluster = None
    started = time.perf_counter()
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address="127.0.0.1:0")
        client = Client(cluster)
    try:
        seeds = sorted({case[0] for cases in sets.values() for case in cases})
        packings = {seed: client.submit(prepare_packing, args.grains, args.material, seed, args.stresses, args.cache,
                                        pure=False) for seed in seeds}
        futures = {(name, variant): [client.submit(case_after, packings[seed], args.grains, args.material, seed,
                                                   stress, noise, nseed, args.cache, options, pure=False)
                                     for seed, stress, noise, nseed in cases]
                   for name, cases in sets.items() for variant, options in variants.items()}
        everything = [f for fs in futures.values() for f in fs]
        done, _ = wait(everything, timeout=args.timeout_s)
        for f in everything:
            if f not in done:
                f.cancel()
        gathered = {name: ([f.result() for f in fs if f in done and f.status == "finished"],
                           [str(f.exception()) for f in fs if f in done and f.status == "error"])
                    for name, fs in futures.items()}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    elapsed = time.perf_counter() - started
    return {"elapsed_s": elapsed, "command": args.command, "tag": args.tag, "grains": args.grains, "material": args.material, "stresses": args.stresses,
            "noise": args.noise, "variants": variants,
            "sets": {f"{name}/{variant}": summarise(sets[name], *gathered[name, variant], {
                "set": name, "variant": variant, "seeds": getattr(args, f"{name}_seeds"),
                "noise_seeds": getattr(args, f"{name}_noise_seeds")})
                for name in SETS for variant in variants}}


def _group(rows, refused) -> dict:
    """Coverage of omega* and of the secondaries over the fits ``rows`` and the ``refused`` ones."""
    return {"star": _coverage([r["star"] for r in rows], misses=len(refused)),
            "secondary": _coverage([s for r in rows for s in r["secondary"]], len(rows)),
            "identified": float(np.mean([r["star_identified"] for r in rows])) if rows else None}


def _z(scored) -> float:
    return max(abs(scored["re_error"] / scored["re_std"]), abs(scored["im_error"] / scored["im_std"]))


def summarise(cases, results, task_errors, spec) -> dict:
    """The table's numbers of one set from its gathered case results."""
    fits = [r for r in results if "star" in r]
    refused = [r for r in results if "error" in r]
    by = {key: {str(value): _group([r for r in fits if r[key] == value], [r for r in refused if r[key] == value])
                for value in sorted({r[key] for r in results})}
          for key in ("noise_rel", "stress_pa")}
    return {**spec, "cases": len(cases), "finished": len(results), "failed_fits": refused,
            "task_errors": task_errors, "unfinished": len(cases) - len(results) - len(task_errors),
            "identified": float(np.mean([r["star_identified"] for r in fits])) if fits else None,
            "identified_star": _coverage([r["star"] for r in fits if r["star_identified"]]),
            "all": {"star": _coverage([r["star"] for r in fits], misses=len(refused)),
                    "secondary": _coverage([s for r in fits for s in r["secondary"]], len(fits))},
            "bound": _against_bound(fits), "by_noise": by["noise_rel"], "by_stress": by["stress_pa"],
            "star_misses": sorted(([r["seed"], r["stress_pa"], r["noise_rel"], r["noise_seed"], r["star"]]
                                   for r in fits if _z(r["star"]) > 3), key=lambda m: -_z(m[-1])),
            "results": results}


def _cell(c, k):
    return f"{c[f'within_{k}']:.2f} ± {c[f'within_{k}_std']:.2f}"


def markdown(s: dict) -> str:
    command = s.get("command", f"python -m bench.packing_coverage --grains {s['grains']}")
    title = "## Coverage of the stated std on packing ensembles (Dask)"
    if s["grains"] != FIRST_TABLE_GRAINS or s.get("tag"):
        title += f", N = {s['grains']}"
    if s.get("tag"):
        title += f" ({', '.join(s['variants'])})"
    lines = [title, "",
             f"Command: `{command}` ({s['material']}, N = {s['grains']}, "
             f"stresses {', '.join(f'{x / 1e3:g} kPa' for x in s['stresses'])}, noise {s['noise']} of max |M|, "
             f"on a 2-worker LocalCluster, {s['elapsed_s']:.0f} s; each set fitted with the fit options "
             + ", ".join(f"{name} {options or '(the default method)'}"
                         for name, options in s.get("variants", {v: VARIANTS[v] for v in FIRST_VARIANTS}).items())
             + ").", ""]
    for key, t in s["sets"].items():
        lines += [f"**{key}**: packing seeds {t['seeds']}, noise seeds {t['noise_seeds']}: {t['cases']} cases, "
                  f"{t['finished']} finished, {len(t['failed_fits'])} fits refused (no resonance vouched for), "
                  f"{len(t['task_errors'])} task errors, {t['unfinished']} not finished in time.", ""]
    lines += ["Errors of Re and Im pooled, in units of the analysis' stated std, over all cases: a refused fit "
              "counts as a miss (strict scoring); ± is the binomial std of the fraction over the cases (n). A "
              "Gaussian error gives 0.68 / 0.95 / 0.997. Targets: >= 0.90 within 2, >= 0.99 within 3, std no more "
              "than 2x the rms error (rms err / rms std >= 0.5, over the fits).", "",
              "| set | variant | cases | poles | n | within 1 | within 2 | within 3 | max |err|/std "
              "| rms err / rms std | fit's omega* is the simulator's mode |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in s["sets"].values():
        groups = ([("all", t["all"], t["identified"])]
                  + [(f"noise {k}", v, v["identified"]) for k, v in t["by_noise"].items()]
                  + [(f"{float(k) / 1e3:g} kPa", v, v["identified"]) for k, v in t.get("by_stress", {}).items()])
        for noise, group, identified in groups:
            for kind in ("star", "secondary"):
                c = group[kind]
                ident = f"{identified:.0%}" if kind == "star" and identified is not None else ""
                head = f"| {t['set']} | {t['variant']} | {noise} | {kind} |"
                if not c.get("fits"):
                    lines.append(f"{head} 0 | | | | | | {ident} |")
                    continue
                rms = c["rms_error_over_rms_std"]
                lines.append(f"{head} {c['fits']} | {_cell(c, 1)} | {_cell(c, 2)} | "
                             f"{_cell(c, 3)} | {c['max_z']:.1f} | {'-' if rms is None else f'{rms:.2f}'} | {ident} |")
    lines.append("")
    for key, t in s["sets"].items():
        c, b = t["identified_star"], t["bound"]
        if c["n"]:
            lines.append(f"- {key}: on the {c['fits']} fits whose omega* is the simulator's mode, omega* is within "
                         f"1/2/3 std in {_cell(c, 1)} / {_cell(c, 2)} / {_cell(c, 3)} (max {c['max_z']:.1f} std, "
                         f"rms err / rms std {c['rms_error_over_rms_std']:.2f}).")
        if b["n"]:
            lines.append(f"- {key}: Cramér–Rao bound of omega* (|std| of Re and Im, exact modes): with the modes "
                         f"holding a tenth of its residue or more free, singular in {b['singular_with_neighbours_free']} "
                         f"of {b['cases']} cases (modes closer than the data separate); with omega* alone free (the "
                         f"floor), the stated std is {b['median_std_over_crb']:.3g} times it and the error "
                         f"{b['median_error_over_crb']:.3g} times it (medians over the {b['n']} identified fits).")
    for key, t in s["sets"].items():
        if t.get("star_misses"):
            misses = t["star_misses"]
            lines.append(f"- {key}: omega* beyond 3 std in {len(misses)} fits; the worst "
                         f"{min(len(misses), LISTED_MISSES)} (packing seed, stress, noise, noise seed: error Re, Im / "
                         "std Re, Im, rad/s; all in the json): " + "; ".join(
                             f"{seed}, {stress / 1e3:g} kPa, {noise:g}, {nseed}: {m['re_error']:+.1f}, "
                             f"{m['im_error']:+.1f} / {m['re_std']:.1f}, {m['im_std']:.1f}"
                             for seed, stress, noise, nseed, m in misses[:LISTED_MISSES]) + ".")
    return "\n".join(lines) + "\n"


def cluster_centroid(poles, residues, star) -> tuple[complex, int]:
    """The first moment of omega*'s cluster of exact modes, rad/s, and how many modes it holds.

    The cluster: the resonant modes (``Re >= 2 |Im|``, the analysis' rule) with
    ``|Re p_n - Re p*| <= |Im p*|`` and ``|A_n| >= CLUSTER_SHARE |A*|``, omega* (``star``, one
    of ``poles``) included. Its centroid ``sum A_n p_n / sum A_n`` (complex residues) is the
    pole of the one-pole model that matches the cluster's first two moments far from it:
    ``sum A_n / (w - p_n) = S / w + S p_c / w^2 + O(w^-3)`` with ``S = sum A_n``, which is what
    a fit that cannot separate the modes is left to find. A lone mode's centroid is itself.
    """
    poles, residues = np.asarray(poles, dtype=complex), np.asarray(residues, dtype=complex)
    i = int(np.argmin(np.abs(poles - star)))
    member = ((poles.real >= 2.0 * np.abs(poles.imag)) & (np.abs(poles.real - poles[i].real) <= abs(poles[i].imag))
              & (np.abs(residues) >= CLUSTER_SHARE * abs(residues[i])))
    member[i] = True
    return complex(np.sum(residues[member] * poles[member]) / np.sum(residues[member])), int(member.sum())


def star_clusters(s: dict, cache_folder=None) -> dict:
    """``{(seed, stress): (p*, p_c, modes)}`` over the cases of ``s`` (a run's json), from the
    packings' exact modes (cached packings load in a fraction of a second each; a missing one
    is compressed, deterministically)."""
    keys = sorted({(r["seed"], r["stress_pa"]) for t in s["sets"].values() for r in t["results"]})
    clusters = {}
    for seed, group in itertools.groupby(keys, key=lambda k: k[0]):
        sample = PackingSample(PackingSpec(s["grains"], s["material"], seed=seed), cache=PackingCache(cache_folder))
        for _, stress in group:
            star = sample.omega_star(stress)
            clusters[seed, stress] = (star, *cluster_centroid(*sample.exact_poles_residues(stress), star))
    return clusters


def _against_centroid(star: dict, cluster) -> dict:
    """The fit's omega* (the simulator's p* plus its error) scored against the centroid p_c."""
    shift = cluster[0] - cluster[1]
    return {**star, "re_error": star["re_error"] + shift.real, "im_error": star["im_error"] + shift.imag}


def _centroid_group(rows, refused, clusters) -> dict:
    """omega* against p* and against p_c over the fits ``rows`` (``refused`` ones count as misses),
    the share of cases whose cluster holds more than one mode, and |p_c - p*| / |std|."""
    cases = [clusters[r["seed"], r["stress_pa"]] for r in [*rows, *refused]]
    spread = np.array([abs(c[1] - c[0]) / np.hypot(r["star"]["re_std"], r["star"]["im_std"])
                       for r, c in zip(rows, cases)])
    spread = spread[np.isfinite(spread)]
    moved = [_against_centroid(r["star"], c) for r, c in zip(rows, cases)]
    # The misses against p* whose cluster holds several modes, and what is left of their error.
    clustered = [(r["star"], m) for r, m, c in zip(rows, moved, cases) if _z(r["star"]) > 3 and c[2] > 1]
    left = [np.hypot(m["re_error"], m["im_error"]) / np.hypot(e["re_error"], e["im_error"]) for e, m in clustered]
    return {"exact": _coverage([r["star"] for r in rows], misses=len(refused)),
            "centroid": _coverage(moved, misses=len(refused)),
            "multi_mode": float(np.mean([c[2] > 1 for c in cases])) if cases else None,
            "spread_median": float(np.median(spread)) if spread.size else None,
            "spread_high": float(np.percentile(spread, SPREAD_PERCENTILE)) if spread.size else None,
            "misses": sum(_z(r["star"]) > 3 for r in rows), "clustered_misses": len(clustered),
            "clustered_misses_within_3": sum(_z(m) <= 3 for _, m in clustered),
            "clustered_error_left_median": float(np.median(left)) if left else None}


def centroid_scoring(s: dict, clusters: dict, command: str) -> dict:
    """The json's ``"centroid"``: per set, omega* scored against p* and p_c, overall and by stress."""
    sets = {}
    for key, t in s["sets"].items():
        fits = [r for r in t["results"] if "star" in r]
        refused = [r for r in t["results"] if "error" in r]
        sets[key] = {"all": _centroid_group(fits, refused, clusters),
                     "by_stress": {str(x): _centroid_group([r for r in fits if r["stress_pa"] == x],
                                                           [r for r in refused if r["stress_pa"] == x], clusters)
                                   for x in sorted({r["stress_pa"] for r in t["results"]})}}
    return {"command": command, "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
            "share": CLUSTER_SHARE, "sets": sets,
            "clusters": [[seed, stress, star.real, star.imag, centroid.real, centroid.imag, modes]
                         for (seed, stress), (star, centroid, modes) in sorted(clusters.items())]}


def _triple(c) -> str:
    if not c.get("fits"):
        return "| | |"
    return (f"{c['within_1']:.2f} / {c['within_2']:.2f} / {c['within_3']:.2f} | {c['max_z']:.1f} | "
            f"{c['rms_error_over_rms_std']:.2f}")


def centroid_markdown(s: dict) -> str:
    """The section "coverage[-N]-centroid" from the json's ``"centroid"``."""
    c = s["centroid"]
    lines = [f"## Coverage at N = {s['grains']}: omega* scored against its cluster's centroid (a diagnostic)", "",
             f"Command: `{c['command']}` ({c['date']}; rescored from `docs/bench/{outputs(s['grains'], s.get('tag'))[1]}` "
             f"and the cached packings, exact modes recomputed, nothing refitted; the fits are those of section "
             f"{outputs(s['grains'], s.get('tag'))[0]}).", "",
             f"The cluster of the simulator's omega* = p*: the resonant exact modes with |Re p_n − Re p*| ≤ γ = "
             f"|Im p*| holding ≥ {c['share']:g} of |A*| (p* included); its centroid p_c = Σ A_n p_n / Σ A_n "
             "(complex residues) is the one pole matching the cluster's first two moments far from it. The fit's "
             "omega* (p* + its error) is scored against p* (as in section coverage) and against p_c with the same "
             "stated std: Re and Im pooled, strict scoring. Spread: |p_c − p*| / |std| (|std| = hypot of the std of "
             f"Re and Im), median and {SPREAD_PERCENTILE}th percentile; clustered: the share of cases whose cluster "
             "holds more than one mode. This says what the fit measures where modes lie closer than the data "
             "separate; it is not the issue's target, which stays scored against p*.", "",
             "| set | variant | cases | n | clustered | spread median | spread p"
             f"{SPREAD_PERCENTILE} | vs p*: within 1 / 2 / 3 | max | rms err / rms std "
             "| vs p_c: within 1 / 2 / 3 | max | rms err / rms std |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, t in c["sets"].items():
        name, variant = key.split("/")
        groups = [("all", t["all"])] + [(f"{float(k) / 1e3:g} kPa", v) for k, v in t["by_stress"].items()]
        for label, g in groups:
            if not g["exact"].get("fits"):
                continue
            lines.append(f"| {name} | {variant} | {label} | {g['exact']['fits']} | {g['multi_mode']:.2f} | "
                         f"{g['spread_median']:.2f} | {g['spread_high']:.1f} | {_triple(g['exact'])} | "
                         f"{_triple(g['centroid'])} |")
    lines.append("")
    for key, t in c["sets"].items():
        g = t["all"]
        if g["clustered_misses"]:
            lines.append(f"- {key}: of the {g['misses']} fits beyond 3 std of p*, {g['clustered_misses']} have a "
                         f"cluster of several modes; p_c leaves a median {g['clustered_error_left_median']:.2f} of "
                         f"their error |fit − p*| as |fit − p_c|, and {g['clustered_misses_within_3']} of them are "
                         f"within 3 std of p_c; the other {g['misses'] - g['clustered_misses']} (a lone mode by this "
                         "rule) score the same against both.")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    parser.add_argument("--grains", type=int, default=100)
    parser.add_argument("--material", default="tungsten")
    parser.add_argument("--train-seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4, 5])
    parser.add_argument("--train-noise-seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--test-seeds", type=int, nargs="+", default=list(range(10, 18)))
    parser.add_argument("--test-noise-seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--holdout-seeds", type=int, nargs="+", default=list(range(20, 28)))
    parser.add_argument("--holdout-noise-seeds", type=int, nargs="+", default=[3, 4])
    parser.add_argument("--stresses", type=float, nargs="+", default=[44.8e3, 400e3])
    parser.add_argument("--noise", type=float, nargs="+", default=[1e-4, 1e-3, 3e-3])
    parser.add_argument("--cache", default=None, help="packing cache folder (default: the user cache)")
    parser.add_argument("--timeout-s", type=float, default=3600.0)
    parser.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(FIRST_VARIANTS),
                        help="the analysis variants fitted (default: %(default)s)")
    parser.add_argument("--tag", default=None,
                        help="name of this run's own section and json (a run of other variants)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--render", action="store_true",
                      help="only rewrite the tables from docs/bench/packing_coverage[_N].json")
    mode.add_argument("--rescore", action="store_true",
                      help="only score the stored fits against omega*'s cluster centroid (no refitting)")
    args = parser.parse_args(argv)
    args.command = " ".join(["python -m bench.packing_coverage", *(sys.argv[1:] if argv is None else argv)])
    section, name = outputs(args.grains, args.tag)
    path = pathlib.Path(DOCS) / name
    if args.render or args.rescore:
        s = json.loads(path.read_text())
    else:
        s = run(args)
    if not args.render:
        s["centroid"] = centroid_scoring(s, star_clusters(s, args.cache), args.command)
        path.write_text(json.dumps(s, indent=1) + "\n")
    _write_section(section, markdown(s))
    if "centroid" in s:
        _write_section(f"{section}-centroid", centroid_markdown(s))


if __name__ == "__main__":
    main()

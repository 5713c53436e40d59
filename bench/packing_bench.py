"""Benchmark of the packing simulator against N, and a stress series through the simulated rig.

``sizes``: for N grains of tungsten (default 200, 1000, 3000), in one run: the first
compression at 40 kPa (precompaction, FIRE, Newton), one stress step of an 8-stress series
(40 -> 82.6 kPa: FIRE, Newton), assembling K, the Krylov model (steps, time), M(omega) on the
standard 1490-point grid from it, one direct sparse solve (the oracle), the band modes by
ARPACK (N <= 200 only), and the main mode |f*| at 44.8 kPa and 6.39 MPa. Each figure is one
timing in one run (the machine is shared: compare within a run); nothing is cached, so the
first compression is always timed. Writes ``docs/bench/packing.md`` (section
"sizes") and ``docs/bench/packing_sizes.json``.

``series``: ``effmass demo --sample packing:tungsten:<grains> --stresses 8`` (8 stresses
44.8 kPa - 6.39 MPa through the simulated rig, analysis at the end), then the analysed omega*
per run against the truth sidecars and the analysed Omega' against the exact one, with what
limits each omega* (the fit's order, the exact modes next to it, the resolution floor);
``--demo DIR`` scores the folder of an earlier demo instead. Writes the section "series" and
``docs/bench/packing_series.json`` (tungsten; another ``--material``: "series-<material>" and
``packing_series_<material>.json``).

``presets``: for each material preset (tungsten, glass, steel) at N grains (default 1000), the
main mode omega* (the truth sidecar's, ``PackingSample.omega_star``) at the series' first and
last stress (44.8 kPa, 6.39 MPa), the half-maximum interval of its peak in the standard band,
and the pole-model preset's |f*| there: where the effective modulus puts the series in the
0.1-15 kHz band (docs/packing.md, "Effective modulus"). Writes the section "presets" and
``docs/bench/packing_presets.json``.

Run: ``python -m bench.packing_bench sizes [--sizes 200 1000 3000]``,
``python -m bench.packing_bench series [--grains 1000]`` and
``python -m bench.packing_bench presets [--grains 1000]`` (packings of the series and the
presets are cached: ``EFFMASS_PACKING_CACHE``, default ``~/.cache/effmass/packings``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import pathlib
import tempfile
import time

import numpy as np

from effmass.analysis.model import pole_expansion
from effmass.analysis.result import peak_interval
from effmass.simulators.plant.packing.compress import prepare, restress
from effmass.simulators.plant.packing.dynamics import direct_effective_mass, packing_system
from effmass.simulators.plant.packing.geometry import PackingSpec
from effmass.simulators.plant.packing.krylov import krylov_model
from effmass.simulators.plant.packing.materials import MATERIALS
from effmass.simulators.plant.packing.modes import band_modes
from effmass.simulators.plant.packing.sample import BASE_STRESS_PA, STANDARD_BAND_HZ, PackingSample
from effmass.simulators.plant.sample import PRESETS, characteristic_frequency_hz

DOCS = pathlib.Path(__file__).resolve().parent.parent / "docs" / "bench"
GRID_HZ = np.arange(100.0, 14991.0, 10.0)          # the standard 1490-point plan
SERIES_STEP = (6.4e6 / 40e3) ** (1.0 / 7.0)        # 8 stresses 40 kPa - 6.4 MPa
SERIES_ENDS_PA = (44.8e3, 6.39e6)                   # the demo's first and last stress
ARPACK_MAX_GRAINS = 200                            # every mode below 20 kHz by ARPACK: 20 s at N = 200


def _timed(fn, *args, **kwargs):
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t


def _main_mode_hz(system) -> float:
    modes = krylov_model(system, 25e3).band(25e3)
    return float(modes.frequencies_hz[np.argmax(modes.weight)])


def size_row(n: int, material: str) -> dict:
    spec = PackingSpec(n, material)
    row = {"n_grains": n, "material": material, "modulus_scale": spec.mat.modulus_scale,
           "radius_mm": spec.radius_m * 1e3}
    base, row["prepare_s"] = _timed(prepare, spec, BASE_STRESS_PA)
    row["prepare_evaluations"] = base.iterations
    row["grains_in_cup"] = base.n_grains
    row["packing_fraction"] = base.packing_fraction
    step, row["step_s"] = _timed(restress, base, BASE_STRESS_PA * SERIES_STEP)
    row["step_evaluations"] = step.iterations
    system, row["assemble_s"] = _timed(packing_system, step)
    row["dofs"] = system.mass.size
    model, row["krylov_s"] = _timed(krylov_model, system)
    row["krylov_steps"] = model.steps
    mass, row["sweep_mass_s"] = _timed(model.effective_mass, 2 * np.pi * GRID_HZ)
    direct, row["direct_one_s"] = _timed(direct_effective_mass, system, [2 * np.pi * 6000.0])
    row["krylov_vs_direct"] = float(abs(model.effective_mass(2 * np.pi * 6000.0) - direct[0]) / np.max(np.abs(mass)))
    if n <= ARPACK_MAX_GRAINS:
        _, row["band_modes_s"] = _timed(band_modes, system, 20e3)
    row["step_plus_sweep_s"] = row["step_s"] + row["assemble_s"] + row["krylov_s"] + row["sweep_mass_s"]
    row["f_star_44k8_hz"] = _main_mode_hz(packing_system(restress(base, 44.8e3)))
    row["f_star_6M39_hz"] = _main_mode_hz(packing_system(restress(base, 6.39e6)))
    return row


def sizes_markdown(rows, load) -> str:
    lines = [f"## Sizes ({rows[0]['material']} preset: effective modulus {rows[0]['modulus_scale']} G)", "",
             "Command: `python -m bench.packing_bench sizes` (one timing per figure, one run; "
             f"load average {load[0]:.1f} at the start, {load[1]:.1f} at the end, 2 cores).", "",
             "| N | grains in cup | phi | first compression s (evals) | step 40->82.6 kPa s (evals) "
             "| K s | DOFs | Krylov s (steps) | M on 1490 pts s | one direct solve s "
             "| ARPACK modes < 20 kHz s | step + M(omega) s | Krylov vs direct | f* 44.8 kPa | f* 6.39 MPa |",
             "|" + "---|" * 15]
    for r in rows:
        arpack = f"{r['band_modes_s']:.2f}" if "band_modes_s" in r else "not run"
        lines.append(
            f"| {r['n_grains']} | {r['grains_in_cup']} | {r['packing_fraction']:.3f} "
            f"| {r['prepare_s']:.1f} ({r['prepare_evaluations']}) "
            f"| {r['step_s']:.2f} ({r['step_evaluations']}) | {r['assemble_s']:.2f} | {r['dofs']} "
            f"| {r['krylov_s']:.2f} ({r['krylov_steps']}) | {r['sweep_mass_s']:.3f} | {r['direct_one_s']:.2f} "
            f"| {arpack} | {r['step_plus_sweep_s']:.2f} | {r['krylov_vs_direct']:.1e} "
            f"| {r['f_star_44k8_hz']:.0f} Hz | {r['f_star_6M39_hz']:.0f} Hz |")
    return "\n".join(lines) + "\n"


def preset_row(material: str, grains: int) -> dict:
    sample = PackingSample.preset(material, grains)
    pole_model = PRESETS[material]
    row = {"material": material, "grains": grains, "modulus_scale": MATERIALS[material].modulus_scale,
           "xi_s": MATERIALS[material].xi_s, "stresses": []}
    for stress in SERIES_ENDS_PA:
        t = time.perf_counter()
        state = sample.state(stress)
        star = state.omega_star
        omega = 2.0 * np.pi * STANDARD_BAND_HZ
        lo, hi = peak_interval(omega, state.model.effective_mass(omega).imag)
        row["stresses"].append({
            "stress_pa": stress, "omega_star": [star.real, star.imag], "f_star_hz": abs(star) / (2.0 * np.pi),
            "half_width_hz": abs(star.imag) / (2.0 * np.pi), "half_max_hz": [lo / (2.0 * np.pi), hi / (2.0 * np.pi)],
            "pole_model_f_star_hz": float(characteristic_frequency_hz(pole_model.prefactor_hz,
                                                                      pole_model.omega_prime, stress)),
            "elapsed_s": time.perf_counter() - t})
    low, high = row["stresses"]
    row["exponent_between_ends"] = float(np.log(high["f_star_hz"] / low["f_star_hz"]) / np.log(high["stress_pa"] / low["stress_pa"]))
    return row


def presets_markdown(rows) -> str:
    lines = ["## Material presets in the band", "",
             f"Command: `python -m bench.packing_bench presets --grains {rows[0]['grains']}` (the main mode by the "
             "analysis' rule on the exact modes, as in the truth sidecars; half-maximum interval of its peak "
             "in the standard 0.1-14.99 kHz band; the pole-model preset of the same material beside it).", "",
             "| material | modulus scale | stress kPa | omega* rad/s | abs f* Hz | half-width Hz "
             "| half-maximum Hz | pole model abs f* Hz | exponent between the ends |", "|" + "---|" * 9]
    for r in rows:
        for s in r["stresses"]:
            star = complex(*s["omega_star"])
            lines.append(f"| {r['material']} | {r['modulus_scale']:.3f} | {s['stress_pa'] / 1e3:.1f} | {star:.0f} "
                         f"| {s['f_star_hz']:.0f} | {s['half_width_hz']:.0f} | {s['half_max_hz'][0]:.0f}-{s['half_max_hz'][1]:.0f} "
                         f"| {s['pole_model_f_star_hz']:.0f} | {r['exponent_between_ends']:.4f} |")
    return "\n".join(lines) + "\n"


def _resolution(run: dict, truth: dict) -> dict:
    """What limits omega* on this run: the fit's order, the exact modes next to omega* and the
    resolution floor ``gamma sqrt(sigma / max|M|)`` (two modes of half-width ``gamma`` closer
    than about that fit as one pole; docs/bench/packing.md, "coverage-method")."""
    poles, residues, star = np.array(truth["poles"]), np.array(truth["residues"]), truth["omega_star"]
    gamma = abs(star.imag)
    peak = float(np.max(np.abs(pole_expansion(2.0 * np.pi * STANDARD_BAND_HZ, poles, residues))))
    floor = gamma * np.sqrt(run["noise_sigma_kg"] / peak)
    found = complex(run["omega_star"]["re"], run["omega_star"]["im"])
    own = int(np.argmin(np.abs(poles - star)))
    near = [i for i in np.flatnonzero(np.abs(poles.real - star.real) < gamma) if i != own]
    big = max(near, key=lambda i: abs(residues[i])) if near else None
    return {"fit_poles": run["n_poles"], "noise_over_peak": run["noise_sigma_kg"] / peak,
            "resolution_floor_rad_s": float(floor), "abs_error_over_floor": abs(found - star) / floor,
            "neighbour_share": 0.0 if big is None else float(abs(residues[big]) / abs(residues[own])),
            "neighbour_distance_gamma": 0.0 if big is None else float((poles[big].real - star.real) / gamma)}


def score_series(doc: dict) -> tuple[list, float]:
    """Each analysed run against its truth sidecar, and the exact Omega' of the runs."""
    from effmass.app.storage.truth import read_truth

    rows = []
    for run in doc["runs"]:
        truth = read_truth(run["source"])
        found = complex(run["omega_star"]["re"], run["omega_star"]["im"])
        std = complex(run["omega_star"]["re_std"], run["omega_star"]["im_std"])
        star = truth["omega_star"]
        rows.append({"run": pathlib.Path(run["source"]).name, "stress_pa": run["stress_pa"],
                     "true_stress_pa": truth["stress_pa"], "true_omega_star": [star.real, star.imag],
                     "found_omega_star": [found.real, found.imag], "std": [std.real, std.imag],
                     "abs_error_rel": abs(abs(found) - abs(star)) / abs(star),
                     "re_error_in_std": (found.real - star.real) / std.real,
                     "im_error_in_std": (found.imag - star.imag) / std.imag, **_resolution(run, truth)})
    true_stress = [r["true_stress_pa"] for r in rows]
    exact_slope = np.polyfit(np.log(true_stress), np.log([abs(complex(*r["true_omega_star"])) for r in rows]), 1)[0]
    return rows, float(exact_slope)


def run_series(grains: int, material: str, demo: pathlib.Path | None = None) -> dict:
    """The demo's series (run here, or the folder ``demo`` of one run before) scored."""
    from effmass.app.cli import main

    elapsed, code = None, None
    if demo is None:
        demo = pathlib.Path(tempfile.mkdtemp(prefix="packing-series-")) / "demo"
        t = time.perf_counter()
        code = main(["demo", "--out", str(demo), "--sample", f"packing:{material}:{grains}", "--stresses", "8"])
        elapsed = time.perf_counter() - t
    doc = json.loads((demo / "analysis.json").read_text())
    rows, exact_slope = score_series(doc)
    scaling = doc.get("scaling") or {}
    return {"exit_code": code, "elapsed_s": elapsed, "runs": rows, "failed": doc.get("failed", []),
            "omega_prime_found": scaling.get("omega_prime"), "omega_prime_std": scaling.get("omega_prime_std"),
            "omega_prime_exact_of_runs": exact_slope, "grains": grains, "material": material,
            "modulus_scale": MATERIALS[material].modulus_scale}


def series_markdown(s: dict) -> str:
    how = (f"{s['elapsed_s']:.0f} s including the packings" if s["elapsed_s"] is not None
           else "scored from the folder of an earlier run of it, `--demo DIR`")
    other = s["material"] != "tungsten"
    title = f" ({s['material']})" if other else ""
    command = f"python -m bench.packing_bench series --grains {s['grains']}" + (f" --material {s['material']}" if other else "")
    lines = [f"## Stress series through the simulated rig{title}", "",
             f"Command: `{command}` (`effmass demo --sample packing:{s['material']}:{s['grains']} --stresses 8`: 8 stresses 44.8 kPa - "
             f"6.39 MPa, 1490 points each; {how}; modulus scale {s['modulus_scale']}). "
             "Floor: the resolution floor gamma (noise / max|M|)^(1/2) of omega* (gamma = |Im omega*|, "
             "M the exact M on the band, noise the fit's); neighbour: the exact mode with the largest residue "
             "within gamma of Re omega*, its residue over omega*'s and its distance in gamma.", "",
             "| run | stress (campaign) kPa | true stress kPa | true omega* rad/s | found omega* rad/s | std "
             "| abs err / abs | Re err / std | Im err / std | fit poles | floor rad/s | abs err / floor | neighbour |",
             "|" + "---|" * 13]
    for r in s["runs"]:
        t, f, d = complex(*r["true_omega_star"]), complex(*r["found_omega_star"]), complex(*r["std"])
        lines.append(f"| {r['run']} | {r['stress_pa'] / 1e3:.1f} | {r['true_stress_pa'] / 1e3:.1f} | {t:.1f} | {f:.1f} "
                     f"| {d.real:.1f}, {d.imag:.1f} | {r['abs_error_rel']:.2e} | {r['re_error_in_std']:+.2f} "
                     f"| {r['im_error_in_std']:+.2f} | {r['fit_poles']} | {r['resolution_floor_rad_s']:.1f} "
                     f"| {r['abs_error_over_floor']:.2f} | {r['neighbour_share']:.3f} @ {r['neighbour_distance_gamma']:+.2f} |")
    for f in s["failed"]:
        lines.append(f"| failed: {f} |" + " |" * 12)
    found, std, exact = s["omega_prime_found"], s["omega_prime_std"], s["omega_prime_exact_of_runs"]
    verdict = (f"{found:.4f} +- {std:.4f}, error {(found - exact) / std:+.2f} std" if found is not None and std
               else f"{found} +- {std}")
    lines += ["", f"Omega' found: {verdict}; exact (slope of log |omega*| of the truth sidecars against "
              f"log true stress): {exact:.5f}. Exit code of the demo: {s['exit_code']}.", ""]
    return "\n".join(lines) + "\n"


def _series_name(material: str) -> str:
    """The series' section: "series" for tungsten (the issue's), "series-<material>" else."""
    return "series" if material == "tungsten" else f"series-{material}"


def _series_file(material: str) -> str:
    return "packing_series" if material == "tungsten" else f"packing_series_{material}"


def _write_section(name: str, text: str) -> None:
    path = DOCS / "packing.md"
    sections = {}
    if path.exists():
        for block in path.read_text().split("<!-- section ")[1:]:
            key, _, body = block.partition(" -->\n")
            sections[key] = body
    sections[name] = text
    head = "# Packing simulator benchmarks\n\nWritten by `bench/packing_bench.py`; see its docstring.\n\n"
    path.write_text(head + "".join(f"<!-- section {k} -->\n{v}" for k, v in sorted(sections.items())))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("sizes")
    p.add_argument("--sizes", type=int, nargs="+", default=[200, 1000, 3000])
    p.add_argument("--material", default="tungsten")
    p = sub.add_parser("series")
    p.add_argument("--grains", type=int, default=1000)
    p.add_argument("--material", default="tungsten")
    p.add_argument("--render", action="store_true", help="rewrite the section from packing_series.json")
    p.add_argument("--demo", type=pathlib.Path, help="score this folder of an earlier demo run instead of running one")
    p = sub.add_parser("presets")
    p.add_argument("--grains", type=int, default=1000)
    p.add_argument("--materials", nargs="+", default=list(MATERIALS))
    args = parser.parse_args(argv)
    if args.what == "sizes":
        rows, start = [], os.getloadavg()[0]
        for n in args.sizes:
            rows.append(size_row(n, args.material))
            load = (start, os.getloadavg()[0])
            (DOCS / "packing_sizes.json").write_text(json.dumps({"load_average": load, "rows": rows},
                                                                indent=1) + "\n")
            _write_section("sizes", sizes_markdown(rows, load))
    elif args.what == "presets":
        rows = [preset_row(m, args.grains) for m in args.materials]
        (DOCS / "packing_presets.json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")
        _write_section("presets", presets_markdown(rows))
    elif args.render:
        _write_section(_series_name(args.material),
                       series_markdown(json.loads((DOCS / f"{_series_file(args.material)}.json").read_text())))
    else:
        s = run_series(args.grains, args.material, args.demo)
        (DOCS / f"{_series_file(args.material)}.json").write_text(json.dumps(s, indent=1) + "\n")
        _write_section(_series_name(args.material), series_markdown(s))


if __name__ == "__main__":
    main()

"""Benchmark of the pole extractors on synthetic spectra with known truth.

For each method (the default with its settings and variants, and the paper's reference
method when ``analysis.reference`` is present) and each case (noise levels, remainder of
tiny modes, broad background, hard pole sets): the error of ``omega*`` and of its residue in
units of the Cramer-Rao bound (``analysis.crb``, the resolvable modes free, remainder and
background known), the spread of error / reported std, extra in-band poles, failures and the
run time. Writes ``docs/bench/analysis.md`` and ``docs/bench/analysis.png``.

Run: ``python -m bench.analysis_bench`` (about two minutes on an idle core) or
``python bench/analysis_bench.py``; ``--quick`` uses fewer draws.
"""

from __future__ import annotations

import os

# The fits are small dense problems: BLAS threads only contend (see analysis.blas); the
# reference method does not limit them itself, so the whole benchmark runs on one thread.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import importlib.util
import pathlib
import time
from dataclasses import dataclass

import numpy as np

from effmass.analysis.crb import cramer_rao
from effmass.analysis.errors import AnalysisError
from effmass.analysis.model import oscillator_pole
from effmass.analysis.pole_fit import fit_poles
from effmass.analysis.poles import DEFAULTS
from effmass.analysis.prepare import prepare
from effmass.analysis.refine import refine
from effmass.analysis.result import assemble_fit
from effmass.analysis.spectrum import Spectrum
from effmass.analysis.synthetic import SyntheticCase, noisy_spectrum, standard_grid_hz, tungsten_case
from effmass.simulators.plant.sample import PRESETS, SampleModel

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs" / "bench"


@dataclass(frozen=True)
class Case:
    name: str
    make: object  # seed -> SyntheticCase


def _pair_case(modes, noise_rel):
    def make(seed):
        poles = np.array([p for p, _ in modes])
        residues = np.array([a for _, a in modes])
        spectrum, sigma = noisy_spectrum(standard_grid_hz(), poles, residues, noise_rel, seed=seed)
        return SyntheticCase(spectrum, poles, residues, 0, np.zeros(0, complex), np.zeros(0, complex), sigma)

    return make


def cases():
    """The benchmark cases: tungsten preset at four noise levels, with remainder/background,
    and two hard pole sets."""
    out = [Case(f"tungsten {n:g}", lambda s, n=n: tungsten_case(n, seed=s)) for n in (1e-4, 1e-3, 1e-2, 3e-2)]
    out += [Case(f"+remainder50 {n:g}", lambda s, n=n: tungsten_case(n, seed=s, remainder=50)) for n in (1e-4, 1e-3, 1e-2)]
    out += [Case(f"+background {n:g}", lambda s, n=n: tungsten_case(n, seed=s, background=3)) for n in (1e-3, 1e-2)]
    out.append(Case("+rem50+bg 1e-2", lambda s: tungsten_case(1e-2, seed=s, remainder=50, background=3)))
    main = oscillator_pole(0.06, 5780.0, 7.9)
    out.append(Case("close pair 1e-3", _pair_case([main, oscillator_pole(0.03, 6100.0, 7.9)], 1e-3)))
    out.append(Case("Q=500 1e-3", _pair_case([oscillator_pole(0.06, 5780.0, 500.0)], 1e-3)))
    return out


PLANT_NOISE_KG = 4e-5
"""Complex-noise std of the demo's measured effective mass (about 1e-4 of max |M|)."""

PLANT_SAMPLES = (("tungsten", 1e6), ("glass", 3e5), ("steel", 6.39e6))

PLANT_DRAWS = 10
"""Draws per plant case (fewer than the synthetic cases': each fit takes a few hundred ms)."""


def _plant_case(preset, stress_pa):
    """The simulated plant's sample (``SampleModel.preset``: main mode, five secondaries, tiny
    remainder modes, a broad background above the band) at the demo's noise: the main mode and
    the secondaries count as resolvable, the rest as hidden."""
    model = SampleModel.preset(preset)
    f_hz = standard_grid_hz()
    poles, residues = model.poles_residues(stress_pa)
    resolvable = 1 + len(PRESETS[preset].secondaries)
    truth = model.effective_mass(f_hz, stress_pa)
    std = np.full(f_hz.size, PLANT_NOISE_KG)

    def make(seed):
        rng = np.random.default_rng(seed)
        noise = (rng.standard_normal(f_hz.size) + 1j * rng.standard_normal(f_hz.size)) * std / np.sqrt(2.0)
        spectrum = Spectrum(f_hz, truth + noise, mass_std=std, stress_pa=stress_pa, static_mass_kg=model.static_mass_kg)
        return SyntheticCase(spectrum, poles[:resolvable], residues[:resolvable], 0,
                             poles[resolvable:], residues[resolvable:], PLANT_NOISE_KG)

    return make


def plant_cases():
    """The plant's realistic samples (measured with the default method and the oracle only:
    each fit takes a few hundred ms)."""
    return [Case(f"plant {p} {s / 1e6:g} MPa", _plant_case(p, s)) for p, s in PLANT_SAMPLES]


ORACLE = "oracle (true modes as start)"
"""Not an extractor: the refinement started at the true resolvable modes, with exactly those
modes and nothing for remainder or background. It shows what model-order and start errors
cost the default, and the bias an unmodelled remainder causes by itself."""


def _oracle_fit(truth):
    prepared = prepare(truth.spectrum)
    refined = refine(prepared, truth.poles)
    return assemble_fit(prepared, refined.poles, refined.residues, method=ORACLE, covariance=refined.covariance)


def methods(quick):
    """``(label, fit options, draws)``; the reference method only if R's module exists. All
    default variants see the same draws (seeds 100..), so their rows compare draw for draw."""
    n = 10 if quick else 30
    out = [
        ("default", {}, n),
        ("default aaa_terms=12", {"aaa_terms": 12}, n),
        ("default aaa_terms=30", {"aaa_terms": 30}, n),
        ("default aaa_points=600", {"aaa_points": 600}, n),
        ("default max_rounds=0", {"max_rounds": 0}, n),
        ("default min_z=3", {"min_z": 3.0}, n),
        ("default max_iter=10", {"max_iter": 10}, n),
    ]
    out.append((ORACLE, {}, n))
    if importlib.util.find_spec("effmass.analysis.reference") is not None:
        out.append(("reference (paper)", {"method": "reference", "uncertainty": "linearised"}, max(n // 3, 5)))
        for nodes in (8, 20):
            out.append((f"reference nodes={nodes}", {"method": "reference", "uncertainty": "linearised", "nodes": nodes},
                        max(n // 3, 5)))
    return out


@dataclass(frozen=True)
class Row:
    method: str
    case: str
    draws: int
    failures: int
    bias: complex
    spread: complex
    pull: complex
    coverage: complex
    residue_rms: float
    extra: float
    median_ms: float

    @property
    def rms(self):
        """rms error of omega* in CRB units, averaged over Re and Im."""
        return float(np.sqrt((abs(self.bias.real) ** 2 + self.spread.real**2
                              + abs(self.bias.imag) ** 2 + self.spread.imag**2) / 2))


def _extra_poles(fit, truth):
    """In-band fitted poles that match none of the true resolvable modes."""
    extra = 0
    for pole, std in zip(fit.poles, fit.pole_std):
        tol = np.maximum(0.5 * np.abs(truth.poles.imag), 5 * abs(std))
        extra += not np.any(np.abs(truth.poles - pole) < tol)
    return extra


TIMING_REPEATS = 2
"""Each fit is timed this many times and the least CPU time kept: on the shared machine a
single timing varied by 30-50 % (the fits are deterministic, so the repeats are the same work)."""


def _timed(run):
    """``(result, least CPU seconds over TIMING_REPEATS runs)``; a failure propagates at once."""
    best, result = np.inf, None
    for _ in range(TIMING_REPEATS):
        t0 = time.process_time()
        result = run()
        best = min(best, time.process_time() - t0)
    return result, best


def measure(case, label, options, draws):
    truth0 = case.make(0)
    crb = cramer_rao(prepare(truth0.spectrum), truth0.poles, truth0.residues)
    p_crb, a_crb = crb.star(truth0.star_index)
    errs, res_errs, pulls, extras, times, failures = [], [], [], [], [], 0
    for seed in range(draws):
        truth = case.make(100 + seed)
        try:
            fit, seconds = _timed(lambda truth=truth: _oracle_fit(truth) if label == ORACLE
                                  else fit_poles(truth.spectrum, **options))
        except AnalysisError:
            failures += 1
            continue
        times.append(seconds)
        e = fit.omega_star - truth.omega_star
        ea = fit.residues[fit.star_index] - truth.residue_star
        errs.append(e.real / p_crb.real + 1j * e.imag / p_crb.imag)
        res_errs.append(np.hypot(ea.real / a_crb.real, ea.imag / a_crb.imag) / np.sqrt(2))
        std = fit.omega_star_std
        pulls.append(e.real / std.real + 1j * e.imag / std.imag)
        extras.append(_extra_poles(fit, truth))
    errs, pulls = np.array(errs), np.array(pulls)
    nan = complex(np.nan, np.nan)

    def spread(z):
        return complex(z.real.std(ddof=1), z.imag.std(ddof=1)) if z.size > 1 else nan

    return Row(
        method=label, case=case.name, draws=draws, failures=failures,
        bias=complex(errs.mean()) if errs.size else nan, spread=spread(errs), pull=spread(pulls),
        coverage=_rms(pulls) if pulls.size else nan,
        residue_rms=float(np.sqrt(np.mean(np.square(res_errs)))) if res_errs else np.nan,
        extra=float(np.mean(extras)) if extras else np.nan, median_ms=1e3 * float(np.median(times)),
    )


def campaign_time(runs=13):
    """CPU and wall seconds to fit a 13-run campaign (noise 1e-3, one spectrum per stress step)."""
    spectra = [tungsten_case(1e-3, seed=s).spectrum for s in range(runs)]
    fit_poles(spectra[0])
    cpu, wall = time.process_time(), time.perf_counter()
    for spectrum in spectra:
        fit_poles(spectrum)
    return time.process_time() - cpu, time.perf_counter() - wall


PACKING_NOISE_KG = (1e-5, 4e-5, 2e-4)
"""Noise levels of the packing survey (the demo's measured data: about 4e-5 kg)."""

PACKING_STRESSES_PA = (44.8e3, 3e5, 1e6, 6.39e6)


def packing_survey(noise_kg):
    """The default on 48 plant packings (three presets x structure seeds 0-3 x four stresses,
    one noise draw each): rms and largest |error/std| of omega* (Re / Im), the share within 2.5
    std, the median and largest |error| / |omega*|, the median and largest CPU time (s), and
    the rms error/std of the secondary modes' poles and residues found (within half a width
    of the true one), their number, and the share of their parameters within 3 std."""
    f_hz = standard_grid_hz()
    pulls, rel, times, secondary = [], [], [], []
    for preset in PRESETS:
        resolvable = 1 + len(PRESETS[preset].secondaries)
        for seed in range(4):
            model = SampleModel.preset(preset, seed=seed) if seed else SampleModel.preset(preset)
            for stress in PACKING_STRESSES_PA:
                std = np.full(f_hz.size, noise_kg)
                rng = np.random.default_rng(int(stress) % 1000 + seed)
                noise = (rng.standard_normal(f_hz.size) + 1j * rng.standard_normal(f_hz.size)) * std / np.sqrt(2.0)
                spectrum = Spectrum(f_hz, model.effective_mass(f_hz, stress) + noise, mass_std=std,
                                    stress_pa=stress, static_mass_kg=model.static_mass_kg)
                fit, seconds = _timed(lambda spectrum=spectrum: fit_poles(spectrum))
                times.append(seconds)
                err = fit.omega_star - model.omega_star(stress)
                pulls.append(err.real / fit.omega_star_std.real + 1j * err.imag / fit.omega_star_std.imag)
                rel.append(abs(err) / abs(model.omega_star(stress)))
                poles, residues = model.poles_residues(stress)
                for p, a in zip(poles[1:resolvable], residues[1:resolvable]):
                    k = int(np.argmin(np.abs(fit.poles - p)))
                    if p.real < 2 * np.pi * f_hz[-1] and abs(fit.poles[k] - p) < abs(p.imag) / 2:
                        ep, ea = fit.poles[k] - p, fit.residues[k] - a
                        secondary.append([ep.real / fit.pole_std[k].real + 1j * ep.imag / fit.pole_std[k].imag,
                                          ea.real / fit.residue_std[k].real + 1j * ea.imag / fit.residue_std[k].imag])
    pulls, secondary = np.array(pulls), np.array(secondary)
    within = float(np.mean((np.abs(pulls.real) < 2.5) & (np.abs(pulls.imag) < 2.5)))
    worst = complex(np.abs(pulls.real).max(), np.abs(pulls.imag).max())
    sec_within = float(np.mean((np.abs(secondary.real) < 3.0) & (np.abs(secondary.imag) < 3.0)))
    return (_rms(pulls), worst, within, float(np.median(rel)), float(max(rel)), float(np.median(times)),
            float(max(times)), _rms(secondary[:, 0]), _rms(secondary[:, 1]), len(secondary), sec_within)


def _rms(z):
    """rms of the real and of the imaginary parts, as one complex number."""
    return complex(np.sqrt(np.mean(z.real**2)), np.sqrt(np.mean(z.imag**2)))


def _c(z, fmt="{:.2f}"):
    return f"{fmt.format(z.real)} / {fmt.format(z.imag)}"


DISCUSSION = """## Reading the table; why these defaults

* **Default method** (`analysis.poles`): AAA on the reflected data (300 of the 2981 points) for
  candidate poles, spurious-pole screening, variable-projection Levenberg-Marquardt of all poles
  and residues on all points (Nielsen's damping update; residue basis and pole derivatives in
  compiled loops, `analysis.kernels`), then a matched-filter search of the whole residual for
  missing pairs: a seed is tried when its linear fit explains more than the best of the bank's
  370 seeds does on pure noise (2 ln 370 = 11.8 chi^2 units), with up to three further separate
  features that each pay most of their BIC price, and kept when the refined model lowers the
  BIC. On the clean preset it sits at the bound (rms ~1.0 CRB at every noise level) with an
  honest std (pull and cover ~1).
* **Remainder under the main peak** (`+remainder50`): 50 tiny modes on the parabola, peaks
  1e-4..1e-3 of `max |M|`; seven of them lie within three half-widths of `omega*` with widths
  like its own. They are not identifiable: the `oracle` rows (the five true modes, remainder
  unmodelled) are biased by 7 CRB at 1e-3 and 73 CRB at 1e-4 noise while their residual is at
  the noise (chi^2/dof 1.00), and with the nearest remainder mode free the bound on `omega*`
  is 11-12 times larger (two: 45 times; the seven nearest: 830 times). So no extractor that
  fits a finite set of poles can be unbiased to 0.5 CRB here: the bound that treats the
  remainder as known is not attainable. The default models what the residual shows (6 poles at 1e-3, 14 at 1e-4) and
  halves the oracle's error at 1e-3 (rms 5 against 7 CRB) and thirds it at 1e-4 (23 against 73;
  the width `Im omega*` keeps most of it: hidden modes broaden the apparent peak). In physical
  units that is 0.2 Hz on a 365 Hz half-width at 1e-4 (3.5e-5 of `|omega*|`). The reported std
  covers it only in part (cover 2.0 / 1.8 at 1e-3, 0.5 / 2.6 at 1e-4): it grows with how far
  `omega*` moves without each small pole the search put next to it, but the modes it did not
  resolve leave no such trace. At 1e-2 noise the same remainder is harmless (1.0 CRB).
  Proposing only seeds that pay most of the BIC price (3 ln n, before) left the remainder's
  visible features unmodelled: 6.5 / 4.8 cover at 1e-3.
* **Plant presets** (`plant ...` rows: the simulated plant's `SampleModel`, 78-108 modes, at the
  demo's noise 4e-5 kg): here the CRB (six resolvable modes free, the rest known) is not the
  yardstick; `cover` is. The model is always truncated: tiny modes under the main peak, with
  its width, are absorbed into `omega*` (17 true modes within three half-widths of `omega*` for
  tungsten at 1 MPa, each 150-2200 noise units against the main mode's 1.3e5). What the search
  cannot resolve is covered by the **model-order term**: the largest move of `omega*` across
  the models the search accepted, and across the models without each small pole (residue under
  a tenth of `omega*`'s) within three half-widths of it, beyond 2 statistical std, is added to
  its variance (`analysis.poles._order_spread`). The packing survey below the table (48
  packings per noise level, 1e-5 to 2e-4 kg) has every run within 2.5 std, rms error/std
  0.34-0.65: the std is conservative, by about a factor 2. The same term is applied to every
  pole and residue (matched to its counterpart in each model): the secondary modes' error/std
  had been 14-18 (poles) and 11-20 (residues) rms on these packings, a bias the statistical
  std ignored; now 96-99 % of their parameters are within 3 std, the rms being set by one or two
  poles per survey that are still 30-60 std off (a mode whose neighbours the search never
  resolved leaves no model to move in). Before the converged fit's
  degenerate poles were repaired from where it converged (a quick 5-iteration fit stood in for
  it) and before the small-neighbour models, the 4e-5 kg survey gave 1.29 / 0.75 with runs 6
  and 11 std off. Two guards keep `omega*` the main mode: an addition may move it by less than
  its half-width, not hand the role to another pole, and the main residue is vouched for
  against the noise, not the Birge-scaled std.
* `max_rounds=0` (no residual search, AAA's poles only) misses broad secondary modes and the
  background: 4-17 CRB at 1e-2 and 3e-2 noise and with a background. The search buys the
  accuracy, so it stays on.
* `aaa_terms`: 12 is 10-40 % faster on the simple cases but 3.1 CRB on remainder + background
  (std of `Im omega*` 4.1); 30 is no better than 20 at up to 1.5x the time. `aaa_points=600`:
  the same accuracy as 300, slower. `min_z=3` gives the same rows as 4; 4 is kept as the more
  conservative screen. All variants see the same draws as the default.
* **Background**: the out-of-band pair that absorbs it costs ~20-40 % in scatter against a bound
  that treats the background as known; bias stays within ~0.3 CRB and the reported std follows.
* **Reference (paper) method** (`analysis.reference`, uncertainty `linearised` here for speed):
  exact on clean data, 15-60 CRB with noise, 170 CRB on two poles closer than their widths: an
  interpolant through noisy nodes amplifies the noise; a least-squares fit averages it. Its
  window (`nodes`, 12 by default, over six half-widths of the peak) trades noise
  amplification against bias: 8 nodes are as good elsewhere and much better on the close pair
  (16-22 against 170 CRB), 20 nodes worse everywhere (15-90 CRB). Through all 2981 points
  (`nodes=None`) one fit takes 45 s here, so it is not a benchmark row (one draw at 1e-3:
  omega* 12 rad/s off, against 6 and 11 with 8 and 20 nodes).
* `max_iter=10` bounds each converging refinement at 10 Levenberg-Marquardt iterations
  instead of 30: as accurate and 5-20 % faster on most cases, but 4x the scatter with a
  background at 1e-3 (the background pair converges slowly), so 30 stays.
* **Run time**: 6-30 ms CPU per spectrum on the clean preset and the hard pole sets (median
  18-27 ms at 1e-3 over the benchmark runs of this session, as the shared machine allowed),
  25-45 ms with a background or a remainder, 0.1-0.4 s on the plant presets (median 0.2-0.6 s
  in the packing survey, growing as the noise falls and more modes stand out), against
  25-55 ms and 0.15-1.2 s before this round. What changed: compiled kernels (basis of 30 poles
  0.35 -> 0.14 ms, ten times fewer passes over memory than numpy), Nielsen's damping (a 16-pole
  plant model: 61 projections unconverged -> 30 converged), the normal equations of the
  Kaufman Jacobian without forming it, LAPACK Cholesky calls instead of SciPy's checked
  wrappers and of `eigh`, the residual search on the full grid (its thinned gains had made
  noise look like structure: most trials were refused), and separate features proposed
  together. At 30 poles one Levenberg-Marquardt iteration costs ~2 ms, dominated by the
  products over the grid. The 20 ms target is met on the preset without remainder or
  background (when the machine is quiet), not with them, nor on many-mode samples.
"""


def markdown(rows, campaign_s, survey, elapsed_s):
    lines = [
        "# Pole extraction benchmark",
        "",
        "Produced by `python -m bench.analysis_bench` (one run, one thread; the machine is shared,",
        "so compare ratios within this table, not with other runs). Synthetic data from",
        "`analysis.synthetic`: the tungsten-like preset (main mode 5.78 kHz, Q 7.9, four secondary",
        "modes with 4-25x smaller residues on the damping parabola, 1490 points 100..14990 Hz,",
        "`M(0) = M0`), complex noise of the given level relative to `max |M|`; `+remainder50` adds 50",
        "tiny modes (peaks 1e-4..1e-3 of `max |M|`), `+background` three strongly damped modes",
        "(Q 0.6-1.5) at 14.5-43 kHz. `plant <preset> <stress>`: the simulated plant's sample",
        "(`simulators.plant.sample.SampleModel.preset`, 78-108 modes) with complex noise of",
        "4e-5 kg (the demo's measured data), main mode and five secondaries counted as resolvable.",
        "",
        "Errors are in units of the Cramer-Rao bound of `omega*` (`analysis.crb`: Fisher information",
        "of the resolvable modes, remainder and background known). `bias` = mean error, `std` =",
        "scatter, `pull` = spread of error / reported std (1 = honest uncertainty), `cover` = rms of",
        "error / reported std (bias included: 1 = the std covers the error), `A* rms` = rms",
        "error of the characteristic residue in CRB units, `extra` = in-band poles per run that match",
        "no resolvable true mode (remainder absorbed, or spurious), `fail` = typed errors.",
        "",
        "`ms/run` is the median over the draws of the least CPU time of two runs of the same fit",
        "(`time.process_time`: on the shared machine single timings varied by 30-50 %).",
        "",
        "| method | case | N | fail | bias Re / Im | std Re / Im | pull Re / Im | cover Re / Im | A* rms | extra | ms/run |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.method} | {r.case} | {r.draws} | {r.failures} | {_c(r.bias)} | {_c(r.spread)} | "
            f"{_c(r.pull)} | {_c(r.coverage)} | {r.residue_rms:.2f} | {r.extra:.2f} | {r.median_ms:.1f} |"
        )
    lines += [
        "",
        f"13-run campaign with the default method (noise 1e-3): {campaign_s[0]:.2f} s CPU, "
        f"{campaign_s[1]:.2f} s wall.",
        "",
        "Packing survey (`packing_survey`): the default on 48 plant packings (tungsten, glass, steel;",
        "structure seeds 0-3; 44.8 kPa, 0.3, 1 and 6.39 MPa), one noise draw each; the truth is the",
        "packing's characteristic pole.",
        "",
        "| noise (kg) | omega* rms error/std Re / Im | largest abs error/std Re / Im | within 2.5 std | median / largest abs error / abs omega* | CPU s median / largest | secondaries: pole ; residue rms error/std Re / Im (found; parameters within 3 std) |",
        "|---|---|---|---|---|---|---|",
        *[f"| {n:g} | {_c(r[0])} | {_c(r[1])} | {r[2]:.2f} | {r[3]:.2g} / {r[4]:.2g} | {r[5]:.2f} / {r[6]:.2f} | "
          f"{_c(r[7])} ; {_c(r[8])} ({r[9]}; {r[10]:.2f}) |" for n, r in survey.items()],
        f"Whole benchmark: {elapsed_s:.0f} s.",
        "",
        "Defaults (`analysis.poles.DEFAULTS`): "
        + ", ".join(f"`{k}={v}`" for k, v in DEFAULTS.items())
        + ". See the discussion below the plot for why.",
        "",
        "![error vs run time](analysis.png)",
        "",
        DISCUSSION,
    ]
    return "\n".join(lines)


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 5.5))
    for label in dict.fromkeys(r.method for r in rows):
        sel = [r for r in rows if r.method == label and np.isfinite(r.rms)]
        ax.scatter([r.median_ms for r in sel], [r.rms for r in sel], label=label, s=22)
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("median CPU time per 1490-point spectrum (ms)")
    ax.set_ylabel("rms error of omega* (units of the Cramer-Rao bound)")
    ax.set_title("Pole extraction: error vs run time, one point per case")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer draws (a smoke run)")
    parser.add_argument("--out", type=pathlib.Path, default=DOCS, help="output folder")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    for label, options, draws in methods(args.quick):
        plant = plant_cases() if label == "default" else []
        for case in cases() + plant:
            row = measure(case, label, options, min(draws, PLANT_DRAWS) if case in plant else draws)
            rows.append(row)
            print(f"{label:24s} {case.name:22s} rms {row.rms:8.2f} CRB  bias {_c(row.bias)}  cover {_c(row.coverage)}  "
                  f"std {_c(row.spread)}  fail {row.failures}  {row.median_ms:.1f} ms", flush=True)
    campaign_s = campaign_time()
    survey = {n: packing_survey(n) for n in PACKING_NOISE_KG}
    for n, r in survey.items():
        print(f"packings at {n:g} kg: rms error/std {_c(r[0])}, within 2.5 std {r[2]:.2f}, {1e3 * r[5]:.0f} ms median")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "analysis.md").write_text(markdown(rows, campaign_s, survey, time.perf_counter() - t0))
    plot(rows, args.out / "analysis.png")
    print(f"campaign of 13 runs: {campaign_s[0]:.2f} s CPU; wrote {args.out / 'analysis.md'}")


if __name__ == "__main__":
    main()

"""The paper's pole extraction: Bulirsch–Stoer interpolation, Muller's method, subtraction.

Procedure (paper Sec. rf), on the reflected grid of :func:`analysis.prepare.prepare`
(``M(-omega*) = M(omega)*`` and ``M(0) = M0``: 2981 points for the standard plan):

1. Start at the largest peak of ``|M2|`` on the positive half (interior local maxima only;
   a peak at the band edge belongs to a mode outside it).  Its half width at half maximum
   ``h`` gives the start ``omega_peak - i h`` (a Lorentzian's pole sits ``h`` below its peak).
2. Interpolate ``M`` by the Bulirsch–Stoer rational function (:mod:`analysis.bulirsch_stoer`)
   through ``nodes`` data points nearest to ``Re(omega)``, taken every ``stride`` grid steps.
   Default stride: the window spans ``6 h`` so that it sees the whole resonance.
   ``nodes=None`` uses every point (all 2981) as an option.  The window is fixed during one
   Muller run (a window that moved with the iterate would make ``1/M_RF`` discontinuous and
   Muller cycle); after convergence it is re-centred on ``Re(omega_1)`` and Muller re-run
   until the window no longer changes (at most three times).
3. Muller's method (:mod:`analysis.muller`) on ``1/M_RF`` gives ``omega_1`` (Eq. complexPoles).
4. ``A_1 = lim (omega - omega_1) M_RF(omega)`` by the contour integral
   ``(1/2 pi i) \\oint M_RF d omega`` on a circle of radius ``|Im omega_1| / 4`` about the pole
   (32-point trapezoid rule, exponentially accurate while no other pole of ``M_RF`` is that
   near).
5. Subtract the pair ``(omega_1, A_1)``, ``(-omega_1*, -A_1*)`` from the data (paper's
   ``M^2_i``) and repeat on the remainder, until the largest remainder peak of ``|M2|`` is below
   ``min_snr`` times the noise of ``M2``, or ``max_poles`` poles are found.  A peak whose
   search fails or yields a spurious pole (next item) is masked and the next one tried, up
   to three times.

Uncertainty: Monte-Carlo.  ``draws`` copies of the data with fresh complex Gaussian noise of
the data's own level (the given ``mass_std``, or the robust estimate of
:func:`analysis.prepare.noise_level`; ``M0`` is kept exact, it is weighed) are extracted again,
each pole search started from the nominal pole, in the same order and with the same windows;
the covariance of ``(Re p, Im p, Re A, Im A)`` over the draws is the reported covariance.
Since the draws add noise to data that already carry it, this is a parametric bootstrap of
the method's sensitivity to noise at the measured spectrum.  ``uncertainty="linearised"``
instead reports the Cramér–Rao bound at the found poles (:mod:`analysis.crb`): cheap, but a
lower bound for this method, which does not average the noise as a least-squares fit does.

Where it breaks down, and the guards:

* division by zero in the recurrence: the tiny-number guard of
  :func:`~analysis.bulirsch_stoer.rational_interpolate`;
* Muller's divergence or cycling (a noisy interpolant whose pole near the peak is missing or
  is a pole–zero doublet): :func:`~analysis.muller.muller` raises, and a pole that lands
  far from its peak (``|Re| `` more than ``3 h`` away, ``|Im|`` above ``5 h``) or in the upper
  half plane is rejected, and so is a pole whose residue could not raise a peak above the
  noise (``|A|/|Im omega| < min_snr`` sigma: a pole-zero doublet).  Failure on the first peak
  raises :class:`FitError`; a later peak is skipped with a note.
* noise amplification: the interpolant passes through every node, noise included, and its
  continuation a distance ``h`` off the axis amplifies the node noise; the more nodes and the
  closer they are (the all-points option), the larger the amplification and the more
  spurious doublets near the axis.  A wide, strided window of a few tens of nodes keeps it
  moderate; the Monte-Carlo error measures it.  How far above the Cramér–Rao bound that
  leaves ``omega*`` (a least-squares fit of the same data reaches it): ``docs/bench/analysis.md``
  and ``docs/bench/notes.md``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from effmass.analysis.bulirsch_stoer import nearest_nodes, rational_interpolate
from effmass.analysis.crb import cramer_rao
from effmass.analysis.errors import AnalysisError, FitError
from effmass.analysis.model import pole_expansion
from effmass.analysis.muller import muller
from effmass.analysis.prepare import noise_level
from effmass.analysis.result import assemble_fit
from effmass.common.checks import positive

CONTOUR_POINTS = 32
WINDOW_WIDTHS = 6.0
MAX_RECENTRE = 3
MAX_REJECTED = 3


@dataclasses.dataclass(frozen=True)
class _Search:
    """One pole search: where it started, with which window, and what it found."""

    pole: complex
    residue: complex
    stride: int
    half_width: float


def fit_reference(
    prepared,
    *,
    nodes=12,
    stride=None,
    max_poles=8,
    min_snr=5.0,
    draws=20,
    seed=0,
    uncertainty="monte-carlo",
    max_iterations=50,
    **unknown,
):
    """Extract poles and residues by the paper's Bulirsch–Stoer + Muller method.

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        The reflected data (paper Sec. rf: ``M(-omega*) = M(omega)*``, ``M(0) = M0``).
    nodes : int or None
        Data points per interpolation (nearest to ``Re(omega)``); ``None`` for all points.
    stride : int or None
        Grid steps between nodes; ``None``: the window spans six half widths of the peak
        (1 when ``nodes`` is None).
    max_poles : int
        Bound on the number of pole pairs.
    min_snr : float
        Stop when the largest remainder peak of ``|M2|`` is below ``min_snr`` noise sigmas.
    draws : int
        Monte-Carlo draws for the uncertainty (at least 5).
    seed : int
        Seed of the Monte-Carlo noise.
    uncertainty : {"monte-carlo", "linearised"}
        How the covariance is obtained (see the module docstring).
    max_iterations : int
        Bound on Muller iterations per search.
    **unknown
        Refused with an AnalysisError naming them (options arrive from ``analysis.pole_fit.fit_poles``).

    Returns
    -------
    analysis.result.PoleFit

    Raises
    ------
    FitError
        No peak above the noise, the first pole search fails, or too many Monte-Carlo draws
        fail to be worth an uncertainty.
    AnalysisError
        Out-of-range options.
    """
    _check_options(nodes, stride, max_poles, min_snr, draws, uncertainty, max_iterations, unknown)
    omega = np.asarray(prepared.omega, dtype=float)
    sigma = _noise_sigma(prepared)
    settings = dict(nodes=nodes, stride=stride, max_iterations=max_iterations)
    searches, notes = _extract(omega, np.asarray(prepared.mass), sigma, min_snr, max_poles, settings)
    poles = np.array([s.pole for s in searches])
    residues = np.array([s.residue for s in searches])
    if uncertainty == "linearised":
        covariance = _linearised_covariance(prepared, sigma, poles, residues)
        notes.append("uncertainty: Cramer-Rao bound at the found poles (a lower bound for this method)")
    else:
        kept, covariance, mc_notes = _monte_carlo_covariance(prepared, sigma, searches, draws, seed, settings)
        poles, residues = poles[:kept], residues[:kept]
        notes.extend(mc_notes)
    window = "all points" if nodes is None else f"{nodes} nodes"
    method = (
        f"reference (Bulirsch-Stoer rational interpolation, {window}, Muller on 1/M_RF, "
        f"{uncertainty} uncertainty)"
    )
    return assemble_fit(prepared, poles, residues, method=method, covariance=covariance, notes=notes)


def _count(value, lowest):
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= lowest


def _check_options(nodes, stride, max_poles, min_snr, draws, uncertainty, max_iterations, unknown):
    if unknown:
        raise AnalysisError(
            f"unknown option(s) {sorted(unknown)} for method 'reference'; known: nodes, stride, "
            "max_poles, min_snr, draws, seed, uncertainty, max_iterations"
        )
    if nodes is not None and not _count(nodes, 4):
        raise AnalysisError(f"nodes = {nodes!r}: use an integer >= 4, or None for all points")
    if stride is not None and not _count(stride, 1):
        raise AnalysisError(f"stride = {stride!r}: use a positive integer, or None for automatic")
    if not _count(max_poles, 1):
        raise AnalysisError(f"max_poles = {max_poles!r}: use a positive integer")
    positive(min_snr, "min_snr", AnalysisError, hint="use a positive number of noise sigmas")
    if uncertainty not in ("monte-carlo", "linearised"):
        raise AnalysisError(f"uncertainty = {uncertainty!r}: use 'monte-carlo' or 'linearised'")
    if uncertainty == "monte-carlo" and not _count(draws, 5):
        raise AnalysisError(f"draws = {draws!r}: the Monte-Carlo uncertainty needs at least 5 draws")
    if not _count(max_iterations, 3):
        raise AnalysisError(f"max_iterations = {max_iterations!r}: use an integer >= 3")


def _noise_sigma(prepared):
    """Complex-noise std on the reflected grid (kg); estimated when the spectrum has none."""
    if prepared.noise_known:
        return np.asarray(prepared.sigma, dtype=float)
    return np.full(prepared.omega.size, noise_level(prepared))


def _extract(omega, mass, sigma, min_snr, max_poles, settings):
    """Find poles one by one and subtract them (steps 1-5 of the module docstring).

    A search that fails, lands on a pole already found, or finds a pole whose residue is too
    small to make any peak (a pole-zero doublet of the interpolant) rejects its peak: the
    peak's half-width region is masked and the next peak is tried, up to ``MAX_REJECTED``
    rejections.  Failure on the very first peak raises.
    """
    remainder = np.array(mass, dtype=complex)
    positive = np.flatnonzero(omega > 0)
    step = float(np.median(np.diff(omega[positive])))
    masked = np.zeros(positive.size, dtype=bool)
    found, notes = [], []
    while len(found) < max_poles:
        peak = _largest_peak(remainder[positive].imag, sigma[positive], min_snr, masked)
        if peak is None:
            if not found:
                raise FitError(
                    f"no peak of M2 stands {min_snr:g} noise sigmas above the noise; "
                    "check the drive level and sensors, or lower min_snr"
                )
            notes.append(f"stopped after {len(found)} poles: no remainder peak above {min_snr:g} sigma")
            break
        i = positive[peak]
        h = _half_width(omega[positive], remainder[positive].imag, peak)
        guess = complex(omega[i], -h)
        reason = None
        try:
            search = _search_pole(omega, remainder, guess, h, _stride(settings, h, step), settings)
        except FitError as exc:
            if not found:
                raise
            reason = f"search failed ({exc})"
        else:
            if any(abs(search.pole - s.pole) < 0.5 * abs(s.pole.imag) for s in found):
                reason = "it returned to an already found pole"
            elif abs(search.residue) / abs(search.pole.imag) < min_snr * sigma[i] / np.sqrt(2.0):
                reason = "its pole has a residue below the noise (spurious)"
        if reason is None:
            found.append(search)
            remainder = remainder - pole_expansion(omega, [search.pole], [search.residue])
            continue
        notes.append(f"rejected the peak at {omega[i] / (2 * np.pi):.0f} Hz: {reason}")
        masked |= np.abs(omega[positive] - omega[i]) <= h
        if sum(note.startswith("rejected") for note in notes) >= MAX_REJECTED:
            notes.append(f"stopped after {len(found)} poles: {MAX_REJECTED} peaks rejected")
            break
    return found, notes


def _replay(omega, mass, searches, settings):
    """Repeat the nominal searches (same order, starts and windows) on other data.

    Returns the searches that succeeded before the first failure (the later ones would
    start from data with a wrong subtraction).
    """
    remainder = np.array(mass, dtype=complex)
    found = []
    for nominal in searches:
        try:
            search = _search_pole(omega, remainder, nominal.pole, nominal.half_width, nominal.stride, settings)
        except FitError:
            break
        found.append(search)
        remainder = remainder - pole_expansion(omega, [search.pole], [search.residue])
    return found


def _largest_peak(m2, sigma, min_snr, masked):
    """Index of the largest unmasked interior local maximum of ``|m2|`` above ``min_snr`` sigmas, or None."""
    a = np.abs(m2)
    interior = np.flatnonzero((a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:])) + 1
    interior = interior[~masked[interior]]
    if interior.size == 0:
        return None
    best = int(interior[np.argmax(a[interior])])
    # Each of the real and imaginary parts carries half the complex-noise variance.
    if a[best] < min_snr * sigma[best] / np.sqrt(2.0):
        return None
    return best


def _half_width(w, m2, peak):
    """Half width at half maximum of ``|m2|`` around ``peak`` (rad/s), one-sided if cut by the band."""
    a = np.abs(m2)
    half = a[peak] / 2.0
    lo, hi = peak, peak
    while lo > 0 and a[lo] > half:
        lo -= 1
    while hi < a.size - 1 and a[hi] > half:
        hi += 1
    sides = [w[peak] - w[lo] if a[lo] <= half else None, w[hi] - w[peak] if a[hi] <= half else None]
    sides = [s for s in sides if s]
    step = w[1] - w[0]
    return float(min(sides)) if sides else float(step * a.size / 4.0)


def _stride(settings, h, step):
    if settings["stride"] is not None:
        return int(settings["stride"])
    if settings["nodes"] is None:
        return 1
    return max(1, int(round(WINDOW_WIDTHS * h / (settings["nodes"] * step))))


def _search_pole(omega, data, guess, h, stride, settings):
    """Muller on ``1/M_RF`` from ``guess``, re-centring the node window; then the residue."""
    nodes = settings["nodes"]
    idx = nearest_nodes(omega, guess, nodes, stride)
    root = complex(guess)
    offset = 0.1 * h
    for _ in range(MAX_RECENTRE):
        x, y = omega[idx], data[idx]
        result = muller(
            lambda z, x=x, y=y: 1.0 / rational_interpolate(x, y, z)[0],
            root - offset,
            root + offset,
            root - 1j * offset,
            max_iterations=settings["max_iterations"],
            xtol=1e-11,
            max_distance=10.0 * h,
        )
        root = complex(result.root)
        offset = max(1e-6 * h, 10.0 * result.last_step)
        moved = nearest_nodes(omega, root, nodes, stride)
        if np.array_equal(moved, idx):
            break
        idx = moved
    if root.real < 0:
        root = -root.conjugate()
    if root.imag >= 0 or abs(root.real - guess.real) > 3.0 * h or abs(root.imag) > 5.0 * h:
        raise FitError(
            f"the pole found from the peak at {guess.real / (2 * np.pi):.0f} Hz, {root:.6g} rad/s, "
            "is not a damped mode of that peak (a spurious pole of the interpolant); "
            "use fewer nodes or a wider stride"
        )
    residue = _contour_residue(omega[idx], data[idx], root)
    return _Search(pole=root, residue=residue, stride=stride, half_width=h)


def _contour_residue(x, y, pole):
    """``A = (1/2 pi i) \\oint M_RF d omega`` on a circle of radius ``|Im pole|/4`` (trapezoid rule)."""
    rho = abs(pole.imag) / 4.0
    ring = rho * np.exp(2j * np.pi * np.arange(CONTOUR_POINTS) / CONTOUR_POINTS)
    values, _ = rational_interpolate(x, y, pole + ring)
    if not np.all(np.isfinite(values)):
        raise FitError(
            f"the interpolant has another pole within {rho:.3g} rad/s of {pole:.6g}; the residue "
            "is not defined there: use fewer nodes or a wider stride"
        )
    return complex(np.mean(values * ring))


def _monte_carlo_covariance(prepared, sigma, searches, draws, seed, settings):
    """Covariance over noise draws, and how many leading poles the draws reproduce.

    A pole whose search fails in more than half of the draws is not stable under the data's
    noise; it and the poles found after it (whose data depend on its subtraction) are dropped.
    """
    rng = np.random.default_rng(seed)
    omega = np.asarray(prepared.omega, dtype=float)
    positive = omega > 0
    negative = omega < 0
    samples = []
    for _ in range(draws):
        noise = (rng.standard_normal(omega.size) + 1j * rng.standard_normal(omega.size)) * sigma / np.sqrt(2.0)
        # The reflection ties the negative half to the positive one: mirror the same noise.
        noise[negative] = np.conj(noise[positive][::-1])
        noise[omega == 0] = 0.0
        found = _replay(omega, prepared.mass + noise, searches, settings)
        samples.append([[s.pole.real, s.pole.imag, s.residue.real, s.residue.imag] for s in found])
    need = max(5, (draws + 1) // 2)
    counts = np.array([len(x) for x in samples])
    kept = max((k for k in range(len(searches) + 1) if np.count_nonzero(counts >= k) >= need), default=0)
    if kept == 0:
        raise FitError(
            f"the first pole could be re-extracted in only {np.count_nonzero(counts >= 1)} of {draws} "
            "Monte-Carlo draws; it is not stable under the data's noise: use uncertainty='linearised', "
            "fewer nodes or a wider stride"
        )
    rows = np.array([np.ravel(x[:kept]) for x in samples if len(x) >= kept])
    notes = [f"uncertainty: Monte-Carlo over {rows.shape[0]} of {draws} draws"]
    if kept < len(searches):
        notes.append(
            f"dropped {len(searches) - kept} pole(s) from {searches[kept].pole.real / (2 * np.pi):.0f} Hz on: "
            "not reproducible in most Monte-Carlo draws"
        )
    return kept, np.atleast_2d(np.cov(rows, rowvar=False)), notes


def _linearised_covariance(prepared, sigma, poles, residues):
    if not prepared.noise_known:
        n_pos = prepared.omega_pos.size
        prepared = dataclasses.replace(
            prepared, sigma=sigma, sigma_pos=sigma[-n_pos:], sigma_zero=float(sigma[0]), noise_known=True
        )
    return cramer_rao(prepared, poles, residues).covariance

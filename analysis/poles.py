"""Pole extraction from an effective-mass spectrum: the robust default method.

The default method fits the mirrored pole expansion (paper Eq. pd) to the data in the
weighted least-squares sense instead of interpolating them:

1. **Start** - AAA rational approximation (Nakatsukasa, Sete & Trefethen 2018;
   ``scipy.interpolate.AAA``) of the reflected data (paper Sec. rf, ``aaa_points`` of them),
   stopped at the noise level or at ``aaa_terms`` terms. Its poles in the lower-right
   quadrant are the candidates (the mirror images are implied by the model).
2. **Spurious-pole removal** - a candidate is kept only if its pair's contribution over the
   band, its three nearest points left out, is ``min_snr`` times the noise: Froissart doublets
   have tiny residues and noise-fitting poles lift single points. Poles in the upper half
   plane are discarded; poles above the band or overdamped (``Q < 1/2``) become *background*
   pairs, at most ``max_background`` of them at the start. After a first short refinement,
   pairs that still fit single points or whose residue is below ``min_z`` std go (the latter
   only while the BIC does not rise).
3. **Refinement** - variable-projection Levenberg-Marquardt of all poles and residues on the
   positive frequencies and ``M(0) = M0`` (``analysis.refine``). A background pair above the
   band follows the broad tail of strongly damped modes there; a polynomial would need many
   terms, and a constant (option) correlates with the modes.
4. **Order selection** - a matched filter of the residual (on every grid point) against a bank
   of trial pairs (widths Q = 2.5, 8, 25 across the band, broad pairs above it) proposes the
   pair that would explain most of it, when that is more than the best of the bank's fits
   to pure noise (``2 ln S`` for ``S`` seeds), together with up to ``BATCH - 1`` further
   separate features that each pay most of their BIC price; the proposal is kept if the
   refined model lowers the Bayesian information criterion and keeps the characteristic
   residue resolved (a pole that splits the main peak into an undetermined pair is refused),
   else the best seed is tried alone. Up to ``max_rounds`` proposals (samples with many modes
   need 15-40 poles before the residual reaches the noise), stopping after ``MAX_FAILURES``
   misses in a row. The model found is then converged; should it be degenerate, the pole the
   null vector points at is dropped and the refinement resumed from where it converged (at
   most ``MAX_DROPS`` times).
5. **Uncertainty** - covariance ``(J^T J)^-1`` of the weighted residual at the solution, scaled
   by the given noise or by the residual's (Gauss-Markov; the Cramer-Rao bound of the fitted
   model, ``analysis.crb``), marginalised over the background pairs; Birge-scaled when the
   residual stays above the noise (``_misfit``). On a sample with many modes that is not the
   whole error: tiny modes under the main peak are absorbed into ``omega*`` without a trace in
   the residual, a bias of 10-30 statistical std on the plant's presets, and as much for the
   other modes and the residues. The model-order spread of each pole and residue (how far it
   moved while the search added poles, and without each small pole next to ``omega*``:
   ``_order_spread``, ``_without_small_neighbours``) is added to its variance, so that its std
   covers that bias (docs/bench/analysis.md), and so is, for ``omega*``, the distance to its
   farthest rival at the main peak (``_which_pole_spread``). For samples whose damping is
   proportional to their stiffness (option ``proportional_damping``, packings:
   docs/bench/packing.md) each pole's width beyond the damping parabola (the modes it merged,
   ``_broadening``) joins too, and the rivals become every comparable pole at the peak. For
   samples that hide modes closer than the data separate (option ``hidden_modes``) a
   resolution floor joins every pole's (``analysis.resolution_floor``).
6. **Vouching** - the characteristic pole must stand ``min_snr`` times above the noise, have a
   residue ``min_z`` std from zero and lift more than its nearest points; otherwise FitError
   ("no resonance"), never a confident pole fitted to noise. Before refusing, the fit starts
   again from AAA starts of fewer terms (``RETRY_TERMS``).
"""

from __future__ import annotations

import dataclasses
import functools
import threading
import warnings

import numpy as np
from scipy.interpolate import AAA

from effmass.analysis.errors import DegenerateModelError, FitError
from effmass.analysis.model import pole_expansion
from effmass.analysis.prepare import noise_level
from effmass.analysis.refine import degenerate_pole, refine
from effmass.analysis.resolution_floor import with_resolution_floor
from effmass.analysis.result import PARAMS_PER_POLE, assemble_fit, characteristic_index, peak_candidates

FAR = 4.0
"""Background candidates beyond ``FAR`` times the top of the band are dropped: in the band
they are indistinguishable from the nearer ones (degenerate fits)."""

MAX_FAILURES = 2
"""Residual seeds in a row that may fail to lower the BIC before the search stops."""

MAX_DROPS = 8
"""Most poles the converging refinement may drop to leave a degenerate model (each costs a
full refinement; beyond, the quick fit stands)."""

BATCH = 4
"""Most separate residual features proposed together in one round of the search."""

CONSTANT_TRIAL_RATIO = 4.0
"""Least ``chi^2/dof`` (residual twice the noise) at which the model is offered a background
constant (``_with_constant``): the plant's packings stay below it (their truncated models
leave up to 1.7 times the noise), where the constant made steel 6 % worse and glass 4 %
better (docs/bench/analysis.md); a mode on an offset leaves ~190 times the noise."""

SCATTER_TOLERANCE = 1.2
"""Largest ratio of the data's point-to-point scatter to the stated noise taken at face value:
the median estimate is good to about 3 % on 1490 points, so 1.2 is noise only beyond 6
standard errors; above it the resonance tests use the scatter (``scatter_excess``)."""

SMALL_RESIDUE = 0.1
"""Residue ratio to ``omega*``'s below which a pole next to it counts as small structure
(``_without_small_neighbours``)."""

RIVAL_SHARE = 0.6
"""Residue share of ``omega*``'s from which another candidate at the main peak is its rival
(``_which_pole_spread``): calibrated on a training set of packings (docs/bench/packing.md),
and below the 0.53 of the close-pair benchmark case, whose two modes the fit resolves."""

MIX_FULL_SHARE = 0.3
"""Residue share of ``omega*``'s from which a candidate at the main peak weighs as much as
``omega*`` in the average over which pole is ``omega*`` (``_which_pole_spread`` with
``proportional_damping``); smaller ones weigh in proportion. Chosen on the packings' training
set (docs/bench/packing.md)."""

MIX_LEAST_SHARE = 0.02
"""Least residue share of ``omega*``'s of a candidate in that average, and of a pole that sets
the damping parabola's lower envelope (``_broadening``): below it lie the plant presets'
remainder modes (1/80-1/800 of the main residue), no candidates for the largest mode, and
poorly determined widths."""

ENVELOPE_STD = 2.0
"""How many statistical std of its ``Im`` a pole may be narrower than it looks when it sets
the lower envelope of the damping parabola (``_broadening``)."""

RETRY_TERMS = (12, 8)
"""AAA term budgets from which the fit starts again, in turn, when the one from the given
budget cannot be vouched for: on packings a rich start can leave a near-degenerate cluster
at the main peak that neither converges nor lets the search start (no pole added), and
the quick fit, its residue a few std from zero, was refused for a resonance standing
1000-9000 times above the noise (6 of 132 packing fits, each fitted from 12 terms:
docs/bench/packing.md). Pure noise is refused from every start."""

QUICK_ITERATIONS = 5
"""Iterations of the first refinement, enough to tell spurious AAA poles from modes."""

SPREAD_ALLOWANCE = 2.0
"""How many statistical std of ``omega*`` its move across the model orders may span before
the excess counts as model error (``_order_spread``): quick fits of nested models differ by
about one std on data they all describe (2 keeps the pull of the synthetic preset with a
background near 1, and that of the plant's presets near 1.5, docs/bench/analysis.md)."""

DEFAULTS = {
    "aaa_points": 300,
    "aaa_terms": 20,
    "min_snr": 6.0,
    "min_z": 4.0,
    "max_background": 1,
    "max_rounds": 24,
    "max_iter": 30,
    "constant": False,
    "proportional_damping": False,
    "hidden_modes": False,
}
"""Default options of the default method (see the module docstring and docs/bench/analysis.md)."""


_WARNING_FILTERS = threading.Lock()
"""Held while AAA runs with its warning silenced: ``warnings.catch_warnings`` swaps the
process-wide filters, so two threads fitting at once (a Dask worker's threads) would restore
each other's filters mid-fit, and the silenced warning would reach a caller that turns
warnings into errors."""


def _aaa_poles(omega, values, scale_w, rtol, terms, points):
    """Poles and residues (rad/s, kg rad/s) of AAA on at most ``points`` samples of ``values``."""
    step = max(1, int(np.ceil(omega.size / points)))
    with _WARNING_FILTERS, warnings.catch_warnings():
        # Stopping at the term budget before rtol is expected on noisy data.
        warnings.simplefilter("ignore", RuntimeWarning)
        approx = AAA(omega[::step] / scale_w, values[::step], rtol=rtol, max_terms=terms, clean_up=False)
        poles = approx.poles() * scale_w
        residues = approx.residues() * scale_w
    keep = np.isfinite(poles) & np.isfinite(residues) & (poles.imag < 0) & (poles.real >= 0)
    return poles[keep], residues[keep]


def _pair_snr(prepared, poles, residues, sigma, exclude=3):
    """Each pair's contribution over the grid in noise units, its ``exclude`` nearest points
    left out.

    A pole that AAA places next to the real axis to interpolate one noisy point has a
    contribution at that point only; a resonance, however narrow, also lifts its neighbours.
    """
    w = prepared.omega_pos
    contrib = residues / (w[:, None] - poles) - np.conj(residues) / (w[:, None] + np.conj(poles))
    if exclude:
        nearest = np.searchsorted(w, poles.real)
        for k, i in enumerate(nearest):
            contrib[max(i - exclude // 2 - 1, 0) : i + exclude // 2 + 1, k] = 0.0
    return np.linalg.norm(contrib, axis=0) / sigma


def _is_background(prepared, poles):
    """Pairs that model modes outside the band: above it, or overdamped (``Q < 1/2``)."""
    return (poles.real > prepared.omega_pos[-1]) | (poles.real < np.abs(poles.imag))


def _bic(refined, n_data):
    """Bayesian information criterion of a refinement (noise known or estimated)."""
    if refined.noise_known:
        fit_term = refined.chi2
    else:
        fit_term = n_data * np.log(refined.chi2 / n_data)
    return fit_term + refined.n_params * np.log(n_data)


def _screen(prepared, poles, residues, sigma, min_snr, max_background):
    """Keep significant candidates: all in-band modes, the strongest few background pairs."""
    snr = _pair_snr(prepared, poles, residues, sigma)
    strong = snr >= min_snr
    bg = _is_background(prepared, poles)
    modes = np.flatnonzero(strong & ~bg)
    back = np.flatnonzero(strong & bg & (np.abs(poles) < FAR * prepared.omega_pos[-1]))
    back = back[np.argsort(snr[back])[::-1][:max_background]]
    return np.concatenate([poles[modes], poles[back]])



def _significance(prepared, refined, sigma):
    """``|A| / std(A)`` and the neighbour-excluded SNR (``_pair_snr``) of each fitted pair."""
    n = refined.poles.size
    var = np.diag(refined.covariance)[: PARAMS_PER_POLE * n].reshape(n, PARAMS_PER_POLE)
    z = np.abs(refined.residues) / np.sqrt(var[:, 2] + var[:, 3])
    return z, _pair_snr(prepared, refined.poles, refined.residues, sigma)


def _star(prepared, refined):
    """The characteristic pole of a refinement (rad/s), as ``assemble_fit`` will choose it
    (among the in-band modes, given their statistical std)."""
    w = prepared.omega_pos
    model = pole_expansion(w, refined.poles, refined.residues) + refined.constant
    modes = np.flatnonzero(~_is_background(prepared, refined.poles))
    if modes.size == 0:
        return refined.poles[characteristic_index(refined.poles, refined.residues, w, model.imag)]
    sd = np.sqrt(np.clip(np.diag(refined.covariance), 0.0, None))[: PARAMS_PER_POLE * refined.poles.size]
    sd = sd.reshape(-1, PARAMS_PER_POLE)[modes]
    k = characteristic_index(refined.poles[modes], refined.residues[modes], w, model.imag, sd[:, 0] + 1j * sd[:, 1])
    return refined.poles[modes[k]]


def _star_resolved(prepared, refined, min_z, previous):
    """Whether the characteristic pole is still the mode ``previous`` (rad/s) and its residue
    stays ``min_z`` std from zero.

    A pole added right under the main peak can split it into a near-degenerate pair that
    lowers the BIC a little but leaves neither residue determined; such a model cannot vouch
    for ``omega*`` (``_vouch``). A broad pole that absorbs background under the main peak can
    take over as the pole of largest residue there (a glass packing's case: docs/bench/notes.md).
    The search takes neither: an addition may move ``omega*``
    by less than its half-width, not replace it.
    """
    star = _star(prepared, refined)
    if abs(star - previous) > abs(previous.imag):
        return False
    k = int(np.flatnonzero(refined.poles == star)[0])
    var = np.diag(refined.covariance)[PARAMS_PER_POLE * k + 2 : PARAMS_PER_POLE * k + 4]
    return bool(abs(refined.residues[k]) >= min_z * np.sqrt(np.sum(var)))


def _prune(fit, prepared, refined, sigma, min_z, n_data, notes):
    """Remove spurious pairs: all that interpolate single points (``_pair_snr`` < 3) at once,
    then the weakest one (residue below ``min_z`` std) at a time while the BIC does not rise."""
    z, snr = _significance(prepared, refined, sigma)
    lonely = np.flatnonzero(snr < 3.0)
    if lonely.size and lonely.size < refined.poles.size:
        refined = _robust_refine(fit, prepared, np.delete(refined.poles, lonely))
        notes.append(f"removed {lonely.size} pole(s) fitting single points")
    bic = _bic(refined, n_data)
    while refined.poles.size > 1:
        z, _ = _significance(prepared, refined, sigma)
        weakest = int(np.argmin(z))
        if z[weakest] >= min_z:
            break
        trial = _robust_refine(fit, prepared, np.delete(refined.poles, weakest))
        if _bic(trial, n_data) > bic:
            break
        refined, bic = trial, _bic(trial, n_data)
        notes.append(f"removed an insignificant pole ({refined.poles.size} left)")
    return refined


def _seed_grid(band):
    """Trial poles for the residual search: in-band widths Q = 2.5, 8, 25 spaced by one
    half-width, and a few broad pairs above the band for the background."""
    lo, hi = band
    seeds = []
    for q in (2.5, 8.0, 25.0):
        step = 1.0 + 1.0 / (2.0 * q)
        re = lo * step ** np.arange(int(np.log(hi / lo) / np.log(step)) + 1)
        seeds.append(re - 1j * re / (2.0 * q))
    above = hi * np.array([1.2, 1.6, 2.4])
    seeds.extend([above - 1j * above / 1.4, above - 1j * above / 3.0])
    return np.concatenate(seeds)


class _Pursuit:
    """Matched filter of residuals against a fixed bank of trial pairs (``_seed_grid``).

    For each seed the chi^2 decrease ``v^T G^-1 v`` of a two-column (Re A, Im A) fit of one
    pair (paper Eq. pd) to the weighted residual. ``G`` depends on the seeds only, so it is
    computed once; each search is then two matrix-vector products.
    """

    def __init__(self, prepared):
        # All grid points: on a thinned grid a seed's noise gain is that of the thinned grid
        # while its signal gain shrinks with it, so weak features drown (docs/bench/notes.md).
        self.seeds, self.k1, self.k2, gram = _seed_bank(prepared.omega_pos.tobytes())
        self.inv_var = prepared.sigma_pos**-2.0
        self.g11, self.g22, self.g12 = (part.T @ self.inv_var for part in gram)
        self.alive = np.ones(self.seeds.size, dtype=bool)
        # Pure noise lifts the best of S seeds' two-parameter fits by about 2 ln S (the
        # largest of S chi^2(2) draws; neighbours are correlated, so a little less).
        self.noise_gain = 2.0 * np.log(self.seeds.size)

    def best(self, residual, count=1, strong=np.inf):
        """Live seeds (rad/s) that explain most of ``residual`` (kg, on ``omega_pos``), best
        first, with their chi^2 decreases: the best one, then up to ``count - 1`` more whose
        gain reaches ``strong`` and which lie two half-widths clear of every better one
        (separate features, each judged alone). ``([], [])`` when no seed is left.
        """
        r = residual * self.inv_var
        v1 = (r @ self.k1).real
        v2 = (r @ self.k2).real
        gain = (self.g22 * v1**2 - 2.0 * self.g12 * v1 * v2 + self.g11 * v2**2) / (self.g11 * self.g22 - self.g12**2)
        # Real and imaginary parts each count (2 |d|^2 / sigma^2).
        gain = np.where(self.alive, 2.0 * gain, -np.inf)
        seeds, gains = [], []
        for k in np.argsort(gain)[::-1][: 8 * count]:
            if len(seeds) == count or gain[k] == -np.inf or (seeds and gain[k] < strong):
                break
            seed = self.seeds[k]
            if all(abs(seed - s) > 2.0 * (abs(seed.imag) + abs(s.imag)) for s in seeds):
                seeds.append(seed)
                gains.append(float(gain[k]))
        return seeds, gains

    def retire(self, seed):
        """Never propose ``seed`` or its neighbours within its half-width again."""
        self.alive &= np.abs(self.seeds - seed) > np.abs(seed.imag)


@functools.lru_cache(maxsize=8)
def _seed_bank(omega_bytes):
    """Seeds of ``_seed_grid`` and their unweighted pair kernels on the grid, cached:
    a campaign fits many spectra on the same grid."""
    w = np.frombuffer(omega_bytes, dtype=float)
    seeds = _seed_grid((float(w[0]), float(w[-1])))
    g = 1.0 / (w[:, None] - seeds)
    h = 1.0 / (w[:, None] + np.conj(seeds))
    k1, k2 = g - h, 1j * (g + h)
    # conj(k) so that r @ k is the inner product sum conj(k) r.
    gram = (np.abs(k1) ** 2, np.abs(k2) ** 2, (np.conj(k1) * k2).real)
    return seeds, np.conj(k1), np.conj(k2), gram


def _trial(fit, prepared, best, seeds, n_data, min_z, star):
    """Refine the poles of ``best`` with ``seeds`` added: ``(refined, False)`` if that lowers
    the BIC and keeps ``star`` resolved (``_star_resolved``), else ``(None, miss)``.

    ``miss`` is false when the refinement had to drop a pole (a seed that duplicates one of
    the model says nothing about the structure left), true when the model did not pay. A
    degenerate batch is refused at once rather than thinned a pole per refinement: the best
    seed alone is tried next.
    """
    n = best.poles.size
    try:
        trial = (_robust_refine(fit, prepared, np.append(best.poles, seeds)) if len(seeds) == 1
                 else fit(np.append(best.poles, seeds)))
    except FitError:
        return None, True
    complete = trial.poles.size == n + len(seeds)
    if _bic(trial, n_data) < _bic(best, n_data) and _star_resolved(prepared, trial, min_z, star):
        return trial, False
    return None, complete


def _robust_refine(fit, prepared, poles, max_drops=None):
    """``fit(poles)``; when the model is degenerate, drop the pole that makes it so and retry
    (at most ``max_drops`` times, then FitError)."""
    drops = 0
    while True:
        try:
            return fit(poles)
        except FitError as exc:
            if poles.size <= 1 or drops == max_drops:
                raise
            # From where a degenerate model converged, the rest converges in a few steps.
            poles = exc.poles if isinstance(exc, DegenerateModelError) else poles
            poles = np.delete(poles, degenerate_pole(prepared, poles, fit.keywords["constant"]))
            drops += 1


def fit_default(prepared, *, aaa_points, aaa_terms, min_snr, min_z, max_background, max_rounds, max_iter, constant,
                proportional_damping, hidden_modes):
    """The default extractor on prepared data (see the module docstring for the steps).

    Parameters
    ----------
    prepared : analysis.prepare.Prepared
        Output of :func:`analysis.prepare.prepare`.
    aaa_points : int
        Most samples of the reflected data given to AAA (subsampled evenly).
    aaa_terms : int
        AAA term budget (degree + 1).
    min_snr : float
        Least contribution of a candidate pair, in noise units, to be kept.
    min_z : float
        Least ``|A| / std(A)`` of a fitted pair to be kept.
    max_background : int
        Most out-of-band pairs modelling the background.
    max_rounds : int
        Bound on the add/remove rounds of the order selection.
    max_iter : int
        Bound on the iterations of each refinement.
    constant : bool
        Whether a real constant joins the background model (off by default: an out-of-band
        pair follows a broad background better, and a constant correlates with the modes).
    proportional_damping : bool
        Whether the sample's damping is proportional to its stiffness (``B = xi K``, the
        paper's reading, as in a simulated packing): every normal mode then lies on one
        parabola, and a pole broader than it holds modes the fit merged (``_broadening``),
        which widens its std; the poles at the main peak are taken for clusters of comparable
        modes, any of which may hold the largest (``_which_pole_spread``). Off by default:
        the pole-model presets scatter their modes' damping about the parabola, and the
        terms would take that scatter for merged modes (their std of omega* 5-40 times
        larger, docs/bench/packing.md).
    hidden_modes : bool
        Whether the sample hides modes closer than the data separate (packings of many
        grains): every pole's std then gains a resolution floor
        (``analysis.resolution_floor``), which lifted the coverage of omega* on held-out
        packings of 1000 grains from 0.67-0.69 to 0.98-0.99 within 3 std. Off by default: on
        a clean mode it makes the std 30-540 times the Cramer-Rao bound (docs/bench/packing.md).

    Returns
    -------
    analysis.result.PoleFit

    Raises
    ------
    FitError
        No significant resonance in the band, or the refinement failed, from every start.
    """
    options = dict(aaa_points=aaa_points, min_snr=min_snr, min_z=min_z, max_background=max_background,
                   max_rounds=max_rounds, max_iter=max_iter, constant=constant,
                   proportional_damping=proportional_damping, hidden_modes=hidden_modes)
    first = None
    for terms in [aaa_terms] + [t for t in RETRY_TERMS if t < aaa_terms]:
        try:
            fit = _fit_from_start(prepared, aaa_terms=terms, **options)
        except FitError as exc:
            first = first or exc
            continue
        if terms == aaa_terms:
            return fit
        return dataclasses.replace(fit, notes=fit.notes + (
            f"the fit from the {aaa_terms}-term AAA start could not be vouched for: refitted from a "
            f"{terms}-term start",))
    raise first


def _fit_from_start(prepared, *, aaa_points, aaa_terms, min_snr, min_z, max_background, max_rounds, max_iter,
                    constant, proportional_damping, hidden_modes):
    """``fit_default`` from one AAA start of at most ``aaa_terms`` terms."""
    sigma = noise_level(prepared)
    notes = []
    excess = scatter_excess(prepared)
    if excess > SCATTER_TOLERANCE:
        # A resonance is declared against the noise the data show, not an optimistic one.
        sigma *= excess
        notes.append(f"the data scatter {excess:.3g} times the stated noise between neighbouring "
                     "points: the resonance tests use the scatter")
    scale_m = float(np.max(np.abs(prepared.mass_pos)))
    scale_w = float(prepared.omega_pos[-1])
    # AAA's criterion is the largest error over its points: ~2.4 sigma of pure noise for 300.
    rtol = float(np.clip(4.0 * sigma / scale_m, 1e-6, 0.5))
    poles, residues = _aaa_poles(prepared.omega, prepared.mass, scale_w, rtol, aaa_terms, aaa_points)
    start = _screen(prepared, poles, residues, sigma, min_snr, max_background)
    if not np.any(~_is_background(prepared, start)):
        raise FitError(
            f"no resonance found in {prepared.spectrum.source or 'the spectrum'}: nothing in the band "
            f"stands {min_snr:g} times above the noise ({sigma:.3g} kg); check the drive and the sensors"
        )
    notes.append(f"AAA start: {poles.size} candidate poles, {start.size} kept")
    fit = functools.partial(refine, prepared, constant=constant, max_iter=max_iter)
    n_data = 2 * prepared.omega_pos.size + (prepared.static_mass_kg is not None)
    quick = functools.partial(fit, max_iter=QUICK_ITERATIONS)
    best = _prune(quick, prepared, _robust_refine(quick, prepared, start), sigma, min_z, n_data, notes)
    accepted = []
    star = _star(prepared, best)
    pursuit = _Pursuit(prepared)
    failures = 0
    for _ in range(max_rounds):
        if failures == MAX_FAILURES:
            break
        model = pole_expansion(prepared.omega_pos, best.poles, best.residues) + best.constant
        scale = best.noise_scale**2
        seeds, gains = pursuit.best(prepared.mass_pos - model, BATCH, 3.0 * np.log(n_data) * scale)
        # Worth a refinement if one pair's linear fit explains more than noise would: the
        # refinement moves all poles and may gain much more (the BIC decides). The bar is the
        # noise, not the BIC price (3 ln n): features under the main peak that pay less alone
        # still bias omega* when left out (docs/bench/notes.md).
        if not seeds or gains[0] < pursuit.noise_gain * scale:
            break
        trial = None
        if len(seeds) > 1:
            # Separate features that each pay most of their BIC price, at once: a spectrum of
            # many modes needs tens of poles, and a refinement per pole would cost most of the fit.
            trial, _ = _trial(quick, prepared, best, seeds, n_data, min_z, star)
        if trial is None:
            seeds = seeds[:1]
            trial, miss = _trial(quick, prepared, best, seeds, n_data, min_z, star)
        # A seed that does not pay its way is not tried again, nor are its close neighbours;
        # one that does is modelled now.
        for seed in seeds:
            pursuit.retire(seed)
        if trial is None:
            failures += miss
            continue
        best, failures = trial, 0
        star = _star(prepared, best)
        accepted.append((best.poles, best.residues))
        notes.append(f"added {len(seeds)} pole(s) found in the residual ({best.poles.size} poles)")
    if best.n_iterations == QUICK_ITERATIONS:
        # Converge the model found, without the few poles that make it degenerate should it be
        # (a quick fit is no converged one: its omega* can sit several std off, docs/bench/notes.md);
        # should more be needed, or the main peak split into an undetermined pair
        # (_star_resolved), the quick fit stands.
        try:
            full = _robust_refine(fit, prepared, best.poles, MAX_DROPS)
            # Pruning trials need no converged fit; only a changed model is converged again.
            pruned = _prune(quick, prepared, full, sigma, min_z, n_data, notes)
            if pruned is not full:
                full = _robust_refine(fit, prepared, pruned.poles, MAX_DROPS)
        except FitError:
            full = None
        if full is not None and _star_resolved(prepared, full, min_z, star):
            best = full
        else:
            notes.append(
                f"the full refinement was degenerate or lost omega*: results after {QUICK_ITERATIONS} iterations"
            )
    best, ratio = _misfit(prepared, best, sigma, notes)
    if not constant and ratio > CONSTANT_TRIAL_RATIO:
        best, ratio = _with_constant(prepared, best, sigma, n_data, max_iter, min_z, notes, ratio)
    accepted += _without_small_neighbours(quick, prepared, best)
    finished = _finish(prepared, best, notes, aaa_terms)
    # Whether noise can make the main residue is judged on the statistical std, before the
    # model-order term (which measures the model, not the noise) joins it.
    _vouch(prepared, finished, sigma, min_snr, min_z, ratio)
    spread = _order_spread(finished, accepted, proportional_damping)
    return with_resolution_floor(spread) if hidden_modes else spread


def _misfit(prepared, refined, sigma, notes):
    """Scale the covariance by the excess of the residual over the noise (Birge ratio).

    ``ratio`` is ``chi^2/dof`` with the given noise, or the square of the residual's rms over
    the difference-based noise estimate (``noise_level``) when none is given. A significant
    excess (3 standard errors, ``sqrt(2/dof)``) means structure the model misses (modes the
    grid cannot resolve, an optimistic ``mass_std``): the covariance is multiplied by
    ``ratio`` and a note says so, so that the reported std follows the actual residual.
    Returns the refinement and the factor applied (1 when none).
    """
    if refined.noise_known:
        ratio = refined.chi2 / refined.dof
    else:
        ratio = (refined.noise_scale * float(np.median(prepared.sigma_pos)) / sigma) ** 2
    if (ratio - 1.0) / np.sqrt(2.0 / refined.dof) <= 3.0:
        return refined, 1.0
    notes.append(f"residual {np.sqrt(ratio):.3g} times the noise: uncertainties scaled up by that factor")
    return dataclasses.replace(refined, covariance=refined.covariance * ratio), ratio


def _with_constant(prepared, refined, sigma, n_data, max_iter, min_z, notes, ratio):
    """The model plus a real constant (the mass moving rigidly with the cup), if the constant
    lowers the BIC; else ``refined`` unchanged. Called when the residual stays above twice the
    noise (``CONSTANT_TRIAL_RATIO``).

    One damped mode on a constant offset is otherwise followed by a background pair whose tail
    cannot be flat across the band: omega* biased by 0.4 % at a residual ~190 times the noise
    (tests/analysis/test_hostile_spectra.py). Only a model that misses the data is offered
    the constant, as it correlates with broad modes where the data do not ask for it.
    """
    # A quick trial first (the converged model without the constant is compared with a less
    # converged one with it: conservative); only a constant that pays is converged.
    try:
        candidate = refine(prepared, refined.poles, constant=True, max_iter=QUICK_ITERATIONS)
    except FitError:
        return refined, ratio
    star = _star(prepared, refined)
    if _bic(candidate, n_data) >= _bic(refined, n_data) or not _star_resolved(prepared, candidate, min_z, star):
        return refined, ratio
    try:
        full = refine(prepared, candidate.poles, constant=True, max_iter=max_iter)
    except FitError:
        full = None  # the quick fit stands, as for the model without the constant
    if full is not None and _star_resolved(prepared, full, min_z, star):
        candidate = full
    notes.append(f"a background constant joined the model (lower BIC; the residual was "
                 f"{np.sqrt(ratio):.3g} times the noise)")
    return _misfit(prepared, candidate, sigma, notes)


def scatter_excess(prepared):
    """How much more the data scatter between neighbouring points than the stated noise says.

    The ratio of the difference-based noise estimate (the median of ``|fourth difference of
    M| / sigma_i``, scaled to one for white complex noise, as in
    :func:`analysis.prepare.noise_level`) to 1; 1.0 when no noise is stated. A smooth
    resonance adds almost nothing to the fourth differences, so an excess means the stated
    ``mass_std`` is too small.
    """
    if not prepared.noise_known or prepared.mass_pos.size < 5:
        return 1.0
    diff = np.abs(np.diff(prepared.mass_pos, n=4)) / prepared.sigma_pos[2:-2]
    return float(np.median(diff) / (np.sqrt(70.0) * np.sqrt(np.log(2.0))))


def _without_small_neighbours(fit, prepared, refined):
    """Poles and residues of the models without each small pole next to ``omega*``, refitted
    quickly.

    Small poles (residue under ``SMALL_RESIDUE`` of ``omega*``'s) within three half-widths of
    ``omega*`` are the structure under the main peak that the search happened to resolve; how
    far ``omega*`` moves without each is how much it depends on such structure, resolved or
    not (``_order_spread``). When the search adds several poles at once there are few
    intermediate models to show it otherwise.
    """
    star = _star(prepared, refined)
    k_star = int(np.flatnonzero(refined.poles == star)[0])
    a_star = abs(refined.residues[k_star])
    near = np.flatnonzero((np.abs(refined.poles.real - star.real) < 3.0 * abs(star.imag))
                          & (np.abs(refined.residues) < SMALL_RESIDUE * a_star))
    models = []
    for k in near[near != k_star]:
        try:
            trial = fit(np.delete(refined.poles, k))
            models.append((trial.poles, trial.residues))
        except FitError:
            continue
    return models


def _which_pole_spread(fit, residues_agree, clusters):
    """The variance (rad/s)^2 that the choice of the pole for ``omega*`` adds to its ``Re`` and
    ``Im`` alike, and how many other candidates entered.

    The candidates are the poles the rule could take (``result.peak_candidates``: resonant, at
    the main peak, broadened or not: a broadened pole passed over may hold the dominant mode).
    A *rival* holds ``RIVAL_SHARE`` of ``omega*``'s residue or more: between residues that
    close the rule, not the data, decides, and the std spans the farthest rival.

    With ``clusters`` (``proportional_damping``: a sample of many comparable modes) the fitted
    poles at the peak are clusters of modes closer than the data separate, their residues sums
    over the clusters; which cluster holds the largest single mode, the paper's ``omega*``, the
    data do not decide (the Cramer-Rao bound with the neighbouring modes free is singular;
    packings: docs/bench/packing.md). Each candidate is then a model of ``omega*`` the data
    cannot reject, and the variance is the mean squared distance over them: ``omega*`` weighs
    1, another candidate ``min(1, share / MIX_FULL_SHARE)`` (``share`` its residue over
    ``omega*``'s, from ``MIX_LEAST_SHARE``), or, where the models the order search visited
    agree on ``omega*``'s residue (``residues_agree``: resolved modes, whose residues are their
    own), a rival 1 and any other 0. The distance is |complex|: a cluster's mode may lie
    anywhere within it (separate moments of ``Re`` and ``Im`` left a packing's ``Im`` 10 std
    off). Without ``clusters`` a weak candidate is no model of ``omega*``: on the pole-model
    presets it widened the std of a steel run 20 times (the main mode dominates there).
    """
    w = 2.0 * np.pi * fit.f_hz
    k = fit.star_index
    share = np.abs(fit.residues) / abs(fit.residues[k])
    candidates = peak_candidates(fit.poles, fit.residues, w, fit.reconstructed.imag)
    distance2 = np.abs(fit.poles - fit.omega_star) ** 2
    if not clusters:
        rivals = candidates & (share >= RIVAL_SHARE)
        rivals[k] = False
        return (float(np.max(distance2[rivals])) if np.any(rivals) else 0.0), int(np.count_nonzero(rivals))
    if residues_agree:
        weight = np.where(candidates & (share >= RIVAL_SHARE), 1.0, 0.0)
    else:
        weight = np.where(candidates & (share >= MIX_LEAST_SHARE), np.minimum(1.0, share / MIX_FULL_SHARE), 0.0)
    weight[k] = 1.0
    return float(np.sum(weight * distance2) / np.sum(weight)), int(np.count_nonzero(weight)) - 1


def _broadening(fit):
    """How much broader each pole is than the damping parabola's lower envelope, rad/s (>= 0).

    With one damping law for all modes (paper Eq. quadratic, ``B = xi K``) every normal mode
    lies on ``|Im omega| = (xi/2) |omega|^2``, and a fitted pole that merges modes closer than
    the data separate is broader than that, by about the spread of the modes it merged: the
    packing's mode the pole stands for lies within that distance of it, in ``Re`` as in ``Im``
    (its ``Im`` on the parabola). Merging only broadens, so ``xi`` is the envelope from below:
    the least ``2 (|Im omega_n| + ENVELOPE_STD std) / |omega_n|^2`` over the poles holding
    ``MIX_LEAST_SHARE`` of ``omega*``'s residue or more (the median parabola of
    ``result.broadened_poles`` sits inside the merged widths and left packing fits 4-24 std
    off, docs/bench/packing.md). The statistical std, not the final one, as the final one
    includes this term.
    """
    a = np.abs(fit.residues)
    significant = a >= MIX_LEAST_SHARE * a[fit.star_index]
    w2 = np.abs(fit.poles) ** 2
    narrowest = 2.0 * (np.abs(fit.poles.imag) + ENVELOPE_STD * np.abs(fit.pole_std.imag)) / w2
    xi = float(np.min(narrowest[significant]))
    return np.clip(np.abs(fit.poles.imag) - 0.5 * xi * w2, 0.0, None)


def _order_spread(fit, accepted, proportional_damping=False):
    """Add the model-order error of every pole and residue to the covariance.

    On a sample with many modes the model is always truncated: tiny modes under a peak, with
    its width, are absorbed into its pole and leave no trace in the residual (chi^2/dof ~ 1
    with omega* off by 10-30 statistical std on the plant's presets, and the secondary modes
    by as much, see docs/bench/analysis.md). How far a pole moves while the order search adds
    poles, or when a small pole next to ``omega*`` is left out, measures how much it depends
    on the structure the model leaves out. For each fitted pole, ``d`` is the largest distance
    to its counterpart (the nearest pole, if within the fitted pole's half-width) in the models
    of ``accepted`` (``(poles, residues)`` of those the search accepted, not the start, a quick
    fit of AAA's poles, and of ``_without_small_neighbours``); ``omega*`` always has one. With
    ``s`` its statistical std, the excess ``d^2 - (SPREAD_ALLOWANCE s)^2`` (the part of the
    move that the noise cannot make) is added to the variance of both ``Re`` and ``Im``; the
    residue is treated alike. Where the models agree to within the noise (spectra of a few
    resolved modes) the statistical std stands. It is an upper estimate: on the plant's
    packings the std of ``omega*`` so obtained is about twice the actual error. The variance
    from the choice of ``omega*`` among the poles at the main peak (``_which_pole_spread``,
    told whether the models agreed on its residue) and, with ``proportional_damping``, each
    pole's width beyond the damping parabola (``_broadening``: the modes it merged), squared,
    are added to the variances of ``Re`` and ``Im``.
    """
    cov = np.array(fit.covariance)
    pole_std, residue_std = np.array(fit.pole_std), np.array(fit.residue_std)
    star_move = 0.0
    residues_agree = True
    for k, (pole, residue) in enumerate(zip(fit.poles, fit.residues)):
        reach = np.inf if k == fit.star_index else abs(pole.imag)
        moves = []
        for poles, residues in accepted:
            j = int(np.argmin(np.abs(poles - pole)))
            if abs(poles[j] - pole) < reach:
                moves.append((abs(poles[j] - pole), abs(residues[j] - residue)))
        if not moves:
            continue
        d_pole, d_residue = np.max(moves, axis=0)
        i = PARAMS_PER_POLE * k
        for offset, d, std in ((0, d_pole, pole_std[k]), (2, d_residue, residue_std[k])):
            excess = d**2 - (SPREAD_ALLOWANCE * abs(std)) ** 2
            if excess > 0.0:
                cov[i + offset, i + offset] += excess
                cov[i + offset + 1, i + offset + 1] += excess
                if k == fit.star_index and offset == 2:
                    residues_agree = False
        pole_std[k] = np.sqrt(cov[i, i]) + 1j * np.sqrt(cov[i + 1, i + 1])
        residue_std[k] = np.sqrt(cov[i + 2, i + 2]) + 1j * np.sqrt(cov[i + 3, i + 3])
        if k == fit.star_index and d_pole**2 > (SPREAD_ALLOWANCE * abs(fit.omega_star_std)) ** 2:
            star_move = d_pole
    notes = fit.notes
    broadening = _broadening(fit) if proportional_damping else np.zeros(fit.poles.size)
    for k in np.flatnonzero(broadening):
        i = PARAMS_PER_POLE * k
        cov[i, i] += broadening[k] ** 2
        cov[i + 1, i + 1] += broadening[k] ** 2
        pole_std[k] = np.sqrt(cov[i, i]) + 1j * np.sqrt(cov[i + 1, i + 1])
    if broadening[fit.star_index]:
        notes += (f"omega* is {broadening[fit.star_index] / (2 * np.pi):.3g} Hz broader than the damping "
                  "parabola (unresolved modes): added to its std",)
    moment, n_candidates = _which_pole_spread(fit, residues_agree, proportional_damping)
    if n_candidates:
        i = PARAMS_PER_POLE * fit.star_index
        cov[i, i] += moment
        cov[i + 1, i + 1] += moment
        pole_std[fit.star_index] = np.sqrt(cov[i, i]) + 1j * np.sqrt(cov[i + 1, i + 1])
        why = (f"residues within {1 - RIVAL_SHARE:.0%}" if residues_agree or not proportional_damping
               else "residues model-dependent")
        notes += (f"{n_candidates} other pole(s) at the main peak may hold the largest mode ({why}): "
                  "their spread about omega* added to its std",)
    for arr in (cov, pole_std, residue_std):
        arr.setflags(write=False)
    if star_move:
        notes += (f"omega* moved by up to {star_move / (2 * np.pi):.3g} Hz across the model orders: added to its std",)
    return dataclasses.replace(fit, covariance=cov, pole_std=pole_std, residue_std=residue_std,
                               omega_star_std=complex(pole_std[fit.star_index]), notes=notes)


def _vouch(prepared, fit, sigma, min_snr, min_z, misfit=1.0):
    """FitError unless the characteristic pole is a resonance the data resolve.

    It must stand ``min_snr`` times above the noise over the band (a chi^2 gain of about
    ``2 min_snr^2``, far beyond what the best of the band's worth of noise-fitting poles
    reaches), have a residue ``min_z`` standard deviations from zero, and lift more than the
    three grid points next to it. Whether noise can make the residue is judged on the noise:
    the std is taken without the Birge factor ``misfit`` (``_misfit``), which measures the
    model's misfit (a main mode 8e4 times above the noise was refused for it).
    """
    k = fit.star_index
    pole, residue = fit.poles[k : k + 1], fit.residues[k : k + 1]
    z = abs(residue[0]) * np.sqrt(misfit) / np.hypot(fit.residue_std[k].real, fit.residue_std[k].imag)
    total = _pair_snr(prepared, pole, residue, sigma, exclude=0)[0]
    spread = _pair_snr(prepared, pole, residue, sigma)[0]
    if total < min_snr or spread < 3.0 or not z >= min_z:
        raise FitError(
            f"no resonance found in {prepared.spectrum.source or 'the spectrum'}: the strongest pole "
            f"({fit.omega_star / (2 * np.pi):.6g} Hz) stands {total:.3g} times above the noise with a "
            f"residue {z:.3g} std from zero, which noise alone can produce; check the drive and sensors"
        )


def _finish(prepared, refined, notes, aaa_terms):
    """Split modes from background and assemble the :class:`PoleFit`."""
    bg = _is_background(prepared, refined.poles)
    if not np.any(~bg):
        raise FitError(
            f"no resonance left in the band of {prepared.spectrum.source or 'the spectrum'} after the "
            "refinement: all poles are outside it or overdamped; the data look like noise or background"
        )
    modes = np.flatnonzero(~bg)
    idx = (PARAMS_PER_POLE * modes[:, None] + np.arange(PARAMS_PER_POLE)).ravel()
    cov = refined.covariance[np.ix_(idx, idx)]
    if np.any(bg):
        notes.append(f"{np.count_nonzero(bg)} out-of-band pole pair(s) model the background")
    return assemble_fit(
        prepared,
        refined.poles[modes],
        refined.residues[modes],
        method=f"default (AAA {aaa_terms} terms + least squares)",
        covariance=cov,
        background_poles=refined.poles[bg],
        background_residues=refined.residues[bg],
        background_constant=refined.constant,
        n_params=refined.n_params,
        notes=notes + ([f"background constant {refined.constant:.4g} kg"] if refined.constant else []),
    )

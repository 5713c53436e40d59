"""Odd random-phase multisines and the effective mass measured with them, line by line.

Excitation (system-identification practice, Pintelon & Schoukens, *System Identification*,
ch. 3-4): a periodic signal of period ``T = 1/f0``

    u(t) = sum_{k in K} A_k cos(2 pi k f0 t + phi_k),

with ``K`` odd harmonics only (``f0 = 5 Hz``: lines at 105, 115, ... Hz, a 10 Hz grid), random
phases ``phi_k`` and, in every group of ``group`` consecutive odd lines, one left out at
random: those and the even lines are **detection lines**. A nonlinearity of even order
puts power on the even lines, one of odd order on the odd ones, so the power found at
detection lines above the noise measures the nonlinear distortion per band; the excited
lines give the best linear approximation.

Estimation from ``P`` steady-state periods of force ``F`` and acceleration ``a``: the DFT of
each period at line ``k``, ``F_p(k)``, ``a_p(k)``; averages ``F(k)``, ``a(k)`` over periods, and

    M(k) = F(k) / a(k) - M_c,
    var M(k) = (var F + |M + M_c|^2 var a - 2 Re[conj(M + M_c) cov(F, a)]) / (P |a|^2)

(first-order propagation; ``var X = sum_p |X_p - X|^2 / (P - 1)``, per period). What repeats
in every period but is no linear response (nonlinear distortion) does not show in that scatter; its level at the
detection lines of each band, above their noise, is added to the variance of every line of
the band (for ``F`` and for ``a``, propagated alike): the std is that of the best linear
approximation, not of the noise alone (Pintelon & Schoukens, ch. 3). At a detection
line ``j`` the distortion level is ``|F(j)|^2`` against its noise ``var F(j) / P``: in a band,
``D = mean_j |F(j)|^2`` over the noise ``N = mean_j var F(j) / P``; without distortion ``D/N``
is ``1 +- sqrt((1 + 1/(P - 1)) / n_j)`` (``D`` and ``N`` each from ``n_j`` lines, ``N`` with
``P - 1`` periods' scatter), so a band is flagged where ``D/N`` is ``z`` of those above 1.

The scope's sample clock is not the generator's: a scope clock fast by ``e`` (a few ppm)
takes ``n (1 + e)`` samples per period, so the lines drift by ``2 pi k e`` per period and, in
a rectangular window of ``n`` samples, leak onto every other line by about ``e`` of their
amplitude, more than the noise on the detection lines. ``e`` is estimated from the drift of the
acceleration's lines from period to period (`clock_drift`); the lines are then moved onto the
generator's grid (`_on_generator_grid`) before the estimation above.

Crest factor (peak / rms): minimised by the iterative clipping of Van der Ouderaa, Schoukens and
Renneboog (1988): clip the time signal at a fraction of its peak, keep the phases of its
spectrum at the excited lines, restore their amplitudes, repeat.

All functions are pure; the results are immutable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from effmass.analysis.errors import AnalysisError

DEFAULT_F0_HZ = 5.0
DETECTION_GROUP = 4
FLAG_Z = 3.0
"""Standard errors of ``D/N`` above 1 at which a band's distortion is flagged."""


@dataclass(frozen=True)
class Multisine:
    """One period of an odd random-phase multisine.

    Attributes
    ----------
    f0_hz : float
        Frequency resolution ``1/T``, Hz.
    lines : ndarray of int
        Excited harmonics ``k`` (odd), ascending.
    detection_odd : ndarray of int
        Odd harmonics in the band left unexcited.
    amplitudes, phases : ndarray of float
        ``A_k`` (relative, ``max = 1``) and ``phi_k`` (rad) of the excited lines.
    """

    f0_hz: float
    lines: np.ndarray
    detection_odd: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.lines * self.f0_hz

    @property
    def period_s(self) -> float:
        return 1.0 / self.f0_hz

    def samples(self, n: int) -> np.ndarray:
        """One period sampled at ``n`` points (``t_i = i T / n``), scaled to peak 1."""
        if n <= 2 * int(self.lines.max()):
            raise AnalysisError(f"{n} samples per period do not resolve harmonic "
                                f"{int(self.lines.max())}; give more than {2 * int(self.lines.max())}")
        spectrum = np.zeros(n // 2 + 1, complex)
        spectrum[self.lines] = self.amplitudes * np.exp(1j * self.phases)
        x = np.fft.irfft(spectrum, n)
        return x / np.max(np.abs(x))

    def crest_factor(self, n: int | None = None) -> float:
        """Peak over rms of one period (``n`` samples, default 8 per highest line)."""
        x = self.samples(n or 8 * int(self.lines.max()))
        return float(np.max(np.abs(x)) / np.sqrt(np.mean(x**2)))


def odd_multisine(start_hz: float, stop_hz: float, f0_hz: float = DEFAULT_F0_HZ, *,
                  group: int = DETECTION_GROUP, seed: int = 0) -> Multisine:
    """An odd random-phase multisine with flat amplitudes over ``start_hz..stop_hz``.

    Parameters
    ----------
    start_hz, stop_hz : float
        Band, Hz; the odd harmonics of ``f0_hz`` inside it are candidates.
    f0_hz : float
        Frequency resolution (1 / period), Hz.
    group : int
        One odd line in each group of ``group`` is left out (a detection line); 0: none.
    seed : int
        Seeds the phases and the choice of detection lines.

    Returns
    -------
    Multisine

    Raises
    ------
    AnalysisError
        An empty band or a non-positive resolution.
    """
    if not (f0_hz > 0 and 0 < start_hz < stop_hz):
        raise AnalysisError(f"multisine band {start_hz}..{stop_hz} Hz at {f0_hz} Hz resolution: "
                            "give 0 < start < stop and a positive resolution")
    k = np.arange(int(np.ceil(start_hz / f0_hz)), int(np.floor(stop_hz / f0_hz)) + 1)
    odd = k[k % 2 == 1]
    if odd.size < 2:
        raise AnalysisError(f"no odd harmonic of {f0_hz} Hz lies in {start_hz}..{stop_hz} Hz")
    rng = np.random.default_rng(seed)
    keep = np.ones(odd.size, bool)
    if group:
        for g in range(0, odd.size, group):
            members = np.arange(g, min(g + group, odd.size))
            if members.size == group:
                keep[rng.choice(members)] = False
    lines = odd[keep]
    phases = rng.uniform(0, 2 * np.pi, lines.size)
    return Multisine(float(f0_hz), lines, odd[~keep], np.ones(lines.size), phases)


def minimise_crest_factor(ms: Multisine, n: int | None = None, iterations: int = 60,
                          clip: float = 0.85) -> Multisine:
    """Lower the crest factor by iterative clipping (module docstring); the amplitudes and
    lines stay, the phases change. Returns the best multisine met."""
    n = n or 8 * int(ms.lines.max())
    best, best_cf = ms, ms.crest_factor(n)
    phases = ms.phases
    for _ in range(iterations):
        spectrum = np.zeros(n // 2 + 1, complex)
        spectrum[ms.lines] = ms.amplitudes * np.exp(1j * phases)
        x = np.fft.irfft(spectrum, n)
        peak = np.max(np.abs(x))
        clipped = np.clip(x, -clip * peak, clip * peak)
        phases = np.angle(np.fft.rfft(clipped)[ms.lines])
        trial = Multisine(ms.f0_hz, ms.lines, ms.detection_odd, ms.amplitudes, phases)
        cf = trial.crest_factor(n)
        if cf < best_cf:
            best, best_cf = trial, cf
    return best


@dataclass(frozen=True)
class PeriodSpectra:
    """Per-period line phasors of force and acceleration, their clock drift taken out.

    Attributes
    ----------
    force, accel : ndarray of complex, shape (P, L)
        At the excited lines (N and m/s^2, peak amplitude, ``exp(-i omega t)`` convention).
    force_det, accel_det : ndarray of complex, shape (P, D)
        At the detection lines.
    detection : ndarray of int
        Harmonic numbers of the detection lines.
    clock_error, clock_error_std : float
        The scope's sample clock against the generator's (relative; 1e-6: the scope's clock
        1 ppm fast), as estimated from the acceleration's drift, and its std.
    """

    force: np.ndarray
    accel: np.ndarray
    force_det: np.ndarray
    accel_det: np.ndarray
    detection: np.ndarray
    clock_error: float
    clock_error_std: float

    @property
    def periods(self) -> int:
        return self.force.shape[0]

    def drop(self, leading: int) -> PeriodSpectra:
        """Without the first ``leading`` periods (a transient's)."""
        return PeriodSpectra(self.force[leading:], self.accel[leading:], self.force_det[leading:],
                             self.accel_det[leading:], self.detection, self.clock_error,
                             self.clock_error_std)


TAYLOR_TOL = 1e-9
"""Bound on the relative error of the truncated Taylor step of `_phasors`."""


def _phasors(periods: np.ndarray, lines: np.ndarray, clock_error: float) -> np.ndarray:
    """Per-period phasors ``(P, len(lines))`` of ``periods`` (shape (P, n)) at
    ``k / (1 + e)`` cycles per ``n`` samples, each referred to the record's start.

    A scope clock fast by ``e`` takes ``n (1 + e)`` samples per period of the generator, so
    its line ``k`` is at ``k (1 + g)`` cycles per ``n`` samples, ``g = -e / (1 + e)``;
    evaluated there, its leakage onto the other lines is of order ``e`` (not ``k e``).
    ``sum_j x_j exp(-2 pi i k (1 + g) j / n)`` is the DFT of ``x_j`` times a Taylor series in
    ``-2 pi i k g j / n`` (one DFT of ``j^q x_j`` per order ``q``, until the next term is below
    ``TAYLOR_TOL``); period ``p`` starts ``2 pi k g p`` later in the line's phase, taken out.
    The DFT's ``exp(-i w t)``, for ``x = Re[X e^{-iwt}]``, gives ``X = conj(2 DFT / n)``."""
    p, n = periods.shape
    g = -clock_error / (1.0 + clock_error)
    spectra = np.fft.rfft(periods, axis=1)[:, lines]
    step = -2j * np.pi * lines * g / n
    reach = float(np.max(np.abs(step), initial=0.0)) * n
    weighted, term, order = periods, np.ones(lines.size, complex), 0
    while reach ** (order + 1) / math.factorial(order + 1) > TAYLOR_TOL:
        order += 1
        weighted = weighted * np.arange(n)
        term = term * step / order
        spectra = spectra + term * np.fft.rfft(weighted, axis=1)[:, lines]
    drift = np.exp(-2j * np.pi * np.outer(np.arange(p), lines * g))
    return np.conj(2.0 * spectra * drift / n)



def _locked_phasors(periods: np.ndarray, *line_sets: np.ndarray) -> tuple[np.ndarray, ...]:
    """`_phasors` of ``periods`` on the generator's grid (clock error 0) at each of
    ``line_sets``, from one DFT of the periods."""
    spectrum = np.conj(2.0 * np.fft.rfft(periods, axis=1) / periods.shape[1])
    return tuple(spectrum[:, lines] for lines in line_sets)


def _on_generator_grid(periods: np.ndarray, lines: np.ndarray, clock_error: float) -> np.ndarray:
    """``periods`` (shape (P, n), the scope's samples) with their excited lines moved onto the
    generator's sample grid: the record exactly periodic in its lines again.

    Evaluated where they are (`_phasors`), lines still leak onto every other line by about
    ``e`` of their amplitude whatever the distance (a rectangular window over a non-whole
    number of cycles): together more than the noise on the detection lines. So the lines'
    mean phasors ``B_k`` give their model at the scope's instants, period ``p``, sample ``j``:
    ``Re sum_k B_k exp(2 pi i k g p) exp(2 pi i k (1 + g) j / n)`` (a Taylor series in ``j``
    as in `_phasors`), which is replaced by the same lines at the generator's instants
    ``Re sum_k B_k exp(2 pi i k j / n)``. What is not a line (noise, distortion) stays where
    it was: its own leakage is ``e`` of itself."""
    p, n = periods.shape
    g = -clock_error / (1.0 + clock_error)
    b = np.conj(_phasors(periods, lines, clock_error).mean(axis=0))
    step = 2j * np.pi * lines * g / n
    reach = float(np.max(np.abs(step), initial=0.0)) * n
    out = np.array(periods, dtype=float)
    spectrum = np.zeros(n // 2 + 1, complex)
    spectrum[lines] = 0.5 * n * b
    out += np.fft.irfft(spectrum, n)
    powers = np.ones(n)
    order = 0
    while True:
        spectrum = np.zeros((p, n // 2 + 1), complex)
        spectrum[:, lines] = (0.5 * n * b * step ** order / math.factorial(order)
                              * np.exp(2j * np.pi * np.outer(np.arange(p), lines * g)))
        out -= powers * np.fft.irfft(spectrum, n, axis=1)
        if reach ** (order + 1) / math.factorial(order + 1) <= TAYLOR_TOL:
            return out
        order += 1
        powers = powers * np.arange(n)


def clock_drift(accel, n_per_period: int, ms: Multisine) -> tuple[float, float]:
    """The scope's clock error against the generator's from whole periods of ``accel``.

    Each excited line ``k`` of the phasors turns by ``2 pi k s``, ``s = e / (1 + e)``, from one
    period of ``n`` samples to the next (`_phasors`); ``s`` is the weighted least-squares slope
    of those turns against ``k`` (weights ``|sum_p conj(X_p) X_{p+1}|``, the lines' power), its
    std from the scatter about the slope and, added to it, ``2 e^2``: evaluated on the
    generator's grid, the other lines leak onto each by about ``e`` of their amplitude, with
    their own drift, which biases the slope by about ``1.5 e^2`` (seen on known offsets; 6e-12
    at 2 ppm, immaterial to M but a few times the noise's std at the rig's noise). The turns
    must stay within +-pi: ``|e| < 1 / (2 k_max)`` (1.7e-4 for lines up to 15 kHz at 5 Hz).

    Returns
    -------
    (clock_error, std) : tuple of float
    """
    periods = np.asarray(accel, float).reshape(-1, int(n_per_period))
    if periods.shape[0] < 2:
        raise AnalysisError("the clock drift needs two or more whole periods")
    x = _phasors(periods, ms.lines, 0.0)
    turn = np.sum(np.conj(x[:-1]) * x[1:], axis=0)
    w, phi, k = np.abs(turn), np.angle(turn), ms.lines.astype(float)
    slope = np.sum(w * k * phi) / np.sum(w * k * k)
    var = np.sum(w * (phi - slope * k) ** 2) / max(k.size - 1, 1) / np.sum(w * k * k)
    s = slope / (2 * np.pi)
    e = s / (1 - s)
    return float(e), float(np.hypot(np.sqrt(var) / (2 * np.pi) / (1 - s) ** 2, 2 * e * e))


def period_spectra(force, accel, n_per_period: int, ms: Multisine, *,
                   clock_error: float | None = None) -> PeriodSpectra:
    """The per-period phasors of whole periods of ``force`` and ``accel`` (N, m/s^2; the
    record starting at a period's start), at the lines as the scope's clock sees them.

    Parameters
    ----------
    force, accel : array_like of float
        ``P * n_per_period`` samples each (``P >= 2``).
    n_per_period : int
        Samples per period (of the scope's clock).
    ms : Multisine
    clock_error : float, optional
        The scope's clock error, if known (locked clocks: 0); default: from `clock_drift`.

    Raises
    ------
    AnalysisError
        Fewer than two periods, or a length that is not whole periods.
    """
    f = np.asarray(force, float)
    a = np.asarray(accel, float)
    n = int(n_per_period)
    if f.shape != a.shape or f.size % n or f.size // n < 2:
        raise AnalysisError(f"{f.size} force and {a.size} acceleration samples are not two or "
                            f"more whole periods of {n} samples; record whole periods")
    lines = ms.lines
    det = np.sort(np.concatenate([ms.detection_odd,
                                  np.arange(lines.min() + 1, lines.max(), 2)]))
    if clock_error is None:
        e, e_std = clock_drift(a, n, ms)
    else:
        e, e_std = float(clock_error), 0.0
    fp, ap = f.reshape(-1, n), a.reshape(-1, n)
    if e != 0.0:
        fp, ap = _on_generator_grid(fp, lines, e), _on_generator_grid(ap, lines, e)
    force_lines, force_det = _locked_phasors(fp, lines, det)
    accel_lines, accel_det = _locked_phasors(ap, lines, det)
    return PeriodSpectra(force_lines, accel_lines, force_det, accel_det, det, e, e_std)


def join(parts) -> PeriodSpectra:
    """The periods of several records of the same steady state, one after the other (each
    referred to its own start: a record starts at a period's start)."""
    parts = list(parts)
    w = np.array([1.0 / max(p.clock_error_std, 1e-300) ** 2 for p in parts])
    e = float(np.sum(w * [p.clock_error for p in parts]) / np.sum(w))
    return PeriodSpectra(*(np.concatenate([getattr(p, name) for p in parts])
                           for name in ("force", "accel", "force_det", "accel_det")),
                         parts[0].detection, e, float(1.0 / np.sqrt(np.sum(w))))


TRANSIENT_Z = 4.0
"""Standard errors above 1 at which a period's departure from the later ones counts as a
transient (`transient_periods`)."""


def transient_periods(spectra: PeriodSpectra, z: float = TRANSIENT_Z) -> int:
    """How many leading periods still carry the start's transient.

    Period ``p`` against the mean of the periods after it, at the excited lines of force and
    acceleration: ``T = sum_k |X_p - mean|^2 / sum_k v_k (1 + 1/m)`` (``v_k`` the per-period
    variance of the ``m`` later periods) is ``1`` within ``sqrt(m / ((m - 1) K))`` when only
    noise differs (``K = (sum v)^2 / sum v^2`` the lines that count); a period above
    ``1 + z`` of those is a transient's, and so is every period before it. Two periods must
    stay to compare against; ``P - 2`` means the record may not have settled at all.
    """
    leading = 0
    for p in range(spectra.periods - 2):
        for x in (spectra.force, spectra.accel):
            rest = x[p + 1:]
            m = rest.shape[0]
            v = np.sum(np.abs(rest - rest.mean(axis=0)) ** 2, axis=0) / (m - 1) * (1 + 1 / m)
            t = np.sum(np.abs(x[p] - rest.mean(axis=0)) ** 2) / np.sum(v)
            lines = np.sum(v) ** 2 / np.sum(v**2)
            if t > 1 + z * np.sqrt(m / ((m - 1) * lines)):
                leading = p + 1
    return leading


@dataclass(frozen=True)
class LineEstimate:
    """The effective mass per excited line and the distortion per band.

    Attributes
    ----------
    f_hz : ndarray
        Excited line frequencies, Hz.
    mass, mass_std : ndarray
        ``M`` (complex kg) and its complex-noise std (kg) per line.
    force, accel : ndarray of complex
        Period-averaged force (N) and acceleration (m/s^2) amplitudes per line (phasors in the
        ``exp(-i omega t)`` convention, amplitude = peak).
    band_edges_hz : ndarray
        Edges of the distortion bands, Hz (``n_bands + 1``).
    distortion_ratio : ndarray
        ``D/N`` per band (module docstring); NaN where a band has no detection line.
    distortion_flagged : ndarray of bool
        Bands whose distortion exceeds the noise (``D/N`` ``FLAG_Z`` std above 1).
    distortion_rel : ndarray
        ``sqrt(max(D - N, 0))`` over the band's mean ``|F|`` at the excited lines: the
        distortion's size relative to the signal, per band.
    periods : int
        Periods averaged.
    clock_error, clock_error_std : float
        The scope's clock against the generator's (`PeriodSpectra`).
    """

    f_hz: np.ndarray
    mass: np.ndarray
    mass_std: np.ndarray
    force: np.ndarray
    accel: np.ndarray
    band_edges_hz: np.ndarray
    distortion_ratio: np.ndarray
    distortion_flagged: np.ndarray
    distortion_rel: np.ndarray
    periods: int
    clock_error: float = 0.0
    clock_error_std: float = 0.0


def estimate_lines(force, accel, n_per_period: int, ms: Multisine, *, cup_mass_kg=0.0,
                   band_edges_hz=None, clock_error: float | None = None) -> LineEstimate:
    """``M`` per excited line from whole periods of force and acceleration (module docstring):
    `lines_from_spectra` of `period_spectra`.

    Parameters
    ----------
    force, accel : array_like of float
        ``P * n_per_period`` samples each, N and m/s^2, starting at a period boundary, after
        the settle.
    n_per_period : int
        Samples per period.
    ms : Multisine
        The excitation (its lines and detection lines).
    cup_mass_kg : float or array_like
        ``M_c`` (kg), constant or per excited line.
    band_edges_hz : array_like, optional
        Edges of the distortion bands (default: 8 bands of equal log width over the lines).
    clock_error : float, optional
        As for `period_spectra`.

    Returns
    -------
    LineEstimate

    Raises
    ------
    AnalysisError
        Fewer than two periods, or a length that is not whole periods.
    """
    return lines_from_spectra(period_spectra(force, accel, n_per_period, ms,
                                             clock_error=clock_error),
                              ms, cup_mass_kg=cup_mass_kg, band_edges_hz=band_edges_hz)


def lines_from_spectra(spectra: PeriodSpectra, ms: Multisine, *, cup_mass_kg=0.0,
                       band_edges_hz=None) -> LineEstimate:
    """``M`` per excited line and the distortion per band from per-period phasors (module
    docstring; arguments as for `estimate_lines`).

    Raises
    ------
    AnalysisError
        Fewer than two periods.
    """
    p = spectra.periods
    if p < 2:
        raise AnalysisError(f"{p} period(s) after the settle: average two or more")
    lines, det = ms.lines, spectra.detection
    fp, ap = spectra.force, spectra.accel
    fm, am = fp.mean(axis=0), ap.mean(axis=0)
    var_f = np.sum(np.abs(fp - fm) ** 2, axis=0) / (p - 1)
    var_a = np.sum(np.abs(ap - am) ** 2, axis=0) / (p - 1)
    cov = np.sum((fp - fm) * np.conj(ap - am), axis=0) / (p - 1)
    ratio = fm / am
    var_m = (var_f + np.abs(ratio) ** 2 * var_a - 2 * np.real(np.conj(ratio) * cov)) / (p * np.abs(am) ** 2)
    mass = ratio - np.asarray(cup_mass_kg, float)
    fd, ad = spectra.force_det, spectra.accel_det
    d_level = np.abs(fd.mean(axis=0)) ** 2
    d_noise = np.sum(np.abs(fd - fd.mean(axis=0)) ** 2, axis=0) / (p - 1) / p
    a_excess = np.maximum(np.abs(ad.mean(axis=0)) ** 2
                          - np.sum(np.abs(ad - ad.mean(axis=0)) ** 2, axis=0) / (p - 1) / p, 0)
    f_lines, f_det = lines * ms.f0_hz, det * ms.f0_hz
    if band_edges_hz is None:
        edges = np.geomspace(f_lines[0], f_lines[-1] * (1 + 1e-9), 9)
    else:
        edges = np.asarray(band_edges_hz, float)
    nb = edges.size - 1
    ratio_b, flagged, rel = np.full(nb, np.nan), np.zeros(nb, bool), np.full(nb, np.nan)
    for b in range(nb):
        in_det = (f_det >= edges[b]) & (f_det < edges[b + 1])
        in_lin = (f_lines >= edges[b]) & (f_lines < edges[b + 1])
        if not np.any(in_det) or not np.any(in_lin):
            continue
        level, noise = float(np.mean(d_level[in_det])), float(np.mean(d_noise[in_det]))
        excess_f, excess_a = max(level - noise, 0.0), float(np.mean(a_excess[in_det]))
        var_m[in_lin] += (excess_f + np.abs(ratio[in_lin]) ** 2 * excess_a) / np.abs(am[in_lin]) ** 2
        ratio_b[b] = level / noise
        flagged[b] = ratio_b[b] > 1 + FLAG_Z * np.sqrt((1 + 1 / (p - 1))
                                                       / np.count_nonzero(in_det))
        rel[b] = np.sqrt(max(level - noise, 0.0)) / float(np.mean(np.abs(fm[in_lin])))
    out = LineEstimate(f_lines.astype(float), mass, np.sqrt(np.maximum(var_m, 0.0)), fm, am,
                       edges, ratio_b, flagged, rel, p, spectra.clock_error,
                       spectra.clock_error_std)
    for arr in (out.f_hz, out.mass, out.mass_std, out.force, out.accel, out.band_edges_hz,
                out.distortion_ratio, out.distortion_flagged, out.distortion_rel):
        arr.setflags(write=False)
    return out

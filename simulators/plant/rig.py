"""The Plant: generator drive history -> cup acceleration, force and sensor voltages.

This is the one place that turns phasors into samples (docs/ARCHITECTURE.md): a phasor
``X`` at ``omega`` is the signal ``Re X cos(omega t) + Im X sin(omega t)``.

Signal chain per drive segment (a segment starts at every generator change and every
change of stress):

    generator v(t) + amplifier 2nd/3rd harmonics --ShakerPlant.transfer--> cup acceleration a(t)
    a(t) --sample poles (paper Eq. pd)--> F_M(t);  F = M_c a + F_M
    a(t) --rocking e--> r(t);  a1 = a + r, a2 = a - r  (a1 = a (1 + e) per frequency)
    volts = physical x sensitivity x conditioner gain + white noise

Every arrow is a pole expansion with exact transients (simulators/plant/transient.py), so
all signals stay continuous across a change, and settle with their poles' damping.

Emulators call it from their own threads; every public method takes the lock.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from effmass.analysis.model import pole_expansion
from effmass.simulators.plant.checks import finite, non_negative, positive
from effmass.simulators.plant.cup import CupGeometry, Rocking, ShakerPlant
from effmass.simulators.plant.errors import PlantParameterError
from effmass.simulators.plant.press import CapThread, PressPlant
from effmass.simulators.plant.sensors import SensorSuite
from effmass.simulators.plant.softening import softening_terms
from effmass.simulators.plant.transient import ModalSegment, ModalSystem, synthesize

#: The keys of :meth:`Plant.acquire`: the conditioner outputs (and the generator monitor).
CONDITIONER_OUTPUTS = ("force", "accel1", "accel2", "drive")
MAX_SEGMENTS = 256     # drive history kept for records that start before the latest change


@dataclass(frozen=True)
class GeneratorState:
    """The generator's setting from ``t_start`` on; ``phase_rad`` is its phase at ``t_start``.

    ``harmonics`` (arbitrary waveform): pairs ``(k, c_k)`` of a periodic output of fundamental
    ``frequency_hz`` (1 / period), ``v(t) = (amplitude_vpp / 2) Re sum_k c_k exp(-i k theta(t))``
    with ``theta`` the phase; empty for the sine (``c_1 = 1``)."""

    frequency_hz: float
    amplitude_vpp: float
    offset_v: float
    output_on: bool
    phase_rad: float
    harmonics: tuple = ()

    def phase_at(self, t: float, t_start: float) -> float:
        """Phase (rad, mod 2 pi) the generator has reached at time ``t``."""
        return (self.phase_rad + 2.0 * math.pi * self.frequency_hz * (t - t_start)) % (2 * math.pi)

    def line_phasors_v(self) -> tuple[np.ndarray, np.ndarray]:
        """Harmonic numbers and output phasors at ``t_start`` (V amplitude) of every line."""
        if not self.output_on:
            return np.zeros(0, int), np.zeros(0, complex)
        if not self.harmonics:
            return np.array([1]), np.array([self.phasor_v])
        k = np.array([h[0] for h in self.harmonics], int)
        c = np.array([h[1] for h in self.harmonics], complex)
        return k, 0.5 * self.amplitude_vpp * c * np.exp(-1j * k * self.phase_rad)

    @property
    def phasor_v(self) -> complex:
        """Output phasor at ``t_start`` (V amplitude; 0 when the output is off)."""
        if not self.output_on:
            return 0j
        return 0.5 * self.amplitude_vpp * complex(math.cos(self.phase_rad), -math.sin(self.phase_rad))


@dataclass(frozen=True, eq=False)
class _Segment:
    """Everything needed to synthesise the record from ``t_start`` to the next change."""

    t_start: float
    generator: GeneratorState
    shaker: ModalSegment
    rock: ModalSegment
    sample: ModalSegment
    x: np.ndarray          # (4, J) components of force (N), accel1, accel2 (m/s^2), drive (V)
    s: np.ndarray          # (J,) rates, rad/s
    tol: np.ndarray        # (4,) amplitude below which a transient is dropped, per channel


class Plant:
    """The simulated cup-on-shaker rig (see the module docstring and docs/plant.md).

    Parameters
    ----------
    sample : SampleModel, SolidMass, EmptyCup or ReplaySample
        Anything with ``poles_residues(stress_pa)``, ``effective_mass(f_hz, stress_pa)`` and
        ``flat_mass_kg``.
    clock : SimClock
        Gives the time stamp of every change (``clock.now()``).
    seed : int
        Seeds the noise generator.
    cup, shaker, sensors, rocking : optional
        Plant parts; defaults are the documented aluminium cup, shaker and PCB sensors.
    press : PressPlant, optional
        Stress-displacement law of plug + sample; default: ``PressPlant.for_sample(sample)``.
    cap : CapThread, optional
        Turns -> axial displacement (default 1 mm per turn, contact at 0 turns).
    min_stress_pa : float
        Stress the grains feel with the cap loose (self-weight and compaction residue); the
        sample's modes never go below it.
    softening : float
        Amplitude dependence (simulators/plant/softening.py): relative drop of the
        characteristic resonance at 10 m/s^2 on resonance; 0 (default): a linear plant.
    """

    def __init__(self, sample, clock, seed: int = 0, cup: CupGeometry | None = None,
                 shaker: ShakerPlant | None = None, sensors: SensorSuite | None = None,
                 press: PressPlant | None = None, cap: CapThread | None = None,
                 rocking: Rocking | None = None, min_stress_pa: float = 2.0e3,
                 softening: float = 0.0):
        self.sample = sample
        self.clock = clock
        self.cup = cup or CupGeometry()
        self.shaker = shaker or ShakerPlant()
        self.sensors = sensors or SensorSuite()
        self.rocking = rocking or Rocking()
        self.press = press or PressPlant.for_sample(sample, self.cup)
        self.cap = cap or CapThread()
        self.min_stress_pa = positive(min_stress_pa, "min_stress_pa", "Pa")
        self.softening = non_negative(softening, "softening", "1")
        self._lock = threading.RLock()
        self._rng = np.random.default_rng(seed)
        self._shaker_system = ModalSystem(*self.shaker.poles_residues(), self.shaker.transfer)
        self._rocking_system = ModalSystem(*self.rocking.poles_residues(), self.rocking.e)
        self._sample_cache: tuple[float | None, ModalSystem | None] = (None, None)
        self._cap_turns = 0.0
        self._stress_pa = self.press.move_to(self.cap.displacement_m(0.0)) / self.press.area_m2
        off = GeneratorState(1000.0, 0.0, 0.0, False, 0.0)
        self._segments: list[_Segment] = [self._segment(clock.now(), off, None)]

    # -- the operator's hand and the truth for tests ---------------------------------------
    @property
    def cup_mass_kg(self) -> float:
        """``M_c``: cup, cap, plug and sensors (``CupGeometry.mass_kg``)."""
        return self.cup.mass_kg

    @property
    def cap_turns(self) -> float:
        """Cap turns from first contact with the plug (negative: loose)."""
        with self._lock:
            return self._cap_turns

    @cap_turns.setter
    def cap_turns(self, turns: float) -> None:
        turns = finite(turns, "cap turns", "turns")
        with self._lock:
            force = self.press.move_to(self.cap.displacement_m(turns))
            self._cap_turns = turns
            self._stress_pa = force / self.press.area_m2
            last = self._segments[-1]
            self._change(last.generator, True, max(self.clock.now(), last.t_start))

    @property
    def stress_pa(self) -> float:
        """True axial stress on the sample, Pa (0 while the cap is loose)."""
        with self._lock:
            return self._stress_pa

    @property
    def sample_stress_pa(self) -> float:
        """The stress the sample's modes follow: ``max(stress_pa, min_stress_pa)``."""
        with self._lock:
            return max(self._stress_pa, self.min_stress_pa)

    def load_sample(self, sample) -> None:
        """Put other contents in the cup (the operator's hand): an EmptyCup, a SolidMass, a
        SampleModel. The cap, its turns and the press law of the plug stay as they are."""
        with self._lock:
            self.sample = sample
            self._sample_cache = (None, None)
            last = self._segments[-1]
            self._change(last.generator, True, max(self.clock.now(), last.t_start))

    def true_mass(self, f_hz) -> np.ndarray:
        """``M(f)`` (kg, complex) of the sample at the current stress: the truth for tests."""
        return np.asarray(self.sample.effective_mass(f_hz, self.sample_stress_pa))

    def sensor_file_dict(self) -> dict[str, dict]:
        """Tables of the sensor file the launcher writes (docs/CONFIG_FORMATS.md)."""
        return self.sensors.sensor_file_dict()

    def shaker_limits_dict(self) -> dict[str, float]:
        """The ``[shaker]`` table of the rig config the launcher writes."""
        return self.shaker.limits_dict()

    # -- the generator -------------------------------------------------------------------
    def set_generator(self, frequency_hz: float, amplitude_vpp: float, offset_v: float,
                      output_on: bool, phase_continuous: bool = True,
                      at: float | None = None, harmonics=()) -> None:
        """Record a change of the generator output at ``at`` (default ``clock.now()``).

        Parameters
        ----------
        frequency_hz : float
            Sine frequency, Hz (> 0).
        amplitude_vpp : float
            Amplitude, V peak-to-peak into the amplifier (>= 0).
        offset_v : float
            DC offset, V (the AC-coupled amplifier ignores it; the drive monitor shows it).
        output_on : bool
            Output relay closed.
        phase_continuous : bool
            Keep the generator phase across the change (else it restarts at 0).
        at : float, optional
            Simulated time of the change, s: an instrument that takes effect after its
            processing time (simulators/timing.py) passes when that is; never before the
            previous change.
        harmonics : sequence of (int, complex), optional
            An arbitrary periodic waveform of fundamental ``frequency_hz``: its lines ``k``
            and coefficients ``c_k`` (``GeneratorState``), scaled by ``amplitude_vpp / 2``;
            empty: the sine. Every line is played through the same plant.
        """
        f = positive(frequency_hz, "frequency_hz", "Hz")
        vpp = non_negative(amplitude_vpp, "amplitude_vpp", "Vpp")
        offset = finite(offset_v, "offset_v", "V")
        lines = tuple((int(k), complex(c)) for k, c in harmonics)
        if any(k < 1 for k, _ in lines):
            raise PlantParameterError("harmonic numbers of a waveform must be positive")
        with self._lock:
            state = GeneratorState(f, vpp, offset, bool(output_on), 0.0, lines)
            self._change(state, phase_continuous, self.clock.now() if at is None else float(at))

    def cancel_changes_after(self, t: float) -> None:
        """Withdraw the drive changes scheduled after simulated time ``t`` (s): a generator
        that stopped a frequency list it had handed over in advance."""
        with self._lock:
            keep = [seg for seg in self._segments if seg.t_start <= t]
            self._segments[:] = keep or self._segments[:1]

    def _change(self, state: GeneratorState, phase_continuous: bool, t: float) -> None:
        last = self._segments[-1]
        if t < last.t_start:
            raise PlantParameterError(
                f"change at t = {t} s precedes the last one at {last.t_start} s; "
                "the simulated clock must not run backwards")
        phase = last.generator.phase_at(t, last.t_start) if phase_continuous else 0.0
        state = GeneratorState(state.frequency_hz, state.amplitude_vpp, state.offset_v,
                               state.output_on, phase, state.harmonics)
        self._segments.append(self._segment(t, state, last))
        del self._segments[:-MAX_SEGMENTS]

    def _sample_system(self, stress_pa: float) -> ModalSystem:
        if self._sample_cache[0] != stress_pa:
            self._sample_cache = (stress_pa, self._build_sample_system(stress_pa))
        return self._sample_cache[1]

    def _build_sample_system(self, stress_pa: float) -> ModalSystem:
        poles, residues = self.sample.poles_residues(stress_pa)
        flat = float(self.sample.flat_mass_kg)
        if np.size(poles):
            return ModalSystem(poles, residues,
                               lambda s: pole_expansion(s, poles, residues) + flat)
        # Pole-free samples (rigid mass, replayed table) answer in steady state only.
        return ModalSystem(poles, residues,
                           lambda s: self.sample.effective_mass(np.abs(s.real) / (2 * np.pi),
                                                                stress_pa))

    def _segment(self, t: float, gen: GeneratorState, previous: _Segment | None) -> _Segment:
        w = 2.0 * math.pi * gen.frequency_hz
        if gen.output_on and gen.harmonics:
            # An arbitrary waveform: its lines, clean (the amplifier's harmonics are those
            # of a sine drive; a waveform's own level sets no single tone to distort).
            k, p_lines = gen.line_phasors_v()
            drive, rates = 0.5 * p_lines, k * w      # synthesize adds 2 Re[x e^{-i s t}]
        elif gen.output_on:
            p = gen.phasor_v
            h2, h3 = self.shaker.harmonic_levels(gen.amplitude_vpp)
            unit = p / abs(p) if p else 0j
            drive = 0.5 * np.array([p, h2 * p * unit, h3 * p * unit**2])   # amplifier output / g
            rates = np.array([w, 2.0 * w, 3.0 * w])
        else:
            drive, rates = np.zeros(0, complex), np.zeros(0)
        shaker = ModalSegment.start(self._shaker_system, t, drive, rates,
                                    previous.shaker if previous else None)
        xa, sa = shaker.output()                     # cup acceleration, m/s^2
        rock = ModalSegment.start(self._rocking_system, t, xa, sa,
                                  previous.rock if previous else None)
        xr, sr = rock.output()                       # a1 - a = a - a2
        stress = max(self._stress_pa, self.min_stress_pa)
        sample = ModalSegment.start(self._sample_system(stress), t, xa, sa,
                                    previous.sample if previous else None)
        xm, sm = sample.output()                     # F_M, N
        j, nr = sa.size, sr.size - sa.size
        x = np.zeros((4, nr + sm.size), dtype=complex)
        x[0, :j] = self.cup.mass_kg * xa + xm[:j]
        x[0, j + nr:] = xm[j:]
        x[1, :j], x[2, :j] = xa + xr[:j], xa - xr[:j]
        x[1, j:j + nr], x[2, j:j + nr] = xr[j:], -xr[j:]
        if gen.output_on:
            n_drive = drive.size if gen.harmonics else 1
            x[3, :n_drive] = drive[:n_drive]         # the monitor sees the clean generator
        s = np.concatenate([sa, sr[j:], sm[j:]])
        mode = self._softening_mode(stress)
        lines = rates.size                           # the steady drive lines come first
        if mode is not None and lines:
            # synthesize adds 2 Re[x e^{-i s t}]: the phasors are 2 x.
            extra, rates_nl = softening_terms(sa[:lines].real, 2.0 * xa[:lines], w, *mode,
                                              self.softening)
            more = np.zeros((4, extra.size), dtype=complex)
            more[0] = 0.5 * extra
            x, s = np.concatenate([x, more], axis=1), np.concatenate([s, rates_nl])
        return _Segment(t, gen, shaker, rock, sample, x, s, self._tolerance(x))

    def _softening_mode(self, stress_pa: float):
        """``(pole, residue)`` of the mode that softens (the sample's omega*), or None."""
        star = getattr(self.sample, "omega_star", None)
        if self.softening == 0 or star is None:
            return None
        poles, residues = self.sample.poles_residues(stress_pa)
        if not np.size(poles):
            return None
        i = int(np.argmin(np.abs(np.asarray(poles) - star(stress_pa))))
        return complex(poles[i]), complex(residues[i])

    def _tolerance(self, x: np.ndarray) -> np.ndarray:
        """Per channel: a transient under 1e-3 of the noise (or 1e-10 of the signal) is dropped."""
        sensors = (self.sensors.force, self.sensors.accel1, self.sensors.accel2)
        noise = np.array([sn.noise_v / sn.volts_per_unit for sn in sensors]
                         + [self.sensors.drive_noise_v])
        scale = np.max(np.abs(x), axis=1, initial=0.0)
        return np.maximum(np.maximum(1e-3 * noise, 1e-10 * scale), 1e-30)

    # -- the record ----------------------------------------------------------------------
    def acquire(self, t0: float, n: int, dt: float) -> dict[str, np.ndarray]:
        """Voltages at the conditioner outputs for samples at ``t0 + k dt``, ``k < n``.

        Parameters
        ----------
        t0 : float
            Time of the first sample, s of simulated time (not before the kept history).
        n : int
            Number of samples (> 0).
        dt : float
            Sample interval, s (> 0).

        Returns
        -------
        dict of str -> ndarray
            ``"force"``, ``"accel1"``, ``"accel2"`` and ``"drive"`` (generator output), V.
        """
        t0 = finite(t0, "record start t0", "s")
        if int(n) != n or n < 1:
            raise PlantParameterError(f"record length n = {n!r} must be a positive integer")
        n = int(n)
        dt = positive(dt, "dt", "s")
        with self._lock:
            segments = list(self._segments)
        if t0 < segments[0].t_start and len(segments) == MAX_SEGMENTS:
            raise PlantParameterError(
                f"record start {t0} s is older than the kept drive history "
                f"({segments[0].t_start} s); acquire records right after the settle")
        physical = np.zeros((4, n))
        starts = np.array([seg.t_start for seg in segments])
        # Sample k belongs to the last segment that started at or before it.
        bounds = np.searchsorted(t0 + dt * np.arange(n), starts, side="left")
        bounds[0] = 0
        for i, seg in enumerate(segments):
            lo, hi = bounds[i], (bounds[i + 1] if i + 1 < len(segments) else n)
            if hi <= lo:
                continue
            tau0 = t0 + lo * dt - seg.t_start
            if seg.generator.harmonics and seg.generator.output_on:
                _synthesize_periodic(seg, tau0, dt, physical[:, lo:hi])
            else:
                synthesize(seg.x, seg.s, tau0, dt, seg.tol, out=physical[:, lo:hi])
            if seg.generator.output_on:
                physical[3, lo:hi] += seg.generator.offset_v
        return self._to_volts(physical)

    def _to_volts(self, physical: np.ndarray) -> dict[str, np.ndarray]:
        sensors = (self.sensors.force, self.sensors.accel1, self.sensors.accel2)
        gain = np.array([sn.volts_per_unit for sn in sensors] + [1.0])
        noise_v = np.array([sn.noise_v for sn in sensors] + [self.sensors.drive_noise_v])
        physical *= gain[:, None]
        noise = np.empty(physical.shape[1])
        for row, sigma in zip(physical, noise_v):
            if sigma > 0:
                with self._lock:
                    self._rng.standard_normal(out=noise)
                noise *= sigma
                row += noise
        return dict(zip(CONDITIONER_OUTPUTS, physical))


TAYLOR_TOL = 1e-9
"""Bound on the relative error of the truncated Taylor step of `_synthesize_periodic`."""
MAX_TAYLOR_ORDER = 8


def _synthesize_periodic(seg: _Segment, tau0: float, dt: float, out: np.ndarray) -> None:
    """:func:`synthesize` for a segment driven by a periodic waveform: its steady lines (the
    harmonics of ``w0``) by inverse FFTs, the decaying terms as usual. Same sum:
    ``2 Re sum_j x_j exp(-i s_j tau)``. With ``N = round(T / dt)`` samples per period
    ``T = 2 pi / w0``, the samples of a stretch of ``N`` from ``tau_c`` on lie at
    ``tau_c + m T / N + m e`` (``e = dt - T / N``, a scope clock not locked to the
    generator's): the commensurate part is ``irfft(N conj(x_k exp(-i k w0 tau_c)))[m]``, the
    drift ``m e`` a Taylor series in it (one more inverse FFT per order, the derivatives
    multiplying ``x_k`` by ``-i k w0``) until the next term is below ``TAYLOR_TOL``.
    Sampling too far from a whole number per period is synthesised line by line."""
    w0 = 2.0 * math.pi * seg.generator.frequency_hz
    k = seg.s.real / w0
    steady = (seg.s.imag == 0) & (np.abs(k - np.round(k)) < 1e-9) & (k > 0.5)
    period = 1.0 / seg.generator.frequency_hz
    n = int(round(period / dt))
    kk = np.round(k[steady]).astype(int)
    drift = dt - period / n if n else math.inf
    # The largest phase the drift reaches within a stretch of n samples, rad.
    reach = float(kk.max(initial=0)) * w0 * n * abs(drift)
    orders = 0
    while reach ** (orders + 1) / math.factorial(orders + 1) > TAYLOR_TOL:
        orders += 1
    if n < 2 or int(kk.max(initial=0)) >= n / 2 or orders > MAX_TAYLOR_ORDER:
        synthesize(seg.x, seg.s, tau0, dt, seg.tol, out=out)
        return
    rest = ~steady
    if np.any(rest):
        synthesize(seg.x[:, rest], seg.s[rest], tau0, dt, seg.tol, out=out)
    rates = seg.s[steady].real
    count = out.shape[1]
    shift = drift * np.arange(n)
    for start in range(0, count, n):
        stop = min(start + n, count)
        tau_c = tau0 + start * dt
        phasors = seg.x[:, steady] * np.exp(-1j * rates * tau_c)
        term = np.ones(n)
        for order in range(orders + 1):
            spectrum = np.zeros((out.shape[0], n // 2 + 1), complex)
            np.add.at(spectrum, (slice(None), kk), n * np.conj(phasors))
            out[:, start:stop] += (term * np.fft.irfft(spectrum, n, axis=1))[:, :stop - start]
            phasors = phasors * (-1j * rates)
            term = term * shift / (order + 1)

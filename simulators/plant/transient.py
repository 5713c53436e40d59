"""Exact transient response of a pole expansion to piecewise exponential input.

A signal here is a list of components ``(X_j, s_j)`` standing for the real function
``x(tau) = 2 Re sum_j X_j exp(-i s_j tau)`` of the time ``tau`` since a reference instant
(``exp(-i omega t)`` convention: a sinusoid of phasor ``P`` at ``omega`` is ``(P/2, omega)``;
a decaying term has ``Im s_j < 0``).

A response ``H(omega) = sum_n A_n/(omega - omega_n) - conj(A_n)/(omega + conj(omega_n))``
(paper Eq. pd with its mirror) is realised as one first-order complex system per pole,
``dy_n/dt = -i omega_n y_n - i A_n x(t)``, whose output is ``2 Re sum_n y_n`` (the mirror
pole's state is the conjugate). For exponential input the exact solution on a segment
starting at ``t_k`` is the particular solution plus the state mismatch at ``t_k`` decaying
as ``exp(-i omega_n (t - t_k))``. The state carries over from one segment to the next, so
a phase-continuous frequency step leaves a small mismatch and a phase jump a large one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from effmass.analysis.model import pole_expansion

BLOCK = 256   # samples between exactly computed exponentials in the synthesis


class ModalSystem:
    """Poles/residues of a response, plus its transfer function for the steady state.

    Parameters
    ----------
    poles, residues : array_like of complex
        One entry per mirrored pair (rad/s; residue units: output per input times rad/s).
    transfer : callable, optional
        ``H(s)`` for an array of complex rates; defaults to the pole expansion itself. A
        pole-free system (rigid mass, replayed table) passes its own and has no transient.
    """

    def __init__(self, poles, residues, transfer: Callable | None = None):
        self.poles = np.asarray(poles, dtype=complex).ravel()
        self.residues = np.asarray(residues, dtype=complex).ravel()
        self._transfer = transfer

    def transfer(self, s) -> np.ndarray:
        """``H(s)`` at complex rates ``s`` (rad/s)."""
        s = np.asarray(s, dtype=complex)
        if self._transfer is not None:
            return np.asarray(self._transfer(s), dtype=complex)
        return pole_expansion(s, self.poles, self.residues)

    def particular(self, x, s, tau: float) -> np.ndarray:
        """Per-pole states of the particular solution at ``tau`` for input components ``(x, s)``.

        Returns
        -------
        ndarray of complex, shape (n_poles,)
        """
        if self.poles.size == 0 or x.size == 0:
            return np.zeros(self.poles.size, dtype=complex)
        return _particular(self.poles, self.residues, np.asarray(x, dtype=complex),
                           np.asarray(s, dtype=complex), float(tau))


# Both kernels are compiled when this module is imported (signatures given; cached on disk
# after the first time), not at their first call: that lands inside an emulator's reply,
# and a compile there outlasts a driver's timeout on a busy machine.
@numba.njit("complex128[::1](complex128[:], complex128[:], complex128[:], complex128[:], float64)",
            cache=True)
def _particular(poles, residues, x, s, tau):  # pragma: no cover - compiled
    """``A_n sum_j [x_j e^{-i s_j tau}/(s_j - p_n) + x_j* e^{i s_j* tau}/(-s_j* - p_n)]``: one
    compiled loop (the plant starts three systems of tens of poles at every drive change,
    where numpy's small-array calls cost more than the arithmetic)."""
    direct = x * np.exp(-1j * s * tau)
    mirror = np.conj(x) * np.exp(1j * np.conj(s) * tau)
    out = np.empty(poles.size, dtype=np.complex128)
    for n in range(poles.size):
        p = poles[n]
        acc = 0j
        for j in range(s.size):
            acc += direct[j] / (s[j] - p) + mirror[j] / (-np.conj(s[j]) - p)
        out[n] = residues[n] * acc
    return out


@dataclass(frozen=True, eq=False)
class ModalSegment:
    """The response of ``system`` from ``t_start`` on to the inputs ``(x, s)``.

    ``free`` holds the per-pole state mismatch at ``t_start`` (the transient amplitudes).
    """

    system: ModalSystem
    t_start: float
    x: np.ndarray
    s: np.ndarray
    free: np.ndarray

    @classmethod
    def start(cls, system: ModalSystem, t: float, x, s, previous: ModalSegment | None):
        """Begin a segment at ``t``; the state is taken over from ``previous`` (else at rest).

        The state maps pole by pole, so ``previous`` must have as many poles (the same modes
        moved by a change of stress); otherwise the new system starts at rest.
        """
        x = np.asarray(x, dtype=complex).ravel()
        s = np.asarray(s, dtype=complex).ravel()
        carried = previous is not None and previous.system.poles.size == system.poles.size
        y = previous.state_at(t) if carried else np.zeros(system.poles.size, dtype=complex)
        return cls(system, float(t), x, s, y - system.particular(x, s, 0.0))

    def state_at(self, t: float) -> np.ndarray:
        """Per-pole states at absolute time ``t`` (>= ``t_start``)."""
        tau = t - self.t_start
        return (self.system.particular(self.x, self.s, tau)
                + self.free * np.exp(-1j * self.system.poles * tau))

    def output(self) -> tuple[np.ndarray, np.ndarray]:
        """Output components ``(X, s)`` referred to ``t_start``: steady terms, then transients."""
        steady = self.system.transfer(self.s) * self.x
        return (np.concatenate([steady, self.free]),
                np.concatenate([self.s, self.system.poles]))


def synthesize(x, s, tau0: float, dt: float, tol, out: np.ndarray) -> np.ndarray:
    """Add ``2 Re sum_j x[c, j] exp(-i s_j tau)`` at ``tau = tau0 + k dt`` to ``out[c, k]``.

    Decaying components are evaluated only while some channel's amplitude exceeds its
    tolerance, so a settled scene costs no more than its sinusoids.

    Parameters
    ----------
    x : ndarray of complex, shape (channels, J)
    s : ndarray of complex, shape (J,)
        Rates in rad/s, ``Im s <= 0``.
    tau0, dt : float
        Time of the first sample after the reference instant, and the sample interval (s).
    tol : ndarray, shape (channels,)
        Amplitude below which a decaying term is dropped, per channel (positive).
    out : ndarray of float, shape (channels, n)
        Accumulates the samples (``n`` is its length).

    Returns
    -------
    ndarray
        ``out``.
    """
    n = out.shape[1]
    lengths = np.zeros(s.size, dtype=np.int64)
    lengths[(s.imag == 0.0) & np.any(x != 0, axis=0)] = n
    decaying = np.flatnonzero(s.imag < 0.0)
    if decaying.size:
        reach = np.max(np.abs(x[:, decaying]) / tol[:, None], axis=0)
        life = np.log(np.maximum(reach, 1e-300)) / -s.imag[decaying]   # time to reach tol
        alive = np.ceil((life - tau0) / dt) + 1
        lengths[decaying] = np.clip(np.where(life > tau0, alive, 0), 0, n)
    _accumulate(np.asarray(x, dtype=complex), np.asarray(s, dtype=complex), lengths,
                float(tau0), float(dt), out)
    return out


@numba.njit("void(complex128[:, :], complex128[:], int64[:], float64, float64, float64[:, :])",
            cache=True)
def _accumulate(x, s, lengths, tau0, dt, out):  # pragma: no cover - compiled
    """``out[c, k] += 2 Re x[c, j] exp(-i s_j (tau0 + k dt))`` for ``k < lengths[j]``.

    One compiled pass per component: the exponential is computed exactly at every
    `BLOCK`-th sample and carried by multiplication in between (rounding stays within a few
    1e-14), where numpy paid an allocation and a pass over memory per step (the emulators'
    synthesis was an eighth of the demo's time, docs/bench/notes.md).
    """
    channels = x.shape[0]
    for j in range(s.size):
        m = lengths[j]
        if m == 0:
            continue
        rate = s[j]
        step = np.exp(-1j * rate * dt)
        ar = 2.0 * x[:, j].real
        ai = 2.0 * x[:, j].imag
        k = 0
        while k < m:
            z = np.exp(-1j * rate * (tau0 + k * dt))
            end = min(k + BLOCK, m)
            for kk in range(k, end):
                zr, zi = z.real, z.imag
                for c in range(channels):
                    out[c, kk] += ar[c] * zr - ai[c] * zi
                z *= step
            k = end

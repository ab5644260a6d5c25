"""Linear (complex) modal analysis of the rotor on its linear bearing coefficients.

With the file's bearing coefficients Kb, Cb at the stations, the rotor obeys
M qdd + (C + Cb + Omega G) qd + (K + Kb) q = 0.  In first-order form
z = [q, qd]:

    [[I, 0], [0, M]] zd = [[0, I], [-(K + Kb), -(C + Cb + Omega G)]] z

Eigenvalues lambda = sigma + i w_d (w_d > 0 kept; overdamped real roots and
rigid-body roots |lambda| < 1e-7 max|lambda| of an unsupported rotor dropped):

Modes are ordered by the undamped natural frequency |lambda| (for lightly
damped modes the same as rising w_d; it keeps nearly critically damped
high-order modes, whose w_d can be small, at the end of the list).

* frequency_hz = w_d / (2 pi)      damped natural frequency
* log_dec      = -2 pi sigma / w_d  logarithmic decrement (negative = unstable)
* whirl: the mode orbit at each node is x + i y = F e^{i w t} + B e^{-i w t},
  with F = (X + iY)/2 and B = (X - iY)/2 (complex amplitudes X, Y).  Summing
  |F|^2 and |B|^2 over all nodes, the mode is "forward" if sum|F|^2 >= sum|B|^2
  and the shaft spins in +z (Omega > 0), "backward" otherwise; for Omega < 0 the
  labels are swapped (forward = in the sense of the spin).
* At Omega = 0 the x/y pairs are degenerate and the orbit sense is arbitrary.
  Rule (explicit, applied in this order):
  1. at Omega = 0 the k-th mode takes the label of the k-th mode at
     Omega_eps = +0.01 * |lambda_1| (lowest natural frequency, rad/s), i.e. the
     limit Omega -> 0+;
  2. at any speed, two consecutive modes whose eigenvalues agree within a
     relative 1e-6 (a degenerate pair: isotropic rotor without gyroscopic
     split, or Omega = 0) are listed by rising w_d (their |lambda| order is
     round-off) and labelled "backward" (first) and "forward" (second), since
     any combination of the two is an eigenvector.

All modes of this 4-DOF-per-node model are lateral.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .assembly import ReducedModel, assemble, reduce_massless
from .rotor_file import RotorDefinition


@dataclass(frozen=True)
class Mode:
    frequency_hz: float
    whirl: str  # "forward" or "backward"
    log_dec: float
    eigenvalue: complex  # 1/s
    shape: np.ndarray  # (n_nodes, 4) complex physical mode shape, normalised to max |x|,|y| = 1

    def as_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "whirl": self.whirl, "log_dec": self.log_dec}


def linear_model(definition: RotorDefinition) -> ReducedModel:
    """Full FE model (massless DOFs condensed) used by the linear analysis."""
    return reduce_massless(assemble(definition))


def _eig(model: ReducedModel, speed: float):
    n = model.ndof
    K = model.K + model.Kb
    C = model.C + model.Cb + speed * model.G
    I = np.eye(n)
    Z = np.zeros((n, n))
    # balanced first-order form with u = q'/s, s ~ typical natural frequency (rad/s):
    # q' = s u,  M u' = -(K/s) q - C u  (same eigenvalues, better conditioned)
    s = math.sqrt(max(np.abs(K).max(), 1e-300) / max(np.abs(model.M).max(), 1e-300))
    A = np.block([[Z, s * I], [-K / s, -C]])
    B = np.block([[I, Z], [Z, model.M]])
    lam, vec = sla.eig(A, B)
    ok = np.isfinite(lam)
    lam, vec = lam[ok], vec[:, ok]
    scale = np.abs(lam).max() if lam.size else 1.0
    # oscillating roots only; |lambda| below 1e-7 of the largest root is a rigid-body
    # (zero-frequency) mode of an unsupported rotor, resolved only to round-off
    keep = (lam.imag > 1e-9 * scale) & (np.abs(lam) > 1e-7 * scale)
    lam, vec = lam[keep], vec[:n, keep]
    order = np.argsort(np.abs(lam), kind="stable")
    lam, vec = lam[order], vec[:, order]
    order = degenerate_pairs_by_frequency(lam)
    return lam[order], vec[:, order]


#: Two consecutive eigenvalues within this relative distance are one degenerate pair.
DEGENERATE_RTOL = 1e-6


def degenerate_pairs_by_frequency(lam: np.ndarray) -> np.ndarray:
    """The permutation that puts each degenerate pair (consecutive eigenvalues, ordered by |lambda|,
    that agree within :data:`DEGENERATE_RTOL`) in rising damped frequency Im(lambda).

    Inside such a pair |lambda| and Im(lambda) differ only by round-off, whose sign depends on
    the LAPACK build and the CPU (2351.2601144403716 then 2351.26011443737 Hz was seen): without
    this, the listed frequencies were not always ascending."""
    order = np.arange(lam.size)
    k = 0
    while k + 1 < lam.size:
        if abs(lam[k] - lam[k + 1]) <= DEGENERATE_RTOL * abs(lam[k]):
            if lam[k + 1].imag < lam[k].imag:
                order[k], order[k + 1] = k + 1, k
            k += 2
        else:
            k += 1
    return order


def _whirl_of(model: ReducedModel, vecs, speed: float):
    phys = model.T @ vecs
    X = phys[0::4]
    Y = phys[1::4]
    fwd = np.sum(np.abs(X + 1j * Y) ** 2, axis=0)
    bwd = np.sum(np.abs(X - 1j * Y) ** 2, axis=0)
    positive = fwd >= bwd
    if speed < 0.0:
        positive = ~positive
    return ["forward" if p else "backward" for p in positive], phys


def modal_analysis(definition_or_model, speed: float, n_modes: int | None = None) -> list[Mode]:
    """Lateral modes at shaft speed ``speed`` [rad/s], by rising damped frequency."""
    if isinstance(speed, bool) or not isinstance(speed, (int, float, np.floating)) or not math.isfinite(speed):
        raise ValueError(f"speed must be a finite number in rad/s, got {speed!r}")
    if n_modes is not None and (isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1):
        raise ValueError(f"number of modes must be a positive integer, got {n_modes!r}")
    model = definition_or_model
    if isinstance(model, RotorDefinition):
        model = linear_model(model)
    speed = float(speed)
    lam, vec = _eig(model, speed)
    if n_modes is not None:
        lam, vec = lam[:n_modes], vec[:, :n_modes]
    whirl, phys = _whirl_of(model, vec, speed)
    if speed == 0.0 and lam.size:
        eps = 0.01 * float(abs(lam[0]))
        lam_e, vec_e = _eig(model, eps)
        w_e, _ = _whirl_of(model, vec_e, eps)
        whirl = [w_e[k] if k < len(w_e) else whirl[k] for k in range(lam.size)]
    whirl = list(whirl)
    k = 0
    while k + 1 < lam.size:
        if abs(lam[k] - lam[k + 1]) <= DEGENERATE_RTOL * abs(lam[k]):
            whirl[k], whirl[k + 1] = "backward", "forward"
            k += 2
        else:
            k += 1
    modes = []
    for k in range(lam.size):
        shape = phys[:, k].reshape(-1, 4)
        amp = np.abs(shape[:, :2]).max()
        if amp > 0:
            # rotate so the largest translation is real positive
            idx = np.unravel_index(np.argmax(np.abs(shape[:, :2])), shape[:, :2].shape)
            shape = shape / shape[idx] * (np.abs(shape[idx]) / amp)
        wd = float(lam[k].imag)
        modes.append(Mode(frequency_hz=wd / (2.0 * math.pi), whirl=whirl[k],
                          log_dec=float(-2.0 * math.pi * lam[k].real / wd), eigenvalue=complex(lam[k]),
                          shape=shape))
    return modes

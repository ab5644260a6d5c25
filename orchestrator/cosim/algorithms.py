"""The coupling steps, Gauss-Seidel and Jacobi, and the history of coupling outputs they extrapolate.

Both steps take the FMUs' plans (:class:`~orchestrator.cosim.plan.FmuPlan`), the buffers ``Y``
(coupling outputs, written by the FMUs' fmi2GetReal) and ``U`` (inputs), the :class:`History`
with the extrapolation order ``p``, a callback for a non-finite coupling output, and the step
``t -> t + h``. Inputs from FMUs not yet stepped to the step end get the outputs at the step start,
or with ``p`` > 0 their extrapolation to the step midpoint. An fmi2 status above warning raises
FmuCallError.
"""
from __future__ import annotations

import math
import time as _time

import numpy as np

_pc = _time.perf_counter
_dot = np.dot
_isfinite = math.isfinite
# the fmi2 functions are called through locals (set_real = pl.set_real): CPython does not
# specialize a method-style call of a callable held in a slot, and these run per FMU and step


def gauss_seidel_step(plans, Y, U, hist, p: int, nonfinite, t: float, h: float) -> None:
    """Step the FMUs one after the other; each gets the step-end outputs of those stepped before it."""
    stale = hist.extrapolate(t + 0.5 * h, p) if p and hist.n > 1 else Y
    t1 = t + h
    for pl in plans:
        if pl.has_stale:
            U[pl.stale_dst] = stale[pl.stale_src]
        if pl.has_fresh:
            U[pl.fresh_dst] = Y[pl.fresh_src]
        a = _pc()
        c = pl.component
        if pl.in_n:
            set_real = pl.set_real
            st = set_real(c, pl.in_vr, pl.in_n, pl.in_ptr)
            if st > 1:
                pl.inst._fail("fmi2SetReal", st, t)
        do_step = pl.do_step
        st = do_step(c, t, h, 1)
        if st > 1:
            pl.inst._fail("fmi2DoStep", st, t)
        if pl.out_n:
            get_real = pl.get_real
            st = get_real(c, pl.out_vr, pl.out_n, pl.out_ptr)
            if st > 1:
                pl.inst._fail("fmi2GetReal", st, t1)
        pl.fmi_time += _pc() - a
    if not _isfinite(_dot(Y, Y)):  # NaN or inf (or an overflow of the square sum)
        nonfinite(t1)


def jacobi_step(plans, Y, U, hist, p: int, nonfinite, t: float, h: float) -> None:
    """Step every FMU from the step-start outputs: set all inputs, step all, then read all outputs."""
    stale = hist.extrapolate(t + 0.5 * h, p) if p and hist.n > 1 else Y
    t1 = t + h
    for pl in plans:
        if pl.has_stale:
            U[pl.stale_dst] = stale[pl.stale_src]
    for pl in plans:
        a = _pc()
        c = pl.component
        if pl.in_n:
            set_real = pl.set_real
            st = set_real(c, pl.in_vr, pl.in_n, pl.in_ptr)
            if st > 1:
                pl.inst._fail("fmi2SetReal", st, t)
        do_step = pl.do_step
        st = do_step(c, t, h, 1)
        if st > 1:
            pl.inst._fail("fmi2DoStep", st, t)
        pl.fmi_time += _pc() - a
    for pl in plans:
        a = _pc()
        if pl.out_n:
            get_real = pl.get_real
            st = get_real(pl.component, pl.out_vr, pl.out_n, pl.out_ptr)
            if st > 1:
                pl.inst._fail("fmi2GetReal", st, t1)
        pl.fmi_time += _pc() - a
    if not _isfinite(_dot(Y, Y)):
        nonfinite(t1)


STEPS = {"gauss-seidel": gauss_seidel_step, "jacobi": jacobi_step}


def extrapolate(hist_t, hist_y, nh, t_target, order):
    """Polynomial through the last min(order, nh-1)+1 samples (hist_*[0] newest), at t_target."""
    k = min(order, nh - 1)
    if k <= 0:
        return hist_y[0].copy()
    ts = hist_t[:k + 1]
    out = np.zeros_like(hist_y[0])
    for i in range(k + 1):
        w = 1.0
        for j in range(k + 1):
            if j != i:
                w *= (t_target - ts[j]) / (ts[i] - ts[j])
        out += w * hist_y[i]
    return out


class History:
    """The last few accepted samples of the coupling outputs ``Y``, newest first."""

    def __init__(self, size, Y, t0):
        self.Y = Y
        self.t = np.zeros(size)
        self.y = np.zeros((size, Y.size))
        self.t[0], self.y[0] = t0, Y
        self.n = 1

    def push(self, t):
        self.t[1:] = self.t[:-1]
        self.y[1:] = self.y[:-1]
        self.t[0] = t
        self.y[0] = self.Y
        self.n = min(self.n + 1, self.t.size)

    def save(self):
        return self.t.copy(), self.y.copy(), self.n

    def restore(self, saved):
        self.t[:], self.y[:], self.n = saved[0], saved[1], saved[2]

    def extrapolate(self, t_target, order):
        return extrapolate(self.t, self.y, self.n, t_target, order)

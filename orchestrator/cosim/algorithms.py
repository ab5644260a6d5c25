"""The coupling steps, Gauss-Seidel and Jacobi, and the history of coupling outputs they extrapolate.

Both steps take the FMUs' plans (:class:`~orchestrator.cosim.plan.FmuPlan`), the step ``t -> t + h``,
``stale`` (the coupling outputs at the step start, or their extrapolation to the step midpoint),
and the buffers ``Y`` (coupling outputs) and ``U`` (inputs); the FMUs write their outputs into
``Y`` through fmi2GetReal. An fmi2 status above warning raises FmuCallError.
"""
from __future__ import annotations

import time as _time

import numpy as np

_pc = _time.perf_counter


def gauss_seidel_step(plans, t: float, h: float, stale: np.ndarray, Y: np.ndarray, U: np.ndarray) -> None:
    """Step the FMUs one after the other; each gets the step-end outputs of those stepped before it."""
    t1 = t + h
    for pl in plans:
        if pl.has_stale:
            U[pl.stale_dst] = stale[pl.stale_src]
        if pl.has_fresh:
            U[pl.fresh_dst] = Y[pl.fresh_src]
        a = _pc()
        c = pl.component
        if pl.in_n:
            st = pl.set_real(c, pl.in_vr, pl.in_n, pl.in_ptr)
            if st > 1:
                pl.inst._fail("fmi2SetReal", st, t)
        st = pl.do_step(c, t, h, 1)
        if st > 1:
            pl.inst._fail("fmi2DoStep", st, t)
        if pl.out_n:
            st = pl.get_real(c, pl.out_vr, pl.out_n, pl.out_ptr)
            if st > 1:
                pl.inst._fail("fmi2GetReal", st, t1)
        pl.fmi_time += _pc() - a


def jacobi_step(plans, t: float, h: float, stale: np.ndarray, Y: np.ndarray, U: np.ndarray) -> None:
    """Step every FMU from the step-start outputs: set all inputs, step all, then read all outputs."""
    t1 = t + h
    for pl in plans:
        if pl.has_stale:
            U[pl.stale_dst] = stale[pl.stale_src]
    for pl in plans:
        a = _pc()
        c = pl.component
        if pl.in_n:
            st = pl.set_real(c, pl.in_vr, pl.in_n, pl.in_ptr)
            if st > 1:
                pl.inst._fail("fmi2SetReal", st, t)
        st = pl.do_step(c, t, h, 1)
        if st > 1:
            pl.inst._fail("fmi2DoStep", st, t)
        pl.fmi_time += _pc() - a
    for pl in plans:
        a = _pc()
        if pl.out_n:
            st = pl.get_real(pl.component, pl.out_vr, pl.out_n, pl.out_ptr)
            if st > 1:
                pl.inst._fail("fmi2GetReal", st, t1)
        pl.fmi_time += _pc() - a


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

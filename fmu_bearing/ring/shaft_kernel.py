"""The sub-steps of the shaft coupling (coupling_point = shaft) in one kernel call.

Equations and scheme: fmu_bearing/shaft_coupling.py. Per sub-step of length h the journal
(mass m, stub k, d to the host's point P, gravity g along -y) takes a Newmark
average-acceleration step with the film force linearized by the bearing's step linearization
(the outputs journal.F*, journal.dF.., journal.F*_drift of the sub-step before)::

    [(4 m / h^2 + k + 2 d / h) I - Kf - (2 / h) Cf] dx
        = F + drift - 2 Cf v0 + k (x_P1 - x0) + d (v_P1 + v0) - m g e_y + m (4 v0 / h + a0)
    v1 = 2 dx / h - v0

and :func:`kernels.advance_kernel` then integrates the ring along the journal's path
(``inputs_at = step_end`` inside). P's path is the cubic ``x_P(tau) = sum_i c_i tau^i`` per
coordinate (rows 0, 1 of ``path``) and the speed ``omega(tau) = w0 + wd tau`` (row 2).
"""
from __future__ import annotations

import math

import numba as nb

from .kernels import advance_kernel
from .state import ST_OK

#: status of the shaft kernel beyond the ring's: the journal left the clearance (a diverging
#: host), or the journal step's 2 x 2 system was singular
ST_SHAFT_EPS = 20
ST_SHAFT_SINGULAR = 21
#: shaft_par entries: journal mass [kg], stub stiffness [N/m], damping [N s/m], gravity [m/s^2],
#: largest journal-ring distance [m] (input_eps_limit * inner.C)
SP_M, SP_K, SP_D, SP_G, SP_RMAX = range(5)
N_SHAFT_PAR = 5
#: out_idx entries: where journal.Fx, Fy, the 8 dF.., the 2 drifts and ring.x, y sit in ``out``
N_OUT_IDX = 14


@nb.njit(cache=True)
def _path_at(path, tau, p, vp):
    """P's position and velocity at tau (cubic rows 0, 1 of path); returns omega at tau."""
    for c in range(2):
        p[c] = path[c, 0] + tau * (path[c, 1] + tau * (path[c, 2] + tau * path[c, 3]))
        vp[c] = path[c, 1] + tau * (2.0 * path[c, 2] + 3.0 * tau * path[c, 3])
    return path[2, 0] + path[2, 1] * tau


@nb.njit(cache=True)
def shaft_advance_kernel(model, params, coef_i, coef_o, inputs, housing, y, active, jac, ws,
                         scratch, iscratch, results, gather, out, backup, out_idx, shaft_par,
                         path, n_sub, h_step, t0, xj, aj, jin, f_mean):
    """``n_sub`` equal sub-steps over ``h_step``: journal ``xj`` (x, y, vx, vy) and its
    acceleration ``aj`` advanced, the ring by advance_kernel; ``f_mean`` gets the trapezoidal
    mean over the step of the stub's force on the journal, k (x_P - x_J) + d (v_P - v_J).
    Returns ST_OK or the first failing status (the state is then partly advanced: the caller
    restores it)."""
    m, k, d, g, rmax = (shaft_par[SP_M], shaft_par[SP_K], shaft_par[SP_D], shaft_par[SP_G],
                        shaft_par[SP_RMAX])
    h = h_step / n_sub
    p = jin[0:2].copy()
    vp = jin[0:2].copy()
    _path_at(path, 0.0, p, vp)
    for c in range(2):
        f_mean[c] = 0.5 * (k * (p[c] - xj[c]) + d * (vp[c] - xj[2 + c]))
    for i in range(n_sub):
        w1 = _path_at(path, (i + 1) * h, p, vp)
        # journal step: A dx = r with the linearized film
        kxx, kxy, cxx, cxy = out[out_idx[2]], out[out_idx[3]], out[out_idx[4]], out[out_idx[5]]
        kyx, kyy, cyx, cyy = out[out_idx[6]], out[out_idx[7]], out[out_idx[8]], out[out_idx[9]]
        diag = 4.0 * m / (h * h) + k + 2.0 * d / h
        a11 = diag - kxx - 2.0 / h * cxx
        a12 = -kxy - 2.0 / h * cxy
        a21 = -kyx - 2.0 / h * cyx
        a22 = diag - kyy - 2.0 / h * cyy
        v0x, v0y = xj[2], xj[3]
        r1 = (out[out_idx[0]] + out[out_idx[10]] - 2.0 * (cxx * v0x + cxy * v0y)
              + k * (p[0] - xj[0]) + d * (vp[0] + v0x) + m * (4.0 * v0x / h + aj[0]))
        r2 = (out[out_idx[1]] + out[out_idx[11]] - 2.0 * (cyx * v0x + cyy * v0y)
              + k * (p[1] - xj[1]) + d * (vp[1] + v0y) + m * (4.0 * v0y / h + aj[1]) - m * g)
        det = a11 * a22 - a12 * a21
        if not (abs(det) > 0.0) or not math.isfinite(det):
            return ST_SHAFT_SINGULAR
        dx = (a22 * r1 - a12 * r2) / det
        dy = (a11 * r2 - a21 * r1) / det
        jin[0] = xj[0] + dx
        jin[1] = xj[1] + dy
        jin[2] = 2.0 * dx / h - v0x
        jin[3] = 2.0 * dy / h - v0y
        jin[4] = w1
        st = advance_kernel(model, params, coef_i, coef_o, inputs, jin, housing, h, y, active, jac,
                            ws, scratch, iscratch, results, gather, out, backup)
        if st != ST_OK:
            return st
        for c in range(4):
            xj[c] = jin[c]
        for c in range(2):
            fs = k * (p[c] - xj[c]) + d * (vp[c] - xj[2 + c])
            aj[c] = (out[out_idx[c]] + fs - (m * g if c == 1 else 0.0)) / m
            f_mean[c] += (0.5 if i == n_sub - 1 else 1.0) * fs
        if math.hypot(xj[0] - out[out_idx[12]], xj[1] - out[out_idx[13]]) > rmax:
            return ST_SHAFT_EPS
    for c in range(2):
        f_mean[c] /= n_sub
    return ST_OK

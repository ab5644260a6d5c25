"""Floating ring and elastic mount: equations of motion and their stiff integration (numba).

States ``y`` (docs/bearing_model.md):

    0-1 ring centre x_R, y_R [m]        2-3 ring velocity [m/s]      4 ring spin omega_R [rad/s]
    5-6 mount deflection u = x_bore - x_housing [m]                  7-8 its rate w [m/s]

Equations (seed 002 App. A and §2, seed 003 eq. 3):

    m_R a_R      = -F_i + F_o + m_R g            (F_i: inner film force on the journal,
    J_R dw_R/dt  = T_b,i + T_j,o                  F_o: outer film force on the ring)
    m_B (a_H + dw/dt) = -F_o - K u - D w + m_B g  (elastic mount with mass m_B)
    D du/dt      = -F_o - K u                     (massless elastic mount, D > 0)

With ``ring_fixed`` the ring is part of the bore (its mass joins the mount) and the inner
film is a plain journal bearing in the housing (seed 002 App. C.1).  Gravity acts along -y.

The ring is light and its films stiff and strongly damped (time constants of microseconds),
so a macro step is split into sub-steps of at most ``h_sub_max`` integrated with the
L-stable two-stage SDIRK method of Alexander (1977, order 2, gamma = 1 - 1/sqrt 2), each
stage solved by Newton's method with a finite-difference Jacobian; a sub-step whose Newton
iteration fails is halved.  Journal and housing motion over the macro step come from the
inputs: ``inputs_at = step_start`` extrapolates x(t + tau) = x0 + v0 tau from the inputs
at the step start (Jacobi-type masters); ``step_end`` takes the inputs as the state at the
step end and interpolates a cubic Hermite from the previous inputs (Gauss-Seidel masters).
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..film.global_forces import (N_GEOM, N_RES, R_DISS, R_FX, R_FY, R_TB, R_TJ, ST_OK,
                          film_global)

N_STATE = 9
# scalar parameters
(P_MR, P_JR, P_FIXED, P_ELASTIC, P_KX, P_KY, P_DX, P_DY, P_MB, P_G, P_MODEL,
 P_H_SUB, P_INPUTS_AT, P_LIN, P_RESIDUAL) = range(15)
N_PARAM = 15
# journal input vector: x, y, vx, vy, omega ; housing: x, y, vx, vy
N_JOURNAL, N_HOUSING = 5, 4

ST_NEWTON = 10
#: length of the work-state vector ``ws``: 0-4 the integrator's (see advance), 5-7 the drift
#: residual's (the residual x, y [N] added to the drift and the step H [s] it was made for, 0 =
#: none; see step_kernel)
N_WS = 8
STATUS_TEXT = {0: "ok", 1: "non-finite film state", 2: "film state outside the table",
               10: "ring integration did not converge"}

_GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
#: Newton tolerance of a stage, relative to the state scale (C for positions, 1e4 C/s for
#: velocities, 1e3 rad/s for the ring spin).
NEWTON_TOL = 1e-7


@nb.njit(cache=True)
def boundary_motion(p, j0, j1, h0, h1, big_h, tau, jm, hm):
    """Journal (x, y, vx, vy, omega) into jm and housing (x, y, vx, vy, ax, ay) into hm.

    Channel pairs (x = a[k], v = a[k + 2]): with ``inputs_at = step_end`` the cubic Hermite
    through (x0, v0) at the step start and (x1, v1) at its end, at s = tau / H (its basis is
    the same for all channels); with ``step_start`` x0 + v0 tau, v0, no acceleration."""
    if int(p[P_INPUTS_AT]) == 0 or big_h <= 0.0:
        for k in range(2):
            jm[k] = j0[k] + j0[k + 2] * tau
            jm[k + 2] = j0[k + 2]
            hm[k] = h0[k] + h0[k + 2] * tau
            hm[k + 2] = h0[k + 2]
            hm[k + 4] = 0.0
        jm[4] = j0[4]
        return
    s = tau / big_h
    s2 = s * s
    s3 = s2 * s
    ih = 1.0 / big_h
    # position, velocity and acceleration weights of x0, H v0, x1, H v1
    p00 = 2 * s3 - 3 * s2 + 1
    p10 = s3 - 2 * s2 + s
    p01 = -2 * s3 + 3 * s2
    p11 = s3 - s2
    d00 = (6 * s2 - 6 * s) * ih
    d10 = 3 * s2 - 4 * s + 1
    d01 = (-6 * s2 + 6 * s) * ih
    d11 = 3 * s2 - 2 * s
    a00 = (12 * s - 6) * ih * ih
    a10 = (6 * s - 4) * ih
    a01 = (-12 * s + 6) * ih * ih
    a11 = (6 * s - 2) * ih
    for k in range(2):
        x0, v0, x1, v1 = j0[k], j0[k + 2], j1[k], j1[k + 2]
        jm[k] = p00 * x0 + p10 * big_h * v0 + p01 * x1 + p11 * big_h * v1
        jm[k + 2] = d00 * x0 + d10 * v0 + d01 * x1 + d11 * v1
        x0, v0, x1, v1 = h0[k], h0[k + 2], h1[k], h1[k + 2]
        hm[k] = p00 * x0 + p10 * big_h * v0 + p01 * x1 + p11 * big_h * v1
        hm[k + 2] = d00 * x0 + d10 * v0 + d01 * x1 + d11 * v1
        hm[k + 4] = a00 * x0 + a10 * v0 + a01 * x1 + a11 * v1
    jm[4] = j0[4] + (j1[4] - j0[4]) * tau / big_h


@nb.njit(cache=True)
def _films(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, jm, hm, wx, wy, work,
           res_i, res_o):
    """Both films with the bore moving at housing velocity + (wx, wy) (the mount rate when
    elastic); returns (status, force of the films on the bore x, y)."""
    fixed = p[P_FIXED] != 0.0
    elastic = p[P_ELASTIC] != 0.0
    if elastic:
        bx = hm[0] + y[5]
        by = hm[1] + y[6]
        bvx = hm[2] + wx
        bvy = hm[3] + wy
    else:
        bx, by, bvx, bvy = hm[0], hm[1], hm[2], hm[3]
    if fixed:
        rx, ry, rvx, rvy, wr = bx, by, bvx, bvy, 0.0
    else:
        rx, ry, rvx, rvy, wr = y[0], y[1], y[2], y[3], y[4]
    st = film_global(model, ci, dui, dai, emi, gi, jm[0] - rx, jm[1] - ry, jm[2] - rvx,
                     jm[3] - rvy, jm[4], wr, work, res_i)
    if st != ST_OK:
        return st, 0.0, 0.0
    if fixed:
        for k in range(N_RES):
            res_o[k] = 0.0
        return ST_OK, -res_i[R_FX], -res_i[R_FY]
    st = film_global(model, co, duo, dao, emo, go, rx - bx, ry - by, rvx - bvx, rvy - bvy,
                     wr, 0.0, work, res_o)
    return st, -res_o[R_FX], -res_o[R_FY]


@nb.njit(cache=True)
def evaluate(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, jm, hm, work,
             res_i, res_o, dy):
    """Right-hand side ``dy`` and both film results at state ``y``; returns a status.

    With a massless elastic mount the mount rate w is algebraic,
    ``D w = F_bore(w) - K u``, where the film force on the bore depends on w through the
    film's squeeze damping; it is solved by Newton's method (2 x 2, finite differences)
    and stored in y[7:9] (dy[5:7] = w)."""
    fixed = p[P_FIXED] != 0.0
    elastic = p[P_ELASTIC] != 0.0
    g = p[P_G]
    mass_b = p[P_MB] + (p[P_MR] if fixed else 0.0)
    wx = y[7]
    wy = y[8]
    st, fbx, fby = _films(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, jm, hm,
                          wx, wy, work, res_i, res_o)
    if st != ST_OK:
        return st
    if elastic and mass_b <= 0.0:
        kx, ky, dmx, dmy = p[P_KX], p[P_KY], p[P_DX], p[P_DY]
        solved = False
        for it in range(50):
            gx = fbx - kx * y[5] - dmx * wx
            gy = fby - ky * y[6] - dmy * wy
            size = abs(fbx) + abs(fby) + abs(kx * y[5]) + abs(ky * y[6]) + abs(dmx * wx) \
                + abs(dmy * wy) + 1e-300
            if abs(gx) + abs(gy) <= 1e-11 * size + 1e-14:      # N
                solved = True
                break
            dw = 1e-7 * (abs(wx) + abs(wy)) + 1e-3 * gi[2]
            st, f1x, f1y = _films(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y,
                                  jm, hm, wx + dw, wy, work, res_i, res_o)
            if st != ST_OK:
                return st
            st, f2x, f2y = _films(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y,
                                  jm, hm, wx, wy + dw, work, res_i, res_o)
            if st != ST_OK:
                return st
            a11 = (f1x - fbx) / dw - dmx
            a21 = (f1y - fby) / dw
            a12 = (f2x - fbx) / dw
            a22 = (f2y - fby) / dw - dmy
            det = a11 * a22 - a12 * a21
            if det == 0.0:
                return ST_NEWTON
            wx -= (a22 * gx - a12 * gy) / det
            wy -= (-a21 * gx + a11 * gy) / det
            st, fbx, fby = _films(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y,
                                  jm, hm, wx, wy, work, res_i, res_o)
            if st != ST_OK:
                return st
        if not solved:
            return ST_NEWTON
        y[7] = wx
        y[8] = wy
    for k in range(N_STATE):
        dy[k] = 0.0
    if not fixed:
        mr = p[P_MR]
        dy[0] = y[2]
        dy[1] = y[3]
        dy[2] = (-res_i[R_FX] + res_o[R_FX]) / mr
        dy[3] = (-res_i[R_FY] + res_o[R_FY]) / mr - g
        dy[4] = (res_i[R_TB] + res_o[R_TJ]) / p[P_JR]
    if elastic:
        if mass_b > 0.0:
            dy[5] = y[7]
            dy[6] = y[8]
            dy[7] = (fbx - p[P_KX] * y[5] - p[P_DX] * y[7]) / mass_b - hm[4]
            dy[8] = (fby - p[P_KY] * y[6] - p[P_DY] * y[8]) / mass_b - hm[5] - g
        else:
            dy[5] = wx
            dy[6] = wy
    return ST_OK


@nb.njit(cache=True)
def _rhs(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1, big_h,
         tau, y, jm, hm, work, res_i, res_o, dy):
    boundary_motion(p, j0, j1, h0, h1, big_h, tau, jm, hm)
    st = evaluate(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, jm, hm, work,
                  res_i, res_o, dy)
    if st == ST_OK and p[P_ELASTIC] != 0.0 and p[P_MB] + (p[P_MR] if p[P_FIXED] != 0.0 else 0.0) <= 0.0:
        y[7] = dy[5]     # massless mount: the rate is algebraic
        y[8] = dy[6]
    return st


@nb.njit(cache=True)
def _lu_factor(a, piv, n):
    """In-place LU with partial pivoting of the leading n x n block."""
    for k in range(n):
        m = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                m = i
        piv[k] = m
        if big == 0.0:
            return False
        if m != k:
            for j in range(n):
                t = a[k, j]
                a[k, j] = a[m, j]
                a[m, j] = t
        for i in range(k + 1, n):
            a[i, k] /= a[k, k]
            f = a[i, k]
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]
    return True


@nb.njit(cache=True)
def _lu_solve(a, piv, b, n):
    for k in range(n):
        m = piv[k]
        if m != k:
            t = b[k]
            b[k] = b[m]
            b[m] = t
    for i in range(n):
        for j in range(i):
            b[i] -= a[i, j] * b[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            b[i] -= a[i, j] * b[j]
        b[i] /= a[i, i]


@nb.njit(cache=True)
def _jacobian(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1, big_h,
              tau, y, f0, active, scale, jm, hm, work, res_i, res_o, ys, f1, jac):
    """Forward-difference Jacobian of the active states (jac is len(active) square)."""
    na = active.shape[0]
    for k in range(N_STATE):
        ys[k] = y[k]
    for a in range(na):
        k = active[a]
        dk = 1e-7 * scale[k]
        ys[k] = y[k] + dk
        st = _rhs(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1,
                  big_h, tau, ys, jm, hm, work, res_i, res_o, f1)
        ys[k] = y[k]
        if st != ST_OK:
            return st
        for b in range(na):
            jac[b, a] = (f1[active[b]] - f0[active[b]]) / dk
    return ST_OK


@nb.njit(cache=True)
def advance(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1,
            big_h, y, scale, active, jac, ws, scratch, iscratch):
    """Advance ``y`` over the macro step ``big_h`` (in place). Returns a status code.

    ``jac`` (n_active square) and ``ws`` (N_WS: [jacobian valid (2: fresh at this state, from
    step_linearization), sub-steps since computed, Newton iterations, Jacobian evaluations,
    last contraction rate], the counters for diagnostics) are the reusable Jacobian and its
    bookkeeping: a simplified Newton iteration uses it until it converges slowly, then it is
    recomputed (it is part of the state for exact restarts).  When the step starts with a
    Jacobian from its own start state (ws[0] = 2), a stage counts as converged after its first
    iteration when theta / (1 - theta) times the update is below the tolerance, theta the last
    contraction rate (Hairer & Wanner IV.8, eq. 8.12): about 5 instead of 8 iterations per
    10 us macro step."""
    n = N_STATE
    na = active.shape[0]
    nf = ci.shape[0]
    jm = scratch[0:5]
    hm = scratch[5:11]
    work = scratch[11:11 + 3 * nf].reshape((nf, 3))
    o = 11 + 3 * nf
    res_i = scratch[o:o + N_RES]
    res_o = scratch[o + N_RES:o + 2 * N_RES]
    o += 2 * N_RES
    f0 = scratch[o:o + n]
    f1 = scratch[o + n:o + 2 * n]
    k1 = scratch[o + 2 * n:o + 3 * n]
    k2 = scratch[o + 3 * n:o + 4 * n]
    yt = scratch[o + 4 * n:o + 5 * n]
    ys = scratch[o + 5 * n:o + 6 * n]
    o += 6 * n
    r = scratch[o:o + na]
    mat = scratch[o + na:o + na + na * na].reshape((na, na))
    piv = iscratch[0:na]
    for k in range(n):
        k1[k] = 0.0
        k2[k] = 0.0
    h_max = p[P_H_SUB]
    n_sub = max(1, int(math.ceil(big_h / h_max - 1e-9)))
    h = big_h / n_sub
    tau = 0.0
    halvings = 0
    fresh = False
    have_slope = False
    # a Jacobian from this very state (step_linearization): a small, steady contraction rate,
    # so the first iteration may already be accepted on the error it predicts
    eta_first = ws[0] == 2.0
    while tau < big_h * (1.0 - 1e-12):
        h = min(h, big_h - tau)
        if ws[0] == 0.0 or ws[1] >= 200.0:
            st = _rhs(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1,
                      big_h, tau, y, jm, hm, work, res_i, res_o, f0)
            if st != ST_OK:
                return st
            st = _jacobian(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0,
                           h1, big_h, tau, y, f0, active, scale, jm, hm, work, res_i, res_o,
                           ys, f1, jac)
            if st != ST_OK:
                return st
            ws[0] = 1.0
            ws[1] = 0.0
            ws[3] += 1.0
            fresh = True
        for a in range(na):
            for b in range(na):
                mat[a, b] = (1.0 if a == b else 0.0) - _GAMMA * h * jac[a, b]
        if not _lu_factor(mat, piv, na):
            return ST_NEWTON
        ok = True
        slow = False
        # predictor: the converged end slope of the previous sub-step, or, at the first
        # sub-step, k = 0 (Y = y: the first iteration is then a linearly implicit Euler step,
        # robust for the stiff film modes, which an explicit predictor would overshoot)
        for k in range(n):
            k1[k] = k2[k] if have_slope else 0.0
        for stage in range(2):
            t_stage = tau + (_GAMMA * h if stage == 0 else h)
            if stage == 1:
                for k in range(n):
                    k2[k] = k1[k]
            converged = False
            err_prev = 0.0
            for it in range(10):
                for k in range(n):
                    kk = k1[k] if stage == 0 else k2[k]
                    base = y[k] + ((1.0 - _GAMMA) * h * k1[k] if stage == 1 else 0.0)
                    yt[k] = base + _GAMMA * h * kk
                st = _rhs(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1,
                          h0, h1, big_h, t_stage, yt, jm, hm, work, res_i, res_o, f1)
                ws[2] += 1.0
                if st != ST_OK:
                    ok = False
                    break
                for a in range(na):
                    k = active[a]
                    r[a] = (k1[k] if stage == 0 else k2[k]) - f1[k]
                _lu_solve(mat, piv, r, na)
                err = 0.0
                for a in range(na):
                    k = active[a]
                    if stage == 0:
                        k1[k] -= r[a]
                    else:
                        k2[k] -= r[a]
                    e = abs(r[a]) * _GAMMA * h / (NEWTON_TOL * (scale[k] + abs(yt[k])))
                    if e > err:
                        err = e
                if not (err < 1e300):
                    ok = False
                    break
                # converged when the update, or the remaining error estimated from the
                # contraction rate theta (Hairer & Wanner IV.8), is below the tolerance
                # (at the first iteration theta is the rate of the previous stage, ws[4]:
                # Hairer & Wanner IV.8, eq. 8.12 with eta_0 from the last rate)
                if it > 0:
                    theta = err / err_prev if err_prev > 0.0 else 0.0
                    ws[4] = theta
                else:
                    theta = max(ws[4], 1e-3)
                if it > 0 and theta >= 1.0 and err > 1.0:
                    ok = False                   # diverging: fresh Jacobian or smaller step
                    break
                if err < 1.0 or ((it > 0 or eta_first) and theta < 1.0
                                 and err * theta / (1.0 - theta) < 1.0):
                    converged = True
                    if it > 5:
                        slow = True
                    break
                err_prev = err
            if not (ok and converged):
                ok = False
                break
        if not ok:
            have_slope = False
            ws[0] = 0.0                      # retry with a fresh Jacobian, then halve
            if fresh:
                halvings += 1
                if halvings > 20:
                    return ST_NEWTON
                h *= 0.5
            fresh = False
            continue
        for k in range(n):
            y[k] += (1.0 - _GAMMA) * h * k1[k] + _GAMMA * h * k2[k]
        tau += h
        have_slope = True
        if halvings > 0:                     # a success: let the sub-step grow back
            halvings -= 1
            h = min(2.0 * h, big_h / n_sub)
        ws[1] += 1.0
        if slow:
            ws[0] = 0.0
        fresh = False
    # (the outputs evaluated next at this state set the algebraic rate of a massless mount)
    for k in range(n):
        if not (abs(y[k]) < 1e300):
            return 1
    return ST_OK


@nb.njit(cache=True)
def outputs(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1, big_h,
            y, out_i, out_o, lin, extra, scratch, ring_held=True):
    """Film results at the step end into out_i / out_o, the journal-force linearization
    (dFx/dx, dFx/dy, dFy/dx, dFy/dy, dFx/dvx, dFx/dvy, dFy/dvx, dFy/dvy) into ``lin``, and
    [housing Fx, Fy, bore x, y rel. housing, ring x, y, journal x, y, vx, vy, omega] into
    ``extra``.  The linearization holds the ring state fixed (see docs)."""
    nf = ci.shape[0]
    jm = scratch[0:5]
    hm = scratch[5:11]
    work = scratch[11:11 + 3 * nf].reshape((nf, 3))
    o = 11 + 3 * nf
    dy = scratch[o:o + N_STATE]
    res = scratch[o + N_STATE:o + N_STATE + N_RES]
    fp = scratch[o + N_STATE + N_RES:o + N_STATE + N_RES + 2]
    fm = scratch[o + N_STATE + N_RES + 2:o + N_STATE + N_RES + 4]
    boundary_motion(p, j0, j1, h0, h1, big_h, big_h, jm, hm)
    st = evaluate(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, jm, hm, work,
                  out_i, out_o, dy)
    if st != ST_OK:
        return st
    fixed = p[P_FIXED] != 0.0
    elastic = p[P_ELASTIC] != 0.0
    if elastic:
        extra[0] = p[P_KX] * y[5] + p[P_DX] * y[7]
        extra[1] = p[P_KY] * y[6] + p[P_DY] * y[8]
        extra[2] = y[5]
        extra[3] = y[6]
    else:
        extra[0] = -out_i[R_FX] if fixed else -out_o[R_FX]
        extra[1] = -out_i[R_FY] if fixed else -out_o[R_FY]
        extra[2] = 0.0
        extra[3] = 0.0
    bx = hm[0] + (y[5] if elastic else 0.0)
    by = hm[1] + (y[6] if elastic else 0.0)
    bvx = hm[2] + (y[7] if elastic else 0.0)
    bvy = hm[3] + (y[8] if elastic else 0.0)
    if fixed:
        rx, ry, rvx, rvy, wr = bx, by, bvx, bvy, 0.0
    else:
        rx, ry, rvx, rvy, wr = y[0], y[1], y[2], y[3], y[4]
    extra[4] = rx
    extra[5] = ry
    for k in range(5):
        extra[6 + k] = jm[k]
    if not ring_held:  # step_linearization fills lin
        return ST_OK
    # linearization of the inner film force on the journal, ring frozen (central differences)
    c = gi[2]
    dxs = 1e-6 * c
    dvs = 1e-6 * c * (abs(jm[4]) + abs(wr) + 1e3)
    dx0 = jm[0] - rx
    dy0 = jm[1] - ry
    vx0 = jm[2] - rvx
    vy0 = jm[3] - rvy
    for k in range(4):
        for sgn in range(2):
            s = 1.0 if sgn == 0 else -1.0
            ddx = dx0 + (s * dxs if k == 0 else 0.0)
            ddy = dy0 + (s * dxs if k == 1 else 0.0)
            dvx = vx0 + (s * dvs if k == 2 else 0.0)
            dvy = vy0 + (s * dvs if k == 3 else 0.0)
            st = film_global(model, ci, dui, dai, emi, gi, ddx, ddy, dvx, dvy, jm[4], wr,
                             work, res)
            if st != ST_OK:
                return st
            if sgn == 0:
                fp[0] = res[R_FX]
                fp[1] = res[R_FY]
            else:
                fm[0] = res[R_FX]
                fm[1] = res[R_FY]
        step = 2.0 * (dxs if k < 2 else dvs)
        col = k % 2
        base = 0 if k < 2 else 4
        lin[base + col] = (fp[0] - fm[0]) / step        # dFx/d(.)
        lin[base + 2 + col] = (fp[1] - fm[1]) / step    # dFy/d(.)
    return ST_OK


@nb.njit(cache=True)
def step_linearization(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, j0, j1, h0, h1,
                       big_h, y, scale, active, lin, drift, jac, ws, scratch, iscratch,
                       base_i, base_o, generic=False):
    """Linearization of the journal force over the next macro step H, with the ring's (and
    mount's) own dynamics in it (``linearization = "step"``, docs/bearing_model.md).

    With z the active ring/mount states, u = (x, y, vx, vy) of the journal and, at the step
    end just reached, z' = f(z, u), F = F(z, u), A = df/dz, B = df/du, F_z = dF/dz and F_u =
    dF/du (forward differences), one trapezoidal step of the linearized states over H from
    the current state with the journal moved by du at its end gives

        dz = S (H f + H/2 B du),  S = (I - H/2 A)^-1
        F(t + H) = F + D + Z du,  D = F_z S H f,  Z = F_u + H/2 F_z S B.

    Z goes to the 8 entries of ``lin`` (dF/d(x, y) then dF/d(vx, vy)); D (N) goes to
    ``drift``: the force change over the step that the bearing's own state motion brings at
    fixed journal motion.  F_u is the ring-held linearization (here by forward differences);
    Z tends to it as H -> 0.  A is also left in ``jac`` (ws[0] = 2: fresh at this state): the
    next macro step starts from this state, and its SDIRK stages converge in about two
    simplified Newton iterations with it (about three with a Jacobian kept over many steps)."""
    na = active.shape[0]
    nf = ci.shape[0]
    # all work arrays are views of ``scratch`` (no allocation in the step): outputs() is done
    # with it by now
    o = 0
    jm = scratch[o:o + 5]
    o += 5
    hm = scratch[o:o + 6]
    o += 6
    work = scratch[o:o + 3 * nf].reshape((nf, 3))
    o += 3 * nf
    res_i = scratch[o:o + N_RES]
    o += N_RES
    res_o = scratch[o:o + N_RES]
    o += N_RES
    f0 = scratch[o:o + N_STATE]
    o += N_STATE
    f1 = scratch[o:o + N_STATE]
    o += N_STATE
    yy = scratch[o:o + N_STATE]
    o += N_STATE
    A = scratch[o:o + na * na].reshape((na, na))
    o += na * na
    M = scratch[o:o + na * na].reshape((na, na))
    o += na * na
    Fz = scratch[o:o + 2 * na].reshape((2, na))
    o += 2 * na
    rhs = scratch[o:o + 5 * na].reshape((na, 5))
    o += 5 * na
    Fu = scratch[o:o + 8].reshape((2, 4))
    o += 8
    jp = scratch[o:o + 5]
    o += 5
    col = scratch[o:o + na]
    o += na
    if o > scratch.shape[0] or na > iscratch.shape[0]:
        return ST_NEWTON  # (cannot happen with SCRATCH_SIZE and N_STATE as they are)
    piv = iscratch[0:na]
    boundary_motion(p, j0, j1, h0, h1, big_h, big_h, jm, hm)
    if not generic and p[P_FIXED] == 0.0 and p[P_ELASTIC] == 0.0 and na == 5:
        st = _rigid_mount_derivatives(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo,
                                      y, scale, jm, hm, work, res_i, res_o, f0, A, Fz, Fu, rhs,
                                      big_h, base_i, base_o)
        if st != ST_OK:
            return st
    else:
        st = _generic_derivatives(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y,
                                  scale, active, jm, hm, jp, work, res_i, res_o, f0, f1, yy, A,
                                  Fz, Fu, rhs, big_h)
        if st != ST_OK:
            return st
    for r_ in range(na):
        for c in range(na):
            jac[r_, c] = A[r_, c]
    ws[0] = 2.0
    ws[1] = 0.0
    return _condense_step(na, big_h, f0, active, A, M, Fz, Fu, rhs, col, piv, lin, drift)


@nb.njit(cache=True)
def _rigid_mount_derivatives(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, scale,
                             jm, hm, work, res_i, res_o, f0, A, Fz, Fu, rhs, big_h, base_i,
                             base_o):
    """A, F_z, F_u, H/2 B (into rhs[:, 1:5]) and f (f0) of a floating ring on a rigid mount
    from 10 single-film evaluations beyond the two at the state itself, ``base_i`` and
    ``base_o`` (the outputs just evaluated there): the inner film depends on journal - ring, so
    one perturbation of its gap gives both the journal and (negated) the ring derivative.
    States (x_R, y_R, vx_R, vy_R, omega_R); see step_linearization."""
    mr = p[P_MR]
    jr = p[P_JR]
    rx, ry, rvx, rvy, wr = y[0], y[1], y[2], y[3], y[4]
    ix = jm[0] - rx
    iy = jm[1] - ry
    ivx = jm[2] - rvx
    ivy = jm[3] - rvy
    ox = rx - hm[0]
    oy = ry - hm[1]
    ovx = rvx - hm[2]
    ovy = rvy - hm[3]
    fix, fiy, tbi = base_i[R_FX], base_i[R_FY], base_i[R_TB]
    fox, foy, tjo = base_o[R_FX], base_o[R_FY], base_o[R_TJ]
    f0[0] = rvx
    f0[1] = rvy
    f0[2] = (-fix + fox) / mr
    f0[3] = (-fiy + foy) / mr - p[P_G]
    f0[4] = (tbi + tjo) / jr
    c_i = gi[2]
    for q in range(5):
        # inner film: gap (x, y, vx, vy) then the ring spin (its omega_b)
        if q < 2:
            d = 1e-6 * c_i
        elif q < 4:
            d = 1e-6 * c_i * (abs(jm[4]) + abs(wr) + 1e3)
        else:
            d = 1e-6 * scale[4]
        st = film_global(model, ci, dui, dai, emi, gi, ix + (d if q == 0 else 0.0),
                         iy + (d if q == 1 else 0.0), ivx + (d if q == 2 else 0.0),
                         ivy + (d if q == 3 else 0.0), jm[4], wr + (d if q == 4 else 0.0),
                         work, res_i)
        if st != ST_OK:
            return st
        gx = (res_i[R_FX] - fix) / d
        gy = (res_i[R_FY] - fiy) / d
        gt = (res_i[R_TB] - tbi) / d
        sgn = -1.0 if q < 4 else 1.0        # d(gap)/d(ring state)
        Fz[0, q] = sgn * gx
        Fz[1, q] = sgn * gy
        A[2, q] = -sgn * gx / mr
        A[3, q] = -sgn * gy / mr
        A[4, q] = sgn * gt / jr
        if q < 4:
            Fu[0, q] = gx
            Fu[1, q] = gy
            rhs[0, 1 + q] = 0.0
            rhs[1, 1 + q] = 0.0
            rhs[2, 1 + q] = -0.5 * big_h * gx / mr
            rhs[3, 1 + q] = -0.5 * big_h * gy / mr
            rhs[4, 1 + q] = 0.5 * big_h * gt / jr
    for q in range(5):
        # outer film: gap = ring - bore (x, y, vx, vy), then the ring spin (its omega_j)
        d = 1e-6 * scale[q]
        st = film_global(model, co, duo, dao, emo, go, ox + (d if q == 0 else 0.0),
                         oy + (d if q == 1 else 0.0), ovx + (d if q == 2 else 0.0),
                         ovy + (d if q == 3 else 0.0), wr + (d if q == 4 else 0.0), 0.0, work,
                         res_o)
        if st != ST_OK:
            return st
        A[2, q] += (res_o[R_FX] - fox) / d / mr
        A[3, q] += (res_o[R_FY] - foy) / d / mr
        A[4, q] += (res_o[R_TJ] - tjo) / d / jr
    for q in range(5):
        A[0, q] = 1.0 if q == 2 else 0.0
        A[1, q] = 1.0 if q == 3 else 0.0
    return ST_OK


@nb.njit(cache=True)
def _generic_derivatives(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, y, scale,
                         active, jm, hm, jp, work, res_i, res_o, f0, f1, yy, A, Fz, Fu, rhs,
                         big_h):
    """A, F_z, F_u, H/2 B and f by forward differences of ``evaluate`` (any ring and mount)."""
    na = active.shape[0]
    for i in range(N_STATE):
        yy[i] = y[i]
    st = evaluate(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, yy, jm, hm, work,
                  res_i, res_o, f0)
    if st != ST_OK:
        return st
    fx0 = res_i[R_FX]
    fy0 = res_i[R_FY]
    for c in range(na):
        k = active[c]
        d = 1e-6 * scale[k]
        for i in range(N_STATE):
            yy[i] = y[i]
        yy[k] += d
        st = evaluate(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, yy, jm, hm, work,
                      res_i, res_o, f1)
        if st != ST_OK:
            return st
        for r_ in range(na):
            A[r_, c] = (f1[active[r_]] - f0[active[r_]]) / d
        Fz[0, c] = (res_i[R_FX] - fx0) / d
        Fz[1, c] = (res_i[R_FY] - fy0) / d
    c_i = gi[2]
    wr = 0.0 if p[P_FIXED] != 0.0 else y[4]
    for c in range(4):
        for i in range(5):
            jp[i] = jm[i]
        d = 1e-6 * c_i * (1.0 if c < 2 else abs(jm[4]) + abs(wr) + 1e3)
        jp[c] += d
        for i in range(N_STATE):
            yy[i] = y[i]
        st = evaluate(p, gi, go, model, ci, dui, dai, emi, co, duo, dao, emo, yy, jp, hm, work,
                      res_i, res_o, f1)
        if st != ST_OK:
            return st
        for r_ in range(na):
            rhs[r_, 1 + c] = 0.5 * big_h * (f1[active[r_]] - f0[active[r_]]) / d
        Fu[0, c] = (res_i[R_FX] - fx0) / d
        Fu[1, c] = (res_i[R_FY] - fy0) / d
    return ST_OK


@nb.njit(cache=True)
def _condense_step(na, big_h, f0, active, A, M, Fz, Fu, rhs, col, piv, lin, drift):
    """lin = F_u + F_z S H/2 B and drift = F_z S H f, S = (I - H/2 A)^-1 (step_linearization);
    ``rhs[:, 1:5]`` holds H/2 B on entry."""
    for r_ in range(na):
        rhs[r_, 0] = big_h * f0[active[r_]]
    for r_ in range(na):
        for c in range(na):
            M[r_, c] = (1.0 if r_ == c else 0.0) - 0.5 * big_h * A[r_, c]
    if not _lu_factor(M, piv, na):  # (I - H/2 A) singular: keep the ring-held linearization
        for i in range(2):
            drift[i] = 0.0
            for q in range(4):
                lin[(2 * i + q) if q < 2 else (4 + 2 * i + (q - 2))] = Fu[i, q]
        return ST_OK
    X = rhs
    for q in range(5):
        for r_ in range(na):
            col[r_] = rhs[r_, q]
        _lu_solve(M, piv, col, na)
        for r_ in range(na):
            X[r_, q] = col[r_]
    for i in range(2):
        s = 0.0
        for c in range(na):
            s += Fz[i, c] * X[c, 0]
        drift[i] = s
        for q in range(4):
            s = 0.0
            for c in range(na):
                s += Fz[i, c] * X[c, 1 + q]
            # lin layout: dFx/dx, dFx/dy, dFy/dx, dFy/dy, dFx/dvx, dFx/dvy, dFy/dvx, dFy/dvy
            idx = (2 * i + q) if q < 2 else (4 + 2 * i + (q - 2))
            lin[idx] = Fu[i, q] + s
    return ST_OK


# ---------------------------------------------------------------------- packed interface
# params = [pv (N_PARAM) | inner geometry (N_GEOM) | outer geometry | state scale (N_STATE) |
#           du_i, dalpha_i, eps_max_i, du_o, dalpha_o, eps_max_o]
OFF_GI = N_PARAM
OFF_GO = OFF_GI + N_GEOM
OFF_SCALE = OFF_GO + N_GEOM
OFF_SLICE = OFF_SCALE + N_STATE
N_PACKED = OFF_SLICE + 6
# inputs = [journal at t (5) | journal at t + H (5) | housing at t (4) | housing at t + H (4)]
N_INPUTS = 2 * N_JOURNAL + 2 * N_HOUSING
SCRATCH_SIZE = 512
N_OUT = 30
# results = out_i (N_RES) | out_o (N_RES) | lin (8) | extra (11) |
#           ring omega, ring speed ratio, power loss
OFF_LIN = 2 * N_RES
OFF_EXTRA = OFF_LIN + 8
OFF_DERIVED = OFF_EXTRA + 11
#: ring speed, speed ratio, power loss, then the force drift (x, y) of the step linearization
OFF_DRIFT = OFF_DERIVED + 3
N_RESULTS = OFF_DERIVED + 5


@nb.njit(cache=True)
def step_kernel(model, params, coef_i, coef_o, inputs, big_h, y, active, jac, ws, scratch,
                iscratch, results, do_advance, gather, out):
    """One call per macro step: advance (if ``do_advance``) then evaluate the outputs.

    Everything is packed into few arrays so that a call from Python costs little."""
    p = params[0:N_PARAM]
    gi = params[OFF_GI:OFF_GO]
    go = params[OFF_GO:OFF_SCALE]
    scale = params[OFF_SCALE:OFF_SLICE]
    dui = params[OFF_SLICE]
    dai = params[OFF_SLICE + 1]
    emi = params[OFF_SLICE + 2]
    duo = params[OFF_SLICE + 3]
    dao = params[OFF_SLICE + 4]
    emo = params[OFF_SLICE + 5]
    j0 = inputs[0:N_JOURNAL]
    j1 = inputs[N_JOURNAL:2 * N_JOURNAL]
    h0 = inputs[2 * N_JOURNAL:2 * N_JOURNAL + N_HOUSING]
    h1 = inputs[2 * N_JOURNAL + N_HOUSING:N_INPUTS]
    if do_advance:
        st = advance(p, gi, go, model, coef_i, dui, dai, emi, coef_o, duo, dao, emo, j0, j1,
                     h0, h1, big_h, y, scale, active, jac, ws, scratch, iscratch)
        if st != ST_OK:
            return st
    out_i = results[0:N_RES]
    out_o = results[N_RES:2 * N_RES]
    lin = results[OFF_LIN:OFF_EXTRA]
    extra = results[OFF_EXTRA:OFF_DERIVED]
    has_states = p[P_FIXED] == 0.0 or p[P_ELASTIC] != 0.0
    # only with inputs at the step end (Gauss-Seidel): a Jacobi-type master steps the rotor
    # from outputs evaluated at the bearing's extrapolated journal state, for which the
    # ring-held linearization is the stable choice (docs/bearing_model.md)
    step_lin = p[P_LIN] != 0.0 and p[P_INPUTS_AT] != 0.0 and do_advance and big_h > 0.0 and has_states
    # drift residual (parameter drift_residual, docs/bearing_model.md): the force this step end
    # was predicted to have from the step start's outputs, F + (drift - residual) + Z du
    resid = (p[P_RESIDUAL] != 0.0 and p[P_LIN] != 0.0 and p[P_INPUTS_AT] != 0.0 and do_advance
             and big_h > 0.0)
    have_pred = resid and ws[7] > 0.0 and abs(ws[7] - big_h) <= 1e-6 * big_h
    px = 0.0
    py = 0.0
    if have_pred:
        d0 = j1[0] - j0[0]
        d1 = j1[1] - j0[1]
        d2 = j1[2] - j0[2]
        d3 = j1[3] - j0[3]
        px = (results[R_FX] + results[OFF_DRIFT] - ws[5] + lin[0] * d0 + lin[1] * d1
              + lin[4] * d2 + lin[5] * d3)
        py = (results[R_FY] + results[OFF_DRIFT + 1] - ws[6] + lin[2] * d0 + lin[3] * d1
              + lin[6] * d2 + lin[7] * d3)
    st = outputs(p, gi, go, model, coef_i, dui, dai, emi, coef_o, duo, dao, emo, j0, j1, h0,
                 h1, big_h if do_advance else 0.0, y, out_i, out_o, lin, extra, scratch,
                 not step_lin)
    if st != ST_OK:
        return st
    results[OFF_DRIFT] = 0.0
    results[OFF_DRIFT + 1] = 0.0
    if step_lin:
        st = step_linearization(p, gi, go, model, coef_i, dui, dai, emi, coef_o, duo, dao, emo,
                                j0, j1, h0, h1, big_h, y, scale, active, lin,
                                results[OFF_DRIFT:OFF_DRIFT + 2], jac, ws, scratch, iscratch,
                                out_i, out_o)
        if st != ST_OK:
            return st
    if resid:
        rx = out_i[R_FX] - px if have_pred else 0.0
        ry = out_i[R_FY] - py if have_pred else 0.0
        results[OFF_DRIFT] += rx
        results[OFF_DRIFT + 1] += ry
        ws[5] = rx
        ws[6] = ry
        ws[7] = big_h
    else:
        ws[5] = 0.0
        ws[6] = 0.0
        ws[7] = 0.0
    wr = 0.0 if p[P_FIXED] != 0.0 else y[4]
    wj = extra[10]
    results[OFF_DERIVED] = wr
    results[OFF_DERIVED + 1] = wr / wj if wj != 0.0 else 0.0
    results[OFF_DERIVED + 2] = out_i[R_DISS] + out_o[R_DISS]
    for k in range(N_RESULTS):
        if not (abs(results[k]) < 1e300):
            return 1
    for k in range(gather.shape[0]):
        out[k] = results[gather[k]]
    return ST_OK


@nb.njit(cache=True)
def advance_kernel(model, params, coef_i, coef_o, inputs, journal, housing, big_h, y, active,
                   jac, ws, scratch, iscratch, results, gather, out, backup):
    """One macro step with its inputs: shift the new journal (5) and housing (4) inputs in
    (``inputs_at = step_end``: the previous step-end inputs become the step start; else both
    ends are the new inputs), then :func:`step_kernel`.  A failed step leaves nothing behind:
    inputs, y, jac, ws, results and out are restored from ``backup`` (at least
    N_INPUTS + N_STATE + jac.size + N_WS + N_RESULTS + out.size long)."""
    nj = N_JOURNAL
    nh = N_HOUSING
    na2 = jac.shape[0] * jac.shape[1]
    no = out.shape[0]
    o_y = N_INPUTS
    o_jac = o_y + N_STATE
    o_ws = o_jac + na2
    o_res = o_ws + N_WS
    o_out = o_res + N_RESULTS
    if o_out + no > backup.shape[0]:
        return ST_NEWTON  # (cannot happen with the core's backup size)
    for k in range(N_INPUTS):
        backup[k] = inputs[k]
    for k in range(N_STATE):
        backup[o_y + k] = y[k]
    for a in range(jac.shape[0]):
        for b in range(jac.shape[1]):
            backup[o_jac + a * jac.shape[1] + b] = jac[a, b]
    for k in range(N_WS):
        backup[o_ws + k] = ws[k]
    for k in range(N_RESULTS):
        backup[o_res + k] = results[k]
    for k in range(no):
        backup[o_out + k] = out[k]
    if params[P_INPUTS_AT] != 0.0:
        for k in range(nj):
            inputs[k] = inputs[nj + k]
            inputs[nj + k] = journal[k]
        for k in range(nh):
            inputs[2 * nj + k] = inputs[2 * nj + nh + k]
            inputs[2 * nj + nh + k] = housing[k]
    else:
        for k in range(nj):
            inputs[k] = journal[k]
            inputs[nj + k] = journal[k]
        for k in range(nh):
            inputs[2 * nj + k] = housing[k]
            inputs[2 * nj + nh + k] = housing[k]
    st = step_kernel(model, params, coef_i, coef_o, inputs, big_h, y, active, jac, ws, scratch,
                     iscratch, results, True, gather, out)
    if st != ST_OK:
        for k in range(N_INPUTS):
            inputs[k] = backup[k]
        for k in range(N_STATE):
            y[k] = backup[o_y + k]
        for a in range(jac.shape[0]):
            for b in range(jac.shape[1]):
                jac[a, b] = backup[o_jac + a * jac.shape[1] + b]
        for k in range(N_WS):
            ws[k] = backup[o_ws + k]
        for k in range(N_RESULTS):
            results[k] = backup[o_res + k]
        for k in range(no):
            out[k] = backup[o_out + k]
    return st


@nb.njit(cache=True)
def derivatives_kernel(model, params, coef_i, coef_o, y, journal, housing6, scratch, results, dy):
    """Right-hand side of the ring/mount states at one instant, for a monolithic integrator.

    ``journal`` = (x, y, vx, vy, omega), ``housing6`` = (x, y, vx, vy, ax, ay); fills ``dy``
    (N_STATE) and ``results`` (out_i | out_o, 2 N_RES).  Returns a status code."""
    p = params[0:N_PARAM]
    gi = params[OFF_GI:OFF_GO]
    go = params[OFF_GO:OFF_SCALE]
    nf = coef_i.shape[0]
    work = scratch[0:3 * nf].reshape((nf, 3))
    return evaluate(p, gi, go, model, coef_i, params[OFF_SLICE], params[OFF_SLICE + 1],
                    params[OFF_SLICE + 2], coef_o, params[OFF_SLICE + 3], params[OFF_SLICE + 4],
                    params[OFF_SLICE + 5], y, journal, housing6, work, results[0:N_RES],
                    results[N_RES:2 * N_RES], dy)

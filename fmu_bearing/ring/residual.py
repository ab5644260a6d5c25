"""Right-hand side of the ring and mount equations and its Jacobian (numba).

Equations ([Schweizer] App. A and §2, [Bin] eq. 3; docs/bearing_model.md):

    m_R a_R      = -F_i + F_o + m_R g            (F_i: inner film force on the journal,
    J_R dw_R/dt  = T_b,i + T_j,o                  F_o: outer film force on the ring)
    m_B (a_H + dw/dt) = -F_o - K u - D w + m_B g  (elastic mount with mass m_B)
    D du/dt      = -F_o - K u                     (massless elastic mount, D > 0)

With ``ring_fixed`` the ring is part of the bore (its mass joins the mount) and the inner
film is a plain journal bearing in the housing ([Schweizer] App. C.1).  Gravity acts along -y.
Journal and housing motion over the macro step come from the inputs: ``inputs_at =
step_start`` extrapolates x(t + tau) = x0 + v0 tau from the inputs at the step start
(Jacobi-type masters); ``step_end`` takes the inputs as the state at the step end and
interpolates a cubic Hermite from the previous inputs (Gauss-Seidel masters).
"""
from __future__ import annotations

import numba as nb

from ..film.global_forces import G_C, N_RES, R_FX, R_FY, R_TB, R_TJ, ST_OK, film_global
from .state import (N_STATE, P_DX, P_DY, P_ELASTIC, P_FIXED, P_G, P_INPUTS_AT, P_JR, P_KX,
                    P_KY, P_MB, P_MR, ST_NEWTON)


@nb.njit(cache=True, _nrt=False)
def boundary_motion(p, step, tau, jm, hm):
    """Journal (x, y, vx, vy, omega) into jm and housing (x, y, vx, vy, ax, ay) into hm at
    ``tau`` into the macro ``step``.

    Channel pairs (x = a[k], v = a[k + 2]): with ``inputs_at = step_end`` the cubic Hermite
    through (x0, v0) at the step start and (x1, v1) at its end, at s = tau / H (its basis is
    the same for all channels); with ``step_start`` x0 + v0 tau, v0, no acceleration."""
    j0, j1, h0, h1, big_h = step.j0, step.j1, step.h0, step.h1, step.big_h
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


@nb.njit(cache=True, _nrt=False)
def _films(b, y, jm, hm, wx, wy, work, res_i, res_o):
    """Both films with the bore moving at housing velocity + (wx, wy) (the mount rate when
    elastic); returns (status, force of the films on the bore x, y)."""
    p = b.p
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
    st = film_global(b.inner, jm[0] - rx, jm[1] - ry, jm[2] - rvx, jm[3] - rvy, jm[4], wr,
                     work, res_i)
    if st != ST_OK:
        return st, 0.0, 0.0
    if fixed:
        for k in range(N_RES):
            res_o[k] = 0.0
        return ST_OK, -res_i[R_FX], -res_i[R_FY]
    st = film_global(b.outer, rx - bx, ry - by, rvx - bvx, rvy - bvy, wr, 0.0, work, res_o)
    return st, -res_o[R_FX], -res_o[R_FY]


@nb.njit(cache=True, _nrt=False)
def evaluate(b, y, jm, hm, work, res_i, res_o, dy):
    """Right-hand side ``dy`` of bearing ``b`` and both film results at state ``y``, journal
    motion ``jm`` and housing motion ``hm``; returns a status.

    With a massless elastic mount the mount rate w is algebraic,
    ``D w = F_bore(w) - K u``, where the film force on the bore depends on w through the
    film's squeeze damping; it is solved by Newton's method (2 x 2, finite differences)
    and stored in y[7:9] (dy[5:7] = w)."""
    p = b.p
    fixed = p[P_FIXED] != 0.0
    elastic = p[P_ELASTIC] != 0.0
    g = p[P_G]
    mass_b = p[P_MB] + (p[P_MR] if fixed else 0.0)
    wx = y[7]
    wy = y[8]
    st, fbx, fby = _films(b, y, jm, hm, wx, wy, work, res_i, res_o)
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
            dw = 1e-7 * (abs(wx) + abs(wy)) + 1e-3 * b.inner.geom[G_C]
            st, f1x, f1y = _films(b, y, jm, hm, wx + dw, wy, work, res_i, res_o)
            if st != ST_OK:
                return st
            st, f2x, f2y = _films(b, y, jm, hm, wx, wy + dw, work, res_i, res_o)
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
            st, fbx, fby = _films(b, y, jm, hm, wx, wy, work, res_i, res_o)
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


@nb.njit(cache=True, _nrt=False)
def rhs(b, step, tau, y, w, dy):
    """dy = f(y) at ``tau`` into the macro ``step`` (boundary_motion, then evaluate), with the
    work arrays jm, hm, work, res_i, res_o of the record ``w``; a massless mount's algebraic
    rate is left in y[7:9]."""
    p = b.p
    boundary_motion(p, step, tau, w.jm, w.hm)
    st = evaluate(b, y, w.jm, w.hm, w.work, w.res_i, w.res_o, dy)
    if st == ST_OK and p[P_ELASTIC] != 0.0 and p[P_MB] + (p[P_MR] if p[P_FIXED] != 0.0 else 0.0) <= 0.0:
        y[7] = dy[5]     # massless mount: the rate is algebraic
        y[8] = dy[6]
    return st


@nb.njit(cache=True, _nrt=False)
def jacobian(b, step, tau, y, f0, active, w, jac):
    """Forward-difference Jacobian of the active states, jac[r, c] = (f_r(y + d_c e_c) - f0_r)
    / d_c with d_c = 1e-7 scale_c (jac is len(active) square; work arrays ys, f1 and those of
    :func:`rhs` from the record ``w``)."""
    na = active.shape[0]
    scale = b.scale
    ys = w.ys
    f1 = w.f1
    for k in range(N_STATE):
        ys[k] = y[k]
    for a in range(na):
        k = active[a]
        dk = 1e-7 * scale[k]
        ys[k] = y[k] + dk
        st = rhs(b, step, tau, ys, w, f1)
        ys[k] = y[k]
        if st != ST_OK:
            return st
        for c in range(na):
            jac[c, a] = (f1[active[c]] - f0[active[c]]) / dk
    return ST_OK

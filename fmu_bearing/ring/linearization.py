"""Outputs at the step end and the linearizations of the journal force (numba).

Two linearizations of the inner film force F on the journal (docs/bearing_model.md):

* ring held: F_u = dF/d(x, y, vx, vy) of the journal with the ring state frozen, by central
  differences (:func:`outputs`);
* over the step: with the ring's and mount's own dynamics in it, one trapezoidal step of the
  linearized states (:func:`step_linearization`).
"""
from __future__ import annotations

import numba as nb

from ..film.global_forces import G_C, R_FX, R_FY, R_TB, R_TJ, ST_OK, film_global
from .dense_solve import lu_factor, lu_solve
from .residual import boundary_motion, evaluate
from .state import (JAC_FRESH, N_STATE, P_DX, P_DY, P_ELASTIC, P_FIXED, P_G, P_JR, P_KX, P_KY,
                    P_MR, ST_NEWTON, WS_AGE, WS_JAC, linearization_work, linearization_work_size, output_work)


@nb.njit(cache=True, _nrt=False)
def outputs(b, step, y, res, scratch, ring_held=True):
    """Film results at the end of ``step`` into res.out_i / res.out_o, the ring-held journal
    force linearization (dFx/dx, dFx/dy, dFy/dx, dFy/dy, dFx/dvx, dFx/dvy, dFy/dvx, dFy/dvy)
    into ``res.lin`` (unless not ``ring_held``: step_linearization fills it), and [housing Fx,
    Fy, bore x, y rel. housing, ring x, y, journal x, y, vx, vy, omega] into ``res.extra``."""
    p = b.p
    out_i, out_o, lin, extra = res.out_i, res.out_o, res.lin, res.extra
    w = output_work(scratch, b.inner.coef.shape[0])
    jm, hm, work, fp, fm = w.jm, w.hm, w.work, w.fp, w.fm
    boundary_motion(p, step, step.big_h, jm, hm)
    st = evaluate(b, y, jm, hm, work, out_i, out_o, w.dy)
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
    c = b.inner.geom[G_C]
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
            st = film_global(b.inner, ddx, ddy, dvx, dvy, jm[4], wr, work, w.res)
            if st != ST_OK:
                return st
            if sgn == 0:
                fp[0] = w.res[R_FX]
                fp[1] = w.res[R_FY]
            else:
                fm[0] = w.res[R_FX]
                fm[1] = w.res[R_FY]
        step_ = 2.0 * (dxs if k < 2 else dvs)
        col = k % 2
        base = 0 if k < 2 else 4
        lin[base + col] = (fp[0] - fm[0]) / step_        # dFx/d(.)
        lin[base + 2 + col] = (fp[1] - fm[1]) / step_    # dFy/d(.)
    return ST_OK


@nb.njit(cache=True, _nrt=False)
def step_linearization(b, step, ring, res, scratch, iscratch, generic=False):
    """Linearization of the journal force over the next macro step H = step.big_h, with the
    ring's (and mount's) own dynamics in it (``linearization = "step"``, docs/bearing_model.md).

    With z the active ring/mount states, u = (x, y, vx, vy) of the journal and, at the step
    end just reached, z' = f(z, u), F = F(z, u), A = df/dz, B = df/du, F_z = dF/dz and F_u =
    dF/du (forward differences), one trapezoidal step of the linearized states over H from
    the current state with the journal moved by du at its end gives

        dz = S (H f + H/2 B du),  S = (I - H/2 A)^-1
        F(t + H) = F + D + Z du,  D = F_z S H f,  Z = F_u + H/2 F_z S B.

    Z goes to the 8 entries of ``res.lin`` (dF/d(x, y) then dF/d(vx, vy)); D (N) goes to
    ``res.drift``: the force change over the step that the bearing's own state motion brings
    at fixed journal motion.  ``res.out_i``, ``res.out_o`` are the film results at this state
    (outputs).  F_u is the ring-held linearization (here by forward differences); Z tends to
    it as H -> 0.  A is also left in ``ring.jac`` (ws[WS_JAC] = JAC_FRESH): the next macro step
    starts from this state, and its SDIRK stages converge in about two simplified Newton
    iterations with it (about three with a Jacobian kept over many steps)."""
    p = b.p
    y, active, jac, ws = ring.y, ring.active, ring.jac, ring.ws
    big_h = step.big_h
    na = active.shape[0]
    # all work arrays are views of ``scratch`` (no allocation in the step): outputs() is done
    # with it by now
    nf = b.inner.coef.shape[0]
    if linearization_work_size(nf, na) > scratch.shape[0] or na > iscratch.shape[0]:
        return ST_NEWTON  # (cannot happen with SCRATCH_SIZE and N_STATE as they are)
    w = linearization_work(scratch, iscratch, nf, na)
    boundary_motion(p, step, big_h, w.jm, w.hm)
    if not generic and p[P_FIXED] == 0.0 and p[P_ELASTIC] == 0.0 and na == 5:
        st = _rigid_mount_derivatives(b, y, big_h, res.out_i, res.out_o, w)
        if st != ST_OK:
            return st
    else:
        st = _generic_derivatives(b, y, active, big_h, w)
        if st != ST_OK:
            return st
    A = w.A
    for r_ in range(na):
        for c in range(na):
            jac[r_, c] = A[r_, c]
    ws[WS_JAC] = JAC_FRESH
    ws[WS_AGE] = 0.0
    return _condense_step(na, big_h, active, w, res.lin, res.drift)


@nb.njit(cache=True, _nrt=False)
def _rigid_mount_derivatives(b, y, big_h, base_i, base_o, w):
    """A, F_z, F_u, H/2 B (into rhs[:, 1:5]) and f (f0) of a floating ring on a rigid mount
    from 10 single-film evaluations beyond the two at the state itself, ``base_i`` and
    ``base_o`` (the outputs just evaluated there): the inner film depends on journal - ring, so
    one perturbation of its gap gives both the journal and (negated) the ring derivative.
    States (x_R, y_R, vx_R, vy_R, omega_R); see step_linearization."""
    p = b.p
    scale = b.scale
    jm, hm, work, res_i, res_o = w.jm, w.hm, w.work, w.res_i, w.res_o
    f0, A, Fz, Fu, rhs = w.f0, w.A, w.Fz, w.Fu, w.rhs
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
    c_i = b.inner.geom[G_C]
    for q in range(5):
        # inner film: gap (x, y, vx, vy) then the ring spin (its omega_b)
        if q < 2:
            d = 1e-6 * c_i
        elif q < 4:
            d = 1e-6 * c_i * (abs(jm[4]) + abs(wr) + 1e3)
        else:
            d = 1e-6 * scale[4]
        st = film_global(b.inner, ix + (d if q == 0 else 0.0), iy + (d if q == 1 else 0.0),
                         ivx + (d if q == 2 else 0.0), ivy + (d if q == 3 else 0.0), jm[4],
                         wr + (d if q == 4 else 0.0), work, res_i)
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
        st = film_global(b.outer, ox + (d if q == 0 else 0.0), oy + (d if q == 1 else 0.0),
                         ovx + (d if q == 2 else 0.0), ovy + (d if q == 3 else 0.0),
                         wr + (d if q == 4 else 0.0), 0.0, work, res_o)
        if st != ST_OK:
            return st
        A[2, q] += (res_o[R_FX] - fox) / d / mr
        A[3, q] += (res_o[R_FY] - foy) / d / mr
        A[4, q] += (res_o[R_TJ] - tjo) / d / jr
    for q in range(5):
        A[0, q] = 1.0 if q == 2 else 0.0
        A[1, q] = 1.0 if q == 3 else 0.0
    return ST_OK


@nb.njit(cache=True, _nrt=False)
def _generic_derivatives(b, y, active, big_h, w):
    """A, F_z, F_u, H/2 B and f by forward differences of ``evaluate`` (any ring and mount)."""
    jm, hm, jp, work, res_i, res_o = w.jm, w.hm, w.jp, w.work, w.res_i, w.res_o
    f0, f1, yy, A, Fz, Fu, rhs = w.f0, w.f1, w.yy, w.A, w.Fz, w.Fu, w.rhs
    scale = b.scale
    na = active.shape[0]
    for i in range(N_STATE):
        yy[i] = y[i]
    st = evaluate(b, yy, jm, hm, work, res_i, res_o, f0)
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
        st = evaluate(b, yy, jm, hm, work, res_i, res_o, f1)
        if st != ST_OK:
            return st
        for r_ in range(na):
            A[r_, c] = (f1[active[r_]] - f0[active[r_]]) / d
        Fz[0, c] = (res_i[R_FX] - fx0) / d
        Fz[1, c] = (res_i[R_FY] - fy0) / d
    c_i = b.inner.geom[G_C]
    wr = 0.0 if b.p[P_FIXED] != 0.0 else y[4]
    for c in range(4):
        for i in range(5):
            jp[i] = jm[i]
        d = 1e-6 * c_i * (1.0 if c < 2 else abs(jm[4]) + abs(wr) + 1e3)
        jp[c] += d
        for i in range(N_STATE):
            yy[i] = y[i]
        st = evaluate(b, yy, jp, hm, work, res_i, res_o, f1)
        if st != ST_OK:
            return st
        for r_ in range(na):
            rhs[r_, 1 + c] = 0.5 * big_h * (f1[active[r_]] - f0[active[r_]]) / d
        Fu[0, c] = (res_i[R_FX] - fx0) / d
        Fu[1, c] = (res_i[R_FY] - fy0) / d
    return ST_OK


@nb.njit(cache=True, _nrt=False)
def _condense_step(na, big_h, active, w, lin, drift):
    """lin = F_u + F_z S H/2 B and drift = F_z S H f, S = (I - H/2 A)^-1 (step_linearization);
    ``w.rhs[:, 1:5]`` holds H/2 B on entry."""
    f0, A, M, Fz, Fu, rhs, col, piv = w.f0, w.A, w.M, w.Fz, w.Fu, w.rhs, w.col, w.piv
    for r_ in range(na):
        rhs[r_, 0] = big_h * f0[active[r_]]
    for r_ in range(na):
        for c in range(na):
            M[r_, c] = (1.0 if r_ == c else 0.0) - 0.5 * big_h * A[r_, c]
    if not lu_factor(M, piv, na):  # (I - H/2 A) singular: keep the ring-held linearization
        for i in range(2):
            drift[i] = 0.0
            for q in range(4):
                lin[(2 * i + q) if q < 2 else (4 + 2 * i + (q - 2))] = Fu[i, q]
        return ST_OK
    X = rhs
    for q in range(5):
        for r_ in range(na):
            col[r_] = rhs[r_, q]
        lu_solve(M, piv, col, na)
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

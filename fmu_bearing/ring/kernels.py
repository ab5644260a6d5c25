"""Entry points of the ring kernels for Python callers (numba): one macro step, one step with
its inputs shifted in and rolled back on failure, and the right-hand side at one instant.

They take the flat arrays of the bearing core (layouts in ring.state: ``params`` N_PACKED,
``inputs`` N_INPUTS, ``results`` N_RESULTS, ``scratch``) so that a call from Python costs
little, and view them as the records of ring.state.
"""
from __future__ import annotations

import numba as nb

from ..film.global_forces import N_RES, R_DISS, R_FX, R_FY, ST_NONFINITE, ST_OK
from .integrate import advance
from .linearization import outputs, step_linearization
from .residual import evaluate
from .state import (N_HOUSING, N_INPUTS, N_JOURNAL, N_RESULTS, N_STATE, N_WS, P_ELASTIC,
                    P_FIXED, P_INPUTS_AT, P_LIN, P_RESIDUAL, ST_NEWTON, WS_RESID_H, WS_RESID_X,
                    WS_RESID_Y, RingState, table_work, unpack_bearing, unpack_results,
                    unpack_step)


@nb.njit(cache=True)
def step_kernel(model, params, coef_i, coef_o, inputs, big_h, y, active, jac, ws, scratch,
                iscratch, results, do_advance, gather, out):
    """One call per macro step: advance (if ``do_advance``) then evaluate the outputs into
    ``results`` and ``out[k] = results[gather[k]]``.

    The drift residual (parameter drift_residual, docs/bearing_model.md) is the step-end force
    minus the one predicted from the step start's outputs, F + (drift - residual) + Z du; it is
    added to the drift of the next step."""
    b = unpack_bearing(model, params, coef_i, coef_o)
    p = b.p
    # (the outputs of a call without advancing are those of the journal at the step start)
    step = unpack_step(inputs, big_h if do_advance else 0.0)
    j0, j1 = step.j0, step.j1
    ring = RingState(y, active, jac, ws)
    if do_advance:
        st = advance(b, step, ring, scratch, iscratch)
        if st != ST_OK:
            return st
    res = unpack_results(results)
    lin = res.lin
    has_states = p[P_FIXED] == 0.0 or p[P_ELASTIC] != 0.0
    # only with inputs at the step end (Gauss-Seidel): a Jacobi-type master steps the rotor
    # from outputs evaluated at the bearing's extrapolated journal state, for which the
    # ring-held linearization is the stable choice (docs/bearing_model.md)
    step_lin = p[P_LIN] != 0.0 and p[P_INPUTS_AT] != 0.0 and do_advance and big_h > 0.0 and has_states
    resid = (p[P_RESIDUAL] != 0.0 and p[P_LIN] != 0.0 and p[P_INPUTS_AT] != 0.0 and do_advance
             and big_h > 0.0)
    have_pred = resid and ws[WS_RESID_H] > 0.0 and abs(ws[WS_RESID_H] - big_h) <= 1e-6 * big_h
    px = 0.0
    py = 0.0
    if have_pred:
        d0 = j1[0] - j0[0]
        d1 = j1[1] - j0[1]
        d2 = j1[2] - j0[2]
        d3 = j1[3] - j0[3]
        px = (res.out_i[R_FX] + res.drift[0] - ws[WS_RESID_X] + lin[0] * d0 + lin[1] * d1
              + lin[4] * d2 + lin[5] * d3)
        py = (res.out_i[R_FY] + res.drift[1] - ws[WS_RESID_Y] + lin[2] * d0 + lin[3] * d1
              + lin[6] * d2 + lin[7] * d3)
    st = outputs(b, step, y, res, scratch, not step_lin)
    if st != ST_OK:
        return st
    drift = res.drift
    drift[0] = 0.0
    drift[1] = 0.0
    if step_lin:
        st = step_linearization(b, step, ring, res, scratch, iscratch)
        if st != ST_OK:
            return st
    out_i, out_o = res.out_i, res.out_o
    if resid:
        rx = out_i[R_FX] - px if have_pred else 0.0
        ry = out_i[R_FY] - py if have_pred else 0.0
        drift[0] += rx
        drift[1] += ry
        ws[WS_RESID_X] = rx
        ws[WS_RESID_Y] = ry
        ws[WS_RESID_H] = big_h
    else:
        ws[WS_RESID_X] = 0.0
        ws[WS_RESID_Y] = 0.0
        ws[WS_RESID_H] = 0.0
    wr = 0.0 if p[P_FIXED] != 0.0 else y[4]
    wj = res.extra[10]
    derived = res.derived
    derived[0] = wr
    derived[1] = wr / wj if wj != 0.0 else 0.0
    derived[2] = out_i[R_DISS] + out_o[R_DISS]
    for k in range(N_RESULTS):
        if not (abs(results[k]) < 1e300):
            return ST_NONFINITE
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
        for c in range(jac.shape[1]):
            backup[o_jac + a * jac.shape[1] + c] = jac[a, c]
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
            for c in range(jac.shape[1]):
                jac[a, c] = backup[o_jac + a * jac.shape[1] + c]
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
    b = unpack_bearing(model, params, coef_i, coef_o)
    work = table_work(scratch, coef_i.shape[0])
    return evaluate(b, y, journal, housing6, work, results[0:N_RES], results[N_RES:2 * N_RES], dy)

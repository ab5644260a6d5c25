"""Physics of the floating ring bearing core (no FMI)."""
import math

import numpy as np
import pytest

from fmu_bearing.bearing_core import BearingError, FloatingRingBearingCore, OUTPUT_NAMES
from fmu_bearing.bearing_params import PARAMETER_DEFAULTS as P0
from fmu_bearing.film.design_chart import chart_point
from fmu_bearing.film.viscosity import vogel_viscosity

W = 16000.0  # rad/s, about 153 000 rpm


def run(core, journal, t_end, h, housing=(0, 0, 0, 0), t0=0.0, record=None):
    t = t0
    n = int(round((t_end - t0) / h))
    for _ in range(n):
        core.step(t, h, journal(t) if callable(journal) else journal, housing)
        t += h
        if record is not None:
            record.append((t, core.outputs(), core.y.copy()))
    return t


def petroff_ratio(p):
    """[Bin] eq. 4: ring speed ratio of a concentric bearing."""
    return 1.0 / (1.0 + (p["outer.eta"] / p["inner.eta"]) * (p["outer.D"] / p["inner.D"]) ** 3
                  * (p["outer.B"] / p["inner.B"]) * (p["inner.C"] / p["outer.C"]))


@pytest.mark.parametrize("model", ["finite", "short"])
def test_concentric_ring_speed_ratio_equals_torque_balance(model):
    core = FloatingRingBearingCore({"film_model": model})
    core.reset(0.0, [0, 0, 0, 0, W])
    run(core, [0, 0, 0, 0, W], 0.25, 1e-4)
    assert core.output("ring.speed_ratio") == pytest.approx(petroff_ratio(core.p), rel=5e-3)
    assert core.output("inner.eps") == 0.0 and core.output("outer.eps") == 0.0
    # the ring spin-up is a first-order lag with J / (K_i + K_o), K = 2 pi eta R^3 B / C
    k = sum(2 * math.pi * core.p[f"{f}.eta"] * (core.p[f"{f}.D"] / 2) ** 3 * core.p[f"{f}.B"]
            / core.p[f"{f}.C"] for f in ("inner", "outer"))
    tau = core.p["ring.J"] / k
    core.reset(0.0, [0, 0, 0, 0, W])
    run(core, [0, 0, 0, 0, W], tau, tau / 200)
    assert core.output("ring.speed_ratio") == pytest.approx(petroff_ratio(core.p) * (1 - math.exp(-1)),
                                                           rel=5e-3)


def test_loaded_ring_settles_and_power_balances():
    core = FloatingRingBearingCore()
    journal = [4e-6, -6e-6, 0, 0, W]    # 0.9 of the inner clearance away from the bore centre
    core.reset(0.0, journal)
    run(core, journal, 0.2, 1e-4)
    o = dict(zip(OUTPUT_NAMES, core.outputs()))
    assert np.abs(core.y[2:4]).max() < 1e-9                        # ring at rest in translation
    assert o["housing.Fx"] == pytest.approx(-o["journal.Fx"], rel=1e-6)  # ring in equilibrium
    assert o["housing.Fy"] == pytest.approx(-o["journal.Fy"], rel=1e-6)
    assert o["inner.eps"] > 0.01 and o["outer.eps"] > 0.1   # the stiff inner film moves the ring
    # steady: all the power of the journal friction torque is dissipated in the films
    assert o["power_loss"] == pytest.approx(-o["journal.torque"] * W, rel=1e-4)
    fi, fo = core.film_results()
    assert fi[3] + fo[2] == pytest.approx(0.0, abs=1e-4 * abs(fi[3]))  # ring torque balance
    assert 0.15 < o["ring.speed_ratio"] < petroff_ratio(core.p) * 1.2


def test_fixed_ring_carries_the_design_chart_load():
    p = {"ring.fixed": True}
    core = FloatingRingBearingCore(p)
    c, d, b, eta = core.p["inner.C"], core.p["inner.D"], core.p["inner.B"], core.p["inner.eta"]
    for eps in (0.3, 0.7):
        core.reset(0.0, [eps * c, 0, 0, 0, W])
        f = math.hypot(core.output("journal.Fx"), core.output("journal.Fy"))
        s = eta * (W / (2 * math.pi)) * (d / 2 / c) ** 2 / (f / (b * d))
        ref = chart_point(b / d, eps)
        assert s == pytest.approx(ref["sommerfeld"], rel=1e-6)
        # the load line: attitude angle between the load (-F) and the line of centres (+x)
        att = math.degrees(math.atan2(-core.output("journal.Fy"), -core.output("journal.Fx")))
        assert abs(att) == pytest.approx(ref["attitude_deg"], rel=1e-6)
        assert core.output("ring.omega") == 0.0 and core.output("outer.eps") == 0.0
        # a stepped fixed-ring bearing stays put (no ring states) and transmits the film force
        core.step(0.0, 1e-5, [eps * c, 0, 0, 0, W])
        assert core.output("housing.Fx") == pytest.approx(-core.output("journal.Fx"), rel=1e-12)


def _orbit(radius, whirl, omega):
    def journal(t):
        return [radius * math.cos(whirl * t), radius * math.sin(whirl * t),
                -radius * whirl * math.sin(whirl * t), radius * whirl * math.cos(whirl * t), omega]
    return journal


def test_films_dissipate_and_the_work_balance_closes():
    """Over an orbit power_loss >= 0, and the power the journal puts in equals the loss plus
    the change of the ring's kinetic energy (trapezoidal quadrature of the outputs)."""
    core = FloatingRingBearingCore({"inputs_at": "step_end", "max_substep": 1e-6})
    journal = _orbit(5e-6, 0.45 * W, W)
    h = 2e-6
    core.reset(0.0, journal(0.0))
    t = run(core, journal, 0.02, h)           # let the ring settle onto its orbit
    rec = [(t, core.outputs(), core.y.copy())]
    run(core, journal, t + 0.004, h, t0=t, record=rec)
    idx = {n: i for i, n in enumerate(OUTPUT_NAMES)}
    times = np.array([r[0] for r in rec])
    outs = np.array([r[1] for r in rec])
    ys = np.array([r[2] for r in rec])
    js = np.array([journal(tt) for tt in times])
    p_in = -(outs[:, idx["journal.Fx"]] * js[:, 2] + outs[:, idx["journal.Fy"]] * js[:, 3]
             + outs[:, idx["journal.torque"]] * js[:, 4])
    loss = outs[:, idx["power_loss"]]
    assert loss.min() >= 0.0
    e_ring = 0.5 * core.p["ring.m"] * (ys[:, 2] ** 2 + ys[:, 3] ** 2) + 0.5 * core.p["ring.J"] * ys[:, 4] ** 2
    w_in = np.trapezoid(p_in, times)
    w_loss = np.trapezoid(loss, times)
    assert w_in == pytest.approx(w_loss + (e_ring[-1] - e_ring[0]), rel=2e-3)


@pytest.mark.parametrize("mode", ["step_start", "step_end"])
def test_internal_integration_converges_for_macro_steps_1_10_100_us(mode):
    """The ring transient 2 ms after a start from the bore centre: journal force (relative
    to its magnitude), ring position (relative to the outer clearance) and ring speed."""
    journal = [3e-6, -5e-6, 0, 0, W]
    finals = {}
    for h in (1e-6, 1e-5, 1e-4):
        core = FloatingRingBearingCore({"inputs_at": mode})
        core.reset(0.0, journal)
        run(core, journal, 2e-3, h)
        finals[h] = (core.outputs()[:2].copy(), core.y[:2].copy(), core.y[4])
    f_ref, x_ref, w_ref = finals[1e-6]
    for h in (1e-5, 1e-4):
        f, x, w = finals[h]
        assert np.linalg.norm(f - f_ref) < 1e-3 * np.linalg.norm(f_ref)
        assert np.linalg.norm(x - x_ref) < 1e-3 * 30e-6
        assert abs(w - w_ref) < 1e-5 * w_ref


def test_stable_at_100_us_on_a_whirl_orbit():
    core = FloatingRingBearingCore({"inputs_at": "step_end"})
    journal = _orbit(6e-6, 0.3 * W, W)
    core.reset(0.0, journal(0.0))
    rec = []
    run(core, journal, 0.05, 1e-4, record=rec)
    eps = np.array([r[1][OUTPUT_NAMES.index("outer.eps")] for r in rec])
    assert np.all(np.isfinite(eps)) and eps.max() < 0.98


def test_linearization_predicts_the_force_change():
    core = FloatingRingBearingCore()
    base = np.array([2e-6, -3e-6, 0.01, -0.02, W])
    core.reset(0.0, base)
    f0 = np.array([core.output("journal.Fx"), core.output("journal.Fy")])
    lin = {n: core.output(f"journal.{n}") for n in ("dFx_dx", "dFx_dy", "dFy_dx", "dFy_dy",
                                                    "dFx_dvx", "dFx_dvy", "dFy_dvx", "dFy_dvy")}
    k = np.array([[lin["dFx_dx"], lin["dFx_dy"]], [lin["dFy_dx"], lin["dFy_dy"]]])
    c = np.array([[lin["dFx_dvx"], lin["dFx_dvy"]], [lin["dFy_dvx"], lin["dFy_dvy"]]])
    for dpos, dvel in [((4e-9, 0), (0, 0)), ((0, -4e-9), (0, 0)), ((0, 0), (2e-4, 0)),
                       ((0, 0), (0, 3e-4))]:
        j = base + np.array([*dpos, *dvel, 0.0])
        core.reset(0.0, j)       # ring again concentric in the bore: same ring state
        f1 = np.array([core.output("journal.Fx"), core.output("journal.Fy")])
        pred = k @ np.array(dpos) + c @ np.array(dvel)
        assert np.linalg.norm(f1 - f0 - pred) < 0.01 * np.linalg.norm(f1 - f0)
    # direct film damping is restoring, cross-coupled stiffness drives whirl
    assert c[0, 0] < 0 and c[1, 1] < 0 and k[0, 1] * k[1, 0] < 0


def _whirl_state(linearization, mount=None, H=1e-5):
    """A bearing on a forward-whirl orbit at W (inputs at the step end), after 3 ms; the drift
    without the residual of the step before (the step linearization alone)."""
    params = {"linearization": linearization, "inputs_at": "step_end", "drift_residual": False}
    params.update(mount or {})
    core = FloatingRingBearingCore(params)
    r, wo = 2.5e-6, 0.45 * W

    def journal(t):
        a = wo * t
        return np.array([r * math.cos(a), r * math.sin(a), -wo * r * math.sin(a), wo * r * math.cos(a), W])

    core.reset(0.0, journal(0.0))
    t = run(core, lambda t: journal(t + H), 3e-3, H)
    return core, journal, t


def _step_force(core, state, t, H, j_end):
    core.set_state(state)
    core.step(t, H, j_end)
    return np.array([core.output("journal.Fx"), core.output("journal.Fy")])


@pytest.mark.parametrize("mount", [None, {"mount.elastic": True, "mount.m": 0.0, "mount.dx": 200.0,
                                          "mount.dy": 200.0, "mount.kx": 5e6, "mount.ky": 5e6}],
                         ids=["rigid", "massless_mount"])
def test_step_linearization_predicts_the_next_step(mount):
    """linearization = "step": F(t + H) ~ F + drift + Z du against the bearing's own nonlinear,
    sub-stepped (SDIRK) step, du the journal's change over the step.  The trapezoidal
    condensation is a one-step approximation of a ring whose time constants are ~0.3 us, so it
    is off by 15-30 % of the change; the ring-held derivatives are off by 5-10 times the change
    (they see the film's squeeze damping, the ring gives way through the softer outer film).
    (A backward-Euler condensation fits single steps within 5 %, but made the co-simulation
    less accurate, 0.66 % against 0.43 % at 10 us, as it is not the rotor's trapezoidal rule.)"""
    H = 1e-5
    core, journal, t = _whirl_state("step", mount, H)
    state = core.get_state()
    F0 = np.array([core.output("journal.Fx"), core.output("journal.Fy")])
    D = np.array([core.output("journal.Fx_drift"), core.output("journal.Fy_drift")])
    lin = [core.output(f"journal.{n}") for n in ("dFx_dx", "dFx_dy", "dFy_dx", "dFy_dy",
                                                  "dFx_dvx", "dFx_dvy", "dFy_dvx", "dFy_dvy")]
    Z = np.array([[lin[0], lin[1], lin[4], lin[5]], [lin[2], lin[3], lin[6], lin[7]]])
    held, _, _ = _whirl_state("ring_held", mount, H)
    lh = [held.output(f"journal.{n}") for n in ("dFx_dx", "dFx_dy", "dFy_dx", "dFy_dy",
                                                 "dFx_dvx", "dFx_dvy", "dFy_dvx", "dFy_dvy")]
    Zh = np.array([[lh[0], lh[1], lh[4], lh[5]], [lh[2], lh[3], lh[6], lh[7]]])
    assert held.output("journal.Fx_drift") == 0.0 and held.output("journal.Fy_drift") == 0.0
    # the journal going on at its current velocity (x1 = x0 + H v0, the path the rotor's
    # trapezoidal step takes for constant velocity): F0 + drift + Z du0
    j_now = core.inputs[5:10].copy()
    du0 = np.array([H * j_now[2], H * j_now[3], 0.0, 0.0])
    j_lin = j_now.copy()
    j_lin[:4] += du0
    F_lin = _step_force(core, state, t, H, j_lin)
    e_step = np.linalg.norm(F_lin - (F0 + D + Z @ du0))
    e_held = np.linalg.norm(F_lin - (F0 + Zh @ du0))
    # measured: change 1.17 N, step linearization off by 0.18 N, ring-held by 7.6 N (rigid)
    assert e_step < 0.35 * np.linalg.norm(F_lin - F0)
    assert e_held > 10 * e_step
    # velocity changes dv over the step (position H/2 dv, trapezoidal): the change is Z du
    for dv in (np.array([1e-3, 0.0]), np.array([0.0, -1e-3]), np.array([6e-4, 6e-4])):
        du = np.array([0.5 * H * dv[0], 0.5 * H * dv[1], dv[0], dv[1]])
        j_end = j_lin.copy()
        j_end[:4] += du
        change = _step_force(core, state, t, H, j_end) - F_lin
        err_step = np.linalg.norm(change - Z @ du)
        err_held = np.linalg.norm(change - Zh @ du)
        # (massless mount: measured up to 52 %, its algebraic rate is condensed in as well)
        assert err_step < (0.35 if mount is None else 0.6) * np.linalg.norm(change), (change, Z @ du)
        assert err_held > 10 * err_step, (err_step, err_held)


LIN_NAMES = ("dFx_dx", "dFx_dy", "dFy_dx", "dFy_dy", "dFx_dvx", "dFx_dvy", "dFy_dvx", "dFy_dvy")


@pytest.mark.parametrize("ring_fixed", [False, True], ids=["floating", "plain"])
def test_drift_residual_is_what_the_linear_model_missed(ring_fixed):
    """drift_residual (default): the drift output is the step linearization's drift D plus
    r_n = F_n - (F_n-1 + D_n-1 + Z_n-1 du), the part of the force change over the last step
    that the linear model F + D + Z du missed (du: the journal's change of x, y, vx, vy over the
    step).  Checked against a bearing without it on the same inputs: the ring moves the same
    (every other output equal), the residual is zero on the first step and on a step of another
    length, and it is a fraction of the force change, not zero."""
    H = 1e-5
    base = {"inputs_at": "step_end", "ring.fixed": ring_fixed}
    on = FloatingRingBearingCore(dict(base))
    off = FloatingRingBearingCore(dict(base, drift_residual=False))
    r, wo = 2.5e-6, 0.45 * W

    def journal(t):
        a = wo * t
        return np.array([r * math.cos(a), r * math.sin(a), -wo * r * math.sin(a), wo * r * math.cos(a), W])

    iF = [OUTPUT_NAMES.index(n) for n in ("journal.Fx", "journal.Fy")]
    iD = [OUTPUT_NAMES.index(n) for n in ("journal.Fx_drift", "journal.Fy_drift")]
    iZ = [OUTPUT_NAMES.index(f"journal.{n}") for n in LIN_NAMES]
    others = [k for k in range(len(OUTPUT_NAMES)) if k not in iD]
    for c in (on, off):
        c.reset(0.0, journal(0.0))
    t, n_checked, ratios = 0.0, 0, []
    prev = None
    for k in range(300):
        h = 0.5 * H if k == 200 else H
        j0, j1 = journal(t), journal(t + h)
        on.step(t, h, j1)
        off.step(t, h, j1)
        a, b = on.outputs(), off.outputs()
        assert np.array_equal(a[others], b[others])
        if prev is None or k in (200, 201):  # first step, a step of another length, the next
            assert np.array_equal(a[iD], b[iD])
        else:
            z = prev[iZ]
            du = (j1 - j0)[:4]
            pred = prev[iF] + prev[iD] + np.array([z[0] * du[0] + z[1] * du[1] + z[4] * du[2] + z[5] * du[3],
                                                   z[2] * du[0] + z[3] * du[1] + z[6] * du[2] + z[7] * du[3]])
            resid = b[iF] - pred
            assert np.allclose(a[iD] - b[iD], resid, rtol=1e-9, atol=1e-12 * np.abs(b[iF]).max())
            n_checked += 1
            if k > 100:
                ratios.append(np.linalg.norm(resid) / np.linalg.norm(b[iF] - prev[iF]))
        prev = b
        t += h
    assert n_checked == 297
    # after the drop into the film: the residual is a small share of the force change
    # (measured: median 0.46 % of the force change per step, 1.9 % for the plain bearing)
    assert 1e-3 < float(np.median(ratios)) < 0.1, float(np.median(ratios))


def test_step_linearization_tends_to_the_ring_held_one_as_H_vanishes():
    """Z(H) -> F_u and drift -> 0 as H -> 0 (the trapezoidal condensation at s = 2/H).  The ring
    answers the journal velocity within m_R / C_i ~ 0.3 us, so "small" means ~1 ns here."""
    out = {}
    for lin in ("step", "ring_held"):
        core, _j, _t = _whirl_state(lin)
        out[(lin, 1e-5)] = (core.output("journal.dFx_dvx"), core.output("journal.Fx_drift"))
        core.step(core.time, 1e-9, core.inputs[5:10].copy())
        out[(lin, 1e-9)] = (core.output("journal.dFx_dvx"), core.output("journal.Fx_drift"))
    c_held = out[("ring_held", 1e-9)][0]
    assert abs(out[("step", 1e-9)][0] - c_held) < 0.02 * abs(c_held)
    assert abs(out[("step", 1e-5)][0] - c_held) > 0.2 * abs(c_held)  # at 10 us the ring's motion matters
    assert abs(out[("step", 1e-9)][1]) < 0.05 * abs(out[("step", 1e-5)][1])


@pytest.mark.parametrize("model", ["finite", "short"])
def test_rigid_mount_step_linearization_matches_the_generic_one(model):
    """The rigid-mount fast path of ring.linearization.step_linearization (12 single-film
    evaluations, the inner film's gap perturbation serving journal and ring) against the generic
    forward differences of the whole right-hand side (20 film evaluations): same Z, drift and
    ring Jacobian within the finite-difference error (measured 3e-5 to 1.5e-4 of the largest
    entry, finite film)."""
    from fmu_bearing.ring import state as rs
    from fmu_bearing.ring.linearization import step_linearization

    core, _j, _t = _whirl_state("step")
    if model == "short":
        core = FloatingRingBearingCore({"linearization": "step", "inputs_at": "step_end",
                                        "film_model": "short"})
        r, wo = 2.5e-6, 0.45 * W
        jn = lambda t: np.array([r * math.cos(wo * t), r * math.sin(wo * t),  # noqa: E731
                                 -wo * r * math.sin(wo * t), wo * r * math.cos(wo * t), W])
        core.reset(0.0, jn(0.0))
        run(core, lambda t: jn(t + 1e-5), 3e-3, 1e-5)
    bearing = rs.unpack_bearing(*core.kernel_arrays)
    step = rs.unpack_step(core.inputs, 1e-5)
    got = {}
    for generic in (False, True):
        lin, drift, jac, ws = np.zeros(8), np.zeros(2), np.zeros((5, 5)), np.zeros(4)
        # the film results at this state: the core's outputs of its last step
        base_i, base_o = core.film_results()
        res = rs.Results(base_i, base_o, lin, np.zeros(11), np.zeros(3), drift)
        st = step_linearization(bearing, step, rs.RingState(core.y.copy(), core.active, jac, ws),
                                res, np.zeros(rs.SCRATCH_SIZE), np.zeros(rs.N_ISCRATCH, dtype=np.int64),
                                generic)
        assert st == 0 and ws[0] == 2.0
        got[generic] = (lin, drift, jac)
    for a, b in zip(got[False], got[True]):
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-3 * np.abs(b).max())
    # and the kernel's own outputs are the fast path's
    lin_out = [core.output(f"journal.{n}") for n in ("dFx_dx", "dFx_dy", "dFy_dx", "dFy_dy",
                                                      "dFx_dvx", "dFx_dvy", "dFy_dvx", "dFy_dvy")]
    np.testing.assert_allclose(lin_out, got[False][0], rtol=1e-9, atol=0)


def test_elastic_mount_and_gravity_equilibrium():
    p = {"mount.elastic": True, "mount.kx": 2e7, "mount.ky": 2e7, "mount.m": 0.01,
         "gravity": 9.81}
    core = FloatingRingBearingCore(p)
    journal = [0.0, -5e-6, 0, 0, W]
    core.reset(0.0, journal)
    run(core, journal, 0.2, 1e-4)
    fy_j = core.output("journal.Fy")
    # the mount carries the film load plus the weight of ring and bore
    weight = (core.p["ring.m"] + core.p["mount.m"]) * 9.81
    assert core.output("housing.Fy") == pytest.approx(-fy_j - weight, rel=1e-4)
    assert core.output("mount.y") == pytest.approx(core.output("housing.Fy") / 2e7, rel=1e-6)
    assert core.output("housing.Fx") == pytest.approx(-core.output("journal.Fx"), rel=1e-4)


def test_vogel_viscosity_follows_the_oil_temperature():
    p = {"viscosity_model": "vogel", "inner.dT": 20.0, "outer.dT": 5.0}
    core = FloatingRingBearingCore(p)
    core.reset(0.0, [0, 0, 0, 0, W], oil_temperature=363.15)
    ei, eo = core.viscosities
    assert ei == pytest.approx(vogel_viscosity(383.15, P0["oil.vogel_a"], P0["oil.vogel_b"], P0["oil.vogel_c"]))
    assert eo == pytest.approx(vogel_viscosity(368.15, P0["oil.vogel_a"], P0["oil.vogel_b"], P0["oil.vogel_c"]))
    assert eo > ei
    t_cold = core.output("journal.torque")
    core.reset(0.0, [0, 0, 0, 0, W], oil_temperature=403.15)
    assert abs(core.output("journal.torque")) < abs(t_cold)
    with pytest.raises(BearingError, match="temperature"):
        core.step(0.0, 1e-5, [0, 0, 0, 0, W], oil_temperature=100.0)


def test_contact_is_flagged_and_keeps_forces_finite():
    core = FloatingRingBearingCore({"ring.fixed": True})
    c = core.p["inner.C"]
    core.reset(0.0, [0.995 * c, 0, 0, 0, W])
    assert core.output("inner.contact") == 1.0
    fx = core.output("journal.Fx")
    core.reset(0.0, [0.97 * c, 0, 0, 0, W])
    assert core.output("inner.contact") == 0.0
    assert fx < core.output("journal.Fx") < 0        # contact adds a restoring force
    core.reset(0.0, [1.05 * c, 0, 0, 0, W])          # beyond the clearance: overlap
    assert core.output("inner.h_min") < 0 and np.all(np.isfinite(core.outputs()))


def test_state_roundtrip_gives_bitwise_identical_continuation():
    core = FloatingRingBearingCore()
    journal = _orbit(5e-6, 0.4 * W, W)
    core.reset(0.0, journal(0.0))
    t = run(core, journal, 1e-3, 1e-5)
    state = core.get_state()
    run(core, journal, t + 5e-4, 1e-5, t0=t)
    first = (core.outputs().copy(), core.y.copy())
    other = FloatingRingBearingCore()
    other.reset(0.0, journal(0.0))
    other.set_state(state)
    run(other, journal, t + 5e-4, 1e-5, t0=t)
    assert np.array_equal(first[0], other.outputs()) and np.array_equal(first[1], other.y)


def test_bad_parameters_and_inputs_raise_named_errors():
    for params, word in [({"inner.C": -1e-6}, "inner.C"), ({"outer.eta": 0.0}, "outer.eta"),
                         ({"ring.m": float("nan")}, "ring.m"), ({"film_model": "long"}, "film_model"),
                         ({"inner.B": 30e-3}, "B/D"), ({"bogus": 1.0}, "bogus"),
                         ({"mount.elastic": True, "mount.dx": 0.0}, "mount"),
                         ({"contact.eps": 0.995}, "contact.eps")]:
        with pytest.raises(BearingError, match=word.replace(".", r"\.")):
            FloatingRingBearingCore(params)
    core = FloatingRingBearingCore()
    core.reset(0.0, [0, 0, 0, 0, W])
    before = core.get_state()
    with pytest.raises(BearingError, match="journal"):
        core.step(0.0, 1e-5, [float("nan"), 0, 0, 0, W])
    with pytest.raises(BearingError, match="housing"):
        core.step(0.0, 1e-5, [0, 0, 0, 0, W], [0, float("inf"), 0, 0])
    with pytest.raises(BearingError, match="step size"):
        core.step(0.0, -1e-5, [0, 0, 0, 0, W])
    after = core.get_state()
    assert all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in zip(before, after))


@pytest.mark.parametrize("damping", [2000.0, 200.0, 50.0])
def test_massless_mount_with_damping_below_the_film_damping(damping):
    """[Schweizer]'s housing damping (200 N s/m) is below the outer film's squeeze damping: the
    algebraic mount rate D w = F_bore(w) - K u must be solved, not iterated as a fixed point."""
    p = {"mount.elastic": True, "mount.kx": 1e8, "mount.ky": 1e8, "mount.dx": damping,
         "mount.dy": damping, "mount.m": 0.0}
    core = FloatingRingBearingCore(p)
    journal = _orbit(4e-6, 0.4 * W, W)
    core.reset(0.0, journal(0.0))
    run(core, journal, 0.01, 1e-5)
    assert np.all(np.isfinite(core.outputs()))
    # the mount force balances the bore: K u + D w = film force on the bore
    fi, fo = core.film_results()
    assert core.output("housing.Fx") == pytest.approx(-fo[0], rel=1e-8, abs=1e-9)
    assert core.output("housing.Fy") == pytest.approx(-fo[1], rel=1e-8, abs=1e-9)

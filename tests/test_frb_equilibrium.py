"""Static equilibrium and linearized film coefficients of the floating ring bearing
(fmu_bearing.static.equilibrium, frb_coefficients) against independent references:

* the short-bearing (Ocvirk) closed forms of load capacity, attitude angle and the eight
  stiffness and damping coefficients, derived here by hand from the classic pi-film forces
      F_r = -s0 [2 eps^2 W / (1 - eps^2)^2 + pi (1 + 2 eps^2) eps_dot / (1 - eps^2)^2.5]
      F_t =  s0 [pi eps W / (2 (1 - eps^2)^1.5) + 4 eps eps_dot / (1 - eps^2)^2]
  with s0 = eta R L^3 / (2 C^2) and W = omega_j + omega_b - 2 d(delta)/dt
  (e.g. Childs 1993, ch. 3; Vance 1988), not through the project's film code;
* Raimondi & Boyd's Sommerfeld numbers for the finite film;
* [Bin] eq. 4 for the ring speed of concentric films;
* second-order convergence of the central differences toward the table's own derivative.
"""
import math

import numpy as np
import pytest

from fmu_bearing.static.coefficients import (analytic_coefficients, bearing_coefficients,
                                          film_coefficients)
from fmu_bearing.static.equilibrium import FilmModel, bearing_equilibrium, concentric_speed_ratio
from fmu_bearing.film.reference_charts import RAIMONDI_BOYD

RPM = math.pi / 30.0
PLAIN_SHORT = {"ring.fixed": True, "film_model": "short", "contact.eps": 0.99}


def short_bearing_reference(eps, omega, eta, R, L, C):
    """Load W [N], attitude angle [deg] and K, C in the (e_r, e_t) frame of the classic
    short bearing (stationary bushing, journal speed omega), derived by hand."""
    s0 = eta * R * L ** 3 / (2.0 * C ** 2)
    q = 1.0 - eps * eps
    fr = -s0 * 2.0 * eps ** 2 * omega / q ** 2
    ft = s0 * math.pi * eps * omega / (2.0 * q ** 1.5)
    load = math.hypot(fr, ft)
    attitude = math.degrees(math.atan2(ft, -fr))
    e = eps * C
    d_fr = -s0 * omega * (4.0 * eps / q ** 2 + 8.0 * eps ** 3 / q ** 3)      # d F_r / d eps
    d_ft = s0 * omega * math.pi / 2.0 * (1.0 / q ** 1.5 + 3.0 * eps ** 2 / q ** 2.5)
    K = np.array([[-d_fr / C, ft / e], [-d_ft / C, -fr / e]])
    # velocities: eps_dot = v_r / C; W = omega - 2 v_t / e
    c_rr = s0 * math.pi * (1.0 + 2.0 * eps ** 2) / (q ** 2.5 * C)
    c_tr = -s0 * 4.0 * eps / (q ** 2 * C)
    c_rt = -s0 * 2.0 * eps ** 2 / q ** 2 * 2.0 / e
    c_tt = s0 * math.pi * eps / (2.0 * q ** 1.5) * 2.0 / e
    Cm = np.array([[c_rr, c_rt], [c_tr, c_tt]])
    return load, attitude, K, Cm


def _to_polar(eq, A):
    er = eq.inner.gap / np.hypot(*eq.inner.gap)
    R = np.array([[er[0], -er[1]], [er[1], er[0]]])
    return R.T @ A @ R


@pytest.mark.parametrize("eps_target", [0.1, 0.4, 0.7])
def test_plain_short_bearing_matches_closed_form(eps_target):
    m = FilmModel(PLAIN_SHORT)
    p = m.p
    R, L, C, eta = 0.5 * p["inner.D"], p["inner.B"], p["inner.C"], p["inner.eta"]
    omega = 100000 * RPM
    load, att, Kp, Cp = short_bearing_reference(eps_target, omega, eta, R, L, C)
    eq = bearing_equilibrium(m, omega, (0.0, -load))
    assert eq.inner.eps == pytest.approx(eps_target, rel=1e-7)
    assert eq.inner.attitude_deg == pytest.approx(att, abs=1e-5)
    assert np.hypot(*(eq.inner.force + eq.load)) < 1e-9 * load
    kc = film_coefficients(m, eq, "inner")
    scale_k = np.abs(Kp).max()
    scale_c = np.abs(Cp).max()
    assert np.abs(_to_polar(eq, kc.K) - Kp).max() < 1e-5 * scale_k
    assert np.abs(_to_polar(eq, kc.C) - Cp).max() < 1e-5 * scale_c
    # the damping matrix of the short bearing is symmetric; the stiffness is not
    assert kc.C[0, 1] == pytest.approx(kc.C[1, 0], rel=1e-5)


@pytest.mark.parametrize("eps", [0.2, 0.5, 0.8])
def test_short_bearing_dimensionless_textbook_values(eps):
    """Dimensionless k = K C / W and c = C C omega / W against the textbook short-bearing
    formulas (e.g. San Andres, Notes on hydrodynamic bearings; Hamrock) with
    A0 = [pi^2 (1 - eps^2) + 16 eps^2]^-1.5, in the frame x horizontal, y vertical (load on the
    journal along -y, rotation from x to y).  Seven of the eight entries are the familiar closed
    forms; k_xy is covered by the polar closed form above (the frame invariants trace and
    determinant of K agree with it)."""
    m = FilmModel(PLAIN_SHORT)
    p = m.p
    omega = 100000 * RPM
    load, _, Kp, _ = short_bearing_reference(eps, omega, p["inner.eta"], 0.5 * p["inner.D"],
                                             p["inner.B"], p["inner.C"])
    eq = bearing_equilibrium(m, omega, (0.0, -load))
    kc = film_coefficients(m, eq, "inner")
    k = kc.K * p["inner.C"] / load
    c = kc.C * p["inner.C"] * omega / load
    pi2, e2 = math.pi ** 2, eps * eps
    a0 = (pi2 * (1 - e2) + 16 * e2) ** -1.5
    s = math.sqrt(1 - e2)
    g = pi2 + (32 + pi2) * e2 + 2 * (16 - pi2) * e2 * e2
    assert k[0, 0] == pytest.approx(4 * a0 * (2 * pi2 + (16 - pi2) * e2), rel=1e-5)
    assert k[1, 1] == pytest.approx(4 * a0 * g / (1 - e2), rel=1e-5)
    assert k[1, 0] == pytest.approx(-math.pi * a0 * g / (eps * s), rel=1e-5)
    assert c[0, 0] == pytest.approx(2 * math.pi * a0 * s * (pi2 + 2 * (pi2 - 8) * e2) / eps, rel=1e-5)
    assert c[0, 1] == pytest.approx(-8 * a0 * (pi2 + 2 * (pi2 - 8) * e2), rel=1e-5)
    assert c[1, 0] == pytest.approx(c[0, 1], rel=1e-5)
    assert c[1, 1] == pytest.approx(2 * math.pi * a0 * (pi2 * (1 - e2) ** 2 + 48 * e2) / (eps * s), rel=1e-5)
    kpn = Kp * p["inner.C"] / load
    assert np.trace(k) == pytest.approx(np.trace(kpn), rel=1e-5)
    assert np.linalg.det(k) == pytest.approx(np.linalg.det(kpn), rel=1e-5)


def test_finite_film_approaches_short_bearing_at_small_b_over_d():
    """B/D = 0.1 (the table's smallest): the finite film's coefficients tend to the short
    bearing's (side leakage dominates): 1.6 % at eps = 0.5 (0.6 % at 0.2, 5 % at 0.8)."""
    params = {"ring.fixed": True, "inner.B": 0.6001e-3}       # B/D = 0.1 (just inside the table)
    m = FilmModel(params)
    p = m.p
    omega = 100000 * RPM
    R, L, C, eta = 0.5 * p["inner.D"], p["inner.B"], p["inner.C"], p["inner.eta"]
    load, att, Kp, Cp = short_bearing_reference(0.5, omega, eta, R, L, C)
    eq = bearing_equilibrium(m, omega, (0.0, -load))
    assert eq.inner.eps == pytest.approx(0.5, abs=0.02)
    kc = film_coefficients(m, eq, "inner")
    # compare at the same eccentricity through the short-bearing reference at the found eps
    load2, att2, Kp, Cp = short_bearing_reference(eq.inner.eps, omega, eta, R, L, C)
    assert np.abs(_to_polar(eq, kc.K) - Kp).max() < 0.03 * np.abs(Kp).max()
    assert np.abs(_to_polar(eq, kc.C) - Cp).max() < 0.03 * np.abs(Cp).max()


@pytest.mark.parametrize("b_over_d,eps", [(0.5, 0.4), (0.5, 0.8), (1.0, 0.6), (0.25, 0.2)])
def test_finite_film_equilibrium_matches_raimondi_boyd(b_over_d, eps):
    """The load that Raimondi & Boyd's Sommerfeld number S = (R/C)^2 eta N / P gives at eps
    is carried at that eps (within 0.015; their S differs from ours by <= 2 % there)."""
    S = next(r[2] for r in RAIMONDI_BOYD if r[0] == b_over_d and r[1] == eps)
    D = 6.0e-3
    params = {"ring.fixed": True, "inner.B": b_over_d * D}
    m = FilmModel(params)
    p = m.p
    R, C, eta = 0.5 * D, p["inner.C"], p["inner.eta"]
    omega = 50000 * RPM
    N = omega / (2 * math.pi)
    P = (R / C) ** 2 * eta * N / S
    load = P * p["inner.B"] * D
    eq = bearing_equilibrium(m, omega, (0.0, -load))
    assert eq.inner.eps == pytest.approx(eps, abs=0.015)


def test_ring_speed_ratio_concentric_limit_is_seed003_eq4():
    m = FilmModel({})
    lam = concentric_speed_ratio(m.p)
    # [Bin] eq. 4 written out here from Table 1
    ref = 1.0 / (1.0 + (9.352 / 7.953) * (9.540 / 6.000) ** 3 * (6.150 / 3.600) * (8.0 / 30.0))
    assert lam == pytest.approx(ref, rel=1e-12)
    eq = bearing_equilibrium(m, 160000 * RPM, (0.0, 0.0), ring_gravity=(0.0, 0.0))
    assert eq.inner.eps == 0.0 and eq.outer.eps == 0.0
    assert eq.speed_ratio == pytest.approx(ref, rel=1e-9)
    # a light load moves the ratio away from eq. 4 by O(eps^2) only
    dev = []
    for w in (0.5, 5.0):
        e = bearing_equilibrium(m, 160000 * RPM, (0.0, -w))
        dev.append(abs(e.speed_ratio / ref - 1.0))
        assert abs(e.ring_torque_residual) < 1e-12
    assert dev[0] < 1e-3 and dev[1] > dev[0]


def test_ring_and_journal_forces_balance():
    m = FilmModel({})
    w = np.array([0.3, -2.0])
    eq = bearing_equilibrium(m, 120000 * RPM, w, ring_gravity=(0.0, -9.81))
    assert np.hypot(*(eq.inner.force + w)) < 1e-9 * np.hypot(*w)
    ring_load = w + m.m_ring * np.array([0.0, -9.81])
    assert np.hypot(*(eq.outer.force + ring_load)) < 1e-8 * np.hypot(*ring_load)
    assert 0.0 < eq.inner.eps < 0.2 and eq.outer.eps > eq.inner.eps
    assert np.allclose(eq.journal, eq.ring + eq.inner.gap)


def test_finite_difference_coefficients_converge_to_table_derivative():
    """Central differences converge at second order toward the chain rule through the
    film table's own d/d eps and d/d alpha (the interpolant has continuous first derivatives)."""
    m = FilmModel({})
    eq = bearing_equilibrium(m, 160000 * RPM, (0.0, -20.0))
    for film in ("inner", "outer"):
        ref = analytic_coefficients(m, eq, film)
        errs = []
        for step in (1e-2, 1e-3):
            fd = film_coefficients(m, eq, film, step)
            errs.append(max(np.abs(fd.K - ref.K).max() / np.abs(ref.K).max(),
                            np.abs(fd.C - ref.C).max() / np.abs(ref.C).max()))
        assert errs[1] < 1e-4
        assert errs[0] / errs[1] > 30.0          # ~100 for second order
        default = film_coefficients(m, eq, film)
        assert np.abs(default.K - ref.K).max() < 1e-6 * np.abs(ref.K).max()


def test_short_film_coefficients_converge_at_second_order():
    m = FilmModel(PLAIN_SHORT)
    p = m.p
    omega = 80000 * RPM
    load, _, Kp, Cp = short_bearing_reference(0.3, omega, p["inner.eta"], 0.5 * p["inner.D"],
                                              p["inner.B"], p["inner.C"])
    eq = bearing_equilibrium(m, omega, (0.0, -load))
    errs = []
    for step in (4e-3, 2e-3, 1e-3):
        kc = film_coefficients(m, eq, "inner", step)
        errs.append(np.abs(_to_polar(eq, kc.K) - Kp).max() / np.abs(Kp).max())
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(1.8 < r < 2.2 for r in rates), (errs, rates)


def test_seed003_bearing_at_160000_rpm_orders_of_magnitude():
    """[Bin] Tables 2-3 (turbine bearing, 160 000 rpm): the inner film's cross-coupled
    stiffness is an order of magnitude above its direct stiffness and above the outer film's;
    damping of the inner film > outer film; damping nearly symmetric with small off-diagonals."""
    m = FilmModel({})
    eq = bearing_equilibrium(m, 160000 * RPM, (0.0, -0.53), ring_gravity=(0.0, -9.80665))
    bc = bearing_coefficients(m, eq)
    ki, ko, ci, co = bc.inner.K, bc.outer.K, bc.inner.C, bc.outer.C
    assert abs(ki[0, 1]) > 10 * max(abs(ki[0, 0]), abs(ki[1, 1]))
    assert abs(ki[0, 1]) > 10 * abs(ko[0, 1])
    assert ki[0, 1] > 0 > ki[1, 0] and ko[0, 1] > 0 > ko[1, 0]    # table 2 signs
    assert ci[0, 0] > co[0, 0] > 0 and ci[1, 1] > co[1, 1] > 0
    assert abs(ci[0, 1]) < 0.1 * ci[0, 0]


def test_bad_inputs_are_clear_errors():
    m = FilmModel({})
    with pytest.raises(ValueError, match="speed"):
        bearing_equilibrium(m, 0.0, (0.0, -1.0))
    with pytest.raises(ValueError, match="load"):
        bearing_equilibrium(m, 1000.0, (float("nan"), -1.0))
    with pytest.raises(ValueError, match="cannot carry"):
        bearing_equilibrium(FilmModel({"ring.fixed": True}), 100.0, (0.0, -500.0))
    with pytest.raises(ValueError, match="rigid mount"):
        FilmModel({"mount.elastic": True})
    eq = bearing_equilibrium(FilmModel({"ring.fixed": True}), 1000.0, (0.0, -1.0))
    with pytest.raises(ValueError, match="no outer film"):
        film_coefficients(FilmModel({"ring.fixed": True}), eq, "outer")
    with pytest.raises(ValueError, match="step"):
        film_coefficients(m, bearing_equilibrium(m, 1000.0, (0.0, -1.0)), "inner", step=0.5)


def test_prescribed_ring_speed():
    """A prescribed ring speed equal to the torque-balance speed gives the same state; a slower
    ring ([Bin]'s lambda = 0.24 < 0.317 from the balance) leaves a driving torque on it,
    and the outer film's cross-coupled stiffness scales with the ring speed (K_xy ~ omega_R)."""
    m = FilmModel({})
    w = 160000 * RPM
    eq = bearing_equilibrium(m, w, (0.0, -0.5))
    eq2 = bearing_equilibrium(m, w, (0.0, -0.5), omega_ring=eq.omega_ring)
    assert np.allclose(eq2.journal, eq.journal, rtol=1e-8, atol=1e-15)
    assert abs(eq2.ring_torque_residual) < 1e-12
    slow = bearing_equilibrium(m, w, (0.0, -0.5), omega_ring=0.24 * w)
    assert slow.ring_torque_residual > 0.0
    k_bal = film_coefficients(m, eq, "outer").K[0, 1]
    k_slow = film_coefficients(m, slow, "outer").K[0, 1]
    assert k_slow / k_bal == pytest.approx(0.24 / eq.speed_ratio, rel=0.01)
    with pytest.raises(ValueError, match="ring speed"):
        bearing_equilibrium(m, w, (0.0, -0.5), omega_ring=2 * w)

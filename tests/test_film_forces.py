"""Dimensional film forces and torques: scaling, moment balance, Petroff, short-bearing model."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from fmu_bearing.film.forces import Film, FilmGeometry
from fmu_bearing.film.kinematics import petroff_torque
from fmu_bearing.film.reynolds_solver import solve_film
from fmu_bearing.film.short_bearing import short_bearing_coefficients

# inner film of [Bin] Table 1: D = 6.016 mm bore over a 6.000 mm shaft, L = 3.6 mm
INNER = FilmGeometry(diameter=6.0e-3, width=3.6e-3, clearance=8.0e-6, eta=7.953e-3)


@pytest.fixture(scope="module")
def film():
    return Film(INNER)


@pytest.mark.parametrize("eps,eps_dot,wj,wb,dd", [
    (0.4, 0.0, 16000.0, 4000.0, 0.0), (0.7, 250.0, 16000.0, 3000.0, 2000.0),
    (0.2, -300.0, 1000.0, 5000.0, -500.0), (0.9, 0.0, -12000.0, 0.0, 0.0),
])
def test_moment_balance_and_direct_solve(film, eps, eps_dot, wj, wb, dd):
    r = film.state(eps, eps_dot, wj, wb, dd)
    e = eps * INNER.clearance
    assert r.torque_journal + r.torque_bushing == pytest.approx(-e * r.force_t, rel=1e-12, abs=1e-18)
    # the same state from a direct Reynolds solve
    om = wj + wb - 2 * dd
    a = 0.5 * eps * om
    v, alpha = math.hypot(eps_dot, a), math.atan2(a, eps_dot) % (2 * math.pi)
    sol = solve_film(INNER.b_over_d, eps, alpha)
    psi = 2 * INNER.clearance / INNER.diameter
    scale = INNER.eta * v * INNER.diameter * INNER.width / psi ** 2
    ref = scale * np.array([sol.force_r, sol.force_t])
    assert np.linalg.norm(np.array([r.force_r, r.force_t]) - ref) < 3e-3 * np.linalg.norm(ref)
    assert r.omega_eff == pytest.approx(om)
    assert r.h_min == pytest.approx(INNER.clearance * (1 - eps))


def test_petroff_limit(film):
    w = 20000.0
    r = film.state(1e-7, 0.0, w, 0.0, 0.0)
    t_petroff = petroff_torque(INNER.eta, INNER.diameter, INNER.width, INNER.clearance, w)
    assert r.torque_journal == pytest.approx(-t_petroff, rel=1e-6)
    assert r.torque_bushing == pytest.approx(t_petroff, rel=1e-6)
    assert abs(r.force_r) < 1e-4 and abs(r.force_t) < 1e-4


def test_concentric_film_carries_no_rotation_load(film):
    r = film.state(0.0, 0.0, 5000.0, 1000.0, 0.0)
    assert r.force_r == 0.0 and r.force_t == 0.0


def test_force_is_homogeneous_in_the_squeeze_velocity(film):
    a = film.state(0.5, 100.0, 8000.0, 2000.0, 0.0)
    b = film.state(0.5, 300.0, 24000.0, 6000.0, 0.0)
    assert b.force_r == pytest.approx(3 * a.force_r, rel=1e-12)
    assert b.force_t == pytest.approx(3 * a.force_t, rel=1e-12)


def test_short_bearing_film_against_quadrature():
    short = Film(INNER, model="short")
    eps, ed, om = 0.6, 120.0, 9000.0
    r = short.state(eps, ed, om, 0.0, 0.0)
    a = 0.5 * eps * om
    v, alpha = math.hypot(ed, a), math.atan2(a, ed)
    bd = INNER.b_over_d

    def p(phi):
        return max(0.0, -math.cos(phi + alpha)) / (1 + eps * math.cos(phi)) ** 3

    fr = 2 * bd ** 2 * quad(lambda x: p(x) * math.cos(x), 0, 2 * math.pi, limit=200)[0]
    ft = 2 * bd ** 2 * quad(lambda x: p(x) * math.sin(x), 0, 2 * math.pi, limit=200)[0]
    psi = 2 * INNER.clearance / INNER.diameter
    scale = INNER.eta * v * INNER.diameter * INNER.width / psi ** 2
    assert r.force_r == pytest.approx(scale * fr, rel=1e-8)
    assert r.force_t == pytest.approx(scale * ft, rel=1e-8)
    assert short_bearing_coefficients(bd, eps, alpha) == pytest.approx((fr, ft), rel=1e-8)


def test_bad_geometry_and_states_raise(film):
    with pytest.raises(ValueError, match="clearance"):
        FilmGeometry(6e-3, 3e-3, -1e-6, 0.01)
    with pytest.raises(ValueError, match="eta"):
        FilmGeometry(6e-3, 3e-3, 1e-5, float("nan"))
    with pytest.raises(ValueError, match="B/D"):
        Film(FilmGeometry(6e-3, 30e-3, 1e-5, 0.01))
    with pytest.raises(ValueError, match="eps"):
        film.state(1.0, 0.0, 1000.0)
    with pytest.raises(ValueError, match="eps_dot"):
        film.state(0.5, float("inf"), 1000.0)
    with pytest.raises(ValueError, match="model"):
        Film(INNER, model="long")

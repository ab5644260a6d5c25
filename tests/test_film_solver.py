"""The direct Reynolds solver against closed forms, an independent code and refinement."""
import math

import numpy as np
import pytest

from film_references import long_bearing_full_film, reference_lcp_forces
from fmu_bearing.film.kinematics import squeeze_velocity_and_angle
from fmu_bearing.film.reynolds_grid import GridSpec
from fmu_bearing.film.reynolds_solver import solve_film
from fmu_bearing.film.short_bearing import short_bearing_coefficients


def _force(sol):
    return np.array([sol.force_r, sol.force_t])


@pytest.mark.parametrize("b_over_d,eps,alpha", [
    (0.2, 0.3, 1.2), (0.6, 0.5, math.pi / 2), (1.0, 0.8, 0.4), (1.5, 0.6, 3.5),
    (0.6, 0.95, math.pi / 2), (1.0, 0.99, 1.0), (0.4, 0.9, 5.5), (1.5, 0.0, 0.0),
])
def test_grid_convergence_default_within_one_percent_of_refined(b_over_d, eps, alpha):
    coarse = _force(solve_film(b_over_d, eps, alpha))
    fine = _force(solve_film(b_over_d, eps, alpha, GridSpec().refined(2)))
    assert np.linalg.norm(coarse - fine) <= 0.01 * np.linalg.norm(fine)


def test_refinement_error_falls_at_second_order():
    """Differences between successive grids shrink by ~4 per refinement (FV, 2nd order)."""
    f = [_force(solve_film(0.6, 0.7, 1.3, GridSpec(60 * 2 ** k, 10 * 2 ** k), tol=1e-11))
         for k in range(4)]
    d = [np.linalg.norm(f[k + 1] - f[k]) for k in range(3)]
    assert d[1] < d[0] / 2.5 and d[2] < d[1] / 2.5


@pytest.mark.parametrize("eps,alpha", [(0.3, math.pi / 2), (0.6, 1.0), (0.6, 0.0),
                                       (0.8, math.pi), (0.5, 4.0)])
def test_short_bearing_limit(eps, alpha):
    """As B/D shrinks the force tends to the short-bearing (Ocvirk) law with squeeze."""
    errors = []
    for b in (0.4, 0.2, 0.1, 0.05):
        ref = np.array(short_bearing_coefficients(b, eps, alpha))
        sol = _force(solve_film(b, eps, alpha, tol=1e-11))
        errors.append(np.linalg.norm(sol - ref) / np.linalg.norm(ref))
    assert all(e2 < 0.6 * e1 for e1, e2 in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.006


def test_ocvirk_closed_form_pure_rotation():
    """Short-bearing law against Ocvirk's textbook forces F_r = -eta U B^3 eps^2/(C^2 (1-eps^2)^2),
    F_t = pi eta U B^3 eps / (4 C^2 (1-eps^2)^1.5), written per unit v = eps omega / 2."""
    for eps in (0.1, 0.5, 0.9):
        b = 0.3
        fr, ft = short_bearing_coefficients(b, eps, math.pi / 2)
        assert fr == pytest.approx(-4 * b ** 2 * eps / (1 - eps ** 2) ** 2, rel=1e-12)
        assert ft == pytest.approx(math.pi * b ** 2 / (1 - eps ** 2) ** 1.5, rel=1e-12)


@pytest.mark.parametrize("eps,alpha", [(0.6, math.pi / 2), (0.5, 0.0), (0.4, 2.2)])
def test_long_bearing_limit(eps, alpha):
    """As B/D grows the force tends to the infinitely long film (error ~ D/B)."""
    ref = np.array(long_bearing_full_film(eps, alpha))
    errors = []
    for b in (2.0, 4.0, 8.0, 16.0):
        sol = _force(solve_film(b, eps, alpha, GridSpec(120, 40), tol=1e-10))
        errors.append(np.linalg.norm(sol - ref) / np.linalg.norm(ref))
    assert all(e2 < 0.8 * e1 for e1, e2 in zip(errors, errors[1:])), errors
    assert errors[-1] < 0.2


@pytest.mark.parametrize("b_over_d,eps,eps_dot,omega_eff", [
    (0.6, 0.5, 0.0, 1000.0),      # pure rotation
    (0.6, 0.5, 300.0, 1000.0),    # rotation + approach
    (1.0, 0.7, -400.0, 1000.0),   # rotation + separation (eps_dot < 0)
    (1.0, 0.7, 200.0, -800.0),    # omega_eff < 0
    (0.4, 0.3, 150.0, 0.0),       # pure squeeze, omega_eff = 0
    (1.2, 0.8, -50.0, 0.0),       # pure squeeze, separating
])
def test_squeeze_angle_form_equals_unsplit_equation(b_over_d, eps, eps_dot, omega_eff):
    """v * P(eps, alpha) equals an independent active-set solve of the unsplit right-hand
    side 6 omega_eff dH/dphi + 12 eps_dot cos(phi) on a uniform full-width grid."""
    ref = np.array(reference_lcp_forces(b_over_d, eps, eps_dot, omega_eff))
    v, alpha = squeeze_velocity_and_angle(eps, eps_dot, omega_eff)
    sol = v * _force(solve_film(b_over_d, eps, alpha))
    assert np.linalg.norm(sol - ref) <= 2e-3 * np.linalg.norm(ref)


def test_cavitation_breaks_superposition():
    """Adding a rotation field and a squeeze field solved apart is not the combined solve."""
    eps, ed, om = 0.6, 400.0, 1000.0
    v, alpha = squeeze_velocity_and_angle(eps, ed, om)
    combined = v * _force(solve_film(0.6, eps, alpha))
    split = 0.5 * eps * om * _force(solve_film(0.6, eps, math.pi / 2)) + \
        ed * _force(solve_film(0.6, eps, 0.0))
    assert np.linalg.norm(split - combined) > 0.05 * np.linalg.norm(combined)


def test_pure_squeeze_symmetry_and_sign():
    """Approach (alpha = 0) pushes back along e_r with no tangential force; separation
    (alpha = pi) pulls the journal outward (suction limited by cavitation) much more weakly."""
    appr = solve_film(0.8, 0.6, 0.0)
    sep = solve_film(0.8, 0.6, math.pi)
    assert appr.force_r < 0 and abs(appr.force_t) < 1e-9 * abs(appr.force_r)
    assert sep.force_r > 0 and abs(sep.force_t) < 1e-9 * abs(sep.force_r)
    assert sep.force_r < 0.3 * abs(appr.force_r)
    assert abs(math.cos(appr.phi_peak) + 1.0) < 1e-3   # peak at the minimum film


@pytest.mark.parametrize("eps,alpha", [(0.5, 1.1), (0.9, math.pi / 2), (0.3, 2.7)])
def test_mirror_symmetry_negative_omega_eff(eps, alpha):
    """omega_eff -> -omega_eff maps alpha -> -alpha: Phi_r even, Phi_t odd, peak mirrored."""
    a = solve_film(0.7, eps, alpha, tol=1e-12)
    b = solve_film(0.7, eps, 2 * math.pi - alpha, tol=1e-12)
    assert b.force_r == pytest.approx(a.force_r, rel=1e-7)
    assert b.force_t == pytest.approx(-a.force_t, rel=1e-7)
    assert b.p_max == pytest.approx(a.p_max, rel=1e-7)
    assert math.cos(b.phi_peak) == pytest.approx(math.cos(a.phi_peak), abs=1e-6)
    assert math.sin(b.phi_peak) == pytest.approx(-math.sin(a.phi_peak), abs=1e-6)


@pytest.mark.parametrize("b_over_d,eps,alpha", [(0.6, 0.5, 1.5), (1.0, 0.9, 0.7),
                                                (0.3, 0.2, 4.0)])
def test_pressure_torque_quadrature_matches_moment_balance(b_over_d, eps, alpha):
    """Integrated h/2 dp/dx shear of the field equals -e F_t / 2 (Theta_p = eps Phi_t)."""
    sol = solve_film(b_over_d, eps, alpha)
    assert sol.torque_p == pytest.approx(eps * sol.force_t, rel=2e-3,
                                         abs=2e-3 * abs(sol.force_r))


def test_invalid_states_raise():
    for args in [(0.6, 1.0, 0.0), (0.6, -0.1, 0.0), (0.6, float("nan"), 0.0),
                 (0.0, 0.5, 0.0), (0.6, 0.5, float("inf"))]:
        with pytest.raises(ValueError):
            solve_film(*args)


def test_direct_solve_speed_is_reasonable():
    """Not a timing test: a direct solve needs only a few hundred sweeps on the default grid."""
    sol = solve_film(0.6, 0.8, 1.0)
    assert 10 < sol.sweeps < 1000

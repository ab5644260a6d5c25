"""Newmark core: energy, order of convergence, Woodbury algebra, speed, unbalance, state."""
import dataclasses
import math
import pickle

import numpy as np
import pytest
from scipy.integrate import quad

from fmu_rotor.newmark import RotorMatrices, StepFactors, factorize, newmark_step
from fmu_rotor.rotor_core import RotorCore
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, Damping, Gravity, load_rotor_file
from fmu_rotor.speed import RunUpProfile
from fmu_rotor.unbalance import unbalance_forces

KB = 3.0e6


@pytest.fixture(scope="module")
def turbo():
    return load_rotor_file(DEFAULT_ROTOR_FILE)


def isotropic_film(n_st, k, c):
    dFdx = np.zeros((n_st, 2, 2))
    dFdv = np.zeros((n_st, 2, 2))
    dFdx[:, 0, 0] = dFdx[:, 1, 1] = -k
    dFdv[:, 0, 0] = dFdv[:, 1, 1] = -c
    return dFdx, dFdv


def film_step(core, h, k=KB, c=0.0):
    dFdx, dFdv = isotropic_film(core.n_stations, k, c)
    sm = core.station_motion()
    core.step(core.time, h, -k * sm[:, :2] - c * sm[:, 2:], dFdx, dFdv)


@pytest.mark.parametrize("n_modes", [None, 8])
def test_energy_conserved_without_damping(turbo, n_modes):
    """Average acceleration is exactly energy conserving for linear undamped systems,
    also with the (skew) gyroscopic term at constant speed."""
    d = dataclasses.replace(turbo, damping=Damping(), speed=dataclasses.replace(turbo.speed, start_speed=20000.0,
                                                                               end_speed=20000.0, ramp_time=0.0))
    core = RotorCore(d, n_modes=n_modes, unbalance_scale=0.0)
    rng = np.random.default_rng(1)
    core.q = 1e-6 * rng.standard_normal(core.ndof)
    core.v = 1e-3 * rng.standard_normal(core.ndof)
    st = core._st

    def energy():
        e = 0.5 * core.v @ core._M @ core.v + 0.5 * core.q @ core._K @ core.q
        return e + 0.5 * KB * np.sum(core.q[st] ** 2)

    e0 = energy()
    es = []
    for _ in range(3000):
        film_step(core, 1e-5)
        es.append(energy())
    assert np.max(np.abs(np.array(es) / e0 - 1)) < 1e-9
    # and the motion is not trivial: energy moved between kinetic and potential
    ke = 0.5 * core.v @ core._M @ core.v
    assert 0.01 < ke / e0 < 0.99


def test_second_order_convergence(turbo):
    """Error at a fixed time falls by ~4 per halving of h (Richardson, run-up with unbalance);
    one Newmark step per call (max_substep = 0), so h is the integration step."""
    prof = RunUpProfile(start_speed=0.0, end_speed=20000.0, ramp_time=0.002)
    T = 0.002

    def run(h):
        core = RotorCore(turbo, n_modes=8, profile=prof, omega_rtol=0.0, max_substep=0.0)
        for _ in range(int(round(T / h))):
            film_step(core, h, c=200.0)
        return core.probe_displacements().ravel().copy()

    hs = [4e-6, 2e-6, 1e-6, 5e-7]
    sol = [run(h) for h in hs]
    diffs = [np.linalg.norm(sol[i] - sol[i + 1]) for i in range(3)]
    rates = [math.log2(diffs[i] / diffs[i + 1]) for i in range(2)]
    assert all(1.8 < r < 2.2 for r in rates), rates
    assert np.linalg.norm(sol[-1]) > 1e-9


def test_woodbury_step_matches_dense_solve(turbo):
    """The cached low-rank update gives the same step as a dense solve of the full system."""
    core = RotorCore(turbo, n_modes=10)
    n = core.ndof
    h, w0, w1 = 1e-5, 15000.0, 15100.0
    om_ref = 14900.0  # factorization at another speed: exercises the defect correction
    rng = np.random.default_rng(3)
    q = 1e-6 * rng.standard_normal(n)
    v = 1e-3 * rng.standard_normal(n)
    F0 = rng.standard_normal((2, 2))
    dFdx = -1e6 * (np.eye(2) + 0.3 * rng.standard_normal((2, 2, 2)))
    dFdv = -100.0 * (np.eye(2) + 0.3 * rng.standard_normal((2, 2, 2)))
    M, K, C, G, st = core._M, core._K, core._C, core._G, core._st
    Ainv, AinvU, W = factorize(M, C, G, K, h, om_ref, st)
    phi0, phi1 = 0.3, 0.3 + h * (w0 + w1) / 2
    alpha = (w1 - w0) / h
    qk, vk = q.copy(), v.copy()
    rotor = RotorMatrices(M, K, G, core._P, core._me, core._beta, core._fg, st, core._Tprobe)
    status = newmark_step(qk, vk, F0, dFdx, dFdv, rotor, StepFactors(Ainv, AinvU, W, om_ref), h, phi0, w0,
                          phi1, w1, alpha, np.zeros((3, n)))
    assert status == 0
    # dense reference
    B = np.zeros((n, 4))
    B[st, np.arange(4)] = 1.0
    Kb = np.zeros((4, 4))
    Cb = np.zeros((4, 4))
    for s in range(2):
        Kb[2 * s:2 * s + 2, 2 * s:2 * s + 2] = dFdx[s]
        Cb[2 * s:2 * s + 2, 2 * s:2 * s + 2] = dFdv[s]
    fu0 = core._P @ unbalance_forces(core._me, core._beta, phi0, w0, alpha).ravel()
    fu1 = core._P @ unbalance_forces(core._me, core._beta, phi1, w1, alpha).ravel()
    # equation of motion at t_n gives a_n; at t_n+1 with the linearized force
    a0 = np.linalg.solve(M, fu0 + B @ F0.ravel() - (C + w0 * G) @ v - K @ q)
    S = 4 / h**2 * M + 2 / h * (C + w1 * G) + K - B @ (Kb + 2 / h * Cb) @ B.T
    rhs = fu1 + B @ (F0.ravel() - 2 * Cb @ (B.T @ v)) + M @ (4 / h * v + a0) + (C + w1 * G) @ v - K @ q
    dq = np.linalg.solve(S, rhs)
    scale = np.abs(dq).max()
    # one defect-correction sweep leaves an error of second order in the speed mismatch
    assert np.abs((qk - q) - dq).max() < 1e-6 * scale
    assert np.abs(vk - (2 / h * dq - v)).max() < 1e-6 * np.abs(2 / h * dq).max()


def test_run_up_gyroscopic_tolerance_error(turbo):
    """Refactoring only when Omega moved by omega_rtol (plus one defect-correction sweep)
    vs refactoring at every step: the error is small and falls ~quadratically with the tolerance."""
    prof = RunUpProfile(start_speed=2000.0, end_speed=31416.0, ramp_time=0.01)
    out = []
    for rtol in (0.0, 1e-3, 1e-2):
        core = RotorCore(turbo, n_modes=8, profile=prof, omega_rtol=rtol)
        xs = []
        for _ in range(1000):
            film_step(core, 1e-5, c=200.0)
            xs.append(core.probe_displacements()[0].copy())
        out.append(np.array(xs))
    scale = np.abs(out[0]).max()
    err_default = np.abs(out[1] - out[0]).max() / scale
    err_coarse = np.abs(out[2] - out[0]).max() / scale
    assert err_default < 1e-7
    assert err_coarse < 1e-5
    assert err_coarse > 20 * err_default


def test_speed_profile_exact():
    p = RunUpProfile(start_speed=100.0, end_speed=1100.0, ramp_time=2.0, start_time=0.5)
    assert p.acceleration == 500.0
    for t in (0.2, 0.5, 1.3, 2.5, 3.7):
        assert p.angle(t) == pytest.approx(quad(p.omega, 0.0, t, points=[0.5, 2.5])[0], rel=1e-12)
    assert p.omega(0.0) == 100.0 and p.omega(1.5) == 600.0 and p.omega(9.0) == 1100.0
    with pytest.raises(ValueError, match="ramp_time"):
        RunUpProfile(start_speed=0.0, end_speed=10.0)


def test_core_follows_profile_and_input(turbo):
    prof = RunUpProfile(start_speed=1000.0, end_speed=5000.0, ramp_time=0.001, start_time=0.0002)
    a = RotorCore(turbo, n_modes=4, profile=prof)
    a.reset(1e-4)
    b = RotorCore(turbo, n_modes=4, speed_source="input")
    b.reset(1e-4)
    h = 1e-5
    for _ in range(150):
        film_step(a, h)
        t1 = b.time + h
        dFdx, dFdv = isotropic_film(2, KB, 0.0)
        sm = b.station_motion()
        b.step(b.time, h, -KB * sm[:, :2], dFdx, dFdv, omega_in=prof.omega(t1))
    assert a.time == pytest.approx(1e-4 + 150 * h)
    assert a.omega == prof.omega(a.time)
    assert a.phi == pytest.approx(prof.angle(a.time) - prof.angle(1e-4), rel=1e-12)
    # trapezoidal integration of a piecewise linear input with kinks on step ends is exact
    assert b.phi == pytest.approx(a.phi, rel=1e-12)
    np.testing.assert_allclose(b.probe_displacements(), a.probe_displacements(), rtol=1e-9, atol=1e-18)


def test_unbalance_force_is_inertia_of_eccentric_mass():
    """F = -m d^2/dt^2 [e cos(phi+beta), e sin(phi+beta)] with phi(t) from a run-up ([Bin] eq. 7-8)."""
    me, beta = 0.4e-6, 0.7
    p = RunUpProfile(start_speed=3000.0, end_speed=9000.0, ramp_time=0.01)
    t, dt = 0.004, 1e-6
    pos = [me * np.array([math.cos(p.angle(s) + beta), math.sin(p.angle(s) + beta)]) for s in (t - dt, t, t + dt)]
    acc = (pos[0] - 2 * pos[1] + pos[2]) / dt**2
    F = unbalance_forces([me], [beta], p.angle(t), p.omega(t), p.acceleration)[0]
    np.testing.assert_allclose(F, -acc, rtol=1e-5)
    assert abs(p.acceleration * me) > 1e-4 * np.abs(F).max()  # the tangential term is resolved


def test_state_roundtrip_bitwise(turbo):
    prof = RunUpProfile(start_speed=2000.0, end_speed=30000.0, ramp_time=0.002)
    core = RotorCore(turbo, n_modes=8, profile=prof)
    for _ in range(50):
        film_step(core, 1e-5, c=100.0)
    s = pickle.loads(pickle.dumps(core.get_state()))
    run1 = []
    for _ in range(120):  # crosses several refactorizations
        film_step(core, 1e-5, c=100.0)
        run1.append(np.concatenate([core.station_motion().ravel(), core.probe_displacements().ravel(),
                                    [core.omega, core.phi, core.time]]))
    core.set_state(s)
    run2 = []
    for _ in range(120):
        film_step(core, 1e-5, c=100.0)
        run2.append(np.concatenate([core.station_motion().ravel(), core.probe_displacements().ravel(),
                                    [core.omega, core.phi, core.time]]))
    assert np.array_equal(np.array(run1), np.array(run2))
    # a fresh instance restored from the state continues identically too
    other = RotorCore(turbo, n_modes=8, profile=prof)
    other.set_state(s)
    film_step(other, 1e-5, c=100.0)
    assert np.array_equal(other.station_motion().ravel(), run1[0][:8])


def test_gravity_static_deflection_is_equilibrium(turbo):
    d = dataclasses.replace(turbo, gravity=Gravity((0.0, -9.81)))
    core = RotorCore(d, n_modes=8, unbalance_scale=0.0)
    y0 = core.station_motion()[:, 1].copy()
    # journals sag by about (rotor weight / 2) / k
    assert np.all(y0 < 0) and abs(y0.sum()) == pytest.approx(0.0699 * 9.81 / KB, rel=0.05)
    for _ in range(200):
        film_step(core, 1e-5, c=200.0)
    np.testing.assert_allclose(core.station_motion()[:, 1], y0, rtol=1e-9)


def test_step_errors_leave_state_untouched(turbo):
    core = RotorCore(turbo, n_modes=4)
    film_step(core, 1e-5)
    s = core.get_state()
    zero = np.zeros((2, 2, 2))
    with pytest.raises(ValueError, match="non-finite"):
        core.step(core.time, 1e-5, np.array([[np.nan, 0.0], [0.0, 0.0]]), zero, zero)
    with pytest.raises(ValueError, match="expected F"):
        core.step(core.time, 1e-5, np.zeros((3, 2)), zero, zero)
    with pytest.raises(ValueError, match="step starts at"):
        core.step(core.time + 1e-3, 1e-5, np.zeros((2, 2)), zero, zero)
    with pytest.raises(ValueError, match="step size"):
        core.step(core.time, 0.0, np.zeros((2, 2)), zero, zero)
    with pytest.raises(ValueError, match="omega_in is only used"):
        core.step(core.time, 1e-5, np.zeros((2, 2)), zero, zero, omega_in=1.0)
    assert np.array_equal(core.get_state().data["q"], s.data["q"])
    assert core.time == s.data["time"]
    inp = RotorCore(turbo, n_modes=4, speed_source="input")
    with pytest.raises(ValueError, match="needs omega_in"):
        inp.step(0.0, 1e-5, np.zeros((2, 2)), zero, zero)
    with pytest.raises(ValueError, match="speed_source"):
        RotorCore(turbo, speed_source="engine")
    with pytest.raises(ValueError, match="n_modes"):
        RotorCore(turbo, n_modes=-1)


@pytest.mark.slow
def test_random_rotors_build_or_explain():
    """Randomly assembled (valid-syntax) rotors: RotorCore and modal analysis either work and stay
    finite, or raise ValueError (massless stations, mechanisms for Craig-Bampton, ...)."""
    import random

    from fmu_rotor.modal import modal_analysis
    from fmu_rotor.rotor_file import load_rotor_text

    rng = random.Random(7)
    built = rejected = 0
    for _ in range(120):
        n_el = rng.randint(1, 5)
        nodes = [x / 1000 for x in sorted(rng.sample(range(1, 100), n_el + 1))]
        txt = (f"[materials.m]\nE = 2e11\nG = {rng.choice(['8e10', 'inf'])}\nrho = {rng.choice([0.0, 7800.0])}\n"
               f"[shaft]\nnodes = {nodes}\nouter_diameter = 0.01\nmaterial = 'm'\n")
        for _ in range(rng.randint(0, 2)):
            txt += (f"[[disk]]\nnode = {rng.randint(0, n_el)}\nmass = {rng.choice([0.0, 0.1])}\n"
                    f"Ip = {rng.choice([0.0, 1e-5])}\nId = {rng.choice([0.0, 1e-5])}\n")
        for _ in range(rng.randint(0, 2)):
            txt += f"[[point_mass]]\nnode = {rng.randint(0, n_el)}\nmass = 0.01\n"
        for k, b in enumerate(rng.sample(range(n_el + 1), min(n_el + 1, rng.randint(1, 3)))):
            txt += f"[[bearing]]\nname = 'b{k}'\nnode = {b}\nkxx = {rng.choice([0.0, 1e6])}\nkyy = 1e6\n"
        for _ in range(rng.randint(0, 2)):
            txt += f"[[unbalance]]\nnode = {rng.randint(0, n_el)}\nmagnitude = 1.0\n"
        if rng.random() < 0.3:
            txt += "[gravity]\ng = 9.81\n"
        d = load_rotor_text(txt)
        for nm in (None, 2):
            try:
                core = RotorCore(d, n_modes=nm, speed_source="input")
            except ValueError as exc:
                assert str(exc)
                rejected += 1
                continue
            for _ in range(3):
                film_step_input = isotropic_film(core.n_stations, 1e6, 10.0)
                sm = core.station_motion()
                core.step(core.time, 1e-5, -1e6 * sm[:, :2], *film_step_input, omega_in=3000.0)
            assert np.all(np.isfinite(core.station_motion())) and np.all(np.isfinite(core.probe_displacements()))
            built += 1
        try:
            for m in modal_analysis(d, 1000.0, 4):
                assert math.isfinite(m.frequency_hz) and math.isfinite(m.log_dec)
        except ValueError:
            pass
    assert built > 50 and rejected > 5


def _linear_film_run(core, h, T, k=KB, c=200.0, g0=(3.0, -2.0), g1=(4e3, 1e3)):
    """Steps of h to T on an isotropic linear film plus an outside force g0 + g1 t [N, N/s]
    per station, the film as its linearization and the ramp of g as the drift (rotor_core.step's
    linear-implicit model, which is exact for this force)."""
    dFdx, dFdv = isotropic_film(core.n_stations, k, c)
    g0, g1 = np.array(g0), np.array(g1)
    drift = np.tile(g1 * h, (core.n_stations, 1))
    for _ in range(int(round(T / h))):
        sm = core.station_motion()
        F = -k * sm[:, :2] - c * sm[:, 2:] + g0 + g1 * core.time
        core.step(core.time, h, F, dFdx, dFdv, drift=drift)
    return core.probe_displacements().ravel().copy(), core.station_motion().ravel().copy()


@pytest.mark.parametrize("ramp", [False, True])
def test_substeps_equal_fine_steps_for_a_linear_film(turbo, ramp):
    """One call of h with max_substep = h/8 is 8 Newmark steps of h/8: on a force that the
    linear-implicit model holds exactly (linear film + force linear in time) it equals 8 calls of
    h/8 to round-off at constant speed, and to the defect correction's remainder in a run-up
    (the sub-steps share one factorization per call)."""
    prof = (RunUpProfile(start_speed=5000.0, end_speed=20000.0, ramp_time=0.002) if ramp
            else RunUpProfile(start_speed=15000.0, end_speed=15000.0, ramp_time=0.0))
    h, T = 2e-5, 0.002
    sub = RotorCore(turbo, n_modes=8, profile=prof, omega_rtol=0.0, max_substep=h / 8)
    assert sub.n_substeps(h) == 8 and sub.n_substeps(h / 8) == 1 and sub.n_substeps(h / 7.9) == 2
    fine = RotorCore(turbo, n_modes=8, profile=prof, omega_rtol=0.0, max_substep=0.0)
    one = RotorCore(turbo, n_modes=8, profile=prof, omega_rtol=0.0, max_substep=0.0)
    a, ma = _linear_film_run(sub, h, T)
    b, mb = _linear_film_run(fine, h / 8, T)
    c, _ = _linear_film_run(one, h, T)
    scale = np.linalg.norm(b)
    assert scale > 1e-7
    assert sub.time == pytest.approx(fine.time, rel=1e-12)
    assert sub.phi == pytest.approx(fine.phi, rel=1e-12) and sub.omega == pytest.approx(fine.omega)
    tol = 1e-5 if ramp else 1e-10
    assert np.linalg.norm(a - b) < tol * scale
    assert np.linalg.norm(ma - mb) < tol * np.linalg.norm(mb)
    # and the test can tell: one Newmark step of h per call is off by far more
    assert np.linalg.norm(c - b) > 1e-3 * scale


def test_failed_substep_restores_the_state(turbo):
    """A sub-step that fails after earlier ones succeeded leaves q, v as before the call: an
    unstable linearization (dF/dx = +8e9 N/m) and a force of 1e300 N pass one 2.5 us sub-step
    and overflow within the 16 of a 40 us call."""
    core = RotorCore(turbo, n_modes=4, max_substep=2.5e-6)
    film_step(core, 1e-5)
    s = core.get_state()
    dFdx, dFdv = isotropic_film(2, -8e9, 0.0)
    F = np.full((2, 2), 1e300)
    probe = RotorCore(turbo, n_modes=4, max_substep=2.5e-6)
    probe.set_state(s)
    probe.step(probe.time, 2.5e-6, F, dFdx, dFdv)  # one sub-step alone succeeds
    with pytest.raises(ValueError, match="non-finite rotor state"):
        core.step(core.time, 4e-5, F, dFdx, dFdv)
    assert np.array_equal(core.q, s.data["q"]) and np.array_equal(core.v, s.data["v"])
    assert core.time == s.data["time"] and core.phi == s.data["phi"]

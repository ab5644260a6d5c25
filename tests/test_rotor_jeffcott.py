"""Jeffcott (Laval) rotor against closed forms, and the bearing-linearization path.

Rotor: disk m_d on a massless shaft of stiffness k ([Schweizer] App. C style),
journals of mass m_j on bearing stations.  Per direction (isotropic, symmetric):
disk x_d and the two journals moving together x_j (mass 2 m_j):

    m_d xdd_d + c_ex xd_d + k (x_d - x_j)                 = F_unb
    2 m_j xdd_j + 2 c_b xd_j + 2 k_b x_j - k (x_d - x_j)   = 0

A forward unbalance m e Omega^2 e^{i Omega t} gives z = x + i y = Z e^{i Omega t}
with Z from the complex 2x2 receptance.
"""
import math

import numpy as np
import pytest

from fmu_rotor.modal import modal_analysis
from fmu_rotor.rotor_core import RotorCore
from fmu_rotor.rotor_file import load_rotor_text

K_SHAFT = 3.0e6  # N/m
M_DISK = 0.1  # kg
M_J = 0.005  # kg
L = 0.08
D = 0.01
E_SHAFT = K_SHAFT * L**3 / (48 * math.pi * D**4 / 64)


def jeffcott_text(*, kb=0.0, cb=0.0, c_ex=0.0, unbalance=0.2, speed=0.0, supports_at_journals=None,
                  extra=""):
    sup = ""
    if supports_at_journals:
        for node in (0, 2):
            sup += "[[support]]\nnode = %d\n" % node
            sup += "".join(f"{k} = {float(v)!r}\n" for k, v in supports_at_journals.items())
    return f"""
[materials.shaft]
E = {E_SHAFT!r}
G = inf
rho = 0.0
[shaft]
nodes = [0.0, {L / 2!r}, {L!r}]
outer_diameter = {D}
material = "shaft"
[[disk]]
name = "disk"
node = 1
mass = {M_DISK}
Ip = 0.0
Id = 0.0
[[point_mass]]
node = 0
mass = {M_J}
[[point_mass]]
node = 2
mass = {M_J}
[[bearing]]
name = "left"
node = 0
kxx = {kb!r}
kyy = {kb!r}
cxx = {cb!r}
cyy = {cb!r}
[[bearing]]
name = "right"
node = 2
kxx = {kb!r}
kyy = {kb!r}
cxx = {cb!r}
cyy = {cb!r}
[[support]]
node = 1
cxx = {c_ex!r}
cyy = {c_ex!r}
{sup}
[[unbalance]]
node = 1
magnitude = {unbalance}
phase = 30.0
[[probe]]
name = "disk"
node = 1
[speed]
start_speed = {speed!r}
{extra}
"""


def analytic_disk_amplitude(omega, kb, cb, c_ex, me):
    A = np.array([[-omega**2 * M_DISK + 1j * omega * c_ex + K_SHAFT, -K_SHAFT],
                  [-K_SHAFT, -omega**2 * 2 * M_J + K_SHAFT + 2 * kb + 2j * omega * cb]])
    return np.linalg.solve(A, np.array([me * omega**2, 0.0]))[0]


def test_critical_speed_is_sqrt_k_over_m():
    d = load_rotor_text(jeffcott_text(kb=1e13))  # practically rigid bearings
    f1 = modal_analysis(d, 0.0, 2)
    expected = math.sqrt(K_SHAFT / M_DISK) / (2 * math.pi)
    assert f1[0].frequency_hz == pytest.approx(expected, rel=1e-6)
    assert f1[1].frequency_hz == pytest.approx(expected, rel=1e-6)
    # no gyroscopic effect on a point-mass disk: speed does not change it
    assert modal_analysis(d, 20000.0, 1)[0].frequency_hz == pytest.approx(expected, rel=1e-6)


def test_log_dec_of_damped_jeffcott():
    c_ex = 60.0
    d = load_rotor_text(jeffcott_text(kb=1e13, c_ex=c_ex))
    m = modal_analysis(d, 0.0, 1)[0]
    wn = math.sqrt(K_SHAFT / M_DISK)
    zeta = c_ex / (2 * M_DISK * wn)
    assert m.log_dec == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta**2), rel=1e-6)
    assert m.frequency_hz == pytest.approx(wn * math.sqrt(1 - zeta**2) / (2 * math.pi), rel=1e-6)


def _film(kb, cb, nst=2):
    kx = np.zeros((nst, 2, 2))
    cx = np.zeros((nst, 2, 2))
    kx[:] = -kb * np.eye(2) if np.isscalar(kb) else -np.asarray(kb)
    cx[:] = -cb * np.eye(2) if np.isscalar(cb) else -np.asarray(cb)
    return kx, cx


def _run_linear_film(core, kb_mat, cb_mat, n_steps, h, record=None):
    """Bearing force supplied only through F0 + Kb dx + Cb dv (exactly linear film)."""
    dFdx, dFdv = _film(kb_mat, cb_mat, core.n_stations)
    out = []
    for _ in range(n_steps):
        sm = core.station_motion()
        F = np.einsum("sij,sj->si", dFdx, sm[:, :2]) + np.einsum("sij,sj->si", dFdv, sm[:, 2:])
        core.step(core.time, h, F, dFdx, dFdv)
        if record is not None:
            out.append(record(core))
    return np.array(out)


@pytest.mark.parametrize("omega", [3000.0, 8000.0])  # below and above the critical speed
def test_unbalance_response_at_steady_speed(omega):
    kb, cb, c_ex = 1e8, 50.0, 55.0
    d = load_rotor_text(jeffcott_text(kb=kb, cb=cb, c_ex=c_ex, speed=omega))
    core = RotorCore(d)
    h = 1e-5
    n_settle = 6000  # 60 ms: transients decay by e^-16
    _run_linear_film(core, kb, cb, n_settle, h)
    z = _run_linear_film(core, kb, cb, 400, h,
                         record=lambda c: (c.probe_displacements()[0, 0] + 1j * c.probe_displacements()[0, 1],
                                           c.phi))
    zd = z[:, 0]
    phi = z[:, 1].real
    me = 0.2e-6
    Z = analytic_disk_amplitude(omega, kb, cb, c_ex, me) * np.exp(1j * math.radians(30.0))
    expected = Z * np.exp(1j * phi)  # forward circular orbit locked to the shaft angle
    assert np.max(np.abs(zd - expected)) < 2e-3 * abs(Z)
    # physical sanity: in phase below, in anti-phase above the critical speed
    lag = np.angle(zd[-1] / np.exp(1j * (phi[-1] + math.radians(30.0))))
    assert (abs(lag) < math.pi / 2) == (omega < math.sqrt(K_SHAFT / M_DISK))


def test_linearized_film_equals_linear_bearings_in_matrices():
    """Same film as [[support]] coefficients in M, C, K vs supplied only as F0 + Kb dx + Cb dv."""
    kf = np.array([[2.0e6, 6.0e5], [-8.0e5, 1.5e6]])  # cross-coupled like an oil film
    cf = np.array([[300.0, 20.0], [20.0, 250.0]])
    coeffs = {"kxx": kf[0, 0], "kxy": kf[0, 1], "kyx": kf[1, 0], "kyy": kf[1, 1],
              "cxx": cf[0, 0], "cxy": cf[0, 1], "cyx": cf[1, 0], "cyy": cf[1, 1]}
    run_up = "end_speed = 20000.0\nramp_time = 0.01"
    d_mat = load_rotor_text(jeffcott_text(c_ex=5.0, speed=1000.0, supports_at_journals=coeffs, extra=run_up))
    d_lin = load_rotor_text(jeffcott_text(c_ex=5.0, speed=1000.0, extra=run_up))
    a = RotorCore(d_mat)
    b = RotorCore(d_lin)
    h = 5e-6
    zero_f = np.zeros((2, 2))
    zero_d = np.zeros((2, 2, 2))
    xa, xb = [], []
    for _ in range(2000):
        a.step(a.time, h, zero_f, zero_d, zero_d)
        xa.append(a.probe_displacements().copy())
    xb = _run_linear_film(b, kf, cf, 2000, h, record=lambda c: c.probe_displacements().copy())
    xa = np.array(xa)
    scale = np.abs(xa).max()
    assert scale > 1e-8  # the unbalance really drives the rotor
    assert np.abs(xa - xb).max() < 1e-9 * scale


def test_stable_beyond_explicit_limit_of_stiff_film():
    """A stiff film (kb = 1e9 N/m on 5 g journals, explicit limit ~3 us) at h = 50 us."""
    kb, cb = 1e9, 20.0
    d = load_rotor_text(jeffcott_text(c_ex=10.0, speed=5000.0))
    h = 5e-5
    dFdx, dFdv = _film(kb, cb)
    impl = RotorCore(d)
    expl = RotorCore(d)
    amp_i, amp_e = [], []
    for _ in range(400):
        sm = impl.station_motion()
        impl.step(impl.time, h, -kb * sm[:, :2] - cb * sm[:, 2:], dFdx, dFdv)
        amp_i.append(np.abs(impl.station_motion()[:, :2]).max())
    for _ in range(400):  # force held at its start value (no linearization)
        sm = expl.station_motion()
        expl.step(expl.time, h, -kb * sm[:, :2] - cb * sm[:, 2:], 0 * dFdx, 0 * dFdv)
        amp_e.append(np.abs(expl.station_motion()[:, :2]).max())
        if amp_e[-1] > 1e6 * max(amp_e[:20]):
            break
    # implicit: bounded by the quasi-static unbalance response; explicit: grows without bound
    static = 0.2e-6 * 5000.0**2 / (2 * kb)
    assert max(amp_i) < 100 * static
    assert amp_e[-1] > 1e6 * max(amp_e[:20])


@pytest.mark.slow
def test_laval_example_run_up_peaks_at_critical_speed():
    """examples/laval_rotor.toml ([Schweizer] App. C) with an external damper d_ex at the disk, run up
    through its critical speed on a stiff linearized film: the disk amplitude peaks just above
    sqrt(c_shaft/m), within 1 % of the steady-state resonance amplitude (at this slow ramp the
    converged peak is 1.0003 times it: h = 2.5, 1 us and 20 us with the default 2.5 us sub-steps
    agree to 3e-5; one 20 us Newmark step per call gives 0.998)."""
    import dataclasses
    from pathlib import Path

    from fmu_rotor.rotor_file import Support, load_rotor_file
    from fmu_rotor.speed import RunUpProfile

    d = load_rotor_file(Path(__file__).resolve().parents[1] / "examples" / "laval_rotor.toml")
    d_ex = 60.0  # N s/m, as in [Schweizer] Fig. 1 (30 and 60 N s/m)
    d = dataclasses.replace(d, supports=(Support(name="d_ex", node=1, cxx=d_ex, cyy=d_ex),))
    k = 3.0e6
    m = 0.1
    w_crit = math.sqrt(k / m)
    prof = RunUpProfile(start_speed=0.5 * w_crit, end_speed=1.5 * w_crit, ramp_time=0.3)
    core = RotorCore(d, profile=prof)
    kb, cb = 1e9, 50.0  # practically rigid film
    dFdx, dFdv = _film(kb, cb)
    h = 2e-5
    amp, speed = [], []
    for _ in range(int(0.3 / h)):
        sm = core.station_motion()
        core.step(core.time, h, -kb * sm[:, :2] - cb * sm[:, 2:], dFdx, dFdv)
        amp.append(float(np.hypot(*core.probe_displacements()[0])))
        speed.append(core.omega)
    i = int(np.argmax(amp))
    assert 0.99 * w_crit < speed[i] < 1.05 * w_crit  # peak just after the critical speed in a run-up
    # a run-up through the resonance stays below the steady-state peak of the same rotor
    me = 0.2e-6
    grid = np.linspace(0.9, 1.1, 4001) * w_crit
    steady_peak = max(abs(analytic_disk_amplitude(w, kb, cb, d_ex, me)) for w in grid)
    assert steady_peak == pytest.approx(me * w_crit / d_ex, rel=0.02)  # ~ m e w / d_ex
    assert 0.99 * steady_peak < amp[i] < 1.01 * steady_peak

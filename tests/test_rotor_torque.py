"""Shaft speed from the torque balance (fmu_rotor/torque.py, RotorCore speed_source="torque").

* J_p against the mass of the assembled FE model: a hollow shaft's polar inertia is
  m (r_o^2 + r_i^2) / 2 with m the translational mass of the mass matrix (another formula, from
  another part of the code), plus the disks' Ip;
* constant torque, no bearing forces: Omega = Omega_0 + T t / J_p and phi = Omega_0 t + T t^2 /
  (2 J_p) to round-off over a run of 2000 steps, the lateral motion being coupled to it;
* the torque mode's lateral response equals the omega_in mode's bitwise when omega_in is fed the
  torque mode's speeds, and the profile mode's (to round-off) for the ramp of the same
  acceleration: the speed enters the Newmark step the same way in all three;
* bad torques and rotors without polar inertia are errors that say what is wrong; the state
  round trip keeps the torques.
"""
import dataclasses
import math
import pickle

import numpy as np
import pytest

from fmu_rotor.assembly import assemble
from fmu_rotor.rotor_core import RotorCore
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file, load_rotor_text
from fmu_rotor.speed import RunUpProfile
from fmu_rotor.torque import polar_inertia

KB = 3.0e6

HOLLOW = """
[materials.steel]
E = 2.1e11
G = 8.1e10
rho = 7850.0

[shaft]
nodes = [0.0, 0.013, 0.05, 0.071, 0.1]
outer_diameter = 0.012
inner_diameter = 0.004
material = "steel"

[[disk]]
name = "wheel"
node = 2
mass = 0.3
Ip = 2.0e-4
Id = 1.1e-4

[[bearing]]
name = "a"
node = 0
[[bearing]]
name = "b"
node = 4
"""


@pytest.fixture(scope="module")
def turbo():
    return load_rotor_file(DEFAULT_ROTOR_FILE)


def _film_inputs(core, k=KB):
    sm = core.station_motion()
    dFdx = np.zeros((core.n_stations, 2, 2))
    dFdx[:, 0, 0] = dFdx[:, 1, 1] = -k
    return -k * sm[:, :2], dFdx, np.zeros((core.n_stations, 2, 2))


def test_polar_inertia_from_the_mass_matrix():
    d = load_rotor_text(HOLLOW)
    mats = assemble(d)
    n = mats.M.shape[0]
    ex = np.zeros(n)
    ex[0::4] = 1.0  # rigid translation in x
    m_total = ex @ mats.M @ ex
    m_shaft = m_total - 0.3
    ro, ri = 0.006, 0.002
    jp_ref = m_shaft * (ro ** 2 + ri ** 2) / 2.0 + 2.0e-4
    assert polar_inertia(d) == pytest.approx(jp_ref, rel=1e-12)
    assert RotorCore(d, speed_source="torque").polar_inertia == polar_inertia(d)


@pytest.mark.parametrize("n_modes", [None, 8])
def test_constant_torque_gives_the_closed_form_speed(turbo, n_modes):
    w0, tt, tc, h, n = 5000.0, 0.35, 0.1, 1e-5, 2000
    core = RotorCore(turbo, n_modes=n_modes, speed_source="torque", start_speed=w0)
    jp = core.polar_inertia
    core.set_torques(turbine=tt, compressor=tc)
    zeros = np.zeros((core.n_stations, 2))
    zz = np.zeros((core.n_stations, 2, 2))
    om, ph = [], []
    for _ in range(n):
        core.step(core.time, h, zeros, zz, zz)
        om.append(core.omega)
        ph.append(core.phi)
    t = h * np.arange(1, n + 1)
    a = (tt - tc) / jp
    roundoff = 2 * n * np.finfo(float).eps  # n additions, each rounded
    np.testing.assert_allclose(om, w0 + a * t, rtol=roundoff, atol=0)
    np.testing.assert_allclose(ph, w0 * t + 0.5 * a * t ** 2, rtol=roundoff, atol=0)
    assert core.bearing_friction_torque() == 0.0
    assert np.max(np.abs(core.probe_displacements())) > 0  # the unbalance moves the rotor meanwhile


def test_torque_mode_equals_omega_in_and_profile_modes(turbo):
    h, n, w0, tnet = 1e-5, 400, 3000.0, 0.5
    inp = RotorCore(turbo, n_modes=8, speed_source="omega_in")
    assert inp.speed_source == "input"
    a = tnet / RotorCore(turbo, n_modes=8, speed_source="torque").polar_inertia
    prof = RotorCore(turbo, n_modes=8, profile=RunUpProfile(w0, w0 + a * 1.0, 1.0, 0.0))
    bt = np.array([-0.02, -0.03])
    # a torque core, and an input core fed its speeds step by step
    tq = RotorCore(turbo, n_modes=8, speed_source="torque", start_speed=w0)
    tq.set_torques(turbine=tnet + 0.05, compressor=0.0, bearings=bt)
    inp.omega, inp._speed_set = w0, True  # as after a first omega_in of w0 (it only sets the speed)
    for _ in range(n):
        tq.step(tq.time, h, *_film_inputs(tq))
        inp.step(inp.time, h, *_film_inputs(inp), omega_in=tq.omega)
        prof.step(prof.time, h, *_film_inputs(prof))
        assert inp.omega == tq.omega and inp.phi == tq.phi
        np.testing.assert_array_equal(inp.q, tq.q)
        np.testing.assert_array_equal(inp.v, tq.v)
    assert tq.omega == pytest.approx(w0 + a * n * h, rel=1e-14)
    np.testing.assert_allclose(prof.q, tq.q, rtol=0, atol=1e-9 * np.max(np.abs(tq.q)))
    assert tq.bearing_friction_torque() == pytest.approx(0.05, rel=1e-15)
    assert tq.bearing_friction_power() == pytest.approx(0.05 * tq.omega, rel=1e-15)


def test_torque_errors_and_state(turbo):
    core = RotorCore(turbo, n_modes=8, speed_source="torque", start_speed=100.0)
    with pytest.raises(ValueError, match="turbine torque must be a finite torque"):
        core.set_torques(turbine=math.nan)
    with pytest.raises(ValueError, match="expected 2 bearing torques"):
        core.set_torques(bearings=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="bearing torque of station turbine_bearing must be finite"):
        core.set_torques(bearings=[0.0, math.inf])
    F, dx, dv = _film_inputs(core)
    with pytest.raises(ValueError, match="omega_in is only used"):
        core.step(0.0, 1e-5, F, dx, dv, omega_in=3.0)
    with pytest.raises(ValueError, match="speed_source must be one of"):
        RotorCore(turbo, speed_source="engine")
    with pytest.raises(ValueError, match="start_speed must be a finite speed"):
        RotorCore(turbo, speed_source="torque", start_speed=math.nan)
    light = dataclasses.replace(load_rotor_text(HOLLOW.replace("rho = 7850.0", "rho = 0.0")
                                                .replace("Ip = 2.0e-4", "Ip = 0.0")))
    with pytest.raises(ValueError, match="polar inertia > 0"):
        RotorCore(light, speed_source="torque")
    core.set_torques(1.0, 0.2, [-0.1, -0.05])
    core.step(0.0, 1e-5, F, dx, dv)
    s = pickle.loads(pickle.dumps(core.get_state()))
    core.step(core.time, 1e-5, F, dx, dv)
    a = (core.omega, core.q.copy())
    core.set_torques(0.0, 0.0)
    core.set_state(s)
    assert core.bearing_friction_torque() == pytest.approx(0.15)
    core.step(core.time, 1e-5, F, dx, dv)
    assert core.omega == a[0]
    np.testing.assert_array_equal(core.q, a[1])

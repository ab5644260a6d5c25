"""Stability map (orchestrator.analysis.stability_map) against closed forms:

* a Laval (Jeffcott) rotor on isotropic linear springs and dampers, with and without a ring
  mass between two films: the eigenvalues are the roots of the characteristic polynomials of
  its symmetric and antisymmetric motions, written out here;
* a rigid rotor in two plain short bearings: the classic oil-whirl threshold from the linear
  coefficients (Lund's equivalent stiffness and whirl ratio), with the Ocvirk coefficients of
  test_frb_equilibrium and the Sommerfeld load relation, solved here by root finding;
* the floating ring bearing rotor: unstable modes whirl at the film whirl frequencies
  0.5 (omega_J + omega_R) and 0.5 omega_R; the CLI writes JSON and plots.
"""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import polynomial as P
from scipy.optimize import brentq

from fmu_rotor.modal import linear_model
from fmu_rotor.rotor_file import load_rotor_file, load_rotor_text
from orchestrator.analysis.stability_map import (LinearBearing, stability_map, static_journal_loads,
                                     system_modes)
from test_frb_equilibrium import short_bearing_reference

ROOT = Path(__file__).resolve().parents[1]
LAVAL = ROOT / "examples" / "laval_rotor.toml"
G = 9.80665


def _pos_roots(coeffs_low_first):
    r = np.roots(coeffs_low_first[::-1])
    return np.sort_complex(r[r.imag > 1e-6 * np.abs(r).max()])


def _match(lam_code, lam_ref, rtol=1e-7):
    lam_code = lam_code[lam_code.imag > 1e-6 * np.abs(lam_code).max()]
    for lr in lam_ref:
        d = np.abs(lam_code - lr).min()
        assert d < rtol * abs(lr), (lr, lam_code)
        # every root appears twice (x and y motion of the isotropic rotor)
        assert np.sum(np.abs(lam_code - lr) < 1e-5 * abs(lr)) == 2


def test_laval_rotor_on_isotropic_springs_matches_characteristic_polynomials():
    d = load_rotor_file(LAVAL)
    model = linear_model(d)
    m, mj, ks = d.disks[0].mass, d.point_masses[0].mass, 3.0e6   # shaft: 48 E I / L^3 (file)
    k, c = 2.0e6, 150.0
    b = LinearBearing(k * np.eye(2), c * np.eye(2))
    lam, _ = system_modes(model, 1000.0, [b, b])
    # symmetric: disk q1, both journals q2:  [m s^2 + ks, -ks; -ks, 2 mj s^2 + 2 c s + 2 k + ks]
    a11 = [ks, 0.0, m]
    a22 = [2 * k + ks, 2 * c, 2 * mj]
    sym = P.polysub(P.polymul(a11, a22), [ks * ks])
    # antisymmetric: the disk (no tilt inertia) stands, the journals swing: mj s^2 + c s + k
    anti = [k, c, mj]
    ref = np.concatenate([_pos_roots(np.array(sym)), _pos_roots(np.array(anti))])
    _match(lam, ref)
    assert np.all(lam.real < 0)


def test_ring_mass_between_two_films_matches_characteristic_polynomials():
    d = load_rotor_file(LAVAL)
    model = linear_model(d)
    m, mj, ks, mr = d.disks[0].mass, d.point_masses[0].mass, 3.0e6, 0.002
    ki, ci, ko, co = 8.0e6, 300.0, 1.5e6, 120.0
    b = LinearBearing(ki * np.eye(2), ci * np.eye(2), mr, ko * np.eye(2), co * np.eye(2))
    lam, modes = system_modes(model, 500.0, [b, b])
    zi = [ki, ci]
    # symmetric (disk, journal pair, ring pair) is a chain: det of a tridiagonal matrix
    a11 = [ks, 0.0, m]
    a22 = P.polyadd([ks, 0.0, 2 * mj], P.polymul([2.0], zi))
    a23 = P.polymul([-2.0], zi)
    a33 = P.polyadd([2 * ki + 2 * ko, 2 * ci + 2 * co, 2 * mr], [0.0])
    det_sym = P.polysub(P.polymul(a11, P.polysub(P.polymul(a22, a33), P.polymul(a23, a23))),
                        P.polymul([ks * ks], a33))
    # antisymmetric: journal on the inner film, ring on both films
    b11 = P.polyadd([0.0, 0.0, mj], zi)
    b22 = [ki + ko, ci + co, mr]
    det_anti = P.polysub(P.polymul(b11, b22), P.polymul(zi, zi))
    ref = np.concatenate([_pos_roots(np.array(det_sym)), _pos_roots(np.array(det_anti))])
    _match(lam, ref)
    assert all(md.ring_share > 0 for md in modes)


RIGID_ROTOR = """
title = "rigid rotor in two plain bearings"
[materials.rigid]
E = 2.0e14
G = inf
rho = 0.0
[shaft]
nodes = [0.0, 0.05]
outer_diameter = 0.02
material = "rigid"
[[point_mass]]
node = 0
mass = 1.0
[[point_mass]]
node = 1
mass = 1.0
[[bearing]]
name = "a"
node = 0
[[bearing]]
name = "b"
node = 1
"""


def _lund_threshold(params):
    """Oil-whirl threshold [rad/s] of a rigid rotor (mass m per bearing, load W = m g) in short
    bearings: m C w^2 / W = k_eq / gamma^2 (Lund), with eps(w) from the Sommerfeld relation."""
    from fmu_bearing.bearing_params import PARAMETER_DEFAULTS

    p = dict(PARAMETER_DEFAULTS, **params)
    R, L, C, eta = 0.5 * p["inner.D"], p["inner.B"], p["inner.C"], p["inner.eta"]
    m = 1.0
    W = m * G

    def eps_of(w):
        return brentq(lambda e: short_bearing_reference(e, w, eta, R, L, C)[0] - W, 1e-9, 0.999)

    def residual(w):
        e = eps_of(w)
        _, att, Kp, Cp = short_bearing_reference(e, w, eta, R, L, C)
        # line of centres at the attitude angle from the load (-y) in the sense of rotation
        ang = -0.5 * math.pi + math.radians(att)
        Rm = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        k = Rm @ Kp @ Rm.T * C / W
        c = Rm @ Cp @ Rm.T * C * w / W
        k_eq = (k[0, 0] * c[1, 1] + k[1, 1] * c[0, 0] - k[0, 1] * c[1, 0] - k[1, 0] * c[0, 1]) \
            / (c[0, 0] + c[1, 1])
        g2 = ((k[0, 0] - k_eq) * (k[1, 1] - k_eq) - k[0, 1] * k[1, 0]) / (c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0])
        return m * C * w * w / W - k_eq / g2, g2

    # below ~200 rad/s eps > 0.756 and gamma^2 < 0: stable for any mass; bracket above that
    w_th = brentq(lambda w: residual(w)[0], 500.0, 20000.0, xtol=1e-6)
    return w_th, math.sqrt(residual(w_th)[1]), eps_of


def test_rigid_rotor_oil_whirl_threshold_matches_lund_closed_form():
    params = {"ring.fixed": True, "film_model": "short", "contact.eps": 0.99}
    w_ref, whirl_ratio, eps_of = _lund_threshold(params)
    d = load_rotor_text(RIGID_ROTOR)
    loads = static_journal_loads(d, G)
    assert np.allclose(loads, [[0.0, -G], [0.0, -G]], rtol=1e-9, atol=1e-12)
    speeds = np.linspace(0.53 * w_ref, 1.61 * w_ref, 5)      # no grid point at the threshold
    smap = stability_map(d, {"a": params, "b": params}, speeds, gravity=G, n_modes=4)
    assert not smap.unstable_from_start and smap.threshold is not None
    # stated tolerance: 0.5 % (finite differences, shaft not perfectly rigid, root tolerance)
    assert smap.threshold == pytest.approx(w_ref, rel=5e-3)
    # the whirl at the threshold is forward at Lund's whirl ratio gamma (about 0.5), and the
    # equilibrium is below the short bearing's eps = 0.756 limit of unconditional stability
    assert smap.threshold_mode.whirl == "forward"
    assert smap.threshold_mode.whirl_ratio == pytest.approx(whirl_ratio, rel=5e-3)
    assert eps_of(w_ref) < 0.756
    ld = smap.log_dec(4)
    assert np.nanmin(ld[speeds < w_ref]) > 0 and np.nanmin(ld[speeds > w_ref]) < 0


@pytest.mark.slow
def test_floating_ring_whirl_frequencies_and_cli(tmp_path):
    """At 160 000 rpm the default turbocharger's unstable modes whirl near the film whirl
    frequencies: inner 0.5 (omega_J + omega_R), outer 0.5 omega_R (within 25 %, the
    rotor and ring dynamics pull them); the CLI writes JSON and the plot."""
    from orchestrator.cli.main import main

    out = tmp_path / "stab"
    w = 160000 * math.pi / 30
    code = main(["stability", "--speeds", f"{0.5 * w},{w}", "--out", str(out)])
    assert code == 0
    doc = json.loads((out / "stability.json").read_text())
    assert (out / "stability_map.png").stat().st_size > 10000
    pt = doc["points"][-1]
    lam = pt["bearings"]["turbine_bearing"]["equilibrium"]["ring_speed_ratio"]
    unstable = [m for m in pt["modes"] if m["log_dec"] < 0]
    assert unstable
    for md in unstable:
        r = md["whirl_ratio"]
        assert md["whirl"] == "forward"
        assert (abs(r / (0.5 * (1 + lam)) - 1) < 0.25) or (abs(r / (0.5 * lam) - 1) < 0.25), r
    assert any(abs(m["whirl_ratio"] / (0.5 * lam) - 1) < 0.25 for m in unstable)
    # growth along the system's run-up (0 -> 200 000 rpm in 2 s): e-folds per speed, rising
    # where the least stable eigenvalue has a positive real part
    assert doc["runup_acceleration_rad_s2"] == pytest.approx(20943.951 / 2.0)
    n_ef = doc["runup_growth_efolds"]
    assert len(n_ef) == 2 and n_ef[0] == 0.0
    sig = [p["max_real_part_1_s"] for p in doc["points"]]
    assert n_ef[1] == pytest.approx(0.5 * (sig[0] + sig[1]) * 0.5 * w / doc["runup_acceleration_rad_s2"])
    # bad input is a clear error with exit code 2
    assert main(["stability", "--speeds", "0,100", "--out", str(out)]) == 2
    assert main(["stability", "--speeds", "10:5:3", "--out", str(out)]) == 2


def test_bad_inputs():
    d = load_rotor_file(LAVAL)
    with pytest.raises(ValueError, match="missing"):
        stability_map(d, {"left_bearing": {}}, [1000.0])
    with pytest.raises(ValueError, match="rise"):
        stability_map(d, {"left_bearing": {}, "right_bearing": {}}, [2000.0, 1000.0])
    with pytest.raises(ValueError, match="gravity"):
        static_journal_loads(d, -1.0)


def _pencil(t, z, order):
    """Continuous-time eigenvalues of the sampled complex signal z(t) (matrix pencil)."""
    n = len(z)
    L = n // 2
    Y = np.array([z[i:i + L + 1] for i in range(n - L)])
    _, _, vh = np.linalg.svd(Y, full_matrices=False)
    V = vh.conj().T[:, :order]
    zs = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    lam = np.log(zs) / (t[1] - t[0])
    return lam.real - 1j * lam.imag          # the pencil of this Hankel layout is conjugated


@pytest.mark.slow
@pytest.mark.parametrize("case", ["plain_short", "floating_ring"])
def test_eigenvalue_matches_nonlinear_time_integration(case):
    """Above the threshold a small perturbation of the equilibrium grows at the least stable
    eigenvalue of the map: integrate the bearing core's nonlinear film forces in time (rigid
    rotor, one bearing per journal, spins held as in the linearization) and fit the growth
    and whirl frequency of the journal orbit."""
    from scipy.integrate import solve_ivp

    from fmu_bearing.static.equilibrium import FilmModel, bearing_equilibrium

    if case == "plain_short":
        params, m, w = {"ring.fixed": True, "film_model": "short", "contact.eps": 0.99}, 1.0, 4136.5
    else:
        params, m, w = {}, 0.1, 5000.0
    d = load_rotor_text(RIGID_ROTOR.replace("mass = 1.0", f"mass = {m}"))
    smap = stability_map(d, {"a": params, "b": params}, [w], gravity=G, n_modes=8)
    lam = max((md.eigenvalue for md in smap.points[0].modes), key=lambda v: v.real)
    assert lam.real > 0
    fm = FilmModel(dict(params, gravity=G))
    load = np.array([0.0, -m * G])
    eq = bearing_equilibrium(fm, w, load, ring_gravity=(0.0, -G))
    C = fm.p["inner.C"]
    if case == "plain_short":
        def rhs(t, s):
            f = fm.inner_force(s[0:2], s[2:4], w, 0.0)
            return [s[2], s[3], (f[0] + load[0]) / m, (f[1] + load[1]) / m]
        s0 = [eq.journal[0] + 1e-4 * C, eq.journal[1], 0.0, 0.0]
        method, order = "DOP853", 2
    else:
        mr = fm.m_ring

        def rhs(t, s):
            fi, fo, _ = fm.evaluate(s[0:2], s[2:4], w, s[4:6], s[6:8], eq.omega_ring)
            return [s[2], s[3], (fi[0] + load[0]) / m, (fi[1] + load[1]) / m,
                    s[6], s[7], (fo[0] - fi[0]) / mr, (fo[1] - fi[1]) / mr - G]
        s0 = [eq.journal[0] + 1e-4 * C, eq.journal[1], 0.0, 0.0, eq.ring[0], eq.ring[1], 0.0, 0.0]
        method, order = "Radau", 4
    T = 4.5 / lam.real
    sol = solve_ivp(rhs, (0.0, T), s0, method=method, rtol=1e-6 if method == "Radau" else 1e-10,
                    atol=1e-14, dense_output=True)
    assert sol.status == 0
    t = np.linspace(0.3 * T, T, 600)
    s = sol.sol(t)
    dev = (s[0] - eq.journal[0]) + 1j * (s[1] - eq.journal[1])
    assert np.abs(dev).max() < 0.02 * C                    # still a small perturbation
    fit = _pencil(t, dev, order)
    best = fit[np.argmin(np.abs(fit - lam))]
    assert best.real == pytest.approx(lam.real, rel=0.01)
    assert best.imag == pytest.approx(lam.imag, rel=0.002)

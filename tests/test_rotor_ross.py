"""Cross-check against ROSS (ross-rotordynamics, in the test extra; missing ROSS fails).

The default turbocharger geometry (stepped shaft, two overhung wheels, thrust
collar mass) on undamped linear isotropic bearings, without structural damping.
ROSS uses 6 DOF per node; its axial and torsional modes are removed by the share
of kinetic energy in x, y and the two tilts.  First six lateral modes at rest
and at 30 000 rad/s, frequency within 1 % and whirl direction at speed.

Also end to end: the steady unbalance orbit of the Newmark time integration
(bearings supplied only through their linearization) against ROSS's
frequency-domain unbalance response of the damped rotor.
"""
import dataclasses
import warnings

import numpy as np
import pytest

from fmu_rotor.modal import modal_analysis
from fmu_rotor.rotor_core import RotorCore
from fmu_rotor.speed import RunUpProfile
from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, Damping, load_rotor_file

pytestmark = pytest.mark.slow  # every test here takes more than 5 s

HIGH_SPEED = 30000.0  # rad/s
N_COMPARE = 6


def _definition():
    d = load_rotor_file(DEFAULT_ROTOR_FILE)
    bearings = tuple(dataclasses.replace(b, cxx=0.0, cyy=0.0) for b in d.bearings)
    return dataclasses.replace(d, bearings=bearings, damping=Damping())


def _ross_rotor(d):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import ross as rs  # noqa: PLC0415 - slow import, once per module
    sh = d.shaft
    mats = {name: rs.Material(name=f"frb_{name}", rho=m.rho, E=m.E, G_s=m.G) for name, m in d.materials.items()}
    shaft = [
        rs.ShaftElement(L=sh.nodes[i + 1] - sh.nodes[i], idl=sh.inner_diameter[i], odl=sh.outer_diameter[i],
                        material=mats[sh.material[i]], shear_effects=True, rotary_inertia=True,
                        gyroscopic=True, shear_method_calc="cowper")
        for i in range(sh.n_elements)
    ]
    disks = [rs.DiskElement(n=x.node, m=x.mass, Id=x.Id, Ip=x.Ip) for x in d.disks]
    # a point mass acts on x and y only: a disk without rotary inertia
    disks += [rs.DiskElement(n=p.node, m=p.mass, Id=0.0, Ip=0.0) for p in d.point_masses]
    brgs = [rs.BearingElement(n=b.node, kxx=b.kxx, kyy=b.kyy, cxx=b.cxx, cyy=b.cyy) for b in d.bearings]
    return rs.Rotor(shaft, disks, brgs)


def _ross_lateral(rotor, speed):
    modal = rotor.run_modal(speed, num_modes=4 * 40, sparse=False)  # keeps num_modes // 2
    M = rotor.M()
    nd = M.shape[0]
    lateral = np.zeros(nd, dtype=bool)
    for k in range(nd // 6):  # ROSS node DOFs: x, y, z, alpha, beta, theta
        lateral[[6 * k, 6 * k + 1, 6 * k + 3, 6 * k + 4]] = True
    nm = len(modal.wd)
    vec = modal.evectors[:nd, :nm]
    share = np.empty(nm)
    for j in range(nm):
        e = np.real(np.conj(vec[:, j]) * (M @ vec[:, j]))
        share[j] = e[lateral].sum() / e.sum()
    keep = share > 0.5
    freq = np.asarray(modal.wd)[keep] / (2 * np.pi)
    whirl = [w.lower() for w, k in zip(modal.whirl_direction(), keep) if k]
    return freq, whirl, share


UNB_SPEED = 20000.0  # rad/s


@pytest.fixture(scope="module")
def ross_results():
    d = _definition()
    rotor = _ross_rotor(d)
    results = {s: _ross_lateral(rotor, s) for s in (0.0, HIGH_SPEED)}
    # damped bearings (file values, 200 N s/m), no structural damping, both unbalances of the file
    d_unb = dataclasses.replace(load_rotor_file(DEFAULT_ROTOR_FILE), damping=Damping())
    rotor_unb = _ross_rotor(d_unb)
    unb = d_unb.unbalances
    forced = rotor_unb.run_unbalance_response([u.node for u in unb], [u.me_kg_m for u in unb],
                                              [u.phase_rad for u in unb], np.array([UNB_SPEED]))
    results["unbalance"] = (d_unb, np.asarray(forced.forced_resp)[:, 0])
    return d, results


def test_ross_filter_is_clean(ross_results):
    _, res = ross_results
    for freq, whirl, share in (res[0.0], res[HIGH_SPEED]):
        assert len(freq) >= N_COMPARE
        # lateral and axial/torsional modes are cleanly separated
        assert np.all((share > 0.99) | (share < 0.01))


def test_ross_at_rest(ross_results):
    d, res = ross_results
    ross_f, _, _ = res[0.0]
    ours = np.array([m.frequency_hz for m in modal_analysis(d, 0.0, N_COMPARE)])
    np.testing.assert_allclose(ours, ross_f[:N_COMPARE], rtol=0.01)


def test_ross_at_speed_with_whirl(ross_results):
    d, res = ross_results
    ross_f, ross_w, _ = res[HIGH_SPEED]
    modes = modal_analysis(d, HIGH_SPEED, N_COMPARE)
    ours = np.array([m.frequency_hz for m in modes])
    np.testing.assert_allclose(ours, ross_f[:N_COMPARE], rtol=0.01)
    assert [m.whirl for m in modes] == ross_w[:N_COMPARE]
    # the gyroscopic split is real: both forward and backward modes are compared
    assert {"forward", "backward"} <= set(ross_w[:N_COMPARE])
    # and large compared with the tolerance
    at_rest = res[0.0][0][:N_COMPARE]
    assert np.max(np.abs(ours / at_rest - 1)) > 0.1


def test_time_integration_unbalance_orbit_matches_ross(ross_results):
    _, res = ross_results
    d, resp = res["unbalance"]
    core = RotorCore(d, n_modes=24, profile=RunUpProfile(UNB_SPEED, UNB_SPEED, 0.0))
    b = d.bearings[0]
    k, c = b.kxx, b.cxx
    dFdx = np.zeros((2, 2, 2))
    dFdv = np.zeros((2, 2, 2))
    dFdx[:, 0, 0] = dFdx[:, 1, 1] = -k
    dFdv[:, 0, 0] = dFdv[:, 1, 1] = -c
    h = 5e-6  # trapezoidal frequency warping (h W)^2/12 ~ 0.1 %
    n_steps = int(round(0.08 / h))  # slowest mode (log dec ~0.25 at ~430 Hz) decays by ~e^-8
    zs, phis = [], []
    for i in range(n_steps):
        sm = core.station_motion()
        core.step(core.time, h, -k * sm[:, :2] - c * sm[:, 2:], dFdx, dFdv)
        if i >= n_steps - 400:
            p = core.probe_displacements()[0]
            st = core.station_motion()[1]
            zs.append([p[0] + 1j * p[1], st[0] + 1j * st[1]])
            phis.append(core.phi)
    zs = np.array(zs)
    phis = np.array(phis)
    # ROSS: x = Re(X e^{i W t}) per DOF, 6 DOF per node; forward orbit => x + i y = X e^{i W t}
    nose = d.probes[0].node
    tb = d.bearings[1].node
    for col, node in ((0, nose), (1, tb)):
        X, Y = resp[6 * node], resp[6 * node + 1]
        assert abs(Y + 1j * X) < 1e-6 * abs(X)  # ROSS orbit is circular forward
        Z = np.mean(zs[:, col] * np.exp(-1j * phis))  # our complex amplitude locked to phi
        assert abs(Z) == pytest.approx(abs(X), rel=5e-3)
        assert abs(np.angle(Z / X)) < 5e-3  # same phase convention for the unbalance

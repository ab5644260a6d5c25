"""The shaft coupling core (fmu_bearing/shaft_coupling.py: coupling_point = "shaft") on its own:
force balance at rest, second-order convergence of its sub-steps, a failed step that keeps
nothing, parameters checked by name. The coupled accuracy against the monolithic reference,
with an independent rotor FMU and third-party masters, is tests/test_third_party_rotor.py."""
from __future__ import annotations

import math

import numpy as np
import pytest

from fmu_bearing.bearing_core import BearingError
from fmu_bearing.shaft_coupling import SHAFT_OUTPUT_NAMES, ShaftCoupledBearing

P = {"coupling_point": "shaft", "shaft.journal_m": 0.8e-3, "shaft.k": 1.5e6, "gravity": 9.81}
W = 2000.0


def _run(params, n, h, path):
    b = ShaftCoupledBearing(dict(P, **params))
    b.reset(0.0, path(0.0), W)
    for k in range(n):
        b.step(k * h, h, path(k * h), W)
    return b


def _orbit(t, r=3e-6, f=700.0):
    w = 2 * math.pi * f
    return np.array([r * math.sin(w * t), -2e-6 + r * math.cos(w * t), r * w * math.cos(w * t), -r * w * math.sin(w * t)])


def test_at_rest_the_force_on_the_host_point_balances_film_and_weight():
    """P held still, shaft turning (a plain film: ring fixed, which settles in milliseconds):
    the journal settles; then the stub carries the film force and the journal's weight,
    F_P = F_film - m g e_y (momentum of the journal at rest)."""
    b = _run({"shaft.journal_m": 0.05, "ring.fixed": True}, 4000, 1e-5, lambda t: np.zeros(4))
    f_p = b.shaft_outputs()[0:2]
    f_film = np.array([b.core.output("journal.Fx"), b.core.output("journal.Fy")])
    weight = 0.05 * P["gravity"]
    assert np.linalg.norm(b.xj[2:4]) < 1e-6  # at rest (m/s)
    assert f_p[0] == pytest.approx(f_film[0], abs=1e-4 * weight)
    assert f_p[1] == pytest.approx(f_film[1] - weight, abs=1e-4 * weight)
    assert abs(f_film[0]) > 0.3 * weight  # attitude angle: the film pushes sideways too
    # and the journal sits where the stub's deflection says: k (x_P - x_J) = -F_P
    assert -P["shaft.k"] * b.xj[1] == pytest.approx(-f_p[1], rel=2e-4)  # (F_P: mean over the next step)
    assert b.core.output("inner.eps") > 0.01  # the film carries load: not a trivial balance


def test_substeps_converge_at_second_order():
    """One host step cut into finer sub-steps: the journal path converges like h^2."""
    h_macro, n = 4e-5, 50
    ends = {}
    for sub in (2e-5, 1e-5, 5e-6, 2.5e-6):
        b = _run({"shaft.substep": sub}, n, h_macro, _orbit)
        ends[sub] = np.concatenate([b.xj, b.shaft_outputs()[0:2] * 1e-6])
    d1 = np.linalg.norm(ends[2e-5] - ends[2.5e-6])
    d2 = np.linalg.norm(ends[1e-5] - ends[2.5e-6])
    d3 = np.linalg.norm(ends[5e-6] - ends[2.5e-6])
    # differences to the finest run: second order gives d1 : d2 : d3 = 21 : 5 : 1 (measured
    # 8.6e-6 : 1.1e-6 : 4.2e-7); first order would give 7 : 3 : 1
    assert d1 > 0 and d2 < d1 / 4 and d3 < d1 / 12, (d1, d2, d3)


def test_a_failed_step_keeps_nothing_and_names_the_input():
    b = _run({}, 20, 1e-5, _orbit)
    before = b.get_state()
    with pytest.raises(BearingError, match=r"input_eps_limit = 1.5: the host.s point \(inputs shaft.x, shaft.y\)"):
        b.step(20e-5, 1e-5, [0.05, 0.0, 0.0, 0.0], W)  # a host that has diverged
    after = b.get_state()
    assert after[6] == before[6] and np.array_equal(after[1], before[1])
    b.step(20e-5, 1e-5, _orbit(20e-5), W)  # and it goes on from where it was
    with pytest.raises(BearingError, match="shaft input"):
        b.step(21e-5, 1e-5, [math.nan, 0, 0, 0], W)


def test_state_round_trip_is_bitwise():
    b = _run({"shaft.host_mass": 0.05}, 30, 2e-5, _orbit)
    s = b.get_state()
    for k in range(30, 40):
        b.step(k * 2e-5, 2e-5, _orbit(k * 2e-5), W)
    ref = b.shaft_outputs()
    b.set_state(s)
    for k in range(30, 40):
        b.step(k * 2e-5, 2e-5, _orbit(k * 2e-5), W)
    assert np.array_equal(b.shaft_outputs(), ref)
    assert len(ref) == len(SHAFT_OUTPUT_NAMES)


@pytest.mark.parametrize("name,value,match", [
    ("shaft.k", 0.0, "shaft.k must be > 0"), ("shaft.journal_m", -1.0, "shaft.journal_m must be > 0"),
    ("shaft.host_mass", -1.0, "shaft.host_mass must be >= 0"), ("shaft.force_over", "later", "shaft.force_over"),
    ("coupling_point", "disc", "coupling_point must be one of"), ("input_eps_limit", 0.9, "input_eps_limit must be > 1")])
def test_bad_parameters_are_named(name, value, match):
    with pytest.raises(BearingError, match=match):
        ShaftCoupledBearing(dict(P, **{name: value}))

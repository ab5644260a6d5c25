"""The key check of the master: the co-simulation against the monolithic reference.

Systems: [Schweizer] App. C.2.1 Laval rotor (examples/laval_rotor.toml: m = 0.1 kg, c_shaft =
3000 N/mm, 5 g journals) in two full-floating ring bearings with finite-length films
(the product default), at a fixed 1500 Hz for 20 ms from rest (journal centred, ring at rest):
the drop into the films, the ring spin-up and the synchronous unbalance orbit; and the default
turbocharger ([Bin] bearings, Craig-Bampton rotor) at 20 000 rad/s for 10 ms.  Master: the
system file defaults (Gauss-Seidel, rotor first, linear-implicit, no extrapolation), which give
the bearings ``linearization = "step"``.

Error measure (``orchestrator.reference.monolithic.orbit_rms_error``): over all output times (every 40 us)

    e(H) = sqrt( sum_s mean_t |r_s,cosim(t) - r_s,ref(t)|^2 ) / sqrt( sum_s mean_t |r_s,ref(t)|^2 )

with ``r_s = (x, y)`` of the journal centre at both bearing stations, the reference integrated
with Radau at rtol = atol = 1e-8 (its own error is ~1e-6, see test_reference_core).

Expected order: 2.  Within a macro step the rotor (trapezoidal) sees the bearing force as
F + drift + Z du, where the bearing's step linearization Z and drift carry the ring's
linearized dynamics over the step (docs/bearing_model.md), so the coupling is a linearly
implicit trapezoidal step of the whole system.  The rotor takes its Newmark sub-steps of at most
``max_substep`` within the macro step (default 2.5 us); the convergence runs refine it with the
macro step (max_substep = H/4, the default at H = 10 us); the bearings add the last step's
residual of the linear force model to the drift (drift_residual, default).  Measured (20 ms,
1500 Hz): e = 0.38 %, 0.090 %, 0.024 %, 0.0062 % at H = 20, 10, 5, 2.5 us (orders 2.09, 1.90,
1.96); without the residual 0.62, 0.16, 0.043, 0.012 %; without it and with one rotor step per
macro step 1.69, 0.43, 0.12, 0.031 %.  With the ring held inside the step (``linearization = "ring_held"``, the previous
coupling) the error is first order and about 25 times larger at 10 us.
"""
from __future__ import annotations

import math

import pytest

from fmu_rotor.newmark import DEFAULT_MAX_SUBSTEP
from orchestrator.cosim.master import run_system
from orchestrator.reference.monolithic import orbit_rms_error, run_reference
from orchestrator.cosim.results import load_results, read_info
from orchestrator.cosim.system_file import load_system_file, load_system_text

from test_reference_systems import ROOT, laval_frb_text

STATIONS = ("left_bearing", "right_bearing")
H_DEFAULT = 1e-5
SPEED_HZ = 1500.0


@pytest.fixture(scope="module")
def laval_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("cosim_vs_ref")
    def text_for(h):  # the rotor's sub-step refined with the macro step (the default at 10 us)
        return laval_frb_text(stop_time=0.02, macro_step=H_DEFAULT, output_interval=4e-5,
                              speed_hz=SPEED_HZ, rotor={"max_substep": h / 4},
                              channels=("rotor.*.x", "rotor.*.y", "lb.ring.omega", "rb.inner.eps"))
    text = text_for(H_DEFAULT)
    d = load_system_text(text)
    assert d.simulation.macro_step == H_DEFAULT and d.master.algorithm == "gauss-seidel"
    assert d.components["rotor"].parameters["max_substep"] == DEFAULT_MAX_SUBSTEP
    ref_summary = run_reference(d, base / "ref")
    assert ref_summary.status == "completed", ref_summary.message
    ref = load_results(base / "ref")
    errors = {}
    for k, h in enumerate((H_DEFAULT, H_DEFAULT / 2, H_DEFAULT / 4)):
        s = run_system(load_system_text(text_for(h)), base / f"cosim{k}", macro_step=h,
                       progress=False)
        assert s.status == "completed", s.message
        co = load_results(base / f"cosim{k}")
        assert co.shape == ref.shape
        errors[h] = orbit_rms_error(ref, co, STATIONS)
    assert read_info(base / "cosim0")["metadata"]["components"]["lb"]["parameters"]["linearization"] == "step"
    return ref, errors, text, base


@pytest.mark.slow
def test_cosimulation_within_2_percent_of_reference_at_default_macro_step(laval_runs):
    ref, errors, _text, _base = laval_runs
    # a real orbit: the journals leave the centre by several um
    r = math.sqrt(sum(float((ref[f"rotor.{s}.{c}"] ** 2).mean()) for s in STATIONS for c in "xy"))
    assert r > 1e-6
    assert errors[H_DEFAULT] < 0.02, errors  # measured 0.090 %


def test_cosimulation_error_falls_at_second_order(laval_runs):
    _ref, errors, _text, _base = laval_runs
    h = sorted(errors, reverse=True)
    orders = [math.log2(errors[a] / errors[b]) for a, b in zip(h, h[1:])]
    # measured 1.89 and 2.03
    assert errors[H_DEFAULT / 4] < errors[H_DEFAULT / 2] < errors[H_DEFAULT]
    assert all(1.6 < p < 2.6 for p in orders), (errors, orders)


def test_ring_held_linearization_is_the_first_order_coupling(laval_runs):
    """The contrast: the same system with the ring frozen inside the rotor's step (the bearing's
    ``linearization = "ring_held"``) is far less accurate, and halving H only halves its error."""
    ref, errors, text, base = laval_runs
    e = []
    for k, h in enumerate((H_DEFAULT, H_DEFAULT / 2)):
        d = load_system_text(text.replace('[components.rb.parameters]',
                                          '[components.rb.parameters]\nlinearization = "ring_held"')
                             .replace('[components.lb.parameters]',
                                      '[components.lb.parameters]\nlinearization = "ring_held"'))
        s = run_system(d, base / f"held{k}", macro_step=h, progress=False)
        assert s.status == "completed", s.message
        e.append(orbit_rms_error(ref, load_results(base / f"held{k}"), STATIONS))
    assert e[0] > 5 * errors[H_DEFAULT], (e, errors)  # measured 10.8 % against 0.090 %
    assert 0.7 < math.log2(e[0] / e[1]) < 1.4, e


@pytest.mark.slow
def test_default_turbocharger_within_2_percent_at_top_speed(tmp_path):
    """The product's main case at its top speed, 20 000 rad/s (191 000 rpm), 10 ms from rest
    at the default 10 us step: measured 0.066 % (0.30 % without the bearings' drift residual,
    0.78 % without it and the rotor's sub-steps; the ring-held coupling gave 16.6 %)."""
    path = ROOT / "examples" / "default_turbocharger.toml"
    text = path.read_text()
    w = 20000.0
    for old, new in (("speed.start_speed = 0.0 ", f"speed.start_speed = {w!r} "),
                     ("speed.end_speed = 20943.951", f"speed.end_speed = {w!r}"),
                     ("speed.ramp_time = 2.0", "speed.ramp_time = 0.0"),
                     ("stop_time = 2.0", "stop_time = 0.01"),
                     ("output_interval = 5.0e-5", "output_interval = 4.0e-5")):
        assert old in text, old
        text = text.replace(old, new)
    d = load_system_text(text, name=str(path), base_dir=path.parent)
    assert run_reference(d, tmp_path / "ref").status == "completed"
    s = run_system(d, tmp_path / "co", progress=False)
    assert s.status == "completed", s.message
    e = orbit_rms_error(load_results(tmp_path / "ref"), load_results(tmp_path / "co"),
                        ("compressor_bearing", "turbine_bearing"))
    assert e < 0.02, e


def test_reference_runs_the_shipped_laval_frb_example(tmp_path):
    """The example system file itself (finite films, [Schweizer] ring estimate) runs through
    the reference with its own channel selection (shortened to 2 ms)."""
    d = load_system_file(ROOT / "examples" / "laval_rotor_frb.toml")
    s = run_reference(d, tmp_path / "ex", stop_time=0.002)
    assert s.status == "completed", s.message
    res = load_results(tmp_path / "ex")
    assert res["time"][-1] == pytest.approx(0.002)
    assert "rotor.left_bearing.x" in res.dtype.names and "left.inner.eps" in res.dtype.names
    # run-up from rest: the speed channel follows the profile's ramp (0 -> 4000 Hz in 10 s)
    assert res["rotor.omega"][-1] == pytest.approx(2 * math.pi * 4000.0 * 0.002 / 10.0, rel=1e-9)


def test_plain_bearings_converge_at_second_order(tmp_path):
    """With ``ring.fixed`` the bearing is a plain film whose force depends only on the journal
    state (no drift, the step linearization is the film's own): second order as well."""
    def system(h):  # the rotor's sub-step refined with the macro step
        return load_system_text(laval_frb_text(
            stop_time=0.02, output_interval=4e-5, speed_hz=500.0, bearing={"ring.fixed": True},
            rotor={"max_substep": h / 4}, channels=("rotor.*.x", "rotor.*.y")))
    assert run_reference(system(1e-5), tmp_path / "ref").status == "completed"
    ref = load_results(tmp_path / "ref")
    errors = []
    for k, h in enumerate((2e-5, 1e-5, 5e-6)):
        assert run_system(system(h), tmp_path / f"co{k}", macro_step=h,
                          progress=False).status == "completed"
        errors.append(orbit_rms_error(ref, load_results(tmp_path / f"co{k}"), STATIONS))
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert errors[1] < 1e-3, errors  # measured 0.019 % at 10 us
    assert all(1.7 < p < 2.5 for p in orders), (errors, orders)

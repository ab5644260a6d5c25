"""The engine example (examples/engine/) on a short window, and Turbocharger.fmu with the speed from
the torque balance (speed_source = "torque").

* the engine-side FMU passes ``fmpy validate``;
* (a) engine_multirate.toml, 20 ms: the turbocharger speed ripple is at the 2nd engine order
  (100 Hz at 3000 rpm) with the amplitude of the closed form T_mean a / (J_p 2 pi f_2) of
  J_p dOmega/dt = T_mean a sin(2 pi f_2 t) (the bearing and compressor torques vary little over a
  period); the friction power is what the bearings' torques give;
* (b) engine_turbocharger_fmu.toml, 20 ms: agrees with (a) (speed within 0.01 rad/s, compressor
  nose orbit within 0.5 % RMS on the 0.5 ms rows; measured 3e-4 rad/s and 0.08 %);
* Turbocharger.fmu in torque mode under fmpy (a host we did not write): at host step h the torque
  balance closes, J_p (Omega_N - Omega_0) = sum h (T_t - T_c - bearing_friction.torque), to 1e-6;
  at host step 100 us it equals ``frb-cosim run`` of the same system (the three FMUs at 10 us,
  constant torques from the engine FMU) within 0.1 % orbit RMS.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("h5py")
fmpy = pytest.importorskip("fmpy")

from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file  # noqa: E402
from fmu_rotor.torque import polar_inertia  # noqa: E402
from orchestrator.cosim.master import run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import load_system_text  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "engine"
WINDOW = 0.02
J_P = polar_inertia(load_rotor_file(DEFAULT_ROTOR_FILE))

pytestmark = pytest.mark.slow  # the module fixture builds two FMUs (the Turbocharger's cores compile once)


@pytest.fixture(scope="module")
def example(env, tmp_path_factory):
    """The example's files and its two FMUs built with README.md's commands, in a temp folder."""
    d = tmp_path_factory.mktemp("engine_example")
    for f in list(EXAMPLE.glob("*.toml")) + [EXAMPLE / "engine_side.py"]:
        shutil.copy(f, d / f.name)
    (d / "build").mkdir()
    for cmd in ([sys.executable, "-m", "pythonfmu", "build", "-f", "engine_side.py", "-d", "build"],
                [sys.executable, "-m", "orchestrator.cli.main", "export-fmu", "turbocharger_torque.toml",
                 "--out", "build/Turbocharger.fmu"]):
        p = subprocess.run(cmd, cwd=d, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr[-3000:]
    return d


def _run(folder, name, out, text_edit=None, stop=WINDOW):
    text = (folder / name).read_text()
    if text_edit:
        text = text_edit(text)
    s = run_system(load_system_text(text, base_dir=folder), out, stop_time=stop, progress=False)
    assert s.status == "completed", s.message
    return load_results(out)


@pytest.fixture(scope="module")
def run_a(example, tmp_path_factory):
    return _run(example, "engine_multirate.toml", tmp_path_factory.mktemp("engine_a"))


def test_engine_fmu_validates(example):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(example / "build" / "EngineSideFmu.fmu")) == []


def test_multirate_speed_ripple_at_second_order(run_a):
    r = run_a
    t, w = r["time"], r["rotor.omega"]
    f2 = 2 * 3000.0 / 60.0
    assert np.allclose(r["engine.engine.order2_frequency"][1:], f2)
    # the ripple: fit w = c0 + c1 t + c2 t^2 + A sin + B cos at f2 over the run (the mean drift,
    # from the friction torque falling while the rings spin up, is slow)
    M = np.column_stack([np.ones_like(t), t, t * t, np.sin(2 * np.pi * f2 * t), np.cos(2 * np.pi * f2 * t)])
    c, *_ = np.linalg.lstsq(M, w, rcond=None)
    amp = np.hypot(c[3], c[4])
    closed = 0.02 * 0.3 / (J_P * 2 * np.pi * f2)   # 2.02 rad/s
    assert amp == pytest.approx(closed, rel=0.03)  # measured 2.002 (20 ms)
    # and it is the dominant line of the detrended speed: what is left after the fit is small
    resid = w - M @ c
    assert np.std(resid) < 0.1 * amp
    # the friction power is the bearings' braking torque times the speed
    tf = -(r["rotor.compressor_bearing.torque"] + r["rotor.turbine_bearing.torque"])
    assert np.all(tf[1:] > 0)
    np.testing.assert_allclose(r["rotor.bearing_friction.power"][1:], tf[1:] * w[1:], rtol=1e-12)
    # the housing moves vertically at f2 with the set amplitude (interpolated to the fast grid)
    assert np.max(np.abs(r["engine.compressor_bearing.y"])) == pytest.approx(2e-6, rel=1e-3)
    assert np.max(np.abs(r["compressor_bearing.housing.Fy"])) > 0


def test_turbocharger_fmu_system_agrees_with_multirate(example, run_a, tmp_path_factory):
    b = _run(example, "engine_turbocharger_fmu.toml", tmp_path_factory.mktemp("engine_b"))
    a = run_a
    np.testing.assert_allclose(b["time"], a["time"])
    assert np.max(np.abs(b["tc.omega"] - a["rotor.omega"])) < 0.01
    num = sum(np.sum((b[f"tc.compressor_nose.{c}"] - a[f"rotor.compressor_nose.{c}"]) ** 2) for c in "xy")
    den = sum(np.sum(a[f"rotor.compressor_nose.{c}"] ** 2) for c in "xy")
    assert np.sqrt(num / den) < 5e-3
    assert b["tc.bearing_friction.power"][1:].mean() == pytest.approx(
        a["rotor.bearing_friction.power"][1:].mean(), rel=1e-3)


def _simulate(fmu, stop, step, torques=(0.02, 0.0)):
    return fmpy.simulate_fmu(str(fmu), start_time=0.0, stop_time=stop, output_interval=step,
                             start_values={"turbine.torque": torques[0], "compressor.torque": torques[1]},
                             output=["omega", "bearing_friction.torque", "bearing_friction.power",
                                     "compressor_nose.x", "compressor_nose.y"])


def test_turbocharger_fmu_torque_balance_closes(example):
    h = 1e-5
    r = _simulate(example / "build" / "Turbocharger.fmu", 0.002, h, torques=(0.02, 0.005))
    w = r["omega"]
    assert w[0] == 10000.0
    # each host step is one sub-step: bearing_friction.torque is the torque that step held
    impulse = np.sum(h * (0.02 - 0.005 - r["bearing_friction.torque"][1:]))
    assert J_P * (w[-1] - w[0]) == pytest.approx(impulse, rel=1e-6)
    assert abs(J_P * (w[-1] - w[0])) > 1e-7          # the speed did change
    np.testing.assert_allclose(r["bearing_friction.power"], r["bearing_friction.torque"] * w, rtol=1e-12)


def test_turbocharger_fmu_equals_run_in_torque_mode(example, tmp_path_factory):
    """Constant torques (the engine FMU without pulsation, compressor law or vibration)."""
    def constant(text):
        for k, v in (('"turbine.pulsation" = 0.3', '"turbine.pulsation" = 0.0'),
                     ('"compressor.k" = 1.0e-10', '"compressor.k" = 0.0'),
                     ('"housing.amplitude" = 2.0e-6', '"housing.amplitude" = 0.0'),
                     ("macro_step = 5.0e-4                   # s, the engine model's step (50 system steps)\n", ""),
                     ("output_interval = 5.0e-4", "output_interval = 1.0e-4")):
            assert k in text
            text = text.replace(k, v)
        return text
    stop = 0.01
    ref = _run(example, "engine_multirate.toml", tmp_path_factory.mktemp("engine_const"), constant, stop)
    r = _simulate(example / "build" / "Turbocharger.fmu", stop, 1e-4)
    k = np.searchsorted(ref["time"], r["time"] - 1e-12)
    np.testing.assert_allclose(ref["time"][k], r["time"], atol=1e-12)
    num = sum(np.sum((r[f"compressor_nose.{c}"] - ref[f"rotor.compressor_nose.{c}"][k]) ** 2) for c in "xy")
    den = sum(np.sum(ref[f"rotor.compressor_nose.{c}"][k] ** 2) for c in "xy")
    assert np.sqrt(num / den) < 1e-3
    assert np.max(np.abs(r["omega"] - ref["rotor.omega"][k])) < 1e-6 * 10000.0


def _log(messages):
    return lambda *a: messages.append(a[-1].decode() if isinstance(a[-1], bytes) else str(a[-1]))


def test_engine_fmu_bad_parameter_is_an_error_status(example):
    """A negative crank speed: the FMU logs the reason and the step fails (fmpy stops the run
    at the first failed step), no crash."""
    logged = []
    r = fmpy.simulate_fmu(str(example / "build" / "EngineSideFmu.fmu"), stop_time=0.01, output_interval=1e-3,
                          start_values={"engine.speed": -100.0}, logger=_log(logged), debug_logging=True)
    assert r["time"][-1] < 1e-3
    assert any("engine.speed = -100.0 rpm must be >= 0" in m for m in logged), logged


def test_turbocharger_fmu_nonfinite_torque_is_an_error_status(example):
    signals = np.array([(0.0, 0.02), (0.5e-3, 0.02), (0.6e-3, np.nan), (2e-3, np.nan)],
                       dtype=[("time", float), ("turbine.torque", float)])
    logged = []
    r = fmpy.simulate_fmu(str(example / "build" / "Turbocharger.fmu"), stop_time=2e-3, output_interval=1e-4,
                          input=signals, logger=_log(logged), debug_logging=True)
    assert r["time"][-1] < 1e-3
    assert np.all(np.isfinite(r["omega"]))
    assert any("turbine.torque" in m for m in logged), logged[-5:]

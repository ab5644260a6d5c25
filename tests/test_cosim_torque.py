"""The torque balance in a co-simulation: the default turbocharger in its two floating ring
bearings with speed_source = "torque", driven by a small pythonfmu torque source (turbine torque
T0 (1 + 0.3 sin(2 pi f t)), compressor torque c Omega^2 of the speed it reads).

Checks, on the recorded outputs and inputs of a 2 ms run at every macro step:

* the automatic station_torque wiring: the rotor's <station>.torque input is the bearing's
  journal.torque of the step start (the bearings step after the rotor), and
  bearing_friction.torque / .power are minus their sum and that times omega;
* the torque balance closes: J_p (Omega(t_N) - Omega(t_0)) against the sum over the steps of h
  times the recorded torques the rotor used, to 1e-6 (it is exact up to round-off);
* the bearings brake the shaft (friction torque > 0) and the speed follows the torques.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("h5py")
pytest.importorskip("fmpy")

from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file  # noqa: E402
from fmu_rotor.torque import polar_inertia  # noqa: E402
from orchestrator.cosim.master import run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import load_system_text  # noqa: E402

TORQUE_SOURCE = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class CosimTestTorqueSource(Fmi2Slave):
    """Turbine torque T0 (1 + 0.3 sin(2 pi f t)) at the step end; compressor torque c omega^2."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.T0, self.c, self.f = 0.02, 1e-10, 2000.0
        self.omega = 0.0
        self.turbine_torque = self.T0
        self.compressor_torque = 0.0
        for n in ("T0", "c", "f"):
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("omega", causality=Fmi2Causality.input))
        self.register_variable(Real("turbine_torque", causality=Fmi2Causality.output))
        self.register_variable(Real("compressor_torque", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        self.turbine_torque = self.T0 * (1.0 + 0.3 * math.sin(2 * math.pi * self.f * t))
        self.compressor_torque = self.c * self.omega ** 2
        return True
'''

SYSTEM = '''
[components.rotor]
fmu = "FlexibleRotor"
[components.rotor.parameters]
n_modes = 12
speed_source = "torque"
speed.start_speed = 10000.0

[components.compressor_bearing]
fmu = "FloatingRingBearing"
station = "compressor_bearing"

[components.turbine_bearing]
fmu = "FloatingRingBearing"
station = "turbine_bearing"

[components.src]
fmu = "{fmu}"

[[connection]]
from = "src.turbine_torque"
to = "rotor.turbine.torque"
[[connection]]
from = "src.compressor_torque"
to = "rotor.compressor.torque"
[[connection]]
from = "rotor.omega"
to = "src.omega"

[simulation]
stop_time = 0.002
macro_step = 1.0e-5
output_interval = 1.0e-5

[output]
channels = ["rotor.omega", "rotor.phi", "rotor.bearing_friction.torque", "rotor.bearing_friction.power",
            "rotor.turbine.torque", "rotor.compressor.torque", "rotor.compressor_bearing.torque",
            "rotor.turbine_bearing.torque", "compressor_bearing.journal.torque",
            "turbine_bearing.journal.torque", "compressor_bearing.power_loss", "rotor.*.x"]
'''


def pythonfmu_build(tmp_path_factory, name, source):
    d = tmp_path_factory.mktemp(name)
    script = d / f"{name}.py"
    script.write_text(source)
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(d)],
                          capture_output=True, text=True, cwd=d)
    assert proc.returncode == 0, proc.stderr
    return next(d.glob("*.fmu"))


@pytest.fixture(scope="module")
def source_fmu(tmp_path_factory):
    return pythonfmu_build(tmp_path_factory, "cosim_test_torque_source", TORQUE_SOURCE)


@pytest.fixture(scope="module")
def torque_run(env, source_fmu, tmp_path_factory):
    d = load_system_text(SYSTEM.format(fmu=source_fmu), base_dir=Path.cwd())
    out = tmp_path_factory.mktemp("torque_run")
    s = run_system(d, out, progress=False)
    assert s.status == "completed", s.message
    return d, load_results(out)


def test_station_torque_wiring(torque_run):
    d, r = torque_run
    kinds = {(c.src, c.dst): c.kind for c in d.connections}
    assert kinds[("compressor_bearing.journal.torque", "rotor.compressor_bearing.torque")] == "station_torque"
    assert kinds[("turbine_bearing.journal.torque", "rotor.turbine_bearing.torque")] == "station_torque"
    for st in ("compressor_bearing", "turbine_bearing"):
        # the rotor steps first: it uses the bearing torque of the step start
        np.testing.assert_array_equal(r[f"rotor.{st}.torque"][1:], r[f"{st}.journal.torque"][:-1])
    tf = -(r["rotor.compressor_bearing.torque"] + r["rotor.turbine_bearing.torque"])
    np.testing.assert_allclose(r["rotor.bearing_friction.torque"][1:], tf[1:], rtol=1e-15, atol=0)
    np.testing.assert_allclose(r["rotor.bearing_friction.power"][1:], tf[1:] * r["rotor.omega"][1:],
                               rtol=1e-15, atol=0)
    assert np.all(tf[1:] > 0)  # the films brake the journals
    # the friction power is a part of the bearings' loss (the rest: outer film, ring)
    assert np.all(r["rotor.bearing_friction.power"][1:] > 0)


def test_torque_balance_closes(torque_run):
    d, r = torque_run
    jp = polar_inertia(load_rotor_file(DEFAULT_ROTOR_FILE))
    t, om = r["time"], r["rotor.omega"]
    assert om[0] == 10000.0
    h = np.diff(t)
    # the torques the rotor held over step k are its inputs recorded at the step end (row k + 1)
    net = (r["rotor.turbine.torque"] - r["rotor.compressor.torque"] + r["rotor.compressor_bearing.torque"]
           + r["rotor.turbine_bearing.torque"])[1:]
    lhs = jp * (om[-1] - om[0])
    rhs = float(np.sum(h * net))
    scale = float(np.sum(h * np.abs(net)))
    assert abs(lhs - rhs) <= 1e-6 * scale, (lhs, rhs)
    # step by step too, and the angle as the trapezoidal integral of the speed
    np.testing.assert_allclose(jp * np.diff(om), h * net, rtol=0, atol=1e-6 * np.max(np.abs(h * net)))
    np.testing.assert_allclose(np.diff(r["rotor.phi"]), 0.5 * h * (om[1:] + om[:-1]), rtol=1e-9)
    # the torques moved: turbine torque ripple, compressor torque c omega^2, bearing friction
    assert np.ptp(r["rotor.turbine.torque"][1:]) > 0.01
    assert np.all(r["rotor.compressor.torque"][2:] == pytest.approx(1e-10 * om[1:-1] ** 2, rel=1e-12))
    assert om[-1] != om[0]


def test_multirate_source_converges_to_the_single_rate_run(torque_run, source_fmu, tmp_path):
    """The torque source slowed to r H (multi-rate master): the speed and orbit approach the
    single-rate run as r -> 1 (the source's outputs interpolated over its step, the speed it
    reads averaged over its previous step)."""
    _, ref = torque_run
    errs = {}
    for r in (2, 5, 10):
        text = SYSTEM.format(fmu=source_fmu).replace('[components.src]\n', f'[components.src]\nmacro_step = {r * 1e-5!r}\n')
        text = text.replace("output_interval = 1.0e-5", "output_interval = 1.0e-4")
        s = run_system(load_system_text(text), tmp_path / str(r), progress=False)
        assert s.status == "completed", s.message
        res = load_results(tmp_path / str(r))
        k = np.searchsorted(ref["time"], res["time"] - 1e-12)
        e_om = np.max(np.abs(res["rotor.omega"] - ref["rotor.omega"][k])) / np.ptp(ref["rotor.omega"])
        x, xr = res["rotor.compressor_nose.x"], ref["rotor.compressor_nose.x"][k]
        errs[r] = (e_om, np.sqrt(np.mean((x - xr) ** 2) / np.mean(xr ** 2)))
    # (relative to the speed's range over the run; at r = 10 the 2 kHz torque ripple has 5 samples a period)
    assert errs[2][0] < errs[5][0] < errs[10][0] < 0.1, errs
    assert errs[2][1] < errs[5][1] < errs[10][1] < 1e-3, errs

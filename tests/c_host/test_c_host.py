"""The bearing FMU loaded from C, as Simulink, Dymola or GT-SUITE do.

tests/c_host/fmu_host.c is compiled with the system ``cc`` (skipped without one) and run in a
clean environment with only what docs/third_party_hosts.md says a target machine needs:

* ``LD_PRELOAD`` = the libpython of this interpreter (``sysconfig``: LIBDIR/INSTSONAME), since
  PythonFMU's binary is not linked against libpython;
* ``PYTHONHOME`` = ``sys.base_prefix`` (the embedded interpreter otherwise looks for its
  standard library next to the host executable) and ``PYTHONPATH`` = the site-packages with
  numpy, scipy and numba.

Checks: the forces and every other Real output of 120 steps on a whirl orbit equal
FloatingRingBearingCore stepped directly in this process (rtol 1e-12 of each output's range;
measured: bitwise, the FMU runs the same code on the same inputs); a NaN input and an invalid
parameter give a non-OK fmi2DoStep status and a logged error naming the variable, and the
program still terminates and frees the instance (exit code 3, no signal); without the libpython
preload the binary does not even load (the reason the preload is needed).
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")

from fmu_bearing.bearing_core import OUTPUT_NAMES, FloatingRingBearingCore  # noqa: E402
from fmu_bearing.bearing_params import OUTPUTS, PARAMETER_DEFAULTS  # noqa: E402
from orchestrator.fmi import build_registered  # noqa: E402

pytestmark = pytest.mark.slow  # every test here takes more than 5 s

HERE = Path(__file__).resolve().parent
H = 1e-5
W = 16000.0  # rad/s
INPUTS = ("journal.x", "journal.y", "journal.vx", "journal.vy", "journal.omega",
          "housing.x", "housing.y", "housing.vx", "housing.vy")
REAL_OUT = [s.name for s in OUTPUTS if s.type == "Real"]


def _libpython() -> Path | None:
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    for d in (sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LIBPL")):
        if d and name and (Path(d) / name).is_file():
            return Path(d) / name
    return None


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    if _libpython() is None:
        pytest.skip("this Python has no shared libpython to preload")
    exe = tmp_path_factory.mktemp("c_host") / "fmu_host"
    p = subprocess.run([cc, "-std=c99", "-D_DEFAULT_SOURCE", "-Wall", "-Wextra", "-Werror", "-O1",
                        "-o", str(exe), str(HERE / "fmu_host.c"), "-ldl"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return exe


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    out = tmp_path_factory.getbasetemp() / "bearing_fmu"  # shared with the other bearing FMU tests
    path = out / "FloatingRingBearing.fmu"
    if not path.is_file():
        assert build_registered("bearing", out) == path
    unzipped = out / "c_host_unzipped"
    if not unzipped.is_dir():
        with zipfile.ZipFile(path) as z:
            z.extractall(unzipped)
    md = fmpy.read_model_description(str(path))
    return unzipped, md


def _env(tmp_path_factory, preload=True):
    """Only what a target machine needs (plus PATH/HOME and the FMU core cache of the suite)."""
    paths = sysconfig.get_paths()
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp"),
           "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": os.pathsep.join(dict.fromkeys((paths["purelib"], paths["platlib"]))),
           "FRB_COSIM_FMU_CACHE": str(tmp_path_factory.getbasetemp() / "cosim_cores")}
    if preload:
        env["LD_PRELOAD"] = str(_libpython())
    return env


def _script(md, tmp, steps, *, params=()):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    lines = [f"h {H!r}"]
    lines += [f"real {vr[k]} {v!r}" for k, v in params]
    lines += [f"inputs {len(INPUTS)} " + " ".join(str(vr[n]) for n in INPUTS),
              f"outputs {len(REAL_OUT)} " + " ".join(str(vr[n]) for n in REAL_OUT), "init"]
    lines += ["step " + " ".join(repr(float(x)) for x in u) for u in steps]
    path = tmp / "script.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def _run(host, fmu, script, env):
    unzipped, md = fmu
    p = subprocess.run([str(host), str(unzipped), md.coSimulation.modelIdentifier, md.guid, str(script)],
                       capture_output=True, text=True, env=env, timeout=600)
    rows = np.array([[float(x) for x in line.split()[1:]] for line in p.stdout.splitlines()
                     if line.startswith("out ")])
    logs = [line for line in p.stdout.splitlines() if line.startswith("log ")]
    status = [line for line in p.stdout.splitlines() if line.startswith("status ")]
    return p, rows, logs, status


def orbit(k):
    """Inputs at t = k H: journal on a whirl orbit of 0.45 C at 0.45 W, housing shaking in y."""
    t, r, wh = k * H, 0.45 * PARAMETER_DEFAULTS["inner.C"], 0.45 * W
    ws = 2 * math.pi * 900.0
    c, s = math.cos(wh * t), math.sin(wh * t)
    return [r * c, r * s, -r * wh * s, r * wh * c, W, 0.0, 2e-6 * math.sin(ws * t), 0.0, 2e-6 * ws * math.cos(ws * t)]


@pytest.mark.slow
def test_forces_from_a_c_host_equal_the_core(host, fmu, tmp_path, tmp_path_factory):
    n = 120
    steps = [orbit(k) for k in range(n)]
    p, rows, logs, status = _run(host, fmu, _script(fmu[1], tmp_path, steps), _env(tmp_path_factory))
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert not status and f"done {n} steps" in p.stdout, p.stdout[-2000:]
    assert rows.shape == (n + 1, 2 + len(REAL_OUT))
    assert np.array_equal(rows[:, 0], np.arange(n + 1))
    np.testing.assert_allclose(rows[:, 1], np.arange(n + 1) * H, rtol=1e-15, atol=0)
    # reference: the core in this process, reset with zero inputs (the FMU had none before its
    # initialization), then stepped on the grid k H with the step-start inputs
    core = FloatingRingBearingCore({})
    core.reset(0.0, np.zeros(5), np.zeros(4))
    ref = [core.outputs()]
    for k, u in enumerate(steps):
        core.step(k * H, (k + 1) * H - k * H, np.array(u[:5]), np.array(u[5:]))
        ref.append(core.outputs())
    ref = np.array(ref)[:, [OUTPUT_NAMES.index(o) for o in REAL_OUT]]
    got = rows[:, 2:]
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * max(scale.max(), 1.0))
    for j, name in enumerate(REAL_OUT):
        np.testing.assert_allclose(got[:, j], ref[:, j], rtol=1e-12, atol=1e-12 * scale[j], err_msg=name)
    fx, fy = got[:, REAL_OUT.index("journal.Fx")], got[:, REAL_OUT.index("journal.Fy")]
    assert np.ptp(fx) > 1.0 and np.ptp(fy) > 1.0  # the films carry load
    assert not [m for m in logs if m.startswith(("log error", "log fatal"))], logs


def test_nan_input_gives_an_error_status_and_a_message(host, fmu, tmp_path, tmp_path_factory):
    steps = [orbit(k) for k in range(3)]
    steps[2][1] = float("nan")  # journal.y
    p, rows, logs, status = _run(host, fmu, _script(fmu[1], tmp_path, steps), _env(tmp_path_factory))
    assert p.returncode == 3, p.stdout[-2000:] + p.stderr[-2000:]  # an FMU call failed, no crash
    assert len(rows) == 3  # initialization and two good steps
    assert status == ["status fmi2DoStep 2"], status  # PythonFMU 0.7.0: fmi2Discard
    assert any(m.startswith("log error") and "journal.y" in m and "not a finite number" in m for m in logs), logs
    assert "done 2 steps" in p.stdout  # terminated and freed after the failure
    assert np.all(np.isfinite(rows))


def test_invalid_parameter_is_reported_by_name(host, fmu, tmp_path, tmp_path_factory):
    p, rows, logs, status = _run(host, fmu, _script(fmu[1], tmp_path, [orbit(0)], params=[("inner.C", -8e-6)]),
                                 _env(tmp_path_factory))
    assert p.returncode == 3, p.stdout[-2000:] + p.stderr[-2000:]
    assert status == ["status fmi2DoStep 2"], status
    assert any(m.startswith("log error") and "inner.C" in m for m in logs), logs


def test_without_the_libpython_preload_the_binary_does_not_load(host, fmu, tmp_path, tmp_path_factory):
    p, rows, logs, status = _run(host, fmu, _script(fmu[1], tmp_path, []), _env(tmp_path_factory, preload=False))
    assert p.returncode == 2 and "cannot load" in p.stderr and "Py" in p.stderr, p.stderr


def test_freeing_null_after_the_free_is_harmless_and_a_second_free_is_the_documented_abort(
        host, fmu, tmp_path, tmp_path_factory):
    """docs/third_party_hosts.md, "Free an instance once": fmi2FreeInstance(NULL) is a no-op, so a
    host that clears its pointer after freeing is safe; freeing the same instance twice is a
    double delete in PythonFMU 0.7.0's wrapper that no byte patch of the binary can make harmless
    (it would have to remember freed pointers), and it kills the host. If this second check ever
    fails, PythonFMU changed: update the documentation."""
    script = _script(fmu[1], tmp_path, [orbit(0)])
    env = _env(tmp_path_factory)
    p, rows, logs, status = _run(host, fmu, script, dict(env, FMU_HOST_FREE="null"))
    assert p.returncode == 0 and "freed NULL" in p.stdout and "done 1 steps" in p.stdout, p.stdout + p.stderr
    p, rows, logs, status = _run(host, fmu, script, dict(env, FMU_HOST_FREE="twice"))
    assert p.returncode < 0 and "freed twice" not in p.stdout, (p.returncode, p.stdout[-500:], p.stderr[-500:])


@pytest.fixture(scope="module")
def turbocharger(env, tmp_path_factory):
    """Turbocharger.fmu of tests/test_turbocharger_fmu.py's system, unzipped."""
    from test_turbocharger_fmu import _system

    from orchestrator.cosim.fmu_export import export_fmu

    d = _system()
    path = export_fmu(d, cache_dir=os.environ["FRB_COSIM_BUILD_CACHE"])
    unzipped = tmp_path_factory.mktemp("tc_c_host")
    with zipfile.ZipFile(path) as z:
        z.extractall(unzipped)
    return d, unzipped, fmpy.read_model_description(str(path))


@pytest.mark.slow
def test_turbocharger_fmu_from_a_c_host_equals_the_coupled_core(host, turbocharger, env, tmp_path,
                                                                tmp_path_factory):
    """Turbocharger.fmu stepped by the C host at 100 us (10 sub-steps each) with a smooth housing
    motion of the compressor bearing equals the coupled core stepped in this process."""
    import fmu_bearing
    import fmu_rotor
    from fmu_turbocharger.coupled_core import TurbochargerCore

    from orchestrator.cosim.fmu_export import system_description

    d, unzipped, md = turbocharger
    Hh, n = 1e-4, 40
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [f"{b}.housing.{q}" for b in ("compressor_bearing", "turbine_bearing") for q in ("x", "y", "vx", "vy")]
    outs = ["omega", "compressor_nose.x", "compressor_nose.y", "compressor_bearing.housing.Fx",
            "turbine_bearing.power_loss", "compressor_bearing.inner.eps"]
    w = 2 * math.pi * 100.0  # 100 Hz, 1 um housing shake in y

    def housing(k):
        t = k * Hh
        u = [0.0] * 8
        u[1], u[3] = 1e-6 * math.sin(w * t), 1e-6 * w * math.cos(w * t)
        return u

    lines = [f"h {Hh!r}", f"inputs {len(ins)} " + " ".join(str(vr[x]) for x in ins),
             f"outputs {len(outs)} " + " ".join(str(vr[x]) for x in outs), "init"]
    lines += ["step " + " ".join(repr(x) for x in housing(k)) for k in range(n)]
    script = tmp_path / "script.txt"
    script.write_text("\n".join(lines) + "\n")
    run_env = dict(_env(tmp_path_factory), FRB_COSIM_FMU_CACHE=env["FRB_COSIM_FMU_CACHE"])
    p = subprocess.run([str(host), str(unzipped), md.coSimulation.modelIdentifier, md.guid, str(script)],
                       capture_output=True, text=True, env=run_env, timeout=900)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    rows = np.array([[float(x) for x in line.split()[1:]] for line in p.stdout.splitlines()
                     if line.startswith("out ")])
    assert rows.shape == (n + 1, 2 + len(outs))
    s = system_description(d)
    rf = s.pop("rotor_file")
    core = TurbochargerCore(s, rf, fmu_rotor, fmu_bearing)
    core.reset(0.0, (), np.zeros((2, 4)))
    names = ["omega", "x", "y", "Fx", "P", "eps"]
    ref = []

    def sample():
        b = core.bearing_outputs()
        return [core.omega, *core.probe_displacements()[0], b[0, 0], b[1, 3], b[0, 4]]

    ref.append(sample())
    for k in range(n):
        core.step(k * Hh, (k + 1) * Hh - k * Hh, (), np.array(housing(k)).reshape(2, 4))
        ref.append(sample())
    ref = np.array(ref)
    for j, name in enumerate(names):
        scale = np.max(np.abs(ref[:, j]))
        np.testing.assert_allclose(rows[:, 2 + j], ref[:, j], rtol=0, atol=1e-12 * scale, err_msg=name)
    assert np.ptp(ref[:, 3]) > 0.1  # the housing force responds to the shake

"""Multi-rate master (orchestrator/cosim/multirate.py): the coupling semantics and the checks.

Two instances of a tiny pythonfmu signal FMU: each outputs y = sin(2 pi f t) + a t at its step
end, takes an input u and outputs u_seen (the u of its last step) and u_int (the sum of u h over
its steps). A fast one (the system step H) and a slow one (macro_step = 5 H) feed each other.
The exact answers follow from the definitions in docs/system_file.md:

* slow -> fast, "interpolate": the fast step [t, t + H] inside the slow window [T0, T1] gets
  y_s(T0) + (t + H - T0) / (T1 - T0) (y_s(T1) - y_s(T0)); "hold": y_s(T1);
* fast -> slow: the slow window [T0, T1] gets the trapezoidal mean of y_f over [T0 - H_s, T0]
  on the base grid (at T0 = t0: y_f(t0));
* recorded rows are on the output grid, all components at the output time.

And: a component whose macro_step equals the system's gives the single-rate run bitwise; bad
macro_step values and settings multi-rate runs cannot take are errors naming what is wrong.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("h5py")
pytest.importorskip("fmpy")

from orchestrator.cosim.master import run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import load_system_text  # noqa: E402

SIGNAL = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class CosimTestSignal(Fmi2Slave):
    """y = sin(2 pi f t) + a t at the step end; u_seen = the input of the last step, u_int = sum u h."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.f, self.a = 100.0, 0.0
        self.u = self.u_seen = self.u_int = self.y = 0.0
        for n in ("f", "a"):
            self.register_variable(Real(n, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        for n in ("y", "u_seen", "u_int"):
            self.register_variable(Real(n, causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        t = current_time + step_size
        self.u_seen = self.u
        self.u_int += self.u * step_size
        self.y = math.sin(2 * math.pi * self.f * t) + self.a * t
        return True
'''

H = 1e-4
R = 5
N = 40  # base steps


def system(fmu, slow_keys="", master="", out_interval=R * H):
    return f'''
[components.fast]
fmu = "{fmu}"
parameters = {{ f = 300.0, a = 2.0 }}

[components.slow]
fmu = "{fmu}"
parameters = {{ f = 70.0, a = -1.0 }}
{slow_keys}

[[connection]]
from = "fast.y"
to = "slow.u"
[[connection]]
from = "slow.y"
to = "fast.u"

[simulation]
stop_time = {N * H!r}
macro_step = {H!r}
output_interval = {out_interval!r}

[master]
{master}
'''


def yf(t):
    return np.sin(2 * np.pi * 300.0 * t) + 2.0 * t


def ys(t):
    return np.sin(2 * np.pi * 70.0 * t) - 1.0 * t


@pytest.fixture(scope="module")
def signal_fmu(tmp_path_factory):
    d = tmp_path_factory.mktemp("cosim_test_signal")
    script = d / "cosim_test_signal.py"
    script.write_text(SIGNAL)
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(d)],
                          capture_output=True, text=True, cwd=d)
    assert proc.returncode == 0, proc.stderr
    return next(d.glob("*.fmu"))


def _run(text, out):
    s = run_system(load_system_text(text), out, progress=False)
    assert s.status == "completed", s.message
    return load_results(out)


@pytest.mark.parametrize("coupling", ["interpolate", "hold"])
def test_multirate_coupling_semantics(signal_fmu, tmp_path, coupling):
    keys = f"macro_step = {R * H!r}\n" + (f'rate_coupling = "{coupling}"' if coupling == "hold" else "")
    r = _run(system(signal_fmu, keys), tmp_path)
    tb = H * np.arange(N + 1)  # base grid
    t = r["time"]
    np.testing.assert_allclose(t, tb[::R], rtol=0, atol=1e-15)
    # both components have reached each output time
    np.testing.assert_allclose(r["fast.y"][1:], yf(t[1:]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r["slow.y"][1:], ys(t[1:]), rtol=0, atol=1e-12)
    # slow -> fast: the fast integral of its input over each window
    want = np.zeros(N + 1)
    for j in range(N):
        T0 = (j // R) * R * H
        T1 = T0 + R * H
        z0, z1 = (ys(T0) if T0 > 0 else 0.0), ys(T1)
        u = z1 if coupling == "hold" else z0 + ((tb[j + 1] - T0) / (T1 - T0)) * (z1 - z0)
        want[j + 1] = want[j] + u * H
    np.testing.assert_allclose(r["fast.u_int"], want[::R], rtol=1e-12, atol=1e-15)
    # fast -> slow: the trapezoidal mean of the fast output over the previous window
    y = yf(tb)
    y[0] = 0.0
    for w in range(1, N // R + 1):
        T0 = (w - 1) * R
        if T0 == 0:
            mean = y[0]
        else:
            seg = y[T0 - R:T0 + 1]
            mean = (0.5 * seg[0] + seg[1:-1].sum() + 0.5 * seg[-1]) / R
        assert r["slow.u_seen"][w] == pytest.approx(mean, rel=1e-12, abs=1e-15), w


def test_component_at_the_system_step_is_single_rate_bitwise(signal_fmu, tmp_path):
    a = _run(system(signal_fmu, out_interval=H), tmp_path / "a")
    b = _run(system(signal_fmu, f"macro_step = {H!r}", out_interval=H), tmp_path / "b")
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), n


def test_bad_multirate_settings_are_errors(signal_fmu):
    with pytest.raises(ValueError, match=r"macro_step = 0.00025 s in \[components.slow\] must be an integer "
                                         r"multiple of the system's macro_step = 0.0001 s .*2.5 times"):
        load_system_text(system(signal_fmu, f"macro_step = {2.5 * H!r}"))
    with pytest.raises(ValueError, match=r"macro_step = 5e-05 s in \[components.slow\] must be an integer"):
        load_system_text(system(signal_fmu, f"macro_step = {0.5 * H!r}"))
    with pytest.raises(ValueError, match=r"macro_step in \[components.slow\] must be a finite number > 0"):
        load_system_text(system(signal_fmu, "macro_step = -1.0"))
    with pytest.raises(ValueError, match=r"output_interval = 0.0003 s .* must be a multiple of macro_step = "
                                         r"0.0005 s of \[components.slow\]"):
        load_system_text(system(signal_fmu, f"macro_step = {R * H!r}", out_interval=3 * H))
    with pytest.raises(ValueError, match=r"needs \[master\] algorithm = 'gauss-seidel', got 'jacobi'"):
        load_system_text(system(signal_fmu, f"macro_step = {R * H!r}", 'algorithm = "jacobi"'))
    with pytest.raises(ValueError, match=r"needs fixed macro steps: remove \[master.step_control\]"):
        load_system_text(system(signal_fmu, f"macro_step = {R * H!r}", "step_control.enabled = true"))
    with pytest.raises(ValueError, match=r"rate_coupling in \[components.slow\] must be one of"):
        load_system_text(system(signal_fmu, 'rate_coupling = "spline"'))
    with pytest.raises(ValueError, match=r"rate_coupling in \[master\] must be one of"):
        load_system_text(system(signal_fmu, "", 'rate_coupling = "linear"'))
    text = system(signal_fmu, f"macro_step = {2 * H!r}", out_interval=6 * H).replace(
        "[components.fast]\n", f"[components.fast]\nmacro_step = {3 * H!r}\n")
    with pytest.raises(ValueError, match=r"connection fast.y -> slow.u: the macro steps of 'fast' and 'slow' "
                                         r"\(3 and 2 system steps\) must be multiples of one another"):
        load_system_text(text)
    # an overridden system step is checked again
    d = load_system_text(system(signal_fmu, f"macro_step = {R * H!r}"))
    with pytest.raises(ValueError, match=r"in \[components.slow\] must be an integer multiple"):
        run_system(d, "/nonexistent-never-written", macro_step=2 * H, progress=False)


def test_three_nested_rates_are_exact_for_linear_signals(signal_fmu, tmp_path):
    """Rates 1, 2 and 4 with outputs linear in time (f = 0, y = a t), for which interpolation and
    the trapezoidal mean are exact: the fast component sees the middle one's a_m t at its step
    ends; the middle one sees the slow one's a_s T1 at its step ends; the slow one sees the mean
    of the middle one's (interpolated) outputs over its previous window, a_m (T0 - 2 H)."""
    text = f'''
[components.fast]
fmu = "{signal_fmu}"
parameters = {{ f = 0.0, a = 1.0 }}
[components.mid]
fmu = "{signal_fmu}"
macro_step = {2 * H!r}
parameters = {{ f = 0.0, a = 3.0 }}
[components.slow]
fmu = "{signal_fmu}"
macro_step = {4 * H!r}
parameters = {{ f = 0.0, a = -2.0 }}

[[connection]]
from = "slow.y"
to = "mid.u"
[[connection]]
from = "mid.y"
to = "fast.u"
[[connection]]
from = "mid.y"
to = "slow.u"

[simulation]
stop_time = {24 * H!r}
macro_step = {H!r}
output_interval = {4 * H!r}
'''
    r = _run(text, tmp_path)
    tb = H * np.arange(25)
    fast = np.concatenate([[0.0], np.cumsum(3.0 * tb[1:] * H)])
    mid = np.zeros(25)
    for j in range(0, 24, 2):
        mid[j + 2] = mid[j] + (-2.0 * tb[j + 2]) * 2 * H
    slow = np.zeros(25)
    for j in range(0, 24, 4):
        slow[j + 4] = slow[j] + (3.0 * (tb[j] - 2 * H) if j else 0.0) * 4 * H
    np.testing.assert_allclose(r["fast.u_int"], fast[::4], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r["mid.u_int"], mid[::4], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r["slow.u_int"], slow[::4], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(r["slow.y"], -2.0 * tb[::4], rtol=1e-12, atol=1e-18)

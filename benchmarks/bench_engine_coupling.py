"""The engine example's two couplings against a single-rate run of the same physics, and their cost.

examples/engine/: the engine-side FMU (engine_side.py: 3000 rpm four-cylinder, turbine torque
0.02 N m with a 30 % pulsation at the 2nd order, 100 Hz; compressor 1e-10 Omega^2; 2 um vertical
block vibration at 100 Hz on both housings) with the default turbocharger (speed from the torque
balance, from 10 000 rad/s) in two floating ring bearings:

* ref: single rate, every FMU at 10 us (engine_multirate.toml without the engine's macro_step);
* (a): engine_multirate.toml, the engine FMU at 0.5 ms, the three FMUs at 10 us;
* (b): engine_turbocharger_fmu.toml, the engine FMU and Turbocharger.fmu both at 0.5 ms.

Errors on the common 0.5 ms rows against ref: speed max |Omega - Omega_ref| [rad/s]; orbit RMS
of the compressor-nose probe's x, y difference relative to its RMS; friction power mean.
Cost: wall time of the macro-step loop per simulated second (FMU builds and the first numba
compiles excluded: each system runs once to warm up).

Housing excitation and the sub-synchronous response: the single-rate system once more with rows
every 20 us (the multi-rate and the 0.5 ms host runs record every 0.5 ms, too coarse for orbit
spectra at 1.6 kHz), with the block vibration and without it (housing.amplitude = 0);
``frb-cosim analyze``'s responses (the largest sub-synchronous forward whirl amplitude of each kind,
the synchronous amplitude) and the journals' motion relative to their housings at 100 Hz.

    python benchmarks/bench_engine_coupling.py                    # 50 ms
    python benchmarks/bench_engine_coupling.py --stop-time 0.02
"""
from __future__ import annotations

import argparse
import datetime
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from fmu_rotor.rotor_file import DEFAULT_ROTOR_FILE, load_rotor_file  # noqa: E402
from fmu_rotor.torque import polar_inertia  # noqa: E402
from orchestrator.analysis.report import line_amplitude  # noqa: E402
from orchestrator.cosim.master import resolve_fmu_paths, run_system  # noqa: E402
from orchestrator.cosim.results import load_results  # noqa: E402
from orchestrator.cosim.system_file import load_system_text  # noqa: E402

EXAMPLE = REPO / "examples" / "engine"


def build_example(folder: Path) -> None:
    """The example's files in ``folder`` and its two FMUs in folder/build (README.md's commands)."""
    for f in EXAMPLE.glob("*.toml"):
        shutil.copy(f, folder / f.name)
    shutil.copy(EXAMPLE / "engine_side.py", folder / "engine_side.py")
    (folder / "build").mkdir(exist_ok=True)
    for cmd in ([sys.executable, "-m", "pythonfmu", "build", "-f", "engine_side.py", "-d", "build"],
                [sys.executable, "-m", "orchestrator.cli.main", "export-fmu", "turbocharger_torque.toml",
                 "--out", "build/Turbocharger.fmu"]):
        p = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
        if p.returncode:
            raise SystemExit(f"{' '.join(cmd)}: {p.stderr[-2000:]}")


def system(folder: Path, name: str, stop: float, single_rate: bool = False):
    text = (folder / name).read_text()
    if single_rate:
        text = text.replace("macro_step = 5.0e-4                   # s, the engine model's step (50 system steps)\n", "")
        assert "5.0e-4   " not in text
    d = load_system_text(text, base_dir=folder)
    return d, stop


def run(folder, name, stop, tag, single_rate=False, edit=None):
    d, _ = system(folder, name, stop, single_rate)
    if edit:
        d = load_system_text(edit((folder / name).read_text()), base_dir=folder)
    paths = resolve_fmu_paths(d)
    out = folder / f"{tag}_warm"
    s = run_system(d, out, stop_time=min(stop, 0.002), progress=False, paths=paths)
    assert s.status == "completed", s.message
    out = folder / tag
    s = run_system(d, out, stop_time=stop, progress=False, paths=paths)
    assert s.status == "completed", s.message
    return load_results(out), s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=0.05)
    a = ap.parse_args(argv)
    print(f"{datetime.date.today()}  load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        build_example(tmp)
        ref, s_ref = run(tmp, "engine_multirate.toml", a.stop_time, "ref", single_rate=True)
        ra, s_a = run(tmp, "engine_multirate.toml", a.stop_time, "a")
        rb, s_b = run(tmp, "engine_turbocharger_fmu.toml", a.stop_time, "b")
    t = ra["time"]
    k = np.searchsorted(ref["time"], t - 1e-12)
    assert np.allclose(ref["time"][k], t) and np.allclose(rb["time"], t)
    runs = {"ref": (ref, "rotor", k, s_ref), "(a)": (ra, "rotor", slice(None), s_a),
            "(b)": (rb, "tc", slice(None), s_b)}
    w_ref = ref["rotor.omega"][k]
    probe = [ref[f"rotor.compressor_nose.{c}"][k] for c in "xy"]
    den = sum(np.sum(p ** 2) for p in probe)
    print(f"{a.stop_time * 1e3:g} ms; rows every {1e6 * (t[1] - t[0]):g} us compared ({t.size} rows); "
          f"ref: Omega {w_ref[0]:.1f} -> {w_ref[-1]:.2f} rad/s; closed-form ripple T_mean a / (J_p 2 pi f_2) "
          f"= {0.02 * 0.3 / (polar_inertia(load_rotor_file(DEFAULT_ROTOR_FILE)) * 2 * np.pi * 100.0):.3f} rad/s")
    print(f"{'run':<6}{'speed err rad/s':>16}{'orbit err %':>13}{'ripple rad/s':>14}{'friction W':>12}"
          f"{'s / sim s':>11}{'/ ref':>7}")
    for name, (r, comp, idx, s) in runs.items():
        w = r[f"{comp}.omega"][idx]
        num = sum(np.sum((r[f"{comp}.compressor_nose.{c}"][idx] - p) ** 2) for c, p in zip("xy", probe))
        pw = r[f"{comp}.bearing_friction.power"][idx][1:].mean()
        cost = s.loop_time / a.stop_time
        rip = line_amplitude(r["time"][idx], w, 100.0)
        print(f"{name:<6}{np.max(np.abs(w - w_ref)):>16.3g}{100 * np.sqrt(num / den):>13.3g}"
              f"{rip:>14.4f}{pw:>12.2f}"
              f"{cost:>11.1f}{s.loop_time / s_ref.loop_time:>7.2f}")
    ea = np.max(np.abs(ra["rotor.omega"] - rb["tc.omega"]))
    print(f"(a) vs (b): speed {ea:.3g} rad/s")
    print("housing excitation and the sub-synchronous response (single rate, rows every 20 us):")
    from orchestrator.analysis.runup import analyze
    for amp in (2.0e-6, 0.0):
        def edit(text, amp=amp):
            text = text.replace("macro_step = 5.0e-4                   # s, the engine model's step (50 system steps)\n", "")
            text = text.replace("output_interval = 5.0e-4", "output_interval = 2.0e-5")
            return text.replace('"housing.amplitude" = 2.0e-6', f'"housing.amplitude" = {amp!r}')
        with tempfile.TemporaryDirectory() as tmp2:
            tmp2 = Path(tmp2)
            build_example(tmp2)
            r, _s = run(tmp2, "engine_multirate.toml", a.stop_time, "fine", edit=edit)
            res = analyze(tmp2 / "fine")["responses"]
        rel = []
        for b in ("compressor_bearing", "turbine_bearing"):
            for c in "xy":
                rel.append(line_amplitude(r["time"], r[f"rotor.{b}.{c}"] - r[f"{b}.housing.{c}"], 100.0))
        subs = ", ".join(f"{k} {1e6 * res.get(k + '.amplitude_m', 0.0):.3g}" for k in ("Sub1", "Sub2", "Sub3"))
        print(f"  housing {amp * 1e6:g} um: sub-synchronous amplitudes [um] {subs}; synchronous "
              f"{1e6 * res['synchronous.amplitude_m']:.3g} um; eps_max {res.get('eps_max', float('nan')):.3f}; "
              f"journal - housing at 100 Hz (x, y per bearing) {', '.join(f'{1e6 * v:.3g}' for v in rel)} um")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

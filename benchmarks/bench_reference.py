"""Performance comparison: hand-written monolithic baseline, our monolithic reference and
the co-simulation on the same system, measured in one run (figures, not timed tests).

System: [Schweizer] App. C.2.1 Laval (Jeffcott) rotor in two full-floating ring bearings,
examples/laval_rotor_frb.toml with ``film_model = "short"`` and a run-up 0 -> 2000 Hz in 10 s,
from rest, output every 50 us (the example's default channels).

    python benchmarks/bench_reference.py                     # full 10 s run-up (long: minutes)
    python benchmarks/bench_reference.py --stop-time 1       # first second only
    python benchmarks/bench_reference.py --convergence       # co-simulation error vs macro step
    python benchmarks/bench_reference.py --convergence --turbocharger --speeds 1591.55,3183.1
    python benchmarks/bench_reference.py --baseline-rtols 1e-5,1e-4,1e-3   # + baseline cost vs error
    python benchmarks/bench_reference.py --cosim-steps 1e-5,2e-5::0        # H[:S[:R]], see --help

Prints: (1) the baseline benchmarks/monolithic_jeffcott_frb.py (numba + LSODA, rtol 1e-6);
(2) ``run_reference`` (Radau, rtol = atol = 1e-8, its default, and LSODA at 1e-8); (3)
``run_system`` at the macro steps of ``--cosim-steps`` (10 and 20 us); the ratios co-simulation /
reference and co-simulation / baseline; and the
journal-orbit differences (pointwise RMS and windowed envelope) of the co-simulation, the
LSODA reference and the baseline from the Radau reference.

``--convergence``: the Laval FRB (finite films, the product default) at a fixed speed from rest
(``--rotor-substeps N``: the rotor's max_substep = H/N; ``--no-drift-residual``: without the
bearings' drift residual),
co-simulated at several macro steps against the reference, e(H) as in tests/test_reference_cosim.py.
"""
from __future__ import annotations

import argparse
import math
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

EXAMPLE = ROOT / "examples" / "laval_rotor_frb.toml"
STATIONS = ("left_bearing", "right_bearing")
TURBOCHARGER = ROOT / "examples" / "default_turbocharger.toml"
TC_STATIONS = ("compressor_bearing", "turbine_bearing")


def _turbocharger_text(speed_hz, stop_time, output_interval=4e-5):
    """examples/default_turbocharger.toml at a fixed speed (its films, Craig-Bampton rotor)."""
    w = 2 * math.pi * speed_hz
    text = TURBOCHARGER.read_text()
    for old, new in (("speed.start_speed = 0.0 ", f"speed.start_speed = {w!r} "),
                     ("speed.end_speed = 20943.951", f"speed.end_speed = {w!r}"),
                     ("speed.ramp_time = 2.0", "speed.ramp_time = 0.0"),
                     ("stop_time = 2.0", f"stop_time = {float(stop_time)!r}"),
                     ("output_interval = 5.0e-5", f"output_interval = {float(output_interval)!r}")):
        if old not in text:
            raise ValueError(f"{TURBOCHARGER.name} no longer contains {old!r}")
        text = text.replace(old, new)
    return text


def _system_text(film_model="short", end_hz=2000.0, start_hz=0.0, ramp_time=10.0, stop_time=10.0,
                 macro_step=1e-5, output_interval=5e-5):
    text = EXAMPLE.read_text()
    w0, w1 = 2 * math.pi * start_hz, 2 * math.pi * end_hz
    text = text.replace('parameters.rotor_file = "laval_rotor.toml"',
                        'parameters.rotor_file = "laval_rotor.toml"\n'
                        f'parameters.speed.start_speed = {w0!r}\nparameters.speed.end_speed = {w1!r}\n'
                        f'parameters.speed.ramp_time = {float(ramp_time)!r}')
    for b in ("left", "right"):
        text = text.replace(f"[components.{b}.parameters]\n",
                            f'[components.{b}.parameters]\nfilm_model = "{film_model}"\n')
    text = text.replace("stop_time = 10.0", f"stop_time = {float(stop_time)!r}")
    text = text.replace("macro_step = 1.0e-5", f"macro_step = {float(macro_step)!r}")
    text = text.replace("output_interval = 5.0e-5", f"output_interval = {float(output_interval)!r}")
    assert f'film_model = "{film_model}"' in text and "speed.end_speed" in text
    return text


def _load(text):
    from orchestrator.cosim.system_file import load_system_text

    return load_system_text(text, name=str(EXAMPLE), base_dir=EXAMPLE.parent)


def _with_parameters(d, bearing=None, rotor=None):
    """The system definition with ``bearing`` added to every bearing's parameters and ``rotor``
    to the rotor's (dicts, None = unchanged)."""
    import dataclasses

    def extra(c):
        if c.station:
            return bearing
        return rotor if c.fmu == "FlexibleRotor" else None

    comps = {n: (dataclasses.replace(c, parameters=dict(c.parameters, **extra(c))) if extra(c) else c)
             for n, c in d.components.items()}
    return dataclasses.replace(d, components=comps)


def _cosim_spec(text):
    """'H', 'H:S' or 'H:S:R' [s]: macro step H, the bearings' max_substep S and the rotor's
    max_substep R (S or R empty: the FMU's default)."""
    parts = text.split(":")
    if len(parts) > 3 or not parts[0]:
        raise ValueError(f"--cosim-steps: expected H[:S[:R]], got {text!r}")
    vals = [float(x) if x else None for x in parts] + [None] * (3 - len(parts))
    return tuple(vals)


def _rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _baseline_array(t_b, z_b):
    """The baseline's journal orbits as a structured array in the results' channel names."""
    import numpy as np

    base = np.empty(t_b.size, dtype=[("time", "f8")] + [(f"rotor.{s}.{c}", "f8") for s in STATIONS
                                                          for c in "xy"])
    base["time"] = t_b
    for k, s in enumerate(STATIONS):  # journal k: states 4 + 4 k (x), 5 + 4 k (y)
        base[f"rotor.{s}.x"] = z_b[4 + 4 * k]
        base[f"rotor.{s}.y"] = z_b[5 + 4 * k]
    return base


def comparison(stop_time, skip_cosim=False, skip_baseline=False, skip_lsoda=False, cosim_steps=(1e-5,),
               baseline_rtols=()):
    from orchestrator.reference.monolithic import orbit_envelope_error, orbit_rms_error, run_reference
    from orchestrator.cosim.results import load_results

    print(f"system: {EXAMPLE.name}, film_model = short, run-up 0 -> 2000 Hz in 10 s, "
          f"simulated {stop_time:g} s, output every 50 us", flush=True)
    if not skip_baseline:
        import monolithic_jeffcott_frb as mj

        t_b, z_b, wall, n = mj.run(stop_time=stop_time, end_hz=2000.0)
        base_wall = wall
        print(f"  baseline  monolithic_jeffcott_frb.py (numba RHS, LSODA rtol 1e-6): {wall:8.1f} s wall "
              f"({n} f-evaluations)", flush=True)
    d = _load(_system_text(stop_time=stop_time))
    tmp = Path(tempfile.mkdtemp(prefix="bench_reference_"))
    # warm the numba caches outside the timings
    run_reference(d, tmp / "warm", stop_time=1e-4)
    refs = {}
    runs = [("Radau", 1e-8)] + ([] if skip_lsoda else [("LSODA", 1e-8)])
    for method, tol in runs:
        s = run_reference(d, tmp / f"ref_{method}", method=method, rtol=tol, atol=tol)
        refs[method] = s
        print(f"  reference run_reference({method}, rtol=atol={tol:g}): {s.wall_time:8.1f} s wall "
              f"({s.status}; {s.n_steps} steps, {s.n_rhs} f-evaluations, {s.n_jac} Jacobians)", flush=True)
    if not skip_cosim:
        from orchestrator.cosim.master import run_system

        run_system(d, tmp / "warm_cosim", stop_time=1e-4, progress=False)
        ref = load_results(tmp / "ref_Radau")
        win = min(0.25, stop_time / 20)
        for spec in cosim_steps:
            h, ms, mr = spec if isinstance(spec, tuple) else (spec, None, None)
            dh = _with_parameters(d, None if ms is None else {"max_substep": ms},
                                  None if mr is None else {"max_substep": mr})
            tag = f"{h:g}_sub{ms}_rsub{mr}"
            w0 = time.perf_counter()
            s = run_system(dh, tmp / f"cosim_{tag}", macro_step=h, progress=False)
            wall = time.perf_counter() - w0
            what = (f"H = {h * 1e6:g} us" + ("" if ms is None else f", bearing max_substep = {ms * 1e6:g} us")
                    + ("" if mr is None else f", rotor max_substep = {mr * 1e6:g} us"))
            print(f"  co-simulation run_system (GS, linear-implicit, {what}): {wall:8.1f} s wall "
                  f"({s.status}; {s.steps} steps, {wall / max(1, s.steps) * 1e6:.1f} us/step)", flush=True)
            r = refs["Radau"]
            print(f"    ratio co-simulation / reference (Radau 1e-8): {wall / r.wall_time:.2f}")
            if "LSODA" in refs:
                print(f"    ratio co-simulation / reference (LSODA 1e-8): {wall / refs['LSODA'].wall_time:.2f}")
            if not skip_baseline:
                print(f"    ratio co-simulation / baseline: {wall / base_wall:.2f}")
            co = load_results(tmp / f"cosim_{tag}")
            print(f"    journal orbit, co-simulation vs reference: RMS difference "
                  f"{100 * orbit_rms_error(ref, co, STATIONS):.2f} %, envelope ({win:g} s windows) "
                  f"{100 * orbit_envelope_error(ref, co, STATIONS, window=win):.2f} %", flush=True)
        if "LSODA" in refs:
            lso = load_results(tmp / "ref_LSODA")
            print(f"  journal orbit, reference LSODA 1e-8 vs Radau 1e-8: RMS difference "
                  f"{100 * orbit_rms_error(ref, lso, STATIONS):.3f} %, envelope "
                  f"{100 * orbit_envelope_error(ref, lso, STATIONS, window=win):.3f} %")
    if not skip_baseline:
        base = _baseline_array(t_b, z_b)
        ref = load_results(tmp / "ref_Radau")
        win = min(0.25, stop_time / 20)
        print(f"  journal orbit, baseline (rtol 1e-6) vs reference: RMS difference "
              f"{100 * orbit_rms_error(ref, base, STATIONS):.2f} %, envelope "
              f"{100 * orbit_envelope_error(ref, base, STATIONS, window=win):.2f} %")
        # the baseline's cost against its accuracy: the comparison at equal accuracy
        for rtol in baseline_rtols:
            t_r, z_r, wall_r, n_r = mj.run(stop_time=stop_time, end_hz=2000.0, rtol=rtol)
            b = _baseline_array(t_r, z_r)
            print(f"  baseline at rtol {rtol:g}: {wall_r:8.1f} s wall ({n_r} f-evaluations); vs reference: "
                  f"RMS difference {100 * orbit_rms_error(ref, b, STATIONS):.2f} %, envelope "
                  f"{100 * orbit_envelope_error(ref, b, STATIONS, window=win):.3f} %", flush=True)
    print(f"  peak RSS of this process: {_rss_mb():.0f} MB; results under {tmp}")


def convergence(speeds_hz, stop_time, steps, film_model="finite", turbocharger=False,
                rotor_substeps=None, drift_residual=True):
    from orchestrator.cosim.master import run_system
    from orchestrator.reference.monolithic import orbit_rms_error, run_reference
    from orchestrator.cosim.results import load_results

    tmp = Path(tempfile.mkdtemp(prefix="bench_reference_conv_"))
    what = "default turbocharger" if turbocharger else f"Laval FRB ({film_model} films)"
    stations = TC_STATIONS if turbocharger else STATIONS
    sub = ("the FMU's default" if rotor_substeps is None else
           "one per macro step" if rotor_substeps == 0 else f"H/{rotor_substeps}")
    print(f"co-simulation vs reference, {what}, fixed speed from rest, "
          f"{stop_time * 1e3:g} ms, rotor max_substep {sub}, "
          f"drift residual {'on' if drift_residual else 'off'}, "
          f"e(H) = journal-orbit RMS difference / orbit RMS")
    print("  speed [Hz] | " + " | ".join(f"H = {h * 1e6:g} us" for h in steps) + " | observed orders")
    for hz in speeds_hz:
        if turbocharger:
            from orchestrator.cosim.system_file import load_system_text

            d = load_system_text(_turbocharger_text(hz, stop_time), name=str(TURBOCHARGER),
                                 base_dir=TURBOCHARGER.parent)
        else:
            d = _load(_system_text(film_model=film_model, start_hz=hz, end_hz=hz, ramp_time=0.0,
                                   stop_time=stop_time, output_interval=4e-5))
        s = run_reference(d, tmp / f"ref{hz}")
        if s.status != "completed":
            print(f"  {hz:g}: reference {s.status}: {s.message}")
            continue
        ref = load_results(tmp / f"ref{hz}")
        errs = []
        for h in steps:
            dh = _with_parameters(
                d, bearing=None if drift_residual else {"drift_residual": False},
                rotor=None if rotor_substeps is None else
                {"max_substep": h / rotor_substeps if rotor_substeps > 0 else 0.0})
            r = run_system(dh, tmp / f"co{hz}_{h}", macro_step=h, progress=False)
            errs.append(orbit_rms_error(ref, load_results(tmp / f"co{hz}_{h}"), stations)
                        if r.status == "completed" else float("nan"))
        orders = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
        print(f"  {hz:10g} | " + " | ".join(f"{100 * e:8.3f} %" for e in errs) + " | "
              + ", ".join(f"{p:.2f}" for p in orders), flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description="monolithic baseline vs reference vs co-simulation")
    ap.add_argument("--stop-time", type=float, default=None,
                    help="simulated time [s] (default 10 s; 0.02 s with --convergence)")
    ap.add_argument("--skip-cosim", action="store_true")
    ap.add_argument("--skip-baseline", action="store_true")
    ap.add_argument("--skip-lsoda", action="store_true", help="only the Radau reference")
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--cosim-steps", default="1e-5,2e-5",
                    help="comparison: macro steps [s] of the co-simulation runs; H:S also sets the "
                         "bearings' max_substep to S (e.g. 2e-5:2e-5, one ring sub-step per step), "
                         "H:S:R the rotor's max_substep to R (S or R empty: the default)")
    ap.add_argument("--baseline-rtols", default="",
                    help="comparison: also run the baseline at these rtol values (e.g. 1e-5,1e-4,1e-3) "
                         "and print their cost and error, for a comparison at equal accuracy")
    ap.add_argument("--speeds", default="500,1000", help="--convergence: speeds in Hz")
    ap.add_argument("--steps", default="2e-5,1e-5,5e-6,2.5e-6", help="--convergence: macro steps [s]")
    ap.add_argument("--film-model", default="finite", help="--convergence: finite or short")
    ap.add_argument("--no-drift-residual", action="store_true",
                    help="--convergence: the bearings with drift_residual = false")
    ap.add_argument("--rotor-substeps", type=int, default=None,
                    help="--convergence: the rotor's max_substep = H / N at each macro step H "
                         "(0: one Newmark step per macro step); default: the FMU's max_substep")
    ap.add_argument("--turbocharger", action="store_true",
                    help="--convergence on examples/default_turbocharger.toml instead of the Laval FRB")
    a = ap.parse_args(argv)
    if a.convergence:
        convergence([float(s) for s in a.speeds.split(",")], a.stop_time or 0.02,
                    [float(s) for s in a.steps.split(",")], a.film_model, a.turbocharger,
                    a.rotor_substeps, not a.no_drift_residual)
    else:
        comparison(a.stop_time or 10.0, a.skip_cosim, a.skip_baseline, a.skip_lsoda,
                   [_cosim_spec(s) for s in a.cosim_steps.split(",")],
                   [float(s) for s in a.baseline_rtols.split(",") if s.strip()])


if __name__ == "__main__":
    main()

"""``frb-cosim modal``, ``frb-cosim campbell`` and ``frb-cosim stability`` subcommands (linear
rotor analysis; ``stability``: rotor in its floating ring bearings, docs/linear_stability.md)."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path


def _speeds(text: str) -> list[float]:
    out = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"--speeds: '{part}' is not a number (speeds in rad/s, comma separated)") from None
        if not math.isfinite(v):
            raise ValueError(f"--speeds: '{part}' is not finite")
        out.append(v)
    if not out:
        raise ValueError("--speeds: give at least one speed in rad/s, e.g. --speeds 0,5000,20000")
    return out


def _positive_int(value, name):
    try:
        n = int(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive integer, got {value!r}") from None
    if n < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return n


def cmd_modal(args) -> int:
    from fmu_rotor.modal import linear_model, modal_analysis
    from fmu_rotor.rotor_file import load_rotor_file

    definition = load_rotor_file(args.rotor_file)
    speeds = _speeds(args.speeds)
    n = _positive_int(args.modes, "--modes")
    model = linear_model(definition)
    result = []
    for s in speeds:
        modes = modal_analysis(model, s, n)
        result.append({"speed_rad_s": s, "modes": [m.as_dict() for m in modes]})
    if args.format == "json":
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for entry in result:
            s = entry["speed_rad_s"]
            print(f"speed {s:.1f} rad/s ({s * 30.0 / math.pi:.0f} rpm)")
            print(f"  {'mode':>4}  {'frequency_hz':>12}  {'whirl':>8}  {'log_dec':>9}")
            for k, m in enumerate(entry["modes"], 1):
                print(f"  {k:>4}  {m['frequency_hz']:12.2f}  {m['whirl']:>8}  {m['log_dec']:9.4f}")
    return 0


def _is_system_file(path) -> bool:
    """A system file has [components]; a rotor file has [shaft]."""
    import tomllib

    try:
        with open(path, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as exc:
        raise ValueError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    return "components" in doc


def cmd_campbell(args) -> int:
    """Campbell diagram of a rotor file (its linear [[bearing]] coefficients) or of a system file
    (``--bearings frb``, default: the floating ring bearings linearized as in ``stability``;
    ``--bearings linear``: its rotor file's coefficients), modes tracked by MAC."""
    import numpy as np

    from orchestrator.analysis.campbell import campbell_linear, system_campbell
    from orchestrator.analysis.campbell_plots import campbell_figure, mode_shapes_figure
    from fmu_rotor.rotor_file import load_rotor_file

    suffix = Path(args.plot).suffix.lower()
    if suffix not in (".png", ".pdf", ".svg"):
        raise ValueError(f"--plot: file must end in .png, .pdf or .svg, got '{args.plot}'")
    points = _positive_int(args.points, "--points")
    n = _positive_int(args.modes, "--modes")
    system = None
    if _is_system_file(args.file):
        from orchestrator.cosim.system_file import load_system_file
        from orchestrator.analysis.stability_map import system_stability_inputs

        system = load_system_file(args.file)
        definition, _, top = system_stability_inputs(system)
        bearings = args.bearings or "frb"
    else:
        definition = load_rotor_file(args.file)
        top = max(abs(definition.speed.end_speed), abs(definition.speed.start_speed))
        bearings = args.bearings or "linear"
        if bearings == "frb":
            raise ValueError(f"--bearings frb needs a system file (with FloatingRingBearing components); "
                             f"{args.file} is a rotor file")
    if args.max_speed is None:
        max_speed = top if top > 0 else 31416.0
    else:
        max_speed = float(args.max_speed)
    if not (math.isfinite(max_speed) and max_speed > 0):
        raise ValueError(f"--max-speed must be > 0 rad/s, got {args.max_speed!r}")
    if system is not None:
        data = system_campbell(system, bearings, max_speed, max(points, 2), n,
                               gravity=None if args.gravity is None else _system_g(system, args.gravity))
    else:
        data = campbell_linear(definition, np.linspace(0.0, max_speed, max(points, 2)), n)
    campbell_figure(data, speed_unit=args.speed_unit).savefig(args.plot, dpi=120)
    written = [args.plot]
    shape_speed = data.speeds[-1] if args.shape_speed is None else float(args.shape_speed)
    shapes = Path(args.plot).with_name(Path(args.plot).stem + "_mode_shapes" + suffix)
    mode_shapes_figure(data, shape_speed, n_modes=min(n, 4), speed_unit=args.speed_unit).savefig(shapes, dpi=120)
    written.append(str(shapes))
    doc = data.as_dict()
    doc["source_file"] = Path(args.file).name
    js = Path(args.plot).with_suffix(".json")
    with open(js, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=1)
    written.append(str(js))
    what = ("floating ring bearings linearized at each speed (inner and outer film, ring as a DOF), "
            f"g = {data.gravity:g} m/s^2" if bearings == "frb" else "the rotor file's linear bearing coefficients")
    print(f"Campbell diagram: {Path(args.file).name}, {len(data.speeds)} speeds up to "
          f"{data.speeds[-1] * 30 / math.pi:,.0f} rpm, {n} modes tracked by MAC; {what}")
    crit = data.critical_speeds(1.0)
    if crit:
        for cs in crit:
            print(f"  critical speed (forward mode {cs['mode']} crosses 1x): {cs['speed_rpm']:,.0f} rpm "
                  f"= {cs['frequency_hz']:.1f} Hz, log dec {cs['log_dec']:.3f}")
    else:
        print("  no forward mode crosses 1x in the speed range")
    # the step from rest has MAC ~0.5 (degenerate pairs there): not counted
    first = 2 if data.speeds[0] == 0.0 else 1
    low = np.nanmin(data.mac[first:]) if len(data.speeds) > first else 1.0
    if low < 0.5:
        print(f"  note: lowest MAC between neighbouring speeds {low:.2f}: two modes mix there (the "
              f"eigenvalue distance decided) or the grid is too coarse (raise --points)")
    print("wrote " + ", ".join(written))
    return 0


def _speed_grid(text, top: float):
    """--speeds: 'a,b,c' or 'START:STOP:N' (rad/s); default 40 speeds from top/40 to top."""
    import numpy as np

    if text is None:
        if not top > 0:
            raise ValueError("the rotor's run-up has no end speed: give --speeds (rad/s)")
        return np.linspace(top / 40.0, top, 40)
    if ":" in str(text):
        parts = str(text).split(":")
        if len(parts) != 3:
            raise ValueError(f"--speeds: '{text}' must be START:STOP:N (rad/s) or a comma list")
        try:
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise ValueError(f"--speeds: '{text}': START and STOP must be numbers (rad/s)") from None
        n = _positive_int(parts[2], "--speeds N")
        if not (math.isfinite(a) and math.isfinite(b) and 0 < a < b) and not (n == 1 and 0 < a):
            raise ValueError(f"--speeds: '{text}' needs 0 < START < STOP (rad/s)")
        return np.linspace(a, b, n)
    return np.array(_speeds(text))


def _system_g(system, override):
    """--gravity if given, else the system's own gravity (rotor file [gravity] = rings' gravity)."""
    from orchestrator.analysis.stability_map import system_gravity

    if override is None:
        return system_gravity(system)
    g = float(override)
    if not (math.isfinite(g) and g >= 0.0):
        raise ValueError(f"--gravity must be a finite number >= 0 m/s^2, got {override!r}")
    return g


def cmd_stability(args) -> int:
    import numpy as np
    from orchestrator.cosim.system_file import DEFAULT_SYSTEM_FILE, load_system_file

    from orchestrator.analysis.stability_map import (plot_stability_map, stability_map,
                                system_runup_acceleration, system_stability_inputs)

    path = Path(args.system_file) if args.system_file else DEFAULT_SYSTEM_FILE
    system = load_system_file(path)
    definition, bearings, top = system_stability_inputs(system)
    speeds = _speed_grid(args.speeds, top)
    n = _positive_int(args.modes, "--modes")
    g = _system_g(system, args.gravity)
    smap = stability_map(definition, bearings, speeds, gravity=g, n_modes=n)
    out = Path(args.out) if args.out else Path("results") / (path.stem + "_stability")
    out.mkdir(parents=True, exist_ok=True)
    doc = smap.as_dict()
    doc["system_file"] = str(path)
    ramp = system_runup_acceleration(system)
    if ramp:
        n_ef = smap.growth_efolds(ramp)
        doc["runup_acceleration_rad_s2"] = ramp
        doc["runup_growth_efolds"] = n_ef.tolist()
    with open(out / "stability.json", "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=1)
    if not args.no_plot:
        for ext in (".png", ".pdf"):
            plot_stability_map(smap, out / ("stability_map" + ext), n)
    print(f"stability map: {path.name}, {len(speeds)} speeds "
          f"{speeds[0] * 30 / math.pi:.0f} .. {speeds[-1] * 30 / math.pi:.0f} rpm, g = {g:g} m/s^2 "
          + ("(--gravity)" if args.gravity is not None else "(the system's: rotor file [gravity], rings' gravity)"))
    for st, load in smap.loads.items():
        print(f"  static load on {st}: ({load[0]:.4g}, {load[1]:.4g}) N")
    if smap.threshold is None:
        print("  stable over the whole speed range")
    else:
        m = smap.threshold_mode
        what = "" if m is None else (f" ({m.whirl} mode, {m.frequency_hz:.1f} Hz, whirl ratio "
                                     f"{m.whirl_ratio:.3f})")
        if smap.unstable_from_start:
            print(f"  unstable already at the lowest speed {smap.threshold * 30 / math.pi:.0f} rpm{what}")
        else:
            print(f"  threshold of instability {smap.threshold * 30 / math.pi:.0f} rpm "
                  f"({smap.threshold:.1f} rad/s){what}")
    if ramp:
        reach = []
        for level in (5.0, 10.0):
            above = np.nonzero(n_ef >= level)[0]
            reach.append(f"e^{level:g} at " + (f"{smap.speeds[above[0]] * 30 / math.pi:.0f} rpm"
                                               if above.size else "no speed of the map"))
        print(f"  along the run-up ({ramp:.4g} rad/s^2) a perturbation of the least stable mode "
              f"grows by {', '.join(reach)}")
    last = smap.points[-1]
    unstable = [m for m in last.modes if m.log_dec < 0]
    print(f"  at {last.speed * 30 / math.pi:.0f} rpm: {len(unstable)} of the first {n} modes unstable"
          + "".join(f"; {m.frequency_hz:.1f} Hz ratio {m.whirl_ratio:.3f} log dec {m.log_dec:.3f}"
                    for m in unstable))
    print(f"wrote {out / 'stability.json'}" + ("" if args.no_plot else f", {out / 'stability_map.png'}"))
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("modal", help="natural frequencies, whirl and log. decrement of a rotor file")
    p.add_argument("rotor_file", metavar="ROTOR_FILE")
    p.add_argument("--speeds", default="0", help="comma-separated shaft speeds in rad/s (default 0)")
    p.add_argument("--modes", default=6, help="number of lateral modes per speed (default 6)")
    p.add_argument("--format", choices=("table", "json"), default="table")
    p.set_defaults(func=cmd_modal)

    c = subparsers.add_parser(
        "campbell", help="Campbell diagram of a rotor file or of a system with its floating ring bearings",
        description="Damped natural frequencies against shaft speed, modes tracked by MAC, forward "
                    "critical speeds (1x crossings) marked and listed, log decrements, mode shapes. "
                    "ROTOR_FILE: the rotor file's linear [[bearing]] coefficients. SYSTEM_FILE: the "
                    "floating ring bearings linearized at each speed as in 'frb-cosim stability' "
                    "(--bearings frb, the default) or its rotor file's coefficients (--bearings linear). "
                    "Writes FILE, FILE's stem + '_mode_shapes' and FILE's stem + '.json'.")
    c.add_argument("file", metavar="ROTOR_FILE|SYSTEM_FILE")
    c.add_argument("--bearings", choices=("frb", "linear"), default=None,
                   help="bearing model: frb (system files' default) or linear (rotor files)")
    c.add_argument("--plot", required=True, metavar="FILE", help="output image (.png, .pdf, .svg)")
    c.add_argument("--max-speed", default=None, type=float,
                   help="highest speed in rad/s (default: the run-up's end speed)")
    c.add_argument("--speed-unit", choices=("rpm", "hz"), default="rpm", help="speed axis unit (default rpm)")
    c.add_argument("--shape-speed", default=None, type=float, metavar="RAD_S",
                   help="speed of the mode-shape plot in rad/s (default: the highest speed)")
    c.add_argument("--gravity", default=None, type=float, metavar="G",
                   help="--bearings frb: gravity along -y in m/s^2 (default: the system's own)")
    c.add_argument("--points", default=41, help="number of speeds (default 41)")
    c.add_argument("--modes", default=8, help="number of modes (default 8)")
    c.set_defaults(func=cmd_campbell)

    st = subparsers.add_parser(
        "stability", help="stability map of a system: log decrement of the first modes vs speed",
        description="Linearize each floating ring bearing of the system about its static equilibrium "
                    "(ring speed from the torque balance, static load = rotor weight share), couple the "
                    "films and rings to the rotor's FE model and compute eigenvalues, log decrements "
                    "and the threshold of instability at each speed (docs/linear_stability.md).")
    st.add_argument("system_file", nargs="?", default=None, metavar="SYSTEM_FILE",
                    help="system file (default: the embedded default turbocharger system)")
    st.add_argument("--speeds", default=None,
                    help="speeds in rad/s: comma list or START:STOP:N (default: 40 speeds up to the "
                         "run-up end speed)")
    st.add_argument("--gravity", default=None, type=float, metavar="G",
                    help="gravity along -y in m/s^2 for the static loads (default: the system's own, "
                         "i.e. its rotor file's [gravity], which must equal every bearing's gravity "
                         "parameter; none = 0 = unloaded, concentric films)")
    st.add_argument("--modes", default=6, help="number of modes reported per speed (default 6)")
    st.add_argument("--out", default=None, metavar="DIR",
                    help="output directory (default: results/<system name>_stability)")
    st.add_argument("--no-plot", action="store_true", help="write only stability.json")
    st.set_defaults(func=cmd_stability)

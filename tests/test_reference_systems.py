"""Helpers shared by the reference tests (no tests here): the [Schweizer] App. C.2.1 Laval rotor
in floating ring bearings as a system file text."""
from __future__ import annotations

import math
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAVAL_ROTOR = ROOT / "examples" / "laval_rotor.toml"

#: [Schweizer] App. C.2.1 bearings: D_i/D_o = 6/9.5 mm, B_i/B_o = 3.6/6.15 mm,
#: psi_i/psi_o = 3.8e-3/6.7e-3 (C = psi D/2), eta_i/eta_o = 0.01/0.015 Pa s.
LAVAL_FRB = {
    "inner.D": 6.0e-3, "inner.B": 3.6e-3, "inner.C": 3.8e-3 * 3.0e-3, "inner.eta": 0.01,
    "outer.D": 9.5e-3, "outer.B": 6.15e-3, "outer.C": 6.7e-3 * 4.75e-3, "outer.eta": 0.015,
}


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(float(v)) if isinstance(v, float) else str(v)


def laval_frb_text(*, stop_time=0.02, macro_step=1e-5, output_interval=1e-5, speed_hz=1000.0,
                   end_speed_hz=None, ramp_time=0.0, film_model="finite", bearing=None,
                   master=None, channels=("rotor.*", "lb.*", "rb.*"), rotor_file=LAVAL_ROTOR,
                   rotor=None) -> str:
    """The Laval rotor on two floating ring bearings at a fixed speed (or a ramp); ``bearing``
    and ``rotor``: extra parameters of both bearings / of the rotor."""
    w0 = 2 * math.pi * speed_hz
    w1 = 2 * math.pi * (speed_hz if end_speed_hz is None else end_speed_hz)
    bp = dict(LAVAL_FRB, film_model=film_model)
    bp.update(bearing or {})
    lines = ['title = "Laval rotor in floating ring bearings ([Schweizer] App. C.2.1), test system"',
             "[components.rotor]", 'fmu = "FlexibleRotor"', "[components.rotor.parameters]",
             f'rotor_file = "{rotor_file}"', f'"speed.start_speed" = {w0!r}',
             f'"speed.end_speed" = {w1!r}', f'"speed.ramp_time" = {float(ramp_time)!r}']
    lines += [f'"{k}" = {_toml_value(v)}' for k, v in (rotor or {}).items()]
    for name, station in (("lb", "left_bearing"), ("rb", "right_bearing")):
        lines += [f"[components.{name}]", 'fmu = "FloatingRingBearing"', f'station = "{station}"',
                  f"[components.{name}.parameters]"]
        lines += [f'"{k}" = {_toml_value(v)}' for k, v in bp.items()]
    lines += ["[simulation]", "start_time = 0.0", f"stop_time = {float(stop_time)!r}",
              f"macro_step = {float(macro_step)!r}", f"output_interval = {float(output_interval)!r}"]
    if master:
        lines.append("[master]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in master.items()]
    lines += ["[output]", "channels = [" + ", ".join(f'"{c}"' for c in channels) + "]"]
    return "\n".join(lines) + "\n"

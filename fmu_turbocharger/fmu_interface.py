"""The Turbocharger FMU interface: every variable declared once, from the exported system.

The variables follow from the system description (resources/system.json, made by ``frb-cosim
export-fmu``): the speed source's inputs (:mod:`.speed_sources`), per bearing component ``B`` the
housing inputs ``B.housing.x/y/vx/vy`` and its outputs ``B.<name>`` for the names of
:data:`.coupled_core.BEARING_OUTPUTS` (+ the means ``B.housing.Fx_mean/Fy_mean`` and the contact
flags), the rotor's ``omega``, ``phi`` and probe ``<probe>.x/.y``. Units and descriptions of the
bearing quantities are the bearing's own declaration (``fmu_bearing.bearing_params``), passed
in as ``bearing_specs``; this module imports nothing outside this package (it is vendored).
"""
from __future__ import annotations

from . import coupled_core, speed_sources

MODEL_IDENTIFIER = "Turbocharger"
SLAVE_ADAPTER = "fmu_slave:TurbochargerSlave"
#: largest host step [s] (issue 15: an engine co-simulation steps at 0.1 to 1 ms)
MAX_HOST_STEP = 1.0e-3
#: outputs of the torque balance (speed_source = "torque"), after the probes: (name, unit, description)
FRICTION_OUTPUTS = (
    ("bearing_friction.torque", "N.m", "braking torque of all bearings on the shaft in the last sub-step: "
                                       "-sum of the bearings' journal.torque at its start"),
    ("bearing_friction.power", "W", "bearing friction power, bearing_friction.torque * omega, at the end "
                                    "of the host step"),
)


def _variable(name, causality, variability, type_, unit, start, description, display_unit=None) -> dict:
    return {"name": name, "causality": causality, "variability": variability, "type": type_,
            "unit": unit, "start": start, "description": description, "display_unit": display_unit}


def variables(system: dict, bearing_specs: dict, starts: dict | None = None) -> list:
    """The FMU's variables in value-reference order: parameter ``housing_inputs_at``; inputs
    (speed source, per bearing the 4 housing inputs, ``oil.T``); Real outputs (``omega``,
    ``phi``, probes, per bearing BEARING_OUTPUTS then MEAN_OUTPUTS); Boolean outputs (per
    bearing BEARING_FLAGS). ``bearing_specs``: bearing quantity name -> (unit, display unit,
    description, start); ``starts``: output name -> start value (its value after
    initialization; default 0)."""
    starts = starts or {}
    V = _variable
    src = speed_sources.speed_source(system["rotor"]["parameters"]["speed_source"])
    out = [V("housing_inputs_at", "parameter", "fixed", "String", None, "step_start",
             "housing inputs: 'step_start' (the housing state at the host step start; position "
             "extrapolated with the velocity over the step) or 'step_end' (the state at the step end; "
             "cubic Hermite from the previous sample)")]
    for name, unit, disp, desc, start in src.inputs:
        out.append(V(name, "input", "continuous", "Real", unit, float(start), desc, disp))
    for b in system["bearings"]:
        B = b["component"]
        for q in coupled_core.HOUSING_INPUTS:
            unit, disp, desc, start = bearing_specs[q]
            out.append(V(f"{B}.{q}", "input", "continuous", "Real", unit, float(start), f"bearing {B}: {desc}", disp))
    unit, disp, desc, start = bearing_specs["oil.T"]
    out.append(V("oil.T", "input", "continuous", "Real", unit, float(start),
                 f"{desc}, for every bearing (used by those with viscosity_model = vogel)", disp))
    r = system["rotor"]
    out.append(V("omega", "output", "continuous", "Real", "rad/s", float(starts.get("omega", 0.0)),
                 "shaft speed at the end of the host step", "rpm"))
    out.append(V("phi", "output", "continuous", "Real", "rad", float(starts.get("phi", 0.0)),
                 "shaft rotation angle since the start of the simulation"))
    for p in r["probe_names"]:
        for q in ("x", "y"):
            n = f"{p}.{q}"
            out.append(V(n, "output", "continuous", "Real", "m", float(starts.get(n, 0.0)),
                         f"probe {p}: rotor displacement {q} at the end of the host step", "um"))
    if src.rotor_speed_source == "torque":
        for n, unit, desc in FRICTION_OUTPUTS:
            out.append(V(n, "output", "continuous", "Real", unit, float(starts.get(n, 0.0)), desc))
    for b in system["bearings"]:
        B = b["component"]
        for q in coupled_core.BEARING_OUTPUTS:
            unit, disp, desc, _start = bearing_specs[q]
            n = f"{B}.{q}"
            out.append(V(n, "output", "continuous", "Real", unit, float(starts.get(n, 0.0)),
                         f"bearing {B}: {desc}, at the end of the host step", disp))
        for q, base in zip(coupled_core.MEAN_OUTPUTS, ("housing.Fx", "housing.Fy")):
            unit, disp, desc, _start = bearing_specs[base]
            n = f"{B}.{q}"
            out.append(V(n, "output", "continuous", "Real", unit, float(starts.get(n, 0.0)),
                         f"bearing {B}: {desc}, mean over the host step (trapezoidal rule over the "
                         f"sub-steps: the impulse over the step divided by its length)", disp))
    for b in system["bearings"]:
        B = b["component"]
        for q in coupled_core.BEARING_FLAGS:
            _unit, _disp, desc, _start = bearing_specs[q]
            n = f"{B}.{q}"
            out.append(V(n, "output", "discrete", "Boolean", None, bool(starts.get(n, False)),
                         f"bearing {B}: {desc}, at the end of the host step"))
    return out


MODEL_DESCRIPTION_HTML = """
<h2>Model</h2>
<p>A turbocharger rotor (Timoshenko finite elements, wheels, unbalance; the FlexibleRotor FMU's core)
in its floating ring bearings (the FloatingRingBearing FMU's core, one per bearing), coupled inside
this FMU exactly as the frb-cosim master couples the three FMUs: at the system's macro step
<i>h</i>, Gauss-Seidel with the rotor first; the rotor takes each bearing's force and its
linearization (dF/dx, dF/dv, drift) at the step start and treats the films linear-implicitly,
the bearings take the journal motion and speed at the step end (<code>inputs_at = "step_end"</code>),
with the [master] extrapolation of the system file. No FMI call happens between the cores.</p>
<h3>Host step</h3>
<p>The host may step this FMU at any communication step <i>H</i> from <i>h</i> up to 1 ms. Each
<code>fmi2DoStep</code> takes sub-steps of <i>h</i>; when <i>H</i> is not a multiple of <i>h</i> the last sub-step
is the shorter remainder and the sub-step grid starts again at the end of the host step (the rotor
then refactorizes its step matrices for that length and the bearings' step linearization restarts,
which costs time but not accuracy). A host step below <i>h</i> or above 1 ms is refused: logged error
naming the step, fmi2Discard. All outputs are the values at the end of the host step;
<code>B.housing.Fx_mean</code>/<code>Fy_mean</code> are the mean housing force over it (the impulse
divided by <i>H</i>), which an engine-block model that integrates the force should take at large <i>H</i>:
the end value samples a force that carries the synchronous frequency (up to 3.3 kHz) at 1 kHz.</p>
<h3>Inputs</h3>
<ul>
<li><code>B.housing.x/y/vx/vy</code>: motion of bearing <code>B</code>'s housing. Parameter
<code>housing_inputs_at = "step_start"</code> (default, a Jacobi host such as libcosim or fmpy): the value set
before <code>fmi2DoStep(t, H)</code> is the state at <i>t</i>, the position is extrapolated as x + v s over the
step and the velocity held; <code>"step_end"</code> (a Gauss-Seidel host that steps the housing's model first):
the state at <i>t</i> + <i>H</i>, cubic Hermite from the previous sample.</li>
<li><code>omega_in</code> (systems whose rotor has <code>speed_source = "input"</code>): the shaft speed at the
end of the host step, linear in time over the sub-steps from the speed at the step start.</li>
<li><code>turbine.torque</code>, <code>compressor.torque</code> [N m] (systems whose rotor has
<code>speed_source = "torque"</code>: the speed from the torque balance J_p d&Omega;/dt = T_turbine -
T_compressor + &Sigma; journal.torque, starting at the rotor's <code>speed.start_speed</code>): the drive
torque and the compressor's load torque (positive braking) at the end of the host step, linear in time
over the sub-steps from their values at the step start; outputs <code>bearing_friction.torque</code>
(positive braking) and <code>bearing_friction.power</code>.</li>
<li><code>oil.T</code>: oil temperature for bearings with <code>viscosity_model = "vogel"</code>.</li>
</ul>
<p>A non-finite input is rejected (logged error naming the variable; the next fmi2DoStep returns
fmi2Discard).</p>
"""


def bearing_specs_of(bearing_params) -> dict:
    """name -> (unit, display unit, description, default) of the bearing's declared quantities."""
    return {s.name: (s.unit, s.display_unit, s.description, s.default)
            for s in tuple(bearing_params.INPUTS) + tuple(bearing_params.OUTPUTS)}


def initial_outputs(system: dict, rotor_path, rotor_pkg, bearing_pkg) -> dict:
    """Output name -> value after initialization with the default inputs (the start values)."""
    core = coupled_core.TurbochargerCore(system, rotor_path, rotor_pkg, bearing_pkg)
    core.reset(float(system["start_time"]), (), None, 373.15)
    starts = {"omega": core.omega, "phi": core.phi}
    if core.torque_mode:
        starts["bearing_friction.torque"], starts["bearing_friction.power"] = core.friction_outputs()
    for p, xy in zip(core.probe_names, core.probe_displacements()):
        starts[f"{p}.x"], starts[f"{p}.y"] = float(xy[0]), float(xy[1])
    names = coupled_core.BEARING_OUTPUTS + coupled_core.MEAN_OUTPUTS
    for x, row, flags in zip(core.bearings, core.bearing_outputs(), core.bearing_flags()):
        for n, v in zip(names, row):
            starts[f"{x.name}.{n}"] = float(v)
        for n, v in zip(coupled_core.BEARING_FLAGS, flags):
            starts[f"{x.name}.{n}"] = bool(v)
    return starts


def build_definition(system: dict) -> dict:
    """Everything the FMU build needs, as plain data (the fields of
    ``orchestrator.fmi.FmuBuildSpec``; build time only, in the repository). ``system``: the
    description of ``orchestrator.cosim.fmu_export.system_description``, with the rotor file's
    path under ``rotor_file`` (shipped as resources/rotor.toml, not stored in system.json)."""
    import json
    from pathlib import Path

    import fmu_bearing
    import fmu_rotor
    from fmu_bearing import bearing_params

    system = dict(system)
    rotor_file = Path(system.pop("rotor_file"))
    starts = initial_outputs(system, rotor_file, fmu_rotor, fmu_bearing)
    decl = variables(system, bearing_specs_of(bearing_params), starts)
    here = Path(__file__).resolve().parent
    bearings = ", ".join(f"<code>{b['component']}</code> (station {b['station']})" for b in system["bearings"])
    h = system["macro_step"]
    return dict(
        model_identifier=MODEL_IDENTIFIER,
        slave_adapter=SLAVE_ADAPTER,
        core_packages=(here, Path(fmu_rotor.__file__).resolve().parent, Path(fmu_bearing.__file__).resolve().parent),
        variables=tuple(decl),
        model_description_html=MODEL_DESCRIPTION_HTML
        + f"<h3>This system</h3><p>{system.get('title') or 'untitled'}: system step h = {h!r} s, "
          f"[master] extrapolation = {system['master']['extrapolation']}, linear_implicit = "
          f"{str(system['master']['linear_implicit']).lower()}; speed source "
          f"<code>{system['rotor']['parameters']['speed_source']}</code>; bearings {bearings}; rotor file "
          f"<code>{rotor_file.name}</code> shipped as <code>resources/{coupled_core.ROTOR_RESOURCE}</code>, "
          f"the system (rotor and bearing parameters, master settings) as "
          f"<code>resources/{coupled_core.SYSTEM_RESOURCE}</code>.</p>",
        description="Turbocharger rotor in floating ring bearings, coupled inside one FMU (frb-cosim export-fmu)",
        extra_resources={coupled_core.ROTOR_RESOURCE: rotor_file,
                         coupled_core.SYSTEM_RESOURCE: json.dumps(system, indent=1, sort_keys=True).encode()},
        build_options={"system_resource": coupled_core.SYSTEM_RESOURCE, "starts": starts,
                       "rotor_resource": coupled_core.ROTOR_RESOURCE, "max_host_step": MAX_HOST_STEP},
        default_experiment={"startTime": float(system["start_time"]),
                            "stopTime": float(system["start_time"]) + 0.01, "stepSize": max(h, 1e-4)},
    )

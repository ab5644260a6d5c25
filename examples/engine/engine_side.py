"""Engine side of a turbocharger co-simulation, as an FMI 2.0 co-simulation FMU (pythonfmu).

A mean-value engine model reduced to what the turbocharger rotor and its bearings see of it, for
a four-stroke four-cylinder engine at a constant crank speed n [rpm]:

* turbine drive torque with the exhaust pulsation: the four cylinders blow down one after the
  other, two pulses per crank revolution, so the pulsation's fundamental is the 2nd engine
  order, f_2 = 2 n / 60 [Hz]:

      T_t(t) = T_mean (1 + a sin(2 pi f_2 t))

* compressor load torque from the fan law of a compressor at a fixed operating line (torque
  counted positive when it brakes the shaft), with Omega the turbocharger speed input:

      T_c = k_c Omega^2

  (at the start time, before a host has given a speed, Omega = ``compressor.omega_start``);

* engine-block vibration at the 2nd engine order (the free mass forces of an inline four act
  at the 2nd order, vertically): both bearing housings move rigidly with the block,

      x_h = A cos(beta) sin(2 pi f_2 t),  y_h = A sin(beta) sin(2 pi f_2 t)

  (beta = pi / 2: vertical), with the velocities their exact derivatives. The bearings' forces on
  the housings come back as inputs and are summed into the force on the block.

Outputs are evaluated at the end of each step (the time the master's next component step ends
at). The turbocharger's shaft spin is about +z, x toward y: a turbine torque > 0 accelerates it.

This script imports nothing from frb-cosim; build it with
``python -m pythonfmu build -f engine_side.py`` (examples/engine/README.md).
"""
import math

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import ScalarVariable

#: The bearing components whose housings the engine block carries (the system files' names).
BEARINGS = ("compressor_bearing", "turbine_bearing")

#: Units used below: name -> (base-unit exponents, factor) for the modelDescription's UnitDefinitions.
UNITS = {
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "N.m.s2": ({"kg": 1, "m": 2}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "m": ({"m": 1}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rpm": ({"rad": 1, "s": -1}, 2.0 * math.pi / 60.0),
    "Hz": ({"s": -1}, 1.0),
    "1": ({}, 1.0),
}

#: Parameters: (name, unit, default, description).
PARAMETERS = (
    ("engine.speed", "rpm", 3000.0, "crank speed of the engine (four-stroke, four cylinders)"),
    ("turbine.torque_mean", "N.m", 0.02, "mean turbine drive torque T_mean"),
    ("turbine.pulsation", "1", 0.3,
     "relative amplitude a of the exhaust pulsation of the turbine torque at the 2nd engine order"),
    ("compressor.k", "N.m.s2", 1e-10, "compressor load law T_c = k_c Omega^2"),
    ("compressor.omega_start", "rad/s", 0.0,
     "turbocharger speed of the compressor law at the start time (a host may exit this FMU's "
     "initialization before it knows the speed: set the turbocharger's start speed)"),
    ("housing.amplitude", "m", 2e-6, "amplitude A of the engine-block vibration at the 2nd engine order"),
    ("housing.direction", "rad", math.pi / 2,
     "direction beta of the block vibration from the x axis (pi/2: vertical, y)"),
)


class _UnitReal(Real):
    """A pythonfmu Real with a unit attribute (pythonfmu 0.7 has none)."""

    def __init__(self, name, unit, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        parent = ScalarVariable.to_xml(self)
        attrib = {"unit": self.unit}
        if self.start is not None:
            attrib["start"] = f"{self.start:.16g}"
        parent.append(parent.makeelement("Real", attrib))
        return parent


class EngineSideFmu(Fmi2Slave):
    """Turbine and compressor torques and the housing motion of a four-cylinder engine."""

    author = "frb-cosim examples"
    description = ("Engine side of a turbocharger: turbine torque with the 2nd-order exhaust pulsation, "
                   "compressor torque k_c Omega^2, engine-block vibration at the 2nd engine order on "
                   "the bearing housings")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v = {}
        self.error = ""
        for name, unit, default, desc in PARAMETERS:
            self._add(name, unit, Fmi2Causality.parameter, desc, start=default,
                      variability=Fmi2Variability.fixed)
        self._add("tc.omega", "rad/s", Fmi2Causality.input,
                  "turbocharger shaft speed Omega (spin about +z)", start=0.0)
        for b in BEARINGS:
            self._add(f"{b}.Fx", "N", Fmi2Causality.input, f"{b}: force of the bearing on its housing, x",
                      start=0.0)
            self._add(f"{b}.Fy", "N", Fmi2Causality.input, f"{b}: force of the bearing on its housing, y",
                      start=0.0)
        self._add("turbine.torque", "N.m", Fmi2Causality.output,
                  "turbine drive torque on the shaft (positive: accelerating)")
        self._add("compressor.torque", "N.m", Fmi2Causality.output,
                  "compressor load torque on the shaft (positive: braking)")
        self._add("engine.order2_frequency", "Hz", Fmi2Causality.output,
                  "frequency f_2 = 2 n / 60 of the 2nd engine order (pulsation and vibration)")
        for b in BEARINGS:
            for k, unit, what in (("x", "m", "displacement x"), ("y", "m", "displacement y"),
                                  ("vx", "m/s", "velocity x"), ("vy", "m/s", "velocity y")):
                self._add(f"{b}.{k}", unit, Fmi2Causality.output, f"{b}: housing {what} (engine block)")
        self._add("block.Fx", "N", Fmi2Causality.output, "sum of the bearings' forces on the block, x")
        self._add("block.Fy", "N", Fmi2Causality.output, "sum of the bearings' forces on the block, y")

    def _add(self, name, unit, causality, description, start=None, variability=None):
        initial = Fmi2Initial.exact if causality == Fmi2Causality.output else None
        self.v[name] = 0.0 if start is None else float(start)
        self.register_variable(_UnitReal(
            name, unit, start=start, causality=causality, description=description, initial=initial,
            variability=variability or Fmi2Variability.continuous,
            getter=lambda n=name: self.v[n], setter=lambda x, n=name: self.v.__setitem__(n, x)))

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        units = root.makeelement("UnitDefinitions", {})
        for name, (base, factor) in UNITS.items():
            u = units.makeelement("Unit", {"name": name})
            attrib = {k: str(e) for k, e in base.items()}
            if factor != 1.0:
                attrib["factor"] = f"{factor:.16g}"
            u.append(u.makeelement("BaseUnit", attrib))
            units.append(u)
        root.insert(1, units)  # after CoSimulation (FMI 2.0 schema order)
        return root

    def _check(self):
        p = self.v
        bad = [n for n, *_ in PARAMETERS if not math.isfinite(p[n])]
        if bad:
            return f"parameter {bad[0]} = {p[bad[0]]} is not finite"
        if p["engine.speed"] < 0.0:
            return f"engine.speed = {p['engine.speed']} rpm must be >= 0"
        if p["housing.amplitude"] < 0.0:
            return f"housing.amplitude = {p['housing.amplitude']} m must be >= 0"
        if p["compressor.omega_start"] < 0.0:
            return f"compressor.omega_start = {p['compressor.omega_start']} rad/s must be >= 0"
        if p["compressor.k"] < 0.0:
            return f"compressor.k = {p['compressor.k']} N.m.s2 must be >= 0"
        return ""

    def _evaluate(self, t, omega=None):
        p = self.v
        f2 = 2.0 * p["engine.speed"] / 60.0
        w = 2.0 * math.pi * f2
        s, c = math.sin(w * t), math.cos(w * t)
        p["engine.order2_frequency"] = f2
        p["turbine.torque"] = p["turbine.torque_mean"] * (1.0 + p["turbine.pulsation"] * s)
        p["compressor.torque"] = p["compressor.k"] * (p["tc.omega"] if omega is None else omega) ** 2
        a, beta = p["housing.amplitude"], p["housing.direction"]
        ax, ay = a * math.cos(beta), a * math.sin(beta)
        fx = fy = 0.0
        for b in BEARINGS:
            p[b + ".x"], p[b + ".y"] = ax * s, ay * s
            p[b + ".vx"], p[b + ".vy"] = ax * w * c, ay * w * c
            fx += p[b + ".Fx"]
            fy += p[b + ".Fy"]
        p["block.Fx"], p["block.Fy"] = fx, fy

    def exit_initialization_mode(self):
        self.error = self._check()
        if self.error:
            self.log(self.error, Fmi2Status.error)
            return
        # an input still 0 at initialization has not been given: the law takes the start speed
        self._evaluate(self.t0, self.v["tc.omega"] or self.v["compressor.omega_start"])

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.t0 = float(start_time or 0.0)

    t0 = 0.0

    def do_step(self, current_time, step_size):
        if self.error:
            self.log(self.error, Fmi2Status.error)
            return False
        if not math.isfinite(self.v["tc.omega"]):
            self.log(f"input tc.omega = {self.v['tc.omega']} at t = {current_time} s is not finite",
                     Fmi2Status.error)
            return False
        self._evaluate(current_time + step_size)
        return True

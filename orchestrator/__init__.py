"""Co-simulation master and tools around the FMUs (FMI, no physics of its own).

Layers, each importing only those before it: the physics packages ``fmu_bearing`` and
``fmu_rotor``; :mod:`.fmi` (FMU declaration mapping, slave base, vendoring, builder, registry);
:mod:`.cosim` (system file, wiring, master, results); :mod:`.reference`, :mod:`.analysis`,
:mod:`.study`, :mod:`.interop`; :mod:`.cli` on top.
"""

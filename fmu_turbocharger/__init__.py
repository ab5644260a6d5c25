"""The coupled turbocharger: the rotor core and its bearing cores stepped together (no FMI).

``coupled_core.TurbochargerCore`` steps ``fmu_rotor``'s RotorCore and ``fmu_bearing``'s
FloatingRingBearingCore with the master's Gauss-Seidel linear-implicit coupling at the system's
macro step; ``fmu_interface``/``fmu_slave`` make it the Turbocharger FMU (docs/fmu_export.md).
The package imports the two core packages it is given (the repository's, or the copies vendored
into the FMU), never by name.
"""

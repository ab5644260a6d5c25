"""The co-simulation: system file, automatic wiring, master algorithms and loop, the fmpy
runner of one FMU, and the results file.
"""

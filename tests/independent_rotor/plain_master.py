"""A plain fixed-step co-simulation master over fmpy's FMU2Slave, as an ordinary host runs one:
zero-order hold, no iteration, no extrapolation, no knowledge of the FMUs' physics. Its own code,
nothing of frb-cosim's master.

    m = PlainMaster(h)
    m.add("rotor", fmu_path, parameters={...})
    m.connect("rotor", "disc.x", "left", "shaft.x")
    m.run(stop_time, order=["rotor", "left", "right"], algorithm="jacobi" | "gauss-seidel",
          record={"rotor": ["disc.x", ...]}, every=k)

Jacobi: every FMU steps from the values all outputs had at the step start. Gauss-Seidel: the
FMUs step one after another in ``order``, each seeing the outputs of those already stepped.
A doStep status other than fmi2OK ends the run: ``run`` returns the recorded rows so far and
the failure (time, component, status).
"""
from __future__ import annotations

import fmpy
import numpy as np
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)


class PlainMaster:
    def __init__(self, h: float):
        self.h = h
        self.fmus = {}
        self.vr = {}
        self.connections = []
        self.messages = []

    def add(self, name, path, parameters=None):
        md = fmpy.read_model_description(path)
        unzipped = fmpy.extract(path)
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)

        def log(env, instance, status, category, message):
            self.messages.append((name, int(status), message.decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._keep = getattr(self, "_keep", []) + [cb]  # the callbacks must outlive the instance
        s.instantiate(callbacks=cb, loggingOn=True)
        self.vr[name] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        for k, v in (parameters or {}).items():
            ref, typ = self.vr[name][k]
            {"Real": s.setReal, "Boolean": s.setBoolean, "String": s.setString,
             "Integer": s.setInteger}[typ]([ref], [v])
        self.fmus[name] = s

    def connect(self, src, src_var, dst, dst_var):
        self.connections.append((src, self.vr[src][src_var][0], dst, self.vr[dst][dst_var][0]))

    def _transfer(self, to=None):
        for src, sv, dst, dv in self.connections:
            if to is None or dst == to:
                self.fmus[dst].setReal([dv], self.fmus[src].getReal([sv]))

    def run(self, stop_time, order, algorithm="jacobi", record=None, every=1):
        for s in self.fmus.values():
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        self._transfer()
        for s in self.fmus.values():
            s.exitInitializationMode()
        rec = [(c, [self.vr[c][v][0] for v in vs]) for c, vs in (record or {}).items()]
        rows, failure = [], None
        n = int(round(stop_time / self.h))

        def sample(t):
            rows.append([t] + [x for c, refs in rec for x in self.fmus[c].getReal(refs)])

        for k in range(n):
            t = k * self.h
            if k % every == 0:
                sample(t)
            if algorithm == "jacobi":
                self._transfer()
            for name in order:
                if algorithm != "jacobi":
                    self._transfer(to=name)
                try:
                    self.fmus[name].doStep(currentCommunicationPoint=t, communicationStepSize=self.h)
                except FMICallException as exc:
                    failure = (t, name, exc.status)
                    break
            if failure:
                break
        else:
            sample(n * self.h)
        return np.array(rows), failure

    def close(self):
        for s in self.fmus.values():
            try:
                s.terminate()
            except FMICallException:
                pass
            s.freeInstance()

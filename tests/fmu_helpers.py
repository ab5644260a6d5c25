"""Helpers shared by the FMU tests (test_fmu_rotor_fmu.py, test_fmu_bearing_fmu.py).

* :func:`fmu_cache_env` -- module-scoped fixture pointing the FMUs' stable core cache
  (``FRB_COSIM_FMU_CACHE``) at a session temp dir while the module runs (restored after it);
  import it into a test module to use it.
* :class:`Inst` -- one FMU instance through fmpy's ``FMU2Slave`` with a capturing logger; steps
  on the grid t_k = k h like ``fmpy.simulate_fmu`` and returns the fmi2Status instead of raising.
* :data:`CLEAN_PRELUDE` and :func:`run_clean` -- run a script in a clean interpreter in which
  this project is not importable (``python -I -S`` plus an import blocker).
"""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

CACHE_ENV = "FRB_COSIM_FMU_CACHE"
#: a developer's persistent cache root for the tests' FMU builds and vendored cores (both keyed by
#: content hash, so reusing them is safe); unset: a fresh session temp dir, as CI runs
TEST_CACHE_ENV = "FRB_COSIM_TEST_CACHE"


def cache_root(tmp_path_factory):
    """Root of the tests' FMU caches: $FRB_COSIM_TEST_CACHE, else the session temp dir."""
    root = os.environ.get(TEST_CACHE_ENV)
    return Path(root).expanduser() if root else tmp_path_factory.getbasetemp()


@pytest.fixture(scope="module")
def fmu_cache_env(tmp_path_factory):
    """Point the FMUs' stable core cache at a session temp dir (read at instantiation) while
    the requesting test module runs."""
    base = cache_root(tmp_path_factory) / "frb_fmu_cache"
    old = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(base)
    yield base
    if old is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = old


def built_bearing_fmu(tmp_path_factory) -> str:
    """FloatingRingBearing.fmu built once per session (in the session temp dir); use it under the
    :func:`fmu_cache_env` fixture."""
    from orchestrator.fmi.registry import build_registered

    out = tmp_path_factory.getbasetemp() / "bearing_fmu"
    path = out / "FloatingRingBearing.fmu"
    if not path.is_file():
        assert build_registered("bearing", out) == path
    return str(path)


class Inst:
    """An FMU instance through fmpy's FMU2Slave, with a capturing logger.

    Parameters are set by type (``strings``, ``integers``, ``booleans``, ``reals``) before
    initialization; ``h`` is the communication step of :meth:`step`.
    """

    def __init__(self, md, unzipped, name, *, strings=None, integers=None, booleans=None, reals=None,
                 init=True, h=1e-5):
        self.msgs = []

        def log(env, inst, status, category, message):
            self.msgs.append((int(status), message.decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb  # keep the callbacks alive
        self.h = h
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                           modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.s.instantiate(callbacks=cb, loggingOn=True)
        self.set_status = []  # statuses of the parameter setters (0 = OK)
        for setter, values in ((self.s.setString, strings), (self.s.setInteger, integers),
                               (self.s.setBoolean, booleans), (self.s.setReal, reals)):
            for k, v in (values or {}).items():
                self.set_status.append(self._call(setter, [self.vr[k]], [v]))
        self.k = 0
        self.init_status = None
        if init:
            self.s.setupExperiment(startTime=0.0)
            self.s.enterInitializationMode()
            self.init_status = self._call(self.s.exitInitializationMode)

    @staticmethod
    def _call(fn, *args):
        try:
            fn(*args)
        except FMICallException as exc:
            return exc.status
        return 0

    def set(self, **named):
        """setReal by name, ``__`` standing for ``.``; returns the fmi2Status."""
        return self.set_many({k.replace("__", "."): v for k, v in named.items()})

    def set_many(self, values):
        return self._call(self.s.setReal, [self.vr[k] for k in values], list(values.values()))

    def step(self):
        """One doStep on the grid t_k = k h (as fmpy.simulate_fmu); the fmi2Status, 0 = OK."""
        t0, t1 = self.k * self.h, (self.k + 1) * self.h
        try:
            self.s.doStep(t0, t1 - t0)
        except FMICallException as exc:
            return exc.status
        self.k += 1
        return 0

    def out(self):
        """All Real outputs, in modelDescription order."""
        return np.array(self.s.getReal([self.vr[n] for n in self.outputs]))

    def real(self, name):
        return self.s.getReal([self.vr[name]])[0]

    def boolean(self, name):
        return bool(self.s.getBoolean([self.vr[name]])[0])

    def errors(self):
        return [m for st, m in self.msgs if st >= 3]

    def warnings(self):
        return [m for st, m in self.msgs if st == 1]

    def close(self):
        try:
            self.s.terminate()
        except FMICallException:
            pass
        self.s.freeInstance()


CLEAN_PRELUDE = textwrap.dedent(r"""
    # Run with `python -I -S`: no cwd/PYTHONPATH/user site, and no site module, so no .pth file
    # (pip install -e puts the repository on the path through one) and no sitecustomize. The
    # site-packages directories of the interpreter that runs the tests -- those of its virtual
    # environment if it runs in one; under -S, sysconfig would name the base interpreter's --
    # come from run_clean (FRB_CLEAN_SITE_DIRS) and are added as plain path entries, and a
    # meta-path hook makes the project's packages unimportable even if they were installed there
    # non-editable.
    import os, sys, sysconfig
    _dirs = [d for d in os.environ.get("FRB_CLEAN_SITE_DIRS", "").split(os.pathsep) if d]
    for p in _dirs or [sysconfig.get_paths()[k] for k in ("purelib", "platlib")]:
        if p not in sys.path:
            sys.path.append(p)
    BLOCKED = {"fmu_rotor", "fmu_bearing", "orchestrator"}

    class Block:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"blocked: {name}", name=name)
            return None

    sys.meta_path.insert(0, Block)
    for name in BLOCKED:
        try:
            __import__(name)
        except ModuleNotFoundError:
            pass
        else:
            raise SystemExit(f"{name} is importable")
""")


def site_dirs() -> list:
    """The site-packages directories of this interpreter (of its virtual environment when it runs
    in one), without the user site."""
    import site
    import sysconfig

    dirs = list(site.getsitepackages()) if hasattr(site, "getsitepackages") else []
    for key in ("purelib", "platlib"):
        p = sysconfig.get_paths()[key]
        if p not in dirs:
            dirs.append(p)
    return [d for d in dirs if os.path.isdir(d)]


def run_clean(script_text, args, tmp_path, cache, *, env_extra=None, timeout=240):
    """Run ``script_text`` (which should start with CLEAN_PRELUDE) in a clean interpreter in
    ``tmp_path`` with ``FRB_COSIM_FMU_CACHE=cache``; returns the CompletedProcess. The child sees
    the site-packages of this interpreter (also in a virtual environment) and nothing of the
    user's PYTHONPATH, user site or site customisations."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env[CACHE_ENV] = str(cache)
    env["FRB_CLEAN_SITE_DIRS"] = os.pathsep.join(site_dirs())
    env.update(env_extra or {})
    script = tmp_path / "clean_run.py"
    script.write_text(script_text)
    return subprocess.run([sys.executable, "-I", "-S", str(script), *map(str, args)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=timeout)

"""Session-wide test settings.

Fast exit: many tests load FMUs into the pytest process, among them PythonFMU FMUs built with
plain ``pythonfmu build`` (test_cosim_run's structure FMU), whose binary keeps PythonFMU 0.7.0's
use-after-free at exit (orchestrator/fmi/pythonfmu_exit_fix.py; our own FMUs carry the
mended binary).  It can abort with "corrupted double-linked list", which would turn a green run
into exit code 134.  Once pytest has written every report, the process exits with pytest's own
status without running the finalizers.  FRB_COSIM_NO_FAST_EXIT=1 turns this off.
"""
import os
import sys

import pytest

from fmu_helpers import cache_root, fmu_cache_env  # noqa: F401 - the FMU core cache fixture, for every test module

_STATUS = {}


@pytest.fixture(scope="session")
def env(tmp_path_factory):
    """Build caches of the co-simulation tests: the built-in FMUs and their extracted cores go
    to session temp dirs shared by every module that asks (built once per session), not to
    the user's ~/.cache."""
    base = cache_root(tmp_path_factory)
    keys = {"FRB_COSIM_FMU_CACHE": str(base / "cosim_cores"), "FRB_COSIM_BUILD_CACHE": str(base / "cosim_fmus")}
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update(keys)
    yield keys
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    _STATUS["code"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if "code" in _STATUS and os.environ.get("FRB_COSIM_NO_FAST_EXIT") != "1" \
            and "fmpy.fmi2" in sys.modules:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_STATUS["code"])

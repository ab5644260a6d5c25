"""fmu_bearing.numba_source_stamp: numba cache entries that follow the sources compiled into them.

A kernel that calls a kernel of another module has the callee (and its constants) compiled into
its cache entry, which numba stamps with the caller's file alone. The control case shows the
stale entry numba then loads; the registered case shows the recompilation.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

CALLEE = """
from numba import njit

SCALE = {scale}


@njit(cache=True)
def f(x):
    return SCALE * x
"""

CALLER = """
from numba import njit

from .callee import f


@njit(cache=True)
def g(x):
    return f(x) + 1.0
"""


def _package(root: Path, name: str, registered: bool) -> Path:
    pkg = root / name
    pkg.mkdir()
    init = ""
    if registered:
        init = ("from fmu_bearing.numba_source_stamp import register_source_tree\n"
                "assert register_source_tree(__path__[0], __path__)\n")
    (pkg / "__init__.py").write_text(init)
    (pkg / "callee.py").write_text(CALLEE.format(scale=2.0))
    (pkg / "caller.py").write_text(CALLER)
    return pkg


def _run(root: Path, name: str) -> tuple[float, int]:
    """g(1.0) and the number of its cache hits, in a fresh process."""
    code = textwrap.dedent(f"""
        import {name}.caller as c
        y = c.g(1.0)
        print(y, c.g.stats.cache_hits.get(c.g.signatures[0], 0))
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(root), str(REPO)]))
    env.pop("NUMBA_CACHE_DIR", None)
    p = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    y, hits = p.stdout.split()
    return float(y), int(hits)


@pytest.mark.slow
@pytest.mark.parametrize("registered", [False, True])
def test_a_change_in_the_callee_module_alone_reaches_the_cached_caller(tmp_path, registered):
    name = f"stamp_pkg_{'reg' if registered else 'plain'}"
    pkg = _package(tmp_path, name, registered)
    assert _run(tmp_path, name) == (3.0, 0)  # compiled and saved
    assert _run(tmp_path, name) == (3.0, 1)  # loaded from the cache
    (pkg / "callee.py").write_text(CALLEE.format(scale=5.0))  # the caller's file is unchanged
    y, hits = _run(tmp_path, name)
    if registered:
        assert (y, hits) == (6.0, 0)  # recompiled with the new constant
        assert _run(tmp_path, name) == (6.0, 1)  # and cached again
    else:
        assert (y, hits) == (3.0, 1)  # numba alone: the stale entry, old constant compiled in


def test_the_bearing_and_reference_kernels_are_stamped_with_their_sources():
    import fmu_bearing
    import fmu_rotor
    from fmu_bearing import numba_source_stamp as ns
    from fmu_bearing.ring import kernels as rk
    from orchestrator.reference import kernels as reference

    bearing = Path(fmu_bearing.__file__).resolve().parent
    for kernel, sources in ((rk.step_kernel, {bearing}),
                            (reference.rhs_kernel, {bearing, Path(fmu_rotor.__file__).resolve().parent,
                                                    Path(reference.__file__).resolve()})):
        loc = kernel._cache._impl.locator
        assert isinstance(loc, ns.SourceTreeLocator)
        assert {Path(s) for s in loc._sources} == sources
        inner, digest = loc.get_source_stamp()
        assert inner == loc._inner.get_source_stamp() and digest == ns.source_digest(loc._sources)

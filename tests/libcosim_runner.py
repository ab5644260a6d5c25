"""libcosim (libcosimpy) runs for the tests, in a subprocess so that a crash in the FMUs fails the
test instead of ending pytest: :func:`run_libcosim` writes ``spec`` (JSON) and :data:`RUNNER`
next to each other in ``tmp`` and returns the recorded series as arrays.

spec: ``mode`` "api" (``fmus`` {name: path}, ``parameters`` {name: {variable: value}},
``connections`` [[src, var, dst, var]]) or "ssp" (``ssp`` path); ``n`` macro steps of ``h_ns``
nanoseconds; ``signals`` ["component.variable", ...]; ``out`` the .npz to write. The result
has a key per signal, ``time`` [s] (row k at t = k h, row 0 after initialization) and ``wall``
[s per macro step after the first].
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np

RUNNER = textwrap.dedent(r"""
    import json, os, sys, time
    import numpy as np
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimLogging import log_output_level, CosimLogLevel
    from libcosimpy._internal import get_last_error_message

    spec = json.load(open(sys.argv[1]))
    log_output_level(CosimLogLevel.ERROR)
    n, h_ns = spec["n"], spec["h_ns"]
    keep = []
    if spec["mode"] == "api":
        ex = CosimExecution.from_step_size(step_size=h_ns)
        for name, path in spec["fmus"].items():
            slave = CosimLocalSlave(fmu_path=path, instance_name=name)
            keep.append(slave)
            if ex.add_local_slave(slave) < 0:
                raise SystemExit(f"add_local_slave {name}: {get_last_error_message()}")
    else:
        ex = CosimExecution.from_ssp_file(ssp_path=spec["ssp"])
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    ref = {c: {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(i)} for c, i in idx.items()}
    if spec["mode"] == "api":
        setters = {0: ex.real_initial_value, 1: ex.integer_initial_value, 2: ex.string_initial_value,
                   3: ex.boolean_initial_value}  # libcosimpy's CosimVariableType: REAL, INTEGER, STRING, BOOLEAN
        for c, params in spec["parameters"].items():
            for k, v in params.items():
                r, t = ref[c][k]
                if not setters[t](idx[c], r, v):
                    raise SystemExit(f"initial value {c}.{k}: {get_last_error_message()}")
        for sc, sv, dc, dv in spec["connections"]:
            if ex.connect_real_variables(idx[sc], ref[sc][sv][0], idx[dc], ref[dc][dv][0]) != 0:
                raise SystemExit(f"connect {sc}.{sv} -> {dc}.{dv}: {get_last_error_message()}")
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    ex.add_observer(obs)
    for s in spec["signals"]:
        c, v = s.split(".", 1)
        obs.start_time_series(idx[c], ref[c][v][0], CosimVariableType.REAL)
    ok = ex.step(1)  # initialization (table load, numba cache) and the first step: not timed
    t0 = time.perf_counter()
    ok = ok and ex.simulate_until(target_time=n * h_ns)
    wall = (time.perf_counter() - t0) / (n - 1)
    if not ok:
        raise SystemExit(f"simulate_until failed: {get_last_error_message()}")
    out = {}
    for s in spec["signals"]:
        c, v = s.split(".", 1)
        tp, steps, vals = obs.time_series_real_samples(idx[c], ref[c][v][0], from_step=0, sample_count=n + 5)
        out[s] = np.array(vals)
        out["time"] = np.array(tp) * 1e-9
    np.savez(spec["out"], **out)
    print(json.dumps({"wall": wall}))
    sys.stdout.flush()
    os._exit(0)  # skip the finalizers: libcosim's teardown at exit is not what this test checks
""")


def run_libcosim(tmp, spec: dict, timeout: float = 600) -> dict:
    (tmp / "spec.json").write_text(json.dumps(spec))
    (tmp / "runner.py").write_text(RUNNER)
    p = subprocess.run([sys.executable, str(tmp / "runner.py"), str(tmp / "spec.json")], capture_output=True,
                       text=True, timeout=timeout, env=dict(os.environ))
    assert p.returncode == 0, (p.stdout + p.stderr)[-3000:]
    res = dict(np.load(spec["out"]))
    res["wall"] = json.loads(p.stdout.strip().splitlines()[-1])["wall"]
    return res

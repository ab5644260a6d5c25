"""One run of a study, in a process of its own: ``python -m orchestrator.study.single_run RUN_DIR``.

Reads ``RUN_DIR/spec.json`` (written by :func:`orchestrator.study.runner.execute_run`), builds the
run's system (study file -> system file -> this run's values), co-simulates it into
``RUN_DIR/results.h5``, analyzes it into ``RUN_DIR/analysis.json`` (``runup_analysis.write_analysis``)
and writes its record ``RUN_DIR/child_record.json`` last. The process then ends with ``os._exit``:
PythonFMU FMUs not built by this project can abort the interpreter's finalization (a
use-after-free in PythonFMU 0.7.0's exit finalizer, docs/fmu_export.md), and the record is what
counts, not the exit code.
"""
from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path

#: The record this process leaves for the task that started it (runner.execute_run adds the wall
#: time and writes the run's final record, run.json).
RECORD = "child_record.json"
SPEC = "spec.json"


def run(run_dir: Path) -> dict:
    spec = json.loads((run_dir / SPEC).read_text(encoding="utf-8"))
    t0 = time.perf_counter()
    record = {"run_id": spec["run_id"], "index": spec["index"], "parameters": spec["values"],
              "status": "failed", "error": "", "sim_status": None, "sim_wall_time_s": None,
              "steps": None, "responses": {}}
    stage = "setup"
    try:
        from orchestrator.cosim.master import resolve_fmu_paths, run_system
        from orchestrator.study.study_file import apply_values, load_study_text

        study = load_study_text(spec["study_text"], name=spec["study_name"], base_dir=spec["study_base_dir"])
        if study.fingerprint() != spec["fingerprint"]:
            raise ValueError(f"the system file or settings of {spec['study_name']} changed since the study "
                             f"was started (fingerprint {study.fingerprint()} != {spec['fingerprint']})")

        definition, _ = apply_values(study, spec["values"], run_dir)
        # the FMUs the study process built for the system as the study file gives it (every run
        # of a study uses the same builds, even if the sources change meanwhile); an edited
        # rotor file keeps the stations and probes of its base file, so the rotor FMU built for
        # that base file runs it (its rotor_file parameter names the edited copy)
        given = spec.get("fmu_paths") or {}
        if given and all(Path(v).is_file() for v in given.values()) and set(given) == set(study.system.components):
            paths = {k: Path(v) for k, v in given.items()}
        else:  # not visible here (another file system): build or find them in the cache
            paths = resolve_fmu_paths(study.system, spec.get("fmu_dir"))
        stage = "simulation"
        summary = run_system(definition, run_dir, progress=False, paths=paths)
        record.update(sim_status=summary.status, sim_wall_time_s=round(summary.wall_time, 3), steps=summary.steps)
        if summary.status != "completed":
            record["error"] = f"simulation {summary.status}: {summary.message}"
        if summary.rows > 1:  # a failed run keeps its rows up to the last good step: analyze them too
            stage = "analysis"
            from orchestrator.analysis.runup import write_analysis

            path = write_analysis(run_dir, **study.analysis)
            record["responses"] = json.loads(Path(path).read_text(encoding="utf-8")).get("responses", {})
        if summary.status == "completed":
            record["status"] = "completed"
    except Exception as exc:  # noqa: BLE001 - every failure of a run goes into its record
        msg = f"{stage}: {type(exc).__name__}: {exc}"
        record["error"] = f"{record['error']}; {msg}" if record["error"] else msg
        record["status"] = "failed"
        record["traceback"] = traceback.format_exc(limit=8)
    record["run_wall_time_s"] = round(time.perf_counter() - t0, 3)
    return record


def write_record(run_dir: Path, record: dict, name: str = RECORD) -> Path:
    """Write a record atomically (a reader never sees half of it)."""
    tmp = run_dir / (name + ".tmp")
    tmp.write_text(json.dumps(_clean(record), indent=1, allow_nan=False, default=_json_default), encoding="utf-8")
    os.replace(tmp, run_dir / name)
    return run_dir / name


def _json_default(v):
    try:
        import numpy as np

        if isinstance(v, np.generic):
            return v.item()
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"{type(v).__name__} is not JSON serializable")


def _clean(obj):
    """NaN/inf -> None (JSON has no NaN; the analysis contract uses null)."""
    import math

    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m orchestrator.study.single_run RUN_DIR", file=sys.stderr)
        return 2
    run_dir = Path(argv[0])
    record = _clean(run(run_dir))
    write_record(run_dir, record)
    print(f"{record['run_id']}: {record['status']}" + (f" ({record['error']})" if record["error"] else ""))
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)

"""Run a study on dask.distributed: one co-simulation per task, each in a fresh process.

:func:`run_study` takes a :class:`~orchestrator.study.study_file.StudyDefinition` and an output
directory ``STUDY_OUT``:

* ``STUDY_OUT/study.json``: what the directory holds (fingerprint of the shared settings,
  parameter and response names, the study file's text);
* ``STUDY_OUT/runs/<run_id>/``: per run ``spec.json`` (what to run), ``results.h5`` and
  ``analysis.json`` (``runup_analysis.write_analysis``), edited files (rotor file copies),
  ``log.txt`` (the run process's output) and ``run.json`` (the record: status, error, wall
  time, responses);
* ``STUDY_OUT/study.parquet``: one row per run of the design (parameters, responses, status,
  error, wall time), rewritten whenever a run finishes.

The run id is a hash of the parameter values (:func:`study_file.run_id`), so running the study
again skips every run that has a ``run.json`` (``retry_failed`` re-runs the failed ones).

Cluster: a ``LocalCluster`` of ``workers`` (default: the machine's cores) worker processes with
one thread each, or ``Client(scheduler)`` for an existing cluster (docs/cluster.md). The output
directory and the build cache must then be on a file system the workers share.

Isolation: each task starts ``python -m orchestrator.study.single_run RUN_DIR`` and waits for it.
The FMUs of a run are Python slaves in the interpreter of the process that loads them; a fresh
process per run means a segfaulting or leaking FMU (a PythonFMU FMU built elsewhere can abort at exit, docs/fmu_export.md)
takes down only that run, which is recorded as failed with its exit signal, while the dask
worker carries on; no state (sys.modules of the slaves, numba dispatchers, memory) is carried
from one run into the next; and a run can be killed on ``timeout_s``. The price is the start-up
of a Python process per run (imports and loading numba's on-disk cache, 2-10 s), small against
a run-up of tens of seconds.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from orchestrator.study.single_run import RECORD as CHILD_RECORD
from orchestrator.study.single_run import SPEC, write_record
from orchestrator.study.sampling import run_id
from orchestrator.study.study_file import StudyDefinition

STUDY_META = "study.json"
STUDY_TABLE = "study.parquet"
RUNS_DIR = "runs"
RUN_RECORD = "run.json"
FORMAT = "frb-cosim study 1"
#: Columns of the run table besides parameters and responses.
STATUS_COLUMNS = ("run_id", "index", "status", "error", "wall_time_s", "sim_status", "sim_wall_time_s", "steps",
                  "run_dir")

#: Thread counts of each run process: the runs are the parallelism; numba/BLAS threads inside a
#: run would only oversubscribe the cores.
_SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                      "NUMBA_NUM_THREADS": "1"}


@dataclass
class StudyResult:
    out_dir: Path
    table_path: Path
    n_runs: int
    n_skipped: int
    n_executed: int
    n_completed: int
    n_failed: int
    wall_time_s: float

    def format(self) -> str:
        return (f"runs:       {self.n_runs} ({self.n_skipped} already done, {self.n_executed} run now)\n"
                f"completed:  {self.n_completed}, failed: {self.n_failed}\n"
                f"wall time:  {self.wall_time_s:.1f} s\n"
                f"table:      {self.table_path}")


# ------------------------------------------------------------------------------ the task

def execute_run(spec: dict) -> dict:
    """The dask task of one run: start the run process, wait for it (killing it after
    ``timeout_s``), and write the run's record ``run.json``; returns the record. Never raises
    for a failing run: a crash, a timeout or an error in the run is a record with status failed."""
    run_dir = Path(spec["run_dir"])
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / SPEC).write_text(json.dumps(spec, indent=1), encoding="utf-8")
    for stale in (CHILD_RECORD, RUN_RECORD, "analysis.json"):  # a retried run leaves no stale analysis
        (run_dir / stale).unlink(missing_ok=True)
    env = dict(os.environ)
    env.update(_SINGLE_THREAD_ENV)
    root = str(Path(__file__).resolve().parents[2])  # the directory holding the orchestrator package
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "orchestrator.study.single_run", str(run_dir)]
    t0 = time.perf_counter()
    timeout = spec.get("timeout_s")
    note = ""
    with open(run_dir / "log.txt", "w", encoding="utf-8") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=str(run_dir),
                                start_new_session=True, preexec_fn=_die_with_parent)
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            _kill_group(proc)
            code = proc.wait()
            note = f"timed out after {timeout:g} s (timeout_s in [run]); the run process was killed"
        except BaseException:
            _kill_group(proc)
            proc.wait()
            raise
    wall = time.perf_counter() - t0
    child = run_dir / CHILD_RECORD
    if child.is_file() and not note:
        record = json.loads(child.read_text(encoding="utf-8"))
    else:
        if not note:
            how = (f"was killed by signal {signal.Signals(-code).name}" if code < 0 else f"exited with code {code}")
            note = f"the run process {how} before writing its record; last output: {_tail(run_dir / 'log.txt')}"
        record = {"run_id": spec["run_id"], "index": spec["index"], "parameters": spec["values"],
                  "status": "failed", "error": note, "sim_status": None, "sim_wall_time_s": None,
                  "steps": None, "responses": {}}
    record["wall_time_s"] = round(wall, 3)
    record["host"] = os.uname().nodename
    write_record(run_dir, record, RUN_RECORD)
    return record


def _die_with_parent() -> None:
    """In the run process before exec (Linux): SIGKILL it when the worker that started it dies, so
    that closing a cluster (or a killed worker) leaves no orphaned run behind. The run has its own
    session, so a Ctrl-C at the terminal reaches the client and the workers, not the runs."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):  # not Linux: the run finishes on its own
        pass


def _kill_group(proc) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):  # already gone
        pass


def _tail(path: Path, n: int = 5) -> str:
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8", errors="replace").splitlines() if ln.strip()]
    except OSError:
        return "(no log)"
    return " | ".join(lines[-n:]) if lines else "(nothing)"


# ------------------------------------------------------------------------------ checks

def check_parameters(study: StudyDefinition, paths: dict) -> None:
    """Every FMU-parameter target exists in its FMU's modelDescription as a parameter whose type
    takes the study's values (read from the XML only: no FMU is loaded into this process)."""
    from fmpy import read_model_description

    mds = {}
    checks = [(f"target {t.text!r} of [parameters.\"{p.name}\"]", t,
               list(p.levels) if p.levels is not None else [p.lo, p.hi], p.levels is None)
              for p in study.parameters for t in p.targets]
    checks += [(f"[fixed] entry {t.text!r}", t, [v], False) for t, v in study.fixed]
    for where, t, values, is_range in checks:
        if t.component not in mds:
            mds[t.component] = {v.name: v for v in read_model_description(str(paths[t.component])).modelVariables}
        var = mds[t.component].get(t.parameter)
        if var is None or var.causality != "parameter":
            names = [v.name for v in mds[t.component].values() if v.causality == "parameter"]
            raise ValueError(f"{where}: {t.parameter!r} is not a parameter of component {t.component!r}; "
                             f"its parameters: {', '.join(names)}")
        if t.file_path:
            if var.type != "String":
                raise ValueError(f"{where}: {t.parameter!r} is not a String (file) parameter")
            continue
        for v in values:
            ok = {"Real": not isinstance(v, (bool, str)),
                  "Integer": isinstance(v, int) and not isinstance(v, bool),
                  "Enumeration": isinstance(v, int) and not isinstance(v, bool),
                  "Boolean": isinstance(v, bool), "String": isinstance(v, str)}.get(var.type, False)
            if not ok:
                hint = " (give levels = [...] of integers)" if var.type == "Integer" and is_range else ""
                raise ValueError(f"{where}: the FMU declares {t.parameter!r} as {var.type}, the study gives "
                                 f"{v!r}{hint}")


def _prepare_out(study: StudyDefinition, out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    meta_path = out / STUDY_META
    meta = {"format": FORMAT, "title": study.title, "fingerprint": study.fingerprint(),
            "study_file": str(study.path) if study.path else None, "system_file": str(study.system_path),
            "parameters": study.parameter_names, "responses": list(study.responses),
            "numeric_parameters": [p.name for p in study.parameters if p.numeric],
            "bounds": {p.name: list(p.bounds()) for p in study.parameters if p.numeric},
            "scales": {p.name: p.scale for p in study.parameters},
            "targets": {p.name: [t.text for t in p.targets] for p in study.parameters},
            "sampling": {"method": study.sampling.method, "n_samples": study.sampling.n_samples,
                         "seed": study.sampling.seed, "levels": study.sampling.levels},
            "simulation": study.simulation, "study_text": study.source_text}
    if meta_path.is_file():
        old = json.loads(meta_path.read_text(encoding="utf-8"))
        if old.get("fingerprint") != meta["fingerprint"]:
            raise ValueError(f"{out} holds runs of a study with other shared settings (system file, simulation, "
                             f"targets or analysis options; fingerprint {old.get('fingerprint')} != "
                             f"{meta['fingerprint']}): use another --out")
    meta_path.write_text(json.dumps(meta, indent=1), encoding="utf-8")
    return meta


# ------------------------------------------------------------------------------ the table

def _row(record: dict, meta: dict) -> dict:
    row = {"run_id": record["run_id"], "index": record["index"]}
    for name in meta["parameters"]:
        row[name] = record["parameters"].get(name)
    responses = record.get("responses") or {}
    for name in meta["responses"]:
        v = responses.get(name)
        row[name] = float("nan") if v is None else float(v)
    for k in STATUS_COLUMNS[2:-1]:
        row[k] = record.get(k)
    row["error"] = row["error"] or ""
    row["run_dir"] = f"{RUNS_DIR}/{record['run_id']}"
    return row


def write_table(out: Path, design: list[dict], records: dict, meta: dict) -> Path:
    """study.parquet: one row per run of the design, in design order (status "pending" for a
    run without a record yet)."""
    import pandas as pd

    rows = []
    for i, values in enumerate(design):
        rid = run_id(values)
        rec = records.get(rid) or {"run_id": rid, "index": i, "parameters": values, "status": "pending",
                                   "error": ""}
        rec = dict(rec, index=i)
        rows.append(_row(rec, meta))
    df = pd.DataFrame(rows)
    for c in ("wall_time_s", "sim_wall_time_s", "steps"):
        df[c] = pd.to_numeric(df[c], errors="coerce")
    path = out / STUDY_TABLE
    tmp = out / (STUDY_TABLE + ".tmp")
    df.to_parquet(tmp, index=False)
    os.replace(tmp, path)
    return path


def load_study_table(study_out):
    """(DataFrame of study.parquet, study.json dict) of a study output directory."""
    import pandas as pd

    out = Path(study_out)
    meta_path, table = out / STUDY_META, out / STUDY_TABLE
    if not meta_path.is_file() or not table.is_file():
        raise FileNotFoundError(f"{out} is not a study output directory (needs {STUDY_META} and {STUDY_TABLE})")
    return pd.read_parquet(table), json.loads(meta_path.read_text(encoding="utf-8"))


def _read_record(run_dir: Path) -> dict | None:
    p = run_dir / RUN_RECORD
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


# ------------------------------------------------------------------------------ the study

def make_client(scheduler: str | None = None, workers: int | None = None):
    """(client, cluster or None): ``Client(scheduler)`` for an existing cluster, else a LocalCluster
    of ``workers`` processes (default: the machine's cores), one thread each."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise ValueError("--workers applies to the local cluster; with --scheduler the cluster has its own "
                             "workers")
        return Client(scheduler, timeout="30s"), None
    n = workers if workers is not None else (os.cpu_count() or 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    # The worker processes are started with SIGINT ignored (the disposition survives their exec,
    # and then neither Python nor asyncio installs a handler): a Ctrl-C at the terminal reaches
    # the whole process group, and only this process should act on it. Without this every
    # worker printed a KeyboardInterrupt/CancelledError traceback while the study shut down.
    with _sigint_ignored():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=40)
    return Client(cluster), cluster


class _sigint_ignored:
    """SIGINT ignored in this process for the ``with`` body (main thread only; else a no-op)."""

    def __enter__(self):
        import threading

        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False


def _close_quietly(client, cluster) -> None:
    """Close the client and the local cluster without the log records and tracebacks that
    distributed emits for the comms and tasks cut off by the shutdown (CommClosedError,
    CancelledError)."""
    import logging

    loggers = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        for obj in (client, cluster):
            if obj is None:
                continue
            try:
                obj.close()
            except Exception:  # noqa: BLE001 - shutting down: nothing left to report to
                pass
    finally:
        for lg, lvl in zip(loggers, levels):
            lg.setLevel(lvl)


def run_study(study: StudyDefinition, out_dir, *, scheduler: str | None = None, workers: int | None = None,
              client=None, progress: bool = True, retry_failed: bool = False, fmu_dir=None) -> StudyResult:
    """Run every run of the study's design that has no record yet; write the table."""
    from orchestrator.cosim.master import resolve_fmu_paths

    t0 = time.perf_counter()
    if scheduler is not None and workers is not None:
        raise ValueError("--workers applies to the local cluster; with --scheduler the cluster has its own workers")
    out = Path(out_dir).resolve()
    design = study.design()
    ids = [run_id(v) for v in design]
    if len(set(ids)) != len(ids):
        raise ValueError("the design repeats a run (the same parameter values twice)")
    # build the FMUs once here, before any worker needs them (and check the targets against them)
    fmu_dir = str(Path(fmu_dir).resolve()) if fmu_dir is not None else None
    paths = resolve_fmu_paths(study.system, fmu_dir)
    check_parameters(study, paths)
    from orchestrator.cosim.results import lock_output

    # one study process per output directory (a second one is refused before it writes anything)
    with lock_output(out):
        return _run_study_locked(study, out, design, ids, paths, fmu_dir, scheduler, workers, client, progress,
                                 retry_failed, t0)


def _run_study_locked(study, out, design, ids, paths, fmu_dir, scheduler, workers, client, progress,
                      retry_failed, t0) -> StudyResult:
    meta = _prepare_out(study, out)
    runs = out / RUNS_DIR
    records = {}
    pending = []
    for i, (rid, values) in enumerate(zip(ids, design)):
        rec = _read_record(runs / rid)
        if rec is not None and (rec.get("status") == "completed" or not retry_failed):
            records[rid] = rec
        else:
            pending.append((i, rid, values))
    n_skipped = len(design) - len(pending)
    table = write_table(out, design, records, meta)
    executed = 0
    if pending:
        specs = [{"run_id": rid, "index": i, "values": values, "run_dir": str(runs / rid),
                  "study_text": study.source_text, "study_name": str(study.path or "<study>"),
                  "study_base_dir": str(study.base_dir or Path.cwd()),
                  "fingerprint": meta["fingerprint"], "fmu_dir": fmu_dir, "timeout_s": study.timeout_s,
                  "fmu_paths": {k: str(v) for k, v in paths.items()}}
                 for i, rid, values in pending]
        own = client is None
        cluster = None
        if own:
            client, cluster = make_client(scheduler, workers)
            if progress:
                print(f"dask: {len(client.scheduler_info().get('workers', {}))} workers, dashboard "
                      f"{client.dashboard_link}", file=sys.stderr)
        interrupted = False
        try:
            executed = _run_pending(client, specs, records, out, design, meta, n_skipped, progress)
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            with _sigint_ignored():  # a second Ctrl-C must not cut the shutdown (or the table) short
                if own:
                    _close_quietly(client, cluster)
                if interrupted:
                    # runs that finished while the loop was stopping have their run.json: the
                    # table must say so now, not only at the next run of the study
                    for rid in ids:
                        rec = _read_record(runs / rid)
                        if rec is not None and rid not in records:
                            records[rid] = rec
                    write_table(out, design, records, meta)
        table = write_table(out, design, records, meta)
    done = [records[r] for r in ids if r in records]
    return StudyResult(out, table, len(design), n_skipped, executed,
                       sum(r["status"] == "completed" for r in done), sum(r["status"] != "completed" for r in done),
                       time.perf_counter() - t0)


def _run_pending(client, specs, records, out, design, meta, n_skipped, progress) -> int:
    from distributed import as_completed
    from tqdm import tqdm

    token = f"{os.getpid()}-{time.time_ns()}"
    futures = {client.submit(execute_run, s, key=f"frb-run-{s['run_id']}-{token}", pure=False, retries=0): s
               for s in specs}
    bar = tqdm(total=n_skipped + len(specs), initial=n_skipped, unit="run", desc="study", disable=not progress,
               file=sys.stderr)
    failed = sum(r["status"] != "completed" for r in records.values())
    done = 0
    try:
        for fut in as_completed(futures):
            s = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # noqa: BLE001 - the task itself failed (worker lost, ...)
                rec = {"run_id": s["run_id"], "index": s["index"], "parameters": s["values"], "status": "failed",
                       "error": f"task failed on the cluster: {type(exc).__name__}: {exc}", "sim_status": None,
                       "sim_wall_time_s": None, "steps": None, "responses": {}, "wall_time_s": None}
                Path(s["run_dir"]).mkdir(parents=True, exist_ok=True)
                write_record(Path(s["run_dir"]), rec, RUN_RECORD)
            records[s["run_id"]] = rec
            done += 1
            failed += rec["status"] != "completed"
            bar.set_postfix(failed=failed, refresh=False)
            bar.update(1)
            write_table(out, design, records, meta)
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    finally:
        bar.close()
    return done

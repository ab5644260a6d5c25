"""Fault campaign, runs: concurrent runs into one directory, re-runs, SIGKILL, Ctrl-C of a
study.

* one writer per results directory: a second writer or run is refused with one line before it
  creates or truncates anything, a reader (export) of a directory being written is refused, and
  the first run's file stays intact;
* a used directory is refused without --overwrite; --overwrite clears the stale products;
* a writer killed with SIGKILL loses at most about a second of rows (flushed by wall time too);
* Ctrl-C of a study prints no traceback and leaves a table that lists every finished run.
"""
from __future__ import annotations

import glob
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

h5py = pytest.importorskip("h5py")

from orchestrator.cli.main import main  # noqa: E402
from orchestrator.cosim.results import OutputBusyError, ResultWriter, load_results, read_info  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
LAVAL = REPO / "examples" / "laval_rotor_frb.toml"

# a writer in another process: appends one row every 2 ms (time = wall seconds since its start),
# prints "ready" once the file exists, then runs until killed or for the given seconds
_WRITER = textwrap.dedent(r"""
    import sys, time
    import numpy as np
    from orchestrator.cosim.results import ResultWriter
    out, seconds = sys.argv[1], float(sys.argv[2])
    w = ResultWriter(out, [("a.x", "m"), ("a.y", "m")], {"title": "writer"}, "", chunk_rows=4096)
    t0 = time.monotonic()
    w.append(0.0, np.array([0.0, 0.0]))
    w.flush()
    print("ready", flush=True)
    while time.monotonic() - t0 < seconds:
        t = time.monotonic() - t0
        w.append(t, np.array([t, -t]))
        time.sleep(0.002)
    w.close("completed")
    print("closed", flush=True)
""")


def _start_writer(tmp_path, out, seconds):
    script = tmp_path / "writer.py"
    script.write_text(_WRITER)
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen([sys.executable, str(script), str(out), str(seconds)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=env)
    line = p.stdout.readline()
    assert line.strip() == "ready", (line, p.stderr.read() if p.poll() is not None else "")
    return p


def _one_line_error(capsys, *must):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "Traceback" not in err, err
    for m in must:
        assert str(m) in lines[0], (m, lines[0])
    return lines[0]


@pytest.mark.slow
def test_second_writer_reader_and_run_are_refused_and_the_first_file_survives(tmp_path, capsys):
    out = tmp_path / "busy"
    p = _start_writer(tmp_path, out, seconds=4.0)
    try:
        size0 = (out / "results.h5").stat().st_size
        with pytest.raises(OutputBusyError, match="another frb-cosim process"):
            ResultWriter(out, [("b.x", "m")], {}, "")
        # the run command stops at the lock, before the system's FMUs are even looked at
        assert main(["run", str(LAVAL), "--out", str(out), "--no-plots", "--no-progress"]) == 2
        line = _one_line_error(capsys, out, "another frb-cosim process", "pid")
        assert f"pid {p.pid}" in line
        assert main(["run", str(LAVAL), "--out", str(out), "--overwrite", "--no-plots", "--no-progress"]) == 2
        _one_line_error(capsys, "another frb-cosim process")
        # a reader of the directory being written
        assert main(["export", str(out)]) == 2
        _one_line_error(capsys, out, "is writing its results")
        assert not (out / "results.csv").exists()
        assert (out / "results.h5").stat().st_size >= size0
    finally:
        assert p.wait(timeout=60) == 0, p.stderr.read()
    # the first run's file is complete and readable
    info = read_info(out)
    assert info["status"] == "completed" and info["rows"] > 100
    r = load_results(out)
    assert len(r) == info["rows"] and r["time"][-1] > 3.0
    assert main(["export", str(out)]) == 0  # now it may be read
    capsys.readouterr()


@pytest.mark.slow
def test_sigkill_loses_at_most_about_a_second_of_rows(tmp_path):
    out = tmp_path / "killed"
    p = _start_writer(tmp_path, out, seconds=60.0)
    time.sleep(3.0)  # about 1200 rows: fewer than one chunk of 4096, so only the timed flushes count
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    r = load_results(out)  # readable after the kill
    info = read_info(out)
    assert info["status"] == "running"  # killed: no final status, but every flushed row is there
    assert len(r) == info["rows"] > 500
    assert np.all(np.diff(r["time"]) > 0)
    assert np.array_equal(r["a.x"], r["time"])
    # the writer's own clock: its last row is at most about a second before the kill (the kill
    # came after 3 s of writing; allow for start-up and a slow machine)
    assert r["time"][-1] > 3.0 - 1.0 - 0.5, r["time"][-1]


@pytest.mark.slow
def test_used_directory_is_refused_and_overwrite_clears_stale_products(env, tmp_path, capsys):
    out = tmp_path / "used"
    args = ["run", str(LAVAL), "--stop-time", "0.001", "--out", str(out), "--no-plots", "--no-progress"]
    assert main(args) == 0
    capsys.readouterr()
    first = (out / "results.h5").stat().st_mtime_ns
    (out / "analysis.json").write_text("{}")   # products of an earlier analysis of that run
    (out / "waterfall.png").write_bytes(b"png")
    assert main(args) == 2
    _one_line_error(capsys, out, "already holds the results of an earlier run", "results.h5", "analysis.json",
                    "--overwrite")
    assert (out / "results.h5").stat().st_mtime_ns == first
    assert main(args + ["--overwrite"]) == 0
    capsys.readouterr()
    assert not (out / "analysis.json").exists() and not (out / "waterfall.png").exists()
    assert read_info(out)["status"] == "completed"
    assert (out / "results.h5").stat().st_mtime_ns != first


STUDY = """
title = "interrupted study"
responses = ["eps_max"]
[simulation]
stop_time = 0.02
[parameters."compressor_bearing.inner.C"]
levels = [7e-6, 7.4e-6, 7.8e-6, 8.2e-6, 8.6e-6, 9e-6, 9.4e-6, 9.8e-6]
[sampling]
method = "full_factorial"
"""


def _terminal_sigint():
    """In the study's process before exec: SIGINT unblocked and at its default, as a shell starts a
    command. In the whole suite (fresh-clone CI, 2026-12-17) the study ran to its end after the
    Ctrl-C while alone the test passed: the pytest process's signal state, which a child inherits
    (an ignored or blocked SIGINT survives exec), is not a terminal's."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_of_a_study_prints_no_traceback_and_the_table_lists_finished_runs(env, tmp_path):
    import pandas as pd

    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    out = tmp_path / "out"
    # Runs of 20 ms (2000 steps): on a cold kernel cache (a fresh CI clone) the runs of 2 ms all
    # finished within a second of the first one, after the shared compile, so the Ctrl-C came while
    # the study was already writing its table (where it ignores SIGINT on purpose) and it exited 0.
    # warm the build cache in this process so the study process starts its runs at once
    from orchestrator.cosim.master import resolve_fmu_paths
    from orchestrator.study.study_file import load_study_file

    resolve_fmu_paths(load_study_file(study).system, None)
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli.main", "study", str(study), "--workers", "2",
                             "--out", str(out), "--no-progress", "--no-analysis"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=dict(os.environ, **env), start_new_session=True,
                            preexec_fn=_terminal_sigint)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300 and not glob.glob(str(out / "runs" / "*" / "run.json")):
        if proc.poll() is not None:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C at the terminal does: the whole process group
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr and "CancelledError" not in stderr and "CommClosedError" not in stderr, stderr
    assert "frb-cosim study: interrupted" in stderr
    df = pd.read_parquet(out / "study.parquet")
    finished = {Path(p).parent.name: json.loads(Path(p).read_text())["status"]
                for p in glob.glob(str(out / "runs" / "*" / "run.json"))}
    assert finished, "no run finished before the interrupt"
    table = dict(zip(df["run_id"], df["status"]))
    for rid, status in finished.items():
        assert table[rid] == status, (rid, table)
    assert len(finished) < len(df)  # it really was interrupted

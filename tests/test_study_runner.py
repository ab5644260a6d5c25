"""Studies on dask.distributed: a 4-run study on a LocalCluster of 2 workers with one run that fails on
purpose, resume, retry, timeout and a crashing run process."""
import json
import os
import stat

import numpy as np
import pandas as pd
import pytest

from orchestrator.study import runner
from orchestrator.study.runner import execute_run, load_study_table, run_study
from orchestrator.study.sampling import run_id
from orchestrator.study.study_file import load_study_text

# 200 macro steps of the default turbocharger (about 2 s per run process, start-up included)
STUDY = """
title = "runner test"
responses = ["eps_max", "h_min_m", "ring_speed_ratio.<b>", "power_loss_max_W", "Sub3.amplitude_m"]
[simulation]
stop_time = 0.002
[parameters."compressor_bearing.inner.C"]
levels = [7e-6, 8e-6, 9e-6, -1e-6]        # the last one the bearing FMU rejects (C must be > 0)
[sampling]
method = "full_factorial"
"""


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    s = load_study_text(STUDY, base_dir=out)
    res = run_study(s, out, workers=2, progress=False)
    return s, out, res


@pytest.mark.slow
def test_four_runs_on_two_workers_one_failing(finished):
    s, out, res = finished
    assert (res.n_runs, res.n_executed, res.n_completed, res.n_failed) == (4, 4, 3, 1)
    df, meta = load_study_table(out)
    assert len(df) == 4 and list(df["index"]) == [0, 1, 2, 3]
    assert list(df["status"]) == ["completed", "completed", "completed", "failed"]
    bad = df.iloc[3]
    assert "inner.C" in bad["error"] and "compressor_bearing" in bad["error"]
    assert np.isnan(bad["eps_max"])
    ok = df[df["status"] == "completed"]
    assert (ok["wall_time_s"] > 0).all() and (ok["steps"] == 200).all()
    assert set(meta["responses"]) <= set(df.columns)
    for _, row in ok.iterrows():
        d = out / row["run_dir"]
        assert (d / "results.h5").is_file() and (d / "analysis.json").is_file()
        analysis = json.loads((d / "analysis.json").read_text())
        assert analysis["status"] == "completed"
        # the table holds what the run's analysis.json says
        for r in meta["responses"]:
            assert row[r] == pytest.approx(analysis["responses"][r], rel=1e-12)
        # the run really used its parameter value
        info = json.loads((d / "spec.json").read_text())["values"]
        assert info["compressor_bearing.inner.C"] == row["compressor_bearing.inner.C"]
        assert 0 < row["eps_max"] < 0.1 and 0 < row["h_min_m"] < 9e-6
    # a smaller inner clearance: a smaller minimum film thickness
    assert ok["h_min_m"].is_monotonic_increasing
    # run ids are the hashes of the values
    assert list(df["run_id"]) == [run_id(v) for v in s.design()]


@pytest.mark.slow
def test_resume_skips_finished_runs_and_retry_runs_the_failed_one(finished):
    s, out, _ = finished
    df0, _ = load_study_table(out)
    mtimes = {rid: (out / "runs" / rid / "results.h5").stat().st_mtime_ns for rid in df0["run_id"]}
    res = run_study(s, out, workers=2, progress=False)
    assert (res.n_skipped, res.n_executed) == (4, 0)
    assert {rid: (out / "runs" / rid / "results.h5").stat().st_mtime_ns for rid in df0["run_id"]} == mtimes
    df1, _ = load_study_table(out)
    pd.testing.assert_frame_equal(df0, df1)
    res = run_study(s, out, workers=1, progress=False, retry_failed=True)
    assert (res.n_skipped, res.n_executed, res.n_failed) == (3, 1, 1)
    failed = df0[df0["status"] == "failed"]["run_id"].iloc[0]
    for rid, t in mtimes.items():
        changed = (out / "runs" / rid / "results.h5").stat().st_mtime_ns != t
        assert changed == (rid == failed)


@pytest.mark.slow
def test_another_study_in_the_same_directory_is_refused(finished):
    _, out, _ = finished
    other = load_study_text(STUDY.replace("stop_time = 0.002", "stop_time = 0.003"))
    with pytest.raises(ValueError, match="use another --out"):
        run_study(other, out, workers=1, progress=False)


def test_unknown_fmu_parameter_is_an_error_before_any_run(tmp_path):
    s = load_study_text(STUDY.replace("inner.C", "inner.Cx"))
    with pytest.raises(ValueError, match=r"'inner.Cx' is not a parameter of component 'compressor_bearing'"):
        run_study(s, tmp_path, workers=1, progress=False)
    assert not (tmp_path / "runs").exists()


def _spec(tmp_path, timeout=None):
    s = load_study_text(STUDY, base_dir=tmp_path)
    values = s.design()[0]
    return {"run_id": run_id(values), "index": 0, "values": values, "run_dir": str(tmp_path / "run"),
            "study_text": s.source_text, "study_name": "<test>", "study_base_dir": str(tmp_path),
            "fingerprint": s.fingerprint(), "fmu_dir": None, "timeout_s": timeout}


def test_timeout_kills_the_run_and_records_it(tmp_path):
    rec = execute_run(_spec(tmp_path, timeout=0.2))
    assert rec["status"] == "failed" and "timed out after 0.2 s" in rec["error"]
    assert json.loads((tmp_path / "run" / "run.json").read_text())["status"] == "failed"
    assert rec["wall_time_s"] < 5


def test_a_crashing_run_process_is_a_failed_run(tmp_path, monkeypatch):
    # stand-in interpreter that dies by SIGSEGV, as a pythonfmu slave can
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\nkill -SEGV $$\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setattr(runner.sys, "executable", str(fake))
    rec = execute_run(_spec(tmp_path))
    assert rec["status"] == "failed"
    assert "killed by signal SIGSEGV before writing its record" in rec["error"]
    assert os.path.isfile(tmp_path / "run" / "run.json")

"""The batch engine and its result store: determinism across executors, resume, failures, locks, reports."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from usvlab import hookimpl
from usvlab.app import api
from usvlab.contract.errors import UsvlabError
from usvlab.contract.extensions import Executor
from usvlab.contract.storage import folder_lock
from usvlab.sim.registry import make_registry
from usvlab.study.batch import Job, execute
from usvlab.study.store import ResultStore, load_results

#: Columns that differ between two runs of the same batch by nature.
VOLATILE = ["wall_time", "invocation"]  # when and in which invocation a run was made


def small_suite(registry, out: Path, count: int = 4, seed: int = 1, route_length: float = 300.0) -> Path:
    """A generated suite of short encounters (a 300 m route, TCPA 20-30 s)."""
    params = {"route_length": route_length, "tcpa": [20, 30]}
    api.generate("colreg", out, count=count, seed=seed, params=params, registry=registry)
    return out


def table(root: Path) -> pd.DataFrame:
    df = load_results(root).drop(columns=VOLATILE)
    return df.sort_values(["scenario", "avoidance"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    return small_suite(make_registry(), tmp_path_factory.mktemp("suite") / "colreg")


@pytest.mark.slow
def test_rows_are_identical_for_any_worker_count_and_executor(suite, tmp_path):
    from distributed import LocalCluster

    reg = make_registry()
    pols = ("pvo", "vo")
    api.batch([suite], tmp_path / "w1", policies=pols, workers=1, registry=reg)
    api.batch([suite], tmp_path / "w2", policies=pols, workers=2, registry=reg)
    api.batch([suite], tmp_path / "dask", policies=pols, executor="dask", workers=2, registry=reg)
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        api.batch(
            [suite], tmp_path / "addr", policies=pols, executor="dask", executor_params={"address": cluster.scheduler_address},
            registry=reg,
        )  # fmt: skip
    ref = table(tmp_path / "w1")
    assert len(ref) == 8 and (ref["status"] == "ok").all()
    for other in ("w2", "dask", "addr"):
        pd.testing.assert_frame_equal(ref, table(tmp_path / other), check_like=True)
    assert {"colreg_score", "time_lost", "effort_yaw", "onset_tcpa", "config_hash", "versions", "suite"} <= set(ref.columns)
    assert ref["config_hash"].is_unique


class ReversedExecutor(Executor):
    """Runs the tasks last to first in the calling process (a third-party executor, for the test)."""

    kind = "reversed"

    def map_unordered(self, fn, tasks, *, timeout=None):
        for i in reversed(range(len(tasks))):
            yield i, fn(tasks[i])


class _ExecutorPlugin:
    @hookimpl
    def usvlab_register_executors(self, register):
        register(ReversedExecutor)


def test_an_executor_plugin_runs_the_same_batch(suite, tmp_path):
    reg = make_registry([_ExecutorPlugin()])
    api.batch([suite], tmp_path / "a", policies=("pvo",), workers=1, registry=reg, metrics=["core"])
    api.batch([suite], tmp_path / "b", policies=("pvo",), executor="reversed", registry=reg, metrics=["core"])
    pd.testing.assert_frame_equal(table(tmp_path / "a"), table(tmp_path / "b"))
    with pytest.raises(UsvlabError, match="reversed"):
        api.batch([suite], tmp_path / "c", policies=("pvo",), executor="reverse", registry=reg)


def test_failing_runs_are_rows_with_their_reason_and_exit_code_5(usvlab_cmd, suite, tmp_path):
    p = subprocess.run(
        [*usvlab_cmd, "batch", str(suite), "--avoidance", "pvo", "--out", str(tmp_path / "st"), "--workers", "2",
         "--metrics", "core", "--set", "components.controller.params.K_ppsi=50"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    # every run diverges with that gain: all rows are failures with the reason, exit code 5
    assert p.returncode == 5, p.stderr
    assert "4 of 4 run(s) failed" in p.stderr and "Traceback" not in p.stderr
    df = load_results(tmp_path / "st")
    assert len(df) == 4 and (df["status"] == "failed").all()
    assert df["error"].str.contains("diverged").all()
    p = subprocess.run(
        [*usvlab_cmd, "batch", str(suite), "--avoidance", "pvo,nosuch", "--out", str(tmp_path / "st2"), "--metrics", "core"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 2 and "nosuch" in p.stderr


def test_one_failing_scenario_among_good_ones(suite, tmp_path):
    import yaml

    reg = make_registry()
    good = sorted(suite.iterdir())[:2]
    data = yaml.safe_load(good[0].read_text())
    data["name"] = "diverging"
    data["components"]["controller"]["params"]["K_ppsi"] = 50.0  # the closed loop blows up
    bad = tmp_path / "diverging.yaml"
    bad.write_text(yaml.safe_dump(data))
    res = api.batch([*good, bad], tmp_path / "st", policies=("pvo",), registry=reg, metrics=["core"], workers=1)
    df = load_results(tmp_path / "st").set_index("scenario")
    assert df.loc["diverging", "status"] == "failed" and "diverged" in df.loc["diverging", "error"]
    assert (df.drop(index="diverging")["status"] == "ok").all()
    assert len(res.failed) == 1


def test_the_lock_refuses_a_second_writer(usvlab_cmd, suite, tmp_path):
    store = tmp_path / "st"
    with folder_lock(store):
        p = subprocess.run(
            [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", "pvo"],
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert p.returncode == 2 and "in use by another usvlab run" in p.stderr
    assert not (store / "results.parquet").exists()


def test_an_existing_store_needs_resume_or_overwrite(usvlab_cmd, suite, tmp_path):
    store = tmp_path / "st"
    cmd = [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", "pvo", "--metrics", "core", "--workers", "1"]
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=300).returncode == 0
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "--resume" in again.stderr and "4 run(s)" in again.stderr
    resumed = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0 and "0 run(s) done, 4 already in the store" in resumed.stdout
    # not a terminal: quiet progress lines with counts, failures, rate and ETA instead of a bar
    assert "batch: 4/4 runs, 0 failed" in resumed.stderr and "runs/s, ETA" in resumed.stderr
    assert len(load_results(store)) == 4


def _wait_for_rows(store: Path, proc: subprocess.Popen, at_least: int, timeout: float = 120.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if (store / "results.parquet").exists():
            n = len(pd.read_parquet(store / "results.parquet"))
            if n >= at_least:
                return n
        assert proc.poll() is None, "the batch ended before it could be interrupted"
        time.sleep(0.05)
    raise AssertionError("no rows appeared")


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGKILL", "SIGINT"])
def test_resume_after_an_interrupted_batch_loses_and_duplicates_nothing(usvlab_cmd, tmp_path, sig):
    reg = make_registry()
    # runs long enough (a 1.5 km route, about 0.7 s each) that the batch is surely mid-way when
    # the first rows are written (2 s after it starts), whatever the machine's speed
    total = 24
    suite = small_suite(reg, tmp_path / "suite", count=total, seed=7, route_length=1500.0)
    store = tmp_path / "st"
    cmd = [
        *usvlab_cmd,
        "batch",
        str(suite),
        "--out",
        str(store),
        "--avoidance",
        "pvo",
        "--metrics",
        "core,colregs",
        "--workers",
        "2",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen = _wait_for_rows(store, proc, 1)
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    if sig == "SIGINT":
        assert proc.returncode == 130 and "interrupted" in err
    else:
        assert proc.returncode == -signal.SIGKILL
    # every run finished before the signal is kept: the compacted table plus the journal
    kept = load_results(store)
    assert seen <= len(kept) < total and kept["config_hash"].is_unique
    if sig == "SIGINT":  # a clean stop compacts the journal and leaves no temporary file behind
        assert len(pd.read_parquet(store / "results.parquet")) == len(kept)
        assert not [p for p in store.rglob("*") if ".tmp" in p.name]
    resumed = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(kept)} already in the store" in resumed.stdout
    full = pd.read_parquet(store / "results.parquet")
    assert len(full) == total and full["config_hash"].is_unique and (full["status"] == "ok").all()
    # the rows kept from before the interruption are those a fresh batch gives
    fresh = tmp_path / "fresh"
    api.batch([suite], fresh, policies=("pvo",), registry=reg, metrics=["core", "colregs"], workers=2)
    pd.testing.assert_frame_equal(table(store), table(fresh), check_like=True)


def test_store_is_readable_while_written_and_replaces_rows_by_key(tmp_path):
    st = ResultStore(tmp_path, flush_interval=0.0)
    st.add({"scenario": "a", "avoidance": "pvo", "status": "failed", "error": "boom", "config_hash": "k1"})
    assert load_results(tmp_path)["status"].tolist() == ["failed"]
    st.add({"scenario": "a", "avoidance": "pvo", "status": "ok", "config_hash": "k1", "x": 1.5, "per": {"T1": 2.0}})
    st.add({"scenario": "b", "avoidance": "pvo", "status": "failed", "error": "x", "config_hash": "k2"})
    st.flush()  # (a flush may also be due by the interval, which grows with the cost of a write)
    df = load_results(tmp_path).set_index("config_hash").loc[["k1"]]
    assert len(df) == 1 and df["status"].iloc[0] == "ok" and df["per"].iloc[0] == '{"T1": 2.0}'
    assert len(load_results(tmp_path)) == 2
    assert ResultStore(tmp_path, resume=True).done() == {"a|pvo|-|k1"}
    with pytest.raises(UsvlabError, match="--resume"):
        ResultStore(tmp_path)


def test_report_builds_from_a_small_batch(usvlab_cmd, suite, tmp_path):
    store = tmp_path / "st"
    p = subprocess.run(
        [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", "pvo,vo", "--keep-runs", "--workers", "2"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert (store / "runs" / sorted(suite.iterdir())[0].stem / "pvo" / "trajectory.parquet").is_file()
    r = subprocess.run([*usvlab_cmd, "report", str(store)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    html = (store / "report.html").read_text()
    md = (store / "report.md").read_text()
    assert html.count("data:image/png;base64,") == 3  # distributions, outcome vs initial geometry, worst runs: embedded
    assert "Wilcoxon signed-rank" in html and "McNemar exact" in html
    for section in ("## By policy", "## By policy and encounter type", "## Paired comparisons against `pvo`"):
        assert section in md
    assert "| pvo " in md and "| vo " in md
    empty = subprocess.run([*usvlab_cmd, "report", str(tmp_path / "none")], capture_output=True, text=True, timeout=60)
    assert empty.returncode == 2 and "no results table" in empty.stderr


USER_METRIC = '''
from usvlab import hookimpl
from usvlab.contract.extensions import Metric


class FinalSpeed(Metric):
    """Speed over ground at the end of the run."""

    kind = "final_speed"
    columns = {"final_speed": "speed over ground at the end, m/s"}

    def compute(self, run):
        row = run.trajectory.iloc[-1]
        return {"final_speed": float((row["u"] ** 2 + row["v"] ** 2) ** 0.5)}


@hookimpl
def usvlab_register_metrics(register):
    register(FinalSpeed)
'''


def test_metrics_command_adds_a_user_metric_to_kept_runs_without_simulating(usvlab_cmd, suite, tmp_path):
    store = tmp_path / "st"
    base = [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", "pvo", "--keep-runs", "--metrics", "core"]
    assert subprocess.run(base, capture_output=True, text=True, timeout=300).returncode == 0
    trajectories = {p: p.stat().st_mtime_ns for p in store.rglob("trajectory.parquet")}
    assert len(trajectories) == 4
    (tmp_path / "my_metric.py").write_text(USER_METRIC)
    env = {**os.environ, "USVLAB_PLUGINS": "my_metric", "PYTHONPATH": str(tmp_path)}
    p = subprocess.run([*usvlab_cmd, "metrics", str(store)], capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    df = load_results(store)
    assert df["final_speed"].between(3.0, 7.0).all() and df["colreg_score"].notna().any()
    assert {p: p.stat().st_mtime_ns for p in store.rglob("trajectory.parquet")} == trajectories  # nothing re-simulated
    assert "final_speed" in (next(iter(trajectories)).parent / "metrics.json").read_text()
    nokeep = tmp_path / "nokeep"
    assert (
        subprocess.run([*base[:4], str(nokeep), *base[5:-3], "--metrics", "core"], capture_output=True, timeout=300).returncode
        == 0
    )
    miss = subprocess.run([*usvlab_cmd, "metrics", str(nokeep)], capture_output=True, text=True, timeout=60)
    assert miss.returncode == 2 and "--keep-runs" in miss.stderr


def test_every_multi_run_command_goes_through_the_engine(tmp_path):
    """compare writes the result store's table too."""
    from usvlab.sim.templates import template_path

    reg = make_registry()
    sc = api.load(template_path("paper/head_on"), ["duration=20"], registry=reg)
    api.compare(sc, ["pvo", "none"], tmp_path / "cmp", registry=reg, workers=1, figures=False)
    df = load_results(tmp_path / "cmp")
    assert sorted(df["avoidance"]) == ["none", "pvo"] and "colreg_score" in df


def test_execute_outcomes_follow_the_jobs(suite):
    reg = make_registry()
    scs = [api.load(p, registry=reg) for p in sorted(suite.iterdir())[:2]]
    jobs = [Job(s.name, "pvo", None, scenario=s.with_component("avoidance", "pvo", registry=reg)) for s in scs]
    jobs.append(Job("broken", "pvo", None, error="scenario could not be built: because"))
    out = execute(jobs, reg, workers=2, metrics=["core"])
    assert [o.scenario for o in out] == [s.name for s in scs] + ["broken"]
    assert out[0].ok and out[1].ok and not out[2].ok and "because" in (out[2].error or "")
    assert sys.modules.get("usvlab.study.batch") is not None


def test_metric_parameters_from_the_command_line(usvlab_cmd, suite, tmp_path):
    import json

    store = tmp_path / "st"
    cmd = [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", "pvo", "--metrics", "core,colregs"]
    p = subprocess.run([*cmd, "--metric-param", "colregs.early_tcpa=99", "--metric-param", "colregs.late_tcpa=98"],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert json.loads((store / "batch.json").read_text())["metrics"]["colregs"]["early_tcpa"] == 99
    df = load_results(store)
    early = [e.get("early") for v in df["colregs"] for e in json.loads(v).values() if "early" in e]
    assert early and all(x == 0.0 for x in early)  # no action is that early
    bad = subprocess.run([*cmd, "--out", str(tmp_path / "b"), "--metric-param", "colregs.early_tcpa=-1"],
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert bad.returncode == 2 and "early_tcpa" in bad.stderr and "Traceback" not in bad.stderr


def test_report_works_on_a_partial_store(tmp_path):
    """A report of the rows written so far: no batch.json yet, a failed run, metrics missing for some columns."""
    from usvlab.study.report import build_report

    st = ResultStore(tmp_path, flush_interval=0.0)
    st.add(
        {
            "scenario": "a",
            "avoidance": "pvo",
            "status": "ok",
            "config_hash": "k1",
            "min_distance": 25.0,
            "collided": False,
            "safety_violated": False,
            "reached_goal": True,
            "encounter": "head_on",
            "d_min": 20.0,
        }
    )
    st.add({"scenario": "a", "avoidance": "vo", "status": "failed", "error": "the closed-loop prediction diverged",
            "config_hash": "k2"})  # fmt: skip
    st.flush()
    html, md = build_report(tmp_path)
    text = md.read_text()
    assert "2 run(s) of 1 scenario(s)" in text and "1 failed" in text
    assert "| pvo " in text and "0.0 % [0.0, 79.3]" in text  # one run: a wide interval
    assert "the closed-loop prediction diverged" in html.read_text()
    assert "trajectories need &#x27;usvlab batch --keep-runs&#x27;" in html.read_text()


def test_a_row_torn_by_a_crash_is_cut_before_the_next_one_is_journaled(tmp_path):
    st = ResultStore(tmp_path, flush_interval=1e9)
    st.add({"scenario": "a", "avoidance": "pvo", "status": "ok", "config_hash": "k1", "x": 1.0})
    os.close(st._journal)  # the process dies here: no compaction
    journal = tmp_path / "journal.jsonl"
    journal.write_bytes(journal.read_bytes() + b'{"scenario": "b", "avo')  # a row cut mid-write
    resumed = ResultStore(tmp_path, resume=True)
    assert resumed.torn_rows == 1 and len(resumed) == 1
    resumed.add({"scenario": "c", "avoidance": "pvo", "status": "ok", "config_hash": "k3", "x": 3.0})
    assert sorted(load_results(tmp_path)["scenario"]) == ["a", "c"]  # the journal reads whole again
    resumed.close()
    assert sorted(pd.read_parquet(tmp_path / "results.parquet")["scenario"]) == ["a", "c"]

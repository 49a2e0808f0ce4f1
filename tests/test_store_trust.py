"""Studies that can be trusted: each run counted once, every finished run kept, named variants,
validation before the first run, damaged stores explained, crashes and hangs survived.

Every test drives the real ``usvlab`` command in a subprocess, as a user would."""

from __future__ import annotations

import json
import os
import resource
import subprocess
from pathlib import Path

import pandas as pd
import pytest
import yaml

from usvlab.app import api
from usvlab.sim.registry import make_registry
from usvlab.study.store import current_results, load_results

pytestmark = pytest.mark.slow


def _suite(out: Path, count: int = 3, seed: int = 3) -> Path:
    """A generated suite of short encounters (a 300 m route: well under a second a run)."""
    api.generate(
        "colreg", out, count=count, seed=seed, params={"route_length": 300.0, "tcpa": [20, 30]}, registry=make_registry()
    )
    return out


def _run(cmd: list[str], env: dict[str, str] | None = None, **kw) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env, **kw)


def _batch(usvlab_cmd, suite: Path, store: Path, *extra: str, env=None) -> subprocess.CompletedProcess[str]:
    args = [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--metrics", "core,colregs", "--workers", "2", *extra]
    return _run(args, env=env)


def _edit(path: Path, **changes) -> None:
    data = yaml.safe_load(path.read_text())
    data.update(changes)
    path.write_text(yaml.safe_dump(data))


def _plugin_env(tmp_path: Path, name: str, source: str) -> dict[str, str]:
    (tmp_path / f"{name}.py").write_text(source)
    return {**os.environ, "USVLAB_PLUGINS": name, "PYTHONPATH": str(tmp_path)}


def test_edit_add_remove_and_resume_counts_each_run_once(usvlab_cmd, tmp_path):
    suite = _suite(tmp_path / "suite")
    store = tmp_path / "st"
    first = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo,vo")
    assert first.returncode == 0, first.stderr
    files = sorted(suite.glob("*.yaml"))
    _edit(files[0], duration=55.0)  # edited: its two rows are superseded and run again
    removed = files[1].stem
    files[1].unlink()  # removed: its rows stop counting
    added = _suite(tmp_path / "more", count=1, seed=99)
    (suite / "added.yaml").write_text(next(added.glob("*.yaml")).read_text().replace(next(added.glob("*.yaml")).stem, "added"))
    again = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo,vo", "--resume")
    assert again.returncode == 0, again.stderr
    assert "2 row(s) superseded" in again.stdout and "1 scenario(s) removed from the suite (2 row(s))" in again.stdout
    assert "4 run(s) done, 2 already in the store" in again.stdout
    every = load_results(store)
    assert len(every) == 10 and every["state"].value_counts().to_dict() == {"current": 6, "superseded": 2, "removed": 2}
    counted = current_results(every)
    assert len(counted) == 6 and counted["scenario"].nunique() == 3 and removed not in set(counted["scenario"])
    edited = counted[counted["scenario"] == files[0].stem]
    assert (edited["sim_time"] <= 55.0 + 1e-9).all()  # the rows that count are the new configuration's
    rep = _run([*usvlab_cmd, "report", str(store)])
    assert rep.returncode == 0, rep.stderr
    md = (store / "report.md").read_text()
    assert "6 run(s) of 3 scenario(s) with 2 policy(ies); 0 failed" in md
    # a changed --set supersedes every row of the scenarios it touches, the variants not run this time included
    third = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo", "--resume", "--set", "duration=50")
    assert third.returncode == 0, third.stderr
    assert "6 row(s) superseded" in third.stdout and "3 run(s) done, 0 already" in third.stdout
    counted = current_results(load_results(store))
    assert len(counted) == 3 and set(counted["variant"]) == {"pvo"}
    invocations = json.loads((store / "batch.json").read_text())["invocations"]
    assert [i["invocation"] for i in invocations] == [1, 2, 3] and invocations[2]["overrides"] == ["duration=50"]


def test_named_variants_label_rows_folders_and_the_report(usvlab_cmd, tmp_path):
    suite = _suite(tmp_path / "suite", count=2)
    store = tmp_path / "st"
    res = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo,pvo_d30=pvo:{d_min: 30},vo", "--keep-runs")
    assert res.returncode == 0, res.stderr
    df = load_results(store)
    assert sorted(df["variant"].unique()) == ["pvo", "pvo_d30", "vo"]
    assert set(df.loc[df["variant"] == "pvo_d30", "avoidance"]) == {"pvo"}
    assert df.loc[df["variant"] == "pvo_d30", "variant_params"].iloc[0] == '{"d_min": 30}'
    assert df.groupby("variant")["variant_hash"].nunique().eq(1).all() and df["variant_hash"].nunique() == 3
    run = next((store / "runs").iterdir()) / "pvo_d30"
    assert yaml.safe_load((run / "config.yaml").read_text())["components"]["avoidance"]["params"]["d_min"] == 30
    rep = _run([*usvlab_cmd, "report", str(store), "--reference", "pvo_d30"])
    assert rep.returncode == 0, rep.stderr
    md = (store / "report.md").read_text()
    assert "Paired comparisons against `pvo_d30`" in md and "pvo - pvo_d30" in md and "vo - pvo_d30" in md
    bad_ref = _run([*usvlab_cmd, "report", str(store), "--reference", "nope"])
    assert bad_ref.returncode == 2 and "'nope' is not a variant" in bad_ref.stderr and "pvo_d30" in bad_ref.stderr
    # the same label for another configuration is refused, naming both
    clash = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo_d30=pvo:{d_min: 25}", "--resume")
    assert clash.returncode == 2 and "pvo_d30" in clash.stderr and '"d_min": 30' in clash.stderr and '"d_min": 25' in clash.stderr
    twice = _batch(usvlab_cmd, suite, tmp_path / "twice", "--avoidance", "pvo,pvo")
    assert twice.returncode == 2 and "given twice" in twice.stderr and not (tmp_path / "twice").exists()
    # a policies file
    (tmp_path / "variants.yaml").write_text("base: pvo\nwide: {kind: pvo, params: {d_min: 40}}\n")
    from_file = _batch(usvlab_cmd, suite, tmp_path / "file", "--avoidance", str(tmp_path / "variants.yaml"))
    assert from_file.returncode == 0, from_file.stderr
    assert sorted(load_results(tmp_path / "file")["variant"].unique()) == ["base", "wide"]
    # compare takes variants too
    cmp = _run([*usvlab_cmd, "compare", str(next(suite.glob("*.yaml"))), "--avoidance", "pvo,tight=pvo:{d_min: 15}",
                "--out", str(tmp_path / "cmp"), "--no-figures"])  # fmt: skip
    assert cmp.returncode == 0, cmp.stderr
    assert (tmp_path / "cmp" / "tight" / "metrics.json").is_file() and "tight" in (tmp_path / "cmp" / "metrics.md").read_text()


def test_every_job_is_validated_before_the_first_run(usvlab_cmd, tmp_path):
    suite = _suite(tmp_path / "suite", count=3)
    store = tmp_path / "st"
    res = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo,wide=pvo:{d_min: -5}")
    assert res.returncode == 2
    assert res.stderr.count("variant 'wide'") == 1 and "all 3 scenario(s)" in res.stderr and "d_min" in res.stderr
    assert not store.exists()  # nothing was run or written
    unknown = _batch(usvlab_cmd, suite, store, "--avoidance", "pvo,x=pvo:{dmin: 5}")
    assert unknown.returncode == 2 and "unknown parameter(s) dmin" in unknown.stderr and "d_min" in unknown.stderr


def test_resume_and_overwrite_together_are_refused(usvlab_cmd, tmp_path):
    res = _batch(usvlab_cmd, _suite(tmp_path / "suite", count=1), tmp_path / "st", "--resume", "--overwrite")
    assert res.returncode == 2 and "not both" in res.stderr and not (tmp_path / "st").exists()


BAD_METRIC = '''
from usvlab import hookimpl
from usvlab.contract.extensions import Metric


class Flaky(Metric):
    """Returns a number for some runs and text for others: a plugin bug the store must not swallow."""

    kind = "flaky"
    columns = {"flaky_value": "a number"}

    def compute(self, run):
        return {"flaky_value": "text" if "00000" in run.scenario.name else 1.0}


@hookimpl
def usvlab_register_metrics(register):
    register(Flaky)
'''


def test_a_metric_of_the_wrong_type_fails_its_run_naming_the_plugin(usvlab_cmd, tmp_path):
    suite = _suite(tmp_path / "suite", count=3)
    env = _plugin_env(tmp_path, "flaky_metric", BAD_METRIC)
    store = tmp_path / "st"
    args = [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", "pvo", "--metrics", "core,flaky"]
    res = _run(args, env=env)
    assert res.returncode == 5, res.stderr
    df = load_results(store)
    bad = df[df["status"] != "ok"]
    assert len(bad) == 1 and "metric 'flaky' returned str" in bad["error"].iloc[0] and "declares as float" in bad["error"].iloc[0]
    assert (df.loc[df["status"] == "ok", "flaky_value"] == 1.0).all()
    assert len(pd.read_parquet(store / "results.parquet")) == 3


def _limit_file_size(limit: int):
    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_full_disk_loses_only_the_runs_in_flight(usvlab_cmd, tmp_path):
    """Files may not grow past 12 kB (``ulimit -f``): the journal fills up mid-batch."""
    suite = _suite(tmp_path / "suite", count=8)
    store = tmp_path / "st"
    args = [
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
        "1",
    ]
    full = subprocess.run(args, capture_output=True, text=True, timeout=600, preexec_fn=_limit_file_size(12_000))
    assert full.returncode == 4, (full.returncode, full.stderr)
    assert "journal" in full.stderr and "--resume" in full.stderr and "Traceback" not in full.stderr
    kept = load_results(store)
    assert 0 < len(kept) < 8 and (kept["status"] == "ok").all()
    resumed = _run([*args, "--resume"])
    assert resumed.returncode == 0, resumed.stderr
    assert f"{len(kept)} already in the store" in resumed.stdout
    final = load_results(store)
    assert len(final) == 8 and final["config_hash"].is_unique and len(pd.read_parquet(store / "results.parquet")) == 8


def test_damaged_foreign_and_empty_stores_are_explained(usvlab_cmd, tmp_path):
    suite = _suite(tmp_path / "suite", count=2)
    store = tmp_path / "st"
    assert _batch(usvlab_cmd, suite, store, "--avoidance", "pvo", "--keep-runs").returncode == 0
    table = store / "results.parquet"
    good = table.read_bytes()
    # a truncated trajectory: metrics skips that run, names it and goes on; report still builds
    traj = sorted(store.glob("runs/*/pvo/trajectory.parquet"))
    traj[0].write_bytes(traj[0].read_bytes()[:200])
    met = _run([*usvlab_cmd, "metrics", str(store), "--metrics", "core"])
    assert met.returncode == 0, met.stderr
    assert f"skipped {traj[0].parent}" in met.stderr and "recomputed the metrics of 2 row(s)" in met.stdout
    assert _run([*usvlab_cmd, "report", str(store)]).returncode == 0
    # a truncated table
    table.write_bytes(good[: len(good) // 2])
    for cmd in (["report", str(store)], ["metrics", str(store)]):
        p = _run([*usvlab_cmd, *cmd])
        assert p.returncode == 2 and "cannot be read" in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = _batch(usvlab_cmd, suite, store, "--resume")
    assert p.returncode == 2 and "cannot be read" in p.stderr and "--overwrite" in p.stderr
    # a foreign table
    pd.DataFrame({"a": [1, 2], "b": ["x", "y"]}).to_parquet(table)
    p = _run([*usvlab_cmd, "report", str(store)])
    assert p.returncode == 2 and "not a usvlab result table" in p.stderr and "scenario" in p.stderr
    # an empty table
    pd.DataFrame({"scenario": pd.Series([], dtype=str), "avoidance": [], "status": [], "config_hash": []}).to_parquet(table)
    p = _run([*usvlab_cmd, "report", str(store)])
    assert p.returncode == 2 and "holds no run that counts" in p.stderr


FAILING_POLICY = '''
import os
import signal
import time

from usvlab import ComponentParams, hookimpl
from usvlab.contract.components import AvoidancePolicy


class Crash(AvoidancePolicy):
    """Passes the guidance through, or kills its worker (``segv``), or never returns (``hang``)."""

    kind = "crash_on_some"

    class Params(ComponentParams):
        behaviour: str = "pass"

    def decide(self, t, eta, nu, obstacles, command):
        if t > 1.0 and self.params.behaviour == "segv":
            os.kill(os.getpid(), signal.SIGSEGV)
        if t > 1.0 and self.params.behaviour == "hang":
            while True:
                time.sleep(1.0)
        return self.passes_through(command)


@hookimpl
def usvlab_register_avoidance(register):
    register(Crash)
'''


def test_a_dying_worker_and_a_hung_run_fail_their_runs_only(usvlab_cmd, tmp_path):
    suite = _suite(tmp_path / "suite", count=2)
    env = _plugin_env(tmp_path, "crash_policy", FAILING_POLICY)
    store = tmp_path / "st"
    variants = "ok=crash_on_some,die=crash_on_some:{behaviour: segv},hang=crash_on_some:{behaviour: hang}"
    args = [*usvlab_cmd, "batch", str(suite), "--out", str(store), "--avoidance", variants, "--metrics", "core"]
    res = _run([*args, "--workers", "2", "--run-timeout", "5"], env=env)
    assert res.returncode == 5, res.stderr
    df = load_results(store)
    by = {v: g for v, g in df.groupby("variant")}
    assert len(df) == 6 and (by["ok"]["status"] == "ok").all()
    assert by["die"]["error"].str.contains("worker died").all() and by["die"]["error"].str.contains("SIGSEGV").all()
    assert by["hang"]["error"].str.contains("run timeout of 5 s").all()
    assert "failed: " in res.stderr and "worker died" in res.stderr

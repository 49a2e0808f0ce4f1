"""Batches: policies compared on a scenario, failures recorded, the compare/paper/bench commands."""

import json
import subprocess
from pathlib import Path

import pandas as pd
import pytest

import usvlab
from usvlab.app.api import compare
from usvlab.sim.config import load_scenario
from usvlab.study.tables import markdown_table, metrics_frame

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

HEAD_ON = SCENARIOS / "paper" / "head_on.yaml"


@pytest.mark.slow
def test_batch_survives_a_failing_run_and_records_why(tmp_path):
    sc = load_scenario(HEAD_ON, ["duration=30"])
    outcomes, _ = compare(
        sc,
        ["pvo", "vo", "none"],
        tmp_path,
        workers=1,
        figures=False,
        policy_overrides={"vo": ["components.controller.params.K_ppsi=400"]},
    )
    by = {o.avoidance: o for o in outcomes}
    assert by["pvo"].ok and by["none"].ok and not by["vo"].ok
    assert "diverged" in by["vo"].error and "plant" in by["vo"].error
    assert "diverged" in (tmp_path / "vo" / "error.txt").read_text()
    assert not (tmp_path / "vo" / "metrics.json").exists()
    assert (tmp_path / "pvo" / "metrics.json").exists()
    table = (tmp_path / "metrics.md").read_text()
    assert "failed: simulation stopped" in table and "| pvo" in table
    csv = pd.read_csv(tmp_path / "metrics.csv")
    assert list(csv["avoidance"]) == ["pvo", "vo", "none"]
    assert csv.loc[csv["avoidance"] == "none", "collided"].item()
    assert "min_distance.OV" in csv.columns


@pytest.mark.slow
def test_parallel_batch_gives_the_same_metrics_as_serial(tmp_path):
    sc = load_scenario(HEAD_ON, ["duration=40"])
    _, serial = compare(sc, ["pvo", "sbg_srf"], tmp_path / "a", workers=1, figures=False)
    _, par = compare(sc, ["pvo", "sbg_srf"], tmp_path / "b", workers=2, figures=False)
    cols = [c for c in serial.columns if c != "wall_time"]
    pd.testing.assert_frame_equal(serial[cols], par[cols])


class Cautious(usvlab.AvoidancePolicy):
    """Halves the speed whenever an obstacle is within 60 m (test component registered from Python)."""

    kind = "cautious"
    modes = ("cruise", "slow")
    passive_modes = frozenset({"cruise"})

    class Params(usvlab.ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        import numpy as np

        near = len(obstacles) and np.hypot(*(obstacles.position - eta[:2]).T).min() < 60.0
        d = self.passes_through(command)
        return usvlab.AvoidanceDecision(d.speed / 2, d.heading, "slow") if near else d


class CautiousPlugin:
    @usvlab.hookimpl
    def usvlab_register_avoidance(self, register):
        register(Cautious)


@pytest.mark.slow
def test_components_registered_from_python_take_part_in_parallel_batches(tmp_path):
    reg = usvlab.make_registry([CautiousPlugin()])
    sc = load_scenario(HEAD_ON, ["duration=30"], registry=reg)
    outcomes, frame = compare(sc, ["cautious", "none"], tmp_path, registry=reg, workers=2, figures=False)
    assert all(o.ok for o in outcomes), [o.error for o in outcomes]
    by = frame.set_index("avoidance")
    assert by.loc["cautious", "time_in_avoidance"] > 0 and by.loc["none", "time_in_avoidance"] == 0
    traj = pd.read_parquet(tmp_path / "cautious" / "trajectory.parquet")
    assert set(traj.loc[traj["avoiding"], "mode"].astype(str)) == {"slow"}


def test_markdown_table_formats_values():
    frame = metrics_frame([])
    assert (
        markdown_table(
            pd.DataFrame(
                {"scenario": ["s"], "avoidance": ["pvo"], "status": ["ok"], "min_distance": [19.756], "collided": [False]}
            )
        ).count("19.76")
        == 1
    )
    assert frame.empty


@pytest.mark.slow
def test_compare_command(usvlab_cmd, tmp_path):
    out = tmp_path / "cmp"
    p = subprocess.run(
        [*usvlab_cmd, "compare", str(HEAD_ON), "--avoidance", "pvo,vo", "--out", str(out), "--jobs", "2", "--set", "duration=40"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "| head_on" in p.stdout and "pvo" in p.stdout
    for f in ("metrics.md", "metrics.csv", "trajectory.png", "distance_xte.png", "course_speed.png"):
        assert (out / f).exists()
    for pol in ("pvo", "vo"):
        assert json.loads((out / pol / "metrics.json").read_text())["avoidance"] == pol
    bad = subprocess.run([*usvlab_cmd, "compare", str(HEAD_ON), "--avoidance", "pvo,ov"], capture_output=True, text=True)
    assert bad.returncode != 0 and "Did you mean 'vo'" in bad.stderr


@pytest.mark.slow
def test_bench_command_prints_its_figures(usvlab_cmd, tmp_path):
    p = subprocess.run(
        [*usvlab_cmd, "bench", "--quick", "--output", str(tmp_path / "b.json")], capture_output=True, text=True, timeout=600
    )
    assert p.returncode == 0, p.stderr
    figures = json.loads(p.stdout)
    assert figures == json.loads((tmp_path / "b.json").read_text())
    for key in ("pvo_candidate_steps_per_s", "pvo_reference_candidate_steps_per_s", "realtime_factor_multi_vessel"):
        assert figures[key] > 0
    assert set(figures["pvo_decision_ms"]) == {"1", "4", "16", "64"}
    assert figures["batch"]["runs_per_s_jobs_1"] > 0
    world = figures["realtime_factor_world"]
    assert set(world) == {"calm", "ignore", "true", "estimated", "ignore_ratio", "true_ratio", "estimated_ratio"}
    assert all(v > 0 for v in world.values())
    assert figures["grid_candidates"] == 17 * 89  # [0, 8] m/s every 0.5, psi +- 1.57 rad every 2 deg
    envs = figures["vector_env"]
    assert all(envs[k] > 0 for k in ("native_1_env_steps_per_s", "native_64_envs_steps_per_s", "sync_64_envs_steps_per_s"))
    assert envs["native_64_speedup_over_sync"] == envs["native_64_envs_steps_per_s"] / envs["sync_64_envs_steps_per_s"]


@pytest.mark.slow
def test_sweep_runs_the_cartesian_product_and_records_what_a_policy_cannot_take(tmp_path):
    import yaml

    from usvlab.app.api import sweep
    from usvlab.study.pipeline import parse_vary

    sc = load_scenario(HEAD_ON, ["duration=30"])
    vary = ["components.avoidance.params.obstacle_domain_radius=12,13", "components.avoidance.params.gamma=20,40"]
    assert parse_vary(vary)[1] == ("components.avoidance.params.gamma", [20, 40])
    outcomes, frame = sweep(sc, ["pvo", "sbg_srf"], vary, tmp_path, workers=1)
    assert len(outcomes) == 8
    ok = frame[frame["status"] == "ok"]
    assert set(ok["avoidance"]) == {"pvo"} and len(ok) == 4
    assert frame.loc[frame["avoidance"] == "sbg_srf", "status"].str.startswith("failed: invalid configuration").all()
    assert all("unknown field 'gamma'" in o.error for o in outcomes if o.avoidance == "sbg_srf")
    for o in outcomes:
        if o.ok:
            params = yaml.safe_load((o.out_dir / "config.yaml").read_text())["components"]["avoidance"]["params"]
            row = frame[(frame["setting"] == o.out_dir.parent.name) & (frame["avoidance"] == "pvo")].iloc[0]
            assert params["obstacle_domain_radius"] == row["components.avoidance.params.obstacle_domain_radius"]
            assert params["gamma"] == row["components.avoidance.params.gamma"]
    md = (tmp_path / "sweep.md").read_text()
    assert md.splitlines()[0].split("|")[2].strip() == "obstacle_domain_radius"
    assert pd.read_csv(tmp_path / "sweep.csv").shape[0] == 8


@pytest.mark.slow
def test_sweep_command(usvlab_cmd, tmp_path):
    p = subprocess.run(
        [
            *usvlab_cmd,
            "sweep",
            str(HEAD_ON),
            "--vary",
            "components.avoidance.params.obstacle_domain_radius=12,13",
            "--avoidance",
            "pvo",
            "--out",
            str(tmp_path),
            "--set",
            "duration=30",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.count("| pvo") == 2
    bad = subprocess.run([*usvlab_cmd, "sweep", str(HEAD_ON), "--vary", "novalues"], capture_output=True, text=True)
    assert bad.returncode != 0 and "dotted.path=v1,v2" in bad.stderr
    bad = subprocess.run([*usvlab_cmd, "sweep", str(HEAD_ON), "--vary", "obstacles.5.speed=1,2"], capture_output=True, text=True)
    assert bad.returncode != 0 and "out of range" in bad.stderr

"""What a study shows: the initial geometry of each run, COLREG scores of runs that collide, and
scenarios whose obstacle waypoints would be ignored."""

from __future__ import annotations

import re
import subprocess

import pytest

from usvlab.app import api
from usvlab.contract.errors import ConfigError
from usvlab.contract.extensions import RunRecord
from usvlab.sim.registry import make_registry
from usvlab.sim.templates import template_path
from usvlab.study.batch import metric_plugins
from usvlab.study.evaluation import evaluate_metrics
from usvlab.study.store import load_results


@pytest.fixture(scope="module")
def reg():
    return make_registry()


def test_initial_geometry_is_what_the_generator_drew(reg, tmp_path):
    paths = api.generate(
        "colreg", tmp_path / "s", count=6, seed=11, params={"targets": [1, 2], "route_length": 400.0}, registry=reg
    )
    (initial,) = metric_plugins(reg, ["initial_geometry"])
    for path in paths:
        sc = api.load(path, registry=reg)
        drawn = {
            m["name"]: (m["type"], float(m["tcpa"]), float(m["dcpa"]))
            for m in re.finditer(
                r"(?P<name>T\d+) (?P<type>\w+) \(TCPA (?P<tcpa>[\d.]+) s, DCPA (?P<dcpa>[\d.]+) m\)", sc.description
            )
        }
        assert drawn and len(drawn) == len(sc.obstacles)
        short = sc.with_changes({"duration": 1.0}, registry=reg)  # only the first row matters
        res = api.run(short, registry=reg)
        values = evaluate_metrics(RunRecord(short, res.trajectory, 0.0, reg), [initial])
        for name, (kind, tcpa, dcpa) in drawn.items():
            g = values["initial_geometry"][name]
            assert g["type"] == kind
            assert g["tcpa"] == pytest.approx(tcpa, abs=0.05) and g["dcpa"] == pytest.approx(dcpa, abs=0.05)
        assert values["initial_encounter"] == "+".join(sorted(k for k, _, _ in drawn.values()))
        primary = min(drawn.values(), key=lambda d: d[2])
        assert values["initial_dcpa"] == pytest.approx(primary[2], abs=0.05)


def test_a_run_that_collides_scores_zero_and_says_why(reg):
    sc = api.load(template_path("paper/head_on"), kinds={"avoidance": "none"}, registry=reg)  # reciprocal courses, one line
    res = api.run(sc, registry=reg)
    assert res.metrics.collided
    (colregs,) = metric_plugins(reg, ["colregs"])
    values = evaluate_metrics(RunRecord(sc, res.trajectory, 0.0, reg), [colregs])
    assert values["colreg_score"] == 0.0 and values["colreg_void"].startswith("collision with ")
    applied = [r for r in ("rule8", "rule13", "rule14", "rule15", "rule16", "rule17") if values[f"colreg_{r}"] is not None]
    assert applied and all(values[f"colreg_{r}"] == 0.0 for r in applied)
    assert all(e["void"] == values["colreg_void"] for e in values["colregs"].values())
    # the same encounter avoided: a positive score and no reason
    kept = api.run(sc.with_component("avoidance", "pvo", registry=reg), registry=reg)
    ok = evaluate_metrics(RunRecord(sc, kept.trajectory, 0.0, reg), [colregs])
    assert not kept.metrics.collided and ok["colreg_void"] is None and ok["colreg_score"] > 0.0


def test_obstacle_waypoints_a_traffic_model_ignores_are_refused(reg, usvlab_cmd, tmp_path):
    sc = api.load(template_path("paper/head_on"), registry=reg)
    obstacle = {**sc.obstacles[0].model_dump(mode="json"), "waypoints": [[300.0, 0.0], [0.0, 0.0]]}
    with pytest.raises(ConfigError) as exc:
        sc.with_changes({"obstacles": [obstacle]}, registry=reg)
    (where, msg), *_ = exc.value.problems
    assert where == "obstacles.0.waypoints" and "'constant_velocity' ignores" in msg and "reactive" in msg
    reactive = sc.with_component("traffic", "reactive", registry=reg).with_changes({"obstacles": [obstacle]}, registry=reg)
    assert reactive.obstacles[0].waypoints is not None
    path = tmp_path / "w.yaml"
    path.write_text(sc.with_component("traffic", "reactive", registry=reg).with_changes({"obstacles": [obstacle]}).to_yaml())
    p = subprocess.run([*usvlab_cmd, "validate", str(path), "--set", "components.traffic.kind=constant_velocity"],
                       capture_output=True, text=True, timeout=60)  # fmt: skip
    assert p.returncode == 2 and "obstacles.0.waypoints" in p.stderr and "reactive" in p.stderr


@pytest.mark.slow
def test_the_report_plots_outcomes_against_the_initial_geometry(usvlab_cmd, tmp_path, reg):
    api.generate("colreg", tmp_path / "s", count=3, seed=2, params={"route_length": 300.0, "tcpa": [20, 30]}, registry=reg)
    store = tmp_path / "st"
    api.batch([tmp_path / "s"], store, policies="pvo,vo", metrics=["core", "colregs", "initial_geometry"], registry=reg)
    df = load_results(store)
    assert df["initial_tcpa"].between(20, 30).all() and df["initial_geometry"].str.startswith("{").all()
    p = subprocess.run([*usvlab_cmd, "report", str(store)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "Outcome against the initial geometry" in (store / "report.html").read_text()

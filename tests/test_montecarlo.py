"""Monte-Carlo batches: reproducible sampling, encounter geometry, aggregation, the command."""

import math
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usvlab.contract.cpa import cpa
from usvlab.contract.errors import ConfigError
from usvlab.contract.kinematics import course_velocity
from usvlab.sim.config import load_scenario
from usvlab.sim.registry import make_registry
from usvlab.sim.templates import list_templates, template_path
from usvlab.study.montecarlo import MonteCarloSpec, load_spec, run_batch, samples
from usvlab.study.stats import wilson as _wilson
from usvlab_generators import ObstacleDistribution, sample_obstacles

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

SPEC = SCENARIOS / "montecarlo" / "random_encounters.yaml"


def spec(**kw):
    return MonteCarloSpec(**{"name": "t", "base": "paper/head_on", "runs": 3, "seed": 7, **kw})


def test_bundled_spec_is_valid_and_not_a_template():
    sp = load_spec(SPEC)
    assert sp.runs == 200 and sp.policies == ["pvo", "vo", "sbg_srf", "none"]
    assert not any(name.startswith("montecarlo/") for name in list_templates())


def test_bad_spec_names_file_and_field(tmp_path):
    p = tmp_path / "mc.yaml"
    p.write_text("name: x\nbase: paper/head_on\nobstacles: {speed: [5, 1], cuont: 2}\n")
    with pytest.raises(ConfigError) as ei:
        samples(load_spec(p), make_registry(), source=str(p))  # the generator validates the distribution
    fields = dict(ei.value.problems)
    assert str(p) in str(ei.value)
    assert "did you mean 'count'" in fields["obstacles.cuont"]


@given(seed=st.integers(0, 2**31), i=st.integers(0, 500))
@settings(max_examples=30)
def test_obstacles_are_on_collision_courses_with_the_nominal_own_ship(seed, i):
    dist = ObstacleDistribution()
    base = load_scenario(template_path("paper/head_on"))
    own = base.own_ship
    v_own = course_velocity(own.cruise_speed, own.heading)
    obs = sample_obstacles(dist, base, seed, i)
    assert dist.count[0] <= len(obs) <= dist.count[1]
    for o in obs:
        v = course_velocity(o["speed"], o["heading"])
        t, d = cpa(np.array(own.position), v_own, np.array(o["position"]), v)
        # the meeting point is within miss_distance of the nominal own ship at t_enc (its CPA is at least as close)
        assert d <= dist.miss_distance + 1e-6
        assert t >= 0.0
        assert math.hypot(o["position"][0] - own.position[0], o["position"][1] - own.position[1]) >= 60.0
        assert 1.0 <= o["speed"] <= 5.0


def test_sampling_is_reproducible_and_independent_of_the_batch_size():
    reg = make_registry()
    a, b, c = samples(spec(runs=3), reg), samples(spec(runs=5), reg), samples(spec(seed=8), reg)
    assert a[2].model_dump() == b[2].model_dump() and a[2].obstacles != c[2].obstacles


def test_wilson_interval():
    lo, hi = _wilson(0, 20)
    assert lo == 0.0 and 0.15 < hi < 0.17
    lo, hi = _wilson(10, 20)
    assert lo < 0.5 < hi


@pytest.mark.slow
def test_batch_runs_every_policy_on_the_same_samples(tmp_path):
    sp = spec(policies=["pvo", "none"], overrides=["duration=60"])
    outcomes, summary = run_batch(sp, tmp_path, registry=make_registry(), workers=1)
    assert len(outcomes) == 6 and all(o.ok for o in outcomes)
    runs = pd.read_csv(tmp_path / "runs.csv")
    assert set(runs["sample"]) == {"t_0000", "t_0001", "t_0002"}
    none = summary.set_index("policy").loc["none"]
    assert none["collision_rate"] > 0.5  # on collision courses, pure path following collides
    pvo_md = runs[runs.avoidance == "pvo"].set_index("sample")["min_distance"]
    none_md = runs[runs.avoidance == "none"].set_index("sample")["min_distance"]
    assert none["paired_min_distance_diff_mean"] == pytest.approx((none_md - pvo_md).mean())
    assert none["paired_ci_low"] <= none["paired_min_distance_diff_mean"] <= none["paired_ci_high"]
    md = (tmp_path / "summary.md").read_text()
    assert md.count("| pvo |") == 2  # the main table and the table by number of obstacles
    assert "By number of obstacles" in md
    assert (tmp_path / "min_distance.png").exists()
    for s in ("t_0000", "t_0001", "t_0002"):
        assert (tmp_path / "runs" / s / "pvo" / "metrics.json").exists()


@pytest.mark.slow
def test_montecarlo_command(usvlab_cmd, tmp_path):
    p = subprocess.run(
        [
            *usvlab_cmd,
            "montecarlo",
            str(SPEC),
            "--runs",
            "2",
            "--out",
            str(tmp_path),
            "--jobs",
            "2",
            "--set",
            "policies=[pvo,sbg_srf]",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "Monte-Carlo batch `random_encounters`" in p.stdout and "| sbg_srf |" in p.stdout
    assert len(pd.read_csv(tmp_path / "runs.csv")) == 4

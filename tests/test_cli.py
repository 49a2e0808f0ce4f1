"""The real ``usvlab`` commands, run as a user runs them (subprocesses)."""

import json
import subprocess
from pathlib import Path

import pandas as pd
import pytest
import yaml

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


CROSSING = SCENARIOS / "examples" / "crossing.yaml"


def usv(cmd, *args, cwd=None):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_run_writes_outputs_and_collision_is_not_an_error(usvlab_cmd, tmp_path):
    out = tmp_path / "run"
    p = usv(usvlab_cmd, "run", CROSSING, "--out", out, "--set", "duration=30")
    assert p.returncode == 0, p.stderr
    assert "collided True" in p.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["collided"] is True and metrics["avoidance"] == "none"
    df = pd.read_parquet(out / "trajectory.parquet")
    assert df["t"].iloc[-1] <= 30.0 and "obs.OV.distance" in df
    config = yaml.safe_load((out / "config.yaml").read_text())
    assert config["duration"] == 30.0
    assert config["components"]["controller"]["params"]["K_pu"] == 0.1


@pytest.mark.example_plugin
@pytest.mark.slow
def test_run_with_third_party_guidance(usvlab_cmd, tmp_path):
    p = usv(usvlab_cmd, "run", CROSSING, "--guidance", "ilos", "--out", tmp_path / "r", "--no-figures")
    assert p.returncode == 0, p.stderr
    assert (
        yaml.safe_load((tmp_path / "r" / "config.yaml").read_text())["components"]["guidance"]["params"]["integral_gain"] == 0.5
    )


def test_bad_inputs_exit_nonzero_without_traceback(usvlab_cmd, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nduration: [\n")
    cases = [
        (["validate", bad], "malformed YAML"),
        (["validate", CROSSING, "--set", "dt=-1"], "dt: Input should be greater than 0"),
        (["run", CROSSING, "--avoidance", "nonee"], "Did you mean 'none'"),
        (["validate", CROSSING, "--set", "components.guidance.params.lookahed=3"], "did you mean 'lookahead'"),
        (["validate", tmp_path / "missing.yaml"], "file not found"),
        (["run", CROSSING, "--out", bad / "sub", "--no-figures"], "cannot write the outputs"),
    ]
    for args, needle in cases:
        p = usv(usvlab_cmd, *args)
        assert p.returncode != 0, args
        assert needle in p.stderr, (args, p.stderr)
        assert "Traceback" not in p.stderr


@pytest.mark.example_plugin
def test_compose_mixes_components_and_validates(usvlab_cmd, tmp_path):
    out = tmp_path / "mixed.yaml"
    p = usv(
        usvlab_cmd,
        "compose",
        "--from",
        CROSSING,
        "--guidance",
        "ilos",
        "--set",
        "components.guidance.params.integral_gain=0.2",
        "--set",
        "engine.integrator=rk4",
        "--name",
        "mixed",
        "-o",
        out,
    )
    assert p.returncode == 0, p.stderr
    data = yaml.safe_load(out.read_text())
    assert data["name"] == "mixed" and data["engine"]["integrator"] == "rk4"
    assert data["components"]["guidance"] == {
        "kind": "ilos",
        "params": {
            "lookahead": 40.0,
            "acceptance_radius": 10.0,
            "after_last": "hold_course",
            "switch_on_passing": False,
            "integral_gain": 0.2,
        },
    }
    assert "m11" in data["components"]["plant"]["params"]
    v = usv(usvlab_cmd, "validate", out)
    assert v.returncode == 0 and "valid scenario 'mixed'" in v.stdout
    bad = usv(usvlab_cmd, "compose", "--template", "paper/head_onn", "-o", tmp_path / "x.yaml")
    assert bad.returncode != 0 and "Did you mean 'paper/head_on'" in bad.stderr


@pytest.mark.example_plugin
def test_plugins_json_lists_components_with_params(usvlab_cmd):
    p = usv(usvlab_cmd, "plugins", "--json")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)["components"]
    los = next(c for c in data["guidance"] if c["kind"] == "los")
    assert los["package"] == "usvlab"
    assert {
        "name": "lookahead",
        "type": "float",
        "default": 40.0,
        "description": "look-ahead distance Delta, m (Table 2)",
    } in los["params"]
    ilos = next(c for c in data["guidance"] if c["kind"] == "ilos")
    assert ilos["package"] == "usvlab-ilos"
    families = {"plant", "traffic", "guidance", "avoidance", "controller", "sensor", "tracker", "disturbance"}
    assert set(data) == families | {"metric", "generator", "executor", "reward"}
    assert {c["kind"] for c in data["executor"]} == {"local", "dask"}
    assert {c["kind"] for c in data["reward"]} == {"path", "colreg"}


def test_listings_read_as_a_newcomer_expects(usvlab_cmd, tmp_path):
    rows = usv(usvlab_cmd, "templates").stdout.splitlines()
    assert len(rows) > 20 and len({r.index(" /") for r in rows}) == 1  # the paths start in one column
    helptext = usv(usvlab_cmd, "generate", "--help").stdout
    assert "route_length" in helptext and "types" in helptext and "random_encounters" in helptext
    (tmp_path / "my_gen_plugin.py").write_text(
        "from usvlab import hookimpl\nfrom usvlab.contract.extensions import Metric\n\n"
        "class M(Metric):\n    '''One line.\n\n    More.'''\n    kind = 'my_m'\n    columns = {'x': 'x'}\n"
        "    def compute(self, run):\n        return {'x': 1.0}\n\n"
        "@hookimpl\ndef usvlab_register_metrics(register):\n    register(M)\n"
    )
    import os

    env = {**os.environ, "USVLAB_PLUGINS": "my_gen_plugin", "PYTHONPATH": str(tmp_path)}
    p = subprocess.run([*usvlab_cmd, "plugins", "--json"], capture_output=True, text=True, env=env, timeout=120)
    (mine,) = [c for c in json.loads(p.stdout)["components"]["metric"] if c["kind"] == "my_m"]
    assert mine["package"] == "my_gen_plugin (USVLAB_PLUGINS)" and mine["doc"] == "One line."
    colreg = next(c for c in json.loads(p.stdout)["components"]["generator"] if c["kind"] == "colreg")
    assert colreg["doc"].endswith("one target or a mix.")  # the whole first paragraph, not its first line

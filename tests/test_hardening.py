"""Hostile and broken inputs: a clear message naming the culprit, no traceback, nothing written outside the output folder."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import usvlab
from usvlab.app.cli import app
from usvlab.contract.errors import SimulationError

ROOT = Path(__file__).resolve().parents[1]
CROSSING = ROOT / "scenarios" / "examples" / "crossing.yaml"


@pytest.fixture
def work(tmp_path):
    """A folder holding base.yaml (the crossing example); outputs go to work/out."""
    shutil.copy(CROSSING, tmp_path / "base.yaml")
    return tmp_path


def cli(usvlab_cmd, cwd, *args, timeout=300):
    return subprocess.run([*usvlab_cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=timeout)


def nothing_outside(work):
    """Only base.yaml, the output folder and what the test wrote itself are in the folder."""
    return {p.name for p in work.iterdir()} <= {"base.yaml", "out", "bad.yaml", "mc.yaml", "runs"}


def assert_clear_error(p, *needles, code=2):
    assert p.returncode == code, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and "Traceback" not in p.stdout
    for n in needles:
        assert n in p.stderr, p.stderr


@pytest.mark.parametrize("name", ["../../../escaped", "/abs/path", "..", "a/b", ".hidden"])
def test_a_scenario_name_never_becomes_a_path_outside_the_outputs(usvlab_cmd, work, name):
    p = cli(usvlab_cmd, work, "run", "base.yaml", "--set", f"name={name}", "--no-figures")
    assert_clear_error(p, "name", "folder name")
    p = cli(usvlab_cmd, work, "compare", "base.yaml", "--set", f"name={name}", "--avoidance", "none", "--out", "out")
    assert_clear_error(p, "name")
    assert nothing_outside(work) and not (work.parent / "escaped").exists()


def test_a_monte_carlo_name_is_checked_too(usvlab_cmd, work):
    (work / "mc.yaml").write_text("name: ../../mc_escaped\nbase: paper/head_on\nruns: 1\npolicies: [none]\n")
    p = cli(usvlab_cmd, work, "montecarlo", "mc.yaml", "--out", "out")
    assert_clear_error(p, "mc.yaml", "name")
    assert nothing_outside(work)


@pytest.mark.slow
def test_varied_values_become_safe_folder_names(usvlab_cmd, work):
    p = cli(
        usvlab_cmd,
        work,
        "sweep",
        "base.yaml",
        "--vary",
        "description=/../../../x",
        "--avoidance",
        "none",
        "--out",
        "out",
        "--set",
        "duration=5",
    )
    assert p.returncode == 0, p.stderr
    assert nothing_outside(work)
    made = [d for d in (work / "out").iterdir() if d.is_dir()]
    assert len(made) == 1 and "/" not in made[0].name and not made[0].name.startswith(".")


@pytest.mark.slow
def test_outputs_get_the_umask_mode(usvlab_cmd, work):
    env = {**os.environ}
    p = subprocess.run(
        ["sh", "-c", f"umask 022 && {' '.join(usvlab_cmd)} run base.yaml --out out --no-figures"],
        cwd=work,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    for f in ("metrics.json", "config.yaml", "trajectory.parquet"):
        assert (work / "out" / f).stat().st_mode & 0o777 == 0o644


def test_nested_aliases_are_refused_with_a_short_message(usvlab_cmd, work):
    levels = ["a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for i, name in enumerate("bcdefgh"):
        prev = "abcdefgh"[i]
        levels.append(
            f"{name}: &{name} [*{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}, *{prev}]"
        )
    (work / "bad.yaml").write_text("\n".join(levels) + "\nname: *h\n")
    p = cli(usvlab_cmd, work, "validate", "bad.yaml", timeout=60)
    assert_clear_error(p, "bad.yaml", "expands to", "limit")
    assert len(p.stderr) < 2000


@pytest.mark.parametrize(
    "override, needles",
    [
        ("duration=1e9", ["exceeds the limit of 2000000 steps"]),
        ("dt=1e-9", ["exceeds the limit"]),
        ("duration=.inf", ["duration", "finite"]),
        ("own_ship.speed=.inf", ["own_ship.speed", "finite"]),
        ("obstacles.0.length=.nan", ["obstacles.0.length", "finite"]),
        ("dt=0.3", ["whole number of sampling periods"]),
        ("obstacles.speed=1", ["obstacles is a list", "index"]),
        ("components.avoidance.params.gamma=.inf", ["unknown field 'gamma'"]),
    ],
)
def test_bad_values_are_refused_at_validation(usvlab_cmd, work, override, needles):
    p = cli(usvlab_cmd, work, "validate", "base.yaml", "--set", override)
    assert_clear_error(p, *needles)


def test_broken_files(usvlab_cmd, work):
    (work / "bad.yaml").write_bytes(b"name: caf\xe9\nduration: 10\n")
    assert_clear_error(cli(usvlab_cmd, work, "validate", "bad.yaml"), "bad.yaml", "not a UTF-8 text file")
    (work / "bad.yaml").write_text((work / "base.yaml").read_text() + "duration: 30\n")
    p = cli(usvlab_cmd, work, "validate", "bad.yaml")
    assert_clear_error(p, "duplicate key 'duration'")
    assert re.search(r"lines \d+ and \d+", p.stderr)


def test_malformed_vary_values(usvlab_cmd, work):
    assert_clear_error(cli(usvlab_cmd, work, "sweep", "base.yaml", "--vary", "duration=[1,"), "--vary duration")
    assert_clear_error(
        cli(usvlab_cmd, work, "sweep", "base.yaml", "--vary", "duration=!!python/object:os.system ls"), "--vary duration"
    )


@pytest.mark.slow
def test_runaway_gains_stop_with_a_message_in_the_compiled_rollout(usvlab_cmd, work):
    p = cli(
        usvlab_cmd,
        work,
        "run",
        "base.yaml",
        "--avoidance",
        "pvo",
        "--set",
        "components.controller.params.K_ppsi=50",
        "--out",
        "out",
        "--no-figures",
        timeout=120,
    )
    assert_clear_error(p, "diverged", code=3)
    assert "RuntimeWarning" not in p.stderr


class ReturnsNone(usvlab.AvoidancePolicy):
    """A broken policy (test component)."""

    kind = "returns_none"

    class Params(usvlab.ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        return None


class BrokenPlugin:
    @usvlab.hookimpl
    def usvlab_register_avoidance(self, register):
        register(ReturnsNone)


def test_a_policy_returning_the_wrong_type_stops_the_run_naming_it():
    reg = usvlab.make_registry([BrokenPlugin()])
    sc = usvlab.load_scenario(CROSSING, registry=reg).with_component("avoidance", "returns_none", registry=reg)
    with pytest.raises(SimulationError) as ei:
        usvlab.run(sc, registry=reg)
    assert ei.value.component == "avoidance" and "expected usvlab.AvoidanceDecision" in str(ei.value)


@pytest.mark.slow
def test_batches_where_runs_fail_exit_non_zero_and_name_them(usvlab_cmd, work):
    diverge = ["--set", "components.controller.params.K_ppsi=400", "--set", "duration=10"]
    p = cli(usvlab_cmd, work, "compare", "base.yaml", "--avoidance", "vo,pvo", "--out", "out", "--no-figures", *diverge)
    assert p.returncode == 5 and "2 of 2 run(s) failed" in p.stderr and "diverged" in p.stderr
    assert "Traceback" not in p.stderr
    (work / "mc.yaml").write_text(
        "name: mc\nbase: paper/head_on\nruns: 2\npolicies: [vo]\n"
        "overrides: [components.controller.params.K_ppsi=400, duration=10]\n"
    )
    p = cli(usvlab_cmd, work, "montecarlo", "mc.yaml", "--out", "out/mc", "--workers", "1")
    assert p.returncode == 5 and "KeyError" not in p.stderr and "2 of 2 run(s) failed" in p.stderr


VALID = yaml.safe_load(CROSSING.read_text())
scalars = st.one_of(
    st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True), st.booleans(), st.none(), st.text(max_size=8)
)
values = st.recursive(
    scalars, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=6
)


def mutate(data, path, value, delete):
    node = data
    for key in path[:-1]:
        if (isinstance(node, dict) and key in node) or (isinstance(node, list) and isinstance(key, int) and key < len(node)):
            node = node[key]
        else:
            return data
    last = path[-1]
    if isinstance(node, dict):
        if delete:
            node.pop(last, None)
        else:
            node[last] = value
    elif isinstance(node, list) and isinstance(last, int) and last < len(node):
        node[last] = value
    return data


paths = st.lists(
    st.sampled_from(
        [
            "name",
            "duration",
            "dt",
            "own_ship",
            "position",
            "heading",
            "speed",
            "waypoints",
            "obstacles",
            0,
            1,
            "components",
            "avoidance",
            "kind",
            "params",
            "engine",
            "evaluation",
            "junk",
        ]
    ),
    min_size=1,
    max_size=4,
)


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=paths, value=values, delete=st.booleans())
def test_mutated_scenarios_validate_or_fail_clearly(tmp_path, path, value, delete):
    import copy

    data = mutate(copy.deepcopy(VALID), path, value, delete)
    f = tmp_path / "m.yaml"
    f.write_text(yaml.safe_dump(data, allow_unicode=True))
    result = CliRunner().invoke(app, ["validate", str(f)])
    assert result.exit_code in (0, 2), result.output
    assert isinstance(result.exception, (SystemExit, type(None))), repr(result.exception)
    assert "Traceback" not in result.output


def launch(usvlab_cmd, cwd, *args):
    return subprocess.Popen([*usvlab_cmd, *map(str, args)], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(predicate, timeout=120.0):
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_interrupting_a_parallel_batch_keeps_what_finished_and_leaves_nothing_behind(usvlab_cmd, work, sig):
    import signal

    (work / "mc.yaml").write_text(f"name: mc_{sig}\nbase: paper/head_on\nruns: 60\npolicies: [pvo]\n")
    out = work / "out"
    proc = launch(usvlab_cmd, work, "montecarlo", "mc.yaml", "--out", out, "--workers", "2")
    assert wait_for(lambda: len(list(out.glob("runs/*/pvo/metrics.json"))) >= 2), "no run finished"
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "finished and are kept" in err and "Traceback" not in err
    rows = len((out / "runs.csv").read_text().splitlines()) - 1
    assert 2 <= rows < 60
    assert (out / "summary.md").exists()
    assert not [p for p in out.rglob("*") if p.name.endswith((".tmp", ".old")) or ".tmp" in p.name]
    left = subprocess.run(["pgrep", "-f", f"mc.yaml --out {out}"], capture_output=True, text=True)
    assert left.stdout.strip() == "", "worker processes were left behind"


@pytest.mark.slow
def test_a_run_folder_belongs_to_one_run_at_a_time_and_holds_one_complete_run(usvlab_cmd, work):
    first = cli(usvlab_cmd, work, "run", "base.yaml", "--out", "out/r", "--set", "duration=20")
    assert first.returncode == 0 and (work / "out" / "r" / "trajectory.png").exists()
    again = cli(usvlab_cmd, work, "run", "base.yaml", "--out", "out/r", "--set", "duration=10", "--no-figures")
    assert again.returncode == 0
    assert not list((work / "out" / "r").glob("*.png"))  # nothing of the earlier run stays beside the new one
    assert yaml.safe_load((work / "out" / "r" / "config.yaml").read_text())["duration"] == 10.0
    slow = launch(
        usvlab_cmd,
        work,
        "run",
        "base.yaml",
        "--out",
        "out/busy",
        "--set",
        "duration=20000",
        "--no-figures",
        "--set",
        "engine.stop_at_goal=false",
    )
    try:
        assert wait_for(lambda: (work / "out" / "busy" / ".usvlab.lock").exists(), timeout=60)
        second = cli(usvlab_cmd, work, "run", "base.yaml", "--out", "out/busy", "--no-figures")
        assert_clear_error(second, "in use by another usvlab run")
    finally:
        slow.kill()
        slow.communicate()
    assert nothing_outside(work)

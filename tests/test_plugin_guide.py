"""The plugin guide's example package, installed like a user's own package, works with run, compare and check."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "usvlab-giveway"
HEAD_ON = ROOT / "scenarios" / "paper" / "head_on.yaml"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The example installed into a folder of its own (its wheel built from the files the guide shows)."""
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(EXAMPLE),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return target


def cli(usvlab_cmd, site, *args):
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([*usvlab_cmd, *args], capture_output=True, text=True, env=env, timeout=300)


@pytest.mark.slow
def test_example_policy_passes_check_and_runs_and_compares(usvlab_cmd, site, tmp_path):
    p = cli(usvlab_cmd, site, "check", "avoidance/giveway")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "ok   avoidance/giveway (usvlab-giveway 0.1.0)" in p.stdout
    p = cli(usvlab_cmd, site, "run", str(HEAD_ON), "--avoidance", "giveway", "--out", str(tmp_path / "run"), "--no-figures")
    assert p.returncode == 0, p.stderr
    assert "[giveway]" in p.stdout and "collided False" in p.stdout
    p = cli(
        usvlab_cmd,
        site,
        "compare",
        str(HEAD_ON),
        "--avoidance",
        "giveway,pvo",
        "--out",
        str(tmp_path / "cmp"),
        "--no-figures",
        "--workers",
        "2",
    )
    assert p.returncode == 0, p.stderr
    assert "| giveway" in p.stdout and "| pvo" in p.stdout
    assert (tmp_path / "cmp" / "giveway" / "metrics.json").exists()

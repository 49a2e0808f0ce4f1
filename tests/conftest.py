"""Shared fixtures: fresh registries, paths and a small scenario mapping."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from usvlab.sim.registry import make_registry

# "dev" explores new examples on every run; "ci" (selected by `make test`, hence by .ci/run) is
# derandomised: the same examples every time, so a property that fails once fails on every run.
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", parent=settings.get_profile("dev"), derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Tests marked ``example_plugin`` need the example third-party package; skip them, saying why, without it."""
    if importlib.util.find_spec("usvlab_ilos") is not None:
        return
    skip = pytest.mark.skip(
        reason="the example plugin package usvlab-ilos is not installed (make test installs it: "
        "pip install -e plugins/usvlab-ilos)"
    )
    for item in items:
        if "example_plugin" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def registry():
    """A registry built from a fresh plugin manager (installed entry points)."""
    return make_registry()


@pytest.fixture(scope="session")
def shared_registry():
    """One registry for read-only use across tests (hypothesis tests cannot take function-scoped fixtures)."""
    return make_registry()


@pytest.fixture
def crossing_dict() -> dict:
    return {
        "name": "crossing",
        "duration": 60.0,
        "dt": 0.1,
        "own_ship": {"position": [-100.0, 100.0], "heading": 0.0, "speed": 4.0, "waypoints": [[-100.0, 100.0], [100.0, 100.0]]},
        "obstacles": [{"name": "OV", "position": [50.0, 50.0], "heading": 2.35619449, "speed": 3.0}],
    }


@pytest.fixture
def usvlab_cmd() -> list[str]:
    """The installed console script (the real command a user runs)."""
    exe = Path(sys.executable).with_name("usvlab")
    return [str(exe)] if exe.exists() else [shutil.which("usvlab") or "usvlab"]

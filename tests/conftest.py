"""Shared fixtures: fresh registries, paths and a small scenario mapping."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from usvlab.registry import make_registry

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"

settings.register_profile(
    "usvlab", deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=bool(os.environ.get("CI"))
)
settings.load_profile("usvlab")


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

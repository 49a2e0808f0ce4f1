"""Benchmarks of the hot paths (``usvlab bench``); figures only, never asserted by tests.

* the figures of every plugin's own hot paths (hook ``usvlab_benchmarks``; the built-in
  avoidance plugin gives the PVO rollout and decision times, see ``usvlab_avoidance.bench``);
* ``realtime_factor_multi_vessel``: simulated seconds per wall second of the
  whole closed loop with ``pvo`` on the Table 4 scenario (default settings);
  other policies in ``realtime_factor_multi_vessel_by_policy``;
* ``realtime_factor_world``: the same with a 0.5 m/s current, a 10 m/s wind and a 400-vertex coast 250 m
  from the route, per ``prediction_disturbance`` of ``pvo``, and each one's ratio to the calm run's;
* ``batch``: Monte-Carlo random encounters with ``pvo`` (outputs written, no
  figures), runs and simulated seconds per wall second, serial and with one
  process per core;
* ``batch_runs_per_s``: ``usvlab batch`` on a generated 100-scenario COLREG suite with ``pvo``
  (every metric plugin, the result store, no run outputs kept) on 1 and 2 workers, their ratio
  ``batch_scaling_2_workers``, and ``store_overhead_ms_per_run`` (time spent writing the
  results table per run);
* ``vector_env`` (with Gymnasium installed, ``usvlab[rl]``): environment steps per second of
  ``usvlab/Encounter-v0`` on generated COLREG encounters with 4 targets each, for the native vector
  environment of 1 and of 64 sub-environments and for ``SyncVectorEnv`` of the same 64, and the
  native 64's speed-up over it;
* with ``--large N`` (``make bench-large``): ``large_batch``, the wall time of an N-scenario suite
  with ``pvo``, ``vo`` and ``sbg_srf`` on every core.
"""

from __future__ import annotations

import functools
import os
import platform
import statistics
import time
from typing import Any

import numpy as np

from ..contract.defaults import BENCH_DISTURBANCES, BENCH_PREDICTION_MODES, DEFAULT_POLICIES, SUITE_GENERATOR
from ..sim.config import Scenario, load_scenario, resolve_scenario
from ..sim.registry import Registry, default_registry
from ..sim.templates import template_path
from ..sim.vessel import bound_policy
from ..study.batch import default_workers
from ..study.montecarlo import MonteCarloSpec, run_batch


def batch_throughput(n_samples: int, registry: Registry) -> dict[str, float]:
    """Monte-Carlo batch throughput with ``pvo`` (runs per wall second), serial and on every core."""
    import tempfile
    from pathlib import Path

    spec = MonteCarloSpec(name="bench", base="paper/head_on", runs=n_samples, seed=1, policies=[DEFAULT_POLICIES[0]])
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        run_batch(spec.model_copy(update={"runs": 1}), Path(tmp) / "warm-up", registry=registry, workers=1)
        for jobs in sorted({1, default_workers()}):
            t0 = time.perf_counter()
            outcomes, _ = run_batch(spec, Path(tmp) / f"j{jobs}", registry=registry, workers=jobs)
            wall = time.perf_counter() - t0
            sim = sum(o.metrics["sim_time"] for o in outcomes if o.metrics is not None)
            out[f"runs_per_s_jobs_{jobs}"] = len(outcomes) / wall
            out[f"simulated_s_per_wall_s_jobs_{jobs}"] = sim / wall
    return out


def suite_batch(n_scenarios: int, policies: tuple[str, ...], workers: int, registry: Registry) -> dict[str, float]:
    """``usvlab batch`` on a generated COLREG suite of ``n_scenarios``: runs per second and store overhead."""
    import tempfile
    from pathlib import Path

    from .api import batch, generate

    with tempfile.TemporaryDirectory() as tmp:
        suite = Path(tmp) / "suite"
        generate(SUITE_GENERATOR, suite, count=n_scenarios, seed=2026, params={"targets": [1, 2]}, registry=registry)
        t0 = time.perf_counter()
        res = batch([suite], Path(tmp) / "store", policies=policies, workers=workers, registry=registry)
        wall = time.perf_counter() - t0
    runs = len(res.outcomes)
    return {
        "runs": runs,
        "failed": len(res.failed),
        "wall_s": wall,
        "runs_per_s": runs / wall,
        "store_overhead_ms_per_run": 1e3 * res.store_seconds / max(runs, 1),
    }


def bench_coast(scenario: Scenario, vertices: int = 400, offset: float = 250.0) -> list[list[float]]:
    """A coast of ``vertices`` vertices: a wavy line ``offset`` m to port of the own route, closed 2 km inland."""
    wp = np.asarray(scenario.own_ship.waypoints, dtype=float)
    a, b = wp[0], wp[-1]
    length = float(np.linalg.norm(b - a))
    along = (b - a) / length
    port = np.array([along[1], -along[0]])
    s = np.linspace(-200.0, length + 200.0, vertices - 2)
    line = a + s[:, None] * along + (offset + 10.0 * np.sin(s / 15.0))[:, None] * port
    ring: list[list[float]] = np.vstack([line, line[-1] + 2000.0 * port, line[0] + 2000.0 * port]).tolist()
    return ring


def world_realtime(scenario: Scenario, policy: str, repeats: int, registry: Registry) -> dict[str, float]:
    """Real-time factor of ``policy`` on ``scenario`` with the bench's current and wind and a 400-vertex coast,
    per prediction mode, and its ratio to the calm run's."""
    from .api import run

    def median_rtf(sc: Scenario) -> float:
        run(sc, registry=registry)  # warm-up
        vals = []
        for _ in range(repeats):
            m = run(sc, registry=registry).metrics
            vals.append(m.sim_time / m.wall_time)
        return statistics.median(vals)

    data = scenario.model_dump(mode="json")
    data["components"]["disturbances"] = [dict(d) for d in BENCH_DISTURBANCES]
    data["static_obstacles"] = [{"name": "coast", "polygon": bench_coast(scenario)}]
    calm = median_rtf(scenario.with_component("avoidance", policy, registry=registry))
    out = {"calm": calm}
    for mode in BENCH_PREDICTION_MODES:
        data["components"]["avoidance"] = {"kind": policy, "params": {"prediction_disturbance": mode}}
        out[mode] = median_rtf(resolve_scenario(data, source="bench world", registry=registry))
        out[f"{mode}_ratio"] = out[mode] / calm
    return out


def env_steps_per_s(envs: Any, steps: int) -> float:
    """Environment steps per wall second of a vector environment under a fixed action (resets included)."""
    n = envs.num_envs
    action = np.tile(np.array([0.05, 0.2], dtype=np.float32), (n, 1))
    envs.reset(seed=0)
    envs.step(action)  # warm-up: compiled kernels, the first observation
    t0 = time.perf_counter()
    for _ in range(steps):
        envs.step(action)
    return n * steps / (time.perf_counter() - t0)


def vector_env(quick: bool, registry: Registry) -> dict[str, float] | None:
    """The ``vector_env`` figures (module docstring); ``None`` without Gymnasium."""
    try:
        import gymnasium

        from .gym import EncounterEnv
        from .gym_vector import EncounterVectorEnv
    except ImportError:
        return None
    spec = {"generate": SUITE_GENERATOR, "params": {"targets": [4, 4]}}
    steps = 100 if quick else 1000
    one = env_steps_per_s(EncounterVectorEnv(1, spec, registry=registry), steps)
    native = env_steps_per_s(EncounterVectorEnv(64, spec, registry=registry), steps // 4)
    sync = gymnasium.vector.SyncVectorEnv([functools.partial(EncounterEnv, spec, registry=registry) for _ in range(64)])
    synced = env_steps_per_s(sync, max(steps // 20, 5))
    return {
        "native_1_env_steps_per_s": one,
        "native_64_envs_steps_per_s": native,
        "sync_64_envs_steps_per_s": synced,
        "native_64_speedup_over_sync": native / synced,
    }


def run_benchmarks(quick: bool = False, registry: Registry | None = None, large: int = 0) -> dict[str, Any]:
    """Measure and return the figures described in the module docstring."""
    registry = registry or default_registry()
    out: dict[str, Any] = {}
    policy = functools.partial(bound_policy, registry)
    for figures in registry.plugin_manager.hook.usvlab_benchmarks(registry=registry, quick=quick, policy=policy):
        out.update(figures or {})

    from .api import run

    table4 = load_scenario(template_path("paper/multi_vessel"), registry=registry)
    rtf: dict[str, float] = {}
    first = DEFAULT_POLICIES[0]
    for name in registry.names("avoidance"):  # every registered policy, the default one alone when quick
        if quick and name != first:
            continue
        sc = table4.with_component("avoidance", name, registry=registry)
        run(sc, registry=registry)  # warm-up
        vals = []
        for _ in range(1 if quick else 3):
            m_ = run(sc, registry=registry).metrics
            vals.append(m_.sim_time / m_.wall_time)
        rtf[name] = statistics.median(vals)
    out["realtime_factor_multi_vessel"] = rtf[first]
    out["realtime_factor_multi_vessel_by_policy"] = rtf
    out["realtime_factor_world"] = world_realtime(table4, first, 1 if quick else 3, registry)
    envs = vector_env(quick, registry)
    if envs is not None:
        out["vector_env"] = envs
    out["batch"] = batch_throughput(4 if quick else 16, registry)
    n_suite = 10 if quick else 100
    suite_batch(2, (first,), 1, registry)  # warm-up: compiled kernels and caches
    per_workers = {w: suite_batch(n_suite, (first,), w, registry) for w in (1, 2)}
    out["batch_runs_per_s"] = {f"workers_{w}": r["runs_per_s"] for w, r in per_workers.items()}
    out["batch_scaling_2_workers"] = per_workers[2]["runs_per_s"] / per_workers[1]["runs_per_s"]
    out["store_overhead_ms_per_run"] = max(r["store_overhead_ms_per_run"] for r in per_workers.values())
    out["batch_suite_scenarios"] = n_suite
    if large:
        out["large_batch"] = suite_batch(large, DEFAULT_POLICIES, default_workers(), registry)
    import numba

    out["machine"] = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "cpu_count": os.cpu_count(),
        "processor": platform.machine(),
        "numba_threads": numba.get_num_threads(),
    }
    return out

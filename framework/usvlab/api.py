"""The Python API behind the CLI: run a scenario, get a table and metrics, save them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import pandas as pd

from .config import Scenario, dump_scenario, load_scenario
from .engine import simulate
from .io import atomic_path, atomic_write_json
from .metrics import Metrics, compute_metrics
from .registry import Registry


@dataclass
class RunResult:
    """One run: the resolved scenario, the trajectory table and the metrics."""

    scenario: Scenario
    trajectory: pd.DataFrame
    metrics: Metrics

    def save(self, out_dir: str | Path, *, figures: bool = True) -> Path:
        """Write ``config.yaml``, ``trajectory.parquet``, figures and ``metrics.json`` to ``out_dir``.

        Every file is written atomically; ``metrics.json`` comes last, so its
        presence means the run's outputs are complete.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        dump_scenario(self.scenario, out / "config.yaml")
        with atomic_path(out / "trajectory.parquet") as tmp:
            self.trajectory.to_parquet(tmp, index=False)
        if figures:
            from .plotting import save_run_figures

            save_run_figures([(self.scenario.components.avoidance.kind, self.trajectory)], self.scenario, out)
        atomic_write_json(out / "metrics.json", self.metrics.model_dump(mode="json"))
        return out


def run(
    scenario: Scenario | str | Path,
    overrides: Sequence[str] = (),
    *,
    registry: Registry | None = None,
) -> RunResult:
    """Run a scenario (a :class:`Scenario` or a file path, with ``dotted=value`` overrides)."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides, registry=registry)
    elif overrides:
        from .config import apply_overrides, resolve_scenario

        scenario = resolve_scenario(
            apply_overrides(scenario.model_dump(mode="json"), overrides), source="--set", registry=registry
        )
    out = simulate(scenario, registry)
    return RunResult(scenario, out.trajectory, compute_metrics(scenario, out.trajectory, out.wall_time))

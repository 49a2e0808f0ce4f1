"""One run's result and its files: the resolved scenario, the trajectory, the metrics.

:func:`save_run` is the one writer of a run's folder (``config.yaml``, ``trajectory.parquet``,
``metrics.json``, figures), used by ``usvlab run`` and by the batch engine's workers alike.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from ..contract.storage import atomic_path, atomic_write_json, replaced_folder
from ..contract.trajectory import Metrics
from .config import Scenario, dump_scenario


def save_run(
    out_dir: str | Path,
    scenario: Scenario,
    trajectory: pd.DataFrame,
    metrics: Mapping[str, Any],
    *,
    figures: bool = True,
    root: str | Path | None = None,
) -> Path:
    """Write ``config.yaml``, ``trajectory.parquet``, figures and ``metrics.json`` (``metrics``) to ``out_dir``.

    ``root`` is the output folder the user chose (a batch's store): no folder between it and
    ``out_dir`` may be a symbolic link (:func:`usvlab.contract.storage.replaced_folder`).  The run is
    written into a fresh folder that then replaces ``out_dir`` whole (no file of an earlier run
    stays beside the new ones); every file is flushed to disk first.
    """
    final = Path(out_dir)
    with replaced_folder(final, root=root) as out:
        dump_scenario(scenario, out / "config.yaml")
        with atomic_path(out / "trajectory.parquet") as tmp:
            trajectory.to_parquet(tmp, index=False)
        if figures:
            from .plotting import save_run_figures

            save_run_figures([(scenario.component("avoidance").kind, trajectory)], scenario, out)
        atomic_write_json(out / "metrics.json", json_safe(dict(metrics)))
    return final


def json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as ``None`` (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass
class RunResult:
    """One run: the resolved scenario, the trajectory table and the metrics."""

    scenario: Scenario
    trajectory: pd.DataFrame
    metrics: Metrics

    def save(
        self,
        out_dir: str | Path,
        *,
        figures: bool = True,
        metrics: Mapping[str, Any] | None = None,
        root: str | Path | None = None,
    ) -> Path:
        """Write ``config.yaml``, ``trajectory.parquet``, figures and ``metrics.json`` to ``out_dir``.

        ``metrics`` (the values of the metric plugins) replaces the run's core metrics in
        ``metrics.json`` when given.  ``root`` is the output folder the user chose (a batch's
        store): no folder between it and ``out_dir`` may be a symbolic link
        (:func:`usvlab.contract.storage.replaced_folder`).

        The run is written into a fresh folder that then replaces ``out_dir`` whole (no file of
        an earlier run stays beside the new ones); every file is flushed to disk first.
        """
        data = self.metrics.model_dump(mode="json")
        if metrics is not None:
            data = {k: data[k] for k in ("scenario", "avoidance", "status")} | dict(metrics)
        return save_run(out_dir, self.scenario, self.trajectory, data, figures=figures, root=root)

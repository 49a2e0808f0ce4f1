"""Evaluation of runs by the metric plugins: values checked at the plugin boundary, baselines simulated once.

:func:`evaluate_metrics` computes the chosen metric plugins on a :class:`usvlab.contract.extensions.RunRecord`
and checks every value against its column's declared type; :func:`run_record` builds the record
with the means to simulate the run's baseline (the same scenario without obstacles and
avoidance), which :func:`baseline_trajectory` caches per process by configuration.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..contract.defaults import NO_AVOIDANCE
from ..contract.errors import UsvlabError
from ..contract.extensions import RunRecord
from ..sim.config import Scenario, config_hash
from ..sim.engine import simulate

_BASELINES: dict[str, pd.DataFrame] = {}


def baseline_scenario(scenario: Scenario, registry: Any = None) -> Scenario:
    """``scenario`` without obstacles and without avoidance: the reference of time lost and extra path."""
    sc = scenario.with_changes({"obstacles": []}, registry=registry)
    return sc.with_component("avoidance", NO_AVOIDANCE, registry=registry)


def run_record(scenario: Scenario, trajectory: pd.DataFrame, wall_time: float, registry: Any) -> Any:
    """The :class:`usvlab.contract.extensions.RunRecord` of a run, able to simulate its baseline with ``registry``."""
    import functools

    return RunRecord(scenario, trajectory, wall_time, registry, functools.partial(_baseline_with, registry))


def _baseline_with(registry: Any, scenario: Scenario) -> pd.DataFrame:
    return baseline_trajectory(scenario, registry)


def baseline_trajectory(scenario: Scenario, registry: Any) -> pd.DataFrame:
    """The trajectory of :func:`baseline_scenario`, simulated once per process and configuration."""

    base = baseline_scenario(scenario, registry)
    key = config_hash(base, exclude={"name", "description"})
    if key not in _BASELINES:
        if len(_BASELINES) > 256:
            _BASELINES.clear()
        _BASELINES[key] = simulate(base, registry).trajectory
    return _BASELINES[key]


def evaluate_metrics(record: Any, metrics: Any) -> dict[str, Any]:
    """The values of every metric plugin in ``metrics`` on ``record`` (a :class:`usvlab.contract.extensions.RunRecord`).

    Raises
    ------
    UsvlabError
        Naming the metric, if one raises or returns a value it did not declare.
    """

    out: dict[str, Any] = {}
    for m in metrics:
        try:
            values = m.compute(record)
        except UsvlabError:
            raise
        except Exception as exc:
            raise UsvlabError(f"metric {m.kind!r} failed: {type(exc).__name__}: {exc}") from exc
        if not isinstance(values, dict):
            raise UsvlabError(f"metric {m.kind!r} returned {type(values).__name__}, not a mapping of its columns")
        undeclared = sorted(set(values) - set(m.columns))
        if undeclared:
            raise UsvlabError(f"metric {m.kind!r} returned columns it does not declare: {', '.join(undeclared)}")
        out.update({k: checked_value(m.kind, k, v, m.column_types.get(k, "float")) for k, v in values.items()})
    return out


#: The Python types a metric column of each declared type takes (``None`` aside).
_COLUMN_TYPES: dict[str, tuple[type, ...]] = {
    "float": (float, int),
    "int": (int,),
    "bool": (bool,),
    "text": (str,),
    "json": (dict, list),
}


def checked_value(metric: str, column: str, value: Any, declared: str) -> Any:
    """``value`` as a plain Python value of the column's declared type (numpy scalars unwrapped).

    Raises
    ------
    UsvlabError
        Naming the metric and column, if the value has another type, a float is not finite,
        or the declared type is not one of ``float``, ``int``, ``bool``, ``text``, ``json``.
    """
    import math

    if declared not in _COLUMN_TYPES:
        raise UsvlabError(f"metric {metric!r} declares column {column!r} as {declared!r}; use one of {', '.join(_COLUMN_TYPES)}")
    if value is None:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    is_bool = isinstance(value, bool)
    ok = isinstance(value, _COLUMN_TYPES[declared]) and (is_bool == (declared == "bool"))
    if not ok:
        raise UsvlabError(
            f"metric {metric!r} returned {type(value).__name__} {excerpt_value(value)} for column {column!r}, "
            f"which it declares as {declared} (Metric.column_types)"
        )
    if declared == "float":
        value = float(value)
        if not math.isfinite(value):
            return None  # not defined for this run, as None
    return value


def excerpt_value(value: Any, limit: int = 40) -> str:
    """A short repr of ``value`` for a message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."

"""Suites: the scenarios of a batch, from files, folders, manifests and generators.

A suite manifest is a YAML (or TOML) file validated by :class:`SuiteManifest`::

    name: colreg_mix
    seed: 7                      # seeds the generators that give none
    items:
      - path: ../canonical       # a folder (every scenario file in it) or one file
      - path: ../paper/head_on.yaml
      - generate: colreg         # a generator plugin (usvlab plugins --family generator)
        count: 100
        params: {types: [head_on, crossing_give_way], targets: [1, 2]}

Paths are relative to the manifest.  :func:`expand` turns command-line arguments (folders,
manifests, scenario files) into ``(suite name, scenario)`` pairs; a name used twice in one batch
is refused, since rows and run folders are named after it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .config import Scenario, load_scenario, read_config_file, safe_name
from .errors import ConfigError, UsvlabError
from .extensions import ScenarioGenerator
from .registry import Registry

SCENARIO_SUFFIXES = (".yaml", ".yml", ".toml")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class SuiteItem(_Model):
    """One entry of a manifest: a path (file or folder) or a generator invocation."""

    path: str | None = Field(None, description="a scenario file, a folder of them, or another manifest (relative to this file)")
    generate: str | None = Field(None, description="a generator's kind")
    count: int = Field(10, ge=1, description="scenarios to generate")
    seed: int | None = Field(None, ge=0, description="the generator's seed (default: the suite's seed plus the item's index)")
    params: dict[str, Any] = Field(default_factory=dict, description="the generator's parameters")

    @model_validator(mode="after")
    def _one(self) -> SuiteItem:
        if (self.path is None) == (self.generate is None):
            raise ValueError("give exactly one of 'path' and 'generate'")
        return self


class SuiteManifest(_Model):
    """A named list of scenario sources."""

    name: str = Field(description="the suite's name (the 'suite' column of the results)")
    seed: int = Field(0, ge=0, description="seed of the generators that give none")
    items: list[SuiteItem] = Field(min_length=1)

    @field_validator("name")
    @classmethod
    def _safe(cls, v: str) -> str:
        return safe_name(v, "name")


def is_manifest(data: Any) -> bool:
    """A mapping is a manifest (not a scenario) when it has ``items`` and no ``own_ship``."""
    return isinstance(data, dict) and "items" in data and "own_ship" not in data


def load_manifest(path: str | Path) -> SuiteManifest:
    """Read and validate a suite manifest."""
    from .config import validation_problems

    data = read_config_file(path)
    try:
        return SuiteManifest.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(str(path), validation_problems(exc, SuiteManifest)) from None


def generated(kind: str, count: int, seed: int, params: dict[str, Any], registry: Registry) -> list[Scenario]:
    """The scenarios of generator ``kind`` (unknown kinds suggest close ones; bad params name the field)."""
    from .config import validation_problems

    cls = registry.get("generator", kind)
    try:
        gen = registry.build(ScenarioGenerator, kind, cls.Params.model_validate(params))
    except ValidationError as exc:
        raise ConfigError(f"parameters of generator {kind!r}", validation_problems(exc, cls.Params)) from None
    scenarios = gen.generate(count, seed, registry)
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise UsvlabError(f"generator {kind!r} returned scenarios with the same name")
    return scenarios


def _folder(path: Path) -> list[Path]:
    files = sorted(p for p in path.iterdir() if p.suffix in SCENARIO_SUFFIXES and p.is_file() and not p.name.startswith("."))
    if not files:
        raise UsvlabError(f"{path}: no scenario files ({', '.join(SCENARIO_SUFFIXES)}) in this folder")
    return files


def _expand_path(path: Path, suite: str, registry: Registry, seen: set[Path]) -> list[tuple[str, Scenario]]:
    if not path.exists():
        raise UsvlabError(f"{path}: no such file or folder")
    if path.is_dir():
        out = []
        for f in _folder(path):
            if is_manifest(read_config_file(f)):
                continue  # a manifest kept beside its scenarios is not one of them
            out.append((suite, load_scenario(f, registry=registry)))
        return out
    data = read_config_file(path)
    if is_manifest(data):
        return _expand_manifest(path, registry, seen)
    return [(suite, load_scenario(path, registry=registry))]


def _expand_manifest(path: Path, registry: Registry, seen: set[Path]) -> list[tuple[str, Scenario]]:
    real = path.resolve()
    if real in seen:
        raise UsvlabError(f"{path}: the suite manifest includes itself")
    seen = seen | {real}
    m = load_manifest(path)
    out: list[tuple[str, Scenario]] = []
    for i, item in enumerate(m.items):
        if item.path is not None:
            out += [(m.name, sc) for _, sc in _expand_path(path.parent / item.path, m.name, registry, seen)]
        else:
            assert item.generate is not None
            seed = m.seed + i if item.seed is None else item.seed
            try:
                out += [(m.name, sc) for sc in generated(item.generate, item.count, seed, item.params, registry)]
            except ConfigError as exc:
                raise ConfigError(f"{path} (items[{i}], generator {item.generate!r})", exc.problems) from None
    return out


def expand(sources: Sequence[str | Path], registry: Registry) -> list[tuple[str, Scenario]]:
    """``(suite, scenario)`` for every scenario of the sources (folders, manifests, files), in order.

    A folder's suite name is the folder's name, a file's is ``files``, a manifest's its ``name``.

    Raises
    ------
    UsvlabError
        If a source does not exist or two scenarios share a name.
    """
    out: list[tuple[str, Scenario]] = []
    for src in sources:
        path = Path(src)
        suite = path.name if path.is_dir() else "files"
        out += _expand_path(path, suite, registry, set())
    names: dict[str, str] = {}
    for suite, sc in out:
        if sc.name in names:
            raise UsvlabError(
                f"two scenarios are named {sc.name!r} (suites {names[sc.name]!r} and {suite!r}): "
                "rows and run folders are named after scenarios, so names must be unique in a batch"
            )
        names[sc.name] = suite
    return out

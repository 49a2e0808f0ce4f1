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

A generator's scenarios are drawn one at a time (:func:`generated`); :func:`write_suite` (``usvlab
generate``) writes each as it is drawn, into a folder it then swaps in whole.  It replaces only a
folder it wrote itself (every file starting with :data:`GENERATED_MARK`) or an empty one, unless
told to overwrite.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, overload

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..contract.errors import ConfigError, UsvlabError
from ..contract.extensions import GeneratorContext, ScenarioGenerator
from ..contract.names import safe_name
from ..contract.storage import check_name, child_path, replaced_folder, write_new_file
from ..sim.config import MAX_SEED, Scenario, load_scenario, read_config_file, validation_problems
from ..sim.registry import Registry
from ..sim.templates import list_templates

SCENARIO_SUFFIXES = (".yaml", ".yml", ".toml")
#: Most scenarios one generator invocation may draw (``usvlab generate --count``, a manifest's ``count``).
MAX_SCENARIOS = 1_000_000
#: The first line of every file ``usvlab generate`` writes starts with this: a folder whose files
#: all do is one it wrote, and replaces whole without ``--overwrite``.
GENERATED_MARK = "# written by usvlab generate"


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class SuiteItem(_Model):
    """One entry of a manifest: a path (file or folder) or a generator invocation."""

    path: str | None = Field(None, description="a scenario file, a folder of them, or another manifest (relative to this file)")
    generate: str | None = Field(None, description="a generator's kind")
    count: int = Field(10, ge=1, le=MAX_SCENARIOS, description="scenarios to generate")
    seed: int | None = Field(
        None, ge=0, le=MAX_SEED, description="the generator's seed (default: the suite's seed plus the item's index)"
    )
    params: dict[str, Any] = Field(default_factory=dict, description="the generator's parameters")

    @model_validator(mode="after")
    def _one(self) -> SuiteItem:
        if (self.path is None) == (self.generate is None):
            raise ValueError("give exactly one of 'path' and 'generate'")
        return self


class SuiteManifest(_Model):
    """A named list of scenario sources."""

    name: str = Field(description="the suite's name (the 'suite' column of the results)")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the generators that give none")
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

    data = read_config_file(path)
    try:
        return SuiteManifest.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(str(path), validation_problems(exc, SuiteManifest)) from None


def check_count(count: int) -> int:
    """``count`` if a generator may be asked for that many scenarios (1 to :data:`MAX_SCENARIOS`).

    Raises
    ------
    UsvlabError
        If it is out of that range.
    """
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_SCENARIOS:
        raise UsvlabError(f"a generator draws 1 to {MAX_SCENARIOS:,} scenarios at a time, not {count!r}")
    return count


def generator_context(registry: Registry) -> GeneratorContext:
    """The context generators are bound to: base scenarios loaded from templates or files with ``registry``."""

    def load(source: str, overrides: Sequence[str] = ()) -> Scenario:
        return load_scenario(list_templates().get(source, source), list(overrides), registry=registry)

    return GeneratorContext(load)


def bound_generator(registry: Registry, kind: str, params: Any = None) -> ScenarioGenerator:
    """Generator ``kind`` with ``params``, bound to :func:`generator_context` of ``registry``."""
    gen = registry.build(ScenarioGenerator, kind, params)
    gen.bind(generator_context(registry))
    return gen


def generated(kind: str, count: int, seed: int, params: dict[str, Any], registry: Registry) -> Iterator[Scenario]:
    """The scenarios of generator ``kind``, drawn one at a time as the result is iterated.

    The kind, the count and the parameters are checked at once (unknown kinds suggest close
    ones; bad parameters name the field); each scenario as it comes: it must be a
    :class:`Scenario` whose name can be a file name (:func:`usvlab.contract.storage.check_name`) and is
    not the name of an earlier one, and there must be at most ``count`` of them.

    Raises
    ------
    UsvlabError
        If ``count`` is out of range, the kind is unknown or a scenario is refused.
    ConfigError
        If the parameters are invalid.
    """

    check_count(count)
    cls = registry.get("generator", kind)
    try:
        gen = bound_generator(registry, kind, cls.Params.model_validate(params))
    except ValidationError as exc:
        raise ConfigError(f"parameters of generator {kind!r}", validation_problems(exc, cls.Params)) from None
    return _checked(kind, gen.iter_scenarios(count, seed, registry), count)


def _checked(kind: str, scenarios: Iterable[Scenario], count: int) -> Iterator[Scenario]:
    """The generator's scenarios, each checked as it arrives; a generator's own error names it."""
    seen: set[str] = set()
    it = iter(scenarios)
    n = 0
    while True:
        try:
            sc = next(it)
        except StopIteration:
            return
        except ValidationError as exc:  # a parameter the generator accepted but a scenario cannot take
            model = getattr(exc, "title", "") or "scenario"
            raise ConfigError(
                f"generator {kind!r} ({model})", [(".".join(map(str, e["loc"])), e["msg"]) for e in exc.errors()]
            ) from None
        except UsvlabError:
            raise
        except Exception as exc:  # a bug in the plugin must not end in a traceback
            raise UsvlabError(f"generator {kind!r} failed: {type(exc).__name__}: {exc}") from exc
        n += 1
        if n > count:
            raise UsvlabError(f"generator {kind!r} returned more than the {count} scenario(s) asked for")
        if not isinstance(sc, Scenario):
            raise UsvlabError(f"generator {kind!r} returned a {type(sc).__name__}, not a Scenario")
        check_name(sc.name, f"generator {kind!r} returned a scenario named")
        if sc.name in seen:
            raise UsvlabError(f"generator {kind!r} returned two scenarios named {sc.name!r}: names must be unique in a suite")
        seen.add(sc.name)
        yield sc


class SuiteFiles(Sequence[Path]):
    """The files of a written suite, ``folder/<name>.yaml`` in order (paths made as they are read)."""

    def __init__(self, folder: Path, names: list[str]) -> None:
        self.folder, self.names = folder, names

    def __len__(self) -> int:
        return len(self.names)

    @overload
    def __getitem__(self, index: int) -> Path: ...

    @overload
    def __getitem__(self, index: slice) -> list[Path]: ...

    def __getitem__(self, index: int | slice) -> Path | list[Path]:
        if isinstance(index, slice):
            return [self.folder / f"{n}.yaml" for n in self.names[index]]
        return self.folder / f"{self.names[index]}.yaml"

    def __repr__(self) -> str:
        return f"SuiteFiles({str(self.folder)!r}, {len(self)} files)"


def _written_by_generate(entry: os.DirEntry[str]) -> bool:
    """The folder entry is a regular file (not a link) whose first line is :data:`GENERATED_MARK`'s."""
    if not entry.name.endswith(".yaml") or not entry.is_file(follow_symlinks=False):
        return False
    mark = GENERATED_MARK.encode()
    try:
        fd = os.open(entry.path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        return stat.S_ISREG(os.fstat(fd).st_mode) and os.read(fd, len(mark)) == mark
    finally:
        os.close(fd)


def check_suite_folder(out: Path, *, overwrite: bool = False) -> None:
    """Refuse to replace ``out`` unless it is missing, empty, a suite ``usvlab generate`` wrote, or ``overwrite``.

    A suite written by ``usvlab generate`` holds only ``*.yaml`` files whose first line starts
    with :data:`GENERATED_MARK`; any other file or folder in ``out`` would be deleted.

    Raises
    ------
    UsvlabError
        If ``out`` is not a folder, or holds something else and ``overwrite`` is false.
    """
    if not os.path.lexists(out):
        return
    real = os.path.realpath(out)
    if not os.path.isdir(real):
        raise UsvlabError(f"{out} exists and is not a folder: choose another --out")
    if overwrite:
        return
    with os.scandir(real) as entries:
        for entry in entries:
            if not _written_by_generate(entry):
                raise UsvlabError(
                    f"{out} holds files usvlab generate did not write (e.g. {entry.name!r}); the suite "
                    "replaces the folder whole, so they would be deleted: pass --overwrite to replace it "
                    "anyway, or choose another --out"
                )


def suite_file_text(kind: str, seed: int, scenario: Scenario) -> str:
    """The text of a generated scenario's file: the :data:`GENERATED_MARK` line, then its YAML."""
    return (
        f"{GENERATED_MARK} {kind} --seed {seed}: generating again into this folder replaces it whole "
        "(copy a file elsewhere to edit it)\n" + scenario.to_yaml()
    )


def write_suite(
    kind: str, out: Path, *, count: int, seed: int, params: dict[str, Any], registry: Registry, overwrite: bool = False
) -> SuiteFiles:
    """Draw the scenarios of generator ``kind`` and write each, as it is drawn, to ``out/<name>.yaml``.

    The files go into a fresh folder that replaces ``out`` whole once every one is written (if
    anything fails, ``out`` is left as it was).  ``out`` must be missing, empty or a suite written
    by ``usvlab generate`` (see :func:`check_suite_folder`) unless ``overwrite``.  Each file's
    path is made by :func:`usvlab.contract.storage.child_path`.

    Raises
    ------
    UsvlabError
        See :func:`generated` and :func:`check_suite_folder`.
    """
    scenarios = generated(kind, count, seed, params, registry)
    check_suite_folder(out, overwrite=overwrite)
    names: list[str] = []
    with replaced_folder(out, root=out) as tmp:
        for sc in scenarios:
            write_new_file(child_path(tmp, f"{sc.name}.yaml"), suite_file_text(kind, seed, sc))
            names.append(sc.name)
    return SuiteFiles(out, names)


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

"""Scenario configuration: the pydantic models are the one schema.

A scenario is a YAML (or TOML) file validated by :class:`Scenario`.  Each
component is chosen by ``kind`` and its ``params`` are validated, while the
file is loaded, against that component's own ``Params`` model.  Errors name
the file, the dotted field and what was expected (:class:`ConfigError`).

Units: SI; positions ``[north, east]`` in m; angles in rad, clockwise from
north (a field named ``heading_deg`` takes degrees instead).
"""

from __future__ import annotations

import copy
import difflib
import itertools
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, field_validator, model_validator

from .components import VesselState
from .errors import ConfigError, UnknownComponentError
from .families import FAMILIES
from .registry import Registry, default_registry

Point = tuple[float, float]


#: Largest number of steps a scenario may ask for (``duration / dt``): 2 million, 55 h at 0.1 s.
MAX_STEPS = 2_000_000
#: Largest number of YAML nodes a file may expand to through its aliases.
MAX_YAML_NODES = 100_000
#: Longest folder name a scenario name may become.
MAX_NAME_LENGTH = 100


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True, allow_inf_nan=False)


def safe_name(value: str, what: str = "name") -> str:
    """``value`` if it can be a folder name as it is (one path component, printable, bounded), else ValueError."""
    if not value or len(value) > MAX_NAME_LENGTH:
        raise ValueError(f"{what} must have 1 to {MAX_NAME_LENGTH} characters (it becomes a folder name)")
    if value in (".", "..") or value.startswith(".") or any(c in value for c in '/\\:*?"<>|') or not value.isprintable():
        raise ValueError(
            f"{what} {value[:40]!r} cannot be a folder name: use letters, digits, '_', '-', '.', "
            "not starting with '.' and without path separators"
        )
    return value


def folder_label(text: str) -> str:
    """A folder name made from free text (a sweep's varied values): unsafe characters become '_'."""
    out = "".join(c if c.isalnum() or c in "._=-+" else "_" for c in text).lstrip(".") or "_"
    return out[:MAX_NAME_LENGTH]


class _FlowListDumper(yaml.SafeDumper):
    """Safe YAML with lists of scalars (points, routes) written inline: ``[-100.0, 100.0]``."""


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    flat = all(not isinstance(x, (dict, list)) for x in data)
    points = all(isinstance(x, list) and all(not isinstance(y, (dict, list)) for y in x) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=bool(data) and (flat or points))


_FlowListDumper.add_representer(list, _represent_list)


def _check_finite_point(p: Point) -> Point:
    """Refuse non-finite coordinates."""
    if not all(math.isfinite(c) for c in p):
        raise ValueError("coordinates must be finite numbers")
    return p


class VesselSpec(_Model):
    """Initial state of a vessel (the own ship or an obstacle)."""

    position: Point = Field(description="initial position [north, east], m")
    heading: float = Field(
        description="initial heading psi, rad clockwise from north (or give heading_deg); the vessel starts "
        "without sway, so this is also its initial course over ground"
    )
    speed: float = Field(ge=0.0, description="initial surge speed, m/s")
    length: float = Field(
        8.0,
        gt=0.0,
        description="hull length, m; the collision metric uses half of it as hull radius. "
        "Default 8 m is a usvlab assumption (the paper gives no lengths; its 40 m look-ahead "
        "is 3-5 ship lengths).",
    )

    @model_validator(mode="before")
    @classmethod
    def _heading_in_degrees(cls, data: Any) -> Any:
        if isinstance(data, dict) and "heading_deg" in data:
            if "heading" in data:
                raise ValueError("give either 'heading' (rad) or 'heading_deg' (deg), not both")
            data = dict(data)
            deg = data.pop("heading_deg")
            try:
                data["heading"] = math.radians(float(deg))
            except (TypeError, ValueError):
                raise ValueError(f"heading_deg must be a number of degrees, got {deg!r}") from None
        return data

    @field_validator("position")
    @classmethod
    def _finite_position(cls, v: Point) -> Point:
        return _check_finite_point(v)

    @field_validator("heading")
    @classmethod
    def _finite_heading(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("must be a finite angle in rad")
        return v


class OwnShipSpec(VesselSpec):
    """The own ship (the USV): initial state and route."""

    waypoints: list[Point] = Field(min_length=2, description="route [north, east] m, at least two waypoints")
    cruise_speed: float | None = Field(None, gt=0.0, description="path-following speed u_d, m/s; defaults to the initial speed")

    @field_validator("waypoints")
    @classmethod
    def _finite_waypoints(cls, v: list[Point]) -> list[Point]:
        for p in v:
            _check_finite_point(p)
        for a, b in itertools.pairwise(v):
            if a == b:
                raise ValueError(f"consecutive waypoints must differ (repeated {list(a)})")
        return v

    @model_validator(mode="after")
    def _fill_cruise_speed(self) -> OwnShipSpec:
        if self.cruise_speed is None:
            if self.speed <= 0.0:
                raise ValueError("cruise_speed must be given when the initial speed is 0")
            self.cruise_speed = self.speed
        return self


_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")


class ObstacleSpec(VesselSpec):
    """An obstacle vessel."""

    name: str = Field(description="unique name, letters, digits, '_' or '-' (used in column names)")
    waypoints: list[Point] | None = Field(None, description="route for traffic models that follow one; m")

    @field_validator("name")
    @classmethod
    def _valid_name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError("must start with a letter and hold only letters, digits, '_' or '-'")
        return v


class ComponentSpec(_Model):
    """A component chosen by name, with parameters for its ``Params`` model."""

    kind: str = Field(description="registered component name")
    params: dict[str, Any] = Field(default_factory=dict, description="validated against the component's Params")


class _ComponentsBase(_Model):
    """One component per family (the fields are made from :data:`usvlab.families.FAMILIES`)."""

    if TYPE_CHECKING:  # the fields are generated; attribute access gives a ComponentSpec

        def __getattr__(self, family: str) -> ComponentSpec: ...

    def get(self, family: str) -> ComponentSpec:
        """The choice for ``family``."""
        spec: ComponentSpec = getattr(self, family)
        return spec

    @model_validator(mode="before")
    @classmethod
    def _default_kinds(cls, data: Any) -> Any:
        if isinstance(data, dict):
            data = {
                k: ({"kind": FAMILIES[k].default, **v} if k in FAMILIES and isinstance(v, dict) and "kind" not in v else v)
                for k, v in data.items()
            }
        return data


def _default_choice(family: str) -> Any:
    return Field(
        default_factory=lambda: ComponentSpec(kind=FAMILIES[family].default),
        description=f"{FAMILIES[family].description} (default {FAMILIES[family].default!r})",
    )


if TYPE_CHECKING:
    ComponentsSpec = _ComponentsBase
else:
    ComponentsSpec = create_model(
        "ComponentsSpec",
        __base__=_ComponentsBase,
        __doc__="One component per family; a family left out (or given without ``kind``) takes its default.",
        **{name: (ComponentSpec, _default_choice(name)) for name in FAMILIES},
    )


class EngineSpec(_Model):
    """How the loop integrates and when it stops."""

    integrator: Literal["semi_implicit_euler", "rk4"] = Field(
        "semi_implicit_euler", description="eq. (12) of the paper (default) or classical RK4 with tau held"
    )
    stop_at_goal: bool = Field(True, description="end the run when the guidance reports the last waypoint reached")
    max_speed: float = Field(100.0, gt=0.0, description="|u|, |v| above this (m/s) is treated as divergence")
    max_yaw_rate: float = Field(10.0, gt=0.0, description="|r| above this (rad/s) is treated as divergence")
    compiled_rollout: bool = Field(
        True,
        description="hand avoidance policies the compiled closed-loop rollout a plugin offers for this plant, "
        "controller and integrator; false: the vectorised reference rollout through the batch interfaces",
    )


class EvaluationSpec(_Model):
    """How a run is scored (independent of the policy's own tuning)."""

    d_min: float = Field(20.0, gt=0.0, description="safe distance of eq. (2), m; below it the run violates safety")
    small_alteration_deg: float = Field(
        30.0,
        gt=0.0,
        description="course alterations below this (deg) count as small, i.e. not readily apparent (COLREG rule 8)",
    )
    alteration_tolerance_deg: float = Field(
        0.5, ge=0.0, description="a change of the commanded course larger than this (deg) between steps is an alteration"
    )
    snapshot_times: list[float] | None = Field(
        None, description="instants (s) at which the trajectory figure draws the vessels; default: 4 evenly spaced"
    )
    xte_settle_threshold: float = Field(
        2.0, gt=0.0, description="m; cross-track error considered back on the path after an encounter"
    )
    t_max: float = Field(
        50.0, gt=0.0, description="s; horizon of the collision-risk test (eq. 5) that dates each obstacle's encounter"
    )


class Scenario(_Model):
    """A complete, runnable scenario.  Every field can be overridden from the CLI."""

    name: str = Field(description="scenario name; becomes the output folder's name (one path component)")
    description: str = Field("", description="free text")
    duration: float = Field(gt=0.0, description="simulated time, s")
    dt: float = Field(0.1, gt=0.0, description="sampling period T, s")
    seed: int = Field(0, ge=0, description="seed of the random generator handed to the components")
    own_ship: OwnShipSpec
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    components: ComponentsSpec = Field(default_factory=ComponentsSpec)
    engine: EngineSpec = Field(default_factory=EngineSpec)
    evaluation: EvaluationSpec = Field(default_factory=EvaluationSpec)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        return safe_name(v, "name")

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        if self.duration < self.dt:
            raise ValueError(f"duration ({self.duration} s) must be at least one sampling period dt ({self.dt} s)")
        steps = self.duration / self.dt
        if steps > MAX_STEPS:
            raise ValueError(f"duration / dt = {steps:.6g} steps exceeds the limit of {MAX_STEPS} steps")
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise ValueError(
                f"duration ({self.duration} s) must be a whole number of sampling periods dt ({self.dt} s); it is {steps:.6g}"
            )
        names = [o.name for o in self.obstacles]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"obstacle names must be unique; repeated: {', '.join(dup)}")
        return self

    @property
    def n_steps(self) -> int:
        """Number of integration steps, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def to_yaml(self) -> str:
        """The fully resolved config as YAML (every default explicit)."""
        return yaml.dump(self.model_dump(mode="json"), Dumper=_FlowListDumper, sort_keys=False, allow_unicode=True)

    def component(self, family: str) -> ComponentSpec:
        """The component chosen for ``family``."""
        return self.components.get(family)

    def with_component(
        self, family: str, kind: str, params: Mapping[str, Any] | None = None, *, registry: Registry | None = None
    ) -> Scenario:
        """A copy with the ``family`` component replaced, validated against ``registry``.

        Parameters
        ----------
        family, kind
            Which component to use.
        params
            Its parameters; ``None`` keeps the present ones if ``kind`` is already the
            scenario's choice, and takes the component's defaults otherwise.
        """
        data = switch_component(self.model_dump(mode="json"), family, kind, params)
        return resolve_scenario(data, source=f"{self.name} with {family} {kind!r}", registry=registry)

    def with_changes(self, changes: Mapping[str, Any], *, registry: Registry | None = None) -> Scenario:
        """A copy with top-level fields replaced (e.g. ``{"name": ..., "obstacles": [...]}``), validated."""
        data = {**self.model_dump(mode="json"), **changes}
        return resolve_scenario(data, source=f"{self.name} with {', '.join(changes)} changed", registry=registry)

    def obstacle_states(self) -> list[VesselState]:
        """The obstacles' initial states as the traffic model receives them."""
        return [
            VesselState(
                name=o.name,
                position=np.array(o.position, dtype=float),
                heading=float(o.heading),
                speed=float(o.speed),
                length=float(o.length),
                waypoints=None if o.waypoints is None else np.asarray(o.waypoints, dtype=float),
            )
            for o in self.obstacles
        ]


def switch_component(data: Mapping[str, Any], family: str, kind: str, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A copy of a scenario mapping with component ``family`` set to ``kind``.

    ``params`` ``None`` keeps the mapping's parameters when ``kind`` is already its choice and
    starts from the component's defaults otherwise.
    """
    if family not in FAMILIES:
        close = difflib.get_close_matches(family, list(FAMILIES))
        raise UnknownComponentError("component family", family, list(FAMILIES), close)
    out = copy.deepcopy(dict(data))
    comps = out.get("components")
    if not isinstance(comps, dict):
        comps = out["components"] = {}
    current = comps.get(family)
    if not isinstance(current, dict):
        current = {}
    if params is None:
        params = (current.get("params") or {}) if current.get("kind", FAMILIES[family].default) == kind else {}
    comps[family] = {"kind": kind, "params": dict(params)}
    return out


# --------------------------------------------------------------------------- errors
def excerpt(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters (error messages never print a whole document)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 5] + " ...)"


def _loc(loc: Sequence[Any]) -> str:
    return ".".join(str(p) for p in loc)


def _fields_at(model: type[BaseModel], loc: Sequence[Any]) -> list[str] | None:
    """Field names of the sub-model reached by ``loc`` (for 'did you mean')."""
    cls: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(cls, type) and issubclass(cls, BaseModel)) or part not in cls.model_fields:
            return None
        ann = cls.model_fields[part].annotation
        args = getattr(ann, "__args__", ())
        cls = next((a for a in (ann, *args) if isinstance(a, type) and issubclass(a, BaseModel)), None)
    if isinstance(cls, type) and issubclass(cls, BaseModel):
        return list(cls.model_fields)
    return None


def validation_problems(exc: ValidationError, model: type[BaseModel], prefix: Sequence[Any] = ()) -> list[tuple[str, str]]:
    """``(dotted field, message)`` pairs of a pydantic error, unknown fields with close matches."""
    out = []
    for err in exc.errors(include_url=False):
        loc = tuple(prefix) + tuple(p for p in err["loc"] if p != "__root__")
        if err["type"] == "extra_forbidden":
            parent, bad = err["loc"][:-1], str(err["loc"][-1])
            allowed = _fields_at(model, parent) or []
            close = difflib.get_close_matches(bad, allowed, n=2, cutoff=0.6)
            msg = f"unknown field {bad!r}"
            if close:
                msg += f"; did you mean {' or '.join(repr(c) for c in close)}?"
            if allowed:
                msg += f" (expected one of: {', '.join(allowed)})"
        else:
            msg = err["msg"]
            if err["type"] not in ("missing",) and "input" in err and not isinstance(err["input"], dict):
                msg += f" (got {excerpt(err['input'])})"
        out.append((_loc(loc), msg))
    return out


# --------------------------------------------------------------------------- loading
def read_config_file(path: str | Path) -> dict[str, Any]:
    """Parse a YAML (``.yaml``/``.yml``) or TOML (``.toml``) file into a mapping."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(str(path), [("", f"not a UTF-8 text file (byte {exc.start}: {exc.reason})")]) from None
    except FileNotFoundError:
        raise ConfigError(str(path), [("", "file not found")]) from None
    except OSError as exc:
        raise ConfigError(str(path), [("", f"cannot read file: {exc.strerror}")]) from None
    if path.suffix.lower() == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(str(path), [("", f"malformed TOML: {exc}")]) from None
    else:
        try:
            data = load_yaml(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or str(exc)
            raise ConfigError(str(path), [("", f"malformed YAML{where}: {problem}")]) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(str(path), [("", f"expected a mapping at the top level, got {type(data).__name__}")])
    return data


class _StrictLoader(yaml.SafeLoader):
    """Safe YAML that refuses duplicate keys (naming the key and both lines)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            line = key_node.start_mark.line + 1
            try:
                first = seen.setdefault(key, line)
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if first != line:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (lines {first} and {line})", key_node.start_mark
                )
        return super().construct_mapping(node, deep)


def _expanded_size(node: yaml.Node, memo: dict[int, int], active: set[int]) -> int:
    """Nodes ``node`` expands to, aliases counted at every use (shared nodes are computed once)."""
    key = id(node)
    if key in memo:
        return memo[key]
    if key in active:
        raise yaml.YAMLError("a recursive alias (a node that contains itself)")
    active.add(key)
    if isinstance(node, yaml.MappingNode):
        size = 1 + sum(_expanded_size(k, memo, active) + _expanded_size(v, memo, active) for k, v in node.value)
    elif isinstance(node, yaml.SequenceNode):
        size = 1 + sum(_expanded_size(v, memo, active) for v in node.value)
    else:
        size = 1
    active.discard(key)
    memo[key] = size
    return size


def load_yaml(text: str) -> Any:
    """Parse YAML safely: no tags that build Python objects, no duplicate keys, a bounded alias expansion.

    Raises
    ------
    yaml.YAMLError
        With a message naming the problem (and where, for syntax errors and duplicate keys).
    """
    loader = _StrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = _expanded_size(node, {}, set())
        if size > MAX_YAML_NODES:
            raise yaml.YAMLError(f"the document expands to {size} nodes through its aliases (limit {MAX_YAML_NODES})")
        return loader.construct_document(node)
    finally:
        loader.dispose()


def apply_overrides(data: dict[str, Any], overrides: Sequence[str], source: str = "--set") -> dict[str, Any]:
    """Return a copy of ``data`` with ``dotted.path=value`` overrides applied.

    Values are parsed as YAML scalars or flow collections (``3``, ``true``,
    ``[1, 2]``, ``{kind: vo}``); list items are addressed by index
    (``obstacles.0.speed=2``).
    """
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(source, [(item, "an override must look like dotted.path=value")])
        key, raw = item.split("=", 1)
        parts = [p for p in key.strip().split(".") if p]
        if not parts:
            raise ConfigError(source, [(item, "empty field path")])
        try:
            value = load_yaml(raw) if raw.strip() else ""
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or str(exc)
            raise ConfigError(source, [(key, f"cannot parse value {excerpt(raw)}: {problem}")]) from None
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            nxt = parts[i + 1]
            if isinstance(node, list):
                idx = _index(node, part, source, parts[: i + 1])
                node = node[idx]
                continue
            if part not in node or node[part] is None:
                node[part] = [] if nxt.isdigit() else {}
            node = node[part]
            if not isinstance(node, (dict, list)):
                raise ConfigError(
                    source, [(".".join(parts[: i + 1]), f"is a {type(node).__name__}, cannot set {nxt!r} inside it")]
                )
        last = parts[-1]
        if isinstance(node, list):
            node[_index(node, last, source, parts)] = value
        else:
            node[last] = value
    return data


def _index(node: list[Any], part: str, source: str, path: list[str]) -> int:
    if not part.isdigit():
        where = ".".join(path[:-1]) or "<root>"
        raise ConfigError(
            source,
            [
                (
                    ".".join(path),
                    f"{where} is a list: give an item index (0 to {len(node) - 1}) after it, e.g. {where}.0, not {part!r}",
                )
            ],
        )
    if int(part) >= len(node):
        raise ConfigError(source, [(".".join(path), f"list index {part!r} out of range (list has {len(node)} items)")])
    return int(part)


def resolve_scenario(data: dict[str, Any], *, source: str = "<dict>", registry: Registry | None = None) -> Scenario:
    """Validate a mapping into a :class:`Scenario` with every component's params resolved.

    Raises
    ------
    ConfigError
        Naming ``source``, each offending field and what was expected.
    """
    if registry is None:
        registry = default_registry()
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(source, validation_problems(exc, Scenario)) from None
    problems: list[tuple[str, str]] = []
    for family in FAMILIES:
        spec = scenario.component(family)
        try:
            cls = registry.get(family, spec.kind)
        except UnknownComponentError as exc:
            problems.append((f"components.{family}.kind", str(exc)))
            continue
        try:
            params = cls.Params.model_validate(spec.params)
        except ValidationError as exc:
            problems += validation_problems(exc, cls.Params, ("components", family, "params"))
            continue
        spec.params = params.model_dump(mode="json")
        for fname, nested_family in cls.nested_components.items():
            where = ("components", family, "params", fname)
            nested, nested_problems = _resolve_component(spec.params.get(fname), nested_family, where, registry)
            problems += nested_problems
            if nested is not None:
                spec.params[fname] = nested
    if problems:
        raise ConfigError(source, problems)
    return scenario


def _resolve_component(
    raw: Any, family: str, where: tuple[Any, ...], registry: Registry
) -> tuple[dict[str, Any] | None, list[tuple[str, str]]]:
    """Validate a nested ``{kind, params}`` against the registry; returns it with params resolved."""
    try:
        spec = ComponentSpec.model_validate(raw)
    except ValidationError as exc:
        return None, validation_problems(exc, ComponentSpec, where)
    try:
        cls = registry.get(family, spec.kind)
    except UnknownComponentError as exc:
        return None, [(_loc(where + ("kind",)), str(exc))]
    try:
        params = cls.Params.model_validate(spec.params)
    except ValidationError as exc:
        return None, validation_problems(exc, cls.Params, where + ("params",))
    return {"kind": spec.kind, "params": params.model_dump(mode="json")}, []


def load_scenario(path: str | Path, overrides: Sequence[str] = (), *, registry: Registry | None = None) -> Scenario:
    """Read, override and validate a scenario file (see :func:`resolve_scenario`)."""
    data = apply_overrides(read_config_file(path), overrides)
    return resolve_scenario(data, source=str(path), registry=registry)


def dump_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write the resolved scenario as YAML, atomically."""
    from .storage import atomic_write_text

    return atomic_write_text(Path(path), scenario.to_yaml())

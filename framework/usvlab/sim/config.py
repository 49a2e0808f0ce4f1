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
import hashlib
import itertools
import json
import math
import os
import re
import stat
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    create_model,
    field_validator,
    model_serializer,
    model_validator,
)

from ..contract.components import TrafficModel, VesselState
from ..contract.errors import ConfigError, UnknownComponentError, UsvlabError
from ..contract.families import FAMILIES, SENSING_FAMILIES, WORLD, WORLD_FIELDS
from ..contract.names import safe_name
from ..contract.storage import atomic_write_text
from .registry import Registry, default_registry

Point = tuple[float, float]


#: Largest number of steps a scenario may ask for (``duration / dt``): 2 million, 55 h at 0.1 s.
MAX_STEPS = 2_000_000
#: Largest number of nodes (mappings, lists, keys and values) a YAML or TOML file may hold, a
#: YAML alias counted at every use: 100,000 (a route of about 33,000 waypoints).
MAX_YAML_NODES = 100_000
#: Largest size of a YAML or TOML file (bytes): 16 MiB; at most one byte more is ever read.
MAX_FILE_BYTES = 16 * 1024 * 1024
#: Deepest nesting of lists and mappings (a scenario needs about 8): 64 levels.
MAX_DEPTH = 64
#: Largest seed: ``2**63 - 1``, so that every seed fits the results table's int64 (``0 <= seed <= MAX_SEED``).
MAX_SEED = 2**63 - 1


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_default=True, allow_inf_nan=False)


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
    """One component per family (the fields are made from :data:`usvlab.contract.families.FAMILIES`)."""

    if TYPE_CHECKING:  # the fields are generated; attribute access gives a ComponentSpec (a list for the world's)
        disturbances: list[ComponentSpec] = Field(default_factory=list)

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
        **{
            WORLD_FIELDS[name]: (
                list[ComponentSpec],
                Field(default_factory=list, description=f"{fam.description}: any number, superposed (default none)"),
            )
            for name, fam in WORLD.items()
        },
    )


class OriginSpec(_Model):
    """The geographic position of the scenario's NED origin ``[0, 0]`` (WGS84)."""

    lat: float = Field(ge=-90.0, le=90.0, description="latitude of the origin, degrees north (-90 to 90)")
    lon: float = Field(ge=-180.0, le=180.0, description="longitude of the origin, degrees east (-180 to 180)")


class StaticObstacleSpec(_Model):
    """A static obstacle (land, an island, a quay): a polygon in NED, or polygons read from a GeoJSON file.

    A scenario file's ``geojson`` entries are read when it is loaded and replaced by one
    ``polygon`` entry per polygon of the file (``source`` names the file), so a resolved
    scenario is self-contained.
    """

    name: str | None = Field(None, description="name (letters, digits, '_' or '-'); default land<i>; a geojson entry's prefix")
    polygon: list[Point] | None = Field(None, description="exterior ring [[north, east], ...], m, at least 3 vertices")
    geojson: str | None = Field(
        None, description="GeoJSON file of Polygon/MultiPolygon features in lon/lat, relative to the scenario file"
    )
    source: str | None = Field(None, description="the GeoJSON file a polygon was read from (set when the scenario is loaded)")

    @field_validator("name")
    @classmethod
    def _valid_name(cls, v: str | None) -> str | None:
        return None if v is None else safe_name(v, "name")

    @model_validator(mode="after")
    def _one_geometry(self) -> StaticObstacleSpec:
        if (self.polygon is None) == (self.geojson is None):
            raise ValueError("give exactly one of polygon (NED, m) and geojson (a file in lon/lat)")
        return self


class EstimationSpec(_Model):
    """The own ship's observer of the disturbance (what ``prediction_disturbance: estimated`` gives a policy).

    The current is estimated from the velocity over ground (satellite navigation) and the velocity
    through the water (a log) by a Kalman filter of a random-walk current; the environmental force
    from the measured acceleration by a low-pass disturbance observer (docs/world.md).
    """

    gnss_velocity_std: float = Field(0.05, ge=0.0, description="noise of the measured velocity over ground, m/s (per axis)")
    log_velocity_std: float = Field(0.03, ge=0.0, description="noise of the measured velocity through the water, m/s (per axis)")
    current_random_walk: float = Field(
        0.005, gt=0.0, description="random-walk intensity of the current in the filter, m/s per sqrt(s)"
    )
    force_time_constant: float = Field(20.0, gt=0.0, description="time constant of the force observer's low-pass filter, s")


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
    compiled_step: bool = Field(
        True,
        description="step the vessels through the compiled step a plugin offers for their guidance law, controller, "
        "plant and integrator (the same arithmetic); false: through the components' own methods",
    )


class EvaluationSpec(_Model):
    """How a run is scored (independent of the policy's own tuning).

    ``d_min`` left out (or ``null``) is the scenario's :attr:`Scenario.d_min`: inside a scenario it
    is then filled with that value, and written back as ``null`` when the scenario is dumped, so
    that a changed ``Scenario.d_min`` still moves the score.
    """

    d_min: float = Field(
        20.0,
        gt=0.0,
        description="safe distance of eq. (2) for the score, m; below it the run violates safety. Left out or null: "
        "the scenario's d_min (a value given here overrides it for the evaluation only)",
    )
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

    @model_validator(mode="before")
    @classmethod
    def _null_d_min(cls, data: Any) -> Any:
        if isinstance(data, dict) and "d_min" in data and data["d_min"] is None:
            data = {k: v for k, v in data.items() if k != "d_min"}  # null: the scenario's
        return data

    @model_serializer(mode="wrap")
    def _inherited_d_min_as_null(self, handler: SerializerFunctionWrapHandler) -> Any:
        out = handler(self)
        if isinstance(out, dict) and "d_min" in out and "d_min" not in self.model_fields_set:
            out["d_min"] = None
        return out


class Scenario(_Model):
    """A complete, runnable scenario.  Every field can be overridden from the CLI."""

    name: str = Field(description="scenario name; becomes the output folder's name (one path component)")
    description: str = Field("", description="free text")
    duration: float = Field(gt=0.0, description="simulated time, s")
    dt: float = Field(0.1, gt=0.0, description="sampling period T, s")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the random generator handed to the components, 0 to 2**63 - 1")
    d_min: float = Field(
        20.0,
        gt=0.0,
        description="safe distance d_min, m (Table 2 of the paper): collision risk is d_CPA <= d_min within t_max "
        "(eq. 5), the velocity-obstacle cones have the radius r_A + r_B >= d_min (eq. 6), and a run below it violates "
        "safety (eq. 2). The avoidance policy and the evaluation both take it unless they give their own "
        "(components.avoidance.params.d_min, or safe_radius for sbg_srf; evaluation.d_min)",
    )
    own_ship: OwnShipSpec
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    components: ComponentsSpec = Field(default_factory=ComponentsSpec)
    origin: OriginSpec | None = Field(None, description="geographic position of the NED origin; needed by geojson obstacles")
    static_obstacles: list[StaticObstacleSpec] = Field(
        default_factory=list, description="land, islands, quays: polygons the vessels must keep clear of (default none)"
    )
    estimation: EstimationSpec = Field(default_factory=EstimationSpec)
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
        land = [name for name, _ in self.land_polygons()]
        dup = sorted({n for n in land if land.count(n) > 1})
        if dup:
            raise ValueError(f"static obstacle names must be unique; repeated: {', '.join(dup)}")
        return self

    def land_polygons(self) -> list[tuple[str, list[Point]]]:
        """``(name, ring)`` of every static obstacle given as a polygon (``land<i>`` when unnamed)."""
        return [(o.name or f"land{i}", list(o.polygon)) for i, o in enumerate(self.static_obstacles) if o.polygon is not None]

    @model_validator(mode="after")
    def _evaluation_takes_d_min(self) -> Scenario:
        """``evaluation.d_min`` not given: the scenario's, on a copy, still marked as not given (dumped as null)."""
        if "d_min" not in self.evaluation.model_fields_set:
            evaluation = self.evaluation.model_copy(update={"d_min": self.d_min})
            evaluation.model_fields_set.discard("d_min")
            self.__dict__["evaluation"] = evaluation  # not an assignment: evaluation stays as given (or not)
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
class LimitError(yaml.YAMLError):
    """A document exceeds one of the input limits (:data:`MAX_YAML_NODES`, :data:`MAX_DEPTH`).

    Attributes
    ----------
    problem
        What was exceeded, with the limit.
    problem_mark
        Where in a YAML text it was noticed (``None`` if nowhere in particular).
    """

    def __init__(self, problem: str, problem_mark: yaml.Mark | None = None) -> None:
        self.problem, self.problem_mark = problem, problem_mark
        where = f" at line {problem_mark.line + 1}, column {problem_mark.column + 1}" if problem_mark is not None else ""
        super().__init__(problem + where)


def _kind_of_file(mode: int) -> str | None:
    """What a file that cannot be read as a configuration is (``None``: a regular file or a pipe, readable)."""
    if stat.S_ISREG(mode) or stat.S_ISFIFO(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _size_text(n: int) -> str:
    return f"{n // 2**20} MiB" if n % 2**20 == 0 else f"{n} bytes"


def read_text_bounded(path: str | Path, limit: int | None = None) -> str:
    """The UTF-8 text of a configuration file, reading at most ``limit + 1`` bytes.

    Regular files and pipes (a FIFO, ``/dev/stdin`` of a pipeline) are read, both bounded (the
    size the file system reports is not trusted: pipes and devices report 0); folders, devices
    and sockets are refused.  Line ends are read as in text mode (``\\r\\n`` and ``\\r``
    become ``\\n``).

    Parameters
    ----------
    path
        The file.
    limit
        Largest size in bytes; default :data:`MAX_FILE_BYTES`.

    Raises
    ------
    ConfigError
        Naming the file: not found, unreadable, not a file, larger than ``limit``, or not UTF-8.
    """
    path = Path(path)
    limit = MAX_FILE_BYTES if limit is None else limit
    source = str(path)
    try:
        what = _kind_of_file(path.stat().st_mode)
        if what is None:
            with path.open("rb") as f:
                what = _kind_of_file(os.fstat(f.fileno()).st_mode)  # replaced since the stat above
                raw = f.read(limit + 1) if what is None else b""
    except FileNotFoundError:
        raise ConfigError(source, [("", "file not found")]) from None
    except OSError as exc:
        raise ConfigError(source, [("", f"cannot read file: {exc.strerror or exc}")]) from None
    if what is not None:
        raise ConfigError(source, [("", f"{what}, not a file that can be read as a YAML or TOML configuration")])
    if len(raw) > limit:
        raise ConfigError(
            source, [("", f"file larger than the limit of {_size_text(limit)} for a configuration (MAX_FILE_BYTES)")]
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(source, [("", f"not a UTF-8 text file (byte {exc.start}: {exc.reason})")]) from None
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


def read_config_file(path: str | Path) -> dict[str, Any]:
    """Parse a YAML (``.yaml``/``.yml``) or TOML (``.toml``) file into a mapping.

    The input is bounded: at most :data:`MAX_FILE_BYTES` bytes (:func:`read_text_bounded`),
    :data:`MAX_YAML_NODES` nodes and :data:`MAX_DEPTH` levels of nesting, whatever the format.

    Raises
    ------
    ConfigError
        Naming the file and the problem (where, for syntax errors), or the limit exceeded.
    """
    path = Path(path)
    text = read_text_bounded(path)
    if path.suffix.lower() == ".toml":
        try:
            data = load_toml(text)
        except LimitError as exc:
            raise ConfigError(str(path), [("", str(exc))]) from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(str(path), [("", f"malformed TOML: {exc}")]) from None
    else:
        try:
            data = load_yaml(text)
        except LimitError as exc:
            raise ConfigError(str(path), [("", str(exc))]) from None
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


def _too_many_nodes(n: int | str) -> str:
    return f"too many nodes: the document holds {n} mappings, lists, keys and values (limit {MAX_YAML_NODES})"


def _too_deep(n: int | str) -> str:
    return f"nested too deeply: {n} levels of lists and mappings (limit {MAX_DEPTH})"


class _StrictLoader(yaml.SafeLoader):
    """Safe YAML that refuses duplicate keys (naming the key and both lines) and bounds the document.

    While composing, the nodes written in the text are counted and the nesting is tracked, so
    a document of more than :data:`MAX_YAML_NODES` nodes or :data:`MAX_DEPTH` levels stops
    there (bounded time and memory, no recursion past the limit); aliases are accounted for
    afterwards on the composed tree (:func:`_expanded_bounds`).
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._nodes = 0
        self._depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        if self.check_event(yaml.AliasEvent):
            return super().compose_node(parent, index)
        event = self.peek_event()
        self._nodes += 1
        if self._nodes > MAX_YAML_NODES:
            raise LimitError(_too_many_nodes(f"more than {MAX_YAML_NODES}"), event.start_mark)
        nests = isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent))
        if nests:
            self._depth += 1
            if self._depth > MAX_DEPTH:
                raise LimitError(_too_deep(f"more than {MAX_DEPTH}"), event.start_mark)
        try:
            return super().compose_node(parent, index)
        finally:
            if nests:
                self._depth -= 1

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


def _node_children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _expanded_bounds(root: yaml.Node) -> tuple[int, int]:
    """``(nodes, depth)`` that ``root`` expands to, every alias counted at each use.

    Iterative (an explicit stack, no recursion) and linear in the composed nodes: a node
    shared through aliases is measured once.  Depth counts lists and mappings (a scalar is 0).

    Raises
    ------
    yaml.YAMLError
        If a node contains itself (a recursive alias).
    """
    memo: dict[int, tuple[int, int]] = {}
    active: set[int] = set()  # on the path from the root: met again below itself means a cycle
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, finished = stack.pop()
        key = id(node)
        if finished:
            kids = _node_children(node)
            size = 1 + sum(memo[id(k)][0] for k in kids)
            nested = isinstance(node, yaml.CollectionNode)
            depth = 1 + max((memo[id(k)][1] for k in kids), default=0) if nested else 0
            memo[key] = (size, depth)
            active.discard(key)
        elif key not in memo:
            if key in active:
                raise yaml.YAMLError("a recursive alias (a node that contains itself)")
            active.add(key)
            stack.append((node, True))
            stack.extend((k, False) for k in _node_children(node) if id(k) not in memo)
    return memo[id(root)]


def load_yaml(text: str) -> Any:
    """Parse YAML safely: no tags that build Python objects, no duplicate keys, bounded size.

    At most :data:`MAX_YAML_NODES` nodes and :data:`MAX_DEPTH` levels of nesting, both as
    written and as the aliases expand.

    Raises
    ------
    LimitError
        A limit is exceeded; the message says which, and whether through aliases.
    yaml.YAMLError
        With a message naming the problem (and where, for syntax errors and duplicate keys).
    """
    loader = _StrictLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size, depth = _expanded_bounds(node)
        if size > MAX_YAML_NODES:
            raise LimitError(f"the document expands to {size} nodes through its aliases (limit {MAX_YAML_NODES})")
        if depth > MAX_DEPTH:
            raise LimitError(f"the document nests {depth} levels deep through its aliases (limit {MAX_DEPTH})")
        return loader.construct_document(node)
    finally:
        loader.dispose()


#: Strings, comments and brackets of a TOML text (strings and comments are matched to be skipped).
_TOML_TOKENS = re.compile(
    r'"""(?:[^"\\]|\\.|"(?!""))*"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*|[\[\]{}]', re.DOTALL
)


def _toml_bracket_depth(text: str) -> None:
    """Refuse a TOML text whose arrays and inline tables nest deeper than :data:`MAX_DEPTH`.

    A cheap scan before parsing (``tomllib`` recurses once per level); brackets inside strings
    and comments are skipped.  A text with fewer opening brackets than the limit is not scanned.
    """
    if text.count("[") + text.count("{") <= MAX_DEPTH:
        return
    depth = 0
    for m in _TOML_TOKENS.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                line = text.count("\n", 0, m.start()) + 1
                raise LimitError(f"{_too_deep(f'more than {MAX_DEPTH}')} at line {line}")
        elif c in "]}":
            depth = max(0, depth - 1)


def data_bounds(data: Any) -> tuple[int, int]:
    """``(nodes, depth)`` of parsed data: every mapping, list, key and value is a node; depth counts
    mappings and lists.  Iterative (no recursion); stops counting once past both limits."""
    nodes, deepest = 0, 0
    stack: list[tuple[Any, int]] = [(data, 0)]
    while stack:
        value, level = stack.pop()
        nodes += 1
        if isinstance(value, dict):
            nodes += len(value)  # the keys
            stack.extend((v, level + 1) for v in value.values())
        elif isinstance(value, (list, tuple)):
            stack.extend((v, level + 1) for v in value)
        else:
            continue
        deepest = max(deepest, level + 1)
        if deepest > MAX_DEPTH or nodes > MAX_YAML_NODES:
            break
    return nodes, deepest


def load_toml(text: str) -> dict[str, Any]:
    """Parse TOML with the limits of :func:`load_yaml`: :data:`MAX_YAML_NODES` nodes, :data:`MAX_DEPTH` levels.

    Raises
    ------
    LimitError
        A limit is exceeded (nesting by brackets or by dotted keys, or too many nodes).
    tomllib.TOMLDecodeError
        Malformed TOML.
    """
    _toml_bracket_depth(text)
    try:
        data = tomllib.loads(text)
    except RecursionError:  # nesting the scan did not see
        raise LimitError(_too_deep(f"more than {MAX_DEPTH}")) from None
    nodes, depth = data_bounds(data)
    if depth > MAX_DEPTH:
        raise LimitError(_too_deep(f"more than {MAX_DEPTH}"))
    if nodes > MAX_YAML_NODES:
        raise LimitError(_too_many_nodes(f"more than {MAX_YAML_NODES}"))
    return data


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


def resolve_scenario(
    data: dict[str, Any], *, source: str = "<dict>", registry: Registry | None = None, base_dir: str | Path | None = None
) -> Scenario:
    """Validate a mapping into a :class:`Scenario` with every component's params resolved.

    ``geojson`` static obstacles are read relative to ``base_dir`` (default: the working folder)
    and replaced by their polygons (:func:`expand_geojson`).

    Raises
    ------
    ConfigError
        Naming ``source``, each offending field and what was expected.
    """
    if registry is None:
        registry = default_registry()
    folder = Path.cwd() if base_dir is None else Path(base_dir)
    data = expand_geojson(data, folder, source)
    data = prepare_traffic(data, folder, source, registry)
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
    for family in WORLD:
        field = WORLD_FIELDS[family]
        for i, spec in enumerate(getattr(scenario.components, field)):
            resolved, nested_problems = _resolve_component(spec.model_dump(), family, ("components", field, i), registry)
            problems += nested_problems
            if resolved is not None:
                spec.params = resolved["params"]
    problems += _unused_waypoints(scenario, registry)
    problems += _sensing_problems(scenario, registry)
    problems += _land_problems(scenario, registry)
    if problems:
        raise ConfigError(source, problems)
    return scenario


def prepare_traffic(data: dict[str, Any], base_dir: Path, source: str, registry: Registry) -> dict[str, Any]:
    """``data`` completed by its traffic model's :meth:`~usvlab.TrafficModel.prepare_scenario` (files beside the scenario,
    such as a recording, read relative to ``base_dir``); unchanged for a kind that reads none or that is unknown (the
    validation reports it)."""
    if not isinstance(data, dict):
        return data
    components = data.get("components")
    spec = components.get("traffic") if isinstance(components, dict) else None
    kind = spec.get("kind") if isinstance(spec, dict) else None
    if kind is None:
        kind = FAMILIES["traffic"].default
    if not isinstance(kind, str):
        return data
    try:
        cls = registry.get("traffic", kind)
    except UnknownComponentError:
        return data
    if not issubclass(cls, TrafficModel):
        return data
    below = cls.__mro__[: cls.__mro__.index(TrafficModel)]
    if not any("prepare_scenario" in vars(c) for c in below):  # the default: nothing to read
        return data
    try:
        prepared = cls.prepare_scenario(data, base_dir, source)
    except UsvlabError:
        raise
    except Exception as exc:  # a plugin's reader failing on input it did not foresee: still an error naming the field
        raise ConfigError(
            source, [("components.traffic", f"{kind!r} could not prepare the scenario: {type(exc).__name__}: {exc}")]
        ) from None
    if not isinstance(prepared, dict):
        raise ConfigError(
            source, [("components.traffic.kind", f"{kind!r} did not prepare the scenario (got {type(prepared).__name__})")]
        )
    return prepared


def expand_geojson(data: dict[str, Any], base_dir: Path, source: str = "<dict>") -> dict[str, Any]:
    """``data`` with each ``static_obstacles`` entry that names a ``geojson`` file replaced by its polygons.

    The file is read relative to ``base_dir`` and projected about the scenario's ``origin``
    (:func:`usvlab.sim.chart.read_geojson`).  Anything malformed is left as it is, for the schema
    to report.

    Raises
    ------
    ConfigError
        Naming the file and the field, if the file cannot be read as polygons or the scenario has
        no valid ``origin``.
    """
    entries = data.get("static_obstacles") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        return data

    def to_read(entry: Any) -> bool:
        return isinstance(entry, dict) and isinstance(entry.get("geojson"), str) and entry.get("polygon") is None

    if not any(map(to_read, entries)):
        return data
    from .chart import read_geojson  # the geometry module reads files with shapely and pyproj: loaded when needed

    if data.get("origin") is None:
        raise ConfigError(source, [("origin", "static obstacles read from GeoJSON need the origin: {lat: ..., lon: ...}")])
    try:
        origin = OriginSpec.model_validate(data.get("origin"))
    except ValidationError as exc:
        raise ConfigError(source, validation_problems(exc, OriginSpec, ("origin",))) from None
    out: list[Any] = []
    for i, entry in enumerate(entries):
        if not to_read(entry):
            out.append(entry)
            continue
        rel = entry["geojson"]
        name = entry.get("name")
        polygons = read_geojson(base_dir / rel, (origin.lat, origin.lon), name=name, field=f"static_obstacles.{i}.geojson")
        out += [{"name": n, "polygon": ring, "source": rel} for n, ring in polygons]
    return {**data, "static_obstacles": out}


def _land_problems(scenario: Scenario, registry: Registry) -> list[tuple[str, str]]:
    """Static obstacles that are not simple polygons, vessels or waypoints on land, a policy that cannot keep clear of land."""
    polygons = scenario.land_polygons()
    if not polygons:
        return []
    from .chart import chart_of, polygon_problems, world_problems  # shapely: loaded when a scenario has land

    problems: list[tuple[str, str]] = []
    for i, (name, ring) in enumerate(polygons):
        problems += polygon_problems(name, [list(p) for p in ring], f"static_obstacles.{i}.polygon")
    kind = scenario.component("avoidance").kind
    try:
        cls = registry.get("avoidance", kind)
    except UnknownComponentError:
        cls = None  # reported already
    if cls is not None and not getattr(cls, "handles_static_obstacles", False):
        able = [
            k for k in registry.names("avoidance") if getattr(registry.get("avoidance", k), "handles_static_obstacles", False)
        ]
        problems.append(
            (
                "components.avoidance.kind",
                f"avoidance policy {kind!r} does not keep clear of static obstacles, and this scenario has "
                f"{len(polygons)}; choose one that does ({', '.join(able) or 'none is installed'}) or remove static_obstacles",
            )
        )
    if problems:
        return problems
    chart = chart_of(tuple(n for n, _ in polygons), tuple([list(p) for p in r] for _, r in polygons))
    own = scenario.own_ship
    points: dict[str, tuple[float, float]] = {"own_ship.position": own.position}
    radii: dict[str, float] = {"own_ship.position": 0.5 * own.length}
    for j, w in enumerate(own.waypoints):
        points[f"own_ship.waypoints.{j}"] = w
        radii[f"own_ship.waypoints.{j}"] = 0.0
    try:
        traffic: Any = registry.get("traffic", scenario.components.traffic.kind)
    except UnknownComponentError:
        traffic = None  # reported with the components
    recorded = getattr(traffic, "may_be_absent", False)  # a recorded vessel was where it was: not the user's to move
    for j, o in enumerate(scenario.obstacles if not recorded else ()):
        points[f"obstacles.{j}.position"] = o.position
        radii[f"obstacles.{j}.position"] = 0.5 * o.length
    return world_problems(chart, points, radii)


def _sensing_problems(scenario: Scenario, registry: Registry) -> list[tuple[str, str]]:
    """A tracker that passes states through paired with a sensor that does not give states (unlabelled detections,
    no velocity): refused, naming the trackers that can take the sensor's measurements."""
    sensor, tracker = scenario.component("sensor").kind, scenario.component("tracker").kind
    try:
        sensor_cls, tracker_cls = registry.get("sensor", sensor), registry.get("tracker", tracker)
    except UnknownComponentError:
        return []  # reported already
    if getattr(sensor_cls, "gives_states", True) or not getattr(tracker_cls, "needs_states", False):
        return []
    able = [k for k in registry.names("tracker") if not getattr(registry.get("tracker", k), "needs_states", False)]
    return [
        (
            "components.tracker.kind",
            f"tracker {tracker!r} passes complete, labelled states through, and sensor {sensor!r} gives measurements "
            f"without identity or velocity (components.sensor.kind); choose a tracker that associates and estimates "
            f"them: {', '.join(able) or 'none is installed'}",
        )
    ]


def _unused_waypoints(scenario: Scenario, registry: Registry) -> list[tuple[str, str]]:
    """Obstacle waypoints under a traffic model that ignores them (they would be silently unused)."""
    kind = scenario.component("traffic").kind
    try:
        cls = registry.get("traffic", kind)
    except UnknownComponentError:
        return []  # reported already
    if getattr(cls, "uses_waypoints", False):
        return []
    followers = [k for k in registry.names("traffic") if getattr(registry.get("traffic", k), "uses_waypoints", False)]
    hint = f"the traffic kind(s) that follow them: {', '.join(followers)}" if followers else "no traffic kind follows them"
    return [
        (f"obstacles.{i}.waypoints", f"traffic {kind!r} ignores obstacle waypoints; {hint} (components.traffic.kind)")
        for i, o in enumerate(scenario.obstacles)
        if o.waypoints is not None
    ]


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
    return resolve_scenario(data, source=str(path), registry=registry, base_dir=Path(path).parent)


def dump_scenario(scenario: Scenario, path: str | Path) -> Path:
    """Write the resolved scenario as YAML, atomically."""

    return atomic_write_text(Path(path), scenario.to_yaml())


#: The world's fields at their calm, open-water defaults: left out of :func:`config_hash`, so a
#: scenario that uses none of them keeps the key it had before they existed.
_CALM_WORLD: dict[str, Any] = {"origin": None, "static_obstacles": [], "estimation": EstimationSpec().model_dump(mode="json")}


def config_hash(scenario: Scenario, exclude: set[str] | None = None) -> str:
    """A stable key of a resolved scenario: SHA-256 of its canonical JSON (without the top-level
    fields ``exclude``), 16 hex digits.

    The world's fields (disturbances, static obstacles, origin, estimation) are part of the key
    only where they differ from calm open water, the sensor and the tracker only where they differ
    from the exact truth (``ground_truth`` and ``none``, the families' defaults).
    """
    data = scenario.model_dump(mode="json", exclude=exclude)
    for key, calm in _CALM_WORLD.items():
        if data.get(key, calm) == calm:
            data.pop(key, None)
    engine = data.get("engine")
    if isinstance(engine, dict) and engine.get("compiled_step") is True:
        engine.pop("compiled_step")  # how the default step is computed, not what it computes
    comps = data.get("components")
    if isinstance(comps, dict):
        for field in WORLD_FIELDS.values():
            if comps.get(field) == []:
                comps.pop(field)
        for family in SENSING_FAMILIES:  # the exact truth: the key it had before sensing existed
            if comps.get(family) == {"kind": FAMILIES[family].default, "params": {}}:
                comps.pop(family)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]

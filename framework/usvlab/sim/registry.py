"""Plugin loading and the component registry.

:func:`make_registry` builds a fresh :class:`pluggy.PluginManager`, loads the plugins of the
entry-point group ``usvlab`` and collects every component they register.  The built-in
components are entry points of the ``usvlab`` distribution itself and are always loaded first;
third-party plugins follow in the order of their entry-point names.

Each plugin is taken whole or not at all: a plugin that fails to import, implements a hook
that does not exist (a misspelt name), raises while registering, registers a class that breaks
the registration contract, or registers a name already taken in its family, is reported
(:attr:`Registry.failed`, a :class:`RuntimeWarning`, ``usvlab plugins``, ``usvlab check``)
and skipped; every other component keeps working.

Environment variables:

``USVLAB_DISABLE_PLUGIN_AUTOLOAD``
    If set to a non-empty value other than ``0``, third-party entry points are not loaded;
    the built-in components and the plugins passed explicitly (or named in
    ``USVLAB_PLUGINS``) still are.
``USVLAB_BLOCK_PLUGINS``
    Comma-separated entry-point names that are never loaded (e.g. ``ilos``).
``USVLAB_PLUGINS``
    Comma-separated module names imported and registered as plugins.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as md
import os
import types
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, TypeVar

import pluggy

from ..contract import hookspecs
from ..contract.components import (
    ClosedLoopRollout,
    Component,
    ComponentParams,
    Controller,
    FusedStep,
    GuidanceFleet,
    GuidanceLaw,
    PlantModel,
    TrafficFleet,
    TrafficModel,
)
from ..contract.errors import UnknownComponentError, UsvlabError
from ..contract.families import ALL_FAMILIES

ENTRY_POINT_GROUP = "usvlab"
BUILTIN_DISTRIBUTION = "usvlab"

C = TypeVar("C", bound=Component)


class PluginError(UsvlabError):
    """A plugin broke the registration contract (bad class, duplicate name, unknown hook)."""


@dataclass(frozen=True)
class ComponentInfo:
    """A registered component and where it came from."""

    family: str
    kind: str
    cls: type[Component]
    plugin: str
    package: str
    version: str

    @property
    def params_schema(self) -> dict[str, Any]:
        """JSON schema of the component's ``Params``."""
        return self.cls.Params.model_json_schema()


@dataclass(frozen=True)
class FailedPlugin:
    """A plugin that could not be loaded or registered, and why."""

    entry_point: str
    package: str
    error: str


@dataclass
class Registry:
    """Components by family and kind, plus the plugin manager that produced them.

    A registry can be pickled when its explicitly passed plugins are importable modules or
    picklable objects: it is rebuilt from the same recipe in the receiving process (this is
    how batch workers get the registry of the process that started them).
    """

    plugin_manager: pluggy.PluginManager
    components: dict[str, dict[str, ComponentInfo]] = field(default_factory=lambda: {f: {} for f in ALL_FAMILIES})
    failed: list[FailedPlugin] = field(default_factory=list)
    recipe: tuple[tuple[Any, ...], bool | None] = ((), None)

    def names(self, family: str) -> list[str]:
        """Sorted kinds registered in ``family``."""
        return sorted(self._family(family))

    def _family(self, family: str) -> dict[str, ComponentInfo]:
        if family not in self.components:
            known = list(ALL_FAMILIES)
            raise UnknownComponentError("component family", family, known, difflib.get_close_matches(family, known))
        return self.components[family]

    def info(self, family: str, kind: str) -> ComponentInfo:
        """Look up a component; an unknown kind raises with close matches suggested."""
        members = self._family(family)
        try:
            return members[kind]
        except KeyError:
            known = sorted(members)
            raise UnknownComponentError(family, kind, known, difflib.get_close_matches(kind, known, n=3, cutoff=0.5)) from None

    def get(self, family: str, kind: str) -> type[Component]:
        """The class of component ``kind`` of ``family``."""
        return self.info(family, kind).cls

    def make(self, family: str, kind: str, params: ComponentParams | Mapping[str, Any] | None = None) -> Component:
        """Instantiate component ``kind`` of ``family`` with validated ``params``."""
        return self.get(family, kind)(params)

    def build(self, base: type[C], kind: str, params: ComponentParams | Mapping[str, Any] | None = None) -> C:
        """Instantiate component ``kind`` of the family of ``base``, typed as ``base``."""
        obj = self.make(base.family, kind, params)
        if not isinstance(obj, base):  # registration guarantees it; kept for the type checker
            raise PluginError(f"{base.family} {kind!r} is not a {base.__name__}")
        return obj

    def closed_loop_rollout(self, plant: PlantModel, controller: Controller, integrator: str) -> ClosedLoopRollout | None:
        """A compiled rollout for this plant/controller/integrator offered by a plugin, or ``None``."""
        result: ClosedLoopRollout | None = self.plugin_manager.hook.usvlab_closed_loop_rollout(
            plant=plant, controller=controller, integrator=integrator
        )
        return result

    def fused_step(self, plant: PlantModel, guidance: GuidanceLaw, controller: Controller, integrator: str) -> FusedStep | None:
        """A compiled step of this stack offered by a plugin (hook ``usvlab_fused_step``), or ``None``."""
        step: FusedStep | None = self.plugin_manager.hook.usvlab_fused_step(
            plant=plant, guidance=guidance, controller=controller, integrator=integrator
        )
        return step

    def guidance_fleet(self, laws: Sequence[GuidanceLaw]) -> GuidanceFleet | None:
        """A batch of ``laws`` offered by a plugin (hook ``usvlab_guidance_fleet``), or ``None``."""
        fleet: GuidanceFleet | None = self.plugin_manager.hook.usvlab_guidance_fleet(laws=list(laws))
        return fleet

    def traffic_fleet(self, models: Sequence[TrafficModel]) -> TrafficFleet | None:
        """A batch of ``models`` offered by a plugin (hook ``usvlab_traffic_fleet``), or ``None``."""
        fleet: TrafficFleet | None = self.plugin_manager.hook.usvlab_traffic_fleet(models=list(models))
        return fleet

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, self.recipe)


def _portable(plugin: Any) -> Any:
    return ("module", plugin.__name__) if isinstance(plugin, types.ModuleType) else plugin


_REBUILT: dict[Any, Registry] = {}


def _rebuild(plugins: tuple[Any, ...], autoload: bool | None) -> Registry:
    """The registry of a recipe, built once per process (tasks of a batch each carry the recipe)."""
    key = (plugins, autoload)
    try:
        hash(key)
    except TypeError:  # an unhashable plugin object: build every time
        return _build(plugins, autoload)
    if key not in _REBUILT:
        _REBUILT[key] = _build(plugins, autoload)
    return _REBUILT[key]


def _build(plugins: tuple[Any, ...], autoload: bool | None) -> Registry:
    objs = [importlib.import_module(p[1]) if isinstance(p, tuple) and p[:1] == ("module",) else p for p in plugins]
    return make_registry(objs, autoload=autoload, _quiet=True)


@lru_cache(maxsize=1)
def _packages_distributions() -> Mapping[str, list[str]]:
    return md.packages_distributions()


def _distribution_of(module_name: str) -> tuple[str, str]:
    top = module_name.split(".")[0]
    dists = _packages_distributions().get(top, [])
    if not dists:
        return top, "unknown"
    try:
        return dists[0], md.version(dists[0])
    except md.PackageNotFoundError:  # pragma: no cover - inconsistent metadata
        return dists[0], "unknown"


def _autoload_default() -> bool:
    return os.environ.get("USVLAB_DISABLE_PLUGIN_AUTOLOAD", "") in ("", "0")


def _env_list(name: str) -> list[str]:
    return [x.strip() for x in os.environ.get(name, "").split(",") if x.strip()]


class _Loader:
    """Registers plugins one at a time into a registry, each whole or not at all."""

    def __init__(self, registry: Registry, quiet: bool) -> None:
        self.registry = registry
        self.pm = registry.plugin_manager
        self.quiet = quiet

    def fail(self, name: str, package: str, error: str) -> None:
        self.registry.failed.append(FailedPlugin(name, package, error))
        if not self.quiet:
            warnings.warn(f"usvlab plugin {name!r} from package {package!r} was skipped: {error}", RuntimeWarning, stacklevel=4)

    def add(self, plugin: Any, name: str | None, package: str | None, version: str | None, *, strict: bool) -> None:
        """Register ``plugin``; on a contract problem skip it (or raise, if ``strict``)."""
        label = name or str(getattr(plugin, "__name__", type(plugin).__name__))
        try:
            self._add(plugin, name, package, version)
        except Exception as exc:
            if self.pm.is_registered(plugin):
                self.pm.unregister(plugin)
            if strict:
                raise
            self.fail(label, package or _distribution_of(type(plugin).__module__)[0], f"{type(exc).__name__}: {exc}")

    def _add(self, plugin: Any, name: str | None, package: str | None, version: str | None) -> None:
        plugin_name = self.pm.register(plugin, name=name)
        if plugin_name is None:  # blocked
            return
        unknown = sorted(h.name for h in self.pm.get_hookcallers(plugin) or [] if not h.has_spec())
        if unknown:
            raise PluginError(
                f"implements hooks that do not exist: {', '.join(unknown)} "
                f"(known: {', '.join(sorted(n for n in dir(hookspecs) if n.startswith('usvlab_')))})"
            )
        staged: list[ComponentInfo] = []
        for family in ALL_FAMILIES.values():
            hook = getattr(self.pm.hook, family.hook_name)
            for impl in hook.get_hookimpls():
                if impl.plugin is plugin:
                    impl.function(register=self._registrar(family.name, plugin_name, package, version, staged))
        for info in staged:
            self.registry.components[info.family][info.kind] = info

    def _registrar(
        self, family: str, plugin_name: str, package: str | None, version: str | None, staged: list[ComponentInfo]
    ) -> Any:
        base = ALL_FAMILIES[family].base
        taken = self.registry.components[family]

        def register(cls: type[Component]) -> type[Component]:
            if not (isinstance(cls, type) and issubclass(cls, base)):
                raise PluginError(f"registered {cls!r} as a {family}, but it is not a subclass of {base.__name__}")
            kind = cls.__dict__.get("kind", getattr(cls, "kind", None))
            if not isinstance(kind, str) or not kind:
                raise PluginError(f"{cls.__qualname__} has no static 'kind'")
            if getattr(cls, "__abstractmethods__", None):
                raise PluginError(
                    f"{family} {kind!r} ({cls.__qualname__}) leaves abstract methods unimplemented: "
                    f"{', '.join(sorted(cls.__abstractmethods__))}"
                )
            if cls.Params.model_config.get("extra") != "forbid":
                raise PluginError(f"{family} {kind!r}: Params must forbid unknown fields (derive from usvlab.ComponentParams)")
            clash = taken.get(kind) or next((s for s in staged if s.family == family and s.kind == kind), None)
            if clash is not None:
                raise PluginError(
                    f"{family} kind {kind!r} registered twice: by {clash.plugin!r} ({clash.package}) and by {plugin_name!r}"
                )
            pkg, ver = (package, version) if package else _distribution_of(cls.__module__)
            staged.append(ComponentInfo(family, kind, cls, plugin_name, pkg, ver or "unknown"))
            return cls

        return register


def make_registry(plugins: Iterable[Any] = (), *, autoload: bool | None = None, _quiet: bool = False) -> Registry:
    """Build a fresh registry: load plugins, then collect what every ``usvlab_register_*`` hook registers.

    Parameters
    ----------
    plugins
        Extra plugin objects (modules or instances with hook implementations).  Unlike entry
        points, a problem with one of these raises: the caller passed it on purpose.
    autoload
        Load third-party entry points; defaults to ``True`` unless
        ``USVLAB_DISABLE_PLUGIN_AUTOLOAD`` is set.  Built-in components are always loaded.

    Raises
    ------
    PluginError
        If an explicitly passed plugin breaks the registration contract.
    """
    plugins = tuple(plugins)
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    registry = Registry(pm, recipe=(tuple(_portable(p) for p in plugins), autoload))
    loader = _Loader(registry, _quiet)
    for name in _env_list("USVLAB_BLOCK_PLUGINS"):
        pm.set_blocked(name)
    load_third_party = _autoload_default() if autoload is None else autoload

    def builtin_first(ep: md.EntryPoint) -> tuple[bool, str]:
        return (ep.dist is None or ep.dist.name != BUILTIN_DISTRIBUTION, ep.name)

    for ep in sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=builtin_first):
        package = ep.dist.name if ep.dist is not None else "unknown"
        builtin = package == BUILTIN_DISTRIBUTION
        if pm.is_blocked(ep.name) or pm.has_plugin(ep.name) or not (builtin or load_third_party):
            continue
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin must not take the others down
            loader.fail(ep.name, package, f"{type(exc).__name__}: {exc}")
            continue
        loader.add(obj, ep.name, package, ep.dist.version if ep.dist is not None else "unknown", strict=False)
    for mod in _env_list("USVLAB_PLUGINS"):
        if pm.has_plugin(mod) or pm.is_blocked(mod):
            continue
        try:
            obj = importlib.import_module(mod)
        except Exception as exc:
            loader.fail(mod, mod.split(".")[0], f"{type(exc).__name__}: {exc}")
            continue
        # a module named by the variable is no distribution's: say where it came from
        loader.add(obj, mod, f"{mod} (USVLAB_PLUGINS)", str(getattr(obj, "__version__", "unversioned")), strict=False)
    for plugin in plugins:
        if not pm.is_registered(plugin):
            loader.add(plugin, None, None, None, strict=True)
    return registry


@lru_cache(maxsize=1)
def default_registry() -> Registry:
    """The registry of the installed plugins, built once per process; the CLI's and the API's default."""
    return make_registry()

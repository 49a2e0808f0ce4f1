"""Plugin loading and the component registry.

:func:`make_registry` builds a fresh :class:`pluggy.PluginManager`, loads the
plugins of the entry-point group ``usvlab`` and collects every component they
register.  Environment variables:

``USVLAB_DISABLE_PLUGIN_AUTOLOAD``
    If set to a non-empty value other than ``0``, no entry point is loaded; only
    the plugins passed explicitly (or named in ``USVLAB_PLUGINS``) are used.
``USVLAB_BLOCK_PLUGINS``
    Comma-separated entry-point names that are never loaded (e.g. ``avoidance``).
``USVLAB_PLUGINS``
    Comma-separated module names imported and registered as plugins.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata as md
import os
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Iterable

import pluggy
from pydantic import BaseModel

from . import hookspecs
from .components import (
    FAMILIES,
    AvoidancePolicy,
    Component,
    Controller,
    GuidanceLaw,
    PlantModel,
    TrafficModel,
)
from .errors import UnknownComponentError, UsvlabError

ENTRY_POINT_GROUP = "usvlab"

FAMILY_BASES: dict[str, type[Component]] = {
    "plant": PlantModel,
    "traffic": TrafficModel,
    "guidance": GuidanceLaw,
    "avoidance": AvoidancePolicy,
    "controller": Controller,
}
FAMILY_HOOKS: dict[str, str] = {
    "plant": "usvlab_register_plants",
    "traffic": "usvlab_register_traffic",
    "guidance": "usvlab_register_guidance",
    "avoidance": "usvlab_register_avoidance",
    "controller": "usvlab_register_controllers",
}


class PluginError(UsvlabError):
    """A plugin broke the registration contract (bad class, duplicate name)."""


@dataclass(frozen=True)
class ComponentInfo:
    """A registered component and where it came from."""

    family: str
    name: str
    cls: type[Component]
    plugin: str
    package: str
    version: str

    @property
    def params_schema(self) -> dict[str, Any]:
        return self.cls.Params.model_json_schema()


@dataclass(frozen=True)
class FailedPlugin:
    """An entry point that could not be imported or registered."""

    entry_point: str
    package: str
    error: str


@dataclass
class Registry:
    """Components by family and name, plus the plugin manager that produced them."""

    plugin_manager: pluggy.PluginManager
    components: dict[str, dict[str, ComponentInfo]] = field(default_factory=lambda: {f: {} for f in FAMILIES})
    failed: list[FailedPlugin] = field(default_factory=list)
    distributions: dict[str, tuple[str, str]] = field(default_factory=dict)

    def names(self, family: str) -> list[str]:
        return sorted(self.components[family])

    def info(self, family: str, name: str) -> ComponentInfo:
        """Look up a component; an unknown name raises with close matches suggested."""
        if family not in self.components:
            raise UnknownComponentError("component family", family, list(FAMILIES), difflib.get_close_matches(family, FAMILIES))
        try:
            return self.components[family][name]
        except KeyError:
            known = self.names(family)
            raise UnknownComponentError(family, name, known, difflib.get_close_matches(name, known, n=3, cutoff=0.5)) from None

    def get(self, family: str, name: str) -> type[Component]:
        return self.info(family, name).cls

    def make(self, family: str, name: str, params: BaseModel | dict[str, Any] | None = None) -> Component:
        """Instantiate component ``name`` of ``family`` with validated ``params``."""
        return self.get(family, name)(params)

    def closed_loop_rollout(self, plant: PlantModel, controller: Controller, integrator: str) -> Any:
        """A compiled rollout for this plant/controller/integrator offered by a plugin, or ``None``."""
        return self.plugin_manager.hook.usvlab_closed_loop_rollout(plant=plant, controller=controller, integrator=integrator)


def _distribution_of(module_name: str, known: dict[str, tuple[str, str]], plugin_name: str) -> tuple[str, str]:
    if plugin_name in known:
        return known[plugin_name]
    top = module_name.split(".")[0]
    dists = _packages_distributions().get(top, [])
    if not dists:
        return top, "unknown"
    name = dists[0]
    try:
        return name, md.version(name)
    except md.PackageNotFoundError:  # pragma: no cover - inconsistent metadata
        return name, "unknown"


@lru_cache(maxsize=1)
def _packages_distributions() -> dict[str, list[str]]:
    return md.packages_distributions()


def make_plugin_manager(
    plugins: Iterable[Any] = (), *, autoload: bool | None = None
) -> tuple[pluggy.PluginManager, list[FailedPlugin], dict[str, tuple[str, str]]]:
    """A fresh plugin manager with the usvlab hook specifications.

    Parameters
    ----------
    plugins
        Extra plugin objects (modules or instances) to register.
    autoload
        Load the ``usvlab`` entry points; defaults to ``True`` unless
        ``USVLAB_DISABLE_PLUGIN_AUTOLOAD`` is set.

    Returns
    -------
    (manager, failed, distributions)
        ``failed`` lists the entry points that could not be loaded; each is
        also reported as a :class:`RuntimeWarning`.  ``distributions`` maps
        each entry-point plugin name to its package name and version.
    """
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    failed: list[FailedPlugin] = []
    dists: dict[str, tuple[str, str]] = {}
    blocked = {b.strip() for b in os.environ.get("USVLAB_BLOCK_PLUGINS", "").split(",") if b.strip()}
    for name in blocked:
        pm.set_blocked(name)
    if autoload is None:
        autoload = os.environ.get("USVLAB_DISABLE_PLUGIN_AUTOLOAD", "") in ("", "0")
    if autoload:
        for ep in sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
            if pm.is_blocked(ep.name) or pm.get_plugin(ep.name) is not None:
                continue
            package = ep.dist.name if ep.dist is not None else "unknown"
            try:
                pm.register(ep.load(), name=ep.name)
                dists[ep.name] = (package, ep.dist.version if ep.dist is not None else "unknown")
            except Exception as exc:  # a broken plugin must not take the others down
                failed.append(FailedPlugin(ep.name, package, f"{type(exc).__name__}: {exc}"))
                warnings.warn(f"usvlab plugin {ep.name!r} from package {package!r} failed to load: {exc}", RuntimeWarning, stacklevel=2)
    extra = [m.strip() for m in os.environ.get("USVLAB_PLUGINS", "").split(",") if m.strip()]
    for mod in extra:
        if pm.get_plugin(mod) is None and not pm.is_blocked(mod):
            try:
                pm.register(importlib.import_module(mod), name=mod)
            except Exception as exc:
                failed.append(FailedPlugin(mod, mod.split(".")[0], f"{type(exc).__name__}: {exc}"))
                warnings.warn(f"usvlab plugin module {mod!r} failed to load: {exc}", RuntimeWarning, stacklevel=2)
    for plugin in plugins:
        if not pm.is_registered(plugin):
            pm.register(plugin)
    pm.check_pending()
    return pm, failed, dists


def make_registry(plugins: Iterable[Any] = (), *, autoload: bool | None = None) -> Registry:
    """Build a fresh registry: load plugins, then call every ``usvlab_register_*`` hook.

    Raises
    ------
    PluginError
        If a plugin registers something that is not a proper component, or a
        name already taken in the same family.
    pluggy.PluginValidationError
        If a plugin implements a hook that does not exist.
    """
    pm, failed, dists = make_plugin_manager(plugins, autoload=autoload)
    registry = Registry(pm, failed=failed, distributions=dists)
    for family, hook_name in FAMILY_HOOKS.items():
        for impl in getattr(pm.hook, hook_name).get_hookimpls():
            impl.function(register=_registrar(registry, family, impl.plugin_name))
    return registry


def _registrar(registry: Registry, family: str, plugin_name: str):
    base = FAMILY_BASES[family]

    def register(cls: type[Component]) -> type[Component]:
        if not (isinstance(cls, type) and issubclass(cls, base)):
            raise PluginError(f"plugin {plugin_name!r} registered {cls!r} as a {family}, but it is not a subclass of {base.__name__}")
        name = getattr(cls, "name", None)
        if not isinstance(name, str) or not name:
            raise PluginError(f"{cls.__qualname__} from plugin {plugin_name!r} has no static 'name'")
        if getattr(cls, "__abstractmethods__", None):
            raise PluginError(f"{family} {name!r} ({cls.__qualname__}) leaves abstract methods unimplemented: {', '.join(sorted(cls.__abstractmethods__))}")
        if cls.Params.model_config.get("extra") != "forbid":
            raise PluginError(f"{family} {name!r}: Params must forbid unknown fields (derive from usvlab.ComponentParams)")
        if name in registry.components[family]:
            other = registry.components[family][name]
            raise PluginError(f"{family} name {name!r} registered twice: by {other.plugin!r} ({other.package}) and by {plugin_name!r}")
        package, version = _distribution_of(cls.__module__, registry.distributions, plugin_name)
        registry.components[family][name] = ComponentInfo(family, name, cls, plugin_name, package, version)
        return cls

    return register


@lru_cache(maxsize=1)
def default_registry() -> Registry:
    """The registry of the installed plugins, built once per process for the CLI and API."""
    return make_registry()

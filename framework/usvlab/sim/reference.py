"""Descriptions of the registered components, for ``usvlab plugins`` and the documentation."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..contract.components import Component
from ..contract.errors import UsvlabError
from ..contract.families import ALL_FAMILIES
from .registry import Registry


def param_rows(cls: type[Component]) -> list[dict[str, Any]]:
    """One row per field of ``cls.Params``: name, type, default and description."""
    rows = []
    for fname, f in cls.Params.model_fields.items():
        ann = f.annotation
        tname = ann.__name__ if isinstance(ann, type) else str(ann).replace("typing.", "")
        default = f.get_default(call_default_factory=True)
        rows.append({"name": fname, "type": tname, "default": default, "description": f.description or ""})
    return rows


def summary(doc: str | None) -> str:
    """The first paragraph of a docstring, on one line."""
    first = (doc or "").strip().split("\n\n", 1)[0]
    return " ".join(first.split())


def component_table(registry: Registry, families: Sequence[str] | None = None) -> dict[str, list[dict[str, Any]]]:
    """Every registered component of ``families`` (default all): kind, class, package, parameters, schema."""
    chosen = list(families) if families else list(ALL_FAMILIES)
    for f in chosen:
        if f not in ALL_FAMILIES:
            raise UsvlabError(f"unknown family {f!r}; families: {', '.join(ALL_FAMILIES)}")
    return {
        f: [
            {
                "kind": info.kind,
                "class": f"{info.cls.__module__}.{info.cls.__qualname__}",
                "plugin": info.plugin,
                "package": info.package,
                "version": info.version,
                "doc": summary(info.cls.__doc__),
                "params": param_rows(info.cls),
                "schema": info.params_schema,
            }
            for info in (registry.info(f, n) for n in registry.names(f))
        ]
        for f in chosen
    }

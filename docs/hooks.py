"""MkDocs hook: pages generated from the code, so that the documentation cannot drift from it.

A page writes a marker ``<!-- usvlab:NAME -->`` where a generated section belongs:

``scenario-schema``
    One table per pydantic model of the scenario file (:mod:`usvlab.config`).
``families``
    The component families of :mod:`usvlab.families`.
``components``
    Every built-in component with its parameters (from each ``Params`` model).
``cli``
    Every command of the CLI with its options (from the typer application).
"""

from __future__ import annotations

import re
from typing import Any

MARKER = re.compile(r"<!-- usvlab:([a-z-]+) -->")


def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _type_name(annotation: Any) -> str:
    name = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    return name.replace("typing.", "").replace("usvlab.config.", "").replace("usvlab.colregs.", "")


def _model_table(model: Any) -> str:
    from pydantic_core import PydanticUndefined

    rows = ["| field | type | default | meaning |", "|---|---|---|---|"]
    for name, f in model.model_fields.items():
        if f.default is not PydanticUndefined:
            default = f"`{f.default!r}`"
        elif f.default_factory is not None:
            default = "see below" if hasattr(f.annotation, "model_fields") else f"`{f.default_factory()!r}`"
        else:
            default = "required"
        rows.append(f"| `{name}` | `{_cell(_type_name(f.annotation))}` | {_cell(default)} | {_cell(f.description or '')} |")
    return "\n".join(rows)


def scenario_schema() -> str:
    from usvlab.config import ComponentSpec, ComponentsSpec, EngineSpec, EvaluationSpec, ObstacleSpec, OwnShipSpec, Scenario

    parts = []
    for title, model in (
        ("Scenario (the top level)", Scenario),
        ("own_ship", OwnShipSpec),
        ("obstacles[]", ObstacleSpec),
        ("components", ComponentsSpec),
        ("components.&lt;family&gt;", ComponentSpec),
        ("engine", EngineSpec),
        ("evaluation", EvaluationSpec),
    ):
        doc = (model.__doc__ or "").strip().splitlines()[0]
        parts.append(f"### {title}\n\n{doc}\n\n{_model_table(model)}\n")
    return "\n".join(parts)


def families() -> str:
    from usvlab.families import ALL_FAMILIES

    rows = ["| family | base class | registration hook | default | what it does |", "|---|---|---|---|---|"]
    for f in ALL_FAMILIES.values():
        rows.append(f"| `{f.name}` | `usvlab.{f.base.__name__}` | `{f.hook_name}` | `{f.default}` | {f.description} |")
    return "\n".join(rows)


def components() -> str:
    from usvlab.families import ALL_FAMILIES
    from usvlab.reference import component_table
    from usvlab.registry import make_registry

    registry = make_registry(autoload=False)
    table = component_table(registry)
    parts = []
    for family, comps in table.items():
        parts.append(f"### {family}\n\n{ALL_FAMILIES[family].description}.\n")
        for c in comps:
            parts.append(f"#### `{c['kind']}`\n\n{c['doc']} (`{c['class']}`)\n")
            if c["params"]:
                rows = ["| parameter | type | default | meaning |", "|---|---|---|---|"]
                rows += [
                    f"| `{p['name']}` | `{_cell(p['type'])}` | `{_cell(repr(p['default']))}` | {_cell(p['description'])} |"
                    for p in c["params"]
                ]
                parts.append("\n".join(rows) + "\n")
            else:
                parts.append("No parameters.\n")
    return "\n".join(parts)


def cli() -> str:
    import typer

    from usvlab.cli import app

    group: Any = typer.main.get_command(app)
    ctx = typer.Context(group, info_name="usvlab")
    parts = []
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        sub = typer.Context(cmd, info_name=name, parent=ctx)
        usage = " ".join(cmd.collect_usage_pieces(sub))
        parts.append(f"### `usvlab {name}`\n\n{_cell(cmd.help or '')}\n\n```\nusvlab {name} {usage}\n```\n")
        rows = ["| option | meaning | default |", "|---|---|---|"]
        for p in cmd.get_params(sub):
            if p.param_type_name == "argument":
                rows.append(f"| `{(p.name or '').upper()}` (argument) | {_cell(getattr(p, 'help', '') or '')} | |")
            elif p.param_type_name == "option" and p.name != "help":
                flags = ", ".join(f"`{o}`" for o in [*p.opts, *p.secondary_opts])
                default = "" if p.default in (None, False, ()) or (p.is_flag and not p.default) else f"`{p.default}`"
                rows.append(f"| {flags} | {_cell(p.help or '')} | {default} |")
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)


GENERATORS = {"scenario-schema": scenario_schema, "families": families, "components": components, "cli": cli}


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace every marker by its generated section."""

    def replace(m: re.Match[str]) -> str:
        return GENERATORS[m.group(1)]()

    return MARKER.sub(replace, markdown)

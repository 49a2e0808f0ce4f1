"""The documentation's reference sections, generated from the code and committed with the pages.

Every page under ``docs/`` reads completely as plain Markdown (on the repository's web page too):
what describes code (the scenario schema, the component families and parameters, the command
line, the Python API, the example plugin's files) is generated from it into the pages, between
two markers::

    <!-- generated: NAME (do not edit: regenerate with `make docs-reference`, ...) -->

    ...the generated text...

    <!-- end generated -->

``python -m usvlab.app.docgen`` (``make docs-reference``) rewrites every such section and the pages
under ``docs/reference/``; ``python -m usvlab.app.docgen --check`` writes nothing and exits with 1,
naming each stale page.  ``tests/test_docs.py`` runs the check, and the MkDocs hook
``docs/hooks.py`` makes the strict build fail on a stale page.  A bare ``<!-- usvlab:NAME -->``
line is expanded into a section on the next run.

Sections (``NAME``):

``scenario-schema``
    One table per pydantic model of the scenario file (:mod:`usvlab.sim.config`).
``families``
    The component families of :mod:`usvlab.contract.families`.
``components``
    Every built-in component with its parameters (from each ``Params`` model).
``cli``
    Every command of the command line with its arguments and options.
``api:MODULE``
    The public members of ``MODULE`` with their signatures and docstrings (headings from level 3).
``api-page:MODULE``
    The same as a page of its own (``docs/reference/MODULE.md``, see :data:`REFERENCE_PAGES`).
``file:PATH``
    The file ``PATH`` (relative to the repository) as a fenced code block.

Only the built-in components are described (``USVLAB_PLUGINS`` and ``USVLAB_BLOCK_PLUGINS`` are
ignored while generating), so the text does not depend on what else is installed.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import re
import sys
import textwrap
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: The command that regenerates every section (a Makefile target running :func:`main`).
COMMAND = "make docs-reference"
#: The same without make.
MODULE_COMMAND = "python -m usvlab.app.docgen"
#: The pages of the Python API reference: path under ``docs/`` -> (module, title).
REFERENCE_PAGES: dict[str, tuple[str, str]] = {
    "reference/usvlab.app.api.md": ("usvlab.app.api", "Running scenarios"),
    "reference/usvlab.contract.components.md": ("usvlab.contract.components", "The contract of the components"),
    "reference/usvlab.sim.vessel.md": ("usvlab.sim.vessel", "The closed-loop vessel"),
    "reference/usvlab.contract.families.md": ("usvlab.contract.families", "The component families"),
    "reference/usvlab.contract.rollout.md": ("usvlab.contract.rollout", "Closed-loop rollouts"),
    "reference/usvlab.contract.cpa.md": ("usvlab.contract.cpa", "Closest point of approach"),
    "reference/usvlab.contract.kinematics.md": ("usvlab.contract.kinematics", "Frames and angles"),
    "reference/usvlab.study.batch.md": ("usvlab.study.batch", "The batch engine"),
    "reference/usvlab.study.store.md": ("usvlab.study.store", "The result store"),
    "reference/usvlab.study.suite.md": ("usvlab.study.suite", "Suites and manifests"),
    "reference/usvlab.study.report.md": ("usvlab.study.report", "Reports"),
    "reference/usvlab.contract.extensions.md": ("usvlab.contract.extensions", "Metrics, generators and executors"),
    "reference/usvlab.contract.environment.md": ("usvlab.contract.environment", "Disturbances and static obstacles"),
    "reference/usvlab.contract.learning.md": ("usvlab.contract.learning", "The rewards of the learning environments"),
    "reference/usvlab.contract.sensing.md": ("usvlab.contract.sensing", "Sensors and trackers"),
    "reference/usvlab.contract.geo.md": ("usvlab.contract.geo", "Geographic positions and the local NED frame"),
    "reference/usvlab.app.gym.md": ("usvlab.app.gym", "The Gymnasium environment"),
    "reference/usvlab.app.gym_vector.md": ("usvlab.app.gym_vector", "The native vector environment"),
    "reference/usvlab.app.marl.md": ("usvlab.app.marl", "The PettingZoo environment"),
}
#: Sections a page must hold (a deleted marker would otherwise drop its text silently).
REQUIRED_SECTIONS: dict[str, tuple[str, ...]] = {
    "scenarios.md": ("scenario-schema",),
    "components.md": ("components",),
    "cli.md": ("cli",),
    "concepts.md": ("families", "api:usvlab.contract.hookspecs"),
    "plugin-guide.md": (
        "file:docs/examples/usvlab-giveway/pyproject.toml",
        "file:docs/examples/usvlab-giveway/usvlab_giveway/__init__.py",
    ),
}

END = "<!-- end generated -->"
_SECTION = re.compile(r"<!-- generated: (?P<name>\S+)[^\n]*?-->\n(?P<body>.*?)" + re.escape(END), re.S)
_LEGACY = re.compile(r"^<!-- usvlab:(?P<name>\S+) -->$", re.M)
_ENV = ("USVLAB_PLUGINS", "USVLAB_BLOCK_PLUGINS")


def begin_marker(name: str) -> str:
    """The line that opens the generated section ``name``."""
    return f"<!-- generated: {name} (do not edit: regenerate with `{COMMAND}`, or `{MODULE_COMMAND}`) -->"


def section(name: str, body: str) -> str:
    """The generated section ``name`` with its markers."""
    return f"{begin_marker(name)}\n\n{body.strip()}\n\n{END}"


class DocgenError(Exception):
    """A marker names no generator, or a page cannot be generated."""


# --------------------------------------------------------------------------- Markdown helpers
_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|exc|obj|const|func):`!?~?([^`]+)`")
_CODE = re.compile(r"(`+)(.+?)\1", re.S)
_LIST_ITEM = re.compile(r"^\s*(?:[*+-]|\d+\.) ")


def _escape(text: str) -> str:
    """``<`` outside code spans as ``&lt;`` (Markdown would take ``<name>`` for an HTML tag)."""
    out, last = [], 0
    for m in _CODE.finditer(text):
        out.append(text[last : m.start()].replace("<", "&lt;"))
        out.append(m.group(0))
        last = m.end()
    out.append(text[last:].replace("<", "&lt;"))
    return "".join(out)


def _cell(text: Any) -> str:
    """Text for one table cell: one line, ``|`` escaped."""
    return _escape(" ".join(str(text).split())).replace("|", "\\|")


def _code_cell(text: Any) -> str:
    """Code for one table cell."""
    return "`" + " ".join(str(text).split()).replace("|", "\\|") + "`"


def _fence(text: str, lang: str = "") -> str:
    ticks = "`" * max(3, 1 + max((len(m) for m in re.findall(r"`+", text)), default=0))
    return f"{ticks}{lang}\n{text.rstrip()}\n{ticks}"


def _markdown(doc: str) -> str:
    """A docstring's text as Markdown: Sphinx roles as code, ``::`` literal blocks fenced."""
    doc = _ROLE.sub(lambda m: f"`{m.group(1).lstrip('~')}`", doc)
    lines = doc.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.rstrip().endswith("::") and not line.strip().startswith("`"):
            out.append(_escape(line.rstrip()[:-1]))
            j = i + 1
            while j < len(lines) and not lines[j].strip():
                j += 1
            block = []
            while j < len(lines) and (not lines[j].strip() or lines[j].startswith((" ", "\t"))):
                block.append(lines[j])
                j += 1
            code = textwrap.dedent("\n".join(block)).strip("\n")
            out += ["", _fence(code, "python" if _is_python(code) else "text"), ""]
            i = j
            continue
        if _LIST_ITEM.match(line) and out and out[-1].strip() and not (_LIST_ITEM.match(out[-1]) or out[-1][:1].isspace()):
            out.append("")  # Python-Markdown starts a list only after a blank line
        out.append(_escape(line))
        i += 1
    return "\n".join(out).strip()


def _code(text: Any) -> str:
    """``text`` as a code span, unless it holds code spans of its own (a docstring's type)."""
    text = " ".join(str(text).split())
    return _escape(text) if "`" in text else f"`{text}`"


def _is_python(code: str) -> bool:
    import ast

    try:
        tree = ast.parse(code)
    except SyntaxError:
        return False
    return any(isinstance(n, ast.FunctionDef | ast.ClassDef | ast.Import | ast.ImportFrom | ast.Assign) for n in tree.body)


def _item(head: str, description: str) -> str:
    """A list item whose description may span lines and paragraphs (indented by four spaces)."""
    text = _markdown(description)
    if not text:
        return f"- {head}"
    first, *rest = text.splitlines()
    return "\n".join([f"- {head}: {first}", *[f"    {r}" if r.strip() else "" for r in rest]])


# --------------------------------------------------------------------------- scenario schema, families, components
def _type_name(annotation: Any) -> str:
    name = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    return re.sub(r"\b(?:typing|pathlib|collections\.abc|usvlab(?:\.[a-z_]+)*)\.(?=[A-Za-z_])", "", name)


def model_table(model: Any) -> str:
    """The fields of a pydantic model: name, type, default, meaning."""
    from pydantic_core import PydanticUndefined

    rows = ["| field | type | default | meaning |", "|---|---|---|---|"]
    for name, f in model.model_fields.items():
        if f.default is not PydanticUndefined:
            default = _code_cell(repr(f.default))
        elif f.default_factory is not None:
            nested = hasattr(f.annotation, "model_fields")
            default = "see below" if nested else _code_cell(repr(f.get_default(call_default_factory=True)))
        else:
            default = "required"
        rows.append(f"| `{name}` | {_code_cell(_type_name(f.annotation))} | {default} | {_cell(f.description or '')} |")
    return "\n".join(rows)


def _nested_models(annotation: Any) -> list[Any]:
    from typing import get_args

    from pydantic import BaseModel

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in get_args(annotation) for m in _nested_models(a)]


def scenario_schema() -> str:
    """One table per model of the scenario file: the known ones in reading order, then any other nested one."""
    from usvlab.sim.config import ComponentSpec, ComponentsSpec, EngineSpec, EvaluationSpec, ObstacleSpec, OwnShipSpec, Scenario

    titled: list[tuple[str, Any]] = [
        ("Scenario (the top level)", Scenario),
        ("own_ship", OwnShipSpec),
        ("obstacles[]", ObstacleSpec),
        ("components", ComponentsSpec),
        ("components.&lt;family&gt;", ComponentSpec),
        ("engine", EngineSpec),
        ("evaluation", EvaluationSpec),
    ]
    seen = {m for _, m in titled}
    queue: list[tuple[str, Any]] = [("", Scenario)]
    while queue:  # models added to the format later get a table too, titled by their first path
        path, model = queue.pop(0)
        for fname, f in model.model_fields.items():
            for sub in _nested_models(f.annotation):
                sub_path = f"{path}.{fname}" if path else fname
                queue.append((sub_path, sub))
                if sub not in seen:
                    seen.add(sub)
                    titled.append((sub_path, sub))
    parts = []
    for title, model in titled:
        doc = (model.__doc__ or "").strip().splitlines()
        parts.append(f"### {title}\n\n{_escape(doc[0]) if doc else ''}\n\n{model_table(model)}")
    return "\n\n".join(parts)


def families() -> str:
    """The component families: base class, hook, default, purpose."""
    from usvlab.contract.families import ALL_FAMILIES

    rows = ["| family | base class | registration hook | default | what it does |", "|---|---|---|---|---|"]
    for f in ALL_FAMILIES.values():
        rows.append(f"| `{f.name}` | `usvlab.{f.base.__name__}` | `{f.hook_name}` | `{f.default}` | {_cell(f.description)} |")
    return "\n".join(rows)


@contextlib.contextmanager
def _builtins_only() -> Iterator[None]:
    saved = {k: os.environ.pop(k) for k in _ENV if k in os.environ}
    try:
        yield
    finally:
        os.environ.update(saved)


def components() -> str:
    """Every built-in component by family, with its parameters."""
    from usvlab.contract.families import ALL_FAMILIES
    from usvlab.sim.reference import component_table
    from usvlab.sim.registry import BUILTIN_DISTRIBUTION, make_registry

    with _builtins_only():
        registry = make_registry(autoload=False, _quiet=True)
    parts = []
    for family, comps in component_table(registry).items():
        what = ALL_FAMILIES[family].description
        parts.append(f"### {family}\n\n{_escape(what[:1].upper() + what[1:])}.")
        for c in comps:
            if c["package"] != BUILTIN_DISTRIBUTION:
                continue
            parts.append(f"#### `{c['kind']}`\n\n{_markdown(c['doc'])} (`{c['class']}`)")
            if c["params"]:
                rows = ["| parameter | type | default | meaning |", "|---|---|---|---|"]
                rows += [
                    f"| `{p['name']}` | {_code_cell(p['type'])} | {_code_cell(repr(p['default']))} | {_cell(p['description'])} |"
                    for p in c["params"]
                ]
                parts.append("\n".join(rows))
            else:
                parts.append("No parameters.")
    return "\n\n".join(parts)


# --------------------------------------------------------------------------- command line
def _value(p: Any) -> str:
    """What an argument or option takes, from its annotation and range (typer) or its click type."""
    import enum
    from typing import Literal, get_args, get_origin

    ann = getattr(getattr(p, "type_descriptor", None), "annotation", None)
    if ann is None:
        return str(getattr(getattr(p, "type", None), "name", "text"))
    if get_origin(ann) in (list, tuple, set) and get_args(ann):
        ann = get_args(ann)[0]
    if get_origin(ann) is Literal:
        return " \\| ".join(f"`{a}`" for a in get_args(ann))
    if isinstance(ann, type) and issubclass(ann, enum.Enum):
        return " \\| ".join(f"`{m.value}`" for m in ann)
    names = {int: "integer", float: "number", str: "text", bool: "boolean", Path: "path"}
    base = names.get(ann, getattr(ann, "__name__", str(ann)))
    lo, hi = getattr(p, "min", None), getattr(p, "max", None)
    if lo is not None and hi is not None:
        return f"{base} {lo}..{hi}"
    if lo is not None or hi is not None:
        return f"{base} >= {lo}" if lo is not None else f"{base} <= {hi}"
    return base


def _paragraphs(text: str) -> str:
    paras = [" ".join(p.split()) for p in re.split(r"\n\s*\n", text.replace("\b", "")) if p.strip()]
    return "\n\n".join(_escape(p) for p in paras)


def _command(path: str, cmd: Any, ctx: Any) -> list[str]:
    parts = [f"### `{path}`", _paragraphs(cmd.help or "")]
    if hasattr(cmd, "list_commands"):  # a group of subcommands
        for name in cmd.list_commands(ctx):
            sub = cmd.get_command(ctx, name)
            if sub is not None and not sub.hidden:
                parts += _command(f"{path} {name}", sub, type(ctx)(sub, info_name=name, parent=ctx))
        return parts
    params = [p for p in cmd.get_params(ctx) if p.name != "help" and not getattr(p, "hidden", False)]
    usage = [path, "[OPTIONS]"] if any(p.param_type_name == "option" for p in params) else [path]
    for p in params:
        if p.param_type_name == "argument":
            word = (p.name or "").upper() + ("..." if p.nargs == -1 else "")
            usage.append(word if p.required else f"[{word}]")
    parts.append(_fence(" ".join(usage)))
    rows = ["| argument or option | value | default | meaning |", "|---|---|---|---|"]
    for p in params:
        if p.param_type_name == "argument":
            name = f"`{(p.name or '').upper()}`"
            default = "required" if p.required else ""
            value = _value(p) + (", one or more" if p.nargs == -1 and p.required else ", any number" if p.nargs == -1 else "")
        else:
            name = ", ".join(f"`{o}`" for o in [*p.opts, *p.secondary_opts])
            if p.is_flag:
                value = ""
                if p.secondary_opts:
                    default = f"`{p.opts[0] if p.default else p.secondary_opts[0]}`"
                else:
                    default = "set" if p.default else ""
            else:
                value = _value(p) + (", repeatable" if p.multiple else "")
                if p.required:
                    default = "required"
                elif p.default is None or p.default == () or callable(p.default):
                    default = ""
                else:
                    default = _code_cell(p.default)
        rows.append(f"| {name} | {value} | {default} | {_cell(getattr(p, 'help', '') or '')} |")
    if len(rows) > 2:
        parts.append("\n".join(rows))
    return parts


def cli() -> str:
    """Every command of ``usvlab`` with its usage, arguments and options."""
    import typer

    from usvlab.app.cli import app

    group: Any = typer.main.get_command(app)
    ctx = typer.Context(group, info_name="usvlab")
    parts: list[str] = []
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        if cmd is not None and not cmd.hidden:
            parts += _command(f"usvlab {name}", cmd, typer.Context(cmd, info_name=name, parent=ctx))
    return "\n\n".join(p for p in parts if p)


# --------------------------------------------------------------------------- Python API (griffe)
@dataclass
class _Api:
    """The package as griffe reads it from the source, loaded once per generation."""

    root: Path
    _package: Any = field(default=None, init=False)

    def obj(self, path: str) -> Any:
        if self._package is None:
            import griffe

            logging.getLogger("griffe").setLevel(logging.ERROR)
            self._package = griffe.load("usvlab", search_paths=[str(self.root)], docstring_parser="numpy")
        return self._package[path.removeprefix("usvlab.")] if path != "usvlab" else self._package


def _signature(fn: Any, name: str, *, method: bool) -> str:
    params = list(fn.parameters)
    if method and params and params[0].name in ("self", "cls") and "staticmethod" not in fn.labels:
        params = params[1:]
    words: list[str] = []
    star = False
    for i, p in enumerate(params):
        kind = p.kind.value
        if kind == "keyword-only" and not star:
            words.append("*")
            star = True
        text = p.name
        if kind == "variadic positional":
            text, star = f"*{p.name}", True
        elif kind == "variadic keyword":
            text = f"**{p.name}"
        if p.annotation is not None:
            text += f": {p.annotation}"
        if p.default is not None:
            text += f" = {p.default}" if p.annotation is not None else f"={p.default}"
        words.append(text)
        nxt = params[i + 1].kind.value if i + 1 < len(params) else None
        if kind == "positional-only" and nxt != "positional-only":
            words.append("/")
    ret = f" -> {fn.returns}" if fn.returns is not None else ""
    one = f"{name}({', '.join(words)}){ret}"
    if len(one) <= 100:
        return one
    return f"{name}(\n" + "".join(f"    {w},\n" for w in words) + f"){ret}"


def _docstring(obj: Any) -> str:
    """The parsed numpy docstring as Markdown: text, then titled lists."""
    if not obj.docstring:
        return ""
    out = []
    for s in obj.docstring.parsed:
        kind = s.kind.value
        if kind == "text":
            out.append(_markdown(s.value))
        elif kind in ("parameters", "other parameters", "attributes"):
            title = {"parameters": "Parameters", "other parameters": "Other parameters", "attributes": "Attributes"}[kind]
            items: list[str] = []
            groups: list[list[Any]] = []
            for p in s.value:  # "a, b, c" in a docstring: one item per name, one line for all
                if groups and (groups[-1][0].description, str(groups[-1][0].annotation)) == (p.description, str(p.annotation)):
                    groups[-1].append(p)
                else:
                    groups.append([p])
            for g in groups:
                names = ", ".join(f"`{p.name}`" for p in g)
                details = [_code(g[0].annotation)] if g[0].annotation is not None else []
                default = getattr(g[-1], "default", None)
                if default is not None:
                    details.append(f"default `{default}`")
                items.append(_item(names + (f" ({', '.join(details)})" if details else ""), g[0].description or ""))
            out.append(f"**{title}**\n\n" + "\n".join(items))
        elif kind in ("returns", "yields", "receives"):
            items = []
            for r in s.value:
                head = " ".join(x for x in (f"`{r.name}`" if r.name else "", _code(r.annotation) if r.annotation else "") if x)
                items.append(_item(head or "value", r.description or ""))
            out.append(f"**{kind.capitalize()}**\n\n" + "\n".join(items))
        elif kind in ("raises", "warns"):
            items = [_item(_code(r.annotation), r.description or "") for r in s.value]
            out.append(f"**{kind.capitalize()}**\n\n" + "\n".join(items))
        elif kind == "admonition":
            out.append(f"**{s.title or s.value.annotation}**\n\n{_markdown(s.value.description)}")
        elif kind == "examples":
            blocks = [_fence(text, "pycon") if sub.value == "examples" else _markdown(text) for sub, text in s.value]
            out.append("**Examples**\n\n" + "\n\n".join(blocks))
        else:  # a section kind griffe adds later: its text as it is
            out.append(_markdown(str(s.value)))
    return "\n\n".join(x for x in out if x)


def _public(parent: Any) -> list[Any]:
    exports = getattr(parent, "exports", None) if parent.is_module else None
    chosen = []
    for name, m in parent.members.items():
        if name.startswith("_") or m.is_alias:
            continue
        if exports is not None and parent.is_module and name not in exports:
            continue
        if not m.has_docstrings:
            continue
        chosen.append(m)
    return sorted(chosen, key=lambda m: m.lineno or 0)


def _pydantic_fields(obj: Any) -> str:
    """The field table of a pydantic model (griffe reads no ``Field(description=...)``)."""
    try:
        cls = getattr(importlib.import_module(obj.module.path), obj.name)
    except (ImportError, AttributeError):
        return ""
    from pydantic import BaseModel

    if isinstance(cls, type) and issubclass(cls, BaseModel) and cls.model_fields:
        return "**Fields**\n\n" + model_table(cls)
    return ""


def _member(obj: Any, level: int, prefix: str) -> list[str]:
    h = "#" * min(level, 6)
    qual = f"{prefix}{obj.name}"
    labels = sorted(obj.labels - {"instance-attribute", "class-attribute", "module-attribute"})
    label_line = f"*{', '.join(labels)}*" if labels else ""
    parts = [f"{h} `{qual}`"]
    if obj.is_class:
        bases = ", ".join(str(b) for b in obj.bases)
        parts += [label_line, _fence(f"class {obj.name}({bases})" if bases else f"class {obj.name}", "python")]
        parts += [_docstring(obj), _pydantic_fields(obj)]
        for m in _public(obj):
            parts += _member(m, level + 1, f"{qual}.")
    elif obj.is_function and "property" not in obj.labels:
        parts += [label_line, _fence(_signature(obj, obj.name, method=obj.parent.is_class), "python"), _docstring(obj)]
    else:  # an attribute or a property
        ann = obj.returns if obj.is_function else obj.annotation
        text = obj.name + (f": {ann}" if ann is not None else "")
        value = getattr(obj, "value", None)
        if value is not None and len(str(value)) <= 80 and obj.is_attribute:
            text += f" = {value}"
        parts += [label_line, _fence(text, "python"), _docstring(obj)]
    return [p for p in parts if p]


def _module(api: _Api, module: str, level: int) -> str:
    mod = api.obj(module)
    parts = [_docstring(mod)]
    exports = getattr(mod, "exports", None) or []
    again = [n for n in exports if n in mod.members and mod.members[n].is_alias]
    if again:
        where = sorted({mod.members[n].target_path.rsplit(".", 1)[0] for n in again})
        parts.append(
            "Also exported here: "
            + ", ".join(f"`{n}`" for n in again)
            + f" (documented with {', '.join(f'`{w}`' for w in where)})."
        )
    for m in _public(mod):
        parts += _member(m, level, "")
    return "\n\n".join(p for p in parts if p)


# --------------------------------------------------------------------------- pages
_LANGUAGES = {".py": "python", ".toml": "toml", ".yaml": "yaml", ".yml": "yaml", ".json": "json", ".sh": "sh", ".md": "markdown"}


@dataclass
class Generator:
    """Generates the sections of the pages of one repository (``root`` holds ``mkdocs.yml`` and ``docs/``).

    ``pages`` are the whole generated pages (default :data:`REFERENCE_PAGES`), ``required`` the
    sections pages must hold (default :data:`REQUIRED_SECTIONS`).
    """

    root: Path
    pages: Mapping[str, tuple[str, str]] = field(default_factory=lambda: dict(REFERENCE_PAGES))
    required: Mapping[str, tuple[str, ...]] = field(default_factory=lambda: dict(REQUIRED_SECTIONS))
    _cache: dict[str, str] = field(default_factory=dict, init=False)

    def __post_init__(self) -> None:
        self.root = Path(self.root).resolve()
        self._api = _Api(Path(__file__).resolve().parent.parent)

    @property
    def docs(self) -> Path:
        return self.root / "docs"

    def generate(self, name: str) -> str:
        """The body of the section ``name``."""
        if name not in self._cache:
            self._cache[name] = self._generate(name)
        return self._cache[name]

    def _generate(self, name: str) -> str:
        kind, _, arg = name.partition(":")
        simple: dict[str, Callable[[], str]] = {
            "scenario-schema": scenario_schema,
            "families": families,
            "components": components,
            "cli": cli,
        }
        if kind in simple and not arg:
            return simple[kind]()
        if kind == "api" and arg:
            return _module(self._api, arg, 3)
        if kind == "api-page" and arg:
            title = next((t for m, t in self.pages.values() if m == arg), "")
            head = f"# `{arg}`" + (f": {title}" if title else "")
            return f"{head}\n\n{_module(self._api, arg, 2)}"
        if kind == "file" and arg:
            path = (self.root / arg).resolve()
            if not path.is_relative_to(self.root) or not path.is_file():
                raise DocgenError(f"section {name!r}: {arg} is not a file of the repository")
            return _fence(path.read_text(encoding="utf-8"), _LANGUAGES.get(path.suffix, "text"))
        raise DocgenError(
            f"unknown generated section {name!r}; known: scenario-schema, families, components, cli, "
            "api:MODULE, api-page:MODULE, file:PATH"
        )

    def render(self, text: str) -> str:
        """``text`` with every section (and every bare ``<!-- usvlab:NAME -->`` line) regenerated."""
        text = _LEGACY.sub(lambda m: section(m.group("name"), ""), text)
        return _SECTION.sub(lambda m: section(m.group("name"), self.generate(m.group("name"))), text)

    def expected(self) -> dict[Path, str | None]:
        """Every generated page as it should read (``None``: a generated page that should not exist)."""
        pages: dict[Path, str | None] = {}
        for path in sorted(self.docs.rglob("*.md")):
            if "examples" in path.relative_to(self.docs).parts:
                continue
            text = path.read_text(encoding="utf-8")
            if _SECTION.search(text) or _LEGACY.search(text):
                pages[path] = self.render(text)
        for rel, (module, _title) in self.pages.items():
            pages[self.docs / rel] = section(f"api-page:{module}", self.generate(f"api-page:{module}")) + "\n"
        listed = {self.docs / rel for rel in self.pages}
        for path in sorted((self.docs / "reference").glob("*.md")):
            if path not in listed and path.read_text(encoding="utf-8").startswith("<!-- generated: api-page:"):
                pages[path] = None
        return pages

    def problems(self) -> list[str]:
        """One line per stale, missing or superfluous page, naming it and the command that fixes it."""
        out = []
        for path, want in self.expected().items():
            rel = path.relative_to(self.root)
            have = path.read_text(encoding="utf-8") if path.is_file() else None
            if want is None:
                out.append(f"{rel}: a generated page no longer listed in usvlab.app.docgen.REFERENCE_PAGES; run `{COMMAND}`")
            elif have is None:
                out.append(f"{rel}: missing; run `{COMMAND}` (or `{MODULE_COMMAND}`)")
            elif have != want:
                found = [m.group("name") for m in _SECTION.finditer(have)] + [m.group("name") for m in _LEGACY.finditer(have)]
                stale = [n for n in found if section(n, self.generate(n)) not in have]
                what = ", ".join(stale) or "(markers)"
                out.append(f"{rel}: generated section(s) {what} stale; run `{COMMAND}` (or `{MODULE_COMMAND}`)")
        for page, names in self.required.items():
            path = self.docs / page
            text = path.read_text(encoding="utf-8") if path.is_file() else ""
            for n in names:
                if f"<!-- generated: {n} " not in text and f"<!-- usvlab:{n} -->" not in text:
                    out.append(f"docs/{page}: the generated section {n!r} is missing (add the line '<!-- usvlab:{n} -->')")
        return out

    def write(self) -> list[Path]:
        """Bring every generated page up to date; the pages changed."""
        changed = []
        for path, want in self.expected().items():
            if want is None:
                path.unlink()
                changed.append(path)
            elif not path.is_file() or path.read_text(encoding="utf-8") != want:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(want, encoding="utf-8")
                changed.append(path)
        return changed


def default_root() -> Path:
    """The repository whose docs are generated: the current folder if it has ``mkdocs.yml``, else this checkout's."""
    for candidate in (Path.cwd(), Path(__file__).resolve().parents[3]):
        if (candidate / "mkdocs.yml").is_file() and (candidate / "docs").is_dir():
            return candidate
    raise DocgenError("no mkdocs.yml with a docs/ folder here; run from the repository's root or pass --root")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m usvlab.app.docgen [--check] [--root DIR]``."""
    parser = argparse.ArgumentParser(prog=MODULE_COMMAND, description="Regenerate the reference sections of the documentation.")
    parser.add_argument("--check", action="store_true", help="write nothing; exit with 1 if a page is stale")
    parser.add_argument("--root", type=Path, default=None, help="the repository (default: the current folder or this checkout)")
    args = parser.parse_args(argv)
    try:
        gen = Generator(args.root or default_root())
        if args.check:
            problems = gen.problems()
            for p in problems:
                print(p, file=sys.stderr)
            if not problems:
                print("the generated documentation is up to date")
            return 1 if problems else 0
        changed = gen.write()
        problems = gen.problems()
    except DocgenError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path in changed:
        print(f"wrote {path.relative_to(gen.root)}")
    if not changed:
        print("the generated documentation is up to date")
    for p in problems:
        print(p, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

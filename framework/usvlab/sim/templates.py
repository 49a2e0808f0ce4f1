"""Scenario templates: the YAML files of the repository's ``scenarios/`` folder.

A template is named by its path below ``scenarios/`` without the suffix, e.g.
``paper/head_on``.  ``scenarios/montecarlo/`` holds Monte-Carlo batch specs and
``scenarios/ablation/`` the ablation's policies file: not scenarios, so not listed
(:func:`bundled_file` finds them).  Installed wheels carry the folder as package data; a source
checkout reads it in place.
"""

from __future__ import annotations

import difflib
from importlib import resources
from pathlib import Path

from ..contract.errors import UsvlabError

SUFFIXES = (".yaml", ".yml", ".toml")
NOT_SCENARIOS = ("montecarlo", "ablation")


def scenarios_root() -> Path:
    """The folder holding the bundled scenarios."""
    packaged = Path(str(resources.files("usvlab"))) / "scenarios"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[3] / "scenarios"


def list_templates() -> dict[str, Path]:
    """Template name -> file."""
    root = scenarios_root()
    if not root.is_dir():
        return {}
    return {
        p.relative_to(root).with_suffix("").as_posix(): p
        for p in sorted(root.rglob("*"))
        if p.suffix in SUFFIXES and p.is_file() and p.relative_to(root).parts[0] not in NOT_SCENARIOS
    }


def bundled_file(name: str) -> Path:
    """A bundled file that is not a template, by its path below ``scenarios/`` (e.g. ``ablation/variants.yaml``)."""
    path = scenarios_root() / name
    if not path.is_file():
        raise UsvlabError(f"no bundled file {name!r} in {scenarios_root()}")
    return path


def template_path(name: str) -> Path:
    """The file of template ``name``; an unknown name suggests close matches."""
    templates = list_templates()
    if name in templates:
        return templates[name]
    close = difflib.get_close_matches(name, list(templates), n=3, cutoff=0.4)
    hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    raise UsvlabError(f"unknown template {name!r}.{hint} Available: {', '.join(templates) or 'none'}.")

"""Named variants of the avoidance policies: what ``--avoidance`` lists in a batch or a comparison.

A variant is a label, a policy kind and parameters over the scenario's own::

    --avoidance pvo,vo                          # the kinds themselves (label = kind)
    --avoidance 'pvo,pvo_d30=pvo:{d_min: 30},vo'   # a labelled variant with parameters (YAML flow mapping)
    --avoidance variants.yaml                   # a policies file (below), alone or among other items

A policies file maps labels to a kind, or to ``{kind, params, description}``::

    pvo: pvo
    pvo_d30: {kind: pvo, params: {d_min: 30}}
    literal: {kind: vo, params: {decision: every_sample}}

For a scenario that names the same kind, the variant's parameters go over the scenario's own
parameters of that policy; for another kind, over that kind's defaults.  Labels are unique within
a list (``pvo,pvo`` is refused) and name the rows (column ``variant``) and the run folders; the
variant's hash (:attr:`Variant.hash`, of its kind and parameters) tells a store which
configuration a label stood for, so a label cannot silently change meaning between two
invocations of a batch.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..contract.errors import ConfigError, UsvlabError
from ..contract.names import safe_name
from ..sim.config import load_yaml, read_config_file, validation_problems
from ..sim.registry import Registry

#: File suffixes of a policies file among the ``--avoidance`` items.
POLICY_FILE_SUFFIXES = (".yaml", ".yml", ".toml")


@dataclass(frozen=True)
class Variant:
    """One avoidance variant: a label, a policy kind and the parameters given for it.

    Attributes
    ----------
    label
        The name of its rows and run folders (the kind itself when no label is given).
    kind
        The avoidance policy's kind.
    params
        Parameters over the scenario's own (or the kind's defaults); empty for a bare kind.
    description
        A title for tables (a policies file's ``description``); not part of :attr:`hash`.
    """

    label: str
    kind: str
    params: Mapping[str, Any] = field(default_factory=dict)
    description: str = field(default="", compare=False)

    @property
    def title(self) -> str:
        """The description given in a policies file, else the label (for tables)."""
        return self.description or self.label

    @property
    def hash(self) -> str:
        """SHA-256 (16 hex digits) of the kind and parameters: what the label stands for."""
        text = json.dumps({"kind": self.kind, "params": dict(self.params)}, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def describe(self) -> str:
        """``kind`` or ``kind:{params}`` as given."""
        return self.kind if not self.params else f"{self.kind}:{json.dumps(dict(self.params), sort_keys=True)}"

    def params_json(self) -> str:
        """The parameters as canonical JSON text (the rows' ``variant_params``)."""
        return json.dumps(dict(self.params), sort_keys=True, default=str)


class _FileEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: str = Field(description="the avoidance policy's kind")
    params: dict[str, Any] = Field(default_factory=dict, description="parameters over the scenario's own or the defaults")
    description: str = Field("", description="a title for tables")


def split_items(text: str) -> list[str]:
    """Split ``text`` at the commas outside braces, brackets and quotes (``a,b={x: 1, y: 2},c``)."""
    items, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "'\"":
            quote = ch
        elif ch in "{[":
            depth += 1
        elif ch in "}]":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return [s.strip() for s in items if s.strip()]


def _parse_item(item: str) -> Variant:
    label, sep, spec = item.partition("=")
    if not sep:
        spec, label = item, ""
    kind, colon, raw = spec.partition(":")
    kind, label = kind.strip(), label.strip()
    params: dict[str, Any] = {}
    if colon:
        try:
            loaded = load_yaml(raw)
        except Exception as exc:  # yaml errors carry their own message
            raise UsvlabError(f"--avoidance {item!r}: cannot read the parameters {raw.strip()!r}: {exc}") from None
        if not isinstance(loaded, dict):
            raise UsvlabError(f"--avoidance {item!r}: the parameters must be a mapping, e.g. {kind}:{{d_min: 30}}")
        params = loaded
        if not label:
            raise UsvlabError(f"--avoidance {item!r}: a variant with parameters needs a label: LABEL={spec.strip()}")
    return Variant(label or kind, kind, params)


def _from_file(path: Path) -> list[Variant]:
    data = read_config_file(path)
    out = []
    for label, entry in data.items():
        if isinstance(entry, str):
            out.append(Variant(str(label), entry))
            continue
        try:
            e = _FileEntry.model_validate(entry)
        except ValidationError as exc:
            raise ConfigError(str(path), validation_problems(exc, _FileEntry, prefix=(label,))) from None
        out.append(Variant(str(label), e.kind, e.params, e.description))
    if not out:
        raise UsvlabError(f"{path}: the policies file names no variant")
    return out


def parse_variants(items: str | Sequence[str | Variant], registry: Registry) -> list[Variant]:
    """The variants of ``--avoidance`` (a comma-separated text, or a list of items or :class:`Variant`).

    Raises
    ------
    UsvlabError
        For an unknown kind (suggesting close ones), a label used twice, a label that cannot
        name a folder, parameters the kind does not take (naming the variant and the field),
        or an empty list.
    """
    raw = split_items(items) if isinstance(items, str) else list(items)
    variants: list[Variant] = []
    for item in raw:
        if isinstance(item, Variant):
            variants.append(item)
        elif Path(item).suffix in POLICY_FILE_SUFFIXES and "=" not in item and ":" not in item.split("/")[-1]:
            variants.extend(_from_file(Path(item)))
        else:
            variants.append(_parse_item(item))
    if not variants:
        raise UsvlabError("at least one avoidance policy is needed")
    seen: dict[str, Variant] = {}
    for v in variants:
        try:
            safe_name(v.label, "a variant label")
        except ValueError as exc:
            raise UsvlabError(f"--avoidance: {exc}") from None
        if v.label in seen:
            raise UsvlabError(f"--avoidance: the label {v.label!r} is given twice; give each variant its own label")
        seen[v.label] = v
        cls = registry.get("avoidance", v.kind)  # an unknown kind suggests close ones
        if v.params:
            fields = cls.Params.model_fields
            unknown = sorted(set(v.params) - set(fields))
            if unknown:
                raise UsvlabError(
                    f"variant {v.label!r} ({v.kind}): unknown parameter(s) {', '.join(unknown)}; "
                    f"{v.kind} takes {', '.join(sorted(fields))}"
                )
    return variants

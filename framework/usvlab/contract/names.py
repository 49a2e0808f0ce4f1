"""Names that become file and folder names: checked once, the same way everywhere."""

from __future__ import annotations

#: Longest folder name a scenario name may become.
MAX_NAME_LENGTH = 100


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

"""Exceptions raised by usvlab.

Every error a user can cause derives from :class:`UsvlabError`; the CLI prints
its message without a traceback and exits non-zero.
"""

from __future__ import annotations


class UsvlabError(Exception):
    """Base class of all usvlab errors meant for the user."""


class ConfigError(UsvlabError):
    """A scenario or component configuration is invalid.

    Parameters
    ----------
    source
        The file the configuration came from (or ``"<dict>"`` / ``"--set"``).
    problems
        One ``(field, message)`` pair per problem; ``field`` is a dotted path
        such as ``components.guidance.params.lookahead``.
    """

    def __init__(self, source: str, problems: list[tuple[str, str]]):
        self.source = str(source)
        self.problems = list(problems)
        lines = [f"invalid configuration in {self.source}:"]
        lines += [f"  {field or '<root>'}: {msg}" for field, msg in self.problems]
        super().__init__("\n".join(lines))


class OutputError(UsvlabError):
    """An output could not be written (a full disk, a file size limit); what was written before is kept."""


class UnknownComponentError(UsvlabError):
    """A component name does not match any registered component of its family."""

    def __init__(self, family: str, name: str, known: list[str], suggestions: list[str]):
        self.family, self.name, self.known, self.suggestions = family, name, known, suggestions
        hint = f" Did you mean {' or '.join(repr(s) for s in suggestions)}?" if suggestions else ""
        super().__init__(f"unknown {family} component {name!r}.{hint} Registered: {', '.join(sorted(known)) or 'none'}.")


class SimulationError(UsvlabError):
    """A run had to stop: non-finite or diverging state, or a component failure.

    Attributes
    ----------
    time
        Simulated time (s) at which the problem was detected.
    component
        The component family (``plant``, ``controller``, ...) that produced it.
    """

    def __init__(self, message: str, *, time: float, component: str):
        self.time, self.component = float(time), component
        super().__init__(f"simulation stopped at t = {time:.2f} s in {component}: {message}")

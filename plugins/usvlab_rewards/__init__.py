"""Built-in rewards of the learning environments: ``path`` and ``colreg`` (the default).

``path`` scores following the route safely; ``colreg`` adds terms for what the COLREG compliance
metric (``usvlab_metrics.colregs``) scores after a run, taken step by step so an agent learns them.
Every term's weight is a parameter (0 switches it off); the terms of a step go into the
environment's ``info["reward_terms"]``.
"""

from __future__ import annotations

from collections.abc import Callable

from usvlab import hookimpl
from usvlab.contract.learning import Reward

from .colreg import ColregReward
from .path import PathReward

BUILTIN_REWARDS: tuple[type[Reward], ...] = (PathReward, ColregReward)


@hookimpl
def usvlab_register_rewards(register: Callable[[type[Reward]], None]) -> None:
    for cls in BUILTIN_REWARDS:
        register(cls)


__all__ = ["BUILTIN_REWARDS", "ColregReward", "PathReward"]

"""The multi-agent environment: every vessel of a scenario a PettingZoo agent (needs ``pip install 'usvlab[rl]'``).

A short name for :mod:`usvlab.app.marl`, PettingZoo style::

    import usvlab.marl
    env = usvlab.marl.parallel_env(scenario="paper/head_on")
    observations, infos = env.reset(seed=1)

See :class:`usvlab.app.marl.ParallelEncounterEnv` for the agents, their observation, action,
reward and termination.
"""

from __future__ import annotations

from .app.marl import ParallelEncounterEnv, parallel_env

__all__ = ["ParallelEncounterEnv", "parallel_env"]

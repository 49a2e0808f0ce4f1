"""What a learning environment scores: the reward family.

A :class:`Reward` turns one step of a learning environment into a number per episode.  It is
evaluated on **rows**: the ``n`` episodes a vector environment steps in lockstep (``n = 1`` for
``usvlab/Encounter-v0``; one row per agent in :func:`usvlab.marl.parallel_env`).  The environment
calls :meth:`Reward.start` with the rows whose episodes begin (all of them after a reset, the
finished ones as a vector environment resets them) and :meth:`Reward.terms` once per step with a
:class:`RewardStep` of every row; the reward of a row is the sum of its terms, and the terms go
into the step's ``info`` (``reward_terms``), so a learning curve can be taken apart.

A reward that remembers (an encounter classified once, as the COLREG compliance metric does)
keeps its memory in arrays with one entry per row, sized by :meth:`Reward.reset`.

Rewards are registered with the hook ``usvlab_register_rewards`` and chosen by the environment's
``reward=`` (kind) and ``reward_params=``; they are not part of a scenario.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from .components import Array, Component

__all__ = ["Reward", "RewardEpisode", "RewardStep"]


@dataclass(frozen=True)
class RewardEpisode:
    """What a reward may know of a row's episode when it starts.

    Attributes
    ----------
    route
        The own ship's route ``(k, 2)`` (m, NED).
    d_min
        The scenario's safety distance (m).
    dt
        The sampling period ``T`` (s).
    u_max
        The environment's speed scale (m/s).
    yaw_rate_scale
        The environment's yaw-rate scale (rad/s).
    """

    route: Array
    d_min: float
    dt: float
    u_max: float
    yaw_rate_scale: float


@dataclass(frozen=True)
class RewardStep:
    """One step of ``n`` rows, each with up to ``m`` obstacles (padded; see ``present``).

    The states are those reached at the end of the step (the next observation's); ``eta_before``
    and ``nu_before`` are those the step started from.

    Attributes
    ----------
    dt
        The sampling period ``T`` (s).
    eta, nu
        Own pose ``[x, y, psi]`` and body velocities ``[u, v, r]``, ``(n, 3)``.
    eta_before, nu_before
        The same at the start of the step, ``(n, 3)``.
    velocity
        Own velocity over ground (NED, m/s), ``(n, 2)``.
    progress
        Distance made good this step along the active leg's bearing over the route's length, ``(n,)``.
    cross_track
        Cross-track error to the active leg (m), ``(n,)``.
    obstacle_position, obstacle_velocity
        The obstacles' positions (m) and NED velocities (m/s), ``(n, m, 2)`` (0 where absent).
    present
        Which obstacle slots are occupied, ``(n, m)`` bool.
    contact
        Distance below which an obstacle touches the own hull (the sum of the half lengths, m), ``(n, m)``.
    d_min
        The safety distance (m), ``(n,)``.
    collided, grounded, goal
        The row's episode ended this step with a collision, on land, or at the goal, ``(n,)`` bool.
    """

    dt: float
    eta: Array
    nu: Array
    eta_before: Array
    nu_before: Array
    velocity: Array
    progress: Array
    cross_track: Array
    obstacle_position: Array
    obstacle_velocity: Array
    present: NDArray[np.bool_]
    contact: Array
    d_min: Array
    collided: NDArray[np.bool_]
    grounded: NDArray[np.bool_]
    goal: NDArray[np.bool_]

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.eta.shape[0])

    def distances(self) -> Array:
        """Distance (m) from the own ship to every obstacle slot, ``(n, m)`` (``inf`` where absent)."""
        rel = self.obstacle_position - self.eta[:, None, :2]
        d: Array = np.hypot(rel[..., 0], rel[..., 1])
        return np.where(self.present, d, np.inf)


class Reward(Component):
    """The reward of a learning environment: named terms per row (see the module docstring).

    Subclasses set ``kind`` and ``terms_of`` (each term's name with one line for the
    documentation) and implement :meth:`terms`; the weights are ``Params`` fields.  A stateful
    reward also overrides :meth:`reset` and :meth:`start`.
    """

    family: ClassVar[str] = "reward"
    #: ``{term: description}`` of what :meth:`terms` returns.
    terms_of: ClassVar[dict[str, str]] = {}

    def reset(self, n: int) -> None:
        """Size the reward's memory for ``n`` rows (called once, before the first :meth:`start`)."""
        self.n = int(n)
        self.episodes: list[RewardEpisode | None] = [None] * self.n

    def start(self, rows: Sequence[int], episodes: Sequence[RewardEpisode]) -> None:
        """The episodes of ``rows`` begin (their memory is cleared); ``episodes[i]`` is row ``rows[i]``'s."""
        for row, episode in zip(rows, episodes, strict=True):
            self.episodes[int(row)] = episode

    @abstractmethod
    def terms(self, step: RewardStep) -> dict[str, Array]:
        """Each term of :attr:`terms_of` for every row, ``(n,)`` floats, weights applied (the reward is their sum)."""

"""What every policy is: ``reset(env)`` then ``act(time_step, env) -> int`` (``Policy``), and its error."""
from __future__ import annotations

from typing import Protocol

import dm_env

from mjav.errors import MjavError


class PolicyError(MjavError, ValueError):
    """A policy name or checkpoint that cannot be used."""


class Policy(Protocol):
    """What ``record_episode`` and the evaluation loops drive."""

    name: str

    def reset(self, env) -> None:
        """Start of an episode (``env.reset()`` has been called)."""
        ...

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        """The action for the current observation."""
        ...

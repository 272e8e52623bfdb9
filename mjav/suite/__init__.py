"""The mjav task suite, in the style of ``dm_control.suite``.

    from mjav import suite
    env = suite.load("apartment", "pointgoal", task_kwargs={"scene": "apartment_0", "seed": 0})
    ts = env.reset()
    while not ts.last():
        ts = env.step(1)
    print(env.metrics())

Domains are the scene sources of :mod:`mjav.scenes.sources`: ``"apartment"`` (the procedural
Replica-like catalog) and ``"scan"`` (an imported mesh; ``task_kwargs["path"]``), and any source
registered there (``register_source(name, fn)``). ``ALL_TASKS`` lists the built-in domains' (domain,
task) pairs (the Gymnasium ids come from it); ``tasks_tagged`` reads the registry live; ``TAGS`` the
tag names.
"""
from __future__ import annotations

from typing import Any

import dm_env

from mjav.scenes.sources import get_source
from mjav.suite import navigation_tasks
from mjav.suite.navigation_tasks import DOMAINS, TASKS

ALL_TASKS: tuple[tuple[str, str], ...] = tuple((d, t) for d in DOMAINS for t in TASKS)
TAGS: tuple[str, ...] = tuple(TASKS.tags())


def tasks_tagged(*tags: str) -> tuple[tuple[str, str], ...]:
    """(domain, task) pairs whose task carries every tag."""
    names = TASKS.tagged(*tags)
    return tuple((d, t) for d in DOMAINS for t in names)


def load(domain_name: str, task_name: str, task_kwargs: dict[str, Any] | None = None,
         environment_kwargs: dict[str, Any] | None = None) -> dm_env.Environment:
    """Build the environment of ``task_name`` in ``domain_name``.

    Args:
      domain_name: a registered scene source: ``"apartment"``, ``"scan"`` or one of ``register_source``.
      task_name: one of ``TASKS`` (e.g. ``"pointgoal"``, ``"audiopointgoal_sparse"``).
      task_kwargs: scene, split, seed and the task's constants (see ``navigation_tasks``).
      environment_kwargs: options of the physics (e.g. ``controller``, ``build`` configs).
    """
    get_source(domain_name)  # SceneSourceError (a ValueError) listing the known domains
    if task_name not in TASKS:
        raise ValueError(f"unknown task {task_name!r}; available: {sorted(TASKS)}")
    return navigation_tasks.make(domain_name, task_name, dict(task_kwargs or {}), dict(environment_kwargs or {}))


__all__ = ["ALL_TASKS", "TAGS", "load", "tasks_tagged"]

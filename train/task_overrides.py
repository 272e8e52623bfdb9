"""Campaign-wide ``--set`` overrides over agents of different tasks: a task option reaches the agents whose
task takes it (``env.task_kwargs.depth_size`` skips the blind agent, which has no depth), and an option no
agent's task takes is refused up front (a typo would otherwise surface hours later, or never).
"""
from __future__ import annotations

from typing import Callable

from mjav.rl.config import ConfigError, parse_override
from mjav.suite.navigation_tasks import option_names


def task_option(override: str) -> str | None:
    """The option name of an ``env.task_kwargs.<name>=...`` override, else None (as ``build_config`` parses it)."""
    path, _ = parse_override(override)
    return path[2] if path[:2] == ["env", "task_kwargs"] and len(path) > 2 else None


def options_taken(overrides: list[str], agents: list[str], task_name: Callable[[str], str]) -> dict[str, set[str]]:
    """{agent: the task options its task takes} for ``agents`` (``task_name(agent)``: its suite task), or {} when
    no override is a task option; ConfigError naming every task option that none of them takes."""
    if not any(task_option(o) for o in overrides):
        return {}
    taken = {a: option_names(task_name(a)) for a in dict.fromkeys(agents)}
    unused = [o for o in overrides if task_option(o) and not any(task_option(o) in t for t in taken.values())]
    if unused:
        raise ConfigError(f"--set {', '.join(unused)}: no task of the agents {', '.join(taken)} takes "
                          f"{'that option' if len(unused) == 1 else 'those options'}")
    return taken


def for_task(overrides: list[str], takes: set[str]) -> list[str]:
    """``overrides`` without the task options outside ``takes`` (the order kept: a later override wins)."""
    return [o for o in overrides if task_option(o) in (None, *takes)]

"""Campaign-wide ``--set`` overrides over agents of different tasks: a task option reaches the agents whose
task takes it (``env.task_kwargs.depth_size`` skips the blind agent, which has no depth), and an option no
agent's task takes is refused up front (a typo would otherwise surface hours later, or never). The same for
the run-level keys only some agents take (``AGENT_KEYS``: ``depth_penalty_ramp`` reaches the scheduled agent,
not the always-on agent whose config the scripted baselines run on).
"""
from __future__ import annotations

from typing import Callable

from mjav.rl.config import ConfigError, parse_override, ramp_refusal
from mjav.suite.navigation_tasks import option_names

#: ``build(agent, overrides)``: the agent's config under the campaign's protocol and these overrides
Build = Callable[[str, list[str]], dict]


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


#: run-level config keys that only some agents take -> (why a config built without the key cannot take it, or
#: None; what to do when no agent of a campaign takes it)
AGENT_KEYS: dict[str, tuple[Callable[[dict], str | None], str]] = {
    "depth_penalty_ramp": (ramp_refusal, "run it with an agent that requests depth (--agents scheduled), or drop it"),
}


def agent_key(override: str) -> str | None:
    """The key of an override of one of ``AGENT_KEYS``, else None."""
    path, _ = parse_override(override)
    return path[0] if len(path) == 1 and path[0] in AGENT_KEYS else None


def without_agent_keys(overrides: list[str]) -> list[str]:
    """``overrides`` without those of ``AGENT_KEYS``, the order kept."""
    return [o for o in overrides if not agent_key(o)]


def for_agent(overrides: list[str], build: Callable[[list[str]], dict]) -> list[str]:
    """``overrides`` without the ``AGENT_KEYS`` ones that the agent cannot take (``build``: its config from
    overrides), the order kept."""
    keyed = [o for o in overrides if agent_key(o)]
    if not keyed:
        return overrides
    plain = build(without_agent_keys(overrides))
    refused = {o for o in keyed if AGENT_KEYS[agent_key(o)][0](plain) is not None}
    return [o for o in overrides if o not in refused]


def check_agent_keys(overrides: list[str], agents: tuple[str, ...], overrides_of: Callable[[str], list[str]],
                     build: Build) -> None:
    """ConfigError, before anything runs, for an ``AGENT_KEYS`` override that none of ``agents`` takes (every
    agent's reason named) or whose value the first agent that takes it refuses (``build`` validates it);
    ``overrides_of(agent)``: the overrides that reach the agent's task."""
    plain: dict[str, list[str]] = {}
    for override in overrides:
        key = agent_key(override)
        if key is None or parse_override(override)[1] is None:  # key=null: the default, which every agent takes
            continue
        refusal, fix = AGENT_KEYS[key]
        plain = plain or {a: without_agent_keys(overrides_of(a)) for a in agents}  # the same for every key
        reasons = {a: refusal(build(a, plain[a])) for a in agents}
        takers = [a for a, reason in reasons.items() if reason is None]
        if not takers:
            why = "; ".join(dict.fromkeys(reasons.values()))
            raise ConfigError(f"--set {override}: none of the agents {', '.join(agents)} takes it ({why}): {fix}")
        build(takers[0], plain[takers[0]] + [override])  # a malformed value fails here, naming the key


class CampaignOverrides:
    """A campaign's ``--set`` overrides as they reach each agent: task options to the agents whose task takes
    them, ``AGENT_KEYS`` to the agents that take them; one that reaches no agent is refused here, up front.

    ``agents``: the campaign's; ``also``: agents whose configs run beside them (the scripted baselines': a task
    option may be for them alone); ``build``: see ``Build``.
    """

    def __init__(self, overrides: list[str], agents: tuple[str, ...], also: tuple[str, ...], build: Build) -> None:
        self.overrides, self._build = list(overrides), build
        self._taken = options_taken(self.overrides, [*agents, *also], self.task_name)
        check_agent_keys(self.overrides, agents, self._for_task, build)

    def task_name(self, agent: str) -> str:
        """The agent's suite task under the overrides that are neither task options nor ``AGENT_KEYS``."""
        return self._build(agent, without_agent_keys(for_task(self.overrides, set())))["env"]["task"]

    def _for_task(self, agent: str) -> list[str]:
        """The overrides without the task options that the agent's task does not take."""
        if not self._taken:
            return self.overrides
        return for_task(self.overrides, self._taken.get(agent) or option_names(self.task_name(agent)))

    def reaching(self, agent: str, build: Callable[[list[str]], dict]) -> list[str]:
        """The overrides that reach ``agent`` (``build(overrides)``: its config, with what the campaign adds)."""
        return for_agent(self._for_task(agent), build)

"""Whether a run folder's weights were trained under the campaign's settings (``config_drift``)."""
from __future__ import annotations

from typing import Any

#: keys a run's config and the campaign's may differ in: the budget (each training segment sets it) and
#: settings of the machine that leave what is learned alone (a run may continue on another machine)
FREE_KEYS = frozenset({"frames", "runner.max_iterations", "device", "env.num_workers", "env.start_method",
                       "env.step_timeout", "threads.act", "threads.update", "runner.logger", "runner.log_interval",
                       "runner.save_interval"})


#: keys the campaign sets from another agent's results, which change between milestones: the constrained
#: agent's budget is the scheduled agent's depth energy at its newest test evaluation (2M, then 4M)
FOLLOWED_KEYS = ("constraint.budget_joules",)


def flat(cfg: Any, prefix: str = "") -> dict[str, Any]:
    """A nested config as ``{"a.b.c": value}``."""
    if not isinstance(cfg, dict):
        return {prefix: cfg}
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        out.update(flat(value, f"{prefix}{key}."))
    return {k.rstrip("."): v for k, v in out.items()}


def config_drift(recorded: dict, wanted: dict) -> list[str]:
    """``"key=recorded, where the campaign sets wanted"`` for every setting outside ``FREE_KEYS`` and
    ``FOLLOWED_KEYS`` that differs."""
    old, new = flat(recorded), flat(wanted)
    return [f"{key}={old.get(key)!r}, where the campaign sets {new.get(key)!r}"
            for key in sorted(old.keys() | new.keys())
            if key not in FREE_KEYS and key not in FOLLOWED_KEYS and old.get(key) != new.get(key)]

"""A tagged registry of task factories (the shape of dm_control's ``containers.TaggedTasks``).

A factory's signature is its option list: each parameter annotated with an option group
(:class:`mjav.options.OptionGroup`) is a group the task takes, its default (if any) the task's own
defaults for that group (e.g. ``gate: GateOptions = GateOptions(depth_period=5)``).
"""
from __future__ import annotations

import inspect
import typing
from typing import Callable

from mjav.options import OptionGroup


def option_groups(fn: Callable) -> dict[str, OptionGroup]:
    """Parameter name -> default instance of each option group ``fn`` takes, in signature order."""
    hints = typing.get_type_hints(fn)
    out = {}
    for name, param in inspect.signature(fn).parameters.items():
        cls = hints.get(name)
        if isinstance(cls, type) and issubclass(cls, OptionGroup):
            out[name] = param.default if isinstance(param.default, cls) else cls()
    return out


class TaggedTasks:
    """Maps task names to factory functions, each with a set of tags and its option groups."""

    def __init__(self) -> None:
        self._tasks: dict[str, Callable] = {}
        self._tags: dict[str, set[str]] = {}
        self._groups: dict[str, dict[str, OptionGroup]] = {}

    def add(self, *tags: str) -> Callable[[Callable], Callable]:
        """Decorator registering ``fn`` under its name with ``tags``."""

        def wrap(fn: Callable) -> Callable:
            self._tasks[fn.__name__] = fn
            self._groups[fn.__name__] = option_groups(fn)
            for tag in tags:
                self._tags.setdefault(tag, set()).add(fn.__name__)
            return fn

        return wrap

    def groups(self, name: str) -> dict[str, OptionGroup]:
        """The option groups task ``name`` takes: parameter name -> its default instance."""
        return dict(self._groups[name])

    def tagged(self, *tags: str) -> list[str]:
        """Names of the tasks that carry every one of ``tags``."""
        names = set(self._tasks)
        for tag in tags:
            names &= self._tags.get(tag, set())
        return sorted(names)

    def tags(self) -> list[str]:
        return sorted(self._tags)

    def __getitem__(self, name: str) -> Callable:
        return self._tasks[name]

    def __contains__(self, name: object) -> bool:
        return name in self._tasks

    def __iter__(self):
        return iter(self._tasks)

    def __len__(self) -> int:
        return len(self._tasks)

"""Typed option groups: small frozen dataclasses whose fields carry their own check.

A task's options come in groups (scene, episodes, reward, energy, a gate, and one group per sensor,
e.g. ``DepthOptions``). Each group is a frozen dataclass deriving from :class:`OptionGroup`; a field
declared with :func:`option` names its default, a predicate and the allowed values in words, and
``__post_init__`` checks every field, so ``DepthOptions(depth_size=0)`` refuses in one line naming the
option, its value and what is allowed (:class:`mjav.errors.TaskOptionError`).

:func:`split_options` turns the flat ``task_kwargs`` every config and checkpoint carries into one
instance per group of a task, refusing a key no group of that task takes with the task's own list.
Lives below the sensors and the suite (it imports only :mod:`mjav.errors`), so both declare groups.
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Callable, ClassVar, Mapping, Sequence

import numpy as np

from mjav.errors import TaskOptionError

Check = tuple[Callable[[Any], bool], "str | Callable[[], str]"]


@dataclasses.dataclass(frozen=True)
class OptionSpec:
    """One task option: its default, a predicate on values, and the allowed values in words."""

    name: str
    default: Any
    check: Callable[[Any], bool]
    allowed: str | Callable[[], str]
    group: str

    def allowed_text(self) -> str:
        """The allowed values in words (some are only known at run time, e.g. the shipped sounds)."""
        return self.allowed() if callable(self.allowed) else self.allowed


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
            and math.isfinite(float(v)))


def integer(lo: int, hi: int | None = None) -> Check:
    """An int in [lo, hi]."""
    return (lambda v: _is_int(v) and lo <= v and (hi is None or v <= hi),
            f"an integer >= {lo}" + (f" and <= {hi}" if hi is not None else ""))


def real(lo: float | None = None, hi: float | None = None, lo_open: bool = False) -> Check:
    """A finite number in (lo or [lo, hi]."""
    def ok(v: Any) -> bool:
        return _is_real(v) and (lo is None or (v > lo if lo_open else v >= lo)) and (hi is None or v <= hi)

    bounds = ([f"{'>' if lo_open else '>='} {lo}"] if lo is not None else []) + ([f"<= {hi}"] if hi is not None else [])
    return ok, "a finite number" + (" " + " and ".join(bounds) if bounds else "")


def choice(*values: Any) -> Check:
    """One of ``values``."""
    return (lambda v: isinstance(v, (str, type(None), bool)) and v in values,
            "one of " + ", ".join(repr(v) for v in values))


def optional(spec: Check) -> Check:
    """None or ``spec``."""
    return (lambda v: v is None or spec[0](v)), f"None or {spec[1]}"


def flag() -> Check:
    """True or False."""
    return (lambda v: isinstance(v, (bool, np.bool_))), "True or False"


def path_like(v: Any) -> bool:
    """A non-empty str or os.PathLike."""
    return isinstance(v, (str, os.PathLike)) and str(v) != ""


def option(default: Any, check: Check, allowed: str | Callable[[], str] | None = None) -> Any:
    """A dataclass field of an OptionGroup: ``default``, and ``check`` = (predicate, allowed in words)."""
    return dataclasses.field(default=default, metadata={"check": check[0],
                                                       "allowed": check[1] if allowed is None else allowed})


class OptionGroup:
    """Base of the option groups (frozen dataclasses): ``__post_init__`` checks every field.

    Subclasses set ``group`` (the name used in docs and in ``OptionSpec.group``) and may override
    :meth:`check_together` for checks across fields (e.g. ``max_geodesic > min_geodesic``).
    """

    group: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            # a default is allowed by construction: not re-checked (a sound's check lists the assets)
            if value is not f.default and "check" in f.metadata and not f.metadata["check"](value):
                allowed = f.metadata["allowed"]
                allowed = allowed() if callable(allowed) else allowed
                raise TaskOptionError(f"option {f.name}={value!r} is not allowed; it must be {allowed}")
        self.check_together()

    def check_together(self) -> None:
        """Checks across fields; raise TaskOptionError naming the options."""

    @classmethod
    def specs(cls) -> tuple[OptionSpec, ...]:
        """The group's fields as OptionSpecs (name, default, predicate, allowed, group)."""
        return tuple(OptionSpec(f.name, f.default, f.metadata["check"], f.metadata["allowed"], cls.group)
                     for f in dataclasses.fields(cls))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names this group takes."""
        return tuple(f.name for f in dataclasses.fields(cls))

    def as_kwargs(self) -> dict[str, Any]:
        """name -> value (shallow: a Scene or a list of them is passed as it is, not copied)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def split_options(task: str, groups: Mapping[str, OptionGroup], kw: Mapping[str, Any]) -> dict[str, OptionGroup]:
    """The flat ``kw`` split over ``groups`` (parameter name -> the task's default instance of a group).

    Returns parameter name -> the group with ``kw``'s values. A key no group takes, a bad value or a
    bad pair raises TaskOptionError (a ValueError and a TypeError) naming the task and its options.
    """
    owner = {name: param for param, default in groups.items() for name in type(default).names()}
    unknown = sorted(set(kw) - set(owner))
    if unknown:
        raise TaskOptionError(f"task {task!r}: unknown task_kwargs {unknown}; it takes {sorted(owner)}")
    out = {}
    for param, default in groups.items():
        given = {k: v for k, v in kw.items() if owner[k] == param}
        try:
            out[param] = dataclasses.replace(default, **given) if given else default
        except TaskOptionError as exc:
            raise TaskOptionError(f"task {task!r}: {exc}") from None
    return out


def merged(groups: Sequence[OptionGroup]) -> dict[str, Any]:
    """The groups' options as one flat dict (what ``task_options`` returns to the trainer)."""
    out: dict[str, Any] = {}
    for group in groups:
        out.update(group.as_kwargs())
    return out

"""Which callables a config's ``class_name`` entries may name.

rsl-rl imports and calls whatever ``"module:attr"`` a config names, so a crafted ``config.yaml`` in a run
folder could run any installed code (``this:s`` printed the Zen of Python). By default a name must
resolve to a callable defined in ``mjav``, ``train`` or ``rsl_rl``; ``allow_any_class=True`` (the
``--trust-config`` flag) lifts this for configs one trusts like a script.
"""
from __future__ import annotations

from typing import Any, Iterator

from mjav.errors import MjavError

TRUSTED_PACKAGES = ("mjav", "train", "rsl_rl")
#: Config keys rsl-rl resolves to callables.
CALLABLE_KEYS = ("class_name", "data_augmentation_func")
FLAG = "--trust-config (allow_any_class=True)"


def callable_entries(node: Any, prefix: str = "") -> Iterator[tuple[str, str]]:
    """``(dotted key, value)`` of every string ``class_name``-like entry in a nested config."""
    if isinstance(node, dict):
        for key, value in node.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            if key in CALLABLE_KEYS and isinstance(value, str):
                yield path, value
            else:
                yield from callable_entries(value, path)


def _root(name: str) -> str:
    return name.split(".", 1)[0]


def in_trusted_package(name: str) -> bool:
    """Whether resolving ``name`` imports only TRUSTED_PACKAGES' code: a ``"module:attr"`` or ``"module.attr"``
    of theirs, or a simple name (rsl-rl searches its own packages). Where the attribute leads is
    ``check_class_names``' concern."""
    if ":" not in name and "." not in name:
        return True
    return _root(name.split(":", 1)[0] if ":" in name else name) in TRUSTED_PACKAGES


def check_class_names(cfg: dict, allow_any_class: bool = False, error: type[Exception] = MjavError) -> None:
    """Raise ``error`` (one line: key, value, flag) for a name outside TRUSTED_PACKAGES or one that fails to resolve."""
    if allow_any_class:
        return  # trusted like a script: rsl-rl resolves the names when it builds the runner
    from rsl_rl.utils import resolve_callable

    for key, name in callable_entries(cfg):
        if not in_trusted_package(name):
            raise error(f"{key}={name!r} is outside {', '.join(TRUSTED_PACKAGES)}: a config may only name those "
                        f"packages' classes unless you trust it like a script and pass {FLAG}")
        try:
            obj = resolve_callable(name)
        except Exception as exc:  # noqa: BLE001 - ImportError, AttributeError, ValueError: say which entry
            raise error(f"{key}={name!r} cannot be resolved: {type(exc).__name__}: {exc}") from None
        # the attribute path may lead out of the package (e.g. 'mjav.cache:os.system'): check where it is defined
        where = getattr(obj, "__module__", None) or ""
        if (not callable(obj) or _root(where) not in TRUSTED_PACKAGES):
            raise error(f"{key}={name!r} resolves to {where or type(obj).__name__}.{getattr(obj, '__qualname__', '?')}, "
                        f"outside {', '.join(TRUSTED_PACKAGES)}; pass {FLAG} to allow it")

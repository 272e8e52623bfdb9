"""Exceptions with one-line messages a user can act on."""
from __future__ import annotations


class MjavError(Exception):
    """Base class of every error mjav raises on purpose."""


class SceneNotFoundError(MjavError, FileNotFoundError):
    """A scene name or folder that does not exist."""


class SceneFormatError(MjavError, ValueError):
    """A scene folder or mesh file that cannot be read (broken mesh, missing keys, NaN vertices)."""


class InvalidActionError(MjavError, ValueError):
    """An action outside the task's action spec (wrong type, out of range, NaN)."""


class CacheCorruptError(MjavError):
    """A cache file that failed its integrity check; callers rebuild it."""


class EpisodeError(MjavError, RuntimeError):
    """No valid episode can be sampled (e.g. a scene with too little navigable space)."""


class TaskOptionError(MjavError, ValueError, TypeError):
    """A task option of the wrong type, out of range, or unknown (raised before any scene work)."""


class ConfigError(MjavError, ValueError):
    """A training configuration that cannot work, with the key at fault named."""

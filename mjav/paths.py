"""Where mjav keeps its shipped assets and its user cache."""
from __future__ import annotations

import os
import re
from pathlib import Path

import platformdirs


def _assets_dir() -> Path:
    # a source checkout / editable install reads the repository's assets/; a wheel ships the same
    # folder inside the package as mjav/assets (see pyproject's package-dir)
    repo = Path(__file__).resolve().parent.parent / "assets"
    return repo if repo.is_dir() else Path(__file__).resolve().parent / "assets"


#: The shipped assets (sounds, energy profiles, HRTF, material table).
ASSETS_DIR = _assets_dir()


def cache_dir(*parts: str) -> Path:
    """The user cache folder (``$MJAV_CACHE`` or the platform cache dir), created on demand.

    Raises NotADirectoryError naming the variable when it (or the folder below it) is not a folder.
    """
    env = os.environ.get("MJAV_CACHE")
    root = Path(env or platformdirs.user_cache_dir("mjav"))
    where = f"MJAV_CACHE={env}" if env else f"the cache folder {root}"
    path = root.joinpath(*parts)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        blocker = next((p for p in [root, *root.parents][::-1] if p.exists() and not p.is_dir()), path)
        raise NotADirectoryError(f"{where}: {blocker} is a file, not a folder; point MJAV_CACHE at a folder "
                                 "(or unset it to use the platform cache)") from None
    return path


def keyed_cache_file(folder: str, name: str, key: str, suffix: str) -> Path:
    """``cache_dir(folder)/<name>-<key><suffix>``: a content key, prefixed by a readable name made
    safe for file systems (at most 60 characters of letters, digits and ``_.-``)."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", str(name))[:60]
    return cache_dir(folder) / f"{safe}-{key}{suffix}"


def asset(*parts: str) -> Path:
    """Path of a shipped asset; raises FileNotFoundError naming it when it is missing."""
    path = ASSETS_DIR.joinpath(*parts)
    if not path.exists():
        raise FileNotFoundError(f"mjav asset not found: {path} (is the repository's assets/ folder intact?)")
    return path

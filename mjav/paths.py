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
    """The user cache folder (``$MJAV_CACHE`` or the platform cache dir), created on demand."""
    root = Path(os.environ.get("MJAV_CACHE") or platformdirs.user_cache_dir("mjav"))
    path = root.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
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

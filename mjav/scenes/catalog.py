"""The 18 named scenes (Replica-flavoured names, procedural content) and their train/val/test split.

A catalog scene is generated on first use into ``cache_dir("scenes", GENERATOR_VERSION)/<name>/``
and read from there afterwards; a new generator version uses a new folder, so stale scenes are
never read. A build goes to a private temporary folder that is renamed into place, so processes
building the same scene at once each end with a complete folder.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Any, Iterable

from tqdm import tqdm

from mjav.cache import follow_umask, read_cache
from mjav.errors import CacheCorruptError, SceneNotFoundError
from mjav.paths import cache_dir
from mjav.scenes.generator import GENERATOR_VERSION, generate_apartment
from mjav.scenes.scene import Scene

log = logging.getLogger(__name__)

#: name -> (seed, generator options). Fixed forever for a given GENERATOR_VERSION.
CATALOG: dict[str, tuple[int, dict[str, Any]]] = {
    "apartment_0": (1000, {"n_rooms": 6}),
    "apartment_1": (1001, {"n_rooms": 7}),
    "apartment_2": (1002, {"n_rooms": 5}),
    **{f"frl_apartment_{i}": (2000 + i, {"n_rooms": 4 + i % 3}) for i in range(6)},
    **{f"office_{i}": (3000 + i, {"style": "office"}) for i in range(5)},
    **{f"room_{i}": (4000 + i, {"n_rooms": 3, "area": 42.0 + 5 * i}) for i in range(3)},
    "hotel_0": (5000, {"style": "hotel"}),
}

#: A fixed 12 / 3 / 3 split; every style appears in training, val and test hold unseen layouts.
SPLITS: dict[str, tuple[str, ...]] = {
    "train": ("apartment_0", "frl_apartment_0", "frl_apartment_1", "frl_apartment_2", "frl_apartment_4",
              "office_0", "office_1", "office_3", "room_0", "room_1", "room_2", "hotel_0"),
    "val": ("apartment_1", "frl_apartment_3", "office_2"),
    "test": ("apartment_2", "frl_apartment_5", "office_4"),
}
_SPLIT_OF = {name: split for split, names in SPLITS.items() for name in names}


def scene_names(split: str | None = None) -> list[str]:
    """Catalog names, all of them or those of one split ("train", "val", "test")."""
    if split is None:
        return list(CATALOG)
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; known: {', '.join(SPLITS)}")
    return list(SPLITS[split])


def scene_dir(name: str) -> Path:
    """The cache folder of a catalog scene (versioned by the generator)."""
    return cache_dir("scenes", GENERATOR_VERSION) / name


def _unknown(name_or_path: str | Path) -> SceneNotFoundError:
    return SceneNotFoundError(f"unknown scene {str(name_or_path)!r}: neither a scene folder nor a catalog name "
                              f"(available: {', '.join(CATALOG)})")


def _load_checked(folder: Path) -> Scene:
    """The scene in ``folder``; CacheCorruptError unless it matches its recorded digest and generator."""
    scene = Scene.load(folder)
    stored = json.loads((folder / "scene.json").read_text()).get("digest")
    if stored != scene.digest or scene.meta.get("generator_version") != GENERATOR_VERSION:
        raise CacheCorruptError(f"cached scene {folder} does not match its recorded digest")
    return scene


def _read_valid(folder: Path) -> Scene | None:
    """The scene cached in ``folder``, or None (with a warning) when it is absent, broken or from another build."""
    return read_cache(folder / "scene.json", lambda _: _load_checked(folder), what="cached scene file")


def _discard(folder: Path) -> None:
    """Move ``folder`` aside (one atomic rename, so readers never see it half-deleted) and delete it."""
    trash = folder.with_name(f".{folder.name}.trash-{uuid.uuid4().hex}")
    try:
        os.rename(folder, trash)
    except FileNotFoundError:
        return
    shutil.rmtree(trash, ignore_errors=True)


def _build(name: str, folder: Path) -> Scene:
    """Generate ``name`` into a private folder and rename it to ``folder`` (first complete one wins)."""
    seed, options = CATALOG[name]
    scene = dataclasses.replace(generate_apartment(seed, name=name, **options), split=_SPLIT_OF[name])
    tmp = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{name}.build-"))
    try:
        follow_umask(tmp, folder=True)  # mkdtemp makes it 0700: a shared cache needs the umask's mode
        scene.save(tmp)
        for _ in range(5):
            try:
                os.rename(tmp, folder)  # atomic; fails if the target exists and is not empty
                return scene
            except OSError:
                if _read_valid(folder) is not None:  # another process finished first: keep theirs
                    return scene
                _discard(folder)  # a broken folder is in the way: move it aside, then retry
        raise OSError(f"could not move the built scene {name!r} into {folder}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def load_catalog_scene(name: str) -> Scene:
    """A catalog scene, read from the cache or generated into it on first use."""
    if name not in CATALOG:
        raise _unknown(name)
    folder = scene_dir(name)
    scene = _read_valid(folder)
    if scene is None:
        if folder.exists():
            _discard(folder)  # broken or stale: out of the way before the new build lands
        log.info("building scene %s into %s", name, folder)
        scene = _build(name, folder)
    return scene


def load_scene(name_or_path: str | Path) -> Scene:
    """A scene by catalog name (built and cached on first use) or by the path of a scene folder."""
    if isinstance(name_or_path, str) and name_or_path in CATALOG:
        return load_catalog_scene(name_or_path)
    path = Path(name_or_path)
    if path.is_dir():
        return Scene.load(path)
    if path.is_file():
        raise SceneNotFoundError(f"{path} is a file, not a scene folder (import meshes with mjav.scenes.import_scan)")
    raise _unknown(name_or_path)


def build_scenes(names: Iterable[str] | None = None, force: bool = False) -> list[Path]:
    """Build (or, with ``force``, rebuild) catalog scenes into the cache with a progress bar."""
    names = list(CATALOG if names is None else names)
    for name in names:
        if name not in CATALOG:
            raise _unknown(name)
    folders = []
    for name in tqdm(names, desc="building scenes", unit="scene", disable=len(names) < 2):
        folder = scene_dir(name)
        if force:
            _discard(folder)
        load_catalog_scene(name)
        folders.append(folder)
    return folders

"""Scene sources: where each suite domain's scenes come from, in one registry.

As in dm_control's domain discovery, a domain of ``mjav.suite`` is a name in this registry, and a
new source of scenes is one call, touching no other file::

    from mjav.scenes.sources import folder_source, register_source
    register_source("exported", folder_source("/data/my_scenes"))     # every folder with a scene.json
    env = suite.load("exported", "pointgoal", {"scene": "flat_3"})

A source is a function of the task options (a mapping; the built-in ones read ``scene`` and
``split`` for the catalog, ``path``, ``up_axis`` and ``scale`` for a scan) returning the domain's
scene references, in the order the episodes visit them: catalog names, scene folders, or
:class:`~mjav.scenes.scene.Scene` values (what ``mjav.suite.physics.scene_bundle`` loads). The task,
the trainer's pre-bake and ``mjav-bake`` all ask :func:`scene_refs`, so they see the same scenes.

A source registered in a script exists in that script's process (and in env workers that import the
script). For ``mjav-train``, ``mjav-eval`` and their worker processes, publish it from an installed
package instead, as an entry point in the group :data:`ENTRY_POINT_GROUP`; it is loaded on first use
of its domain name, in every process::

    # pyproject.toml of your package
    [project.entry-points."mjav.scene_sources"]
    flats = "my_flats.mjav_source:flats"      # a SourceFn, or a SceneSource
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence, Union

from mjav.errors import MjavError
from mjav.scenes.scene import Scene

#: what a source returns: a catalog name, a scene folder, or a Scene
SceneRef = Union[str, Path, Scene]
#: a source: the task options -> the domain's scene references
SourceFn = Callable[[Mapping[str, Any]], Sequence[SceneRef]]


class SceneSourceError(MjavError, ValueError):
    """An unknown domain, a source registered twice, or options a source cannot list scenes from."""


@dataclass(frozen=True)
class SceneSource:
    """A registered domain: its name, the function listing its scenes, and the options it needs."""

    name: str
    scenes: SourceFn
    #: option name -> what it must be, for the options without which the source lists nothing
    needs: Mapping[str, str] = field(default_factory=dict)
    doc: str = ""

    def refs(self, options: Mapping[str, Any]) -> list[SceneRef]:
        """The scene references for ``options``; SceneSourceError naming a missing option or an empty list."""
        for option, what in self.needs.items():
            if options.get(option) is None:
                raise SceneSourceError(f"the {self.name!r} domain needs task_kwargs[{option!r}] ({what})")
        refs = list(self.scenes(options))
        if not refs:
            raise SceneSourceError(f"the {self.name!r} domain lists no scene for scene={options.get('scene')!r}, "
                                   f"split={options.get('split')!r}")
        return refs


#: the entry-point group installed packages publish scene sources under (name = the domain)
ENTRY_POINT_GROUP = "mjav.scene_sources"
_SOURCES: dict[str, SceneSource] = {}
#: names registered from installed packages' entry points (every process can load them again by name)
_INSTALLED: set[str] = set()
#: name -> SceneSource, read-only and live: a registered source appears at once
SOURCES: Mapping[str, SceneSource] = MappingProxyType(_SOURCES)


def register_source(name: str, scenes: SourceFn | None = None, *, needs: Mapping[str, str] | None = None,
                    doc: str = "", replace: bool = False) -> Any:
    """Register ``scenes`` as domain ``name`` (also usable as a decorator: ``@register_source("mine")``).

    Args:
      name: the domain name ``suite.load`` takes.
      scenes: task options -> scene references (see the module docstring).
      needs: options the source cannot do without, each with a hint for the error message.
      doc: one line shown by :func:`describe`.
      replace: allow replacing a registered source (otherwise registering a name twice is an error).
    Returns the SceneSource (the function itself when used as a decorator).
    """
    if not isinstance(name, str) or not name:
        raise SceneSourceError(f"a scene source needs a non-empty string name, got {name!r}")

    def add(fn: SourceFn) -> SceneSource:
        if not callable(fn):
            raise SceneSourceError(f"scene source {name!r}: expected a function of the task options, got {fn!r}")
        if name in _SOURCES and not replace:
            raise SceneSourceError(f"scene source {name!r} is already registered; pass replace=True to replace it")
        _SOURCES[name] = SceneSource(name, fn, dict(needs or {}), doc or (fn.__doc__ or "").strip().split("\n")[0])
        return _SOURCES[name]

    if scenes is None:
        return lambda fn: add(fn) and fn
    return add(scenes)


def unregister_source(name: str) -> None:
    """Remove domain ``name`` (a test's or a notebook's own source)."""
    get_source(name)
    del _SOURCES[name]


def _installed_source(name: str) -> SceneSource | None:
    """Register and return the entry point ``name`` of :data:`ENTRY_POINT_GROUP`, if a package publishes one."""
    from importlib.metadata import entry_points

    found = [ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        return None
    try:
        obj = found[0].load()
    except Exception as exc:  # noqa: BLE001 - any import failure of the plugin: say which one
        raise SceneSourceError(f"scene source {name!r} from entry point {found[0].value!r} failed to load: "
                               f"{type(exc).__name__}: {exc}") from None
    _INSTALLED.add(name)
    if isinstance(obj, SceneSource):
        _SOURCES[name] = obj if obj.name == name else SceneSource(name, obj.scenes, obj.needs, obj.doc)
        return _SOURCES[name]
    return register_source(name, obj)


def installed_domains() -> list[str]:
    """The domain names installed packages publish (entry points of :data:`ENTRY_POINT_GROUP`), loaded or not."""
    from importlib.metadata import entry_points

    return sorted({ep.name for ep in entry_points(group=ENTRY_POINT_GROUP)})


def get_source(name: str) -> SceneSource:
    """The source of domain ``name`` (registered, else published by an installed package); SceneSourceError
    listing the known domains otherwise."""
    if name not in _SOURCES and _installed_source(name) is None:
        known = list(_SOURCES) + [n for n in installed_domains() if n not in _SOURCES]
        raise SceneSourceError(f"unknown domain {name!r}; known: {', '.join(known)} "
                               "(add one with mjav.scenes.sources.register_source, or publish it as an entry "
                               f"point in the group {ENTRY_POINT_GROUP!r})")
    return _SOURCES[name]


def scene_refs(domain: str, options: Mapping[str, Any]) -> list[SceneRef]:
    """The scene references of ``domain`` for the task ``options`` (what tasks, pre-bakes and mjav-bake list)."""
    return get_source(domain).refs(options)


def describe() -> dict[str, str]:
    """domain -> its one-line description."""
    return {name: s.doc for name, s in _SOURCES.items()}


def _as_list(scene: Any) -> list:
    return list(scene) if isinstance(scene, (list, tuple)) else [scene]


# ---------------------------------------------------------------------- the built-in sources
def catalog_source(options: Mapping[str, Any]) -> list[SceneRef]:
    """The procedural catalog: ``scene`` (a name, folder, Scene or a list of them), else the ``split``'s names."""
    if options.get("scene") is not None:
        return _as_list(options["scene"])
    from mjav.scenes.catalog import scene_names  # local: the catalog imports the generator

    return scene_names(options.get("split", "train"))


def scan_source(options: Mapping[str, Any]) -> list[SceneRef]:
    """One imported mesh: ``path`` (a file trimesh can read), ``up_axis`` and ``scale``."""
    from mjav.scenes.scan import import_scan  # local: trimesh is only loaded for a scan

    return [import_scan(options["path"], up_axis=options.get("up_axis", "z"), scale=options.get("scale", 1.0))]


def folder_source(root: str | Path) -> SourceFn:
    """A source of the scene folders under ``root`` (each holds a ``scene.json``, as ``Scene.save`` writes).

    ``scene`` picks folders by name (or is a folder, a Scene, or a list of them); without it, the
    folders whose ``scene.json`` records the task's ``split``, sorted by name.
    """
    root = Path(root)

    def scenes(options: Mapping[str, Any]) -> list[SceneRef]:
        if not root.is_dir():
            raise SceneSourceError(f"scene folder source {str(root)!r} is not a folder")
        folders = {p.parent.name: p.parent for p in sorted(root.glob("*/scene.json"))}
        if options.get("scene") is not None:
            out = []
            for ref in _as_list(options["scene"]):
                if isinstance(ref, str) and ref in folders:
                    out.append(folders[ref])
                elif isinstance(ref, Scene) or Path(ref).is_dir():
                    out.append(ref)
                else:
                    raise SceneSourceError(f"no scene {ref!r} under {root} (there: {', '.join(folders) or 'none'})")
            return out
        split = options.get("split", "train")
        splits = {name: json.loads((f / "scene.json").read_text()).get("split", "none") for name, f in folders.items()}
        chosen = [folders[n] for n, s in splits.items() if s == split]
        if not chosen:
            raise SceneSourceError(f"no scene of split {split!r} under {root} (splits there: "
                                   f"{', '.join(sorted(set(splits.values()))) or 'no scene at all'}); "
                                   "name them with task_kwargs['scene']")
        return chosen

    scenes.__doc__ = f"The scene folders under {root}."
    return scenes


register_source("apartment", catalog_source)
register_source("scan", scan_source, needs={"path": "a mesh file trimesh can read"})
#: the sources mjav registers itself
_BUILTIN = frozenset(_SOURCES)


def program_sources() -> list[str]:
    """Sources the running program registered itself (neither mjav's nor an installed plugin's).

    A worker process learns them only by re-running the program's main module, which is why
    :class:`mjav.envs.MjavVecEnv` re-runs it exactly when this list is not empty.
    """
    return [name for name in _SOURCES if name not in _BUILTIN and name not in _INSTALLED]

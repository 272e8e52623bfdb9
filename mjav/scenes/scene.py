"""The Scene value: a triangle mesh with per-triangle materials and colours, plus floor metadata.

Every scene source (the procedural generator, the scan importer) produces a :class:`Scene`; every
consumer (MJCF build, navigation grid, acoustic tracer, renderer) reads only this. World frame:
metres, z up, the floor at ``floor_height``.

On disk a scene is a folder::

    mesh.ply             vertices, faces and face colours (readable by any mesh tool)
    face_materials.npy   int16 material index per face
    scene.json           name, materials, floor/ceiling height, split, source, generator version
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from mjav.cache import atomic_write_bytes, content_hash
from mjav.errors import SceneFormatError, SceneNotFoundError

SCENE_FORMAT_VERSION = 1


@dataclass(frozen=True, eq=False)
class Scene:
    """An indoor scene: mesh, per-face material labels and colours, floor height, split."""

    name: str
    vertices: np.ndarray  # (V, 3) float32, metres, z up
    faces: np.ndarray  # (F, 3) int32
    face_materials: np.ndarray  # (F,) int16, index into ``materials``
    materials: tuple[str, ...]
    face_colors: np.ndarray  # (F, 3) uint8 RGB
    floor_height: float = 0.0
    ceiling_height: float | None = None
    split: str = "none"
    source: str = "unknown"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", np.ascontiguousarray(self.vertices, dtype=np.float32))
        object.__setattr__(self, "faces", np.ascontiguousarray(self.faces, dtype=np.int32))
        object.__setattr__(self, "face_materials", np.ascontiguousarray(self.face_materials, dtype=np.int16))
        object.__setattr__(self, "face_colors", np.ascontiguousarray(self.face_colors, dtype=np.uint8))
        object.__setattr__(self, "materials", tuple(self.materials))
        self.validate()

    def validate(self) -> None:
        """Raise SceneFormatError naming the first inconsistency found."""
        v, f = self.vertices, self.faces
        where = f"scene {self.name!r}"
        if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
            raise SceneFormatError(f"{where}: vertices must be a non-empty (V, 3) array, got shape {v.shape}")
        if not np.isfinite(v).all():
            bad = int(np.flatnonzero(~np.isfinite(v).all(axis=1))[0])
            raise SceneFormatError(f"{where}: vertex {bad} is not finite ({v[bad].tolist()})")
        if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
            raise SceneFormatError(f"{where}: faces must be a non-empty (F, 3) array, got shape {f.shape}")
        if f.min() < 0 or f.max() >= len(v):
            raise SceneFormatError(f"{where}: face indices must lie in [0, {len(v)}), found [{f.min()}, {f.max()}]")
        if self.face_materials.shape != (len(f),):
            raise SceneFormatError(f"{where}: {len(self.face_materials)} material labels for {len(f)} faces")
        if self.face_colors.shape != (len(f), 3):
            raise SceneFormatError(f"{where}: face colours must be ({len(f)}, 3), got {self.face_colors.shape}")
        if len(self.materials) == 0 or self.face_materials.min() < 0 or self.face_materials.max() >= len(self.materials):
            raise SceneFormatError(f"{where}: material labels must index the {len(self.materials)} material names")

    # ------------------------------------------------------------------ derived views
    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """The scene as a trimesh (not processed: face order matches ``faces``)."""
        return trimesh.Trimesh(self.vertices, self.faces, face_colors=self.face_colors, process=False)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounding box."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    @cached_property
    def digest(self) -> str:
        """Content hash of geometry and materials: the cache key of everything derived from the scene."""
        return content_hash(self.vertices, self.faces, self.face_materials, list(self.materials), self.floor_height)

    def material_id(self, name: str) -> int:
        """Index of a material name; KeyError listing the known names if absent."""
        try:
            return self.materials.index(name)
        except ValueError:
            raise KeyError(f"material {name!r} not in scene {self.name!r}: {list(self.materials)}") from None

    # ------------------------------------------------------------------ persistence
    def save(self, folder: str | Path) -> Path:
        """Write the scene folder (atomically per file) and return its path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        ply = trimesh.exchange.ply.export_ply(self.mesh, encoding="binary")
        atomic_write_bytes(folder / "mesh.ply", ply)
        import io

        buf = io.BytesIO()
        np.save(buf, self.face_materials)
        atomic_write_bytes(folder / "face_materials.npy", buf.getvalue())
        info = {
            "format_version": SCENE_FORMAT_VERSION,
            "name": self.name,
            "materials": list(self.materials),
            "floor_height": float(self.floor_height),
            "ceiling_height": None if self.ceiling_height is None else float(self.ceiling_height),
            "split": self.split,
            "source": self.source,
            "meta": self.meta,
            "num_faces": int(len(self.faces)),
            "digest": self.digest,
        }
        # scene.json last: its presence marks a complete folder.
        atomic_write_bytes(folder / "scene.json", json.dumps(info, indent=2).encode())
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> "Scene":
        """Read a scene folder written by :meth:`save`; clear errors for missing or broken parts."""
        folder = Path(folder)
        info_path = folder / "scene.json"
        if not info_path.exists():
            raise SceneNotFoundError(f"no scene at {folder} (missing {info_path.name})")
        try:
            info = json.loads(info_path.read_text())
        except json.JSONDecodeError as exc:
            raise SceneFormatError(f"{info_path}: invalid JSON ({exc})") from exc
        for key in ("name", "materials", "floor_height"):
            if key not in info:
                raise SceneFormatError(f"{info_path}: missing key {key!r}")
        mesh_path = folder / "mesh.ply"
        try:
            mesh = trimesh.load(mesh_path, process=False, force="mesh")
        except Exception as exc:  # trimesh raises many types for broken files
            raise SceneFormatError(f"{mesh_path}: cannot read mesh ({exc.__class__.__name__}: {exc})") from exc
        try:
            face_materials = np.load(folder / "face_materials.npy", allow_pickle=False)
        except Exception as exc:  # np.load raises EOFError, ValueError, OSError, ... for broken files
            raise SceneFormatError(f"{folder / 'face_materials.npy'}: cannot read "
                                   f"({exc.__class__.__name__}: {exc})") from exc
        colors = np.asarray(mesh.visual.face_colors)[:, :3] if mesh.visual.kind is not None else None
        if colors is None or len(colors) != len(mesh.faces):
            colors = np.full((len(mesh.faces), 3), 180, np.uint8)
        return cls(
            name=info["name"],
            vertices=np.asarray(mesh.vertices),
            faces=np.asarray(mesh.faces),
            face_materials=face_materials,
            materials=tuple(info["materials"]),
            face_colors=colors,
            floor_height=float(info["floor_height"]),
            ceiling_height=info.get("ceiling_height"),
            split=info.get("split", "none"),
            source=info.get("source", "unknown"),
            meta=info.get("meta", {}),
        )


def box_mesh(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and outward-facing triangles of an axis-aligned box from corner ``lo`` to ``hi``."""
    box = trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
    return np.asarray(box.vertices, np.float32), np.asarray(box.faces, np.int32)

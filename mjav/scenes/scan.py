"""Import a scanned or authored indoor mesh (Replica ``mesh.ply``, HM3D/MP3D ``.glb``, ...) as a Scene.

The mesh is turned z-up, scaled to metres, coloured per face from its vertex/face colours or
texture, and labelled with materials by a geometric heuristic: upward faces at the floor are
``wood_floor``, downward faces near the ceiling ``ceiling_tile``, everything else the given
material. The floor height, when not given, is the lowest height holding a large share of the
upward-facing area (weighted by area, so scanning noise barely counts).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

from mjav.errors import SceneFormatError, SceneNotFoundError
from mjav.scenes.materials import MATERIALS, material_index
from mjav.scenes.scene import Scene

#: Rotation taking a mesh whose "up" is the key axis to z-up (all proper rotations: winding kept).
UP_AXES: dict[str, np.ndarray] = {
    "z": np.eye(3),
    "-z": np.diag([1.0, -1.0, -1.0]),
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # glTF / Habitat convention
    "-y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),
    "-x": np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]),
}
GREY = 180
_BIN = 0.02  # height histogram bin (m)


def _face_colors(mesh: trimesh.Trimesh) -> np.ndarray:
    """(F, 3) uint8 face colours from face colours, vertex colours or a texture; grey when none."""
    visual = mesh.visual
    try:
        if visual.kind == "texture":
            visual = visual.to_color()  # samples the texture at each vertex's UV
        if visual.kind == "face":
            return np.asarray(visual.face_colors)[:, :3].astype(np.uint8)
        if visual.kind == "vertex":
            vc = np.asarray(visual.vertex_colors)[:, :3].astype(np.float32)
            return np.round(vc[mesh.faces].mean(axis=1)).astype(np.uint8)
    except Exception:  # a texture trimesh cannot sample (missing image, odd UVs): fall back to grey
        pass
    return np.full((len(mesh.faces), 3), GREY, np.uint8)


def _read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, faces and face colours of every triangle mesh in the file, node transforms applied."""
    try:
        loaded = trimesh.load(path, process=False)
    except Exception as exc:  # trimesh raises many types for broken files
        raise SceneFormatError(f"{path}: cannot read mesh ({exc.__class__.__name__}: {exc})") from exc
    if isinstance(loaded, trimesh.Trimesh):
        meshes = [loaded]
    elif isinstance(loaded, trimesh.Scene):
        meshes = []
        for node in loaded.graph.nodes_geometry:  # a GLB is a scene graph: bake each node's transform
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
                geom = geom.copy()
                geom.apply_transform(transform)
                meshes.append(geom)
    else:
        raise SceneFormatError(f"{path}: holds a {type(loaded).__name__}, not a triangle mesh")
    meshes = [m for m in meshes if len(m.faces)]
    if not meshes:
        raise SceneFormatError(f"{path}: the mesh has no triangles")
    vertices, faces, colors, offset = [], [], [], 0
    for m in meshes:
        vertices.append(np.asarray(m.vertices, np.float64))
        faces.append(np.asarray(m.faces, np.int64) + offset)
        colors.append(_face_colors(m))
        offset += len(m.vertices)
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(colors)


def _lowest_large_level(z: np.ndarray, weight: np.ndarray, share: float = 0.25) -> float:
    """The lowest height whose 2 cm bin holds >= ``share`` of the heaviest bin, refined by a weighted mean."""
    edges = np.arange(z.min(), z.max() + 2 * _BIN, _BIN)
    hist, _ = np.histogram(z, edges, weights=weight)
    first = int(np.flatnonzero(hist >= share * hist.max())[0])
    near = np.abs(z - (edges[first] + _BIN / 2)) <= _BIN
    return float(np.average(z[near], weights=weight[near]))


def _normals_areas(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    nz = np.divide(cross[:, 2], 2 * area, out=np.zeros(len(area)), where=area > 0)
    return nz, area, tri[:, :, 2].mean(axis=1)


def estimate_floor_height(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Floor height of a z-up mesh: the lowest large cluster of upward-facing area (min z if none)."""
    nz, area, zc = _normals_areas(np.asarray(vertices, np.float64), np.asarray(faces))
    up = (nz > 0.9) & (area > 0)
    return _lowest_large_level(zc[up], area[up]) if up.any() else float(np.min(vertices[:, 2]))


def estimate_ceiling_height(vertices: np.ndarray, faces: np.ndarray, floor: float) -> float | None:
    """Height of the lowest large cluster of downward-facing area at least 1.8 m above the floor."""
    nz, area, zc = _normals_areas(np.asarray(vertices, np.float64), np.asarray(faces))
    down = (nz < -0.9) & (area > 0) & (zc > floor + 1.8)
    return _lowest_large_level(zc[down], area[down]) if down.any() else None


def label_materials(vertices: np.ndarray, faces: np.ndarray, floor: float, ceiling: float | None,
                    material: str = "plaster") -> np.ndarray:
    """Per-face material indices: floor-level upward faces, ceiling-level downward faces, the rest."""
    nz, _, zc = _normals_areas(np.asarray(vertices, np.float64), np.asarray(faces))
    labels = np.full(len(faces), material_index(material), np.int16)
    top = floor + 0.8 * (ceiling - floor) if ceiling is not None else floor + 1.8
    labels[(nz > 0.7) & (np.abs(zc - floor) < 0.1)] = material_index("wood_floor")
    labels[(nz < -0.7) & (zc > top)] = material_index("ceiling_tile")
    return labels


def dominant_wall_angle(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Yaw (rad, in [-45°, 45°)) of the dominant wall direction of a z-up mesh.

    Wall normals are horizontal; their azimuths modulo 90° are averaged on the circle (angle x 4),
    weighted by face area, so perpendicular walls vote for the same direction.
    """
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    horizontal = np.hypot(cross[:, 0], cross[:, 1])
    wall = (area > 0) & (horizontal > 0.95 * 2 * area)
    if not wall.any():
        return 0.0
    azimuth = np.arctan2(cross[wall, 1], cross[wall, 0])
    z = np.sum(area[wall] * np.exp(4j * azimuth))
    yaw = float(np.angle(z) / 4.0)
    # below 1e-4 rad (0.006°) it is noise from slanted furniture faces (curtain folds, leaves): an
    # axis-aligned mesh stays as it is (a generator-v2 apartment gave 1.7e-6 rad, 14 µm at 8 m)
    return 0.0 if abs(yaw) < 1e-4 else yaw


#: The largest plausible building (m): a horizontal side or the height beyond this is a unit error
#: (a 10 m flat in millimetres at scale=1 spans 10 km; its navigation grid took 6.1 GiB in 5 s).
MAX_SCAN_SIDE = 250.0  # the navigation grid's memory bound (4 GiB) is a 259 m square
MAX_SCAN_HEIGHT = 100.0


def _check_extent(path: Path, vertices: np.ndarray, scale: float) -> None:
    """SceneFormatError, with the extent and a suggested ``scale``, for a mesh no building could have."""
    if len(vertices) == 0:
        return
    size = vertices.max(0) - vertices.min(0)
    if size[:2].max() <= MAX_SCAN_SIDE and size[2] <= MAX_SCAN_HEIGHT:
        return
    hint = next((f"if the file is in {unit}, pass scale={scale * f:g}" for unit, f in
                 (("centimetres", 0.01), ("millimetres", 0.001)) if (size * f)[:2].max() <= MAX_SCAN_SIDE / 10), None)
    raise SceneFormatError(f"{path}: the mesh spans {size[0]:.4g} x {size[1]:.4g} x {size[2]:.4g} m at scale={scale:g}, "
                           f"more than a building (at most {MAX_SCAN_SIDE:g} m across, {MAX_SCAN_HEIGHT:g} m high); "
                           f"{hint or 'pass the scale that converts its units to metres'}")


def import_scan(path: str | Path, up_axis: str = "z", scale: float = 1.0, name: str | None = None,
                material: str = "plaster", floor_height: float | None = None, align_walls: bool = True) -> Scene:
    """Read any mesh trimesh understands into a z-up, metre-scaled, labelled Scene.

    ``up_axis`` is the file's up direction ("z" for Replica PLY, "y" for GLB/Habitat scans, or
    "-z", "-y", "x", "-x"); ``scale`` converts file units to metres; ``floor_height`` (after the
    rotation and scaling) overrides the estimate. ``ceiling_height`` is stored as an absolute z.
    ``align_walls`` rotates the scan about z so its dominant wall direction lies along x/y: the
    navigation grid and the collision boxes merged from it are axis-aligned, so aligned walls
    become few thin boxes instead of staircases (the applied yaw is kept in ``meta``).
    """
    path = Path(path)
    if up_axis not in UP_AXES:
        raise ValueError(f"import_scan: up_axis={up_axis!r} is not one of {', '.join(UP_AXES)}")
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
        raise ValueError(f"import_scan: scale must be a positive finite number, got {scale!r}")
    if material not in MATERIALS:
        raise ValueError(f"import_scan: unknown material {material!r}; known: {', '.join(MATERIALS)}")
    if not path.is_file():
        raise SceneNotFoundError(f"scan file not found: {path}")
    vertices, faces, colors = _read(path)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise SceneFormatError(f"{path}: vertex {i} is not finite ({vertices[i].tolist()}); "
                               f"{int(bad.sum())} bad vertices")
    vertices = vertices @ UP_AXES[up_axis].T * scale
    _check_extent(path, vertices, scale)
    yaw = -dominant_wall_angle(vertices, faces) if align_walls else 0.0
    if yaw:
        c, s_ = np.cos(yaw), np.sin(yaw)
        vertices = vertices @ np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]).T
    floor = estimate_floor_height(vertices, faces) if floor_height is None else float(floor_height)
    ceiling = estimate_ceiling_height(vertices, faces, floor)
    return Scene(
        name=name or (path.parent.name if path.stem == "mesh" else path.stem),  # Replica: <scene>/mesh.ply
        vertices=vertices,
        faces=faces,
        face_materials=label_materials(vertices, faces, floor, ceiling, material),
        materials=MATERIALS,
        face_colors=colors,
        floor_height=floor,
        ceiling_height=ceiling,
        source=f"scan:{path.name}",
        meta={"scan": {"path": str(path), "up_axis": up_axis, "scale": float(scale),
                       "floor_estimated": floor_height is None, "wall_alignment_yaw": float(yaw)}},
    )

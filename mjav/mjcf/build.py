"""Scene + robot -> MuJoCo model, built in code with ``mujoco.MjSpec``.

The model holds: the scene's visual mesh (decimated to a triangle budget, split by colour, never
colliding), the collision boxes merged from the navigation grid's blocked cells, a floor plane,
and the robot. Clip planes are set explicitly in metres (MuJoCo's default near plane is 1% of the
model extent, which would cut off nearby walls).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjav.mjcf.collision import merge_rectangles
from mjav.robot.base import (FLOOR_BIT, GROUP_SCENE_COLLISION, GROUP_SCENE_VISUAL, OBSTACLE_BIT, RobotConfig,
                             add_robot)
from mjav.scenes.navgrid import NavGrid
from mjav.scenes.scene import Scene


@dataclass(frozen=True)
class BuildConfig:
    """Model-building options."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    timestep: float = 0.02
    # the depth camera draws these triangles as one merged mesh (mjav.sensors.depth_scene), where the
    # cost is per draw call, ~7 us a geom, more than per triangle (~0.2 ms per 12k out of view):
    # measured over the 18 catalog scenes against generator v1's frame, 16k gave 1.43x median / 1.75x
    # max (12k: 1.31-1.37x / 1.67-1.90x, 20k: 1.50x / 1.99x), so most scenes draw their full mesh
    max_visual_triangles: int = 16_000
    znear: float = 0.05
    zfar: float = 20.0
    servo_kp: float = 20.0
    servo_kv: float = 1.0
    color_levels: int = 8  # per channel, when grouping the visual mesh into per-colour geoms


def decimate(vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray, budget: int, min_faces: int = 24
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reduce a mesh towards ``budget`` triangles, keeping per-face colours (nearest old face).

    Connected parts are simplified one by one: heavy parts (more than ``min_faces`` triangles: a
    cushion, a lamp shade) by a common ratio, never below ``min_faces``; light ones (boxes, floor
    and ceiling quads) are kept as they are, since a quadric collapse of a flat open quad shrinks
    its border at zero error (a global decimation of a furnished apartment removed its floors and
    ceilings first). So the result exceeds ``budget`` when the light parts alone do. A scan (one
    part holding most faces) is simplified as a whole.
    """
    if len(faces) <= budget:
        return vertices, faces, colors
    import fast_simplification
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(vertices)
    adj = coo_matrix((np.ones(2 * len(faces)), (np.r_[faces[:, 0], faces[:, 1]], np.r_[faces[:, 1], faces[:, 2]])),
                     shape=(n, n))
    _, vlab = connected_components(adj, directed=False)
    flab = vlab[faces[:, 0]]
    sizes = np.bincount(flab)
    if sizes.max() > 0.5 * len(faces):  # a scan: one surface
        v_out, f_out = fast_simplification.simplify(vertices.astype(np.float32), faces.astype(np.int32),
                                                    target_reduction=1.0 - budget / len(faces))
    else:
        heavy = sizes[flab] > min_faces
        light_n, heavy_n = int((~heavy).sum()), int(heavy.sum())
        ratio = max(budget - light_n, 0) / max(heavy_n, 1)
        comps = np.unique(flab[heavy])
        for _ in range(4):  # small parts round their targets up: shrink the ratio until the budget holds
            parts_v, parts_f, offset = [vertices], [faces[~heavy]], n
            for comp in comps:
                f = faces[flab == comp]
                used, inv = np.unique(f, return_inverse=True)
                keep = max(ratio, min_faces / len(f))
                v2, f2 = fast_simplification.simplify(vertices[used].astype(np.float32),
                                                      inv.reshape(-1, 3).astype(np.int32), target_reduction=1.0 - keep)
                parts_v.append(np.asarray(v2, vertices.dtype))
                parts_f.append(np.asarray(f2) + offset)
                offset += len(v2)
            got = sum(len(f) for f in parts_f)
            if got <= budget or ratio * heavy_n <= min_faces * len(comps):
                break
            ratio *= (budget - light_n) / (got - light_n) * 0.98
        v_out, f_out = np.concatenate(parts_v), np.concatenate(parts_f).astype(np.int64)
    used, inv = np.unique(f_out, return_inverse=True)  # drop the vertices no face uses any more
    v_out, f_out = np.asarray(v_out)[used], inv.reshape(-1, 3)
    old_centroids = vertices[faces].mean(1)
    _, nearest = cKDTree(old_centroids).query(v_out[f_out].mean(1))
    return v_out, f_out, colors[nearest]


def build_spec(scene: Scene, navgrid: NavGrid, cfg: BuildConfig | None = None) -> mujoco.MjSpec:
    """The MjSpec of a scene with the robot at the origin."""
    cfg = cfg or BuildConfig()
    spec = mujoco.MjSpec()
    spec.modelname = f"mjav_{scene.name}"
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL  # cheaper than elliptic, same accuracy here
    lo, hi = scene.bounds
    extent = float(np.linalg.norm(hi - lo)) or 1.0
    spec.stat.extent = extent
    spec.stat.center = ((lo + hi) / 2).tolist()
    spec.visual.map.znear = cfg.znear / extent
    spec.visual.map.zfar = cfg.zfar / extent
    spec.visual.quality.shadowsize = 0
    _add_visual_mesh(spec, scene, cfg)
    _add_collision(spec, navgrid, cfg)
    add_robot(spec, cfg.robot, cfg.servo_kp, cfg.servo_kv)
    return spec


def build_model(scene: Scene, navgrid: NavGrid, cfg: BuildConfig | None = None) -> mujoco.MjModel:
    """Compile the scene's model."""
    return build_spec(scene, navgrid, cfg).compile()


def _add_visual_mesh(spec: mujoco.MjSpec, scene: Scene, cfg: BuildConfig) -> None:
    v, f, c = decimate(scene.vertices, scene.faces, scene.face_colors, cfg.max_visual_triangles)
    # one mesh geom per quantised colour: MuJoCo meshes carry a single rgba
    q = (c.astype(np.int32) * cfg.color_levels // 256).clip(0, cfg.color_levels - 1)
    keys = (q[:, 0] * cfg.color_levels + q[:, 1]) * cfg.color_levels + q[:, 2]
    # MuJoCo rejects a mesh of fewer than 4 vertices: after decimation a colour may keep a single
    # triangle; such groups are drawn together in one extra geom (key -1) in their mean colour
    small = [k for k in np.unique(keys) if len(np.unique(f[keys == k])) < 4]
    keys = np.where(np.isin(keys, small), -1, keys)
    for k in np.unique(keys):
        sel = keys == k
        faces = f[sel]
        used, inverse = np.unique(faces, return_inverse=True)
        if len(used) < 4:
            continue  # only stray triangles of rare colours: nothing a 128² frame would show
        rgba = np.append(c[sel].mean(0) / 255.0, 1.0)
        name = f"scene_visual_{int(k)}" if k >= 0 else "scene_visual_misc"
        spec.add_mesh(name=name, uservert=v[used].astype(np.float64).ravel().tolist(),
                      userface=inverse.reshape(-1, 3).astype(np.int32).ravel().tolist(),
                      inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL)
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, contype=0,
                                conaffinity=0, group=GROUP_SCENE_VISUAL, rgba=rgba.tolist())


def _add_collision(spec: mujoco.MjSpec, navgrid: NavGrid, cfg: BuildConfig) -> None:
    floor = navgrid.floor_height
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                            pos=[0, 0, floor], contype=FLOOR_BIT, conaffinity=FLOOR_BIT,
                            group=GROUP_SCENE_COLLISION, rgba=[0.5, 0.5, 0.5, 0.0])
    z0 = floor + navgrid.params.step_height
    z1 = floor + navgrid.params.robot_height
    cell, origin = navgrid.cell, navgrid.origin
    for i, (r0, c0, r1, c1) in enumerate(merge_rectangles(~navgrid.free)):
        x0, y0 = origin + np.array([c0, r0]) * cell
        x1, y1 = origin + np.array([c1, r1]) * cell
        spec.worldbody.add_geom(name=f"obstacle_{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                size=[(x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2],
                                pos=[(x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2], contype=OBSTACLE_BIT,
                                conaffinity=0, group=GROUP_SCENE_COLLISION, rgba=[0.8, 0.2, 0.2, 0.3])

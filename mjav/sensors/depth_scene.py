"""The depth camera's private copy of the static scene: every visual triangle in a few mesh geoms.

The model splits the scene's visual mesh into one geom per colour (~80-100: MuJoCo meshes carry one
rgba), and llvmpipe pays each geom's draw call whether it is seen or not. Depth needs no colour, so
the depth sensor renders its own small model holding the same triangles merged into one mesh (or
into x/y tiles, whose boxes outside the view frustum are left out) and a camera it places each frame
at the robot camera's pose.
"""
from __future__ import annotations

import mujoco
import numpy as np

from mjav.cache import content_hash
from mjav.sensors.frustum import boxes_outside_frustum

_HIDDEN_GROUP = 5  # the geom group culled tiles are moved to for one mjv_updateScene call


def static_visual_geoms(model: mujoco.MjModel, group: int) -> np.ndarray | None:
    """Ids of the geoms of ``group``, or None when one of them is not a mesh of the world body."""
    geoms = np.flatnonzero(model.geom_group == group)
    static = (model.geom_type[geoms] == mujoco.mjtGeom.mjGEOM_MESH) & (model.geom_bodyid[geoms] == 0)
    return geoms if static.all() else None


def world_triangles(model: mujoco.MjModel, geoms: np.ndarray) -> np.ndarray:
    """(T, 3, 3) float64 world-space triangles of static mesh geoms (placed by geom_pos / geom_quat)."""
    rot = np.zeros(9)
    out = []
    for g in geoms:
        mesh = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        verts = model.mesh_vert[v0:v0 + nv].astype(np.float64) @ rot.reshape(3, 3).T + model.geom_pos[g]
        out.append(verts[model.mesh_face[f0:f0 + nf]])
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


class DepthScene:
    """A private model of ``triangles`` (in x/y tiles of ``tile_size`` m, one mesh when 0) and a camera.

    Its clip planes and field of view are ``model``'s and ``camera``'s; its geoms are in ``group``.
    """

    def __init__(self, model: mujoco.MjModel, camera: int, triangles: np.ndarray, group: int,
                 tile_size: float = 0.0, frame: tuple[int, int] | None = None) -> None:
        spec = mujoco.MjSpec()
        spec.modelname = "mjav_depth_scene"
        spec.stat.extent = float(model.stat.extent)  # the clip planes are fractions of the extent
        spec.stat.center = model.stat.center.tolist()
        spec.visual.map.znear, spec.visual.map.zfar = float(model.vis.map.znear), float(model.vis.map.zfar)
        spec.visual.quality.shadowsize = 0
        # the offscreen buffer: the one frame size its renderer draws (a 640x480 buffer cost 17 MB more per
        # context on llvmpipe than a 128^2 one, for the same frames), else the largest the model allows
        height, width = frame or (int(model.vis.global_.offheight), int(model.vis.global_.offwidth))
        spec.visual.global_.offwidth, spec.visual.global_.offheight = int(width), int(height)
        spec.worldbody.add_camera(name="depth", fovy=float(model.cam_fovy[camera]))
        self._boxes = []
        for i, tris in enumerate(_tiles(triangles, tile_size)):
            verts, faces = np.unique(tris.reshape(-1, 3), axis=0, return_inverse=True)
            faces = faces.reshape(-1, 3)
            faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
            if len(verts) < 4 or len(faces) == 0:
                continue  # no scene, or a stray triangle or two MuJoCo cannot mesh (nothing a frame shows)
            spec.add_mesh(name=f"tile_{i}", uservert=verts.ravel().tolist(),
                          userface=faces.astype(np.int32).ravel().tolist(),
                          inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL)
            spec.worldbody.add_geom(name=f"tile_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"tile_{i}",
                                    contype=0, conaffinity=0, group=group)
            self._boxes.append(((verts.min(0) + verts.max(0)) / 2, (verts.max(0) - verts.min(0)) / 2))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)  # places the geoms once; kinematics never runs again
        self.centres = np.array([c for c, _ in self._boxes]).reshape(-1, 3)
        self.halves = np.array([h for _, h in self._boxes]).reshape(-1, 3)
        self.zfar = float(model.vis.map.zfar * model.stat.extent)
        self.fovy = float(model.cam_fovy[camera])
        self.cull = tile_size > 0
        self._group = group

    def update(self, renderer: mujoco.Renderer, option: mujoco.MjvOption, cam_pos: np.ndarray,
               cam_mat: np.ndarray) -> None:
        """Fill ``renderer``'s scene as seen from the given camera pose (culling tiles out of view)."""
        self.data.cam_xpos[0], self.data.cam_xmat[0] = cam_pos, cam_mat  # mjv_updateScene reads these
        if not self.cull:
            renderer.update_scene(self.data, camera=0, scene_option=option)
            return
        hidden = np.flatnonzero(boxes_outside_frustum(self.centres, self.halves, cam_pos, cam_mat, self.fovy,
                                                      zfar=self.zfar))
        groups = self.model.geom_group  # a private model: hiding tiles for one call touches no one else
        groups[hidden] = _HIDDEN_GROUP
        renderer.update_scene(self.data, camera=0, scene_option=option)
        groups[hidden] = self._group


def _tiles(triangles: np.ndarray, size: float) -> list[np.ndarray]:
    """Triangles grouped by the x/y cell of their centroid, each once.

    A cell of fewer than 4 distinct vertices (MuJoCo's smallest mesh) joins the nearest cell that has
    enough; with none, all triangles form one group.
    """
    if size <= 0 or len(triangles) == 0:
        return [triangles]
    cells, inverse = np.unique(np.floor(triangles.mean(1)[:, :2] / size).astype(np.int64), axis=0,
                               return_inverse=True)
    inverse = inverse.ravel()
    enough = np.array([len(np.unique(triangles[inverse == i].reshape(-1, 3), axis=0)) >= 4
                       for i in range(len(cells))])
    good = np.flatnonzero(enough)
    if len(good) == 0:
        return [triangles]
    for i in np.flatnonzero(~enough):
        inverse[inverse == i] = good[np.argmin(((cells[good] - cells[i]) ** 2).sum(1))]
    return [triangles[inverse == i] for i in good]


class SharedDepthView:
    """A :class:`DepthScene` and the offscreen renderer drawing it, shared by every depth sensor of this
    process that sees the same triangles through the same camera at the same frame size.

    Each env of a worker keeps its own sensors per scene, so without sharing a worker of 8 envs on 12
    scenes held 96 GL contexts (~40 MB each on llvmpipe: 3.9 GB). The frames are the same: a view keeps
    no state between frames (each frame sets the camera pose, then renders), and the envs of one
    process render one after another. Get one with :meth:`acquire`; :meth:`release` it when done (the
    last release closes the renderer).
    """

    _views: dict[str, "SharedDepthView"] = {}

    def __init__(self, key: str, scene: DepthScene, renderer: mujoco.Renderer) -> None:
        self.key, self.scene, self.renderer, self.users = key, scene, renderer, 0

    @classmethod
    def acquire(cls, model: mujoco.MjModel, camera: int, triangles: np.ndarray, group: int, tile_size: float,
                height: int, width: int, make_renderer) -> "SharedDepthView":
        """The view of these triangles (made by ``make_renderer(scene_model, height, width)`` on first use)."""
        key = content_hash(np.asarray(triangles, np.float64),
                           np.array([model.cam_fovy[camera], model.stat.extent, model.vis.map.znear,
                                     model.vis.map.zfar, *model.stat.center, group, tile_size, height, width],
                                    np.float64))
        view = cls._views.get(key)
        if view is None:
            scene = DepthScene(model, camera, triangles, group, tile_size, frame=(height, width))
            view = cls._views[key] = cls(key, scene, make_renderer(scene.model, height, width))
        view.users += 1
        return view

    def release(self) -> None:
        """One user fewer; the last closes the renderer and forgets the view."""
        self.users -= 1
        if self.users <= 0 and self._views.get(self.key) is self:
            del self._views[self.key]
            self.renderer.close()

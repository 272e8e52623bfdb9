"""Forward depth camera rendered offscreen by MuJoCo (EGL / OSMesa when headless)."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import dm_env
import mujoco
import numpy as np

from mjav.robot.base import DEPTH_CAMERA, GROUP_SCENE_VISUAL
from mjav.sensors.depth_scene import DepthScene, static_visual_geoms, world_triangles


@dataclass(frozen=True)
class DepthNoise:
    """Depth noise: Gaussian with a standard deviation growing with depth, plus pixel dropout.

    ``sigma = sigma_base + sigma_quadratic * depth**2`` follows the quadratic error growth of
    structured-light / stereo sensors (Khoshelham & Elberink 2012). Off unless given to the sensor.
    """

    sigma_base: float = 0.005
    sigma_quadratic: float = 0.0025
    dropout: float = 0.0

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noisy = depth + rng.standard_normal(depth.shape).astype(np.float32) * (
            self.sigma_base + self.sigma_quadratic * depth * depth)
        if self.dropout > 0:
            noisy[rng.random(depth.shape) < self.dropout] = 0.0
        return noisy


class DepthSensor:
    """Depth in metres, float32 (H, W, 1), clipped to [0, max_depth]; only the scene is drawn."""

    name = "depth"

    def __init__(self, model: mujoco.MjModel, height: int = 128, width: int = 128, max_depth: float = 10.0,
                 noise: DepthNoise | None = None, seed: int = 0, merged: bool = True,
                 tile_size: float = 0.0) -> None:
        self.height, self.width, self.max_depth = height, width, max_depth
        self._camera = model.camera(DEPTH_CAMERA).id
        # merged (default): draw the scene from a private copy holding all its visual triangles in one
        # mesh (the same depth; one draw call instead of one per colour, measured 11-22% of the frame
        # on llvmpipe); False draws the model's own geoms (the reference). tile_size > 0 splits the copy
        # into x/y tiles and culls the ones outside the view frustum (measured: no gain, see
        # mjav.sensors.depth_scene). A model whose scene has non-static visual geoms is drawn as it is.
        geoms = static_visual_geoms(model, GROUP_SCENE_VISUAL) if merged else None
        self._scene = (DepthScene(model, self._camera, world_triangles(model, geoms), GROUP_SCENE_VISUAL, tile_size)
                       if geoms is not None else None)
        try:
            self._renderer = mujoco.Renderer(model if self._scene is None else self._scene.model, height, width)
        except mujoco.FatalError as exc:
            raise RuntimeError(
                f"cannot create an offscreen OpenGL context ({exc}); with no display, import mjav before "
                "mujoco or set MUJOCO_GL=egl (or osmesa) in the environment") from exc
        self._renderer.enable_depth_rendering()
        for flag in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX", "mjRND_HAZE"):
            # effects that do not change depth but cost fragment work in a software rasteriser
            self._renderer.scene.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        self._option.geomgroup[GROUP_SCENE_VISUAL] = 1  # never the robot itself or the colliders
        self.noise = noise
        self._seed = int(seed)
        self._rng = np.random.default_rng(seed)
        self.render_calls = 0

    @property
    def drawn_geoms(self) -> int:
        """Geoms in the last frame's scene (the merged copy's tiles left after culling, or the model's)."""
        return int(self._renderer.scene.ngeom)

    def seed(self, seed: int) -> None:
        """Reseed the noise generator (and the base seed of the per-episode streams)."""
        self._seed = int(seed)
        self._rng = np.random.default_rng(seed)

    def set_episode(self, episode) -> None:
        """Start the episode's own noise stream, from the sensor's seed and the episode's id.

        Called by the task at each reset, so an episode's noisy depth is the same whichever env runs
        it and whatever ran before it (an evaluation with noise is reproducible episode by episode).
        """
        digest = hashlib.sha256(str(episode.episode_id).encode()).digest()
        self._rng = np.random.default_rng([self._seed, int.from_bytes(digest[:8], "little")])

    def observation_spec(self) -> dm_env.specs.Array:
        return dm_env.specs.BoundedArray((self.height, self.width, 1), np.float32, 0.0, self.max_depth, name="depth")

    def observe(self, physics) -> np.ndarray:
        self._update_scene(physics.data)
        depth = self._renderer.render()
        self.render_calls += 1
        if self.noise is not None:
            depth = self.noise.apply(depth, self._rng)
        # beyond the far plane MuJoCo returns zfar: treat everything past max_depth as max_depth
        return np.clip(depth, 0.0, self.max_depth, out=depth)[:, :, None].astype(np.float32, copy=False)

    def _update_scene(self, data: mujoco.MjData) -> None:
        if self._scene is None:
            self._renderer.update_scene(data, camera=self._camera, scene_option=self._option)
        else:
            self._scene.update(self._renderer, self._option, data.cam_xpos[self._camera], data.cam_xmat[self._camera])

    def close(self) -> None:
        self._renderer.close()

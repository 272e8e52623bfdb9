"""Forward depth camera rendered offscreen by MuJoCo (EGL / OSMesa when headless)."""
from __future__ import annotations

import dataclasses
import hashlib
import weakref
from dataclasses import dataclass
from typing import Any, Mapping

import dm_env
import mujoco
import numpy as np

from mjav.errors import TaskOptionError
from mjav.options import OptionGroup, integer, option
from mjav.robot.base import DEPTH_CAMERA, GROUP_SCENE_VISUAL
from mjav.sensors.base import offscreen_renderer, scene_only_option
from mjav.sensors.depth_scene import SharedDepthView, static_visual_geoms, world_triangles
from mjav.sensors.registry import EncoderDefaults, SensorEnergy, SensorInfo, register_sensor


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
        if geoms is not None:  # one renderer per process and scene (SharedDepthView), not one per env
            self._view = SharedDepthView.acquire(model, self._camera, world_triangles(model, geoms), GROUP_SCENE_VISUAL,
                                                 tile_size, height, width, _depth_renderer)
            self._scene, self._renderer = self._view.scene, self._view.renderer
            self._release = weakref.finalize(self, self._view.release)  # also when dropped without close()
        else:
            self._view, self._scene, self._renderer = None, None, _depth_renderer(model, height, width)
            self._release = None
        self._option = scene_only_option()  # never the robot itself or the colliders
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
        if self._release is not None:
            self._release()  # once: a finalizer runs at most one time
        elif self._renderer is not None:
            self._renderer.close()
        self._renderer = None


def _depth_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    # effects that do not change depth but cost fragment work in a software rasteriser
    renderer = offscreen_renderer(model, height, width, ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX", "mjRND_HAZE"))
    renderer.enable_depth_rendering()
    return renderer


# ---------------------------------------------------------------------- registration
def _noise_option(v: Any) -> bool:
    return v is None or isinstance(v, (DepthNoise, Mapping))


@dataclass(frozen=True)
class DepthOptions(OptionGroup):
    """Options of the depth camera: square image size, optional noise and its seed."""

    group = "depth"
    depth_size: int = option(128, integer(1, 2048))
    depth_noise: DepthNoise | Mapping | None = option(None, (_noise_option, "None, a DepthNoise or a dict of its fields"))
    # with the episode id it seeds each episode's depth noise, the same in every env
    depth_noise_seed: int = option(0, integer(0))

    def check_together(self) -> None:
        if isinstance(self.depth_noise, Mapping):
            fields = {f.name for f in dataclasses.fields(DepthNoise)}
            if set(self.depth_noise) - fields:
                raise TaskOptionError(f"option depth_noise has unknown fields {sorted(set(self.depth_noise) - fields)}; "
                                      f"DepthNoise takes {sorted(fields)}")

    def noise(self) -> DepthNoise | None:
        """``depth_noise`` as a DepthNoise (a dict of its fields is accepted)."""
        return DepthNoise(**self.depth_noise) if isinstance(self.depth_noise, Mapping) else self.depth_noise


def _make_depth(o: DepthOptions, physics) -> DepthSensor:
    return DepthSensor(physics.model, o.depth_size, o.depth_size, noise=o.noise(), seed=o.depth_noise_seed)


DEPTH = register_sensor(SensorInfo(
    name="depth", options=DepthOptions, make=_make_depth, modality="image", label="Depth",
    spec=lambda o: dm_env.specs.BoundedArray((o.depth_size, o.depth_size, 1), np.float32, 0.0, 10.0, name="depth"),
    energy=SensorEnergy("Intel RealSense D435 depth camera (USB 3)", 2.0, 0.35, 0.5, 2.0,
                        "the jetson_orin_nano profile's figures (assets/energy/jetson_orin_nano.yaml)"),
    # strides 4/2/2 (6x6 after conv 3 at 128^2); metres in [0, 10] -> [0, 1]
    encoder=EncoderDefaults(layout=((8, 4, 3), (4, 2, 2)), scale=0.1),
))

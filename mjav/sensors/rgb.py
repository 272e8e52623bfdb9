"""Forward RGB camera: the depth camera's view in colour, uint8 (H, W, 3), rendered offscreen by MuJoCo.

Only the scene is drawn (never the robot or its colliders, as for depth), with shadows and reflections
off (render passes an agent's small input hardly resolves). Default 64x64: on the 2-core test host
(software GL, loaded by other jobs; best of three medians of 60 frames in apartment_0) a 64^2 frame took
0.96 ms and a 128^2 one 1.49 ms (depth: 1.04 / 1.11 ms), and the policy's CNN on 64^2 costs a quarter of
its FLOPs at 128^2; 64^2 is also what small RGB navigation agents commonly use.

Draw calls: the depth camera draws the scene as one merged mesh (:mod:`mjav.sensors.depth_scene`; on
llvmpipe a frame costs ~7 us per geom drawn, more than its out-of-view triangles); colour needs the
model's per-colour geoms (~80-100 in a catalog scene), so this camera draws those. Fewer colour levels
(``BuildConfig.color_levels``) would make it cheaper.
"""
from __future__ import annotations

from dataclasses import dataclass

import dm_env
import mujoco
import numpy as np

from mjav.options import OptionGroup, integer, option
from mjav.robot.base import DEPTH_CAMERA
from mjav.sensors.base import offscreen_renderer, scene_only_option
from mjav.sensors.registry import EncoderDefaults, SensorEnergy, SensorInfo, register_sensor


class RGBSensor:
    """Colour image of the scene from the robot's camera, uint8 (H, W, 3)."""

    name = "rgb"

    def __init__(self, model: mujoco.MjModel, height: int = 64, width: int = 64) -> None:
        self.height, self.width = height, width
        self._renderer = offscreen_renderer(model, height, width, ("mjRND_SHADOW", "mjRND_REFLECTION"))
        self._option = scene_only_option()
        self._camera = model.camera(DEPTH_CAMERA).id
        self.render_calls = 0

    def observation_spec(self) -> dm_env.specs.Array:
        return _spec(self.height, self.width)

    def observe(self, physics) -> np.ndarray:
        self._renderer.update_scene(physics.data, camera=self._camera, scene_option=self._option)
        self.render_calls += 1
        return self._renderer.render()  # a fresh (H, W, 3) uint8 array

    def close(self) -> None:
        self._renderer.close()


def _spec(height: int, width: int) -> dm_env.specs.BoundedArray:
    return dm_env.specs.BoundedArray((height, width, 3), np.uint8, 0, 255, name="rgb")


@dataclass(frozen=True)
class RGBOptions(OptionGroup):
    """Options of the RGB camera: its square image size (the policy's CNN needs >= 36 pixels)."""

    group = "rgb"
    rgb_size: int = option(64, integer(1, 2048))


RGB = register_sensor(SensorInfo(
    name="rgb", options=RGBOptions, make=lambda o, physics: RGBSensor(physics.model, o.rgb_size, o.rgb_size),
    spec=lambda o: _spec(o.rgb_size, o.rgb_size), modality="image", label="RGB",
    # no shipped profile lists an RGB camera: these figures are charged (docs/energy.md, "adding a sensor")
    energy=SensorEnergy("a UVC USB 2 RGB camera module, 640x480 at 30 fps", 0.75, 0.05, 0.3, None,
                        "estimate (typical UVC module: 150 mA at 5 V streaming, 10 mA suspended; ~300 ms to the "
                        "first frame): replace with your camera's datasheet in the profile's sensors.rgb"),
    encoder=EncoderDefaults(layout=((8, 4, 3), (4, 2, 2)), scale=1.0 / 255.0),  # the depth CNN's layout, [0, 1] input
))

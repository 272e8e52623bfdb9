"""What every sensor provides, so any sensor can be gated (scheduled on/off) the same way."""
from __future__ import annotations

from typing import Protocol

import dm_env
import mujoco
import numpy as np

from mjav.robot.base import GROUP_SCENE_VISUAL


class Sensor(Protocol):
    """A sensor: a name, a spec, and an observation computed from the physics on demand."""

    name: str

    def observation_spec(self) -> dm_env.specs.Array:
        """Spec of the observation array."""
        ...

    def observe(self, physics) -> np.ndarray:
        """Compute the observation now (the expensive part: a render, an audio lookup)."""
        ...


def blank_observation(spec: dm_env.specs.Array) -> np.ndarray:
    """The observation of a sensor that is off this step: zeros of its spec."""
    return np.zeros(spec.shape, spec.dtype)


def offscreen_renderer(model: mujoco.MjModel, height: int, width: int, flags_off: tuple[str, ...] = ()) -> mujoco.Renderer:
    """A MuJoCo offscreen renderer with the ``mjtRndFlag`` names ``flags_off`` switched off; a missing GL
    context is a RuntimeError saying how to get one."""
    try:
        renderer = mujoco.Renderer(model, height, width)
    except mujoco.FatalError as exc:
        raise RuntimeError(
            f"cannot create an offscreen OpenGL context ({exc}); with no display, import mjav before "
            "mujoco or set MUJOCO_GL=egl (or osmesa) in the environment") from exc
    for flag in flags_off:
        renderer.scene.flags[getattr(mujoco.mjtRndFlag, flag)] = 0
    return renderer


def scene_only_option() -> mujoco.MjvOption:
    """Visualisation options drawing only the scene's visual geoms: never the robot itself or the colliders."""
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[GROUP_SCENE_VISUAL] = 1
    return option

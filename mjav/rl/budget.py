"""The frame budget of a training run: frame counts ("4M"), frames per iteration, the iterations they take.

A run's budget is given in environment frames (all envs, all ranks); ``runner.max_iterations`` is
derived from it, so that a budget means the same amount of experience on any machine.
"""
from __future__ import annotations

import copy
import math
import os
import re
from typing import Any

from mjav.errors import ConfigError

_FRAME_UNITS = {"": 1, "k": 10**3, "m": 10**6, "g": 10**9}
_FRAMES = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)(?:[eE]([+]?\d+))?\s*([kKmMgG]?)\s*$")


def parse_frames(value: Any) -> int:
    """A frame count: ``4000000``, ``4_000_000``, ``4M``, ``2.5M``, ``500k``, ``1e6``; ConfigError otherwise."""
    if isinstance(value, int) and not isinstance(value, bool):
        frames = value
    else:
        match = _FRAMES.match(str(value).replace("_", "")) if isinstance(value, (str, float)) else None
        if match is None:
            raise ConfigError(f"frames={value!r} is not a frame count; write e.g. 4000000, 4M, 2.5M or 500k")
        number = float(match.group(1)) * 10 ** int(match.group(2) or 0) * _FRAME_UNITS[match.group(3).lower()]
        frames = round(number)
        if abs(number - frames) > 1e-6 * max(number, 1):
            raise ConfigError(f"frames={value!r} is not a whole number of frames")
    if frames < 1:
        raise ConfigError(f"frames must be at least 1, got {value!r}")
    return int(frames)


def frames_per_iteration(cfg: dict) -> int:
    """Frames one PPO iteration collects: envs x rollout steps x ranks (torchrun's WORLD_SIZE)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    return resolved_num_envs(cfg) * int(cfg["runner"]["num_steps_per_env"]) * world


def resolve_budget(cfg: dict, explicit_iterations: bool = False) -> dict:
    """Derive runner.max_iterations from ``frames`` (or, when iterations are explicit, frames from them).

    ``env.num_envs`` is pinned to its resolved value so that the saved config, and a resumed run on
    another machine, keep the batch the iteration count was derived with.
    """
    cfg = copy.deepcopy(cfg)
    cfg["env"]["num_envs"] = resolved_num_envs(cfg)
    per_iteration = frames_per_iteration(cfg)
    if explicit_iterations or cfg.get("frames") is None:
        iterations = cfg["runner"]["max_iterations"]
        if not isinstance(iterations, int) or iterations < 1:
            raise ConfigError(f"runner.max_iterations must be a positive integer, got {iterations!r}")
        cfg["frames"] = iterations * per_iteration
    else:
        cfg["frames"] = parse_frames(cfg["frames"])
        cfg["runner"]["max_iterations"] = math.ceil(cfg["frames"] / per_iteration)
    return cfg


def describe_budget(cfg: dict) -> str:
    """One line: the frame budget and the iterations it takes."""
    runner, per_iteration = cfg["runner"], frames_per_iteration(cfg)
    return (f"budget {cfg['frames']:,} frames = {runner['max_iterations']} iterations x {per_iteration:,} frames "
            f"({cfg['env']['num_envs']} envs x {runner['num_steps_per_env']} steps"
            f"{' x ' + os.environ['WORLD_SIZE'] + ' ranks' if int(os.environ.get('WORLD_SIZE', '1')) > 1 else ''})")


#: Default envs per CPU core. The policy then acts on batches of 16 on 2 cores: 0.48 ms/frame against
#: 2.66 with one env per core, and the update's recurrent loop runs over 8x fewer, wider steps
#: (train.bench, 2-core machine: 72 frames/s with 2 envs, 164-178 with 16).
ENVS_PER_CORE = 8


def resolved_num_envs(cfg: dict) -> int:
    """``env.num_envs``, or ENVS_PER_CORE envs per CPU core when it is None."""
    return int(cfg["env"]["num_envs"] or ENVS_PER_CORE * (os.cpu_count() or 1))

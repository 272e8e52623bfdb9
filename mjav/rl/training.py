"""Training a config into a run folder: the vectorized env, its reward wrappers, resuming, the loop.

``train(cfg, run_dir)`` is what ``mjav-train`` (``mjav.rl.cli``) runs after parsing. A run directory holds
``config.yaml`` (the full config), ``model_<k>.pt`` checkpoints and tensorboard logs. Both are written
atomically; ``resume`` continues the newest checkpoint that loads.
"""
from __future__ import annotations

import os
import random
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mjav.envs.vec import MjavVecEnv
from mjav.rl.checkpoints import newest_readable, remove_stale_temporaries, set_aside
from mjav.rl.budget import frames_per_iteration, resolved_num_envs
from mjav.rl.config import env_factory, penalty_ramp, save_config, train_cfg
from mjav.rl.constrained import LagrangianEnergy
from mjav.rl.flops import with_model_flops
from mjav.rl.penalty_ramp import RequestPenaltyRamp
from mjav.rl.runner import MjavRunner

__all__ = ["env_factory", "make_env", "prepare_scenes", "prepared_env_config", "resume_from", "seed_everything",
           "segment_stream", "train", "train_cfg", "wrap_constraint", "wrap_penalty_ramp"]


def seed_everything(seed: int) -> None:
    """Seed Python, numpy and torch (the envs are seeded separately, env i with base_seed + i)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def prepare_scenes(cfg: dict, split: str, fixed: bool = False) -> None:
    """Run the task's sensors' ``prepare`` hooks (an audio task's acoustic bake) here, once, before the
    workers start (``mjav.suite.navigation_tasks.prepare_task``), on the scenes the domain's source lists
    for the options the env workers pass (``mjav.scenes.sources.scene_refs``). ``fixed``: the envs share
    the split's one fixed episode set (an evaluation's strided envs), so only what it needs is prepared."""
    from mjav.scenes.sources import scene_refs
    from mjav.suite.navigation_tasks import prepare_task, task_options

    e = cfg["env"]
    # the options as the env workers' tasks see them (mjav.envs.worker.SuiteEnvFactory, then the defaults)
    kw = {**(e["task_kwargs"] or {}), "split": split, **({"episode_sampling": "fixed"} if fixed else {})}
    options = task_options(e["task"], kw)
    if e["scenes"]:
        options["scene"] = list(e["scenes"])
    prepare_task(e["task"], kw, scene_refs(e["domain"], options), shared_episodes=fixed)


def prepared_env_config(cfg: dict, split: str | None = None, fixed: bool = False) -> dict:
    """``cfg`` ready to build its envs: options checked (a bad one is refused before any bake), the
    split's scenes baked in this process (for its fixed episodes only when ``fixed``), and the actor's
    encoder FLOPs set unless ``env.task_kwargs.encoder_flops`` gives them."""
    from mjav.suite.navigation_tasks import task_options

    task_options(cfg["env"]["task"], cfg["env"]["task_kwargs"])
    prepare_scenes(cfg, split or cfg["env"]["split"], fixed)
    if not (cfg["env"]["task_kwargs"] or {}).get("encoder_flops"):
        cfg = with_model_flops(cfg, split)
    return cfg


def make_env(cfg: dict, *, split: str | None = None, num_envs: int | None = None, base_seed: int | None = None,
             episode_stride: int | None = None, device: str | None = None) -> MjavVecEnv:
    """The config's MjavVecEnv (energy tracked when the config has a constraint); each observation is
    charged the FLOPs of the config's own actor unless ``env.task_kwargs.encoder_flops`` sets them."""
    cfg = prepared_env_config(cfg, split, fixed=episode_stride is not None)
    e = cfg["env"]
    constraint = cfg.get("constraint")
    return MjavVecEnv(
        env_factory(cfg, split, episode_stride), num_envs=num_envs or resolved_num_envs(cfg),
        num_workers=e["num_workers"], base_seed=cfg["seed"] if base_seed is None else base_seed,
        device=device or cfg["device"], max_episode_length=e["max_episode_length"], start_method=e["start_method"],
        step_timeout=e["step_timeout"], track_energy=constraint.get("energy_metric", "energy_depth") if constraint else None,
        cfg={"task": e["task"], "task_kwargs": e["task_kwargs"], "scenes": e["scenes"], "split": split or e["split"]},
    )


def wrap_constraint(cfg: dict, env: MjavVecEnv) -> Any:
    """The Lagrangian wrapper when the config has a constraint, else the env itself."""
    c = cfg.get("constraint")
    if not c:
        return env
    return LagrangianEnergy(env, c["budget_joules"], cfg["runner"]["num_steps_per_env"],
                            energy_metric=c.get("energy_metric", "energy_depth"), lambda_init=c.get("lambda_init", 0.0),
                            lambda_lr=c.get("lambda_lr", 0.05), lambda_max=c.get("lambda_max", 10.0))


def wrap_penalty_ramp(cfg: dict, env: Any, start_iteration: int) -> Any:
    """The request-penalty ramp when the config has one (``depth_penalty_ramp``), else ``env`` itself;
    it continues from the frames of the ``start_iteration`` iterations before this segment."""
    ramp = penalty_ramp(cfg)
    if ramp is None:
        return env
    per_iteration = frames_per_iteration(cfg)  # all envs of all ranks
    return RequestPenaltyRamp(env, *ramp, frames_done=start_iteration * per_iteration,
                              frames_per_step=per_iteration // int(cfg["runner"]["num_steps_per_env"]))


def _note(line: str) -> None:
    print(f"mjav-train: {line}", file=sys.stderr, flush=True)


def _newest_checkpoint(resume: str | Path, device: str, rank: int) -> tuple[Path | None, dict | None]:
    """The newest checkpoint of ``resume`` that loads, and its state; unreadable newer ones set aside."""
    found, state, skipped = newest_readable(resume, device)
    for path, why in skipped:
        kept = set_aside(path) if rank == 0 else path
        _note(f"skipped unreadable checkpoint {path.name} ({why}); kept as {kept.name}")
    if found is None:
        _note(f"no checkpoint yet in {resume}: starting at iteration 0 with its config.yaml")
    return found, state


def _load_resumed(runner: MjavRunner, found: Path, state: dict) -> None:
    runner.load_state(state, found)
    _note(f"resuming {found}: continues with iteration {runner.current_learning_iteration}")


def resume_from(runner: MjavRunner, resume: str | Path, rank: int = 0) -> Path | None:
    """Load the newest checkpoint of ``resume`` (a file or run folder) that loads into ``runner``.

    An unreadable newer checkpoint (cut short by an old, non-atomic save or a damaged disk) is named in one
    line and renamed to ``model_<k>.pt.broken`` (never deleted; the resumed run would overwrite it). No
    checkpoint at all: training starts at iteration 0 with the folder's config. Returns the file loaded.
    """
    found, state = _newest_checkpoint(resume, runner.device, rank)
    if found is not None:
        _load_resumed(runner, found, state)
    return found


def segment_stream(start_iteration: int, rank: int = 0, world_size: int = 1) -> int:
    """The random stream of a training segment: the run's seed plus this number seeds torch and numpy,
    plus ``num_envs`` times it the envs (env ``i`` one more per env).

    A run resumed at iteration k (after a kill, or on a new machine from committed weights) draws new
    training episodes instead of replaying the ones it began with: with the run's seed alone, every
    restart of the campaign (one or more per 3-hour session) sent the agent through the same first
    episodes again, and never past as many as its longest segment held. A run that is never resumed keeps
    the streams it always had (``seed + rank``), and the same seed with the same resume points gives the
    same run. Distinct for every (iteration, rank) pair.
    """
    return start_iteration * world_size + rank


def train(cfg: dict, run_dir: str | Path, resume: str | Path | None = None,
          initial_weights: dict | None = None) -> MjavRunner:
    """Train ``cfg`` into ``run_dir`` (continuing ``resume`` if given); returns the finished runner.

    ``initial_weights`` (instead of ``resume``): ``{"actor_state_dict", "critic_state_dict", "iter"}``,
    e.g. a milestone's committed weights; training continues after iteration ``iter`` with a fresh
    optimizer (the campaign on a machine without the run folder).
    """
    rank, world_size = int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
    run_dir = Path(run_dir)
    if rank == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
        if resume is not None:
            stale = remove_stale_temporaries(run_dir)
            if stale:
                _note(f"removed {len(stale)} temporary file(s) of interrupted saves ({stale[0].name}, ...)")
        save_config(cfg, run_dir / "config.yaml")
    # the state this segment continues (None: iteration 0), and the checkpoint it is from
    found, begun = _newest_checkpoint(resume, cfg["device"], rank) if resume is not None else (None, initial_weights)
    start_iteration = int(begun["iter"]) + 1 if begun is not None else 0
    stream = segment_stream(start_iteration, rank, world_size)
    seed_everything(cfg["seed"] + stream)
    num_envs = resolved_num_envs(cfg)
    env = wrap_constraint(cfg, make_env(cfg, base_seed=cfg["seed"] + stream * num_envs))
    env = wrap_penalty_ramp(cfg, env, start_iteration)
    try:
        runner = MjavRunner(env, train_cfg(cfg, list(env.get_observations().keys())), str(run_dir), cfg["device"],
                            cfg["optimizer"], cfg.get("threads"))
        if found is not None:
            _load_resumed(runner, found, begun)
        elif begun is not None:
            runner.load_state(initial_weights, "initial weights",
                              load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": True})
        remaining = cfg["runner"]["max_iterations"] - runner.current_learning_iteration
        if remaining > 0:
            runner.learn(remaining)
    finally:
        env.close()
    return runner

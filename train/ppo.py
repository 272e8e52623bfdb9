"""Headless PPO training of the seed's agents on any ``mjav.suite`` task (rsl-rl 5.x).

    mjav-train --preset audiopointgoal                  # the seed's scale, 8 envs per CPU core
    mjav-train --preset pointgoal --budget quick --eval 100   # ~10 min on 2 cores, then trained vs random
    mjav-train --preset pointgoal --frames 4M           # a budget in env frames (also 4000000, 2.5M, 500k)
    mjav-train --resume runs/pointgoal/quick_s0         # continue the latest checkpoint to the run's frames
    mjav-train --preset scheduled --set runner.algorithm.entropy_coef=0.05 --set env.num_envs=8
    torchrun --standalone --nproc_per_node=4 -m train.ppo --preset audiopointgoal --device cuda   # 4 GPUs

A run directory holds ``config.yaml`` (the full config), ``model_<k>.pt`` checkpoints and tensorboard logs.
Both are written atomically; ``--resume`` continues the newest checkpoint that loads. SIGTERM / Ctrl-C stop
the run cleanly (a save in progress is finished first) with exit code 128 + the signal number.
"""
from __future__ import annotations

import argparse
import os
import random
import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mjav.envs.vec import MjavVecEnv, SuiteEnvFactory
from train.checkpoints import CheckpointError, checkpoint_files, newest_readable, remove_stale_temporaries, set_aside
from train.checkpoints import latest_checkpoint  # noqa: F401 - its former home; callers import it from here
from train.config import (ConfigError, apply_overrides, build_config, describe_budget, load_config, parse_frames,
                          resolve_budget, resolved_num_envs, save_config, sets_iterations, validate)
from train.constrained import LagrangianEnergy
from train.flops import with_model_flops
from train.interrupt import TrainingInterrupted, stop_on_signals
from train.presets import AGENTS, BUDGETS
from train.runner import MjavRunner


def seed_everything(seed: int) -> None:
    """Seed Python, numpy and torch (the envs are seeded separately, env i with base_seed + i)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def env_factory(cfg: dict, split: str | None = None, episode_stride: int | None = None) -> SuiteEnvFactory:
    """The picklable factory of the config's suite task."""
    e = cfg["env"]
    scenes = tuple(e["scenes"]) if e["scenes"] else None
    return SuiteEnvFactory(task=e["task"], scenes=scenes, split=split or e["split"], domain=e["domain"],
                           task_kwargs=dict(e["task_kwargs"] or {}), environment_kwargs=e["environment_kwargs"],
                           episode_stride=episode_stride)


def prepare_scenes(cfg: dict, split: str) -> None:
    """Bake the acoustics of an audio task's scenes here, once, before the workers start."""
    from mjav.suite import tasks_tagged
    from mjav.suite.audio import prepare_task_audio

    e = cfg["env"]
    if e["domain"] != "apartment" or (e["domain"], e["task"]) not in tasks_tagged("audio"):
        return
    from mjav.scenes.catalog import scene_names

    prepare_task_audio(e["scenes"] or scene_names(split), e["task_kwargs"])


def make_env(cfg: dict, *, split: str | None = None, num_envs: int | None = None, base_seed: int | None = None,
             episode_stride: int | None = None, device: str | None = None) -> MjavVecEnv:
    """The config's MjavVecEnv (energy tracked when the config has a constraint); each observation is
    charged the FLOPs of the config's own actor unless ``env.task_kwargs.encoder_flops`` sets them."""
    from mjav.suite.navigation_tasks import task_options

    task_options(cfg["env"]["task"], cfg["env"]["task_kwargs"])  # a bad option is refused before any bake
    prepare_scenes(cfg, split or cfg["env"]["split"])
    if not (cfg["env"]["task_kwargs"] or {}).get("encoder_flops"):
        cfg = with_model_flops(cfg, split)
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


def train_cfg(cfg: dict, obs_keys: list[str]) -> dict:
    """rsl-rl's train config: the ``runner`` section with observation groups filled in (all keys by default)."""
    runner = {k: v for k, v in cfg["runner"].items()}
    if not runner.get("obs_groups"):
        runner["obs_groups"] = {"actor": list(obs_keys), "critic": list(obs_keys)}
    runner["run_name"] = cfg.get("preset")
    return runner


def _note(line: str) -> None:
    print(f"mjav-train: {line}", file=sys.stderr, flush=True)


def resume_from(runner: MjavRunner, resume: str | Path, rank: int = 0) -> Path | None:
    """Load the newest checkpoint of ``resume`` (a file or run folder) that loads into ``runner``.

    An unreadable newer checkpoint (cut short by an old, non-atomic save or a damaged disk) is named in one
    line and renamed to ``model_<k>.pt.broken`` (never deleted; the resumed run would overwrite it). No
    checkpoint at all: training starts at iteration 0 with the folder's config. Returns the file loaded.
    """
    found, state, skipped = newest_readable(resume, runner.device)
    for path, why in skipped:
        kept = set_aside(path) if rank == 0 else path
        _note(f"skipped unreadable checkpoint {path.name} ({why}); kept as {kept.name}")
    if found is None:
        _note(f"no checkpoint yet in {resume}: starting at iteration 0 with its config.yaml")
        return None
    runner.load_state(state, found)
    _note(f"resuming {found}: continues with iteration {runner.current_learning_iteration}")
    return found


def train(cfg: dict, run_dir: str | Path, resume: str | Path | None = None,
          initial_weights: dict | None = None) -> MjavRunner:
    """Train ``cfg`` into ``run_dir`` (continuing ``resume`` if given); returns the finished runner.

    ``initial_weights`` (instead of ``resume``): ``{"actor_state_dict", "critic_state_dict", "iter"}``,
    e.g. a milestone's committed weights; training continues after iteration ``iter`` with a fresh
    optimizer (the campaign on a machine without the run folder).
    """
    rank = int(os.environ.get("RANK", "0"))
    seed_everything(cfg["seed"] + rank)
    run_dir = Path(run_dir)
    if rank == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
        if resume is not None:
            stale = remove_stale_temporaries(run_dir)
            if stale:
                _note(f"removed {len(stale)} temporary file(s) of interrupted saves ({stale[0].name}, ...)")
        save_config(cfg, run_dir / "config.yaml")
    num_envs = resolved_num_envs(cfg)
    env = wrap_constraint(cfg, make_env(cfg, base_seed=cfg["seed"] + rank * num_envs))  # distinct envs per rank
    try:
        runner = MjavRunner(env, train_cfg(cfg, list(env.get_observations().keys())), str(run_dir), cfg["device"],
                            cfg["optimizer"], cfg.get("threads"))
        if resume is not None:
            resume_from(runner, resume, rank)
        elif initial_weights is not None:
            runner.load_state(initial_weights, "initial weights",
                              load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": True})
        remaining = cfg["runner"]["max_iterations"] - runner.current_learning_iteration
        if remaining > 0:
            runner.learn(remaining)
    finally:
        env.close()
    return runner


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjav-train", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    p.add_argument("--preset", default="audiopointgoal", choices=sorted(AGENTS), help="agent to train")
    p.add_argument("--budget", default="full", choices=sorted(BUDGETS), help="run size")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override, e.g. runner.algorithm.entropy_coef=0.1 (repeatable)")
    p.add_argument("--seed", type=int, help="run seed (default 0)")
    p.add_argument("--device", help="cpu or cuda[:N]; under torchrun 'cuda' means cuda:LOCAL_RANK")
    p.add_argument("--frames", help="training budget in env frames: 4000000, 4M, 2.5M, 500k (default: the budget's)")
    p.add_argument("--iterations", type=int, help="total PPO iterations instead of --frames (runner.max_iterations)")
    p.add_argument("--num-envs", type=int, help="parallel environments (default: 8 per core, in one worker process per core)")
    p.add_argument("--log-dir", default="runs", help="root of run folders (default runs/)")
    p.add_argument("--run-name", help="run folder name (default <budget>_s<seed>)")
    p.add_argument("--resume", help="checkpoint file or run folder to continue (its config.yaml is used; a folder: "
                                    "its newest checkpoint that loads)")
    p.add_argument("--trust-config", action="store_true",
                   help="let config class_name entries name callables outside mjav, train and rsl_rl (runs their code)")
    p.add_argument("--eval", type=int, default=0, metavar="N",
                   help="after training, evaluate the policy and a random policy on N held-out (val) episodes")
    return p


def _cli_overrides(args: argparse.Namespace) -> list[str]:
    if args.device == "cuda" and int(os.environ.get("WORLD_SIZE", "1")) > 1:
        args.device = f"cuda:{int(os.environ.get('LOCAL_RANK', '0'))}"  # torchrun: one GPU per rank
    out = list(args.overrides)
    if args.frames is not None:
        if args.iterations is not None:
            raise ConfigError("give --frames or --iterations, not both")
        out.append(f"frames={parse_frames(args.frames)}")
    for flag, key in (("seed", "seed"), ("device", "device"), ("iterations", "runner.max_iterations"),
                      ("num_envs", "env.num_envs")):
        value = getattr(args, flag)
        if value is not None:
            out.append(f"{key}={value}")
    return out


def main(argv: list[str] | None = None) -> int:
    """Console entry point of ``mjav-train``."""
    args = _parser().parse_args(argv)
    trust, run_dir = args.trust_config, None
    try:
        with stop_on_signals():  # SIGTERM / SIGINT: TrainingInterrupted, workers closed by the finally blocks
            resume = None
            if args.resume:
                resume = Path(args.resume)
                if not resume.exists():
                    raise ConfigError(f"--resume {resume}: no such checkpoint file or run folder")
                run_dir = resume if resume.is_dir() else resume.parent
                overrides = _cli_overrides(args)
                cfg = resolve_budget(apply_overrides(load_config(run_dir / "config.yaml", allow_any_class=trust),
                                                     overrides),
                                     explicit_iterations=sets_iterations(overrides))  # the run's frames, its batch
                validate(cfg, allow_any_class=trust)
            else:
                cfg = build_config(args.preset, args.budget, _cli_overrides(args), allow_any_class=trust)
                run_dir = Path(args.log_dir) / args.preset / (args.run_name or f"{args.budget}_s{cfg['seed']}")
            print(describe_budget(cfg))
            train(cfg, run_dir, resume=resume)
    except (ConfigError, CheckpointError) as exc:
        raise SystemExit(f"mjav-train: {exc}") from None
    except TrainingInterrupted as exc:
        done = checkpoint_files(run_dir) if run_dir is not None and run_dir.is_dir() else []
        last = f"last checkpoint {done[-1].name}" if done else "no checkpoint yet"
        print(f"mjav-train: stopped by {exc}; {last}; continue with: mjav-train --resume {run_dir}", file=sys.stderr)
        return 128 + exc.signum
    print(f"run folder: {run_dir}")
    if args.eval > 0:
        from train import eval as evaluation  # deferred: only this path needs it

        for extra in ([], ["--random"]):
            evaluation.main([str(run_dir), "--episodes", str(args.eval), "--split", "val", *extra])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

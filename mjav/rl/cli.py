"""The command lines ``mjav-train`` and ``mjav-eval``: parse the flags, then call ``mjav.rl.training.train``
/ ``mjav.rl.evaluation.evaluate`` (``mjav.cli`` defers to these; ``python -m train.ppo`` and ``-m train.eval``
run them too, e.g. under torchrun).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from mjav.envs.vec import EnvWorkerError
from mjav.results import RATES_NOTE
from mjav.rl.checkpoints import CheckpointError, checkpoint_files, latest_checkpoint
from mjav.rl.budget import describe_budget, parse_frames, resolve_budget, resolved_num_envs
from mjav.rl.config import ConfigError, apply_overrides, build_config, load_config, sets_iterations, validate
from mjav.rl.evaluation import TABLE_HEADER, evaluate, table_row
from mjav.rl.interrupt import TrainingInterrupted, stop_on_signals
from mjav.rl.precision import PRECISIONS
from mjav.rl.presets import AGENTS, BUDGETS
from mjav.rl.training import train

TRAIN_DOC = """Headless PPO training of the reference paper's agents on any ``mjav.suite`` task (rsl-rl 5.x).

    mjav-train --preset audiopointgoal                  # the reference paper's scale, 8 envs per CPU core
    mjav-train --preset pointgoal --budget quick --eval 100   # ~10 min on 2 cores, then trained vs random
    mjav-train --preset pointgoal --frames 4M           # a budget in env frames (also 4000000, 2.5M, 500k)
    mjav-train --resume runs/pointgoal/quick_s0         # continue the latest checkpoint to the run's frames
    mjav-train --preset scheduled --set runner.algorithm.entropy_coef=0.05 --set env.num_envs=8
    torchrun --standalone --nproc_per_node=4 -m train.ppo --preset audiopointgoal --device cuda   # 4 GPUs

A run directory holds ``config.yaml`` (the full config), ``model_<k>.pt`` checkpoints and tensorboard logs.
Both are written atomically; ``--resume`` continues the newest checkpoint that loads. SIGTERM / Ctrl-C stop
the run cleanly (a save in progress is finished first) with exit code 128 + the signal number; a dead env
worker saves the last finished iteration too and exits with 75 (restartable: resume the run).
"""

EVAL_DOC = """Evaluate a checkpoint (or a random policy) on a split's fixed episodes; write JSON and a markdown table.

    mjav-eval runs/pointgoal/quick_s0                      # latest checkpoint, 1000 test episodes
    mjav-eval runs/pointgoal/quick_s0/model_125.pt --episodes 100 --split val
    mjav-eval runs/pointgoal/quick_s0 --random             # the random-policy baseline, same episodes

The split's fixed episode set (val and test: the shipped files, ``mjav.scenes.episode_sets``) is
shared between the N parallel envs: env i visits episodes i, i + N, ... and counts exactly its share,
so every episode runs once, whatever N and the timing; the report names each episode's id and scene.
"""


def _train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjav-train", description=TRAIN_DOC.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=TRAIN_DOC)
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


def _go_on(run_dir: Path | None) -> str:
    """What a stopped ``mjav-train`` says: its last checkpoint and the command that continues the run."""
    done = checkpoint_files(run_dir) if run_dir is not None and run_dir.is_dir() else []
    last = f"last checkpoint {done[-1].name}" if done else "no checkpoint yet"
    return f"{last}; continue with: mjav-train --resume {run_dir}"


def train_main(argv: list[str] | None = None) -> int:
    """Console entry point of ``mjav-train``."""
    args = _train_parser().parse_args(argv)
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
        print(f"mjav-train: stopped by {exc}; {_go_on(run_dir)}", file=sys.stderr)
        return 128 + exc.signum
    except EnvWorkerError as exc:  # a worker raised, died (the OOM killer) or hung: the run saved what finished
        print(f"mjav-train: {str(exc).splitlines()[0]}; {_go_on(run_dir)}", file=sys.stderr)
        return EnvWorkerError.exit_code
    print(f"run folder: {run_dir}")
    if args.eval > 0:
        for extra in ([], ["--random"]):
            eval_main([str(run_dir), "--episodes", str(args.eval), "--split", "val", *extra])
    return 0


def _eval_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjav-eval", description=EVAL_DOC.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EVAL_DOC)
    p.add_argument("checkpoint", help="checkpoint file or run folder (latest model_<k>.pt); config.yaml beside it")
    p.add_argument("--episodes", type=int, default=1000, help="fixed episodes to run (default 1000)")
    p.add_argument("--split", default="test", help="episode split: train, val or test (default test)")
    p.add_argument("--num-envs", type=int, default=None, help="parallel envs (default: the run's num_envs)")
    p.add_argument("--seed", type=int, default=0, help="seed of the envs and of action sampling")
    p.add_argument("--deterministic", action="store_true", help="take the most likely action instead of sampling")
    p.add_argument("--random", action="store_true", help="evaluate a uniform random policy instead")
    p.add_argument("--precision", choices=PRECISIONS,
                   help="the CNN encoders' precision (default: the run's runner.actor.encoder_precision); a report's "
                        "episodes reproduce only under the precision it records as encoder_precision")
    p.add_argument("--device", default="cpu")
    p.add_argument("--trust-config", action="store_true",
                   help="let the run's config.yaml name classes outside mjav, train and rsl_rl (runs their code)")
    p.add_argument("--out", help="JSON path (default <run>/eval_<split>[_random].json)")
    p.add_argument("--markdown", help="markdown table path (default beside the JSON, .md)")
    return p


def _shipped_report(path: Path) -> bool:
    """Whether ``path`` is a results folder's report (``train.campaign`` adds ``frames``), not to overwrite."""
    try:
        return "frames" in json.loads(path.read_text())
    except (OSError, ValueError, TypeError):
        return False


def eval_main(argv: list[str] | None = None) -> int:
    """Console entry point of ``mjav-eval``."""
    args = _eval_parser().parse_args(argv)
    try:
        if args.episodes < 1:
            raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
        ckpt = latest_checkpoint(args.checkpoint)
        out = Path(args.out or ckpt.parent / f"eval_{args.split}{'_random' if args.random else ''}.json")
        if not args.out and _shipped_report(out):  # checked first: a refusal after 1,000 episodes would waste them
            raise ConfigError(f"{out} is a results folder's shipped evaluation (it records the frames trained) and "
                              f"is kept: pass --out PATH to write this evaluation elsewhere")
        cfg = load_config(ckpt.parent / "config.yaml", device=args.device, allow_any_class=args.trust_config)
        if args.precision:
            cfg = apply_overrides(cfg, [f"runner.actor.encoder_precision={args.precision}"])
        num_envs = args.num_envs or resolved_num_envs(cfg)
        report = evaluate(cfg, None if args.random else str(ckpt), args.episodes, args.split, num_envs,
                          seed=args.seed, deterministic=args.deterministic, device=args.device)
    except (ConfigError, CheckpointError) as exc:
        raise SystemExit(f"mjav-eval: {exc}") from None
    out.write_text(json.dumps(report, indent=1))
    md = Path(args.markdown or out.with_suffix(".md"))
    table = TABLE_HEADER + table_row(report) + "\n" + RATES_NOTE + "\n"
    md.write_text(table)
    print(table + f"\nper-episode results: {out}")
    return 0

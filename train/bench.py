"""Benchmark: end-to-end PPO training frames/s, split into simulation, acting, learning and the rest.

    python -m train.bench --preset scheduled audiopointgoal --num-envs 8 --iterations 3

Runs the real trainer (``MjavRunner`` on ``MjavVecEnv`` workers, the preset's model at the reference paper's scale
unless overridden) for a warm-up iteration and then ``--iterations`` timed ones. Per frame (one env step
of one env): ``simulation`` is the wall time of ``env.step`` seen by the trainer (workers stepping, plus
the pipes and the observation copy), ``acting`` the policy's forward pass, ``learning`` the PPO update,
``other`` rsl-rl's bookkeeping. ``on-rate`` is the fraction of frames whose depth was rendered.

An untrained policy acts uniformly: it stops within a few steps (episode resets then dominate the
simulation) and requests depth on half of its steps. By default (``--prior trained``) the network
starts instead from an action prior like a trained agent's, through the categorical distribution's
``initial_probs``: 2% stop, 60% forward, 19% each turn, depth requested on 25% of steps (scheduled
agent). ``--prior uniform`` measures a uniform untrained policy (not the scheduling presets' own start,
which requests depth on 10% of steps).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import time
from collections import defaultdict

from rsl_rl.runners import OnPolicyRunner

from mjav.rl.config import build_config
from mjav.rl.training import make_env, seed_everything, train_cfg
from mjav.rl.runner import MjavRunner


MOTION_PRIOR = [0.02, 0.60, 0.19, 0.19]  # stop, forward, left, right
DEPTH_REQUEST_RATE = 0.25


def action_prior(preset: str) -> list[float]:
    """The benchmark's initial action probabilities for an agent preset (8 actions when it schedules depth)."""
    from mjav.rl.presets import scheduled_prior, schedules_depth

    if not schedules_depth(preset):
        return list(MOTION_PRIOR)
    return scheduled_prior(MOTION_PRIOR, DEPTH_REQUEST_RATE)


def _timed(obj, name: str, acc: dict, key: str) -> None:
    """Replace ``obj.name`` by a wrapper adding its wall time to ``acc[key]``."""
    fn = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += time.perf_counter() - t0

    setattr(obj, name, wrapper)


def run(preset: str, overrides: list[str], iterations: int, warmup: int = 1) -> dict:
    """Train ``warmup + iterations`` iterations; medians over the timed ones, per frame."""
    cfg = build_config(preset, "full", overrides)
    seed_everything(cfg["seed"])
    env = make_env(cfg)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints the models
            runner = MjavRunner(env, train_cfg(cfg, list(env.get_observations().keys())), None, cfg["device"],
                                cfg["optimizer"], cfg.get("threads"))
        acc: dict[str, float] = defaultdict(float)
        _timed(env, "step", acc, "simulation")
        _timed(runner.alg, "act", acc, "acting")
        _timed(runner.alg, "update", acc, "learning")
        on = {"frames": 0, "depth": 0.0}
        step = env.step

        def counting_step(actions):
            out = step(actions)
            if "depth_on" in out[0].keys():
                on["depth"] += float(out[0]["depth_on"].sum())
            on["frames"] += env.num_envs
            return out

        env.step = counting_step
        frames = env.num_envs * cfg["runner"]["num_steps_per_env"]
        rows = []
        update = runner.alg.update
        mark = [time.perf_counter()]

        def update_and_record():
            # an iteration ends with its update: record its split, then start the next one
            out = update()
            now = time.perf_counter()
            row = {k: 1e3 * v / frames for k, v in acc.items()}
            row["other"] = 1e3 * (now - mark[0]) / frames - sum(row.values())
            row["frames_per_s"] = frames / (now - mark[0])
            row["on_rate"] = on["depth"] / max(on["frames"], 1) if on["depth"] else None
            rows.append(row)
            acc.clear()
            on.update(frames=0, depth=0.0)
            mark[0] = time.perf_counter()
            return out

        runner.alg.update = update_and_record
        OnPolicyRunner.learn(runner, warmup + iterations)  # rsl-rl's loop itself: no progress bar or table
        rows = rows[warmup:]
    finally:
        env.close()
    out = {k: statistics.median(r[k] for r in rows) for k in rows[0] if rows[0][k] is not None}
    out.update(preset=preset, num_envs=env.num_envs, frames_per_iteration=frames,
               depth_size=cfg["env"]["task_kwargs"].get("depth_size", 128), threads=cfg.get("threads"))
    return out


def main(argv: list[str] | None = None) -> int:
    """Console entry: print one row per (preset, num_envs)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--preset", nargs="+", default=["scheduled"])
    p.add_argument("--num-envs", type=int, nargs="+", default=[8])
    p.add_argument("--workers", type=int, help="env worker processes (default: one per core)")
    p.add_argument("--scene", default="room_0")
    p.add_argument("--iterations", type=int, default=3)
    p.add_argument("--steps-per-env", type=int, default=150)
    p.add_argument("--prior", choices=["trained", "uniform"], default="trained",
                   help="initial action probabilities: a trained agent's (default) or uniform")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)
    print("| preset | envs | frames/s | simulation | acting | learning | other (ms/frame) | depth on-rate |")
    print("|---|---|---|---|---|---|---|---|")
    for preset in args.preset:
        for n in args.num_envs:
            overrides = [f"env.scenes=[{args.scene}]", f"env.num_envs={n}",
                         f"runner.num_steps_per_env={args.steps_per_env}", *args.overrides]
            prior = [round(x, 5) for x in action_prior(preset)] if args.prior == "trained" else None
            overrides.append(f"runner.actor.distribution_cfg.initial_probs={'null' if prior is None else prior}")
            if args.workers:
                overrides.append(f"env.num_workers={args.workers}")
            r = run(preset, overrides, args.iterations)
            on = f"{r['on_rate']:.2f}" if "on_rate" in r else "-"
            print(f"| {preset} | {n} | {r['frames_per_s']:.0f} | {r['simulation']:.2f} | {r['acting']:.2f} | "
                  f"{r['learning']:.2f} | {r['other']:.2f} | {on} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

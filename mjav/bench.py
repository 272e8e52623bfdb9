"""Benchmark: env steps/s with random actions over 1 and 2 worker processes, and where time goes.

    python -m mjav.bench --task pointgoal --steps 2000 --workers 1 2

Each worker process runs its own environment; the aggregate rate is total steps / wall time of
the slowest worker. The split per step: physics (the wheel controller's MuJoCo steps), each
sensor (depth render, audio lookup), and the rest (reward, geodesics, Python).
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import time

import numpy as np


def _run_worker(task: str, task_kwargs: dict, steps: int, seed: int, queue) -> None:
    import mjav  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
    from mjav import suite

    env = suite.load("apartment", task, {**task_kwargs, "seed": seed})
    num_actions = env.action_spec().num_values
    rng = np.random.default_rng(seed)
    env.reset()
    for _ in range(20):  # warm-up: first render, caches
        if env.step(int(rng.integers(num_actions))).last():
            env.reset()
    env.timings.clear()
    env.task.timings.clear()
    t0 = time.perf_counter()
    for _ in range(steps):
        ts = env.step(int(rng.integers(num_actions)))
        if ts.last():
            env.reset()
    wall = time.perf_counter() - t0
    split = {"physics": env.timings["physics"], **dict(env.task.timings)}
    queue.put({"wall": wall, "steps": steps, "split": split})
    env.close()


def run(task: str, task_kwargs: dict, steps: int, workers: int, seed: int = 0) -> dict:
    """Aggregate steps/s and per-step milliseconds by phase over ``workers`` processes."""
    from mjav.envs.worker import one_thread_per_worker

    one_thread_per_worker()
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_run_worker, args=(task, task_kwargs, steps, seed + i, queue)) for i in range(workers)]
    for p in procs:
        p.start()
    results = [queue.get() for _ in procs]
    for p in procs:
        p.join()
    wall = max(r["wall"] for r in results)
    total = sum(r["steps"] for r in results)
    per_step = {}
    for key in results[0]["split"]:
        per_step[key] = 1e3 * statistics.median(r["split"][key] / r["steps"] for r in results)
    per_step["other"] = 1e3 * statistics.median(r["wall"] / r["steps"] for r in results) - sum(per_step.values())
    return {"task": task, "workers": workers, "steps_per_s": total / wall, "ms_per_step": per_step}


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m mjav.bench`` (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", nargs="+", default=["pointgoal"])
    parser.add_argument("--scene", default="apartment_0")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=1, help="repeat each measurement; the median is shown")
    parser.add_argument("--depth-period", type=int, default=5)
    parser.add_argument("--heading-bin", type=float, default=None, help="audio heading bin in degrees (task default 2)")
    parser.add_argument("--table", default="off", choices=["off", "auto", "bake"],
                        help="spectrogram table: off (render; default), auto (use if baked), bake (bake first)")
    args = parser.parse_args(argv)
    print(f"{'task':28s} {'workers':>7s} {'steps/s':>9s}  ms per step (per worker)")
    for task in args.task:
        kw = {"scene": args.scene}
        if task.startswith("audio"):
            kw["spectrogram_table"] = args.table
            if args.heading_bin is not None:
                kw["heading_bin_deg"] = args.heading_bin
        if task == "audiopointgoal_sparse":
            kw["depth_period"] = args.depth_period
        from mjav.suite.navigation_tasks import prepare_task

        prepare_task(task, kw, [args.scene])  # the sensors' bakes here, once, as the trainer does: not in every worker
        for n in args.workers:
            runs = [run(task, kw, args.steps, n) for _ in range(args.repeats)]
            rate = statistics.median(r["steps_per_s"] for r in runs)
            best = min(runs, key=lambda r: abs(r["steps_per_s"] - rate))
            split = "  ".join(f"{k} {v:.3f}" for k, v in best["ms_per_step"].items())
            name = task + (f" T={args.depth_period}" if task == "audiopointgoal_sparse" else "")
            print(f"{name:28s} {n:7d} {rate:9.0f}  {split}", flush=True)


if __name__ == "__main__":
    main()

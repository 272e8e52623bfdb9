"""The memory of one env worker's envs: ``--envs`` envs of ``--task``, each visiting ``--scenes`` training scenes.

An env worker keeps every scene its envs have visited (physics and sensors per env and scene), so
its memory grows with envs x scenes. This builds the same in one process, resets each env and takes
``--steps`` forward steps, and prints one JSON line with the resident memory and the build time.
Runs against whatever mjav is on the path, so two versions compare by running it twice:
    python scripts/measure_worker_memory.py --task audiopointgoal --envs 8 --scenes 6
    git stash && python scripts/measure_worker_memory.py --task audiopointgoal --envs 8 --scenes 6; git stash pop
"""
from __future__ import annotations

import argparse
import json
import os
import time


def resident_mb() -> float:
    """This process's resident memory in MB (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="audiopointgoal")
    ap.add_argument("--envs", type=int, default=8, help="envs of the worker (the trainer's default: 8)")
    ap.add_argument("--scenes", type=int, default=6, help="training scenes each env visits (the catalog has 12)")
    ap.add_argument("--steps", type=int, default=5, help="forward steps per env and scene after its reset")
    args = ap.parse_args(argv)
    os.environ.setdefault("LP_NUM_THREADS", "0")  # as in an env worker (mjav.envs.worker.WORKER_THREAD_VARS)
    from mjav import suite
    from mjav.scenes.catalog import scene_names

    start, t0, envs = resident_mb(), time.perf_counter(), []
    for name in scene_names("train")[:args.scenes]:
        for k in range(args.envs):
            env = suite.load("apartment", args.task, {"scene": name, "seed": k})
            env.reset()
            for _ in range(args.steps):
                env.step(1)
            envs.append(env)
    print(json.dumps({"task": args.task, "envs": args.envs, "scenes": args.scenes, "start_mb": round(start),
                      "resident_mb": round(resident_mb()), "seconds": round(time.perf_counter() - t0, 1)}))


if __name__ == "__main__":
    main()

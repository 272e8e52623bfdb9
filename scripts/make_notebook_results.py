"""Make the small results set the notebooks ship with: scripted policies on one test scene's fixed episodes.

    python scripts/make_notebook_results.py                       # apartment_2, 20 episodes -> notebooks/results
    python scripts/make_notebook_results.py --episodes 5 --out /tmp/results --only pointgoal_greedy

Every number comes from running the suite: each (task, agent) pair runs the split's fixed episodes
(the same episodes for every task) and writes one JSON in ``train/eval.py``'s schema
(``mjav.results`` documents it), plus ``tables.md`` with both reference paper's tables. The agents are scripted
(``mjav.policies``), not learned: the greedy oracle reads the map, so its success does not depend
on the sensors; what the gating changes is the energy. The first audio task bakes the scene's
acoustics (minutes; cached afterwards).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

from mjav import suite
from mjav.policies import GreedyGeodesic, RandomPolicy, StallDepthScheduler, run_episodes
from mjav.results import load_reports, mean_of_episodes, table1, table2

#: file stem -> (task, task_kwargs, agent label, policy factory(seed))
RUNS = {
    "pointgoal_random": ("pointgoal", {}, "random (uniform, all actions)", lambda s: RandomPolicy(s, include_stop=True)),
    "pointgoal_greedy": ("pointgoal", {}, "greedy oracle", lambda s: GreedyGeodesic(seed=s)),
    "pointgoal_stumbling": ("pointgoal", {}, "stumbling oracle (20% random)",
                            lambda s: GreedyGeodesic(epsilon=0.2, seed=s)),
    "audiopointgoal_blind_greedy": ("audiopointgoal_blind", {}, "greedy oracle", lambda s: GreedyGeodesic(seed=s)),
    "audiopointgoal_greedy": ("audiopointgoal", {}, "greedy oracle", lambda s: GreedyGeodesic(seed=s)),
    "audiopointgoal_stumbling": ("audiopointgoal", {}, "stumbling oracle (20% random)",
                                 lambda s: GreedyGeodesic(epsilon=0.2, seed=s)),
    "audiopointgoal_sparse_t2_stumbling": ("audiopointgoal_sparse", {"depth_period": 2},
                                           "stumbling oracle (20% random)", lambda s: GreedyGeodesic(epsilon=0.2, seed=s)),
    "audiopointgoal_sparse_t5_stumbling": ("audiopointgoal_sparse", {"depth_period": 5},
                                           "stumbling oracle (20% random)", lambda s: GreedyGeodesic(epsilon=0.2, seed=s)),
    "audiopointgoal_scheduled_scheduler": ("audiopointgoal_scheduled", {}, "stall scheduler (scripted)",
                                           lambda s: StallDepthScheduler(seed=s)),
    "audiopointgoal_scheduled_random": ("audiopointgoal_scheduled", {}, "random (uniform, all actions)",
                                        lambda s: RandomPolicy(s, include_stop=True)),
}


def sensor_modality(obs_keys: list[str]) -> str:
    """The tables' sensor column, as ``mjav.rl.evaluation.sensor_modality`` writes it."""
    from mjav.rl.evaluation import sensor_modality as from_eval  # one definition for both writers

    return from_eval(obs_keys)


def run(stem: str, scene: str, episodes: int, split: str, seed: int) -> dict:
    """Run one (task, agent) pair over the fixed episodes and return its report."""
    task, task_kwargs, agent, make = RUNS[stem]
    env = suite.load("apartment", task, {"scene": scene, "split": split, "episode_sampling": "fixed",
                                         "num_episodes": episodes, "seed": seed, **task_kwargs})
    t0 = time.perf_counter()
    results = run_episodes(env, make, episodes, seed)
    keys = list(env.observation_spec())
    env.close()
    return {
        "task": task, "agent": agent, "checkpoint": None, "split": split, "num_episodes": len(results),
        "deterministic": True, "sensor_modality": sensor_modality(keys), "task_kwargs": task_kwargs,
        "scene": scene, "policy": stem.rsplit("_", 1)[-1], "seconds": round(time.perf_counter() - t0, 1),
        "generated_by": f"scripts/make_notebook_results.py (git {_git_head()})",
        "mean": mean_of_episodes(results), "episodes": results,
    }


def _git_head() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scene", default="apartment_2", help="a test-split catalog scene (default apartment_2)")
    p.add_argument("--split", default="test")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="notebooks/results")
    p.add_argument("--only", nargs="*", choices=sorted(RUNS), help="run only these pairs")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for stem in args.only or RUNS:
        report = run(stem, args.scene, args.episodes, args.split, args.seed)
        (out / f"{stem}.json").write_text(json.dumps(report, indent=1) + "\n")
        m = report["mean"]
        print(f"{stem}: success {m['success']:.2f}, SPL {m['spl']:.2f}, energy {m.get('energy_joules', 0):.0f} J, "
              f"{report['seconds']} s", flush=True)
    reports = load_reports(out / "*.json")
    oracle = [r for r in reports if r.agent == "greedy oracle"]  # Table 1: one agent per task
    (out / "tables.md").write_text("## Table 1 (greedy oracle)\n\n" + table1(oracle) + "\n## Table 2\n\n"
                                   + table2(reports))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Regenerate every shipped number and figure from the current code, in dependency order.

    python scripts/regenerate.py                 # everything but the training runs (~15-25 min)
    python scripts/regenerate.py --training      # also the quick preset's five seeds (~40 min more)
    python scripts/regenerate.py --only notebook-results figures

Steps (each one command, listed by ``--list``): the shipped episode sets (they depend on the scene
generator), the energy doc's worked example, the scripted-policy results the notebooks read, the
notebook figures, the scene previews, and optionally the quick preset's training results. Tests
compare one cheap part of each with the shipped files, so a change that moves a number fails CI
until this script is rerun. The reference campaign's results are made by ``python -m
train.campaign``, not here (days of training); ``tests/test_reference_results.py`` reruns the first
test episodes of each shipped agent, and docs/campaign.md says how to regenerate an evaluation.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable

#: one preview per split (README shows the first)
PREVIEWS = ("apartment_0", "frl_apartment_3", "apartment_2")
#: step name -> (commands, what they write); run in this order
STEPS: dict[str, tuple[list[list[str]], str]] = {
    "episode-sets": ([[PY, "scripts/make_episode_sets.py"]], "assets/episodes/{val,test}.json.gz"),
    "energy-doc": ([[PY, "scripts/energy_example.py", "--write"]], "docs/energy.md (worked example)"),
    "notebook-results": ([[PY, "scripts/make_notebook_results.py"]], "notebooks/results/*.json, tables.md"),
    "figures": ([[PY, "scripts/run_notebooks.py"]], ("docs/figures/energy_vs_spl.png (notebooks executed; the trained "
                                                    "agents once docs/results/reference has them, the scripted "
                                                    "points then in energy_vs_spl_scripted.png)")),
    "previews": ([[PY, "-m", "mjav.preview", "--scene", s, "--out", f"docs/figures/{s}.png"] for s in PREVIEWS],
                 "docs/figures/<scene>.png (map, RGB and depth views)"),
    "quick-results": ([[PY, "scripts/make_quick_results.py"]], "docs/results/quick_pointgoal (training, 5 seeds)"),
}
TRAINING = {"quick-results"}


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--only", nargs="*", choices=list(STEPS), help="run only these steps")
    p.add_argument("--training", action="store_true", help="include the training steps")
    p.add_argument("--list", action="store_true", help="list the steps and exit")
    args = p.parse_args(argv)
    if args.list:
        for name, (cmds, writes) in STEPS.items():
            shown = "; ".join(" ".join("python" if c == PY else c for c in cmd) for cmd in cmds)
            print(f"{name:17s} {writes}\n{'':17s} {shown}")
        return 0
    names = args.only or [n for n in STEPS if args.training or n not in TRAINING]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    for name in names:
        cmds, writes = STEPS[name]
        t0 = time.perf_counter()
        print(f"== {name}: {writes}", flush=True)
        for cmd in cmds:
            subprocess.run(cmd, cwd=ROOT, env=env, check=True)
        print(f"== {name}: done in {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

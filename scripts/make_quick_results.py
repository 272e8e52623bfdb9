"""Regenerate ``docs/results/quick_pointgoal``: the README's main job over five seeds, trained vs random.

    python scripts/make_quick_results.py                  # seeds 0-4, ~8 min each on 2 idle cores
    python scripts/make_quick_results.py --seeds 0        # only the default seed's files

Each seed runs the README's main-job command (``mjav-train --preset pointgoal --budget quick --eval
100 --seed S``) into a scratch folder. The default seed's config and evaluation files are copied
into the results folder, and ``results.json`` records every seed's figures with the machine and
wall time, and the table between the markers of the folder's README is rewritten from it
(``--table`` prints it; ``--write-readme`` only rewrites the README from ``results.json``).
Runs are deterministic on one machine; another machine's float rounding gives another run, which
is why the range over five seeds is the figure to quote.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "docs" / "results" / "quick_pointgoal"
COMMAND = ["-m", "train.ppo", "--preset", "pointgoal", "--budget", "quick", "--eval", "100"]


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def run_seed(seed: int, scratch: Path) -> dict:
    """Train and evaluate one seed; its summary (success, SPL, progress for trained and random)."""
    t0 = time.perf_counter()
    run = scratch / "pointgoal" / f"quick_s{seed}"
    if (run / "eval_val.json").exists() and (run / "eval_val_random.json").exists():
        minutes = None  # evaluated before (--scratch of an earlier, interrupted regeneration)
    elif (run / "config.yaml").exists():  # trained, its evaluation interrupted: evaluate it now
        for extra in ([], ["--random"]):
            subprocess.run([sys.executable, "-m", "train.eval", str(run), "--episodes", "100", "--split", "val",
                            *extra], check=True)
        minutes = None
    else:
        subprocess.run([sys.executable, *COMMAND, "--seed", str(seed), "--log-dir", str(scratch)], check=True)
        minutes = (time.perf_counter() - t0) / 60
    out = {"seed": seed, "minutes": None if minutes is None else round(minutes, 1), "run": str(run)}
    for name, key in (("eval_val.json", "trained"), ("eval_val_random.json", "random")):
        m = json.loads((run / name).read_text())["mean"]
        out[key] = {"success": m["success"], "spl": m["spl"], "num_steps": m["num_steps"],
                    "progress_m": m["geodesic_start"] - m["distance_to_goal"]}
    return out


def table(results: dict) -> str:
    """The markdown table of ``results.json``."""
    rows = ["| seed | trained success / SPL | progress | mean steps | random success | minutes |",
            "|---|---|---|---|---|---|"]
    for r in results["seeds"]:
        t, rnd = r["trained"], r["random"]
        minutes = "–" if r["minutes"] is None else f"{r['minutes']} (load {r.get('load_average')})"
        rows.append(f"| {r['seed']} | {100 * t['success']:.0f}% / {t['spl']:.3f} | {t['progress_m']:.2f} m | "
                    f"{t['num_steps']:.1f} | {100 * rnd['success']:.0f}% | {minutes} |")
    success = [r["trained"]["success"] for r in results["seeds"]]
    rows.append("")
    rows.append(f"Mean {100 * sum(success) / len(success):.0f}% success over {len(success)} seeds "
                f"({100 * min(success):.0f}-{100 * max(success):.0f}%); {results['machine']}, {results['date']}.")
    return "\n".join(rows) + "\n"


BEGIN, END = "<!-- begin: made by scripts/make_quick_results.py -->", "<!-- end: made by scripts/make_quick_results.py -->"


def write_readme(out: Path, results: dict) -> None:
    """Replace the table between the README's markers with the one of ``results``."""
    path = out / "README.md"
    text = path.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{path}: the markers {BEGIN!r} and {END!r} are missing; add them where the table goes")
    head, rest = text.split(BEGIN, 1)
    path.write_text(head + BEGIN + "\n" + table(results) + rest[rest.index(END):])


def main(argv: list[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2, 3, 4])
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--scratch", help="run folders' root (default a new temporary folder); runs already "
                                     "trained there are only evaluated, so an interrupted regeneration continues")
    p.add_argument("--table", action="store_true", help="print the table of the shipped results.json and exit")
    p.add_argument("--write-readme", action="store_true", help="rewrite the README's table from results.json and exit")
    args = p.parse_args(argv)
    out = Path(args.out)
    if args.table or args.write_readme:
        results = json.loads((out / "results.json").read_text())
        print(table(results))
        if args.write_readme:
            write_readme(out, results)
        return 0
    scratch = Path(args.scratch) if args.scratch else Path(tempfile.mkdtemp(prefix="mjav-quick-"))
    results = {"command": "mjav-train --preset pointgoal --budget quick --eval 100 --seed S",
               "machine": f"{os.cpu_count()} cores, {_cpu()}", "date": time.strftime("%Y-%m-%d"), "seeds": []}
    for seed in args.seeds:
        r = run_seed(seed, scratch)
        r["load_average"] = round(os.getloadavg()[0], 1) if hasattr(os, "getloadavg") else None
        results["seeds"] = [x for x in results["seeds"] if x["seed"] != seed] + [r]
        print(f"seed {seed}: trained {r['trained']['success']:.2f} / {r['trained']['spl']:.3f}, "
              f"random {r['random']['success']:.2f}, {r['minutes']} min", flush=True)
        if seed == 0:
            run = Path(r["run"])
            for name in ("config.yaml", "eval_val.json", "eval_val.md", "eval_val_random.json", "eval_val_random.md"):
                shutil.copyfile(run / name, out / name)
        # written after every seed, so an interrupted regeneration keeps the seeds it finished
        shipped = {**results, "seeds": [{k: v for k, v in x.items() if k != "run"} for x in results["seeds"]]}
        (out / "results.json").write_text(json.dumps(shipped, indent=1) + "\n")
        write_readme(out, shipped)
    print(table(shipped))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

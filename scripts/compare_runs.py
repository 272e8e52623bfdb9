"""Two training runs side by side at equal iterations: the per-episode metrics their tensorboard logs hold.

    python scripts/compare_runs.py RUN_A RUN_B                  # means over windows of 25 iterations
    python scripts/compare_runs.py RUN_A RUN_B --window 10 --upto 176

A run is a run folder (``mjav-train`` or ``train.campaign``: its ``events.out.tfevents.*`` files; a
resumed run appends new files, which are read in order, the later value winning for an iteration).
docs/campaign.md compares the campaign's first audiopointgoal run (the reference paper's PPO) with
the run under the protocol's mini-batches and polar GPS this way.
"""
from __future__ import annotations

import argparse
from pathlib import Path

#: the columns: tensorboard tag -> short name
METRICS = {"Metrics/success": "success", "Metrics/spl": "SPL", "Metrics/distance_to_goal": "left (m)",
           "Metrics/path_length": "walked (m)", "Train/mean_episode_length": "steps",
           "Train/mean_reward": "return", "Loss/entropy": "entropy"}


def read_scalars(run: Path) -> dict[str, dict[int, float]]:
    """tag -> {iteration: value} over every event file of ``run`` (oldest file first)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    files = sorted(Path(run).glob("events.out.tfevents.*"), key=lambda p: p.stat().st_mtime)
    if not files:
        raise SystemExit(f"compare_runs: no tensorboard event files in {run} (is it a run folder?)")
    out: dict[str, dict[int, float]] = {}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            for s in acc.Scalars(tag):
                out.setdefault(tag, {})[s.step] = s.value
    return out


def windows(a: dict, b: dict, window: int, upto: int | None) -> list[list[str]]:
    """Rows: the iteration window, then (A, B) window means for each metric ('-' where a run has none)."""
    last = max(max(a.get("Loss/entropy", {0: 0})), max(b.get("Loss/entropy", {0: 0})))
    last = min(last, upto) if upto is not None else last
    rows = []
    for lo in range(0, last + 1, window):
        hi = min(lo + window - 1, last)
        row = [f"{lo}-{hi}"]
        for tag in METRICS:
            for run in (a, b):
                vals = [v for i, v in run.get(tag, {}).items() if lo <= i <= hi]
                row.append(f"{sum(vals) / len(vals):.3f}" if vals else "-")
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run_a", type=Path)
    p.add_argument("run_b", type=Path)
    p.add_argument("--window", type=int, default=25, help="iterations per row (default 25)")
    p.add_argument("--upto", type=int, help="last iteration to show (default: the longer run's last)")
    args = p.parse_args(argv)
    a, b = read_scalars(args.run_a), read_scalars(args.run_b)
    head = ["iterations"] + [f"{name} {side}" for name in METRICS.values() for side in ("A", "B")]
    print(f"A = {args.run_a}\nB = {args.run_b}\n")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for row in windows(a, b, args.window, args.upto):
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()

"""Where an evaluation's episodes ended: how far from the goal its agent stopped, and how many ran out of steps.

    python scripts/stop_distances.py docs/results/reference/audiopointgoal/eval_test.json
    python scripts/stop_distances.py A.json B.json --radius 0.2 --max-steps 500

Reads ``mjav-eval`` reports (their per-episode ``distance_to_goal`` and ``num_steps``) and prints, per
report: success, SPL, the episodes that stopped inside the success radius, just outside it (up to
``--radius`` + 0.1 m: the near misses, from where no single 0.5 m step lands inside), farther, and
those that used all ``--max-steps``; then the stopped episodes per distance bin, and the near misses
per scene, and what success and SPL would have been with ``--radius`` as the success radius (the
report's own at the protocol's 0.2 m). docs/campaign.md ("The stop just outside the goal") quotes it.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: stop-distance bin edges in metres, beyond the radius's own bins
BINS = (0.0, 0.1, 0.15, 0.2, 0.225, 0.25, 0.275, 0.3, 0.4, 0.5, 1.0, np.inf)


def summary(report: dict, radius: float, max_steps: int) -> dict:
    """Counts of a report's episodes by how they ended (see the module docstring)."""
    eps = report["episodes"]
    dist = np.array([float(e["distance_to_goal"]) for e in eps])
    stopped = np.array([float(e["num_steps"]) < max_steps for e in eps])
    near = stopped & (dist > radius) & (dist <= radius + 0.1)
    scenes: dict[str, int] = {}
    for e, n in zip(eps, near):
        scene = e.get("scene") or str(e.get("episode_id", "?")).split(":")[0]  # the oracle's episodes: id only
        scenes[scene] = scenes.get(scene, 0) + int(n)
    inside = stopped & (dist <= radius)
    # what success and SPL would have been with this radius (the report's own at the protocol's 0.2 m)
    geodesic = np.array([float(e["geodesic_start"]) for e in eps])
    path = np.array([float(e["path_length"]) for e in eps])
    spl_at_radius = inside * geodesic / np.maximum(np.maximum(path, geodesic), 1e-9)
    return {
        "success_at_radius": float(inside.mean()), "spl_at_radius": float(spl_at_radius.mean()),
        "episodes": len(eps), "success": float(np.mean([e["success"] for e in eps])),
        "spl": float(np.mean([e["spl"] for e in eps])),
        "inside": int(inside.sum()), "near_miss": int(near.sum()),
        "farther": int((stopped & (dist > radius + 0.1)).sum()), "out_of_steps": int((~stopped).sum()),
        "histogram": np.histogram(dist[stopped], bins=BINS)[0].tolist(), "near_miss_by_scene": scenes,
    }


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("reports", type=Path, nargs="+")
    p.add_argument("--radius", type=float, default=0.2, help="success distance, m (default 0.2, the protocol's)")
    p.add_argument("--max-steps", type=int, default=500, help="episode step limit (default 500)")
    args = p.parse_args(argv)
    for path in args.reports:
        try:
            s = summary(json.loads(path.read_text()), args.radius, args.max_steps)
        except (OSError, ValueError, KeyError) as exc:
            raise SystemExit(f"stop_distances: {path} is not a readable mjav-eval report ({exc!r})") from None
        print(f"{path}: {s['episodes']} episodes, success {s['success']:.3f}, SPL {s['spl']:.3f}; stopped within "
              f"{args.radius:g} m {s['inside']}, {args.radius:g}-{args.radius + 0.1:g} m {s['near_miss']}, farther "
              f"{s['farther']}; out of steps {s['out_of_steps']}")
        print(f"  with a success radius of {args.radius:g} m: success {s['success_at_radius']:.3f}, "
              f"SPL {s['spl_at_radius']:.3f}")
        print("  stopped at (m): " + ", ".join(f"{lo:g}-{hi:g} {n}" for lo, hi, n in zip(BINS, BINS[1:], s["histogram"])))
        print("  near misses by scene: " + ", ".join(f"{k} {v}" for k, v in sorted(s["near_miss_by_scene"].items())))


if __name__ == "__main__":
    main()

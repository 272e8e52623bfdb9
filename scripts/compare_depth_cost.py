"""128² depth frame cost of old vs new catalog scenes, interleaved in one process (shared hosts drift).

The old scenes are read from another cache's scene folders, built by the old generator from a
checkout of it (``git worktree add /tmp/v1 6aa605d``, then ``PYTHONPATH=/tmp/v1 MJAV_CACHE=/tmp/old
python scripts/measure_scene_costs.py``, and ``--old-scenes /tmp/old/scenes``); both are
rendered by this tree's MJCF build and depth sensor, which for scenes under the visual triangle
budget is the old pipeline exactly. Per scene: the same 4 episode starts for each version (a
seeded sampler on each version's own navgrid), alternately, ``--rounds`` times 5 frames; medians.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import mjav  # noqa: F401  (selects the headless GL backend before mujoco loads)
import numpy as np


def main() -> None:
    from mjav.scenes.catalog import CATALOG
    from mjav.scenes.scene import Scene
    from mjav.sensors.depth import DepthSensor
    from mjav.suite.physics import NavPhysics, scene_bundle

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old-scenes", required=True, help="folder of the old generator's scene folders")
    ap.add_argument("--scenes", nargs="+", default=None)
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args()
    ratios = []
    for name in args.scenes or list(CATALOG):
        setups = {}
        for tag, ref in (("old", Scene.load(Path(args.old_scenes) / name)), ("new", name)):
            bundle = scene_bundle(ref)
            physics = NavPhysics(bundle)
            rng = np.random.default_rng(0)
            setups[tag] = (physics, DepthSensor(physics.model, 128, 128), [bundle.sampler.sample(rng) for _ in range(4)],
                           int(physics.model.mesh_facenum.sum()), [])
        for _ in range(args.rounds):
            for physics, sensor, eps, _, times in setups.values():
                for ep in eps:
                    physics.set_robot_pose(*ep.start_position, ep.start_yaw)
                    sensor.observe(physics)
                    t = time.perf_counter()
                    for _ in range(5):
                        sensor.observe(physics)
                    times.append((time.perf_counter() - t) / 5)
        old, new = (1e3 * float(np.median(setups[k][4])) for k in ("old", "new"))
        ratios.append(new / old)
        print(json.dumps({"scene": name, "old_ms": round(old, 3), "new_ms": round(new, 3), "ratio": round(new / old, 2),
                          "old_rendered_triangles": setups["old"][3], "new_rendered_triangles": setups["new"][3]}), flush=True)
        for _, sensor, *_ in setups.values():
            sensor.close()
    print(json.dumps({"median_ratio": round(float(np.median(ratios)), 2), "max_ratio": round(float(np.max(ratios)), 2)}))


if __name__ == "__main__":
    main()

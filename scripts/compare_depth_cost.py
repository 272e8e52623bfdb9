"""128² depth frame cost of old vs new catalog scenes, interleaved in one process (shared hosts drift).

The old scenes are read from another cache's scene folders, built by the old generator from a
checkout of it (``git worktree add /tmp/v1 6aa605d``, then ``PYTHONPATH=/tmp/v1 MJAV_CACHE=/tmp/old
python scripts/measure_scene_costs.py``, and ``--old-scenes /tmp/old/scenes/1``); both are
rendered by this tree's MJCF build and depth sensor, which for scenes under the visual triangle
budget is the old pipeline exactly. Per scene: the same 4 episode starts for each version (a
seeded sampler on each version's own navgrid), alternately, ``--rounds`` times 5 frames; medians.
``old`` and ``new`` draw the model's own per-colour geoms (``DepthSensor(merged=False)``, the
pipeline before the merged depth copy); ``merged`` is the new scene with today's default sensor
(one mesh), ``--tile-size`` adds a tiled copy with frustum culling. ``--max-visual-triangles``
rebuilds the new scenes with another triangle budget (how far the budget could go within 2x).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import mjav  # noqa: F401  (selects the headless GL backend before mujoco loads)
import numpy as np


def main() -> None:
    from mjav.mjcf.build import BuildConfig
    from mjav.scenes.catalog import CATALOG
    from mjav.scenes.scene import Scene
    from mjav.sensors.depth import DepthSensor
    from mjav.suite.physics import NavPhysics, scene_bundle

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old-scenes", required=True, help="folder of the old generator's scene folders")
    ap.add_argument("--scenes", nargs="+", default=None)
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--tile-size", type=float, default=0.0, help="also time a tiled, culled copy (m; 0: no)")
    ap.add_argument("--max-visual-triangles", type=int, default=None, help="the new scenes' budget")
    args = ap.parse_args()
    new_build = BuildConfig() if args.max_visual_triangles is None else BuildConfig(
        max_visual_triangles=args.max_visual_triangles)
    variants = [("old", "old", {"merged": False}), ("new", "new", {"merged": False}), ("merged", "new", {})]
    if args.tile_size > 0:
        variants.append(("tiled", "new", {"tile_size": args.tile_size}))
    ratios = {tag: [] for tag, *_ in variants[1:]}
    for name in args.scenes or list(CATALOG):
        built, setups = {}, {}
        for version, ref, build in (("old", Scene.load(Path(args.old_scenes) / name), BuildConfig()),
                                    ("new", name, new_build)):
            bundle = scene_bundle(ref)
            built[version] = (NavPhysics(bundle, build), bundle)
        for tag, version, kwargs in variants:
            physics, bundle = built[version]
            rng = np.random.default_rng(0)
            setups[tag] = (physics, DepthSensor(physics.model, 128, 128, **kwargs),
                           [bundle.sampler.sample(rng) for _ in range(4)], int(physics.model.mesh_facenum.sum()), [])
        for _ in range(args.rounds):
            for physics, sensor, eps, _, times in setups.values():
                for ep in eps:
                    physics.set_robot_pose(*ep.start_position, ep.start_yaw)
                    sensor.observe(physics)
                    t = time.perf_counter()
                    for _ in range(5):
                        sensor.observe(physics)
                    times.append((time.perf_counter() - t) / 5)
        ms = {tag: 1e3 * float(np.median(setup[4])) for tag, setup in setups.items()}
        row = {"scene": name, **{f"{tag}_ms": round(v, 3) for tag, v in ms.items()}}
        for tag in ratios:
            ratios[tag].append(ms[tag] / ms["old"])
            row[f"{tag}_ratio"] = round(ms[tag] / ms["old"], 2)
        row.update(old_rendered_triangles=setups["old"][3], new_rendered_triangles=setups["new"][3])
        print(json.dumps(row), flush=True)
        for _, sensor, *_ in setups.values():
            sensor.close()
    print(json.dumps({f"{tag}_{stat}_ratio": round(float(f(r)), 2) for tag, r in ratios.items()
                      for stat, f in (("median", np.median), ("max", np.max))}))


if __name__ == "__main__":
    main()

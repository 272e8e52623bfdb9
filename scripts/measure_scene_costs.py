"""Per catalog scene: triangles, generation time, navigable area, checks, and the 128² depth cost.

Runs against whatever mjav is on the path, so old and new generators are compared by running it
twice, alternately, on the same machine (the host is shared: quote medians and ratios per run):
    PYTHONPATH=/tmp/v1 MJAV_CACHE=/tmp/old python scripts/measure_scene_costs.py --scenes room_0
Prints one JSON line per scene. Depth: a DepthSensor at 128 x 128 rendering the robot's camera at
``--poses`` episode starts, ``--frames`` frames each after one warm-up frame; the per-frame median.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy import ndimage


def measure(name: str, poses: int, frames: int) -> dict:
    from mjav.scenes.catalog import CATALOG
    from mjav.scenes.generator import generate_apartment
    from mjav.sensors.depth import DepthSensor
    from mjav.suite.physics import NavPhysics, scene_bundle

    seed, opts = CATALOG[name]
    t0 = time.perf_counter()
    generate_apartment(seed, name=name, **opts)
    gen_s = time.perf_counter() - t0
    bundle = scene_bundle(name)
    grid = bundle.navgrid
    _, n_free = ndimage.label(grid.free, structure=np.ones((3, 3)))
    _, n_nav = ndimage.label(grid.navigable)
    field = grid.distance_field(bundle.goals[0])
    physics = NavPhysics(bundle)
    sensor = DepthSensor(physics.model, 128, 128)
    rng = np.random.default_rng(0)
    times = []
    for _ in range(poses):
        ep = bundle.sampler.sample(rng)
        physics.set_robot_pose(*ep.start_position, ep.start_yaw)
        sensor.observe(physics)
        for _ in range(frames):
            t = time.perf_counter()
            sensor.observe(physics)
            times.append(time.perf_counter() - t)
    sensor.close()
    n_obstacles = sum(1 for i in range(physics.model.ngeom) if physics.model.geom(i).name.startswith("obstacle_"))
    return {"scene": name, "triangles": int(len(bundle.scene.faces)), "gen_s": round(gen_s, 3),
            "navigable_m2": round(float(grid.navigable.sum() * grid.cell ** 2), 2),
            "free_components": int(n_free), "navigable_components": int(n_nav),
            "all_geodesics_finite": bool(np.isfinite(field[grid.navigable]).all()),
            "collision_boxes": n_obstacles, "visual_geoms": int(physics.model.ngeom - n_obstacles),
            "depth_ms_median": round(1e3 * float(np.median(times)), 3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenes", nargs="+", default=None, help="catalog names (default: all)")
    ap.add_argument("--poses", type=int, default=5)
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args()
    from mjav.scenes.catalog import CATALOG

    for name in args.scenes or list(CATALOG):
        print(json.dumps(measure(name, args.poses, args.frames)), flush=True)


if __name__ == "__main__":
    main()

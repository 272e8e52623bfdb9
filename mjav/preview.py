"""Scene preview: a top-down map with the navigable grid, goals and an episode, beside RGB and depth
frames from the robot's camera at three poses (one per large room).

    python -m mjav.preview --scene apartment_0 --out apartment_0.png
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def top_down_image(navgrid) -> np.ndarray:
    """RGB uint8 image (rows = +y up when shown with origin='lower') of free and navigable space."""
    img = np.full(navgrid.shape + (3,), 40, np.uint8)  # walls / outside: dark
    img[navgrid.free] = (170, 170, 170)  # free floor the robot's centre cannot reach
    img[navgrid.navigable] = (235, 235, 235)  # navigable
    return img


def draw_map(ax, bundle, episode=None, path: np.ndarray | None = None, colors=None) -> None:
    """Draw a scene's map on a matplotlib axis in world coordinates."""
    grid = bundle.navgrid
    h, w = grid.shape
    extent = [grid.origin[0], grid.origin[0] + w * grid.cell, grid.origin[1], grid.origin[1] + h * grid.cell]
    ax.imshow(top_down_image(grid), origin="lower", extent=extent, interpolation="nearest")
    for room in bundle.scene.meta.get("layout", {}).get("rooms", []):
        rect = room.get("rect")
        if rect is not None and len(rect) == 4:
            x0, y0, x1, y1 = rect
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, room.get("type", ""), ha="center", va="center", fontsize=7,
                    color="tab:blue", alpha=0.8)
    ax.scatter(bundle.goals[:, 0], bundle.goals[:, 1], s=6, c="tab:orange", label="goal candidates")
    if episode is not None:
        sx, sy = episode.start_position
        ax.arrow(sx, sy, 0.4 * np.cos(episode.start_yaw), 0.4 * np.sin(episode.start_yaw), width=0.05,
                 color="tab:green", length_includes_head=True)
        ax.scatter([episode.goal_position[0]], [episode.goal_position[1]], s=80, marker="*", c="tab:red", label="goal")
    if path is not None and len(path) > 1:
        if colors is None:
            ax.plot(path[:, 0], path[:, 1], "-", color="tab:purple", lw=1.5)
        else:
            for i in range(len(path) - 1):
                ax.plot(path[i:i + 2, 0], path[i:i + 2, 1], "-", color=colors[i], lw=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def camera_poses(bundle, n: int = 3) -> list[tuple[float, float, float]]:
    """Robot poses (x, y, yaw) looking across the ``n`` largest rooms from a navigable spot near a corner."""
    grid = bundle.navgrid
    rooms = sorted((r for r in bundle.scene.meta.get("layout", {}).get("rooms", []) if r["type"] != "corridor"),
                   key=lambda r: -(r["rect"][2] - r["rect"][0]) * (r["rect"][3] - r["rect"][1]))
    poses = []
    for room in rooms[:n]:
        x0, y0, x1, y1 = room["rect"]
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        corner = np.array([x0 + 0.2 * (x1 - x0), y0 + 0.2 * (y1 - y0)])
        x, y = grid.to_world(grid.snap(corner))
        poses.append((float(x), float(y), float(np.arctan2(cy - y, cx - x))))
    while len(poses) < n:  # scans have no layout: episode starts instead
        ep = bundle.sampler.sample(np.random.default_rng(len(poses)))
        poses.append((*map(float, ep.start_position), float(ep.start_yaw)))
    return poses


def camera_views(physics, poses, size: int = 128) -> list[tuple[np.ndarray, np.ndarray]]:
    """(RGB uint8, depth m) from the robot's camera at each pose, as the depth sensor sees the scene."""
    import mujoco

    from mjav.robot.base import DEPTH_CAMERA, GROUP_SCENE_VISUAL
    from mjav.sensors.depth import DepthSensor

    sensor = DepthSensor(physics.model, size, size)
    renderer = mujoco.Renderer(physics.model, size, size)
    light = physics.model.vis.headlight  # the model has no lights: brighten the headlight for people
    light.ambient[:], light.diffuse[:] = (0.45, 0.45, 0.45), (0.55, 0.55, 0.55)
    option = mujoco.MjvOption()
    option.geomgroup[:] = 0
    option.geomgroup[GROUP_SCENE_VISUAL] = 1  # the scene only, never the robot's own body
    views = []
    for x, y, yaw in poses:
        physics.set_robot_pose(x, y, yaw)
        depth = sensor.observe(physics)[..., 0]
        renderer.update_scene(physics.data, camera=DEPTH_CAMERA, scene_option=option)
        views.append((renderer.render().copy(), depth))
    renderer.close()
    sensor.close()
    return views


def preview(scene: str, out: str | Path, seed: int = 0, size: int = 128) -> Path:
    """Write a PNG: the scene's map with an episode and three camera poses, and RGB + depth at each pose."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mjav.suite.physics import NavPhysics, scene_bundle

    bundle = scene_bundle(scene)
    episode = bundle.sampler.sample(np.random.default_rng(seed))
    physics = NavPhysics(bundle)
    poses = camera_poses(bundle)
    views = camera_views(physics, poses, size)
    fig = plt.figure(figsize=(16, 6.5))
    grid = fig.add_gridspec(2, 1 + len(views), width_ratios=[2.6] + [1] * len(views))
    ax = fig.add_subplot(grid[:, 0])
    draw_map(ax, bundle, episode)
    for i, (x, y, yaw) in enumerate(poses):
        ax.arrow(x, y, 0.5 * np.cos(yaw), 0.5 * np.sin(yaw), width=0.06, color="tab:cyan", length_includes_head=True)
        ax.text(x, y, f" {i + 1}", color="tab:cyan", fontsize=10, fontweight="bold")
    s = bundle.scene
    ax.set_title(f"{s.name} ({s.split}): {len(s.faces)} triangles, navigable "
                 f"{bundle.navgrid.navigable.sum() * bundle.navgrid.cell ** 2:.0f} m², "
                 f"geodesic {episode.geodesic_distance:.1f} m", fontsize=9)
    ax.legend(loc="upper right", fontsize=7)
    for i, (rgb, depth) in enumerate(views):
        a = fig.add_subplot(grid[0, 1 + i])
        a.imshow(rgb)
        a.set_title(f"camera {i + 1}: RGB", fontsize=9)
        a.axis("off")
        a = fig.add_subplot(grid[1, 1 + i])
        im = a.imshow(depth, cmap="viridis", vmin=0, vmax=6)
        a.set_title(f"camera {i + 1}: depth {size}² (m)", fontsize=9)
        a.axis("off")
    fig.colorbar(im, ax=a, fraction=0.046)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m mjav.preview --scene NAME --out FILE.png``."""
    parser = argparse.ArgumentParser(description="Write a PNG preview of a scene: map + RGB and depth camera frames.")
    parser.add_argument("--scene", default="apartment_0", help="catalog name or scene folder")
    parser.add_argument("--out", default="preview.png")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=int, default=128, help="camera frame side in pixels (default 128, as the task)")
    args = parser.parse_args(argv)
    print(preview(args.scene, args.out, args.seed, args.size))


if __name__ == "__main__":
    main()

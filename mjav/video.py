"""Episode videos: the top-down map and path (coloured by depth on/off), the depth frame and both ears'
spectrograms, one frame per observation, as MP4 or GIF.

    python -m mjav.video --task audiopointgoal_scheduled --scene apartment_0 --policy scheduler --out episode.mp4

``record_episode`` runs one episode and keeps what the plots need (an ``EpisodeRecord``);
``render_frames`` and ``write_video`` turn a record into images. Frame ``i`` shows observation
``i`` (0 = the reset) and the action taken after it, so a video has ``num_steps + 1`` frames.
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from mjav.scenes.episodes import Episode

log = logging.getLogger(__name__)

#: Path colours: a step taken while the depth camera was on / off.
DEPTH_ON_COLOR, DEPTH_OFF_COLOR = "#e7298a", "#1f78b4"


@dataclass
class EpisodeRecord:
    """What happened in one episode, per observation (T + 1 rows) or per action (T rows).

    ``depth`` holds the depth observations (zeros while off), ``spectrogram`` the audio ones;
    ``loudness`` is each ear's RMS level (dB re full scale) at every pose; ``energy`` the episode's
    cumulative joules after each observation (NaN without an energy account).
    """

    task: str
    scene: str
    policy: str
    episode: Episode
    poses: np.ndarray  # (T+1, 3) x, y, yaw
    actions: np.ndarray  # (T,) int
    depth_on: np.ndarray  # (T+1,) bool
    geodesic: np.ndarray  # (T+1,) m to the goal
    collisions: np.ndarray  # (T,) bool: the action touched an obstacle
    rewards: np.ndarray  # (T,)
    energy: np.ndarray  # (T+1,) J, cumulative
    metrics: dict = field(default_factory=dict)
    depth: np.ndarray | None = None  # (T+1, H, W) m
    spectrogram: np.ndarray | None = None  # (T+1, 65, 26, 2)
    loudness: np.ndarray | None = None  # (T+1, 2) dB

    @property
    def num_steps(self) -> int:
        return int(len(self.actions))

    def action_name(self, i: int) -> str:
        """Readable name of action ``i`` ("forward", "left+depth", ...)."""
        from mjav.suite.navigation import action_name

        return action_name(int(self.actions[i]))


def _loudness(env) -> np.ndarray | None:
    sensor = env.task.sensors(env.physics).get("spectrogram")
    if sensor is None or not hasattr(sensor, "audio"):
        return None
    x, y, yaw = env.physics.robot_pose()
    return sensor.audio.loudness(sensor.source, (x, y), yaw)


def record_episode(env, policy, max_steps: int | None = None, keep_frames: bool = True) -> EpisodeRecord:
    """Reset ``env``, run ``policy`` until the episode ends (or ``max_steps`` actions) and record it.

    Args:
      env: a ``mjav.suite`` environment.
      policy: an object with ``reset(env)`` and ``act(time_step, env) -> int`` (``mjav.policies``).
      max_steps: stop recording after this many actions even if the episode goes on.
      keep_frames: keep depth frames and spectrograms (videos need them; metrics loops do not).
    """
    ts = env.reset()
    policy.reset(env)
    goal = np.asarray(env.episode.goal_position, np.float64)
    poses, actions, on, geo, coll, rewards, energy = [], [], [], [], [], [], []
    depth, spec, loud = [], [], []
    prev_collisions = 0.0

    def observe(ts) -> None:
        obs, physics = ts.observation, env.physics
        poses.append(physics.robot_pose())
        geo.append(physics.navgrid.geodesic_distance(physics.robot_position(), goal))
        on.append(bool(obs["depth_on"][0] > 0.5) if "depth_on" in obs else "depth" in obs)
        energy.append(env.metrics().get("energy_joules", np.nan))
        if keep_frames and "depth" in obs:
            depth.append(np.array(obs["depth"][..., 0]))
        if keep_frames and "spectrogram" in obs and obs["spectrogram"].ndim == 3:
            spec.append(np.array(obs["spectrogram"]))
        level = _loudness(env)
        if level is not None:
            loud.append(level)

    observe(ts)
    while not ts.last() and (max_steps is None or len(actions) < max_steps):
        a = int(policy.act(ts, env))
        ts = env.step(a)
        actions.append(a)
        rewards.append(ts.reward)
        collisions = env.metrics().get("collisions", 0.0)
        coll.append(collisions > prev_collisions)
        prev_collisions = collisions
        observe(ts)
    return EpisodeRecord(
        task=env.task.name, scene=env.episode.scene, policy=getattr(policy, "name", type(policy).__name__),
        episode=env.episode, poses=np.array(poses, np.float64), actions=np.array(actions, np.int64),
        depth_on=np.array(on, bool), geodesic=np.array(geo, np.float64), collisions=np.array(coll, bool),
        rewards=np.array(rewards, np.float64), energy=np.array(energy, np.float64), metrics=dict(env.metrics()),
        depth=np.stack(depth) if depth else None, spectrogram=np.stack(spec) if spec else None,
        loudness=np.array(loud) if loud else None)


def path_colors(record: EpisodeRecord) -> list[str]:
    """Colour of each path segment: segment ``i`` (pose i -> i+1) by whether observation ``i`` had depth."""
    return [DEPTH_ON_COLOR if on else DEPTH_OFF_COLOR for on in record.depth_on[:-1]]


class _FrameRenderer:
    """A matplotlib figure built once; each frame only updates its artists."""

    def __init__(self, record: EpisodeRecord, bundle, dpi: int = 80) -> None:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure
        from matplotlib.lines import Line2D
        from matplotlib.patches import Circle

        from mjav.preview import draw_map

        self.r = record
        # 12.8 x 7.2 in: a dpi that is a multiple of 20 gives sizes divisible by 16 (what H.264 wants)
        fig = Figure(figsize=(12.8, 7.2), dpi=dpi)
        FigureCanvasAgg(fig)  # an Agg canvas of its own: no pyplot, no change to the global backend
        gs = fig.add_gridspec(2, 3, width_ratios=[2.2, 1, 1], height_ratios=[1.1, 1], left=0.05, right=0.98,
                              bottom=0.08, top=0.9, wspace=0.25, hspace=0.3)
        self.fig = fig
        ax_map = fig.add_subplot(gs[:, 0])
        draw_map(ax_map, bundle, record.episode)
        handles = [Line2D([], [], color=DEPTH_ON_COLOR, lw=2, label="depth on"),
                   Line2D([], [], color=DEPTH_OFF_COLOR, lw=2, label="depth off")]
        ax_map.legend(handles=handles, loc="upper right", fontsize=7)
        self.path = LineCollection([], linewidths=2)
        ax_map.add_collection(self.path, autolim=False)
        self.body = Circle((0, 0), 0.18, fc="none", ec="k", lw=1.5)
        ax_map.add_patch(self.body)
        (self.nose,) = ax_map.plot([], [], "k-", lw=1.5)
        self.segments = np.stack([record.poses[:-1, :2], record.poses[1:, :2]], 1)
        self.colors = path_colors(record)
        ax_depth = fig.add_subplot(gs[0, 1:])
        ax_depth.set_axis_off()
        cmap = matplotlib.colormaps["viridis"].with_extremes(bad="0.55")  # grey where the camera is off
        shape = record.depth.shape[1:] if record.depth is not None else (2, 2)
        self.depth_im = ax_depth.imshow(np.ma.masked_array(np.zeros(shape), mask=True), cmap=cmap, vmin=0.0, vmax=10.0)
        self.depth_off = np.ma.masked_array(np.zeros(shape), mask=True)
        self.depth_label = ax_depth.text(0.5, 0.5, "", transform=ax_depth.transAxes, ha="center", va="center",
                                         fontsize=18, color="white", weight="bold")
        ax_depth.set_title("depth (m, 0-10)" if record.depth is not None else "no depth sensor", fontsize=9)
        self.spec_ims, self.spec_titles = [], []
        vmax = float(record.spectrogram.max()) if record.spectrogram is not None else 1.0
        for ear, name in enumerate(("left", "right")):
            ax = fig.add_subplot(gs[1, 1 + ear])
            if record.spectrogram is None:
                ax.set_axis_off()
                ax.text(0.5, 0.5, "no audio sensor" if ear == 0 else "", ha="center", va="center", fontsize=10,
                        transform=ax.transAxes)
                continue
            blank = np.zeros((65, 26))
            self.spec_ims.append(ax.imshow(blank, origin="lower", aspect="auto", cmap="magma", vmin=0.0,
                                           vmax=max(vmax, 1e-6)))
            ax.set_xlabel("frame", fontsize=7)
            ax.set_ylabel("frequency bin", fontsize=7)
            ax.tick_params(labelsize=6)
            self.spec_titles.append(ax.set_title(f"{name} ear", fontsize=9))
        self.header = fig.suptitle("", fontsize=10, x=0.05, ha="left")
        # blitting: draw the static parts (map, axes, labels) once, then only what changes per frame
        self.dynamic = [self.path, self.body, self.nose, self.depth_im, self.depth_label, *self.spec_ims,
                        *self.spec_titles, self.header]
        for artist in self.dynamic:
            artist.set_animated(True)
        fig.canvas.draw()
        self.background = fig.canvas.copy_from_bbox(fig.bbox)

    def frame(self, i: int) -> np.ndarray:
        """RGB uint8 (H, W, 3) image of observation ``i``."""
        r = self.r
        self.path.set_segments(self.segments[:i])
        self.path.set_colors(self.colors[:i])
        x, y, yaw = r.poses[i]
        self.body.center = (x, y)
        self.nose.set_data([x, x + 0.35 * np.cos(yaw)], [y, y + 0.35 * np.sin(yaw)])
        if r.depth is not None:
            on = bool(r.depth_on[i])
            self.depth_im.set_data(r.depth[i] if on else self.depth_off)
            self.depth_label.set_text("" if on else "depth off")
        if r.spectrogram is not None:
            for ear in range(2):
                self.spec_ims[ear].set_data(r.spectrogram[i, :, :, ear])
                if r.loudness is not None:
                    self.spec_titles[ear].set_text(f"{('left', 'right')[ear]} ear, {r.loudness[i, ear]:.0f} dB")
        self.header.set_text(self._header(i))
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        for artist in self.dynamic:
            self.fig.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def _header(self, i: int) -> str:
        r = self.r
        nxt = r.action_name(i) if i < r.num_steps else "(end)"
        text = (f"{r.task} | {r.scene} | policy {r.policy} | step {i}/{r.num_steps} | next: {nxt} | "
                f"geodesic {r.geodesic[i]:.2f} m")
        if np.isfinite(r.energy[i]):
            text += f" | energy {r.energy[i]:.0f} J"
        if i > 0 and r.collisions[i - 1]:
            text += " | COLLISION"
        if i == r.num_steps and r.metrics:
            text += f"\nsuccess {r.metrics.get('success', 0):.0f}, SPL {r.metrics.get('spl', 0):.2f}"
            if "depth_on_rate" in r.metrics:
                text += f", depth on-rate {r.metrics['depth_on_rate']:.2f}"
        return text


def render_frames(record: EpisodeRecord, bundle, dpi: int = 80) -> Iterator[np.ndarray]:
    """Yield the ``num_steps + 1`` RGB frames of a record (``bundle``: the scene's ``SceneBundle``)."""
    renderer = _FrameRenderer(record, bundle, dpi)
    for i in range(record.num_steps + 1):
        yield renderer.frame(i)


def write_video(record: EpisodeRecord, bundle, path: str | Path, fps: float = 4.0, dpi: int | None = None) -> Path:
    """Write a record as MP4 (H.264) or, for a ``.gif`` path, an animated GIF; returns the path.

    ``dpi`` sets the size (12.8 x 7.2 in): default 80 (1024 x 576) for MP4, 50 (640 x 360) for GIF.
    An MP4's dpi is rounded to a multiple of 20, so both sides divide by 16 as H.264 needs.
    """
    import imageio.v2 as imageio

    path = Path(path)
    if not fps > 0:
        raise ValueError(f"write_video: fps must be > 0, got {fps}")
    path.parent.mkdir(parents=True, exist_ok=True)
    gif = path.suffix.lower() == ".gif"
    dpi = dpi or (50 if gif else 80)
    if not gif:
        dpi = max(20, 20 * round(dpi / 20))
    if gif:
        writer = imageio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)
    else:
        writer = imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=16,
                                    pixelformat="yuv420p", ffmpeg_log_level="error")
    with writer:
        for frame in render_frames(record, bundle, dpi):
            writer.append_data(frame)
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: run one episode with a policy and write its video."""
    from mjav.policies import SCRIPTED

    parser = argparse.ArgumentParser(prog="python -m mjav.video", description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="audiopointgoal_scheduled")
    parser.add_argument("--scene", default="apartment_0", help="catalog name or scene folder")
    parser.add_argument("--policy", default="greedy", help=f"{' | '.join(SCRIPTED)} | path to a checkpoint")
    parser.add_argument("--out", default="episode.mp4")
    parser.add_argument("--gif", action="store_true", help="write a GIF (the --out suffix becomes .gif)")
    parser.add_argument("--seed", type=int, default=0, help="episode and policy seed")
    parser.add_argument("--max-steps", type=int, default=200, help="episode time limit (actions)")
    parser.add_argument("--fps", type=float, default=4.0)
    parser.add_argument("--receiver-spacing", type=float, default=0.5,
                        help="acoustic receiver lattice (m); larger bakes faster")
    args = parser.parse_args(argv)
    if args.max_steps < 1:
        parser.error(f"--max-steps must be >= 1, got {args.max_steps}")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from mjav import suite
    from mjav.errors import MjavError
    from mjav.policies import make_policy

    out = Path(args.out).with_suffix(".gif") if args.gif else Path(args.out)
    try:
        policy = None if args.policy in SCRIPTED else make_policy(args.policy)
        # a checkpoint brings its own task and options (depth size, period...); the CLI picks scene and seed
        task = policy.task if policy is not None else args.task
        kwargs = {**(policy.task_kwargs if policy is not None else {}), "scene": args.scene, "seed": args.seed,
                  "max_steps": args.max_steps}
        if "audio" in task:
            kwargs["receiver_spacing"] = args.receiver_spacing
        env = suite.load("apartment", task, kwargs)
        policy = policy or make_policy(args.policy, seed=args.seed)
        t0 = time.perf_counter()
        record = record_episode(env, policy)
        t1 = time.perf_counter()
        write_video(record, env.physics.bundle, out, fps=args.fps)
    except (MjavError, ValueError, FileNotFoundError) as exc:
        print(f"mjav.video: {exc}", file=sys.stderr)
        return 2
    t2 = time.perf_counter()
    m = record.metrics
    log.info("%s: %d steps (episode %.1f s, video %.1f s); success %.0f, SPL %.2f%s", out, record.num_steps,
             t1 - t0, t2 - t1, m.get("success", 0), m.get("spl", 0),
             f", depth on-rate {m['depth_on_rate']:.2f}" if "depth_on_rate" in m else "")
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

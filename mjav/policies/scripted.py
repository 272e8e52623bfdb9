"""The scripted policies: random, forward, a geodesic oracle, a GPS-only walker and a depth scheduler.

The oracle and the scheduler read privileged state (the map, the goal, the robot's pose) from ``env.physics``
and ``env.episode``; the GPS walker reads only its GPS observation (``mjav.policies``).
"""
from __future__ import annotations

from typing import Callable

import dm_env
import numpy as np

from mjav.policies.base import PolicyError
from mjav.suite.navigation import FORWARD, NUM_MOTIONS, STOP, TURN_LEFT, TURN_RIGHT


def _scheduled(env) -> bool:
    return int(env.action_spec().num_values) == 2 * NUM_MOTIONS


class RandomPolicy:
    """Uniform random actions. By default over forward/left/right only, so the episode runs to its time
    limit (videos); ``include_stop=True`` draws uniformly from every action, as ``mjav-eval --random``.
    In the scheduled task (without ``include_stop``) depth is requested with probability ``depth_prob``.
    """

    name = "random"

    def __init__(self, seed: int = 0, depth_prob: float = 0.5, include_stop: bool = False) -> None:
        self._rng = np.random.default_rng(seed)
        self.depth_prob = float(depth_prob)
        self.include_stop = bool(include_stop)

    def reset(self, env) -> None:
        self._scheduled = _scheduled(env)
        self._num_actions = int(env.action_spec().num_values)

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        if self.include_stop:
            return int(self._rng.integers(self._num_actions))
        a = int(self._rng.integers(FORWARD, NUM_MOTIONS))
        if self._scheduled and self._rng.random() < self.depth_prob:
            a += NUM_MOTIONS
        return a


class ForwardPolicy:
    """Always forward (depth never requested): the cheapest possible behaviour."""

    name = "forward"

    def reset(self, env) -> None:
        pass

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        return FORWARD


def landing_motion(here: np.ndarray, yaw: float, goal: np.ndarray, forward_step: float, turn: float,
                   success_distance: float, *, is_navigable: Callable[[np.ndarray], np.ndarray] | None = None,
                   cell: float = 0.1) -> int:
    """Near the goal: the first motion of the shortest turn/forward/turn/forward plan that ends within the
    success radius (``STOP`` when no plan gets closer).

    Two forward steps of ``forward_step`` reach any point up to twice that away, so unlike one step they can
    land on a goal that is closer than a step. ``is_navigable`` (points (..., 2) -> bools) rules out plans that
    cross an obstacle, checked every ``cell / 2`` m (``cell``: the map's); ``None`` is open floor (a policy
    without a map). Any frame works: world coordinates, or the robot's own (``here`` at 0, ``yaw`` 0,
    ``goal`` the GPS reading).
    """
    half = int(np.ceil(np.pi / turn))
    k = np.arange(-half, half + 1)
    if is_navigable is None:
        is_navigable = lambda points: np.ones(np.shape(points)[:-1], bool)  # noqa: E731
    h1 = yaw + k * turn
    p1 = here + forward_step * np.c_[np.cos(h1), np.sin(h1)]  # (K, 2)
    h2 = h1[:, None] + (k * turn)[None, :]
    p2 = p1[:, None, :] + forward_step * np.stack([np.cos(h2), np.sin(h2)], -1)  # (K, K, 2)
    t = np.linspace(0.0, 1.0, int(np.ceil(forward_step / (0.5 * cell))) + 1)[:, None]
    ok1 = np.array([is_navigable(here + t * (q - here)).all() for q in p1])
    seg = p1[:, None, None, :] + t[None, None] * (p2 - p1[:, None, :])[:, :, None, :]
    ok2 = ok1[:, None] & is_navigable(seg).all(axis=2)
    d1 = np.where(ok1, np.linalg.norm(p1 - goal, axis=1), np.inf)
    d2 = np.where(ok2, np.linalg.norm(p2 - goal, axis=2), np.inf)
    # actions of each plan: |k1| turns + forward (+ |k2| turns + forward)
    n1 = np.abs(k) + 1.0
    n2 = n1[:, None] + np.abs(k)[None, :] + 1.0
    target = 0.8 * success_distance  # a margin: the wheels do not turn or drive exactly as commanded
    cost1 = np.where(d1 <= target, n1, 1e3 + d1)
    cost2 = np.where(d2 <= target, n2, 1e3 + d2)
    best1, best2 = np.argmin(cost1), np.unravel_index(np.argmin(cost2), cost2.shape)
    i = best1 if cost1[best1] <= cost2[best2] else best2[0]
    if min(cost1[best1], cost2[best2]) >= 1e3 + float(np.linalg.norm(here - goal)) - 1e-3:
        return STOP  # no plan gets closer
    if k[i] == 0:
        return FORWARD
    return TURN_LEFT if k[i] > 0 else TURN_RIGHT


# 16-neighbourhood (the navigation graph's moves): the distance field always falls along one of them
_DESCENT = np.array([(0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1),
                     (1, 2), (2, 1), (2, -1), (1, -2), (-1, 2), (-2, 1), (-2, -1), (-1, -2)])


class GreedyGeodesic:
    """Oracle: follow the shortest path on the navigation grid; stop when within the success distance.

    Far from the goal it aims at the farthest point of the grid's shortest path, up to ``lookahead``
    metres along it, that is in straight view over navigable cells (string pulling), turning when
    the heading is off by more than half a turn step. Within two forward steps of a visible goal it
    plans turn/forward/turn/forward to land inside the success radius, and stops when nothing gets
    closer. A forward step that did not move the robot (blocked) is followed by a turn towards the
    path. ``epsilon`` > 0 replaces that share of its motions by random ones (a stumbling oracle); it
    still stops as soon as it is within the success distance.
    """

    name = "greedy"

    def __init__(self, lookahead: float = 1.5, epsilon: float = 0.0, seed: int = 0) -> None:
        self.lookahead, self.epsilon = float(lookahead), float(epsilon)
        self._rng = np.random.default_rng(seed)

    def reset(self, env) -> None:
        physics = env.physics
        self._goal = np.asarray(env.episode.goal_position, np.float64)
        cfg = physics.controller.cfg
        self._fwd, self._turn = float(cfg.forward_step), np.deg2rad(cfg.turn_angle)
        self._success = float(env.task.reward_config.success_distance)
        self._last: tuple[int, np.ndarray] | None = None  # (motion, position before it)

    def waypoint(self, grid, here: np.ndarray) -> np.ndarray:
        """The farthest visible point of the shortest path within ``lookahead`` m (world xy)."""
        field = grid.distance_field(self._goal)
        h, w = grid.shape
        rc = grid.snap(here)
        path = [rc]
        for _ in range(int(self.lookahead / grid.cell) + 1):
            nb = path[-1] + _DESCENT
            ok = (nb[:, 0] >= 0) & (nb[:, 0] < h) & (nb[:, 1] >= 0) & (nb[:, 1] < w)
            nb = nb[ok]
            vals = field[nb[:, 0], nb[:, 1]]
            j = int(np.argmin(vals))
            if not vals[j] < field[path[-1][0], path[-1][1]]:
                break  # the goal cell
            path.append(nb[j])
        points = grid.to_world(np.array(path))
        for p in points[::-1]:
            if grid.line_of_sight(here, p):
                return p
        return points[min(1, len(points) - 1)]

    def motion(self, env) -> int:
        """The next motion (0-3), without depth requests."""
        grid = env.physics.navgrid
        x, y, yaw = env.physics.robot_pose()
        here = np.array([x, y])
        current = float(grid.geodesic_distance(here, self._goal))
        if current <= self._success:
            return STOP  # a stumbling oracle still stops when it is there
        if self.epsilon > 0 and self._rng.random() < self.epsilon:
            return self._remember(int(self._rng.integers(FORWARD, NUM_MOTIONS)), env)
        if current < 2 * self._fwd and grid.line_of_sight(here, self._goal):
            return self._remember(landing_motion(here, yaw, self._goal, self._fwd, self._turn, self._success,
                                                 is_navigable=grid.is_navigable, cell=grid.cell), env)
        target = self.waypoint(grid, here)
        error = float(np.angle(np.exp(1j * (np.arctan2(*(target - here)[::-1]) - yaw))))
        blocked = self._last is not None and self._last[0] == FORWARD and \
            np.linalg.norm(here - self._last[1]) < 0.25 * self._fwd
        if abs(error) > 0.5 * self._turn or blocked:
            return self._remember(TURN_LEFT if error > 0 else TURN_RIGHT, env)
        return self._remember(FORWARD, env)

    def _remember(self, motion: int, env) -> int:
        self._last = (motion, env.physics.robot_position())
        return motion

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        return self.motion(env)


class GpsWalker:
    """GPS + compass only: turn to the goal's bearing and walk; when a forward step is blocked, turn a random
    30-90 degrees (either way, seeded) and take two steps; within two steps of the goal, the oracle's landing
    plan over open floor (``landing_motion`` without a map); stop when the reading is within the success
    distance (a straight line: where a wall is in between, the geodesic distance that judges success is not).

    It reads the ``pointgoal`` observation alone (the goal in the robot's frame) and the robot's step sizes:
    no map, no pose, no audio, no depth. A forward step is blocked when the goal reading moved by less than a
    quarter step. It is the scripted counterpart of the blind agent: what GPS alone achieves without learning.
    """

    name = "gps_walker"

    def __init__(self, seed: int = 0, escape_degrees: tuple[float, float] = (30.0, 90.0),
                 escape_steps: int = 2) -> None:
        self._rng = np.random.default_rng(seed)
        self.escape_degrees, self.escape_steps = (float(escape_degrees[0]), float(escape_degrees[1])), int(escape_steps)

    def reset(self, env) -> None:
        if "pointgoal" not in env.observation_spec():
            task = getattr(getattr(env, "task", None), "name", None)
            raise PolicyError(f"{self.name} reads the 'pointgoal' observation (GPS + compass); "
                              f"{'this task' if task is None else f'task {task!r}'} observes "
                              f"{', '.join(env.observation_spec())}: use a task with GPS")
        cfg = env.physics.controller.cfg
        self._fwd, self._turn = float(cfg.forward_step), np.deg2rad(cfg.turn_angle)
        self._success = float(env.task.reward_config.success_distance)
        self._queue: list[int] = []
        self._last: tuple[int, np.ndarray] | None = None  # (motion, goal reading before it)

    def _escape(self) -> list[int]:
        low, high = (int(np.ceil(np.deg2rad(a) / self._turn - 1e-9)) for a in self.escape_degrees)
        turn = TURN_LEFT if self._rng.random() < 0.5 else TURN_RIGHT
        return [turn] * int(self._rng.integers(low, max(low, high) + 1)) + [FORWARD] * self.escape_steps

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        goal = np.asarray(time_step.observation["pointgoal"], np.float64)
        if np.linalg.norm(goal) <= self._success:
            return STOP
        last, self._last = self._last, None
        blocked = last is not None and last[0] == FORWARD and np.linalg.norm(goal - last[1]) < 0.25 * self._fwd
        if blocked and not self._queue:
            self._queue = self._escape()
        if self._queue:
            motion = self._queue.pop(0)
        elif np.linalg.norm(goal) < 2 * self._fwd:
            motion = landing_motion(np.zeros(2), 0.0, goal, self._fwd, self._turn, self._success)
        else:
            bearing = float(np.arctan2(goal[1], goal[0]))  # (forward, left): left of the heading is positive
            motion = FORWARD if abs(bearing) <= 0.5 * self._turn else (TURN_LEFT if bearing > 0 else TURN_RIGHT)
        self._last = (motion, goal)
        return motion


class StallDepthScheduler:
    """Scripted depth switch over a motion policy: request depth after a stall or a collision.

    Depth is requested (action + 4) for the next observation when the last ``window`` steps cut the
    geodesic distance by less than ``min_progress`` m, or the last step collided. The motion comes
    from ``motion`` (by default a greedy oracle that stumbles 20% of the time). The motion policy does
    not look at depth: this is a scripted timeline for plots, clearly not a learned agent. In a task
    without the depth switch the requests are dropped.
    """

    name = "scheduler"

    def __init__(self, motion: GreedyGeodesic | None = None, window: int = 3, min_progress: float = 0.2,
                 seed: int = 0) -> None:
        self.inner = motion or GreedyGeodesic(epsilon=0.2, seed=seed)
        self.window, self.min_progress = int(window), float(min_progress)

    def reset(self, env) -> None:
        self.inner.reset(env)
        self._scheduled = _scheduled(env)
        self._goal = np.asarray(env.episode.goal_position, np.float64)
        self._distances: list[float] = []
        self._collisions = 0.0

    def wants_depth(self, env) -> bool:
        """Whether the progress signals ask for a depth frame now; call once per step."""
        physics = env.physics
        self._distances.append(float(physics.navgrid.geodesic_distance(physics.robot_position(), self._goal)))
        collisions = float(env.metrics().get("collisions", 0.0))
        collided, self._collisions = collisions > self._collisions, collisions
        d = self._distances
        stalled = len(d) > self.window and d[-1 - self.window] - d[-1] < self.min_progress
        return collided or stalled

    def act(self, time_step: dm_env.TimeStep, env) -> int:
        depth = self.wants_depth(env)
        a = self.inner.motion(env)
        return a + NUM_MOTIONS if (depth and self._scheduled and a != STOP) else a

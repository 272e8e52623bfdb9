"""Episode metrics: success, SPL (habitat's definition), path length, collisions, sensor on-rates.

Two rates per gated sensor, with their counts so that evaluations can pool them over episodes:

* ``<name>_on_rate`` = ``<name>_on_count / num_observations``: the share of the observations the
  agent reads that carry the sensor (the episode's first included, the one after a final stop not);
* ``<name>_request_rate`` = ``<name>_requests / num_steps`` (scheduled tasks): the share of actions
  that request the sensor, what the reference paper calls the "turn on depth sensor" rate (0.246).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping


def spl(success: bool, shortest_path: float, path_length: float) -> float:
    """Success weighted by (normalised inverse) Path Length: S * l / max(l, p) (Anderson et al. 2018)."""
    if not success:
        return 0.0
    if shortest_path <= 0:
        return 1.0
    return float(shortest_path / max(shortest_path, path_length))


@dataclass
class EpisodeMetrics:
    """Accumulates one episode's metrics step by step."""

    geodesic_start: float = 0.0
    distance_to_goal: float = 0.0
    success_distance: float = 0.2
    path_length: float = 0.0
    num_steps: int = 0
    collisions: int = 0
    success: bool = False
    num_observations: int = 0
    sensor_on: dict = field(default_factory=dict)
    requests: dict | None = None  # sensor name -> actions that requested it (scheduled tasks only)

    def record_step(self, motion, distance_to_goal: float, success: bool,
                    requested: Mapping[str, bool] | None = None) -> None:
        """Count one action; ``requested`` (scheduled tasks) tells which sensors it asked for."""
        self.num_steps += 1
        if requested is not None:
            self.requests = self.requests or {}
            for name, on in requested.items():
                self.requests[name] = self.requests.get(name, 0) + int(on)
        self.path_length += motion.displacement
        self.collisions += int(motion.collided)
        self.distance_to_goal = distance_to_goal
        self.success = success

    def record_observation(self, on_flags: dict) -> None:
        """Count an observation the agent reads (the first included) for the on-rates."""
        self.num_observations += 1
        for name, on in on_flags.items():
            self.sensor_on[name] = self.sensor_on.get(name, 0) + int(on)

    def as_dict(self) -> dict[str, float]:
        out = {
            "success": float(self.success),
            "spl": spl(self.success, self.geodesic_start, self.path_length),
            "distance_to_goal": float(self.distance_to_goal),
            "geodesic_start": float(self.geodesic_start),
            "path_length": float(self.path_length),
            "num_steps": float(self.num_steps),
            "collisions": float(self.collisions),
        }
        n = max(self.num_observations, 1)
        if self.sensor_on:
            out["num_observations"] = float(self.num_observations)
        for name, count in self.sensor_on.items():
            out[f"{name}_on_rate"] = count / n
            out[f"{name}_on_count"] = float(count)
        for name, count in (self.requests or {}).items():
            out[f"{name}_request_rate"] = count / max(self.num_steps, 1)
            out[f"{name}_requests"] = float(count)
        return out

"""Evaluation reports (the JSON ``mjav-eval`` writes): load and check them, tabulate, find the Pareto front.

A report is one JSON object per (task, agent), as written by ``train/eval.py`` and by
``scripts/make_notebook_results.py`` (same schema)::

    {
      "task": "audiopointgoal_sparse",          # suite task name                      (required)
      "agent": "sparse_t2",                     # agent label                          (required)
      "episodes": [                             # one object per episode               (required, non-empty)
        {"episode": 0, "success": 1.0, "spl": 0.83,                                  # required per episode
         "depth_on_rate": 0.5, "energy_joules": 812.0, "energy_sensing": 30.1,
         "energy_compute": 80.2, "energy_motion": 701.7, "energy_depth": 28.0, ...},   # optional
        ...],
      "mean": {"success": 0.9, "spl": 0.8, ...},  # optional: recomputed from "episodes" if absent
      "sensor_modality": "Depth (gated) + Audio + GPS",   # optional ("?" if absent)
      "task_kwargs": {"depth_period": 2},       # optional: a depth period shows as "(T=2)" in tables
      "split": "test", "checkpoint": "...", "num_episodes": 20, ...   # optional, kept as-is
    }

Per-episode metrics are those of ``env.metrics()`` (``mjav.suite.navigation``). Missing optional
metrics read as NaN and print as "n/a".
"""
from __future__ import annotations

import glob
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import numpy as np

from mjav.errors import MjavError

REQUIRED_EPISODE_KEYS = ("success", "spl")


class ResultsFormatError(MjavError, ValueError):
    """An evaluation report that does not follow the schema (the file and the key are named)."""


@dataclass(frozen=True)
class Report:
    """One evaluation report: a task, an agent and its per-episode metrics."""

    task: str
    agent: str
    episodes: tuple[dict, ...]
    mean: dict
    sensor_modality: str = "?"
    task_kwargs: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)  # every other top-level field (split, checkpoint, ...)
    source: str | None = None

    @property
    def task_label(self) -> str:
        """The task name with its depth period, e.g. ``audiopointgoal_sparse (T=2)``."""
        period = self.task_kwargs.get("depth_period")
        return f"{self.task} (T={period})" if period is not None and "sparse" in self.task else self.task

    @property
    def label(self) -> str:
        """``task_label / agent``, for legends."""
        return f"{self.task_label} / {self.agent}"

    def values(self, key: str) -> np.ndarray:
        """A metric per episode (float, NaN where an episode lacks it)."""
        return np.array([float(e.get(key, math.nan)) for e in self.episodes], np.float64)

    def metric(self, key: str) -> float:
        """The report's mean of a metric (NaN if absent)."""
        return float(self.mean.get(key, math.nan))


def mean_of_episodes(episodes: Iterable[dict]) -> dict[str, float]:
    """Mean of every numeric per-episode metric (over the episodes that have it)."""
    sums: dict[str, list[float]] = {}
    for ep in episodes:
        for k, v in ep.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in ("env", "episode"):
                sums.setdefault(k, []).append(float(v))
    return {k: sum(v) / len(v) for k, v in sums.items()}


def report_from_dict(data: dict, source: str | None = None) -> Report:
    """Check a report object against the schema and wrap it."""
    where = source or "report"
    if not isinstance(data, dict):
        raise ResultsFormatError(f"{where}: a report must be a JSON object, got {type(data).__name__}")
    for key in ("task", "agent"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise ResultsFormatError(f"{where}: missing or empty string field {key!r}")
    episodes = data.get("episodes")
    if not isinstance(episodes, list) or not episodes:
        raise ResultsFormatError(f"{where}: 'episodes' must be a non-empty list of per-episode metrics")
    for i, ep in enumerate(episodes):
        if not isinstance(ep, dict):
            raise ResultsFormatError(f"{where}: episodes[{i}] is not an object")
        for key in REQUIRED_EPISODE_KEYS:
            value = ep.get(key)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ResultsFormatError(f"{where}: episodes[{i}] needs a finite number {key!r}, got {value!r}")
    mean = data.get("mean")
    if mean is None:
        mean = mean_of_episodes(episodes)
    elif not isinstance(mean, dict):
        raise ResultsFormatError(f"{where}: 'mean' must be an object of metric -> number")
    task_kwargs = data.get("task_kwargs") or {}
    if not isinstance(task_kwargs, dict):
        raise ResultsFormatError(f"{where}: 'task_kwargs' must be an object")
    known = {"task", "agent", "episodes", "mean", "sensor_modality", "task_kwargs"}
    return Report(task=data["task"], agent=data["agent"], episodes=tuple(episodes), mean=dict(mean),
                  sensor_modality=str(data.get("sensor_modality") or "?"), task_kwargs=dict(task_kwargs),
                  extra={k: v for k, v in data.items() if k not in known}, source=source)


def load_report(path: str | Path) -> Report:
    """Read one report JSON; ResultsFormatError naming the file when it is not one."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ResultsFormatError(f"{path}: no such report file") from None
    except json.JSONDecodeError as exc:
        raise ResultsFormatError(f"{path}: not valid JSON ({exc})") from None
    return report_from_dict(data, str(path))


def load_reports(*patterns: str | Path) -> list[Report]:
    """Every report matching the paths or glob patterns, sorted by (task, agent); error if none match."""
    # a literal path that does not exist is an error of its own; a pattern may match nothing
    paths = sorted({p for pat in patterns for p in (glob.glob(str(pat)) if glob.has_magic(str(pat)) else [str(pat)])})
    reports = [load_report(p) for p in paths]
    if not reports:
        raise ResultsFormatError(f"no report matches {', '.join(map(str, patterns))}")
    return sorted(reports, key=lambda r: (r.task_label, r.agent))


def pareto_front(cost: np.ndarray, benefit: np.ndarray) -> np.ndarray:
    """Boolean mask of the points no other point beats: lower-or-equal cost and higher-or-equal benefit,
    strictly better in one. NaN points are never on the front."""
    c, b = np.asarray(cost, np.float64), np.asarray(benefit, np.float64)
    ok = np.isfinite(c) & np.isfinite(b)
    front = ok.copy()
    for i in np.flatnonzero(ok):
        dominated = ok & (c <= c[i]) & (b >= b[i]) & ((c < c[i]) | (b > b[i]))
        front[i] = not dominated.any()
    return front


def _pct(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{100 * value:.1f}%"


def _num(value: float, digits: int = 1) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"


def table1(reports: Iterable[Report]) -> str:
    """Seed Table 1 as markdown: Task | Sensor modality | Success | SPL (one row per report)."""
    rows = ["| Task | Sensor modality | Success | SPL |", "|---|---|---|---|"]
    for r in reports:
        rows.append(f"| {r.task_label} | {r.sensor_modality} | {_pct(r.metric('success'))} | {_pct(r.metric('spl'))} |")
    return "\n".join(rows) + "\n"


def table2(reports: Iterable[Report]) -> str:
    """Seed Table 2 as markdown: Task | Agent | Success | SPL | depth on-rate | energy (J per episode)."""
    rows = ["| Task | Agent | Success | SPL | depth on-rate | energy (J) |", "|---|---|---|---|---|---|"]
    for r in reports:
        rows.append(f"| {r.task_label} | {r.agent} | {_pct(r.metric('success'))} | {_pct(r.metric('spl'))} | "
                    f"{_pct(r.metric('depth_on_rate'))} | {_num(r.metric('energy_joules'))} |")
    return "\n".join(rows) + "\n"


def bootstrap_interval(values: np.ndarray, confidence: float = 0.95, resamples: int = 2000,
                       seed: int = 0) -> tuple[float, float]:
    """A percentile bootstrap interval of the mean of ``values`` (resampling episodes; seeded)."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(resamples, len(values)))].mean(axis=1)
    tail = (1.0 - confidence) / 2
    return float(np.quantile(means, tail)), float(np.quantile(means, 1.0 - tail))


def pooled_rate(episodes: Iterable[dict], numerator: str, denominator: str) -> float:
    """``sum(numerator) / sum(denominator)`` over episodes (NaN where no episode has both counts)."""
    num = den = 0.0
    for e in episodes:
        if numerator in e and denominator in e:
            num += float(e[numerator])
            den += float(e[denominator])
    return num / den if den > 0 else float("nan")

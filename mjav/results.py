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
      "pooled": {"depth_on_rate": 0.31, "depth_request_rate": 0.24},  # optional: recomputed from "episodes"
      "sensor_modality": "Depth (gated) + Audio + GPS",   # optional ("?" if absent)
      "task_kwargs": {"depth_period": 2},       # optional: a depth period shows as "(T=2)" in tables
      "split": "test", "checkpoint": "...", "num_episodes": 20, ...   # optional, kept as-is
    }

Per-episode metrics are those of ``env.metrics()`` (``mjav.suite.navigation``). Missing optional
metrics read as NaN and print as "n/a".

Rates come two ways: ``mean`` averages each episode's ratio (a 3-step episode weighs as much as a
300-step one), ``pooled`` divides the counts summed over all episodes (``depth_on_count`` /
``num_observations``, ``depth_requests`` / ``num_steps``: every step weighs the same). Reports written
before the counts existed have no pooled rates (NaN, "n/a").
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

#: per-episode count suffix -> (rate suffix, denominator key) of the rates that can be pooled
POOLED_COUNTS = {"_on_count": ("_on_rate", "num_observations"), "_requests": ("_request_rate", "num_steps")}

#: footnote of the tables' rate columns (which one is the reference paper's figure)
RATES_NOTE = ("Rates: per-episode mean / pooled over all steps of all episodes. On-rate: observations read "
              "with depth (the first one included, the one after the final stop not). Requests per action: "
              "the reference paper's \"turn on depth sensor\" rate (0.246 for its learned agent); the paper does "
              "not say how it averaged (SoundSpaces' evaluation averages per episode, the first figure).")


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

    def pooled(self, key: str) -> float:
        """A rate pooled over all steps of all episodes, e.g. ``depth_request_rate`` (NaN without counts)."""
        return float(pooled_rates(self.episodes).get(key, math.nan))


def mean_of_episodes(episodes: Iterable[dict]) -> dict[str, float]:
    """Mean of every numeric per-episode metric (over the episodes that have it)."""
    sums: dict[str, list[float]] = {}
    for ep in episodes:
        for k, v in ep.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in ("env", "episode"):
                sums.setdefault(k, []).append(float(v))
    return {k: sum(v) / len(v) for k, v in sums.items()}


def pooled_rates(episodes: Iterable[dict]) -> dict[str, float]:
    """Rates from counts summed over every episode: ``<name>_on_rate`` = sum of ``<name>_on_count`` /
    sum of ``num_observations``, ``<name>_request_rate`` = sum of ``<name>_requests`` / sum of
    ``num_steps``. NaN when an episode that has the rate lacks its counts (an older report)."""
    episodes = list(episodes)
    out: dict[str, float] = {}
    names = {(k[: -len(suffix)], suffix) for ep in episodes for k in ep for suffix in POOLED_COUNTS
             if k.endswith(suffix)}
    for name, suffix in sorted(names):
        rate_suffix, denominator = POOLED_COUNTS[suffix]
        rate, count = name + rate_suffix, name + suffix
        having = [ep for ep in episodes if rate in ep or count in ep]
        if any(count not in ep or denominator not in ep for ep in having):
            out[rate] = math.nan
            continue
        total = sum(float(ep[denominator]) for ep in having)
        out[rate] = sum(float(ep[count]) for ep in having) / total if total > 0 else math.nan
    return out


def rates_cell(per_episode: float | None, pooled: float | None) -> str:
    """A table cell ``per-episode mean / pooled`` in percent ("n/a" for a missing one)."""
    def pct(v: float | None) -> str:
        return _pct(math.nan if v is None else float(v))

    return f"{pct(per_episode)} / {pct(pooled)}"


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
    """The reference paper's Table 1 as markdown: Task | Sensor modality | Success | SPL (one row per report)."""
    rows = ["| Task | Sensor modality | Success | SPL |", "|---|---|---|---|"]
    for r in reports:
        rows.append(f"| {r.task_label} | {r.sensor_modality} | {_pct(r.metric('success'))} | {_pct(r.metric('spl'))} |")
    return "\n".join(rows) + "\n"


#: Table 2's header: both depth rates, each as "per-episode mean / pooled"
TABLE2_HEADER = ("| Task | Agent | Success | SPL | depth on-rate | depth requests per action (paper's turn-on rate) "
                 "| energy (J) |")


def table2(reports: Iterable[Report]) -> str:
    """The reference paper's Table 2 as markdown: Task | Agent | Success | SPL | depth on-rate | depth requests per action |
    energy (J per episode); the rates as "per-episode mean / pooled", explained by a footnote."""
    rows = [TABLE2_HEADER, "|---|---|---|---|---|---|---|"]
    for r in reports:
        rows.append(f"| {r.task_label} | {r.agent} | {_pct(r.metric('success'))} | {_pct(r.metric('spl'))} | "
                    f"{rates_cell(r.metric('depth_on_rate'), r.pooled('depth_on_rate'))} | "
                    f"{rates_cell(r.metric('depth_request_rate'), r.pooled('depth_request_rate'))} | "
                    f"{_num(r.metric('energy_joules'))} |")
    return "\n".join(rows) + "\n\n" + RATES_NOTE + "\n"


def bootstrap_interval(values: np.ndarray, confidence: float = 0.95, resamples: int = 2000,
                       seed: int = 0) -> tuple[float, float]:
    """A percentile bootstrap interval of the mean of ``values`` (resampling episodes; seeded)."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), size=(resamples, len(values)))].mean(axis=1)
    tail = (1.0 - confidence) / 2
    return float(np.quantile(means, tail)), float(np.quantile(means, 1.0 - tail))


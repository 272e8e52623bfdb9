"""The results the notebooks plot: the reference campaign's trained agents and baselines, and the scripted
reference points, each labelled and grouped by the episodes they were measured on.

The reference campaign (``train/campaign.py``, ``docs/campaign.md``) writes ``<folder>/<agent>/eval_test.json``
(an ``mjav-eval`` report plus ``frames``, ``agent`` and ``checkpoint``) beside the agent's ``policy.pt`` and
``config.yaml``, and ``<folder>/baselines/<baseline>.json`` (the scripted baselines) on the same test episodes. The folder is
``docs/results/reference`` of the repository, or the one in ``MJAV_REFERENCE``. The scripted results
(``notebooks/results/*.json``, ``scripts/make_notebook_results.py``) are another episode set.

An episode set is identified by the ``episode_id`` of every episode (``<scene>:<split seed>:<index>``,
written by ``env.metrics()``); reports without ids fall back to their split, scene(s) and episode
count. ``result_sets`` never puts two episode sets into one ``ResultSet``: Pareto fronts, tables and
means compare only reports of one set.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

from mjav.results import Report, ResultsFormatError, load_report, load_reports

#: the environment variable naming the reference results folder (default ``DEFAULT_REFERENCE``)
REFERENCE_ENV = "MJAV_REFERENCE"
#: the repository's reference results folder
DEFAULT_REFERENCE = Path(__file__).resolve().parent.parent / "docs" / "results" / "reference"
#: the repository's scripted results (20 test episodes of apartment_2)
DEFAULT_SCRIPTED = Path(__file__).resolve().parent.parent / "notebooks" / "results" / "*.json"
#: the campaign's agents in the reference paper's order (Table 1, then Table 2); others sort after them
PAPER_ORDER = ("pointgoal", "audiopointgoal_blind", "audiopointgoal", "sparse_t2", "sparse_t5", "scheduled",
               "constrained")
#: the agents of the reference paper's Table 1 (one per sensor modality)
TABLE1_AGENTS = ("pointgoal", "audiopointgoal_blind", "audiopointgoal")


@dataclass(frozen=True)
class ResultSet:
    """Reports measured on one episode set, labelled for tables and legends (``Report.agent`` is the label)."""

    kind: str                 # "reference" (trained agents and baselines), "scripted" or "custom" (MJAV_RESULTS)
    title: str                # one line: what the reports are and which episodes
    reports: tuple[Report, ...]
    table1: tuple[Report, ...]  # the reports of the reference paper's Table 1 (one agent per task)

    @property
    def labels(self) -> list[str]:
        """The reports' agent labels, in table order."""
        return [r.agent for r in self.reports]


def reference_dir() -> Path:
    """The reference results folder: ``MJAV_REFERENCE`` if set, else ``docs/results/reference``."""
    return Path(os.environ.get(REFERENCE_ENV) or DEFAULT_REFERENCE)


def trained_checkpoint(agent: str, folder: str | Path | None = None) -> Path | None:
    """``<folder>/<agent>/policy.pt`` when it exists with its ``config.yaml`` beside it, else None."""
    path = Path(folder or reference_dir()) / agent / "policy.pt"
    return path if path.is_file() and (path.parent / "config.yaml").is_file() else None


def frames_text(frames: int) -> str:
    """Training frames for a label: ``2.0M frames``, ``250k frames``, ``16 frames``."""
    if frames >= 1_000_000:
        return f"{frames / 1e6:.1f}M frames"
    return f"{frames / 1e3:.0f}k frames" if frames >= 1_000 else f"{frames} frames"


def agent_label(agent: str, frames: int) -> str:
    """A trained agent's label: ``audiopointgoal (trained, 2.0M frames)``."""
    return f"{agent} (trained, {frames_text(frames)})"


def trained_label(checkpoint: str | Path, name: str) -> str:
    """The label of a learned policy: a campaign's ``<agent>/policy.pt`` as ``agent_label`` (frames from the
    ``eval_test.json`` beside it), any other checkpoint as ``<name> (trained, <file> in <folder>)``."""
    path = Path(checkpoint)
    if path.name == "policy.pt" and (path.parent / "eval_test.json").is_file():
        frames = load_report(path.parent / "eval_test.json").extra.get("frames")
        if isinstance(frames, int):
            return agent_label(path.parent.name, frames)
    return f"{name} (trained, {path.name} in {path.parent.name})"


def episode_set(report: Report) -> tuple:
    """What identifies the episodes a report was measured on: every episode's ``episode_id`` (sorted),
    else ``(split, scene(s), number of episodes)`` for reports written without ids."""
    ids = [ep.get("episode_id") for ep in report.episodes]
    if all(isinstance(i, str) for i in ids):
        return ("ids", tuple(sorted(ids)))
    scenes = report.extra.get("scenes") or report.extra.get("scene")
    scenes = tuple(sorted(scenes)) if isinstance(scenes, dict) else scenes
    return ("split", report.extra.get("split"), scenes, len(report.episodes))


def describe_episodes(report: Report) -> str:
    """``1,000 test episodes, 3 scenes`` / ``20 test episodes of apartment_2``."""
    n, split = len(report.episodes), report.extra.get("split", "?")
    scenes = sorted({str(ep.get("scene") or str(ep.get("episode_id", "")).partition(":")[0]) for ep in report.episodes}
                    - {""})
    if not scenes and isinstance(report.extra.get("scene"), str):
        scenes = [report.extra["scene"]]
    where = f" of {scenes[0]}" if len(scenes) == 1 else (f", {len(scenes)} scenes" if scenes else "")
    return f"{n:,} {split} episodes{where}"


def _relabel(report: Report, label: str) -> Report:
    return dataclasses.replace(report, agent=label)


def load_reference(folder: str | Path | None = None) -> list[Report]:
    """The campaign's trained agents (``<agent>/eval_test.json``, labelled ``<agent> (trained, N frames)``)
    in the paper's order, then its baselines (labelled ``baseline: <policy>``); [] without trained agents."""
    folder = Path(folder or reference_dir())
    found = sorted(folder.glob("*/eval_test.json"), key=lambda p: (
        PAPER_ORDER.index(p.parent.name) if p.parent.name in PAPER_ORDER else len(PAPER_ORDER), p.parent.name))
    reports = []
    for path in found:
        r = load_report(path)
        frames = r.extra.get("frames")
        if not isinstance(frames, int) or isinstance(frames, bool):
            raise ResultsFormatError(f"{path}: a reference report needs an integer 'frames' (the campaign writes it)")
        reports.append(_relabel(r, agent_label(path.parent.name, frames)))
    if reports:  # the scripted policies of the folder, the most successful first (the oracle, ..., random)
        baselines = [load_report(path) for path in sorted(folder.glob("baselines/*.json"))]
        for r in sorted(baselines, key=lambda r: -float(r.mean.get("success", 0.0))):
            reports.append(_relabel(r, f"baseline: {r.agent}"))
    return reports


def group_by_episode_set(reports: list[Report]) -> list[list[Report]]:
    """The reports split by ``episode_set``, in order of first appearance (each group keeps its order)."""
    groups: dict[tuple, list[Report]] = {}
    for r in reports:
        groups.setdefault(episode_set(r), []).append(r)
    return list(groups.values())


def _sets(kind: str, what: str, reports: list[Report], table1) -> list[ResultSet]:
    return [ResultSet(kind, f"{what}: {describe_episodes(g[0])}", tuple(g), tuple(table1(g)))
            for g in group_by_episode_set(reports)]


def result_sets(results: str | None = None, reference: str | Path | None = None,
                scripted: str | Path | None = None) -> list[ResultSet]:
    """What the energy notebook shows, one ``ResultSet`` per episode set, the main one first.

    ``results`` (a glob, ``MJAV_RESULTS``): those reports only, as they are ("custom"). Otherwise the
    reference campaign's trained agents and baselines (``reference``, default ``reference_dir()``) when
    any exists, then the scripted reference points (``scripted``, default ``notebooks/results/*.json``),
    labelled ``scripted: <policy>``. Reports of another episode set than their group's first go into a
    set of their own (a campaign folder with agents evaluated on other episodes is shown, not mixed).
    """
    if results:
        return _sets("custom", "reports matching MJAV_RESULTS", load_reports(results), lambda g: g)
    sets = _sets("reference", "trained agents and baselines", load_reference(reference),
                 lambda g: [r for r in g if Path(r.source or "").parent.name in TABLE1_AGENTS] or g)
    scripted_reports = [_relabel(r, f"scripted: {r.agent}") for r in load_reports(scripted or DEFAULT_SCRIPTED)]
    # Table 1 compares sensor modalities with one agent per task: the greedy oracle (as before)
    sets += _sets("scripted", "scripted reference points (not learned)", scripted_reports,
                  lambda g: [r for r in g if r.agent == "scripted: greedy oracle"] or g)
    return sets

"""The reference campaign's tables: Tables 1 and 2 of the reference paper beside mjav's trained agents.

``reference_readme(results_dir)`` reads each agent's ``eval_test.json`` and the baselines and gives
the results folder's README: success and SPL with 95% bootstrap intervals over episodes, both depth
rates (pooled over all steps, and the per-episode mean), energy per episode split into sensing,
compute and motion, and the reference paper's numbers in their own columns. It also draws
``spl_vs_frames.png`` from the agents' learning curves.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from mjav.energy import DEFAULT_PROFILE, EnergyProfile
from mjav.results import bootstrap_interval, pooled_rates
from mjav.rl.config import load_config
from train.baselines import BASELINES
from train.curves import read_curve

#: the reference paper's Tables 1 and 2: agent -> (task label, sensors, success, SPL, turn-on rate)
REFERENCE = {
    "pointgoal": ("PointGoal", "Depth", 0.822, 0.711, None),
    "audiopointgoal_blind": ("AudioPointGoal-Blind", "Audio", 0.740, 0.552, None),
    "audiopointgoal": ("AudioPointGoal", "Depth + Audio", 0.804, 0.722, None),
    "sparse_t2": ("AudioPointGoal-Sparse, naive-2", "Depth every 2nd step + Audio", 0.786, 0.693, None),
    "sparse_t5": ("AudioPointGoal-Sparse, naive-5", "Depth every 5th step + Audio", 0.650, 0.545, None),
    "scheduled": ("AudioPointGoal-Sparse, learned", "Depth on request + Audio", 0.842, 0.710, 0.246),
    "constrained": ("AudioPointGoal-Sparse, energy-constrained (mjav)", "Depth on request + Audio", None, None, None),
}
TABLE1 = ("pointgoal", "audiopointgoal_blind", "audiopointgoal")
TABLE2 = ("audiopointgoal", "sparse_t2", "sparse_t5", "scheduled", "constrained")


def read_report(path: Path) -> dict | None:
    """The JSON report at ``path``, or None when it is missing or unreadable (not written yet)."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _ci(report: dict, key: str) -> str:
    values = np.array([float(e[key]) for e in report["episodes"] if key in e])
    if len(values) == 0:
        return "n/a"
    lo, hi = bootstrap_interval(values)
    return f"{values.mean():.3f} [{lo:.3f}, {hi:.3f}]"


def _ref(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"


def _mean(report: dict, key: str, digits: int = 1) -> str:
    value = report.get("mean", {}).get(key)
    return "n/a" if value is None or not math.isfinite(float(value)) else f"{float(value):.{digits}f}"


def _rates(report: dict) -> tuple[str, str]:
    """(depth requests per action, depth frames per observation), each 'pooled (per-episode mean)'."""
    pooled = pooled_rates(report["episodes"])
    out = []
    for rate in ("depth_request_rate", "depth_on_rate"):
        per_episode = report.get("mean", {}).get(rate)
        out.append("—" if per_episode is None else f"{pooled.get(rate, math.nan):.3f} ({float(per_episode):.3f})")
    return out[0], out[1]


def _not_evaluated(results_dir: Path, agent: str) -> str:
    """The frames cell of an agent without a test evaluation: training (its newest curve point) or not yet."""
    frames = [int(r["frames"]) for r in read_curve(results_dir / agent / "curve.csv")]
    return f"training ({max(frames):,} frames, not evaluated yet)" if frames else "not trained yet"


def reference_readme(results_dir: Path, agents: tuple[str, ...], draw: bool = True) -> str:
    """The results folder's README (see the module docstring); ``draw=False`` leaves ``spl_vs_frames.png``
    as it is (a test comparing the shipped README)."""
    results_dir = Path(results_dir)
    reports = {a: read_report(results_dir / a / "eval_test.json") for a in agents}
    done = {a: r for a, r in reports.items() if r is not None}
    lines = ["# Reference campaign: the reference paper's Tables 1 and 2 on mjav's held-out scenes", "",
             "Made by `python -m train.campaign` (see `train/campaign.py`); each agent's folder holds its test "
             "evaluation (`eval_test.json`), config, learning curve (`curve.csv`) and fp16 weights.", "",
             "Success and SPL: mean over the test episodes with a 95% bootstrap interval (2,000 resamples of "
             "episodes). Depth rates: pooled over every step of every episode, the per-episode mean in brackets. "
             "The reference paper's turn-on rate (0.246) is the pooled share of actions that request depth "
             "(`depth_request_rate`).", ""]
    frames = sorted({int(r.get("frames", 0)) for r in done.values()})
    lines.append(f"Agents evaluated: {len(done)} of {len(agents)}; frames trained: "
                 f"{', '.join(f'{f:,}' for f in frames) or 'none yet'}.")
    lines += ["", "## Table 1", "", "| Task | Sensor modality | frames | Success | SPL | paper Success | paper SPL |",
              "|---|---|---|---|---|---|---|"]
    for a in TABLE1:
        label, sensors, s, spl, _ = REFERENCE[a]
        r = done.get(a)
        if r is None:
            cells = (_not_evaluated(results_dir, a), "", "")
        else:
            cells = (f"{int(r.get('frames', 0)):,}", _ci(r, "success"), _ci(r, "spl"))
        lines.append(f"| {label} | {sensors} | {' | '.join(cells)} | {_ref(s)} | {_ref(spl)} |")
    lines += ["", "## Table 2", "",
              "| Task, agent | frames | Success | SPL | depth requests / action | depth frames / observation | "
              "energy J (sensing / compute / motion) | paper Success | paper SPL | paper turn-on rate |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for a in TABLE2:
        if a not in agents:
            continue
        label, _, s, spl, rate = REFERENCE[a]
        r = done.get(a)
        if r is None:
            cells = " | ".join((_not_evaluated(results_dir, a),) + ("",) * 5)  # frames, success, SPL, 2 rates, energy
        else:
            request, on = _rates(r)
            energy = (f"{_mean(r, 'energy_joules')} ({_mean(r, 'energy_sensing')} / {_mean(r, 'energy_compute')} / "
                      f"{_mean(r, 'energy_motion')})")
            cells = f"{int(r.get('frames', 0)):,} | {_ci(r, 'success')} | {_ci(r, 'spl')} | {request} | {on} | {energy}"
        lines.append(f"| {label} | {cells} | {_ref(s)} | {_ref(spl)} | {_ref(rate)} |")
    lines += goal_section(done, results_dir)
    lines += ["", "## Scripted policies on the same test episodes", "",
              "| policy | task | Success | SPL | energy J |", "|---|---|---|---|---|"]
    for name in BASELINES:
        r = read_report(results_dir / "baselines" / f"{name}.json")
        if r is not None:
            lines.append(f"| {r['agent']} | {r['task']} | {_ci(r, 'success')} | {_ci(r, 'spl')} | "
                         f"{_mean(r, 'energy_joules')} |")
    if plot_curves(results_dir, agents) if draw else bool(_curves(results_dir, agents)):
        lines += ["", "## SPL on val episodes against frames", "", "![SPL against frames](spl_vs_frames.png)"]
    return "\n".join(lines) + "\n"


def _sensing_compute(report: dict) -> tuple[float, float]:
    """(sensing + compute J per episode, the same per step pooled over every step of every episode)."""
    eps = report["episodes"]
    total = sum(float(e["energy_sensing"]) + float(e["energy_compute"]) for e in eps)
    return total / len(eps), total / max(sum(int(e["num_steps"]) for e in eps), 1)


def depth_off_floor(report: dict, profile: EnergyProfile) -> float:
    """Sensing + compute J per episode of ``report``'s episodes had depth never been on: each episode's
    depth energy at the camera's standby power instead (an always-on agent's ``energy_depth`` is
    ``power_w`` times its time). The depth encoder's FLOPs (2 mJ a step on the default profile) stay in."""
    depth = profile.sensors["depth"]
    keep = depth.off_power_w / depth.power_w
    eps = report["episodes"]
    return sum(float(e["energy_sensing"]) + float(e["energy_compute"]) - float(e["energy_depth"]) * (1 - keep)
               for e in eps) / len(eps)


def _profile_of(results_dir: Path, agent: str) -> EnergyProfile:
    """The energy profile ``agent``'s shipped config evaluated with (the default when it names none or
    the folder has no config); a config that does not load is a ConfigError, not a silent default."""
    path = results_dir / agent / "config.yaml"
    kwargs = (load_config(path)["env"]["task_kwargs"] or {}) if path.exists() else {}
    return EnergyProfile.load(kwargs.get("energy_profile") or DEFAULT_PROFILE)


def goal_section(done: dict[str, dict], results_dir: Path) -> list[str]:
    """The issue's goal for the depth-scheduling agents against the always-on one, and what the energy
    model lets any policy save on episodes as long as the always-on agent's."""
    always_on = done.get("audiopointgoal")
    rows = [a for a in TABLE2[1:] if a in done]
    if always_on is None or not rows or not all("energy_depth" in e for e in always_on["episodes"]):
        return []
    base_spl = float(np.mean([float(e["spl"]) for e in always_on["episodes"]]))
    base_episode, base_step = _sensing_compute(always_on)
    profile = _profile_of(results_dir, "audiopointgoal")
    depth = profile.sensors["depth"]
    floor = depth_off_floor(always_on, profile)
    lines = ["", "## Against the goal", "",
             "The goal for the depth-scheduling agent: SPL within 0.02 of the always-on agent's, depth requested "
             "on at most 25% of actions, at least 60% less sensing + compute energy per episode.", "",
             "| agent | SPL minus the always-on agent's | depth requests / action | sensing + compute J per episode "
             "(less than always-on) | per step (less than always-on) |", "|---|---|---|---|---|"]
    for a in rows:
        r = done[a]
        spl = float(np.mean([float(e["spl"]) for e in r["episodes"]]))
        episode, step = _sensing_compute(r)
        request, _ = _rates(r)
        lines.append(f"| {REFERENCE[a][0]} | {spl - base_spl:+.3f} | {request} | {episode:.1f} "
                     f"({1 - episode / base_episode:.1%}) | {step:.3f} ({1 - step / base_step:.1%}) |")
    lines += ["", f"On the always-on agent's own episodes ({base_episode:.1f} J of sensing + compute), depth never "
              f"on would leave {floor:.1f} J, {1 - floor / base_episode:.1%} less: the camera still draws "
              f"{depth.off_power_w:g} W in standby (against {depth.power_w:g} W on) and the computer idles at "
              f"{profile.compute.idle_power_w:g} W per second of the episode (`{profile.name}` profile, "
              "docs/energy.md). A policy saves more than that only with shorter episodes; per step, the column above "
              "compares step for step."]
    return lines


def _curves(results_dir: Path, agents: tuple[str, ...]) -> dict[str, list[dict]]:
    """agent -> its learning curve's rows, for the agents that have one."""
    curves = {a: read_curve(Path(results_dir) / a / "curve.csv") for a in agents}
    return {a: rows for a, rows in curves.items() if rows}


def plot_curves(results_dir: Path, agents: tuple[str, ...]) -> bool:
    """Draw every agent's val SPL against frames into ``spl_vs_frames.png``; False if no curve exists."""
    curves = _curves(results_dir, agents)
    if not curves:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for a, rows in curves.items():
        ax.plot([int(r["frames"]) / 1e6 for r in rows], [float(r["spl"]) for r in rows], marker="o", label=a)
    ax.set_xlabel("frames (millions)")
    ax.set_ylabel("SPL (val episodes)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(results_dir / "spl_vs_frames.png", dpi=110)
    plt.close(fig)
    return True

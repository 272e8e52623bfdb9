"""The campaign's shipped results (``docs/results/reference/<agent>/``) against the files beside them and
against the current code.

Each folder the campaign wrote must be whole (its weights fp16 and small, loadable with
``weights_only=True``, of the frames the report names, the config beside them) and its report must be
what the shipped ``policy.pt`` does now: the first test episodes are run again exactly as the campaign
ran them, so a change to the simulator, the task, the sensors or the model that moves a shipped number
fails here until the campaign's evaluation is rerun and committed. Nothing runs until the campaign has
shipped an agent (the parameter lists are empty before).
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from mjav.rl.config import apply_overrides, load_config
from mjav.rl.evaluation import evaluate, mean_metrics
from train.curves import read_curve

REFERENCE = Path(__file__).resolve().parent.parent / "docs" / "results" / "reference"
SHIPPED = sorted(p.parent.name for p in REFERENCE.glob("*/eval_test.json"))
#: one episode per env of the campaign's 16: env i plays episode i, as in the 1,000-episode run, then waits
#: (held, its actions still drawn, so the other envs sample what they sampled in the campaign)
RERUN = 16
#: what ``encoder_precision="auto"`` resolved to for reports written before they recorded it: the campaign's
#: machine (an AMX Xeon) chose bf16 in every process, its log says so (1.56-1.72x over fp32)
OLD_REPORTS_PRECISION = "bf16"


def _report(agent: str) -> dict:
    return json.loads((REFERENCE / agent / "eval_test.json").read_text())


@pytest.mark.parametrize("agent", SHIPPED)
def test_a_shipped_results_folder_is_whole_and_consistent(agent):
    out, report = REFERENCE / agent, _report(agent)
    assert report["split"] == "test" and report["num_episodes"] == len(report["episodes"]) >= 1000
    assert report["checkpoint"] == "policy.pt" and (out / "config.yaml").exists()
    policy = torch.load(out / "policy.pt", map_location="cpu", weights_only=True)
    critic = torch.load(out / "critic.pt", map_location="cpu", weights_only=True)
    assert int(policy["frames"]) == int(critic["frames"]) == report["frames"]
    assert int(policy["iter"]) == int(critic["iter"])
    assert (out / "policy.pt").stat().st_size <= 20 * 2**20
    weights = [v for v in policy["actor_state_dict"].values() if v.is_floating_point()]
    assert weights and all(v.dtype == torch.float16 for v in weights)
    # the report's means are its episodes' means, and the curve reaches the frames evaluated
    recomputed = mean_metrics(report["episodes"])
    for key in ("success", "spl", "energy_joules"):
        assert report["mean"][key] == pytest.approx(recomputed[key])
    assert max(int(r["frames"]) for r in read_curve(out / "curve.csv")) == report["frames"]
    # every agent and both bounds ran the same fixed episodes
    ids = [e["episode_id"] for e in report["episodes"]]
    assert len(set(ids)) == len(ids)
    for other in [REFERENCE / a / "eval_test.json" for a in SHIPPED] + sorted(REFERENCE.glob("baselines/*.json")):
        episodes = json.loads(other.read_text())["episodes"]
        assert [e["episode_id"] for e in episodes] == ids, f"{other} ran other episodes than {agent}"


@pytest.mark.parametrize("agent", SHIPPED)
def test_the_shipped_evaluation_is_what_the_shipped_policy_does_now(agent):
    """The first 16 test episodes of ``policy.pt`` under its report's encoder precision, as the campaign ran them.

    On the campaign's machine they repeat exactly. Another CPU computes the same bf16 convolutions in
    another order (oneDNN emulates bf16 without AMX), which may flip a sampled action on a step whose
    draw lies at a probability boundary; that episode then goes its own way. So at least 3 of 4 episodes
    must repeat step for step (as many steps, the same end, path, SPL, collisions and energy); a change
    to the code moves nearly all of them. Measured on the shipped 2M audio-visual agent: 16 of 16 repeat under bf16
    on the campaign's machine, and still 12 of 16 under fp32 (a larger change of arithmetic than
    another CPU's bf16).
    """
    out, report = REFERENCE / agent, _report(agent)
    precision = report.get("encoder_precision") or OLD_REPORTS_PRECISION
    cfg = apply_overrides(load_config(out / "config.yaml"), [f"runner.actor.encoder_precision={precision}"])
    fresh = evaluate(cfg, str(out / "policy.pt"), RERUN, "test", num_envs=16, seed=0)
    pairs = list(zip(report["episodes"][:RERUN], fresh["episodes"], strict=True))
    assert [n["episode_id"] for _, n in pairs] == [o["episode_id"] for o, _ in pairs]
    # an episode repeats when every figure of it does: on another CPU an episode that went its own way can
    # still end after as many steps, and even walk as far (turns add no path), e.g. on a 2-core AMD EPYC
    # with bf16 emulated, the audio-visual agent's office_4:3002:0 (7.67 m shipped, 7.04 m there) and
    # apartment_2:3000:3 (the same path, 3,428.6 J shipped, 3,432.7 J there), in as many steps
    moved = [f"{o['episode_id']}: {why}" for o, n in pairs if (why := _moved(o, n))]
    assert RERUN - len(moved) >= RERUN * 3 // 4, (
        f"{agent}: {len(moved)} of {RERUN} shipped test episodes moved ({'; '.join(moved[:4])}): the code no longer "
        f"gives docs/results/reference/{agent}/eval_test.json; rerun the campaign's evaluation (docs/campaign.md)")


#: what a repeated episode repeats, beyond its steps and its end
REPEATED = ("spl", "path_length", "collisions", "energy_joules", "energy_sensing", "energy_compute", "energy_motion")


def _moved(old: dict, new: dict) -> str | None:
    """How a rerun episode differs from the shipped one (None when it repeats it)."""
    if (old["num_steps"], old["success"]) != (new["num_steps"], new["success"]):
        return f"{old['num_steps']} -> {new['num_steps']} steps, success {old['success']} -> {new['success']}"
    for key in REPEATED:
        if key in old and new[key] != pytest.approx(old[key], rel=1e-3, abs=1e-6):
            return f"{key} {old[key]:.6g} -> {new[key]:.6g}"
    return None

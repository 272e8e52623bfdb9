"""The reference campaign on a toy scale: it trains, evaluates and ships each agent, is idempotent, and
continues from the committed milestone weights on a machine without the run folders."""
import csv
import json

import pytest
import torch

campaign_mod = pytest.importorskip("train.campaign")
from train.baselines import BASELINES  # noqa: E402
from train.shipped_weights import export_weights, milestone_weights  # noqa: E402
from conftest import assert_rows_fit_their_headers  # noqa: E402

#: the smallest run of the protocol: one scene, 2 envs x 8 steps (16 frames an iteration) in 2 mini-batches, tiny nets
TOY = ["env.scenes=[room_0]", "env.num_envs=2", "env.num_workers=1", "runner.num_steps_per_env=8",
       "runner.save_interval=1", "runner.actor.encoder_dim=16", "runner.actor.rnn_hidden_dim=16",
       "env.task_kwargs.depth_size=40", "env.task_kwargs.num_goals=8", "runner.algorithm.num_mini_batches=2"]


def _campaign(tmp_path, frames, lines, runs="runs"):
    return campaign_mod.Campaign(frames, tmp_path / runs, tmp_path / "results", agents=("pointgoal",),
                                 milestones=(frames // 2, frames), curve_every=16, curve_episodes=2,
                                 test_episodes=3, overrides=TOY, log=lines.append)


def test_campaign_trains_ships_and_resumes(tmp_path, monkeypatch):
    monkeypatch.setattr(campaign_mod.Campaign, "baselines", lambda self: None)  # scripted baselines: tested apart
    import mjav.rl.evaluation as evaluation
    evaluated, real_evaluate = [], evaluation.evaluate
    monkeypatch.setattr(evaluation, "evaluate", lambda cfg, ckpt, n, split, *a, **kw: evaluated.append((split, ckpt))
                        or real_evaluate(cfg, ckpt, n, split, *a, **kw))
    lines: list[str] = []
    c = _campaign(tmp_path, 64, lines)
    c.run()
    out = tmp_path / "results" / "pointgoal"
    # the test evaluation runs the shipped fp16 weights (the curve points, the run's checkpoints)
    assert [ckpt for split, ckpt in evaluated if split == "test"] == [str(out / "policy.pt")] * 2, evaluated
    report = json.loads((out / "eval_test.json").read_text())
    assert report["frames"] == 64 and report["num_episodes"] == 3 and report["split"] == "test"
    with open(out / "curve.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["frames"]) for r in rows] == [16, 32, 48, 64]  # one point per 16 frames, none twice
    policy = torch.load(out / "policy.pt", weights_only=True)
    assert policy["frames"] == 64 and all(v.dtype == torch.float16 for v in policy["actor_state_dict"].values()
                                          if v.is_floating_point())
    assert (out / "config.yaml").exists() and "| PointGoal | Depth | 64 | " in (tmp_path / "results" / "README.md").read_text()
    # the shipped numbers are the shipped weights': mjav-eval on the results folder replays them exactly
    from mjav.rl.cli import eval_main
    assert eval_main([str(out), "--episodes", "3", "--num-envs", "16", "--out", str(tmp_path / "again.json")]) == 0
    assert json.loads((tmp_path / "again.json").read_text())["episodes"] == report["episodes"]

    # started again: nothing is trained or evaluated twice
    lines.clear()
    _campaign(tmp_path, 64, lines).run()
    assert not any("training" in line or "test success" in line for line in lines), lines

    # a new machine: no run folder, a larger budget -> continues from the committed weights at 64 frames
    lines.clear()
    status = _campaign(tmp_path, 96, lines, runs="fresh_runs").status()
    assert "trained 0 (continues from the committed weights at 64)   evaluated         64" in status, status
    _campaign(tmp_path, 96, lines, runs="fresh_runs").run()
    assert any("the committed weights at 64 frames" in line and "starting from them" in line for line in lines), lines
    assert not any("training 0 ->" in line for line in lines)
    report = json.loads((out / "eval_test.json").read_text())
    assert report["frames"] == 96
    with open(out / "curve.csv") as f:
        assert [int(r["frames"]) for r in csv.DictReader(f)] == [16, 32, 48, 64, 80, 96]  # the old points kept

    # a shipped evaluation set aside (to regenerate it after a code change), on yet another machine: the
    # committed weights are evaluated again, not trained, and give the same episodes
    (out / "eval_test.json").rename(tmp_path / "old_eval.json")
    lines.clear()
    _campaign(tmp_path, 96, lines, runs="other_runs").run()
    assert any("evaluating them again" in line for line in lines), lines
    assert not any("training" in line for line in lines), lines
    assert json.loads((out / "eval_test.json").read_text())["episodes"] == report["episodes"]


def test_constrained_needs_the_scheduled_agents_energy(tmp_path):
    c = campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("constrained",))
    with pytest.raises(campaign_mod.ConfigError, match="train and evaluate 'scheduled' first"):
        c.config("constrained")
    out = tmp_path / "results" / "scheduled"
    out.mkdir(parents=True)
    (out / "eval_test.json").write_text(json.dumps({"mean": {"energy_depth": 12.3456}}))
    assert c.config("constrained")["constraint"]["budget_joules"] == pytest.approx(12.346)


def test_a_task_option_reaches_the_agents_whose_task_takes_it(tmp_path):
    # depth_size for every agent: the blind agent has no depth, its config goes without it (it used to refuse)
    c = campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("audiopointgoal_blind", "pointgoal"),
                              overrides=["env.task_kwargs.depth_size=40", "env.num_envs=8"])
    blind, pointgoal = c.config("audiopointgoal_blind"), c.config("pointgoal")
    assert "depth_size" not in (blind["env"]["task_kwargs"] or {}) and blind["env"]["num_envs"] == 8
    assert pointgoal["env"]["task_kwargs"]["depth_size"] == 40 and pointgoal["env"]["num_envs"] == 8
    # an audio option in a depth-only campaign is for the scripted baselines' audio tasks: taken
    sound = campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("pointgoal",),
                                  overrides=["env.task_kwargs.receiver_spacing=1.5"])
    assert "receiver_spacing" not in (sound.config("pointgoal")["env"]["task_kwargs"] or {})
    assert sound.config("audiopointgoal_blind")["env"]["task_kwargs"]["receiver_spacing"] == 1.5
    # an option no task of the campaign takes is a typo: refused, every one named, before anything runs
    with pytest.raises(campaign_mod.ConfigError, match=r"^--set env.task_kwargs.depth_sise=40, env.task_kwargs.fov=9"
                                                       r"0: no task of the agents pointgoal, .* takes those options"):
        campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("pointgoal",),
                              overrides=["env.task_kwargs.depth_sise=40", "env.task_kwargs.fov=90"])


def test_a_penalty_ramp_reaches_the_agents_that_take_it(tmp_path):
    """``--set depth_penalty_ramp`` for a scheduled-agent pilot: the scheduled agent trains with it; the
    always-on and blind agents, on whose configs the scripted baselines run after the milestone, go without
    it (they used to refuse it there, hours into the pilot); a campaign where no agent takes it (the constrained
    agent's budget prices depth already) is refused."""
    ramp = "depth_penalty_ramp=[500k, 1M]"
    c = campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("scheduled",),
                              overrides=[ramp, "env.task_kwargs.depth_size=40"])
    assert c.config("scheduled")["depth_penalty_ramp"] == ["500k", "1M"]
    for agent in ("audiopointgoal", "audiopointgoal_blind"):
        assert c.config(agent).get("depth_penalty_ramp") is None
    assert c.config("audiopointgoal")["env"]["task_kwargs"]["depth_size"] == 40
    with pytest.raises(campaign_mod.ConfigError, match=r"^--set depth_penalty_ramp=\[500k, 1M\]: none of the agents "
                                                       r"pointgoal, constrained takes it \(depth_penalty_ramp: task "
                                                       r"'pointgoal' does not request depth"):
        campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("pointgoal", "constrained"),
                              overrides=[ramp])
    # a malformed value fails before anything runs, not when the scheduled agent's turn comes; null is the default
    with pytest.raises(campaign_mod.ConfigError, match=r"start \(1,000,000 frames\) is after end"):
        campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", overrides=["depth_penalty_ramp=[1M, 500k]"])
    campaign_mod.Campaign(32, tmp_path / "runs", tmp_path / "results", agents=("pointgoal",),
                          overrides=["depth_penalty_ramp=null"])


def test_sigterm_stops_the_campaign_with_one_line(monkeypatch, tmp_path, capsys):
    """A kill (SIGTERM) mid-campaign: the workers' finally blocks run, one line says how to go on, exit 143."""
    import os
    import signal
    import time

    from train import campaign

    def killed_while_training(self):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises here, as it would inside a rollout
        raise AssertionError("SIGTERM was not turned into a clean stop")

    monkeypatch.setattr(campaign.Campaign, "run", killed_while_training)
    code = campaign.main(["--frames", "4M", "--runs-dir", str(tmp_path / "runs"), "--results-dir", str(tmp_path / "out")])
    assert code == 128 + signal.SIGTERM
    assert "train.campaign: stopped by SIGTERM; nothing finished is lost" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the previous handler is back


def test_a_run_under_other_settings_is_not_continued(tmp_path):
    """Weights trained under another protocol are refused in one line naming the key, not silently continued."""
    from mjav.rl.config import save_config

    lines: list[str] = []
    c = _campaign(tmp_path, 32, lines)
    cfg = c.config("pointgoal")
    run_dir = c.run_dir("pointgoal")
    run_dir.mkdir(parents=True)
    save_config({**cfg, "runner": {**cfg["runner"], "max_iterations": 1}, "frames": 16}, run_dir / "config.yaml")
    c.check_drift("pointgoal", cfg, run_dir)  # another budget is no drift: each training segment sets its own
    save_config({**cfg, "runner": {**cfg["runner"], "actor": {**cfg["runner"]["actor"], "pointgoal_encoding": "identity"},
                                   "max_iterations": 1}, "frames": 16}, run_dir / "config.yaml")
    with pytest.raises(campaign_mod.ConfigError) as err:
        c.check_drift("pointgoal", campaign_mod.resolve_budget({**cfg, "device": "cpu", "frames": 64}), run_dir)
    msg = str(err.value)
    assert "runner.actor.pointgoal_encoding='identity', where the campaign sets 'polar_log'" in msg, msg
    assert "move" in msg and str(run_dir) in msg and "\n" not in msg

    # through the campaign: a checkpoint there makes advance() check before it trains anything
    state = {"actor_state_dict": {}, "critic_state_dict": {}, "optimizer_state_dict": {}, "iter": 0, "infos": None}
    torch.save(state, run_dir / "model_0.pt")
    with pytest.raises(campaign_mod.ConfigError, match="pointgoal_encoding"):
        c.advance("pointgoal", 32)
    assert not any("training" in line for line in lines)


def _scheduled_report(results, energy_depth: float, frames: int = 32) -> None:
    out = results / "scheduled"
    out.mkdir(parents=True, exist_ok=True)
    (out / "eval_test.json").write_text(json.dumps({"frames": frames, "mean": {"energy_depth": energy_depth}}))


def test_the_constrained_budget_follows_the_scheduled_agents_newest_evaluation(tmp_path):
    """At 4M the scheduled agent's energy has changed: the constrained run continues under the new budget
    (one line says so), where a change of anything else is still refused."""
    from mjav.rl.config import save_config

    lines: list[str] = []
    c = campaign_mod.Campaign(64, tmp_path / "runs", tmp_path / "results", agents=("constrained",), overrides=TOY,
                              log=lines.append)
    _scheduled_report(tmp_path / "results", 10.0)
    run_dir = c.run_dir("constrained")
    run_dir.mkdir(parents=True)
    save_config(c.config("constrained"), run_dir / "config.yaml")  # trained at the first milestone's budget
    _scheduled_report(tmp_path / "results", 12.5, frames=64)  # the scheduled agent at the second milestone
    cfg = c.config("constrained")
    assert cfg["constraint"]["budget_joules"] == 12.5
    c.check_drift("constrained", cfg, run_dir)  # no refusal
    assert any("constraint.budget_joules 10.0 -> 12.5" in line for line in lines), lines
    other = {**cfg, "constraint": {**cfg["constraint"], "lambda_lr": 0.5}}
    with pytest.raises(campaign_mod.ConfigError, match="constraint.lambda_lr"):
        c.check_drift("constrained", other, run_dir)


def test_the_export_keeps_the_multiplier_and_a_half_export_is_refused(tmp_path):
    """critic.pt carries the constrained agent's Lagrange multiplier to a new machine; a policy.pt and a
    critic.pt of different iterations (an export cut short) are refused in one line, not mixed."""
    ckpt = tmp_path / "model_3.pt"
    torch.save({"actor_state_dict": {"w": torch.ones(2)}, "critic_state_dict": {"v": torch.ones(1)}, "iter": 3,
                "infos": {"env_state": {"lambda": 0.7}}}, ckpt)
    c = campaign_mod.Campaign(64, tmp_path / "runs", tmp_path / "results", agents=("constrained",))
    out = c.out_dir("constrained")
    out.mkdir(parents=True)
    export_weights(ckpt, out, 64)
    init = milestone_weights(out)
    assert init["frames"] == 64 and init["iter"] == 3 and init["infos"]["env_state"] == {"lambda": 0.7}
    assert init["actor_state_dict"]["w"].dtype == torch.float32

    torch.save({"actor_state_dict": {"w": torch.ones(2)}, "critic_state_dict": {"v": torch.ones(1)}, "iter": 7}, ckpt)
    export_weights(ckpt, tmp_path, 128)  # only the new policy.pt reaches the results folder:
    (out / "policy.pt").write_bytes((tmp_path / "policy.pt").read_bytes())
    with pytest.raises(campaign_mod.ConfigError, match="policy.pt is of iteration 7 and critic.pt of 3"):
        milestone_weights(out)


def test_a_handoff_carries_a_run_in_progress_to_a_new_machine(tmp_path, monkeypatch):
    """``--handoff`` commits a run between milestones; a machine without the run folder continues it from
    there (not from the last milestone), moves the curve points of weights that are gone to
    ``curve_lost.csv``, and the milestone's export removes the handoff. A handoff of a run whose training
    ended before its evaluation is evaluated, not trained again."""
    import shutil

    from mjav.rl.budget import resolve_budget

    monkeypatch.setattr(campaign_mod.Campaign, "baselines", lambda self: None)
    lines: list[str] = []

    def campaign(runs):
        return campaign_mod.Campaign(64, tmp_path / runs, tmp_path / "results", agents=("pointgoal",),
                                     milestones=(32, 64), curve_every=16, curve_episodes=2, test_episodes=3,
                                     overrides=TOY, log=lines.append)

    c = campaign("runs")
    c.advance("pointgoal", 32)  # the first milestone: shipped weights at 32 frames
    out, run_dir = c.out_dir("pointgoal"), c.run_dir("pointgoal")
    cfg = resolve_budget({**c.config("pointgoal"), "frames": 48})
    c._train(cfg, run_dir, None)  # on towards 64: the machine goes at 48
    c.curve_point("pointgoal", cfg, 48)
    assert c.handoff() == ["pointgoal"] and c.handoff() == []  # nothing new to hand off the second time
    assert torch.load(out / "handoff" / "policy.pt", weights_only=True)["frames"] == 48
    assert (out / "handoff" / "config.yaml").exists() and milestone_weights(out)["frames"] == 32
    with open(out / "curve.csv") as f:  # a point the old machine measured after its handoff: its weights are gone
        rows = list(csv.DictReader(f))
    (out / "curve.csv").write_text((out / "curve.csv").read_text() + ",".join(
        ["64", "0.999"] + list(rows[-1].values())[2:]) + "\n")
    shutil.copytree(out, tmp_path / "milestone_32")  # for the second part below

    lines.clear()
    assert "trained 0 (continues from the committed weights at 48)" in campaign("fresh").status()
    campaign("fresh").run()
    assert any(f"no run folder in {tmp_path / 'fresh' / 'pointgoal'}; the committed weights at 48 frames "
               f"({out / 'handoff'}): starting from them" in line for line in lines), lines
    assert any("the curve points at 64 frames measured weights that are gone (training starts at 48)" in line
               for line in lines), lines
    assert not any("training 0 ->" in line or "training 32,000" in line for line in lines), lines
    with open(out / "curve.csv") as f:
        curve = {int(r["frames"]): r["success"] for r in csv.DictReader(f)}
    with open(out / "curve_lost.csv") as f:
        lost = list(csv.DictReader(f))
    assert sorted(curve) == [16, 32, 48, 64] and curve[64] != "0.999", curve  # measured again, on the new run
    assert [(r["frames"], r["success"]) for r in lost] == [("64", "0.999")] and lost[0]["set_aside"], lost
    assert not (out / "handoff").exists() and json.loads((out / "eval_test.json").read_text())["frames"] == 64
    report = json.loads((out / "eval_test.json").read_text())

    # a run handed off after its training ended but before its test evaluation (the 32-frame milestone is
    # the newest in the results folder again), continued on the first machine, whose run folder stopped at
    # 48 frames: it evaluates the handed-off weights, not its own older checkpoint, and trains nothing
    for name in ("policy.pt", "critic.pt", "eval_test.json"):
        (out / name).unlink()
        if (tmp_path / "milestone_32" / name).exists():
            shutil.copy(tmp_path / "milestone_32" / name, out / name)
    assert campaign("fresh").handoff() == ["pointgoal"]
    assert "trained 48 (continues from the committed weights at 64)" in campaign("runs").status()
    lines.clear()
    campaign("runs").run()
    assert any(f"{run_dir} is at 48 frames; the committed weights at 64 frames ({out / 'handoff'}): evaluating "
               "them again" in line for line in lines), lines
    assert not any("training" in line for line in lines), lines
    assert torch.load(out / "policy.pt", weights_only=True)["frames"] == 64 and not (out / "handoff").exists()
    assert json.loads((out / "eval_test.json").read_text())["episodes"] == report["episodes"]


def test_each_curve_point_short_of_the_milestone_hands_the_run_off(tmp_path, monkeypatch):
    """A machine that goes without ``--handoff`` leaves its run at its newest curve point in the results
    folder: a new machine continues from there, and the milestone's export removes the handoff."""
    monkeypatch.setattr(campaign_mod.Campaign, "baselines", lambda self: None)
    real_train, trained = campaign_mod.Campaign._train, []

    def train_until_the_machine_goes(self, cfg, run_dir, init):
        if trained:
            raise RuntimeError("the machine goes")
        trained.append(cfg["runner"]["max_iterations"])
        real_train(self, cfg, run_dir, init)

    monkeypatch.setattr(campaign_mod.Campaign, "_train", train_until_the_machine_goes)
    lines: list[str] = []
    with pytest.raises(RuntimeError, match="the machine goes"):
        _campaign(tmp_path, 64, lines).run()  # trains to 16 frames, its curve point, then goes
    out = tmp_path / "results" / "pointgoal"
    assert torch.load(out / "handoff" / "policy.pt", weights_only=True)["frames"] == 16
    assert any("pointgoal: handed off 16 frames" in line for line in lines), lines
    monkeypatch.setattr(campaign_mod.Campaign, "_train", real_train)
    lines.clear()
    _campaign(tmp_path, 64, lines, runs="fresh_runs").advance("pointgoal", 32)
    assert any("the committed weights at 16 frames" in line and "starting from them" in line for line in lines), lines
    assert not (out / "handoff").exists()  # the milestone at 32 supersedes it
    assert json.loads((out / "eval_test.json").read_text())["frames"] == 32


def _cell_ok(cell: str) -> bool:
    """'mean [lo, hi]' with lo <= mean <= hi, all in [0, 1]."""
    mean, rest = cell.split(" [")
    lo, hi = (float(x) for x in rest.rstrip("]").split(", "))
    return 0.0 <= lo <= float(mean) <= hi <= 1.0


def test_the_milestone_path_constrained_baselines_and_readme(tmp_path):
    """Two milestones of the scheduled and constrained agents, unpatched baselines and the README: the budget
    follows scheduled's report, the scripted baselines run the agents' episodes, mjav-eval reads the shipped folder
    without overwriting its report. (All seven agents take ~7 min on 2 loaded cores: too slow for here.)"""
    from mjav.rl.cli import eval_main

    lines: list[str] = []
    results = tmp_path / "results"

    def campaign(frames, agents=("scheduled", "constrained"), runs="runs", milestones=(32, 64)):
        return campaign_mod.Campaign(frames, tmp_path / runs, results, agents=agents, milestones=milestones,
                                     curve_every=32, curve_episodes=2, test_episodes=3, overrides=TOY, log=lines.append)

    campaign(32, agents=("scheduled",), milestones=(32,)).advance("scheduled", 32)
    report_path = results / "scheduled" / "eval_test.json"
    report = json.loads(report_path.read_text())
    report["mean"]["energy_depth"] *= 2  # the first milestone's measurement, unlike the second one's
    report_path.write_text(json.dumps(report))
    campaign(64).run()
    first = round(report["mean"]["energy_depth"], 3)
    second = round(json.loads(report_path.read_text())["mean"]["energy_depth"], 3)
    assert any(f"constraint.budget_joules {first} -> {second}" in line for line in lines), lines
    from mjav.rl.config import load_config

    assert load_config(results / "constrained" / "config.yaml")["constraint"]["budget_joules"] == second
    assert json.loads((results / "constrained" / "eval_test.json").read_text())["budget_joules"] == {
        "joules": second, "from": "scheduled/eval_test.json at 64 frames"}  # the report says where its budget came from
    ids = None
    for agent in ("scheduled", "constrained"):
        r = json.loads((results / agent / "eval_test.json").read_text())
        assert r["frames"] == 64 and torch.load(results / agent / "policy.pt", weights_only=True)["frames"] == 64
        with open(results / agent / "curve.csv") as f:
            assert [int(row["frames"]) for row in csv.DictReader(f)] == [32, 64]
        ids = ids or [e["episode_id"] for e in r["episodes"]]
        m = r["mean"]
        assert m["energy_joules"] == pytest.approx(m["energy_sensing"] + m["energy_compute"] + m["energy_motion"])
    for name in BASELINES:  # the scripted policies on the agents' own episodes (room_0 here), scenes named
        bound = json.loads((results / "baselines" / f"{name}.json").read_text())
        assert [e["episode_id"] for e in bound["episodes"]] == ids and bound["scenes"] == {"room_0": len(ids)}
    readme = (results / "README.md").read_text()
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in readme.splitlines() if line.startswith("| ")}
    for label in ("AudioPointGoal-Sparse, learned", "AudioPointGoal-Sparse, energy-constrained (mjav)"):
        row = rows[label]
        assert row[1] == "64" and _cell_ok(row[2]) and _cell_ok(row[3]) and row[4] != "—", row  # request rate shown
    oracle = rows["geodesic oracle (privileged map)"]
    assert oracle[1] == "audiopointgoal" and _cell_ok(oracle[2]) and "not trained yet" in rows["PointGoal"][2]

    # the baselines follow the episode count: another --test-episodes redoes them, the same one does not
    lines.clear()
    c = campaign(64)
    c.baselines()
    assert not any("baseline" in line for line in lines), lines
    c.test_episodes = 2
    c.baselines()
    assert sum("baseline" in line for line in lines) == len(BASELINES), lines
    assert json.loads((results / "baselines" / "oracle.json").read_text())["num_episodes"] == 2

    # mjav-eval reads the shipped folder (its policy.pt), and keeps the shipped report
    out = results / "constrained"
    shipped = (out / "eval_test.json").read_text()
    assert eval_main([str(out), "--episodes", "2", "--split", "val", "--num-envs", "1"]) == 0
    assert json.loads((out / "eval_val.json").read_text())["checkpoint"] == str(out / "policy.pt")
    with pytest.raises(SystemExit, match="shipped evaluation .* is kept: pass --out"):
        eval_main([str(out / "policy.pt"), "--episodes", "2"])
    assert (out / "eval_test.json").read_text() == shipped



def test_a_campaign_for_some_agents_keeps_the_others_in_the_readme(tmp_path):
    """``--agents scheduled`` (one agent continued) rewrites the README with every agent that has a report."""
    out = tmp_path / "results" / "pointgoal"
    out.mkdir(parents=True)
    episodes = [{"success": 1.0, "spl": 0.5}, {"success": 0.0, "spl": 0.0}]
    (out / "eval_test.json").write_text(json.dumps({"frames": 64, "mean": {"success": 0.5}, "episodes": episodes}))
    campaign_mod.Campaign(64, tmp_path / "runs", tmp_path / "results", agents=("scheduled",)).write_tables()
    readme = (tmp_path / "results" / "README.md").read_text()
    assert "| PointGoal | Depth | 64 | 0.500 [" in readme, readme
    assert "Agents evaluated: 1 of 7" in readme
    assert_rows_fit_their_headers(readme)


def test_a_dead_env_worker_stops_the_campaign_restartably(monkeypatch, tmp_path, capsys):
    """A worker killed mid-run (the OOM killer, 2026-12-16): one line, and an exit code a supervisor can
    tell from a config error (1), so it can start the campaign again."""
    from mjav.envs.vec import EnvWorkerError
    from train import campaign

    def worker_killed(self):
        raise EnvWorkerError("env worker 0 (envs 0-7) failed: its pipe closed during step (exit code -9)")

    monkeypatch.setattr(campaign.Campaign, "run", worker_killed)
    code = campaign.main(["--frames", "4M", "--runs-dir", str(tmp_path / "runs"), "--results-dir", str(tmp_path / "out")])
    assert code == campaign.EXIT_WORKER_DIED == 75
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exit code -9" in err[0] and "continue with the same command" in err[0], err


def test_the_tables_and_baselines_follow_each_agent_as_it_lands(tmp_path, monkeypatch):
    """The results README names each agent as soon as it is evaluated, and the baselines run once, after the
    first: a milestone of seven agents takes days."""
    seen, baselines = [], []
    episodes = [{"success": 1.0, "spl": 0.5}, {"success": 0.0, "spl": 0.0}]

    def fake_advance(self, agent, target):
        readme = self.results_dir / "README.md"
        seen.append((agent, readme.read_text() if readme.exists() else ""))
        (self.out_dir(agent)).mkdir(parents=True, exist_ok=True)
        (self.out_dir(agent) / "eval_test.json").write_text(json.dumps({"frames": target, "mean": {"success": 0.5},
                                                                         "episodes": episodes}))

    monkeypatch.setattr(campaign_mod.Campaign, "advance", fake_advance)
    monkeypatch.setattr(campaign_mod.Campaign, "baselines", lambda self: baselines.append(len(seen)))
    campaign_mod.Campaign(64, tmp_path / "runs", tmp_path / "results", agents=("pointgoal", "audiopointgoal_blind"),
                          milestones=(64,)).run()
    assert seen[0][1] == "" and "| PointGoal | Depth | 64 | 0.500 [" in seen[1][1], "README written after pointgoal"
    assert "AudioPointGoal-Blind | Audio | 64 | 0.500 [" in (tmp_path / "results" / "README.md").read_text()
    assert baselines[0] == 1, "the baselines right after the first agent, before the second starts"

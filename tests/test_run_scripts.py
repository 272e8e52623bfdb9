"""The run-inspection scripts docs/campaign.md quotes work on a real (tiny) run folder."""
from __future__ import annotations

from pathlib import Path

import pytest

from conftest import load_script


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    from mjav.rl.config import build_config
    from mjav.rl.training import train

    run = tmp_path_factory.mktemp("runs") / "pointgoal"
    train(build_config("pointgoal", "test"), run)  # 2 iterations of 2 envs x 8 steps, tensorboard on
    return run


def test_compare_runs_lines_up_two_runs_by_iteration(tiny_run, capsys):
    compare = load_script("compare_runs")
    scalars = compare.read_scalars(tiny_run)
    assert sorted(scalars["Loss/entropy"]) == [0, 1]  # one value per iteration
    compare.main([str(tiny_run), str(tiny_run), "--window", "1"])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 0-0") or line.startswith("| 1-1")]
    assert len(rows) == 2
    cells = rows[1].strip("| ").split(" | ")
    entropy_a, entropy_b = cells[-2:]
    assert entropy_a == entropy_b == f"{scalars['Loss/entropy'][1]:.3f}"  # the same run on both sides


def test_training_logs_each_actions_probability_over_its_rollout(tiny_run):
    """Policy/action_probability/<name>: the rollout's mean probability per action (mjav.rl.ppo), named by
    mjav.suite.navigation.action_name, kept out of the Loss/ tags."""
    scalars = load_script("compare_runs").read_scalars(tiny_run)
    names = ("stop", "forward", "left", "right")
    probs = [scalars[f"Policy/action_probability/{n}"] for n in names]
    assert all(sorted(p) == [0, 1] for p in probs)  # one value per iteration
    for it in (0, 1):
        assert sum(p[it] for p in probs) == pytest.approx(1.0, abs=1e-5)
    # iteration 0 acts with the untrained policy: the pointgoal preset's uniform start (logits ~0.01 gain)
    assert all(abs(p[0] - 0.25) < 0.03 for p in probs)
    assert not [tag for tag in scalars if tag.startswith("Loss/action_probability")]


def test_probe_actions_gives_a_distribution_per_observation(tiny_run):
    import numpy as np

    probs, dist, values = load_script("probe_actions").probe(tiny_run, envs=1, steps=5)
    assert probs.shape == (5, 4) and dist.shape == (5,) and values.shape == (5,)
    assert abs(probs.sum(1) - 1).max() < 1e-5 and (dist >= 0).all()
    assert np.isfinite(values).all() and np.unique(values).size > 1  # the run's critic, one value per observation


def test_probe_actions_reads_a_shipped_results_folder(tiny_run, tmp_path):
    """A campaign results folder (fp16 ``policy.pt`` + ``config.yaml``, no checkpoints) probes as its run does."""
    import shutil

    import numpy as np

    from mjav.rl.checkpoints import checkpoint_files
    from train.shipped_weights import export_weights

    export_weights(checkpoint_files(tiny_run)[-1], tmp_path, frames=32)
    shutil.copy(tiny_run / "config.yaml", tmp_path / "config.yaml")
    probe = load_script("probe_actions").probe
    (shipped, shipped_dist, shipped_values), (run, run_dist, run_values) = (probe(tmp_path, envs=1, steps=2),
                                                                           probe(tiny_run, envs=1, steps=2))
    # the first observation is the same episode's; later ones may part where fp16 rounding flips a sample
    assert shipped.shape == run.shape == (2, 4) and shipped_dist[0] == run_dist[0]
    assert 0 < np.abs(shipped[0] - run[0]).max() < 0.01  # the fp16 actor, not the run's fp32 checkpoint
    assert 0 < abs(shipped_values[0] - run_values[0]) < 0.01 * max(1.0, abs(run_values[0]))  # and critic.pt's head
    (tmp_path / "critic.pt").unlink()  # without the critic: the actions still, no values
    assert np.isnan(probe(tmp_path, envs=1, steps=2).values).all()
    (tmp_path / "config.yaml").unlink()  # a folder without its config: one line naming the missing file
    with pytest.raises(SystemExit, match=r"probe_actions: no training config at .*config\.yaml"):
        probe(tmp_path, envs=1, steps=2)


def test_probe_actions_counts_both_stops_of_a_depth_scheduling_agent():
    import numpy as np

    stop = load_script("probe_actions").stop_probability
    four = np.array([[0.1, 0.5, 0.2, 0.2]])
    eight = np.array([[0.1, 0.4, 0.1, 0.1, 0.2, 0.05, 0.03, 0.02]])  # 4 = stop with a depth request
    assert stop(four).tolist() == [0.1]
    assert stop(eight) == pytest.approx([0.3])


def test_compare_runs_names_a_folder_without_logs(tmp_path):
    with pytest.raises(SystemExit, match="no tensorboard event files"):
        load_script("compare_runs").read_scalars(tmp_path)


def test_measure_worker_memory_prints_the_memory_of_its_envs(capsys):
    import json

    load_script("measure_worker_memory").main(["--task", "pointgoal", "--envs", "2", "--scenes", "1", "--steps", "1"])
    row = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    # >=: in a test process that already holds these scenes the envs may fit in memory it has
    assert row["envs"] == 2 and row["scenes"] == 1 and row["resident_mb"] >= row["start_mb"] > 0


def test_stop_distances_sorts_episodes_by_how_they_ended(tmp_path, capsys):
    import json

    stops = load_script("stop_distances")
    def ep(d, steps, scene="a"):
        return {"distance_to_goal": d, "num_steps": steps, "success": float(d <= 0.2 and steps < 500), "spl": 0.5,
                "scene": scene, "geodesic_start": 4.0, "path_length": 5.0}
    report = {"episodes": [ep(0.05, 40), ep(0.19, 60), ep(0.21, 70, "b"), ep(0.29, 80), ep(0.31, 90), ep(0.1, 500)]}
    s = stops.summary(report, radius=0.2, max_steps=500)
    assert (s["inside"], s["near_miss"], s["farther"], s["out_of_steps"]) == (2, 2, 1, 1)
    assert s["near_miss_by_scene"] == {"a": 1, "b": 1} and sum(s["histogram"]) == 5
    # success and SPL had the radius been another: the stops within it, each with SPL 4 / 5
    assert s["success_at_radius"] == pytest.approx(2 / 6) and s["spl_at_radius"] == pytest.approx(2 * 0.8 / 6)
    wider = stops.summary(report, radius=0.3, max_steps=500)
    assert wider["success_at_radius"] == pytest.approx(4 / 6) and wider["spl_at_radius"] == pytest.approx(4 * 0.8 / 6)
    path = tmp_path / "eval.json"
    path.write_text(json.dumps(report))
    stops.main([str(path)])
    assert "0.2-0.3 m 2" in capsys.readouterr().out
    path.write_text("{}")
    with pytest.raises(SystemExit, match="not a readable mjav-eval report"):
        stops.main([str(path)])

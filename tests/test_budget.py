"""Training budgets in frames: parsing, iterations derived per machine, explicit iterations, resume."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from mjav.rl import config as config_module
from mjav.rl.budget import parse_frames
from mjav.rl.config import ConfigError, build_config
from mjav.rl.cli import train_main
from mjav.rl.checkpoints import load_checkpoint


@pytest.mark.parametrize("text, frames", [("4M", 4_000_000), ("4000000", 4_000_000), ("2.5M", 2_500_000),
                                          ("500k", 500_000), ("4_000_000", 4_000_000), ("1e6", 1_000_000),
                                          (123, 123)])
def test_frame_counts_parse(text, frames) -> None:
    assert parse_frames(text) == frames


@pytest.mark.parametrize("text", ["4X", "M", "-1", "0", "1.5", "", None, True])
def test_bad_frame_counts_are_a_clear_error(text) -> None:
    with pytest.raises(ConfigError, match="frame"):
        parse_frames(text)


@pytest.mark.parametrize("cores, iterations", [(2, 4000), (16, 500)])
def test_the_full_budget_is_the_same_frames_on_any_machine(monkeypatch, cores, iterations) -> None:
    # before: 4000 iterations everywhere, i.e. 9.6M frames on 2 cores and 77M on 16
    monkeypatch.setattr(config_module.os, "cpu_count", lambda: cores)
    cfg = build_config("pointgoal", "full")
    assert cfg["frames"] == 9_600_000 and cfg["env"]["num_envs"] == 8 * cores
    assert cfg["runner"]["max_iterations"] == iterations


def test_frames_round_up_to_whole_iterations_and_iterations_may_be_explicit() -> None:
    cfg = build_config("pointgoal", "quick", ["frames=2.5M"])  # 1024 frames per iteration
    assert cfg["frames"] == 2_500_000 and cfg["runner"]["max_iterations"] == 2442  # ceil(2500000 / 1024)
    cfg = build_config("pointgoal", "quick", ["runner.max_iterations=10"])
    assert cfg["runner"]["max_iterations"] == 10 and cfg["frames"] == 10 * 1024, "the config records frames"


def test_cli_flags(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="mjav-train: frames='4X' is not a frame count"):
        train_main(["--preset", "pointgoal", "--budget", "test", "--frames", "4X", "--log-dir", str(tmp_path)])
    with pytest.raises(SystemExit, match="--frames or --iterations, not both"):
        train_main(["--preset", "pointgoal", "--budget", "test", "--frames", "4M", "--iterations", "3"])


def test_a_run_trains_to_its_frames_and_resume_continues_to_the_new_budget(tmp_path: Path) -> None:
    # the test budget: 2 envs x 8 steps = 16 frames per iteration
    args = ["--preset", "pointgoal", "--budget", "test", "--log-dir", str(tmp_path), "--run-name", "r"]
    assert train_main([*args, "--frames", "40"]) == 0  # ceil(40 / 16) = 3 iterations
    run = tmp_path / "pointgoal" / "r"
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["frames"] == 40 and saved["runner"]["max_iterations"] == 3 and saved["env"]["num_envs"] == 2
    assert load_checkpoint(str(run / "model_2.pt"))["iter"] == 2 and not (run / "model_3.pt").exists()
    assert train_main(["--resume", str(run), "--frames", "80"]) == 0  # 5 iterations in all: 2 more
    assert load_checkpoint(str(run / "model_4.pt"))["iter"] == 4 and not (run / "model_5.pt").exists()
    assert yaml.safe_load((run / "config.yaml").read_text())["frames"] == 80

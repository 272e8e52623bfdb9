"""docs/energy.md's worked example is generated from the environment's own robot and policy, and kept current."""
from __future__ import annotations

from pathlib import Path

import pytest

from conftest import load_script

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def example():
    return load_script("energy_example")


def test_doc_worked_example_matches_the_environment(example) -> None:
    doc = example.doc_section((ROOT / "docs" / "energy.md").read_text())
    assert doc == example.generate(), "docs/energy.md is stale: run python scripts/energy_example.py --write"


def test_worked_example_runs_the_suites_timestep_and_controller(example) -> None:
    from mjav.mjcf.build import BuildConfig
    from mjav.robot.controller import ControllerConfig

    moves = example.motions()
    dt, cfg = BuildConfig().timestep, ControllerConfig()
    fwd = moves["forward"]
    assert fwd.duration == pytest.approx(fwd.physics_steps * dt)
    # the trapezoid at the configured speed and acceleration takes at least d / v + v / a
    assert fwd.duration >= cfg.forward_step / cfg.linear_speed + cfg.linear_speed / cfg.acceleration
    assert fwd.displacement == pytest.approx(cfg.forward_step, abs=0.02) and not fwd.blocked
    assert moves["turn"].rotation == pytest.approx(__import__("math").radians(cfg.turn_angle), abs=0.03)


def test_stale_or_missing_section_is_reported(example) -> None:
    with pytest.raises(ValueError, match="markers"):
        example.doc_section("# no generated part here\n")

"""Named training presets: the reference paper's six agents plus a constrained one, and run-size budgets.

An agent preset sets the task (and its options); a budget preset sets how big and how long the run
is, its length in environment ``frames`` (runner.max_iterations is derived from them).
``mjav.rl.config.build_config(agent, budget, overrides)`` merges BASE <- agent <- budget <- overrides.
"""
from __future__ import annotations

from typing import Any

from mjav.suite.navigation import NUM_MOTIONS

#: The depth-requesting agents' untrained policy requests depth on this share of steps (its motion is
#: uniform, as every agent's is). From a uniform start over all 8 actions (depth on half the steps, -0.3
#: each) the campaign's scheduled agent learned within 20 iterations to stop after 2-3 steps and was
#: still there 118 iterations (283k frames) later; from 10% its episodes grew from 3 to 11 steps
#: between iterations 50 and 90, its return from 0.14 to 0.56 (docs/campaign.md, "The scheduled
#: agent's early stop").
INITIAL_REQUEST_RATE = 0.1


def scheduled_prior(motion: list[float], request_rate: float) -> list[float]:
    """``initial_probs`` of the 8 scheduled actions (motions 0-3, then the same with depth requested):
    ``motion`` (one probability per motion) split between asking for depth (``request_rate``) and not."""
    return [p * (1 - request_rate) for p in motion] + [p * request_rate for p in motion]


def schedules_depth(agent: str) -> bool:
    """Whether agent preset ``agent`` runs a task tagged ``scheduled`` (8 actions: it requests depth itself)."""
    from mjav.suite.navigation_tasks import TASKS

    return AGENTS[agent]["env"]["task"] in TASKS.tagged("scheduled")


SCHEDULED_PRIOR = scheduled_prior([1 / NUM_MOTIONS] * NUM_MOTIONS, INITIAL_REQUEST_RATE)
_REQUEST_PRIOR = {"runner": {"actor": {"distribution_cfg": {"initial_probs": SCHEDULED_PRIOR}}}}

#: agent name -> config overlay (the reference paper's Tables 1 and 2)
AGENTS: dict[str, dict[str, Any]] = {
    "pointgoal": {"env": {"task": "pointgoal"}},
    "audiopointgoal_blind": {"env": {"task": "audiopointgoal_blind"}},
    "audiopointgoal": {"env": {"task": "audiopointgoal"}},
    "sparse_t2": {"env": {"task": "audiopointgoal_sparse", "task_kwargs": {"depth_period": 2}}},
    "sparse_t5": {"env": {"task": "audiopointgoal_sparse", "task_kwargs": {"depth_period": 5}}},
    "scheduled": {"env": {"task": "audiopointgoal_scheduled"}, **_REQUEST_PRIOR},
    # The scheduled agent with an adaptive price on depth energy instead of the fixed -0.3 penalty:
    # reward - lambda * step energy, lambda raised by dual ascent while episodes overspend the budget.
    "constrained": {
        "env": {"task": "audiopointgoal_scheduled", "task_kwargs": {"depth_penalty": 0.0}},
        "constraint": {"budget_joules": 100.0, "energy_metric": "energy_depth", "lambda_init": 0.0,
                       "lambda_lr": 0.05, "lambda_max": 10.0},
        **_REQUEST_PRIOR,  # the same start as the scheduled agent's, so the two compare
    },
}

#: budget name -> config overlay
BUDGETS: dict[str, dict[str, Any]] = {
    # The reference paper's scale (SoundSpaces' PPO settings): 150-step rollouts, 512-unit encoders and GRU.
    # 9.6M frames = what 4000 iterations were with 16 envs on 2 cores (on 16 cores the same 4000
    # iterations were 77M frames: budgets are frames now, so every machine trains as long).
    "full": {"frames": 9_600_000, "runner": {"save_interval": 50}},
    # Learns something visible in <= 10 minutes on 2 CPU cores: one small scene, 64^2 depth, small nets,
    # and an easier curriculum (goals within 4 m geodesic, success within 0.5 m = one forward step);
    # its evaluation uses the same settings for the trained and the random policy. 32 envs x 32-step
    # rollouts in 4 mini-batches (16 gradient steps per 1024 frames) and the polar GPS encoding took
    # held-out success from 0-6% (4 envs, 1 mini-batch, raw GPS) to 9-62% over five seeds (38-66% on the furnished room_0)
    # (docs/results/quick_pointgoal).
    "quick": {
        "env": {"scenes": ["room_0"], "num_envs": 32, "num_workers": 2,
                "task_kwargs": {"depth_size": 64, "max_geodesic": 4.0, "success_distance": 0.5}},
        "frames": 133_120,  # 130 iterations of 32 envs x 32 steps
        "runner": {
            "num_steps_per_env": 32, "save_interval": 25, "log_interval": 5,
            "algorithm": {"entropy_coef": 0.02, "learning_rate": 7e-4, "num_mini_batches": 4},
            "actor": {"encoder_dim": 128, "rnn_hidden_dim": 128, "pointgoal_encoding": "polar"},
        },
        # Small updates on a busy 2-core machine: one thread (two OpenMP threads measured 5-15x slower).
        "threads": {"act": 1, "update": 1},
    },
    # For tests: the smallest run that exercises every code path.
    "test": {
        "env": {"scenes": ["room_0"], "num_envs": 2, "num_workers": 1, "task_kwargs": {"depth_size": 40}},
        "frames": 32,  # 2 iterations of 2 envs x 8 steps
        "runner": {
            "num_steps_per_env": 8, "save_interval": 1, "log_interval": 1,
            "actor": {"encoder_dim": 16, "rnn_hidden_dim": 16},
        },
    },
}

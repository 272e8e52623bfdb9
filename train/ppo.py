"""``mjav-train`` as a script: ``python -m train.ppo ...`` (e.g. under torchrun); see ``mjav.rl.cli``.

    torchrun --standalone --nproc_per_node=4 -m train.ppo --preset audiopointgoal --device cuda   # 4 GPUs

The training code lives in the library (``mjav.rl.training``); the names below are re-exported from
their former home here, for scripts and notebooks that import them from ``train.ppo``.
"""
from __future__ import annotations

from mjav.rl.checkpoints import latest_checkpoint  # noqa: F401 - re-exported
from mjav.rl.cli import train_main as main
from mjav.rl.training import (env_factory, make_env, prepare_scenes, resume_from, seed_everything,  # noqa: F401
                              train, train_cfg, wrap_constraint)

if __name__ == "__main__":
    raise SystemExit(main())

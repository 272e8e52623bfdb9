"""The trainer library: rsl-rl 5.x models, PPO, runner, checkpoints, config, training and evaluation.

One idea per module (see docs/training.md): ``encoders`` / ``models`` / ``distributions`` / ``recurrence``
(the policy), ``storage`` / ``ppo`` (the algorithm and its unpadded mini-batches), ``runner``,
``checkpoints``, ``config`` / ``presets`` / ``trust``, ``constrained``, ``flops``, ``interrupt``,
``training``, ``evaluation`` and ``cli`` (``mjav-train`` / ``mjav-eval``). Nothing is imported here, so
``import mjav.rl.config`` does not pay for torch. The headless scripts that use it live in ``train/``.
"""

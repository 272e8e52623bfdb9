"""rsl-rl's OnPolicyRunner with safe checkpoints, Adam settings, a periodic console table and a progress bar.

Checkpoint ``model_<k>.pt`` holds the state after iteration ``k`` (0-based): tensors and plain containers
only, written atomically and read back with ``torch.load(weights_only=True)`` (``train.checkpoints``).
Resuming from it continues with iteration k + 1.
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

import torch
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils.logger import Logger
from tqdm import tqdm

from train.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from train.interrupt import signals_deferred

__all__ = ["CheckpointError", "MjavRunner", "load_checkpoint"]


class _PeriodicLogger(Logger):
    """rsl-rl's logger (tensorboard every iteration), printing its table every ``interval`` iterations."""

    def __init__(self, base: Logger, interval: int, total: int) -> None:
        self.__dict__.update(base.__dict__)
        self.interval = interval
        self.bar = tqdm(total=total, desc="iterations", unit="it", dynamic_ncols=True)

    def log(self, it: int, start_it: int, total_it: int, *args: Any, **kwargs: Any) -> None:  # type: ignore[override]
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            super().log(it, start_it, total_it, *args, **kwargs)
        if self.writer is None:
            return
        self.bar.update(1)
        if self.rewbuffer:
            self.bar.set_postfix(reward=f"{sum(self.rewbuffer) / len(self.rewbuffer):.2f}")
        if (it + 1) % self.interval == 0 or it + 1 == total_it:
            tqdm.write(buffer.getvalue())

    def abort_logging_writer(self) -> None:
        """An interrupted run: close the bar too, so that the one-line exit message starts on its own line."""
        super().abort_logging_writer()
        self.bar.close()

    def stop_logging_writer(self) -> None:
        super().stop_logging_writer()
        self.bar.close()
        if self.writer is not None and hasattr(self.writer, "flush"):
            self.writer.flush()


class MjavRunner(OnPolicyRunner):
    """OnPolicyRunner + seed Adam settings, safe load/resume, and the constraint's state in checkpoints."""

    def __init__(self, env: VecEnv, train_cfg: dict, log_dir: str | None, device: str, optimizer_cfg: dict,
                 threads: dict | None = None) -> None:
        """Build rsl-rl's runner, then set Adam's betas/eps (rsl-rl only exposes the learning rate)."""
        super().__init__(env, train_cfg, log_dir=log_dir, device=device)
        for group in self.alg.optimizer.param_groups:
            group["betas"] = tuple(optimizer_cfg.get("betas", group.get("betas", (0.9, 0.999))))
            group["eps"] = float(optimizer_cfg.get("eps", group.get("eps", 1e-8)))
        threads = threads or {}
        default = torch.get_num_threads()
        self.act_threads = int(threads.get("act") or default)
        self.update_threads = int(threads.get("update") or default)
        torch.set_num_threads(self.act_threads)
        update = self.alg.update

        def update_with_threads() -> dict[str, float]:
            # The env workers are idle during the update: give the trainer its own thread count there.
            torch.set_num_threads(self.update_threads)
            try:
                return update()
            finally:
                torch.set_num_threads(self.act_threads)

        self.alg.update = update_with_threads  # this instance only; the library is untouched

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl-rl's loop, with the console table every ``log_interval`` iterations and a progress bar."""
        self.logger = _PeriodicLogger(self.logger, int(self.cfg.get("log_interval", 1)), num_learning_iterations)
        super().learn(num_learning_iterations, init_at_random_ep_len)

    def save(self, path: str, infos: dict | None = None) -> None:
        """Save models, optimizer, iteration and (plain) infos, including the constraint's multiplier.

        Atomic (``train.checkpoints.save_checkpoint``); a SIGTERM/SIGINT arriving meanwhile waits for the end.
        """
        infos = dict(infos or {})
        if hasattr(self.env, "state_dict"):
            infos["env_state"] = self.env.state_dict()
        saved = self.alg.save()  # rsl-rl's save, with its non-atomic torch.save replaced
        saved["iter"] = self.current_learning_iteration
        saved["infos"] = infos
        with signals_deferred():
            save_checkpoint(saved, path)
        self.logger.save_model(path, self.current_learning_iteration)

    def load(self, path: str, load_cfg: dict | None = None, strict: bool = True,
             map_location: str | None = None) -> dict:
        """Load a checkpoint safely; the next ``learn`` continues after the saved iteration."""
        return self.load_state(load_checkpoint(path, map_location or self.device), path, load_cfg, strict)

    def load_state(self, loaded: dict, path: str | Path, load_cfg: dict | None = None, strict: bool = True) -> dict:
        """Apply a checkpoint already read (``load_checkpoint``) from ``path``; returns its infos."""
        try:
            load_iteration = self.alg.load(loaded, load_cfg, strict)
        except (RuntimeError, KeyError) as exc:
            raise CheckpointError(f"checkpoint {path} does not fit this model/config: {exc}") from None
        if load_iteration:
            self.current_learning_iteration = int(loaded["iter"]) + 1
        infos = loaded.get("infos") or {}
        if "env_state" in infos and hasattr(self.env, "load_state_dict"):
            self.env.load_state_dict(infos["env_state"])
        return infos

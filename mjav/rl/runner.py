"""rsl-rl's OnPolicyRunner with safe checkpoints, the config's Adam settings and threads, a periodic console table and a progress bar.

Checkpoint ``model_<k>.pt`` holds the state after iteration ``k`` (0-based): tensors and plain containers
only, written atomically and read back with ``torch.load(weights_only=True)`` (``mjav.rl.checkpoints``).
Resuming from it continues with iteration k + 1. A run stopped by SIGTERM / SIGINT / Ctrl-C or a dead env worker
also saves its last finished iteration on the way out, so it loses the iteration in progress, not a save
interval (60k frames, ~8 minutes of the reference campaign).
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

from rsl_rl.algorithms import PPO
from rsl_rl.env import VecEnv
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import resolve_callable
from rsl_rl.utils.logger import Logger
from tqdm import tqdm

from mjav.envs.vec import EnvWorkerError
from mjav.rl.checkpoints import CheckpointError, load_checkpoint, save_checkpoint
from mjav.rl.interrupt import signals_deferred
from mjav.rl.ppo import ACTION_PROBABILITY
from mjav.suite.navigation import action_name

__all__ = ["CheckpointError", "MjavRunner", "load_checkpoint"]


class _PeriodicLogger(Logger):
    """rsl-rl's logger (tensorboard every iteration), printing its table every ``interval`` iterations."""

    def __init__(self, base: Logger, interval: int, total: int) -> None:
        self.__dict__.update(base.__dict__)
        self.interval = interval
        self.bar = tqdm(total=total, desc="iterations", unit="it", dynamic_ncols=True)

    def log(self, it: int, start_it: int, total_it: int, *args: Any, **kwargs: Any) -> None:  # type: ignore[override]
        # the rollout's action probabilities ride in the update's result (mjav.rl.ppo), but are not losses
        losses = kwargs.get("loss_dict") or {}
        probs = {k[len(ACTION_PROBABILITY):]: v for k, v in losses.items() if k.startswith(ACTION_PROBABILITY)}
        if probs:
            kwargs["loss_dict"] = {k: v for k, v in losses.items() if not k.startswith(ACTION_PROBABILITY)}
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            super().log(it, start_it, total_it, *args, **kwargs)
        if self.writer is None:
            return
        for index, value in probs.items():
            self.writer.add_scalar(f"Policy/action_probability/{action_name(int(index))}", value, it)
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
    """OnPolicyRunner + the config's Adam settings and threads, safe load/resume, and the constraint's state in checkpoints."""

    def __init__(self, env: VecEnv, train_cfg: dict, log_dir: str | None, device: str, optimizer_cfg: dict,
                 threads: dict | None = None) -> None:
        """Build rsl-rl's runner; the algorithm gets Adam's betas/eps and the thread counts (``mjav.rl.ppo``).

        rsl-rl's plain ``PPO`` runs as ``mjav.rl.ppo:PaddedPPO`` (the same algorithm taking these settings);
        another algorithm class (a trusted config's own) must accept the same keyword arguments.
        """
        algorithm = dict(train_cfg["algorithm"])
        if resolve_callable(algorithm["class_name"]) is PPO:
            algorithm["class_name"] = "mjav.rl.ppo:PaddedPPO"
        algorithm.update(optimizer_betas=optimizer_cfg.get("betas"), optimizer_eps=optimizer_cfg.get("eps"),
                         threads=dict(threads or {}))
        super().__init__(env, {**train_cfg, "algorithm": algorithm}, log_dir=log_dir, device=device)

    def learn(self, num_learning_iterations: int, init_at_random_ep_len: bool = False) -> None:
        """rsl-rl's loop, with the console table every ``log_interval`` iterations and a progress bar.

        Stopped by a signal, a KeyboardInterrupt or a dead env worker, it saves the last finished iteration,
        then re-raises.
        """
        self.logger = _PeriodicLogger(self.logger, int(self.cfg.get("log_interval", 1)), num_learning_iterations)
        finished = [self.current_learning_iteration - 1]  # the loaded (or initial) state's iteration
        update = self.alg.update

        def whole_update() -> dict:
            # A stop arriving inside the update waits for its end: weights are never saved half-updated.
            with signals_deferred():
                losses = update()
                finished[0] += 1
            return losses

        self.alg.update = whole_update  # rsl-rl's loop calls self.alg.update(); the instance attribute wraps it
        try:
            super().learn(num_learning_iterations, init_at_random_ep_len)
        except (KeyboardInterrupt, EnvWorkerError):  # TrainingInterrupted (a signal) is a KeyboardInterrupt
            self._save_finished(finished[0])
            raise
        finally:
            del self.alg.update

    def _save_finished(self, iteration: int) -> None:
        """Save the state after ``iteration`` (the rollout in progress is dropped) unless it is saved already.

        The weights and optimizer are those of the iteration's update; a constraint's multiplier is the
        one in force (it adapts at episode ends, so it may include part of the dropped rollout).
        """
        if iteration < 0 or self.logger.writer is None:
            return
        path = Path(self.logger.log_dir) / f"model_{iteration}.pt"
        if not path.exists():
            self.current_learning_iteration = iteration
            self.save(str(path))

    def save(self, path: str, infos: dict | None = None) -> None:
        """Save models, optimizer, iteration and (plain) infos, including the constraint's multiplier.

        Atomic (``mjav.rl.checkpoints.save_checkpoint``); a SIGTERM/SIGINT arriving meanwhile waits for the end.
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

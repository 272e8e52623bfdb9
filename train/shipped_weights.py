"""The weights a results folder ships: the actor (``policy.pt``) and critic (``critic.pt``), fp16.

The campaign writes them from a run's checkpoint (:func:`export_weights`) at each milestone, and into
``<agent>/handoff/`` when a session hands a run in progress on (``--handoff``); on a machine without
the run folder it continues the agent from the newer of the two with a fresh optimizer
(:func:`committed_weights`).
"""
from __future__ import annotations

from pathlib import Path

import torch

from mjav.cache import atomic_file
from mjav.rl.config import ConfigError

#: subfolder of an agent's results folder holding the weights of a run in progress (``--handoff``)
HANDOFF = "handoff"


def export_weights(checkpoint: Path, out: Path, frames: int) -> None:
    """Write the actor (``policy.pt``) and the critic (``critic.pt``) of a checkpoint in fp16.

    ``critic.pt`` also keeps the env wrapper's state (the constrained agent's Lagrange multiplier), so a
    run continued from it on another machine does not restart the price of energy at ``lambda_init``.

    ``policy.pt`` is a checkpoint ``mjav-eval``, ``mjav.video --policy`` and ``CheckpointPolicy`` load
    (with ``config.yaml`` beside it); both load with ``torch.load(..., weights_only=True)``.
    """
    from mjav.rl.checkpoints import load_checkpoint

    state = load_checkpoint(str(checkpoint))
    half = lambda sd: {k: (v.half() if v.is_floating_point() else v) for k, v in sd.items()}  # noqa: E731
    env_state = (state.get("infos") or {}).get("env_state")
    for name, key in (("policy.pt", "actor_state_dict"), ("critic.pt", "critic_state_dict")):
        payload = {key: half(state[key]), "frames": int(frames), "iter": int(state["iter"])}
        if name == "critic.pt" and env_state is not None:
            payload["env_state"] = env_state  # the constrained agent's multiplier, for continuing the run
        with atomic_file(out / name) as tmp:
            torch.save(payload, tmp)


def shipped_frames(out: Path) -> int | None:
    """Frames of the ``policy.pt`` committed in results folder ``out`` (None without one)."""
    path = Path(out) / "policy.pt"
    # mmap: the tensors are not read for the one integer (8 ms instead of 30 ms for a 9.9 MB actor, cached)
    return int(torch.load(path, map_location="cpu", weights_only=True, mmap=True)["frames"]) if path.exists() else None


def committed_frames(out: Path) -> int | None:
    """Frames of the newest weights committed in results folder ``out``, handoff or milestone (None without)."""
    found = [f for f in (shipped_frames(Path(out) / HANDOFF), shipped_frames(out)) if f is not None]
    return max(found, default=None)


def milestone_weights(out: Path) -> dict | None:
    """The actor and critic weights committed in results folder ``out``, as float32 state dicts in the
    form ``mjav.rl.training.train(initial_weights=...)`` takes (None unless both files are there)."""
    out = Path(out)
    if not (out / "policy.pt").exists() or not (out / "critic.pt").exists():
        return None
    actor = torch.load(out / "policy.pt", map_location="cpu", weights_only=True)
    critic = torch.load(out / "critic.pt", map_location="cpu", weights_only=True)
    if int(actor["iter"]) != int(critic["iter"]):
        raise ConfigError(f"{out.name}: {out}/policy.pt is of iteration {int(actor['iter'])} and critic.pt of "
                          f"{int(critic['iter'])} (an export cut short); restore both from the same commit")
    return {"frames": int(actor["frames"]), "iter": int(actor["iter"]),
            "actor_state_dict": {k: v.float() for k, v in actor["actor_state_dict"].items()},
            "critic_state_dict": {k: v.float() for k, v in critic["critic_state_dict"].items()},
            "infos": {"env_state": critic["env_state"]} if "env_state" in critic else {}}


def committed_weights(out: Path, newer_than: int = -1) -> tuple[Path | None, dict | None]:
    """The newest weights committed in results folder ``out`` with more than ``newer_than`` frames: the
    handed-off run in progress (``out/handoff``) or the milestone's, whichever has more frames, and the
    folder they are in ((None, None) without either)."""
    out = Path(out)
    # frames first (one integer, mmap): only the folder returned has its 2 x 9.9 MB loaded and converted
    folders = [(f, folder) for folder in (out / HANDOFF, out)
               if (f := shipped_frames(folder)) is not None and f > newer_than]
    for _, folder in sorted(folders, key=lambda ff: ff[0], reverse=True):
        if (weights := milestone_weights(folder)) is not None:
            return folder, weights
    return None, None

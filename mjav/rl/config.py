"""Training configuration: defaults, preset merging, ``--set`` overrides, validation, YAML round-trip.

The config is one plain dict (saved as ``config.yaml`` beside the checkpoints):

* ``env``: the suite task and the vectorized env (``num_envs`` None = ``mjav.rl.budget.ENVS_PER_CORE`` per
  CPU core, in one worker process per core);
* ``runner``: rsl-rl's ``OnPolicyRunner`` train config, with classes resolved by name
  (``"mjav.rl.ppo:SegmentPPO"``, ``"mjav.rl.models:MultimodalRecurrentPolicy"``,
  ``"mjav.rl.distributions:CategoricalDistribution"``); ``"mjav.rl.ppo:PaddedPPO"`` (or plain ``"PPO"``) for padded mini-batches;
* ``optimizer``: Adam's betas/eps, applied to rsl-rl's optimizer after construction;
* ``constraint``: None, or the energy budget of the Lagrangian variant (``mjav.rl.constrained``);
* ``depth_penalty_ramp``: None, or ``[start, end]`` frames over which a depth-scheduling task's request
  penalty is phased in (``mjav.rl.penalty_ramp``);
* ``threads``: torch CPU threads of the trainer while acting and while updating.
"""
from __future__ import annotations

import copy
import inspect
import os
import re
import sys
from pathlib import Path
from typing import Any

import yaml

from mjav.cache import atomic_write_bytes
from mjav.errors import ConfigError
from mjav.rl.budget import parse_frames, resolve_budget, resolved_num_envs
from mjav.rl.presets import AGENTS, BUDGETS
from mjav.rl.trust import CALLABLE_KEYS, check_class_names, in_trusted_package


#: The reference paper's hyperparameters (SoundSpaces' PPO: clip 0.1, 4 epochs, 1 mini-batch, 150-step rollouts, GRU 512).
BASE: dict[str, Any] = {
    "preset": None,
    "budget": None,
    # the training budget in environment frames (all envs, all ranks); runner.max_iterations is derived
    # from it as ceil(frames / (num_envs x num_steps_per_env x ranks)). None: max_iterations rules.
    "frames": None,
    "seed": 0,
    "device": "cpu",
    "env": {
        "domain": "apartment", "task": "audiopointgoal", "scenes": None, "split": "train", "task_kwargs": {},
        "environment_kwargs": None, "num_envs": None, "num_workers": None, "start_method": None,
        "step_timeout": None, "max_episode_length": 500,
    },
    "runner": {
        "num_steps_per_env": 150, "max_iterations": 4000, "save_interval": 50, "log_interval": 1,
        "obs_groups": None, "logger": "tensorboard", "check_for_nan": True,
        "algorithm": {
            "class_name": "mjav.rl.ppo:SegmentPPO", "share_cnn_encoders": True, "num_learning_epochs": 4, "num_mini_batches": 1,
            "clip_param": 0.1, "gamma": 0.99, "lam": 0.95, "value_loss_coef": 0.5, "entropy_coef": 0.2,
            "learning_rate": 2.5e-4, "max_grad_norm": 0.5, "optimizer": "adam", "use_clipped_value_loss": True,
            "schedule": "fixed", "desired_kl": None,
        },
        "actor": {
            "class_name": "mjav.rl.models:MultimodalRecurrentPolicy", "encoder_dim": 512, "rnn_type": "gru",
            "rnn_hidden_dim": 512, "rnn_num_layers": 1, "depth_max": 10.0, "encoder_precision": "fp32",
            "pointgoal_encoding": "identity", "encoders": None,  # per image observation: layout, scale, gate
            "distribution_cfg": {"class_name": "mjav.rl.distributions:CategoricalDistribution", "initial_probs": None},
        },
        "critic": {"class_name": "mjav.rl.models:SharedTrunkCritic"},
    },
    "optimizer": {"betas": [0.9, 0.999], "eps": 1e-5},
    "constraint": None,
    "depth_penalty_ramp": None,
    # torch CPU threads of the trainer while acting and while updating; None = torch's default (all
    # cores). rsl-rl's loop is synchronous, so the env workers wait while the trainer acts or updates.
    "threads": {"act": None, "update": None},
}

_SHARED_CRITIC = "mjav.rl.models:SharedTrunkCritic"


#: Class paths of the previous layout, when the library's training code lived in ``train/`` (run folders
#: written before ``mjav.rl``): ``train.<module>:<name>`` -> the library's module of the same name.
_OLD_MODULES = {f"train.{m}": f"mjav.rl.{m}" for m in (
    "checkpoints", "config", "constrained", "distributions", "flops", "interrupt", "models", "recurrence", "runner",
    "storage", "trust")}
_OLD_NAMES = {"train.storage:SegmentPPO": "mjav.rl.ppo:SegmentPPO"}  # the algorithm has its own module now


def new_class_path(name: str) -> str:
    """The current class path of ``name`` (an old ``train.<module>:<name>`` path, or ``name`` itself)."""
    if name in _OLD_NAMES:
        return _OLD_NAMES[name]
    module, sep, attr = name.partition(":")
    return f"{_OLD_MODULES[module]}{sep}{attr}" if module in _OLD_MODULES else name


def migrate_class_names(cfg: dict, source: str) -> dict:
    """Rewrite old-layout class paths in ``cfg`` (in place) to their current names; one notice line if any.

    ``source`` names the config in the notice (a path, or ``--set``). Returns ``cfg``.
    """
    renamed: list[tuple[str, str]] = []

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in CALLABLE_KEYS and isinstance(value, str) and new_class_path(value) != value:
                    node[key] = new_class_path(value)
                    renamed.append((value, node[key]))
                else:
                    walk(value)

    walk(cfg)
    if renamed:
        olds, news = ", ".join(o for o, _ in renamed), ", ".join(n for _, n in renamed)
        print(f"mjav: {source} uses the old class path(s) {olds}; read as {news}", file=sys.stderr, flush=True)
    return cfg


def merge(base: dict, overlay: dict) -> dict:
    """Recursive dict merge (overlay wins); a None/non-dict overlay value replaces the base value."""
    out = copy.deepcopy(base)
    for key, value in overlay.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"runner.algorithm.entropy_coef=0.1"`` -> (["runner", "algorithm", "entropy_coef"], 0.1); values are YAML."""
    if "=" not in text:
        raise ConfigError(f"override {text!r} must look like key.sub=value")
    key, raw = text.split("=", 1)
    path = [p for p in key.strip().split(".") if p]
    if not path:
        raise ConfigError(f"override {text!r} has an empty key")
    if raw.strip().lower() in _YAML11_BOOL_WORDS:
        return path, raw.strip()  # YAML 1.1 reads off/on/yes/no as booleans: keep the word (e.g. "=off")
    value = yaml.safe_load(raw)
    if isinstance(value, str) and _NUMBER.match(value.strip()):
        value = float(value)  # YAML 1.1 reads 3e-4 (no dot) as a string
    return path, value


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)[eE][+-]?\d+$")
_YAML11_BOOL_WORDS = {"on", "off", "yes", "no", "y", "n"}


def apply_overrides(cfg: dict, overrides: list[str]) -> dict:
    """Apply ``key.sub=value`` overrides; each key must already exist (typos fail loudly)."""
    cfg = copy.deepcopy(cfg)
    for text in overrides:
        path, value = parse_override(text)
        node = cfg
        for i, part in enumerate(path[:-1]):
            if not isinstance(node.get(part), dict):
                if part in node and node[part] is None:
                    node[part] = {}
                else:
                    raise ConfigError(f"override {text!r}: no section {'.'.join(path[:i + 1])!r} in the config")
            node = node[part]
        # task_kwargs / environment_kwargs / constraint / a distribution's class options are free-form;
        # elsewhere keys must exist
        free = any(p in ("task_kwargs", "environment_kwargs", "constraint", "obs_groups", "encoders", "distribution_cfg")
                   for p in path[:-1])
        if path[-1] not in node and not free:
            raise ConfigError(f"override {text!r}: unknown key {'.'.join(path)!r}")
        current = node.get(path[-1])
        if path == ["frames"] and value is not None:
            value = parse_frames(value)  # "4M", "2.5M", "500k" as well as plain numbers
        if isinstance(current, bool) and isinstance(value, str) and value.lower() in _YAML11_BOOL_WORDS:
            value = value.lower() in ("on", "yes", "y")  # a boolean key: the YAML 1.1 words mean what they say
        if _is_number(current) and not _is_number(value) and value is not None:
            raise ConfigError(f"override {text!r}: {'.'.join(path)} takes a number, got {value!r}")
        node[path[-1]] = value
    return cfg


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def build_config(agent: str, budget: str = "full", overrides: list[str] | None = None,
                 allow_any_class: bool = False) -> dict:
    """BASE <- AGENTS[agent] <- BUDGETS[budget] <- overrides, validated (``allow_any_class``: see ``validate``)."""
    if agent not in AGENTS:
        raise ConfigError(f"unknown preset {agent!r}; available: {', '.join(AGENTS)}")
    if budget not in BUDGETS:
        raise ConfigError(f"unknown budget {budget!r}; available: {', '.join(BUDGETS)}")
    cfg = merge(merge(BASE, AGENTS[agent]), BUDGETS[budget])
    cfg["preset"], cfg["budget"] = agent, budget
    preset_kwargs = set(cfg["env"]["task_kwargs"] or {})
    cfg = migrate_class_names(apply_overrides(cfg, overrides or []), "--set")
    given = {parse_override(o)[0][-1] for o in overrides or [] if parse_override(o)[0][:2] == ["env", "task_kwargs"]}
    _fit_task_kwargs(cfg, None, preset_kwargs - given)  # a budget's depth_size means nothing to the blind task
    cfg = resolve_budget(cfg, explicit_iterations=sets_iterations(overrides or []))
    validate(cfg, allow_any_class)
    return cfg


def sets_iterations(overrides: list[str]) -> bool:
    """Whether ``--set``-style overrides give runner.max_iterations explicitly (it then wins over frames)."""
    return any(parse_override(o)[0] == ["runner", "max_iterations"] for o in overrides)


def validate(cfg: dict, allow_any_class: bool = False) -> None:
    """Raise ConfigError for settings that would fail late or, worse, silently learn nothing.

    ``class_name`` entries must name callables of mjav, train or rsl_rl unless ``allow_any_class``
    (``--trust-config``): a config is code (``mjav.rl.trust``).
    """
    unknown = set(cfg) - set(BASE)
    if unknown:
        raise ConfigError(f"unknown top-level config keys {sorted(unknown)}; known: {sorted(BASE)}")
    runner, alg = cfg["runner"], cfg["runner"]["algorithm"]
    num_envs = resolved_num_envs(cfg)
    mini = int(alg["num_mini_batches"])
    if mini < 1 or num_envs // mini == 0:
        raise ConfigError(
            f"runner.algorithm.num_mini_batches={mini} with env.num_envs={num_envs}: recurrent mini-batches split "
            f"envs, so each would hold {num_envs // max(mini, 1)} envs and PPO would learn nothing"
        )
    if num_envs % mini:
        raise ConfigError(
            f"env.num_envs={num_envs} is not a multiple of runner.algorithm.num_mini_batches={mini}: rsl-rl's "
            f"recurrent mini-batches would silently drop the last {num_envs % mini} envs from every update"
        )
    shared = bool(alg.get("share_cnn_encoders"))
    critic = runner["critic"]["class_name"]
    if shared and critic != _SHARED_CRITIC:
        raise ConfigError(
            f"runner.algorithm.share_cnn_encoders=True with critic {critic!r}: the shared weights would be "
            f"stepped twice per update; use critic class {_SHARED_CRITIC!r} (or share_cnn_encoders=False)"
        )
    if not shared and critic == _SHARED_CRITIC:
        raise ConfigError(f"critic {_SHARED_CRITIC!r} needs runner.algorithm.share_cnn_encoders=True")
    if cfg.get("frames") is not None:
        parse_frames(cfg["frames"])
    for key in ("num_steps_per_env", "max_iterations", "save_interval", "log_interval"):
        if not isinstance(runner[key], int) or runner[key] < 1:
            raise ConfigError(f"runner.{key} must be a positive integer, got {runner[key]!r}")
    if alg.get("schedule") == "adaptive" and alg.get("desired_kl") is None:
        raise ConfigError("runner.algorithm.schedule='adaptive' needs runner.algorithm.desired_kl")
    _validate_device(cfg["device"])
    _validate_task_kwargs(cfg["env"])
    check_class_names(cfg, allow_any_class, ConfigError)
    _validate_distribution(runner["actor"].get("distribution_cfg"))
    constraint = cfg.get("constraint")
    if constraint is not None:
        if not (isinstance(constraint.get("budget_joules"), (int, float)) and constraint["budget_joules"] > 0):
            raise ConfigError(f"constraint.budget_joules must be > 0 joules, got {constraint.get('budget_joules')!r}")
        if constraint.get("lambda_lr", 0.0) < 0 or constraint.get("lambda_max", 1.0) <= 0:
            raise ConfigError("constraint.lambda_lr must be >= 0 and constraint.lambda_max > 0")
    if cfg.get("depth_penalty_ramp") is not None:
        penalty_ramp(cfg)


def penalty_ramp(cfg: dict) -> tuple[float, int, int] | None:
    """``(depth_penalty, start, end)`` of the config's ``depth_penalty_ramp`` (None without one); a
    ConfigError naming the key when the ramp has nothing to phase in or is not two frame counts."""
    ramp = cfg.get("depth_penalty_ramp")
    if ramp is None:
        return None
    if not isinstance(ramp, (list, tuple)) or len(ramp) != 2:
        raise ConfigError(f"depth_penalty_ramp={ramp!r}: write [start, end] in frames, e.g. [500k, 1M]")
    start, end = (0 if v in (0, "0") else parse_frames(v) for v in ramp)
    if start > end:
        raise ConfigError(f"depth_penalty_ramp={ramp!r}: start ({start:,} frames) is after end ({end:,})")
    refusal = ramp_refusal(cfg)
    if refusal is not None:
        raise ConfigError(refusal)
    from mjav.suite.navigation_tasks import task_options

    return float(task_options(cfg["env"]["task"], cfg["env"].get("task_kwargs"))["depth_penalty"]), start, end


def ramp_refusal(cfg: dict) -> str | None:
    """Why ``cfg``'s agent cannot take a ``depth_penalty_ramp`` (a ConfigError's line), or None if it can: its
    task must charge a depth request, without an energy constraint (which prices depth already)."""
    from mjav.suite.navigation_tasks import TASKS, task_options

    task = cfg["env"].get("task")
    if task not in TASKS or task not in TASKS.tagged("scheduled"):
        return (f"depth_penalty_ramp: task {task!r} does not request depth; it phases in a "
                f"depth-scheduling task's penalty ({', '.join(TASKS.tagged('scheduled'))})")
    if cfg.get("constraint") is not None:
        return "depth_penalty_ramp with a constraint: the energy budget prices depth already; drop one of the two"
    if float(task_options(task, cfg["env"].get("task_kwargs")).get("depth_penalty", 0.0)) == 0.0:
        return f"depth_penalty_ramp: env.task_kwargs.depth_penalty is 0 for {task!r}: nothing to phase in"
    return None


def _validate_distribution(distribution_cfg: dict | None) -> None:
    """An option the action distribution does not take, as a ConfigError before any env worker starts
    (the model builds the distribution only after the envs report their action count). Only for classes of
    mjav, train and rsl_rl: resolving another (allowed by ``--trust-config``) would import, that is run,
    its module at load time; it is checked when the model builds it."""
    if not distribution_cfg or not in_trusted_package(str(distribution_cfg.get("class_name") or "")):
        return
    from rsl_rl.utils import resolve_class

    dist_class, options = resolve_class(distribution_cfg)  # a copy without class_name
    try:
        inspect.signature(dist_class).bind(2, **options)  # output_dim: known only once the envs run
    except TypeError as exc:
        raise ConfigError(f"runner.actor.distribution_cfg ({distribution_cfg.get('class_name')}): {exc}") from None


def _validate_task_kwargs(env: dict) -> None:
    """The task's own option checks (mjav.suite.options), as a ConfigError naming the config key."""
    from mjav.errors import TaskOptionError
    from mjav.suite.navigation_tasks import TASKS, task_options

    if env.get("task") not in TASKS:
        return  # an unknown task is reported where the env is built, with the known names
    try:
        task_options(env["task"], env.get("task_kwargs"))
    except TaskOptionError as exc:
        raise ConfigError(f"env.task_kwargs: {exc}") from None


def _fit_task_kwargs(cfg: dict, source: str | None, only: set[str] | None = None) -> None:
    """Drop the task_kwargs of the previous layout's shared table that the task does not take (they were
    ignored), or only those of them in ``only``; with a ``source``, one notice line naming them."""
    from mjav.suite.navigation_tasks import TASKS, foreign_options

    env = cfg["env"]
    if env.get("task") in TASKS and isinstance(env.get("task_kwargs"), dict):
        dropped = [k for k in foreign_options(env["task"], env["task_kwargs"])[1] if only is None or k in only]
        env["task_kwargs"] = {k: v for k, v in env["task_kwargs"].items() if k not in dropped}
        if dropped and source:
            print(f"mjav: {source}: env.task_kwargs {dropped} are not options of task {env['task']!r} (they were "
                  "ignored); read without them", file=sys.stderr, flush=True)


def _validate_device(device: str) -> None:
    import torch

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1:
        # rsl-rl's multi-GPU path: torchrun, one process per GPU, NCCL all-reduce of gradients.
        local = int(os.environ.get("LOCAL_RANK", "0"))
        if not torch.cuda.is_available():
            raise ConfigError(f"WORLD_SIZE={world} (torchrun) needs CUDA; this machine has no CUDA device")
        if not torch.distributed.is_available() or not torch.distributed.is_nccl_available():
            raise ConfigError(f"WORLD_SIZE={world} (torchrun) needs torch.distributed with NCCL")
        if device != f"cuda:{local}":
            raise ConfigError(f"under torchrun device must be 'cuda:{local}' (LOCAL_RANK), got {device!r}")
    elif device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device={device!r} but CUDA is not available; use device=cpu")
    elif not device.startswith(("cpu", "cuda")):
        raise ConfigError(f"device must be 'cpu' or 'cuda[:N]', got {device!r}")


def save_config(cfg: dict, path: str | Path) -> None:
    """Write the config as YAML, atomically (a kill leaves the old file or the whole new one)."""
    atomic_write_bytes(Path(path), yaml.safe_dump(cfg, sort_keys=False).encode())


def load_config(path: str | Path, device: str | None = None, allow_any_class: bool = False) -> dict:
    """Read a config written by ``save_config`` (optionally moved to ``device``) and validate it.

    A run folder's config is code to be trusted like a script: its ``class_name`` entries are refused
    outside mjav, train and rsl_rl unless ``allow_any_class``.
    """
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"no training config at {path}")
    cfg = yaml.safe_load(path.read_text())
    if not isinstance(cfg, dict):
        raise ConfigError(f"{path} does not hold a config mapping")
    cfg = merge(BASE, migrate_class_names(cfg, str(path)))
    _fit_task_kwargs(cfg, str(path))
    if device is not None:
        cfg["device"] = device
    validate(cfg, allow_any_class)
    return cfg


def env_factory(cfg: dict, split: str | None = None, episode_stride: int | None = None) -> Any:
    """The picklable factory (``mjav.envs.vec.SuiteEnvFactory``) of the config's suite task."""
    from mjav.envs.vec import SuiteEnvFactory

    e = cfg["env"]
    scenes = tuple(e["scenes"]) if e["scenes"] else None
    return SuiteEnvFactory(task=e["task"], scenes=scenes, split=split or e["split"], domain=e["domain"],
                           task_kwargs=dict(e["task_kwargs"] or {}), environment_kwargs=e["environment_kwargs"],
                           episode_stride=episode_stride)


def train_cfg(cfg: dict, obs_keys: list[str]) -> dict:
    """rsl-rl's train config: the ``runner`` section with observation groups filled in (all keys by default)."""
    runner = {k: v for k, v in cfg["runner"].items()}
    if not runner.get("obs_groups"):
        runner["obs_groups"] = {"actor": list(obs_keys), "critic": list(obs_keys)}
    runner["run_name"] = cfg.get("preset")
    return runner

"""The trunk of the reference paper's policy: one CNN per image observation, the 1-D observations, and the GRU.

Architecture (after SoundSpaces' AudioNavBaselineNet, re-implemented here): a CNN per image observation (depth,
spectrogram, any registered image sensor: conv 32-64-64, then a 512-unit linear layer each), the 1-D
observation groups (pointgoal, the ``depth_on`` gate flag, ...) passed through unchanged, all concatenated into
a GRU (hidden 512). Each CNN follows a per-observation config (``encoders``, keyed by observation name: its
``layout`` of kernels and strides, the ``scale`` applied to its input, its ``gate`` flag), as rsl-rl's
``CNNModel`` takes one config per image; the default of each comes from the sensor's registration
(``mjav.sensors.registry.EncoderDefaults``), so a new image sensor needs no edit here.

A gated image's CNN only ever sees frames whose sensor is on (``<name>_on`` > 0.5): the on-frames are
index-selected, encoded, and scattered back; off-frames get a learned "sensor off" embedding. This holds when
acting and in the PPO update alike, where padded (invalid) time steps of recurrent mini-batches are not encoded.
The rsl-rl models built on this trunk are in ``mjav.rl.models``.
"""
from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.modules import RNN, HiddenState
from tensordict import TensorDict

from mjav.rl.precision import PRECISIONS, resolve_encoder_precision
from mjav.rl.recurrence import gru_with_starts
from mjav.rl.storage import RolloutSegments
from mjav.sensors.registry import sensor_info

# The reference paper's CNN layouts (kernel sizes, strides) are the sensors' registrations' EncoderDefaults:
# depth (8, 4, 3) / (4, 2, 2); the spectrogram (5, 3, 3) / (2, 2, 1) under 30 bins on a side, else (8, 4, 3) / (4, 2, 1).


def conv_stack(name: str, in_shape: tuple[int, int, int], layout: tuple, out_dim: int) -> nn.Sequential:
    """Conv(32)-ReLU-Conv(64)-ReLU-Conv(64)-Flatten-Linear(out_dim)-ReLU for a (C, H, W) input, Kaiming-initialised.

    Feed it channels-last inputs (``x.contiguous(memory_format=torch.channels_last)``)."""
    channels, height, width = in_shape
    kernels, strides = layout
    h, w = height, width
    for k, s in zip(kernels, strides):
        h, w = (h - k) // s + 1, (w - k) // s + 1
        if h < 1 or w < 1:
            raise ValueError(
                f"observation '{name}' of {height}x{width} is too small for its CNN (kernels {kernels}, strides {strides})"
            )
    # in-place ReLUs (a convolution's backward does not need its output) and channels-last weights:
    # oneDNN's convolutions ran 1.35x (spectrogram) and 1.5x (128^2 depth) faster forward + backward so
    layers = [
        nn.Conv2d(channels, 32, kernels[0], strides[0]), nn.ReLU(inplace=True),
        nn.Conv2d(32, 64, kernels[1], strides[1]), nn.ReLU(inplace=True),
        nn.Conv2d(64, 64, kernels[2], strides[2]),
        nn.Flatten(), nn.Linear(64 * h * w, out_dim), nn.ReLU(inplace=True),
    ]
    for layer in layers:
        if isinstance(layer, (nn.Conv2d, nn.Linear)):
            nn.init.kaiming_normal_(layer.weight, nonlinearity="relu")
            nn.init.zeros_(layer.bias)
    return nn.Sequential(*layers).to(memory_format=torch.channels_last)


def image_config(key: str, shape: tuple[int, ...], obs_keys, given: dict | None, depth_max: float = 10.0) -> dict:
    """The CNN config of image observation ``key`` (C, H, W): ``given`` over its sensor registration's defaults.

    ``{"layout": ((k1, k2, k3), (s1, s2, s3)), "scale": float, "gate": "<key>_on" when present, else None}``."""
    given = dict(given or {})
    unknown = set(given) - {"layout", "scale", "gate"}
    if unknown:
        raise ValueError(f"encoders[{key!r}]: unknown keys {sorted(unknown)}; use layout, scale and/or gate")
    if "layout" not in given or "scale" not in given:
        import mjav.suite  # noqa: F401  (registers the suite's sensors)

        try:
            defaults = sensor_info(key).encoder
        except KeyError as exc:
            raise ValueError(f"image observation '{key}' of shape {shape}: {exc.args[0]}; or give its CNN as "
                             f"actor encoders.{key}.layout and .scale") from None
        if defaults is None:
            raise ValueError(f"image observation '{key}': sensor {key!r} has no encoder defaults; give encoders.{key}")
        given.setdefault("layout", defaults.layout_for(shape))
        given.setdefault("scale", 1.0 / depth_max if key == "depth" else defaults.scale)
    gate = given.get("gate", f"{key}_on")
    layout = tuple(tuple(int(v) for v in part) for part in given["layout"])
    return {"layout": layout, "scale": float(given["scale"]), "gate": gate if gate in obs_keys else None}


def _rename_no_depth(state_dict, prefix, *args) -> None:
    """Checkpoints written before the per-observation encoders keep depth's off-embedding as ``no_depth``."""
    old = prefix + "no_depth"
    if old in state_dict:
        state_dict[prefix + "off_embedding.depth"] = state_dict.pop(old)


#: ``polar_log``'s floor inside the logarithm, metres: ln(d + 1 cm) stays finite at the goal.
LOG_DISTANCE_FLOOR = 0.01

#: ``polar_fourier``'s periods (metres) of the distance's sin/cos features, octaves around the 0.5 m step.
DISTANCE_PERIODS = (0.25, 0.5, 1.0, 2.0)

#: The GPS encodings of ``MultimodalTrunk``: name -> the keyword arguments of ``polar`` (None: the raw
#: (forward, left) reading).
POINTGOAL_ENCODINGS: dict[str, dict | None] = {
    "identity": None,
    "polar": {},
    "polar_log": {"log_distance": True},
    "polar_fourier": {"log_distance": True, "periods": DISTANCE_PERIODS},
}


def polar(goal: torch.Tensor, log_distance: bool = False, periods: tuple[float, ...] = ()) -> torch.Tensor:
    """(..., 2) goal vectors (forward, left) -> (..., 3) (distance, cos bearing, sin bearing); a goal
    at the robot's centre reads bearing 0. ``log_distance``: (..., 4), with ln(distance + 1 cm) after
    the distance. ``periods``: then sin and cos of 2 pi distance / period for each period, in order."""
    distance = goal.norm(dim=-1, keepdim=True)
    unit = torch.where(distance > 1e-6, goal / distance.clamp_min(1e-6), goal.new_tensor([1.0, 0.0]))
    parts = [distance, torch.log(distance + LOG_DISTANCE_FLOOR), unit] if log_distance else [distance, unit]
    for period in periods:
        phase = distance * (2.0 * torch.pi / period)
        parts.extend((torch.sin(phase), torch.cos(phase)))
    return torch.cat(parts, dim=-1)


def _map_state(state: HiddenState, fn) -> HiddenState:
    """Apply ``fn`` to a GRU state or to both tensors of an LSTM state."""
    return tuple(fn(h) for h in state) if isinstance(state, tuple) else fn(state)


def _map_state2(state: HiddenState, other: HiddenState, fn) -> HiddenState:
    """``fn(h, h_other)`` over matching GRU/LSTM states."""
    return tuple(fn(h, o) for h, o in zip(state, other)) if isinstance(state, tuple) else fn(state, other)


class MultimodalTrunk(nn.Module):
    """Encoders + recurrent core; owns the GRU hidden state of the rollout."""

    def __init__(
        self,
        obs: TensorDict,
        groups: list[str],
        encoder_dim: int = 512,
        rnn_type: str = "gru",
        rnn_hidden_dim: int = 512,
        rnn_num_layers: int = 1,
        depth_max: float = 10.0,
        encoder_precision: str = "fp32",
        pointgoal_encoding: str = "identity",
        pointgoal_key: str = "pointgoal",
        encoders: dict[str, dict] | None = None,
    ) -> None:
        """Build encoders for the observation groups ``groups`` of ``obs`` (a (num_envs, ...) TensorDict).

        ``encoders``: per image observation, ``{"layout": [[k1, k2, k3], [s1, s2, s3]], "scale": x, "gate": key}``
        overriding its registration's defaults (``depth_max`` sets depth's scale to ``1 / depth_max``).

        ``pointgoal_encoding="polar"`` feeds the GPS+compass reading (forward, left) as (distance,
        cos bearing, sin bearing), as Habitat's PointNav baselines do: turning is then the sign of one
        input and stopping a threshold on another, where the raw vector needs a ratio and a norm.
        ``"polar_log"`` adds ln(distance + 1 cm): near the goal, where the stop decision is made, it
        spreads distances out (0.2 and 0.25 m differ by 0.21 there, by 0.05 in metres), while far
        away it grows slowly. A policy on ``"polar"`` stopped confidently just outside the 0.2 m
        success radius (docs/campaign.md, "The stop just outside the goal").
        ``"polar_fourier"`` adds sin and cos of 2 pi distance / p for p in ``DISTANCE_PERIODS``: the
        phase of the distance against the 0.5 m forward step. Walking straight at the goal, a remainder
        of 0.2-0.3 m (distance mod 0.5) ends 0.2-0.3 m away whatever the agent does next, a trap the
        agent must see coming steps ahead; in metres or their log it is a sawtooth, here one
        threshold on a feature. In the campaign's pilot it did not help (docs/campaign.md, "The 0.5 m
        step's trap": val success 0.337 against polar_log's 0.423 at 751k frames).

        ``encoder_precision="bf16"`` runs the CNNs under bfloat16 autocast (their features return as
        float32; the GRU and heads stay float32): on CPUs with AMX (e.g. Xeon Sapphire Rapids) the
        encoders' forward + backward ran 1.5x (spectrogram) and 1.8x (128^2 depth) faster;
        ``"auto"`` picks bf16 only where it times faster on this machine (:mod:`mjav.rl.precision`).
        """
        super().__init__()
        if encoder_precision not in PRECISIONS:
            raise ValueError(f"encoder_precision must be one of {', '.join(map(repr, PRECISIONS))}, "
                             f"got {encoder_precision!r}")
        if pointgoal_encoding not in POINTGOAL_ENCODINGS:
            raise ValueError(f"pointgoal_encoding must be one of {', '.join(map(repr, POINTGOAL_ENCODINGS))}, "
                             f"got {pointgoal_encoding!r}")
        self.polar_kwargs = POINTGOAL_ENCODINGS[pointgoal_encoding]
        self.polar_key = pointgoal_key if self.polar_kwargs is not None else None
        self.bf16 = False  # set below, once the encoders exist (``auto`` times them)
        self.groups = list(groups)
        self.image_keys: list[str] = []
        self.image_shapes: dict[str, tuple[int, ...]] = {}  # (C, H, W) per image key, for encoder_flops
        self.image_cfg: dict[str, dict] = {}  # the resolved per-observation config
        self.vector_keys: list[str] = []
        self.encoders = nn.ModuleDict()
        self.off_embedding = nn.ParameterDict()  # gated image key -> its learned "sensor off" features
        feature_dim = 0
        for key in self.groups:
            shape = tuple(obs[key].shape[1:])
            if len(shape) == 3:
                cfg = image_config(key, shape, obs.keys(), (encoders or {}).get(key), depth_max)
                self.encoders[key] = conv_stack(key, shape, cfg["layout"], encoder_dim)
                if cfg["gate"] is not None:
                    self.off_embedding[key] = nn.Parameter(torch.zeros(encoder_dim))
                self.image_keys.append(key)
                self.image_shapes[key] = shape
                self.image_cfg[key] = cfg
                feature_dim += encoder_dim
            elif len(shape) == 1:
                if key == self.polar_key and shape != (2,):
                    raise ValueError(f"pointgoal_encoding={pointgoal_encoding!r} needs a (2,) '{key}' observation, "
                                     f"got {shape}")
                self.vector_keys.append(key)
                feature_dim += (polar(torch.zeros(1, 2), **self.polar_kwargs).shape[-1] if key == self.polar_key
                                else shape[0])
            else:
                raise ValueError(f"observation group '{key}' of shape {shape}: only images (C, H, W) and 1-D "
                                 "vectors are supported")
        self.encoder_precision = resolve_encoder_precision(
            encoder_precision, {k: self.encoders[k] for k in self.image_keys}, self.image_shapes)
        self.bf16 = self.encoder_precision == "bf16"
        self._register_load_state_dict_pre_hook(_rename_no_depth)
        self.feature_dim = feature_dim
        self.rnn = RNN(feature_dim, rnn_hidden_dim, rnn_num_layers, rnn_type)
        for name, param in self.rnn.rnn.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(param)
            else:
                nn.init.zeros_(param)
        self.hidden_dim = rnn_hidden_dim
        self._cache: tuple | None = None

    @property
    def gated(self) -> bool:
        """Whether any image encoder is gated (runs on its sensor's on-frames only)."""
        return len(self.off_embedding) > 0

    def _needed_keys(self) -> list[str]:
        gates = [self.image_cfg[k]["gate"] for k in self.off_embedding]
        return self.groups + [g for g in gates if g not in self.groups]

    def _encoder(self, key: str, x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=self.bf16):
            return self.encoders[key](x).float()

    def encode(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """Features (B, feature_dim) of a flat batch; a gated CNN runs only on the frames whose sensor is on."""
        parts = []
        for key in self.image_keys:
            x = obs[key].contiguous(memory_format=torch.channels_last)  # the encoders' layout (conv_stack)
            cfg = self.image_cfg[key]
            if cfg["scale"] != 1.0:
                x = x * cfg["scale"]  # e.g. depth metres in [0, 10] -> [0, 1]
            if key in self.off_embedding:
                on_idx = (obs[cfg["gate"]].reshape(-1) > 0.5).nonzero().squeeze(1)
                emb = self.off_embedding[key].expand(x.shape[0], -1)
                if on_idx.numel() > 0:
                    emb = emb.index_copy(0, on_idx, self._encoder(key, x.index_select(0, on_idx)))
                parts.append(emb)
                continue
            parts.append(self._encoder(key, x))
        parts.extend(polar(obs[key], **self.polar_kwargs) if key == self.polar_key else obs[key]
                     for key in self.vector_keys)
        return torch.cat(parts, dim=-1)

    def _run_segments(self, x: torch.Tensor, starts: torch.Tensor, start_state) -> torch.Tensor:
        """RNN over a (T, N, F) rollout; where ``starts[t, n]`` (a trajectory begins) the state is reset to
        ``start_state(t, envs)``, the stored one. A GRU runs as one input projection and a step loop; an
        LSTM as one call per stretch between trajectory starts."""
        if isinstance(self.rnn.rnn, nn.GRU):  # one input projection and a step loop (mjav.rl.recurrence)
            return gru_with_starts(self.rnn.rnn, x, starts, start_state)
        steps = x.shape[0]
        cuts = starts.any(dim=1).nonzero().squeeze(1).tolist() + [steps]
        if cuts[0] != 0:
            raise ValueError("every env must start a trajectory at the first step of the rollout")
        state, outputs = None, []
        for t0, t1 in zip(cuts[:-1], cuts[1:]):
            envs = starts[t0].nonzero().squeeze(1)
            fresh = start_state(t0, envs)
            state = fresh if state is None else _map_state2(state, fresh, lambda h, h0: h.index_copy(1, envs, h0))
            out, state = self.rnn.rnn(x[t0:t1], state)
            outputs.append(out)
        return torch.cat(outputs, dim=0)

    def _segments_latent(self, obs: TensorDict, segments: RolloutSegments, hidden_state: HiddenState) -> torch.Tensor:
        """Latent (T, N, H) of an unpadded rollout mini-batch (``mjav.rl.storage.SegmentRolloutStorage``)."""
        if hidden_state is None:
            raise ValueError("hidden states not passed to the trunk during the policy update")
        steps, envs = segments.starts.shape
        feats = self.encode({k: obs[k].reshape(steps * envs, *obs[k].shape[2:]) for k in self._needed_keys()})
        x = feats.view(steps, envs, self.feature_dim)
        # hidden_state: the stored state of every step, (T, L, N, H) (a pair of them for an LSTM)
        return self._run_segments(x, segments.starts, lambda t, idx: _map_state(hidden_state, lambda h: h[t].index_select(1, idx)))

    def _padded_latent(self, obs: TensorDict, masks: torch.Tensor, hidden_state: HiddenState) -> torch.Tensor:
        """Latent (T, N, H) of an rsl-rl padded recurrent mini-batch, without running anything on its padding.

        rsl-rl pads each trajectory (episode piece) to the rollout length T. The valid frames, taken
        trajectory by trajectory, are exactly the rollout in (env, time) order, so they are encoded once and
        the GRU runs over the (T, N) rollout itself (``_run_segments``).
        """
        if hidden_state is None:
            raise ValueError("hidden states not passed to the trunk during the policy update")
        steps = masks.shape[0]
        by_traj = masks.t()  # (trajectories, T): row-major order = trajectory after trajectory
        feats = self.encode({k: obs[k].transpose(0, 1)[by_traj] for k in self._needed_keys()})
        if feats.shape[0] % steps:
            raise ValueError(f"{feats.shape[0]} valid steps do not fill whole envs of {steps} steps")
        x = feats.view(-1, steps, self.feature_dim).transpose(0, 1)  # (T, N, F)
        lengths = by_traj.sum(dim=1)
        first = torch.cumsum(lengths, 0) - lengths  # flat (env-major) index of each trajectory's first step
        traj_at = torch.full((steps, x.shape[1]), -1, dtype=torch.long, device=x.device)
        traj_at[first % steps, first // steps] = torch.arange(first.numel(), device=x.device)
        return self._run_segments(x, traj_at >= 0,
                                  lambda t, idx: _map_state(hidden_state, lambda h: h.index_select(1, traj_at[t, idx])))

    def forward(self, obs: TensorDict, masks: torch.Tensor | RolloutSegments | None = None,
                hidden_state: HiddenState = None) -> torch.Tensor:
        """Latent (N, H) when acting (advances the stored hidden state), else (T, N, H) for a mini-batch:
        unpadded (``masks`` a RolloutSegments) or rsl-rl's padded trajectories (``masks`` a bool tensor)."""
        if masks is None:
            latent = self.rnn(self.encode({k: obs[k] for k in self._needed_keys()})).squeeze(0)
        elif isinstance(masks, RolloutSegments):
            latent = self._segments_latent(obs, masks, hidden_state)
        else:
            latent = self._padded_latent(obs, masks, hidden_state)
        self._cache = (obs, masks, latent)
        return latent

    def latent_for(self, obs: TensorDict, masks: torch.Tensor | None) -> torch.Tensor:
        """The latent of the actor's last forward on these very observations, else a side-effect-free step."""
        if self._cache is not None and self._cache[0] is obs and self._cache[1] is masks:
            latent = self._cache[2]
            self._cache = None  # consumed: don't keep the batch's autograd graph alive
            return latent
        if masks is not None:
            raise RuntimeError(
                "SharedTrunkCritic in a batch update must be called right after the actor on the same batch"
            )
        # Value of a new observation (PPO's bootstrap): one GRU step from the current state, not stored.
        x = self.encode({k: obs[k] for k in self._needed_keys()})
        out, _ = self.rnn.rnn(x.unsqueeze(0), self.rnn.hidden_state)
        return out.squeeze(0)

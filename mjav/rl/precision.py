"""``encoder_precision="auto"``: run the CNN encoders in bfloat16 only where this CPU is measured to gain.

bf16 autocast pays on CPUs with AMX tiles (the development Xeon: the 128² depth encoder's forward +
backward 1.8x, the spectrogram encoder's 1.5x, PPO training 154 against 117-120 frames/s) and costs
elsewhere (without AMX, oneDNN emulates bf16 convolutions and they run slower than fp32). A campaign
that moves between machines must not carry one machine's choice to the next, so ``auto`` times the
model's own encoders on this machine, once per process and input layout, and picks bf16 only when it is
at least :data:`MIN_SPEEDUP` times faster. The weights stay float32 either way (autocast), so a run may
continue on another machine with the other precision.
"""
from __future__ import annotations

import statistics
import sys
import time

import torch
import torch.nn as nn

#: bf16 must beat fp32 by this factor (a margin over timing noise on a shared host: AMX gives 1.5-1.8x)
MIN_SPEEDUP = 1.2
PRECISIONS = ("fp32", "bf16", "auto")
_CHOICES: dict[tuple, tuple[str, dict[str, float]]] = {}


def _step_seconds(encoders: dict[str, nn.Module], shapes: dict[str, tuple[int, ...]], bf16: bool, batch: int,
                  reps: int) -> float:
    """Median CPU time of this thread for one forward + backward of every encoder on a random ``batch``,
    after three untimed passes (oneDNN builds its bf16 kernels on first use: the first pass took 10x longer).

    The inputs come from a private generator: the global RNG is left as it was, so a model's weights
    and an evaluation's sampled actions do not depend on whether this process timed the layout before
    (a fresh ``mjav-eval`` process times it, the campaign's process had timed it while training).
    """
    generator = torch.Generator().manual_seed(0)
    xs = {k: torch.rand(batch, *s, generator=generator).contiguous(memory_format=torch.channels_last)
          for k, s in shapes.items()}
    times = []
    for rep in range(reps + 3):
        t0 = time.thread_time()
        for key, enc in encoders.items():
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                out = enc(xs[key]).float()
            out.sum().backward()
        if rep >= 3:
            times.append(time.thread_time() - t0)
    for enc in encoders.values():
        enc.zero_grad(set_to_none=True)
    return statistics.median(times)


def _timings(encoders: dict[str, nn.Module], shapes: dict[str, tuple[int, ...]], batch: int, reps: int,
             rounds: int = 3) -> dict[str, float]:
    """ms per forward + backward for each precision, on one thread, in CPU time: the median over
    ``rounds`` alternating rounds. Wall time on a shared host misled: with a training run on both
    cores (the campaign is niced) bf16 read 0.46x of fp32 by the wall clock, while the CPU time of one
    thread read 1.6x on the same AMX Xeon (fp32 40-46 ms, bf16 25-27 ms per 32 frames), as quiet runs do."""
    got: dict[str, list[float]] = {"fp32": [], "bf16": []}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for _ in range(rounds):
            for name in got:
                got[name].append(1e3 * _step_seconds(encoders, shapes, name == "bf16", batch, reps))
    finally:
        torch.set_num_threads(threads)
    return {name: statistics.median(v) for name, v in got.items()}


def resolve_encoder_precision(precision: str, encoders: dict[str, nn.Module], shapes: dict[str, tuple[int, ...]],
                              batch: int = 32, reps: int = 3) -> str:
    """``precision`` itself unless ``"auto"``; then ``"bf16"`` or ``"fp32"`` by timing ``encoders`` here.

    ``encoders``: image key -> CNN taking (B, C, H, W) channels-last input; ``shapes``: key -> (C, H, W).
    The choice is made once per process and layout (the timing takes ~2-5 s) and reported in one line
    on stderr.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"encoder_precision must be one of {', '.join(map(repr, PRECISIONS))}, got {precision!r}")
    if precision != "auto":
        return precision
    if not encoders:
        return "fp32"
    key = tuple(sorted(shapes.items()))
    if key not in _CHOICES:
        ms = _timings(encoders, shapes, batch, reps)
        choice = "bf16" if ms["fp32"] >= MIN_SPEEDUP * ms["bf16"] else "fp32"
        _CHOICES[key] = (choice, ms)
        print(f"mjav: encoder_precision auto -> {choice} (encoders' forward+backward of {batch} frames, one thread, "
              f"CPU time: fp32 "
              f"{ms['fp32']:.0f} ms, bf16 {ms['bf16']:.0f} ms, {ms['fp32'] / ms['bf16']:.2f}x; bf16 needs "
              f">= {MIN_SPEEDUP}x)", file=sys.stderr, flush=True)
    return _CHOICES[key][0]


def measured_choices() -> dict[tuple, tuple[str, dict[str, float]]]:
    """The choices ``auto`` made in this process (layout key -> (precision, ms per precision))."""
    return dict(_CHOICES)

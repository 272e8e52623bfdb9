"""The baked acoustic responses of a scene: what a binaural renderer needs for any heading.

For each (source, receiver) pair an :class:`AcousticBake` holds

* the early arrivals - direct sound (if not occluded) and validated specular reflections - each with
  a delay, per-band energy (fluence of a unit-energy source, 1/m^2) and a world-frame direction of
  arrival (unit vector from the receiver toward where the sound comes from);
* the late tail - per band its total energy, exponential decay time and onset - and the fraction of
  late energy arriving from each world azimuth sector.

Nothing depends on the listener's heading, so one bake serves a continuous heading.
"""
from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Iterable, NamedTuple, Protocol

import numpy as np

from mjav.errors import MjavError


class Arrivals(NamedTuple):
    """Early arrivals of one pair, sorted by delay."""

    delay: np.ndarray  # (K,) s
    energy: np.ndarray  # (K, B) 1/m^2
    direction: np.ndarray  # (K, 3) unit, world frame, receiver -> apparent source
    order: np.ndarray  # (K,) reflection order, 0 = direct


class LateTail(NamedTuple):
    """Parametric late tail of one pair."""

    energy: np.ndarray  # (B,) total late fluence, 1/m^2
    tau: np.ndarray  # (B,) decay time constant, s (RT60 = 6 ln 10 tau)
    onset: np.ndarray  # (B,) s
    sectors: np.ndarray  # (S,) fraction of late energy per world azimuth sector (sector k: [k, k+1) * 360/S deg)


def late_rate(late: LateTail, t: np.ndarray) -> np.ndarray:
    """Late fluence rate (1/(m^2 s)) at times ``t`` (T,), per band: (T, B)."""
    t = np.asarray(t, np.float64)[:, None]
    tau = np.maximum(late.tau, 1e-4)[None]
    rate = late.energy[None] / tau * np.exp(-(t - late.onset[None]) / tau)
    return np.where(t >= late.onset[None], rate, 0.0)


class SourceArrays(Protocol):
    """Where a bake's per-source arrays come from (``mjav.acoustics.bake.SourceStore``)."""

    def load(self, i: int) -> dict[str, np.ndarray]:
        """Source ``i``'s arrays (read or baked)."""

    def ensure(self, indices: Iterable[int], num_workers: int = 2, progress: bool = True) -> None:
        """Have the sources of ``indices`` baked (in parallel) before they are used."""


#: what each source's arrays hold: early arrivals of all receivers (``offsets`` (R + 1,) into the (K, ...)
#: arrival arrays, sorted by receiver, then delay) and the late tail per receiver
SOURCE_KEYS = frozenset({"offsets", "delay", "energy", "direction", "order", "late_energy", "late_tau", "late_onset",
                         "late_sectors", "direct_visible", "escaped"})


class AcousticBake:
    """Baked responses for S sources x R receivers; a source's arrays are read (or baked) on its first use."""

    def __init__(self, sources: np.ndarray, receivers: np.ndarray, meta: dict, store: SourceArrays,
                 path: Path | None = None) -> None:
        self.sources = sources
        self.receivers = receivers
        self.meta = meta
        self.store = store
        self.path = path  # the cache folder (None: held in memory only)
        self.bands = np.asarray(self.meta["bands"], np.float64)
        self._arrays: list[dict[str, np.ndarray] | None] = [None] * len(sources)

    @property
    def num_sources(self) -> int:
        """S."""
        return len(self.sources)

    @property
    def num_receivers(self) -> int:
        """R."""
        return len(self.receivers)

    @property
    def params(self) -> dict:
        """The AcousticParams the bake was made with, as a dict."""
        return self.meta["params"]

    def ensure(self, indices: Iterable[int] | None = None, num_workers: int = 2, progress: bool = True) -> None:
        """Bake the sources of ``indices`` (all: None) not baked yet, over ``num_workers`` processes."""
        wanted = range(self.num_sources) if indices is None else indices
        self.store.ensure([i for i in wanted if not (0 <= i < self.num_sources and self._arrays[i] is not None)],
                          num_workers, progress)

    def source_arrays(self, s: int) -> dict[str, np.ndarray]:
        """Everything baked for source ``s`` (:data:`SOURCE_KEYS`), read or baked on first use."""
        arrays = self._arrays[s]
        if arrays is None:
            arrays = self.store.load(s)
            missing = SOURCE_KEYS - set(arrays)
            if missing:
                raise MjavError(f"acoustic bake {self.path or '(in memory)'}: source {s} lacks arrays {sorted(missing)}")
            self._arrays[s] = arrays
        return arrays

    def _check(self, s: int, r: int) -> dict[str, np.ndarray]:
        if not (0 <= s < self.num_sources and 0 <= r < self.num_receivers):
            raise IndexError(f"pair (source {s}, receiver {r}) outside the bake's "
                             f"{self.num_sources} x {self.num_receivers}")
        return self.source_arrays(int(s))

    def arrivals(self, s: int, r: int) -> Arrivals:
        """Early arrivals of source ``s`` at receiver ``r``."""
        g = self._check(s, r)
        a, b = g["offsets"][r], g["offsets"][r + 1]
        return Arrivals(g["delay"][a:b].astype(np.float64), g["energy"][a:b].astype(np.float64),
                        g["direction"][a:b].astype(np.float64), g["order"][a:b])

    def late(self, s: int, r: int) -> LateTail:
        """Late tail of source ``s`` at receiver ``r``."""
        g = self._check(s, r)
        return LateTail(g["late_energy"][r].astype(np.float64), g["late_tau"][r].astype(np.float64),
                        g["late_onset"][r].astype(np.float64), g["late_sectors"][r].astype(np.float64))

    def direct_visible(self, s: int, r: int) -> bool:
        """Whether receiver ``r`` sees source ``s`` (a direct arrival exists)."""
        return bool(self._check(s, r)["direct_visible"][r])

    @cached_property
    def _tree(self):
        from scipy.spatial import cKDTree

        return cKDTree(self.receivers[:, :2])

    def nearest_receiver(self, xy) -> int | np.ndarray:
        """Index of the receiver nearest (in the floor plane) to ``xy`` (2,) or to each of (N, 2)."""
        xy = np.asarray(xy, np.float64)
        if xy.shape[-1] != 2 or not np.isfinite(xy).all():
            raise ValueError(f"nearest_receiver: expected finite (2,) or (N, 2) xy, got shape {xy.shape}")
        _, idx = self._tree.query(xy)
        return int(idx) if xy.ndim == 1 else np.asarray(idx)

    def energy_response(self, s: int, r: int, dt: float = 1e-3, t_max: float = 1.0) -> np.ndarray:
        """Energy per time bin (T, B) of the whole response, early arrivals plus tail (1/m^2)."""
        n = int(np.ceil(t_max / dt))
        out = np.zeros((n, len(self.bands)))
        arr = self.arrivals(s, r)
        k = np.floor(arr.delay / dt).astype(int)
        ok = k < n
        np.add.at(out, k[ok], arr.energy[ok])
        t = (np.arange(n) + 0.5) * dt
        return out + late_rate(self.late(s, r), t) * dt

    def rt60(self, s: int, r: int, lo_db: float = -5.0, hi_db: float = -35.0) -> np.ndarray:
        """Reverberation time per band (s) from the energy response, T30 by default (Schroeder fit)."""
        from mjav.acoustics.tracer import decay_time

        e = self.energy_response(s, r, dt=1e-3, t_max=3.0)
        return 6.0 * np.log(10.0) * decay_time(e, 1e-3, lo_db, hi_db)

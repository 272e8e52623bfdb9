"""Stochastic ray tracing for the late reverberant tail, all receivers of one source at once.

Rays leave the source with equal energy and reflect off the mesh: each reflection multiplies their
band energies by (1 - absorption) and, with the surface's scattering probability, sends them in a
Lambert-distributed direction instead of the mirror direction. Energy is recorded at receiver
spheres with the track-length estimator (fluence = sum of energy x path length inside / volume),
in time bins and world azimuth sectors. Rays that have only reflected specularly, at most
``max_order`` times, are not recorded: those paths are the exact image sources of
:mod:`mjav.acoustics.early`. Air absorption depends only on path length = c t, so it is applied to
the histogram afterwards.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mjav.acoustics.geometry import SURFACE_EPS, RayEngine

if TYPE_CHECKING:
    from scipy.sparse import csr_matrix


@dataclass
class TailHistogram:
    """Recorded late energy of one source."""

    energy: np.ndarray  # (R, T, B) fluence per time bin, 1/m^2 (a unit-energy source)
    sectors: np.ndarray  # (R, S) band-summed energy per world azimuth sector of arrival
    dt: float  # bin width, s
    escaped: float  # fraction of the emitted energy lost through gaps in the mesh
    ray_support: np.ndarray | None = None  # (T, B) effective number of rays behind each bin (all receivers)


class ReceiverSpheres:
    """Spatial hash of receiver spheres: which receivers contain each of many points."""

    def __init__(self, receivers: np.ndarray, radius: float) -> None:
        self.receivers = np.asarray(receivers, np.float64)
        self.radius = float(radius)
        self.volume = 4.0 / 3.0 * np.pi * radius**3
        self.lo = self.receivers.min(0) - radius
        self.dims = np.floor((self.receivers.max(0) + radius - self.lo) / radius).astype(np.int64) + 1
        cell = np.floor((self.receivers - self.lo) / radius).astype(np.int64)
        offs = np.stack(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij"), -1).reshape(-1, 3)
        nb = cell[:, None, :] + offs[None]  # every cell a point within ``radius`` of receiver i can be in
        inside = np.all((nb >= 0) & (nb < self.dims), axis=2)
        rec = np.broadcast_to(np.arange(len(cell))[:, None], inside.shape)[inside]
        flat = self._flat(nb[inside])
        order = np.lexsort((rec, flat))
        flat, rec = flat[order], rec[order]
        cells, start, count = np.unique(flat, return_index=True, return_counts=True)
        k = int(count.max())
        table = np.full((int(np.prod(self.dims)), k), -1, np.int64)
        col = np.arange(len(flat)) - np.repeat(start, count)
        table[flat, col] = rec
        self.table = table

    def _flat(self, c: np.ndarray) -> np.ndarray:
        return (c[..., 0] * self.dims[1] + c[..., 1]) * self.dims[2] + c[..., 2]

    def lookup(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pairs (point index, receiver index) with the point inside the receiver's sphere."""
        c = np.floor((pts - self.lo) / self.radius).astype(np.int64)
        ok = np.all((c >= 0) & (c < self.dims), axis=1)
        pi = np.flatnonzero(ok)
        cand = self.table[self._flat(c[ok])]  # (P, K)
        p_idx = np.repeat(pi, cand.shape[1])
        r_idx = cand.ravel()
        m = r_idx >= 0
        p_idx, r_idx = p_idx[m], r_idx[m]
        d = pts[p_idx] - self.receivers[r_idx]
        inside = np.einsum("ij,ij->i", d, d) <= self.radius**2
        return p_idx[inside], r_idx[inside]


def _lambert(normals: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Cosine-distributed directions about ``normals`` (normal + uniform unit vector, normalised)."""
    v = rng.normal(size=normals.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    d = normals + v
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    return d


class _Recorder:
    """Accumulates track-length samples of ray segments into (receiver, time bin, band) bins."""

    def __init__(self, spheres: ReceiverSpheres, n_bins: int, n_bands: int, n_sectors: int, dt: float,
                 c: float, step: float, rng: np.random.Generator) -> None:
        self.s, self.T, self.S, self.rng = spheres, n_bins, n_sectors, rng
        self.dt, self.c, self.step = dt, c, step
        r = len(spheres.receivers)
        self.hist = np.zeros((r * n_bins, n_bands))
        self.sec = np.zeros(r * n_sectors)
        self.ray_keys: list[np.ndarray] | None = None  # ray * T + time bin of every recorded sample
        self.ray_energy: list[np.ndarray] = []  # its band energies
        self.zlo = spheres.receivers[:, 2].min() - spheres.radius
        self.zhi = spheres.receivers[:, 2].max() + spheres.radius

    def add(self, o: np.ndarray, d: np.ndarray, length: np.ndarray, path0: np.ndarray, energy: np.ndarray,
            ray: np.ndarray | None = None) -> None:
        # only the part of each segment inside the slab holding the receiver spheres can count
        dz = d[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (self.zlo - o[:, 2]) / dz, (self.zhi - o[:, 2]) / dz
        flat = np.abs(dz) < 1e-12
        inside = (o[:, 2] >= self.zlo) & (o[:, 2] <= self.zhi)
        t0 = np.where(flat, np.where(inside, 0.0, np.inf), np.maximum(0.0, np.minimum(ta, tb)))
        t1 = np.where(flat, np.where(inside, length, -np.inf), np.minimum(length, np.maximum(ta, tb)))
        keep = np.flatnonzero(t1 > t0)
        if len(keep) == 0:
            return
        t0, span = t0[keep], t1[keep] - t0[keep]
        n = np.ceil(span / self.step).astype(np.int64)
        seg = np.repeat(np.arange(len(keep)), n)
        local = np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)
        jitter = self.rng.random(len(keep))  # a randomly shifted lattice of sample points per segment
        tt = t0[seg] + (local + jitter[seg]) / n[seg] * span[seg]
        pts = o[keep][seg] + d[keep][seg] * tt[:, None]
        pi, ri = self.s.lookup(pts)
        if len(pi) == 0:
            return
        # samples only discover which spheres a segment crosses; the chord is then exact
        r_count = len(self.s.receivers)
        pair = np.unique(seg[pi] * r_count + ri)
        sg, ri = pair // r_count, pair % r_count
        src = keep[sg]
        w = self.s.receivers[ri] - o[src]
        b = np.einsum("ij,ij->i", w, d[src])
        half = np.sqrt(np.maximum(self.s.radius**2 - (np.einsum("ij,ij->i", w, w) - b * b), 0.0))
        ta, tb = np.maximum(b - half, 0.0), np.minimum(b + half, length[src])
        chord = np.maximum(tb - ta, 0.0)
        # a chord shorter than the lattice step is found with probability chord / step: weight it
        # by the inverse (Horvitz-Thompson), so the track length stays unbiased
        track = np.maximum(chord, span[sg] / n[sg]) * (chord > 0)
        tbin = np.floor((path0[src] + 0.5 * (ta + tb)) / (self.c * self.dt)).astype(np.int64)
        ok = (tbin < self.T) & (track > 0)
        ri, src, tbin = ri[ok], src[ok], tbin[ok]
        w = energy[src] * (track[ok] / self.s.volume)[:, None]
        idx = ri * self.T + tbin
        for b in range(w.shape[1]):
            self.hist[:, b] += np.bincount(idx, w[:, b], minlength=len(self.hist))
        if self.ray_keys is not None and ray is not None:
            self.ray_keys.append(ray[src] * self.T + tbin)
            self.ray_energy.append(w)
        az = np.arctan2(-d[src, 1], -d[src, 0]) % (2 * np.pi)  # sound arrives from -d
        sector = np.minimum((az / (2 * np.pi) * self.S).astype(np.int64), self.S - 1)
        self.sec += np.bincount(ri * self.S + sector, w.sum(1), minlength=len(self.sec))


def trace_tail(engine: RayEngine, src: np.ndarray, receivers: np.ndarray, *, n_rays: int, max_order: int,
               radius: float, dt: float, max_time: float, c: float, air: np.ndarray, n_sectors: int,
               step: float, energy_floor_db: float, rng: np.random.Generator) -> TailHistogram:
    """Trace ``n_rays`` stochastic rays from ``src`` and record the late energy at every receiver."""
    n_bands = engine.face_absorption.shape[1]
    n_bins = int(np.ceil(max_time / dt))
    spheres = ReceiverSpheres(receivers, radius)
    rec = _Recorder(spheres, n_bins, n_bands, n_sectors, dt, c, step, rng)
    rec.ray_keys = []
    ids = np.arange(n_rays)
    d = rng.normal(size=(n_rays, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.repeat(np.asarray(src, np.float64)[None], n_rays, 0)
    energy = np.full((n_rays, n_bands), 1.0 / n_rays)
    path = np.zeros(n_rays)
    specular = np.ones(n_rays, bool)
    order = np.zeros(n_rays, np.int64)
    max_path = c * max_time
    floor = 10.0 ** (energy_floor_db / 10.0) / n_rays
    escaped = 0.0
    while len(o):
        tri, t = engine.first_hit(o, d)
        seg = np.minimum(t, max_path - path)
        record = ~(specular & (order <= max_order))
        if record.any():
            r = np.flatnonzero(record)
            rec.add(o[r], d[r], seg[r], path[r], energy[r], ids[r])
        miss = tri < 0
        escaped += float(energy[miss].mean(1).sum())
        alive = ~miss & (path + t < max_path)
        o, d, t, tri, path, ids = o[alive], d[alive], t[alive], tri[alive], path[alive] + t[alive], ids[alive]
        energy, specular, order = energy[alive] * (1.0 - engine.face_absorption[tri]), specular[alive], order[alive] + 1
        n = engine.facing_normals(tri, d)
        o = o + d * t[:, None] + n * SURFACE_EPS  # the hit point, just off the surface
        scatter = rng.random(len(tri)) < engine.face_scattering[tri]
        specular &= ~scatter
        mirror = d - 2.0 * np.einsum("ij,ij->i", d, n)[:, None] * n
        d = np.where(scatter[:, None], _lambert(n, rng), mirror)
        strong = energy.max(1) > floor
        o, d, path, energy, ids = o[strong], d[strong], path[strong], energy[strong], ids[strong]
        specular, order = specular[strong], order[strong]
    hist = rec.hist.reshape(len(receivers), n_bins, n_bands)
    centres = (np.arange(n_bins) + 0.5) * dt * c
    hist *= np.exp(-np.outer(centres, air))[None]
    support = _ray_support(rec.ray_keys, rec.ray_energy, n_bins, n_bands)
    return TailHistogram(hist, rec.sec.reshape(len(receivers), n_sectors), dt, escaped, support)


def _ray_support(keys: list[np.ndarray], energy: list[np.ndarray], n_bins: int, n_bands: int) -> np.ndarray:
    """(T, B) effective number of rays, (sum e)^2 / sum e^2 over rays, of the samples ``energy`` recorded
    under ``keys`` = ray * T + bin (all receivers together; air damps all rays alike, so it is left out).
    Summed once at the end: a dense (ray, bin) bincount per bounce made a 3000-ray source 5x slower."""
    if not keys:
        return np.zeros((n_bins, n_bands))
    uniq, inv = np.unique(np.concatenate(keys), return_inverse=True)
    e = np.concatenate(energy)
    tbin = uniq % n_bins
    support = np.zeros((n_bins, n_bands))
    for b in range(n_bands):
        per = np.bincount(inv, e[:, b], minlength=len(uniq))  # one (ray, bin)'s energy over all receivers
        total, square = np.bincount(tbin, per, minlength=n_bins), np.bincount(tbin, per * per, minlength=n_bins)
        with np.errstate(divide="ignore", invalid="ignore"):
            support[:, b] = np.nan_to_num(total**2 / square)
    return support


def decay_time(energy: np.ndarray, dt: float, lo_db: float = -5.0, hi_db: float = -25.0) -> np.ndarray:
    """Exponential decay time constant tau (s) of energy histograms ``(..., T, B)``.

    A line is fitted to the Schroeder backward integral between ``lo_db`` and ``hi_db`` (a T20
    fit); energy decays as exp(-t / tau), so RT60 = 6 ln(10) tau. NaN where the range is not covered
    by at least three bins. The integral of a histogram cut short (by ``max_time`` or by
    :func:`supported_bins`) bends down just before its end, so the fit also stops TRUNCATION_MARGIN_DB
    above the curve's level in its last bin.
    """
    s = np.cumsum(energy[..., ::-1, :], axis=-2)[..., ::-1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        level = 10.0 * np.log10(s / s[..., :1, :])
    t = ((np.arange(energy.shape[-2]) + 0.5) * dt)[:, None]
    end = np.where(np.isfinite(level), level, np.inf).min(-2, keepdims=True)  # the last non-empty bin
    m = (level <= lo_db) & (level >= np.maximum(hi_db, end + TRUNCATION_MARGIN_DB))
    n = m.sum(-2)
    y = np.where(m, level, 0.0)
    sx, sy = (m * t).sum(-2), y.sum(-2)
    sxx, sxy = (m * t * t).sum(-2), (y * t).sum(-2)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = (n * sxy - sx * sy) / (n * sxx - sx * sx)  # dB per second
        tau = -10.0 * np.log10(np.e) / slope
    return np.where((n >= 3) & (slope < 0), tau, np.nan)


#: The Schroeder integral of an exponential cut at T is 10 log10(1 - exp(-(T - t) / tau)) dB below the
#: uncut one: 0.46 dB at 10 dB above its end, where the fit stops.
TRUNCATION_MARGIN_DB = 10.0
#: The decay is fitted only on the time bins carried by at least this many rays (effective number,
#: (sum e)^2 / sum e^2 over rays, all receivers together, per band). Beyond them the tail of a 3000-ray
#: bake is a handful of rays flying almost level between parallel hard walls, which the sphere of
#: directions they stand for does not follow (the rest of each ray's cone meets the floor or ceiling):
#: in furnished frl_apartment_5's kitchen (generator 2) one such ray held the 1 kHz tail at -25 dB from
#: 0.7 s on and the 500 Hz-1 kHz RT60 read 3.27 s (0.56 s with seed 1, 0.63 s from 20,000 rays; 0.56 s
#: with a band-summed cut at 3 rays); office_4's meeting room 1.04 s (0.47 s seed 1, 0.57 s from 20,000
#: rays; 0.44 s). A cut at 10 rays also removed real slow decay (the meeting room 0.37 s, an empty
#: carpet/tile-ceiling shoebox 0.5 s against 1.2 s from 60,000 rays; 0.7-1.0 s at 3).
MIN_RAY_SUPPORT = 3.0


def supported_bins(support: np.ndarray | None, n_bins: int) -> int | np.ndarray:
    """How many leading time bins the ray statistics carry: up to the first bin after the peak of
    ``support`` (T,) or per band (T, B) (effective rays per bin) below MIN_RAY_SUPPORT; ``n_bins``
    when unknown. Per band because the top octaves lose their diffuse part first, so a lone ray
    carries their tail earlier (frl_apartment_3's bathroom read 1.03 s at 1 kHz, 0.88 s at 500 Hz)."""
    if support is None or len(support) == 0:
        return n_bins
    s = np.asarray(support, np.float64)
    if s.ndim == 2:
        return np.array([supported_bins(s[:, b], n_bins) for b in range(s.shape[1])])
    if s.max() < MIN_RAY_SUPPORT:
        return n_bins
    peak = int(np.argmax(s))
    low = np.flatnonzero(s[peak:] < MIN_RAY_SUPPORT)
    return n_bins if len(low) == 0 else peak + int(low[0])


def neighbour_pool(engine: RayEngine, receivers: np.ndarray, radius: float) -> csr_matrix:
    """Sparse (R, R) 0/1 matrix joining each receiver to those within ``radius`` that it can see.

    The decay time is a smooth property of a room, so it is fitted on the pooled histograms of
    such neighbours (never through a wall) to cut the ray noise.
    """
    from scipy.sparse import coo_matrix, identity
    from scipy.spatial import cKDTree

    n = len(receivers)
    pairs = cKDTree(receivers).query_pairs(radius, output_type="ndarray")
    if len(pairs):
        pairs = pairs[engine.segment_clear(receivers[pairs[:, 0]], receivers[pairs[:, 1]])]
    i = np.r_[pairs[:, 0], pairs[:, 1]] if len(pairs) else np.zeros(0, int)
    j = np.r_[pairs[:, 1], pairs[:, 0]] if len(pairs) else np.zeros(0, int)
    return (coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)) + identity(n)).tocsr()


#: A receiver's band decay is fitted only where its pooled histogram is smooth enough to carry one:
#: at least RELIABLE_MIN_EVENTS effective bins ((sum e)^2 / sum e^2), and at least RELIABLE_SMOOTHNESS
#: of the 2 tau / dt that an exponential decay with the fitted tau would give (tanh(T / 2 tau) of it when
#: cut at T = max_time; receivers in the source's room measured 0.4-0.6). A receiver behind walls that a
#: few rays reach has a step-like Schroeder curve: in apartment_0 its 4 kHz fit gave RT60 26 s from 3
#: effective bins (that decay would give ~1500), against 0.94 s from all receivers.
RELIABLE_MIN_EVENTS = 10.0
RELIABLE_SMOOTHNESS = 0.25
#: Decay times are kept within this factor of the source's decay over all receivers, per band.
DECAY_BOUND = 3.0


def reliable_fits(tau: np.ndarray, histograms: np.ndarray, dt: float) -> np.ndarray:
    """Which decay fits ``tau`` (R, B) of ``histograms`` (R, T, B) rest on enough effective bins."""
    with np.errstate(divide="ignore", invalid="ignore"):
        events = histograms.sum(1) ** 2 / (histograms**2).sum(1)
    return np.isfinite(tau) & (events >= RELIABLE_MIN_EVENTS) & (events >= RELIABLE_SMOOTHNESS * 2 * tau / dt)


def reference_decay(energy: np.ndarray, dt: float, fallback_tau: float) -> np.ndarray:
    """The decay time per band (B,) of all receivers' histograms (R, T, B) together.

    A band whose pooled fit runs away from the others (a furnished room absorbs the top octaves so
    fast that a coarse bake leaves a step-like curve: furnished office_4's 4 kHz fit read 4,091 s
    against 0.5-0.8 s in the bands below) takes the time of the nearest band within DECAY_BOUND of
    the bands' median; no finite fit at all: ``fallback_tau``. (A reliability test on the pooled
    curve, as for single receivers, would also reject the genuinely short decays of dead rooms.)
    """
    tau = decay_time(energy.sum(0, keepdims=True), dt)[0]
    finite = np.isfinite(tau)
    if not finite.any():
        return np.full(tau.shape, fallback_tau)
    middle = np.median(tau[finite])
    ok = finite & (tau <= middle * DECAY_BOUND) & (tau >= middle / DECAY_BOUND)
    good = np.flatnonzero(ok)
    nearest = good[np.abs(np.arange(len(tau))[:, None] - good[None]).argmin(1)]
    return np.where(ok, tau, tau[nearest])


def robust_decay(tau: np.ndarray, pooled: np.ndarray, reference: np.ndarray, dt: float) -> np.ndarray:
    """Decay times (R, B) with the unreliable fits replaced and all bounded by ``reference`` (B,).

    ``tau`` (R, B) are the fits on the ``pooled`` histograms (R, T, B) (NaN: none). A band whose fit
    is unreliable (see RELIABLE_MIN_EVENTS) takes the reference times the median ratio fit / reference
    of the receiver's reliable bands (its room's character, the bands' shape from the reference), or
    the reference if none is reliable; every band is then kept within DECAY_BOUND of the reference.
    """
    ok = reliable_fits(tau, pooled, dt)
    ratio = np.where(ok, tau / reference[None], np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows: no reliable band
        own = np.nanmedian(ratio, axis=1)
    own = np.where(np.isfinite(own), own, 1.0)
    out = np.where(ok, tau, own[:, None] * reference[None])
    return np.clip(out, reference[None] / DECAY_BOUND, reference[None] * DECAY_BOUND)


def fit_late(h: TailHistogram, fallback_tau: float = 0.05, pool=None,
             min_onset: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Per receiver: late fluence per band, decay time, onset, and sector fractions.

    The tail is modelled as fluence rate ``E / tau * exp(-(t - onset) / tau)`` for t >= onset, with
    ``E`` the recorded late energy and ``onset`` chosen so the model's energy centroid (onset + tau)
    matches the histogram's, never before the first recorded energy nor before ``min_onset`` (R,)
    (the direct sound's delay: nothing arrives earlier). The decay is fitted on the histograms
    pooled by ``pool`` (see :func:`neighbour_pool`); where a receiver's fit is unreliable (too few
    rays reached it) it follows the decay of all receivers together (:func:`robust_decay`).
    """
    e = h.energy
    t = (np.arange(e.shape[1]) + 0.5) * h.dt
    total = e.sum(1)  # (R, B)
    cut = np.broadcast_to(supported_bins(h.ray_support, e.shape[1]), (e.shape[2],))
    fit = np.where(np.arange(e.shape[1])[:, None] < cut[None], e, 0.0)  # fitted where enough rays carry it
    pooled = fit if pool is None else (pool @ fit.reshape(len(fit), -1)).reshape(fit.shape)
    tau = robust_decay(decay_time(pooled, h.dt), pooled, reference_decay(fit, h.dt, fallback_tau), h.dt)
    cum = np.cumsum(e.sum(2), axis=1)
    first = np.argmax(cum >= 0.01 * np.maximum(cum[:, -1:], 1e-300), axis=1) * h.dt  # (R,)
    if min_onset is not None:
        first = np.maximum(first, np.asarray(min_onset, np.float64))
    with np.errstate(divide="ignore", invalid="ignore"):
        centroid = (e * t[None, :, None]).sum(1) / total
    onset = np.maximum(np.nan_to_num(centroid - tau, nan=0.0), first[:, None])
    sec = h.sectors / np.maximum(h.sectors.sum(1, keepdims=True), 1e-300)
    return {"late_energy": total, "late_tau": tau, "late_onset": onset, "late_sectors": sec}

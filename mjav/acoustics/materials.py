"""Acoustic surface data: octave-band absorption and scattering per material, and air absorption.

Absorption coefficients are random-incidence energy absorption coefficients (ISO 354 style) in
octave bands 125 Hz - 4 kHz. Unless marked otherwise they are the values of the table in
Vorländer, *Auralization* (Springer 2008), Appendix A, as reproduced in pyroomacoustics'
``materials.json`` (the entry used is named in each row). Scattering coefficients are single,
band-independent values following the usual guidance for geometric room acoustics (smooth large
surfaces ~0.05, furniture 0.2-0.5, very irregular objects ~0.7). docs/acoustics.md lists the
sources and which rows are estimates.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjav.errors import SceneFormatError

#: Octave band centre frequencies (Hz) of every per-band quantity in mjav.acoustics.
BANDS: tuple[float, ...] = (125.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0)

# name: (absorption per band, scattering, source of the absorption row)
_TABLE: dict[str, tuple[tuple[float, ...], float, str]] = {
    "plaster": ((0.02, 0.02, 0.03, 0.03, 0.04, 0.05), 0.05, "Vorländer A: hard_surface (walls, plaster)"),
    "concrete": ((0.02, 0.03, 0.03, 0.03, 0.04, 0.07), 0.10, "Vorländer A: rough_concrete"),
    "wood_floor": ((0.09, 0.06, 0.05, 0.05, 0.05, 0.04), 0.05, "Vorländer A: audience_floor (33 mm on sleepers)"),
    "carpet": ((0.08, 0.08, 0.30, 0.60, 0.75, 0.80), 0.10, "Vorländer A: carpet_tufted_9m (9 mm pile on felt)"),
    "tile": ((0.01, 0.01, 0.01, 0.02, 0.02, 0.02), 0.05, "Vorländer A: ceramic_tiles"),
    "ceiling_tile": ((0.49, 0.53, 0.53, 0.75, 0.92, 0.99), 0.10, "Vorländer A: ceiling_fissured_tile"),
    "glass": ((0.10, 0.05, 0.04, 0.03, 0.03, 0.03), 0.03, "Vorländer A: glass_window"),
    "fabric": ((0.44, 0.60, 0.77, 0.89, 0.82, 0.70), 0.40, "Vorländer A: chairs_upholstered_cloth"),
    "wood": ((0.18, 0.12, 0.10, 0.09, 0.08, 0.07), 0.20, "Vorländer A: wood_16mm (16 mm on 40 mm studs)"),
    "metal": ((0.05, 0.10, 0.10, 0.10, 0.07, 0.02), 0.10, "estimate: sheet steel, common secondary tables"),
    "leather": ((0.40, 0.50, 0.58, 0.61, 0.58, 0.50), 0.30, "Vorländer A: chairs_upholstered_leather"),
    "plant": ((0.05, 0.10, 0.20, 0.30, 0.40, 0.45), 0.70, "estimate: foliage, order of Horoshenkov et al. 2013"),
    # Soft furnishings of a lived-in room (generator version 2): curtains beside every window, rugs.
    "curtain": ((0.30, 0.45, 0.65, 0.56, 0.59, 0.71), 0.40,
                "Vorländer A: curtains_cotton_0.5 (0.5 kg/m², draped to 3/4 area, ~130 mm from wall)"),
    "rug": ((0.08, 0.24, 0.57, 0.69, 0.71, 0.73), 0.10, "Vorländer A: carpet_1.35_kg_m2 (on hair felt or foam rubber)"),
    # Generator version 3: fabric-faced wall absorbers in offices and meeting rooms.
    "acoustic_panel": ((0.22, 0.60, 0.92, 0.90, 0.88, 0.88), 0.10,
                       "Vorländer A: rockwool_50mm_80kgm3 (wall absorber, 50 mm, 80 kg/m³)"),
}


@dataclass(frozen=True, eq=False)
class MaterialTable:
    """Absorption ``(M, B)`` and scattering ``(M,)`` coefficients for named materials."""

    names: tuple[str, ...]
    absorption: np.ndarray  # (M, B) energy absorption coefficient in [0, 1]
    scattering: np.ndarray  # (M,) scattering coefficient in [0, 1]

    def __post_init__(self) -> None:
        a = np.asarray(self.absorption, np.float64)
        s = np.asarray(self.scattering, np.float64)
        if a.shape != (len(self.names), len(BANDS)) or s.shape != (len(self.names),):
            raise ValueError(f"MaterialTable: absorption must be ({len(self.names)}, {len(BANDS)}) and "
                             f"scattering ({len(self.names)},), got {a.shape} and {s.shape}")
        if not (np.all((a >= 0) & (a <= 1)) and np.all((s >= 0) & (s <= 1))):
            raise ValueError("MaterialTable: coefficients must lie in [0, 1]")
        object.__setattr__(self, "absorption", a)
        object.__setattr__(self, "scattering", s)

    def rows_for(self, scene_materials: tuple[str, ...], where: str = "scene") -> tuple[np.ndarray, np.ndarray]:
        """Absorption and scattering rows in the order of a scene's material names."""
        idx = []
        for name in scene_materials:
            if name not in self.names:
                known = ", ".join(self.names)
                raise SceneFormatError(f"{where}: material {name!r} has no acoustic data (known: {known})")
            idx.append(self.names.index(name))
        idx_arr = np.asarray(idx, int)
        return self.absorption[idx_arr], self.scattering[idx_arr]

    def key(self) -> list:
        """A JSON-able description used in cache keys."""
        return [list(self.names), self.absorption.round(6).tolist(), self.scattering.round(6).tolist()]

    @classmethod
    def uniform(cls, names: tuple[str, ...], absorption: float, scattering: float) -> MaterialTable:
        """Every material with the same coefficients (validation rooms)."""
        m = len(names)
        return cls(tuple(names), np.full((m, len(BANDS)), absorption), np.full(m, scattering))


#: The default table, covering every name in mjav.scenes.materials.MATERIALS.
DEFAULT_TABLE = MaterialTable(
    names=tuple(_TABLE),
    absorption=np.array([v[0] for v in _TABLE.values()]),
    scattering=np.array([v[1] for v in _TABLE.values()]),
)

#: Where each default row comes from (for docs and reports).
SOURCES: dict[str, str] = {k: v[2] for k, v in _TABLE.items()}


def air_attenuation_db_per_m(freqs=BANDS, temperature_c: float = 20.0, humidity: float = 50.0,
                             pressure_kpa: float = 101.325) -> np.ndarray:
    """Atmospheric absorption in dB/m after ISO 9613-1 (pure-tone formula at the band centres)."""
    f = np.asarray(freqs, np.float64)
    t, t0, t01 = temperature_c + 273.15, 293.15, 273.16
    pa = pressure_kpa / 101.325
    psat = 10.0 ** (-6.8346 * (t01 / t) ** 1.261 + 4.6151)
    h = humidity * psat / pa  # molar concentration of water vapour, %
    fro = pa * (24.0 + 4.04e4 * h * (0.02 + h) / (0.391 + h))
    frn = pa * (t / t0) ** -0.5 * (9.0 + 280.0 * h * np.exp(-4.170 * ((t / t0) ** (-1 / 3) - 1.0)))
    return 8.686 * f**2 * (1.84e-11 / pa * (t / t0) ** 0.5 + (t / t0) ** -2.5 * (
        0.01275 * np.exp(-2239.1 / t) / (fro + f**2 / fro) + 0.1068 * np.exp(-3352.0 / t) / (frn + f**2 / frn)))


def air_energy_coefficient(freqs=BANDS, **conditions) -> np.ndarray:
    """Energy attenuation ``m`` (1/m) per band: energy falls as ``exp(-m * path_length)``."""
    return air_attenuation_db_per_m(freqs, **conditions) / (10.0 * np.log10(np.e))

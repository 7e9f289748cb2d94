r"""Paste design: absolute volumes and masses per m3 of paste (paper, section 6).

The bookkeeping (docs/cpm.md, "paste bookkeeping"), with volumes in dm3 per m3 of paste:

.. math::

    V_{solids} + V_{water} + V_{air} = 1000, \qquad V_{pc} = f_{pc} V_{solids},
    \qquad m = \rho V, \qquad w/c = m_{water}/m_{pc}.

Two ways to fix a paste, one per series of the paper:

* :func:`paste_from_wc` (series 1, Table 2): solid PC fraction, w/c and air given, so
  :math:`V_{solids} = (1000 - V_{air}) / (1 + (w/c)\,\rho_{pc} f_{pc} / \rho_w)`;
* :func:`paste_from_solids` (series 2, Table 3): solid volume, water mass and solid PC
  fraction given; w/c follows.

Densities in g/cm3 (= kg/dm3), so a mass in kg is density times volume in dm3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

from ..errors import CempackError

__all__ = ["Paste", "paste_from_wc", "paste_from_solids", "cement_spacing_factor_paper"]

WATER_DENSITY = 1.0  # kg/dm3


@dataclass(frozen=True)
class Paste:
    """One m3 of paste. Volumes in dm3, masses in kg, fractions 0..1."""

    pc_fraction: float
    volume_solids_dm3: float
    volume_water_dm3: float
    volume_air_dm3: float
    volume_pc_dm3: float
    volume_fillers_dm3: float
    mass_pc_kg: float
    mass_water_kg: float
    wc: float
    pc_density: float
    mass_fillers_kg: dict[str, float] = field(default_factory=dict)

    @property
    def air(self) -> float:
        """Air content as a volume fraction of the paste."""
        return self.volume_air_dm3 / 1000.0

    @property
    def solid_fraction(self) -> float:
        """Solid volume fraction of the paste, V_solids / 1000."""
        return self.volume_solids_dm3 / 1000.0

    def to_dict(self) -> dict:
        """JSON-friendly dict with every field and the derived ones."""
        d = asdict(self)
        d["air"] = self.air
        d["solid_fraction"] = self.solid_fraction
        return d


def _positive(name: str, value: float) -> float:
    if value is None or not math.isfinite(value) or value <= 0:
        raise CempackError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def _fraction(name: str, value: float, *, allow_zero: bool = False) -> float:
    ok = value is not None and math.isfinite(value)
    ok = ok and (0 <= value < 1 if allow_zero else 0 < value <= 1)
    if not ok:
        raise CempackError(
            f"{name} must be a fraction in {'[0, 1)' if allow_zero else '(0, 1]'}, got {value!r}"
            + (" (give 0.28 for 28 %)" if value is not None and value > 1 else "")
        )
    return float(value)


def _fillers(volume: float, fillers: Mapping[str, tuple[float, float]] | None) -> dict:
    """Masses of fillers from {name: (share of the filler volume, density)}."""
    if not fillers:
        return {}
    total = sum(s for s, _ in fillers.values())
    if abs(total - 1.0) > 1e-6:
        raise CempackError(f"filler volume shares sum to {total:.6g}, not 1")
    out = {}
    for name, (share, rho) in fillers.items():
        _fraction(f"filler share of {name!r}", share, allow_zero=True)
        out[name] = share * volume * _positive(f"density of filler {name!r}", rho)
    return out


def _build(f_pc, v_s, v_w, v_air, rho_pc, fillers) -> Paste:
    v_pc = f_pc * v_s
    m_pc = rho_pc * v_pc
    m_w = WATER_DENSITY * v_w
    return Paste(
        pc_fraction=f_pc,
        volume_solids_dm3=v_s,
        volume_water_dm3=v_w,
        volume_air_dm3=v_air,
        volume_pc_dm3=v_pc,
        volume_fillers_dm3=v_s - v_pc,
        mass_pc_kg=m_pc,
        mass_water_kg=m_w,
        wc=m_w / m_pc,
        pc_density=rho_pc,
        mass_fillers_kg=_fillers(v_s - v_pc, fillers),
    )


def paste_from_wc(
    pc_fraction: float,
    wc: float,
    air: float = 0.015,
    pc_density: float = 3.22,
    fillers: Mapping[str, tuple[float, float]] | None = None,
) -> Paste:
    """Paste from the solid PC fraction, the w/c ratio and the air content (paper series 1).

    Parameters
    ----------
    pc_fraction : float
        Solid PC fraction by volume (0..1), e.g. 0.28.
    wc : float
        Water-to-cement ratio by mass.
    air : float
        Air content as a volume fraction (the paper assumes 0.015).
    pc_density : float
        Cement density in g/cm3 (paper Table 1: 3.22).
    fillers : mapping, optional
        ``{name: (share of the filler volume, density g/cm3)}`` for filler masses.

    Examples
    --------
    The paper's M_C28_0.60 (Table 2: 179.30 dm3 PC, 344.64 kg water):

    >>> p = paste_from_wc(0.28, 0.597)
    >>> round(p.volume_pc_dm3, 1), round(p.mass_water_kg, 1)
    (179.3, 344.7)
    """
    f = _fraction("pc_fraction", pc_fraction)
    wc = _positive("wc", wc)
    a = _fraction("air", air, allow_zero=True)
    rho = _positive("pc_density", pc_density)
    v_air = 1000.0 * a
    v_s = (1000.0 - v_air) / (1.0 + wc * rho * f / WATER_DENSITY)
    v_w = 1000.0 - v_air - v_s
    return _build(f, v_s, v_w, v_air, rho, fillers)


def paste_from_solids(
    pc_fraction: float,
    solids_volume_dm3: float,
    water_kg: float,
    air: float | None = None,
    pc_density: float = 3.22,
    fillers: Mapping[str, tuple[float, float]] | None = None,
    tolerance_dm3: float = 1.0,
) -> Paste:
    """Paste from solid volume, water mass and solid PC fraction (paper series 2).

    The air volume is what is left of 1000 dm3. If ``air`` is given too, it must agree with
    that remainder within ``tolerance_dm3`` (default 1 dm3, 0.1 %), else this is an error
    naming both values.

    Parameters
    ----------
    pc_fraction : float
        Solid PC fraction by volume (0..1).
    solids_volume_dm3 : float
        Solid volume per m3 (dm3).
    water_kg : float
        Water per m3 (kg).
    air : float, optional
        Air content (fraction); default the rest of the 1000 dm3.
    pc_density : float
        Cement density (g/cm3).
    fillers : dict, optional
        {name: (solid fraction, density g/cm3)} of the fillers.
    tolerance_dm3 : float
        Allowed excess of the volumes over 1000 dm3.

    Examples
    --------
    The paper's M_C26_0.64 (Table 3: 166.51 dm3 PC, w/c 0.642):

    >>> p = paste_from_solids(0.26, 640.4, 344.56, air=0.015)
    >>> round(p.volume_pc_dm3, 1), round(p.wc, 3)
    (166.5, 0.643)
    """
    f = _fraction("pc_fraction", pc_fraction)
    v_s = _positive("solids_volume_dm3", solids_volume_dm3)
    m_w = _positive("water_kg", water_kg)
    rho = _positive("pc_density", pc_density)
    v_w = m_w / WATER_DENSITY
    v_air = 1000.0 - v_s - v_w
    if v_air < 0:
        raise CempackError(
            f"solids {v_s:g} dm3 plus water {v_w:g} dm3 exceed 1000 dm3 by {-v_air:.3g} dm3"
        )
    if air is not None:
        a = _fraction("air", air, allow_zero=True)
        if abs(1000.0 * a - v_air) > tolerance_dm3:
            raise CempackError(
                f"air={a:g} ({1000 * a:g} dm3) does not match the {v_air:.3g} dm3 left by "
                f"solids {v_s:g} dm3 and water {v_w:g} dm3"
            )
    return _build(f, v_s, v_w, v_air, rho, fillers)


def cement_spacing_factor_paper(volume_pc_fraction: float, packing_density: float) -> float:
    """Cement spacing factor *as the paper defines it*: PC volume / maximum packing density.

    The paper (abstract and section 1) describes the CSF of Fennis as "dividing the PC volume
    in concrete by the maximum packing density". This function implements exactly that
    sentence, with the PC volume as a volume fraction of the concrete (or paste). It is not
    Fennis's own CSF from the CIPM (TU Delft, 2011), which the paper does not specify.

    Parameters
    ----------
    volume_pc_fraction : float
        PC volume per volume of concrete or paste (e.g. 179.3 dm3/m3 -> 0.1793).
    packing_density : float
        Maximum packing density of the solids (0..1).
    """
    v = _fraction("volume_pc_fraction", volume_pc_fraction)
    pd = _fraction("packing_density", packing_density)
    if pd >= 1:
        raise CempackError(f"packing_density must be below 1, got {pd!r}")
    return v / pd

"""Where the rover can drive: a traversability raster of a heightfield and a soil map for
the planner's cost (docs/model.md P6).

Per cell of ``cell`` m: the steepest inclination theta of the heightfield at the cell's
centre and corners, the steepest slope the rover climbs on the cell's soil (the traction
envelope's ``max_slope_deg``, M1-M4; 0 where the soil immobilizes it), and

  * no-go where theta exceeds that limit;
  * risk r = (theta / theta_max)^2 + s_soft elsewhere, with s_soft = max(0, 1 - a / a_0)
    the envelope's forward acceleration a on the cell's soil against a_0 on the base soil
    (softer soil, more risk), r capped at 1. The slope term is isotropic: a side slope
    counts as much as the same climb.

The planner adds r to J2's integrand and keeps every path sample (and the rover's footprint
around it) out of the no-go cells: the kernel reads the no-go mask dilated by the footprint
plus half the sample spacing, so that no part of a returned polyline crosses a no-go cell.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = ["Traversability", "traversability"]


@dataclasses.dataclass(frozen=True, eq=False)
class Traversability:
    """Rasters over the field (rows along y): ``risk`` in [0, 1], ``nogo`` (bool), cell size
    ``cell`` m; ``slope_deg`` and ``limit_deg`` per cell for figures and checks."""

    risk: np.ndarray
    nogo: np.ndarray
    cell: float
    slope_deg: np.ndarray
    limit_deg: np.ndarray

    def at(self, x, y):
        """(row, column) of the cells holding points (x, y), clamped into the raster."""
        ny, nx = self.risk.shape
        i = np.clip(np.floor(np.asarray(x) / self.cell).astype(int), 0, nx - 1)
        j = np.clip(np.floor(np.asarray(y) / self.cell).astype(int), 0, ny - 1)
        return j, i

    def kernel_mask(self, radius: float) -> np.ndarray:
        """The no-go mask dilated by ``radius`` m (every cell with a point within ``radius``
        of a no-go cell), as float 0/1."""
        reach = int(math.ceil(radius / self.cell))
        out = self.nogo.copy()
        rows, cols = np.nonzero(self.nogo)
        ny, nx = self.nogo.shape
        for dj in range(-reach - 1, reach + 2):
            for di in range(-reach - 1, reach + 2):
                gap = self.cell * math.hypot(max(abs(di) - 1, 0), max(abs(dj) - 1, 0))
                if gap > radius:
                    continue
                j, i = rows + dj, cols + di
                keep = (j >= 0) & (j < ny) & (i >= 0) & (i < nx)
                out[j[keep], i[keep]] = True
        return out.astype(np.float64)


def traversability(terrain, soil_map=None, cell: float = 1.0, speed: float = 2.0):
    """The raster (module doc) of ``terrain`` (a ``terramj.terrain.Heightfield``) with the soil
    of ``soil_map`` (a SoilMap, a preset name or a Soil; default seed_sand) at each cell."""
    from terramj.physics.soil import SoilMap
    from terramj.vehicle.mobility import envelope

    if not (math.isfinite(cell) and cell > 0):
        raise ValueError(f"cell must be > 0 m, got {cell!r}")
    soils = SoilMap.of(soil_map if soil_map is not None else "seed_sand")
    lx, ly = terrain.size
    nx, ny = max(int(math.ceil(lx / cell)), 1), max(int(math.ceil(ly / cell)), 1)
    xc = (np.arange(nx) + 0.5) * cell
    yc = (np.arange(ny) + 0.5) * cell
    X, Y = np.meshgrid(xc, yc)
    slope = terrain.slope_deg(X, Y)
    for dx, dy in ((-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)):
        slope = np.maximum(slope, terrain.slope_deg(X + dx * cell, Y + dy * cell))
    base = envelope(soils.base, speed=speed)
    limits, softness = {}, {}

    def of(soil):
        key = id(soil)
        if key not in limits:
            env = envelope(soil, speed=speed)
            mobile = env.max_slope_deg > 0 and env.accel_mps2 > 0
            limits[key] = env.max_slope_deg if mobile else 0.0
            a0 = max(base.accel_mps2, 1e-9)
            softness[key] = 1.0 if not mobile else max(0.0, 1.0 - env.accel_mps2 / a0)
        return limits[key], softness[key]

    limit = np.empty_like(slope)
    soft = np.empty_like(slope)
    for j in range(ny):
        for i in range(nx):
            limit[j, i], soft[j, i] = of(soils.soil_at(X[j, i], Y[j, i]))
    nogo = slope > limit
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(limit > 0, slope / limit, 1.0)
    risk = np.where(nogo, 1.0, np.minimum(ratio**2 + soft, 1.0))
    return Traversability(risk, nogo, float(cell), slope, limit)

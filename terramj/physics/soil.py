"""Deformable-soil parameters: Bekker pressure-sinkage, Mohr-Coulomb / Janosi-Hanamoto shear.

A :class:`Soil` is an immutable record in SI units. ``PRESETS`` holds the soils terramj ships.

Units (docs/model.md W1-W17)
----------------------------
==========  ======================  ==============================================
field       unit                    meaning
==========  ======================  ==============================================
kc          N/m^(n+1)               Bekker cohesive modulus (W1)
kphi        N/m^(n+2)               Bekker frictional modulus (W1)
n           -                       sinkage exponent (W1); n0 of W9
c           Pa                      cohesion (W2)
phi         rad                     internal friction angle (W2)
K           m                       Janosi-Hanamoto shear deformation modulus (W2)
a0, a1      -                       Wong-Reece coefficients, theta_m = (a0 + a1*S)*theta_e
rebound     -                       exit-angle rebound ratio lambda in [0, 1]:
                                    theta_r = -acos(1 - lambda*h/R); 0 means theta_r = 0
==========  ======================  ==============================================

Extended terms (docs/model.md; each off at its default, the classic Wong-Reece model)

==========  ======================  ==============================================
n1, n2      -                       slip-sinkage exponent n0 + n1 s_drive + n2 s_push (W9)
K_lat       m                       lateral shear modulus; > 0: separate lateral and
                                    longitudinal shear (Ishigami et al. 2007, W11)
a1_brake    - or None               braking peak rule (a0 + a1_brake |S|) theta_e (W8b)
unit_weight N/m^3                   soil unit weight; > 0: side-wall bulldozing force
                                    and travel-resolved compaction resistance (W12),
                                    or with rft_scale > 0 the side face's scale (W15)
phi_rim     rad or None             rim-soil interface friction angle (W2b)
rft_scale   -                       zeta of the leading side face, the wedge it
                                    pushes against the travel, stress unit_weight x
                                    zeta x alpha x f23 x depth; > 0: W15 in place of
                                    W12 (needs unit_weight > 0)
inclination -                       exponent q of the bearing reduction
                                    (1 - delta/phi)^q of the rim's stress leaned by
                                    its shear (Meyerhof; W16), q m/2 by the lean's
                                    direction on the footprint (Vesic; W16b); not
                                    with W12
swept_exit  - (0 or 1)              1: at a slip angle the rim behind the exit angle
                                    touches the soil that entered across the leading
                                    side face (W17)
==========  ======================  ==============================================

Compaction (docs/model.md G4; off at precompaction 0, the virgin soil)

==============  ==================  ==============================================
precompaction   m                   depth below its original surface to which the soil
                                    was compacted by an earlier pass (a rut): it reloads
                                    elastically up to the pressure it carried
reload_modulus  N/m^4               A_u of Wong's repetitive loading, k_u = A_u z_p
==============  ==================  ==============================================

Presets
-------
``seed_table1``
    The reference paper's Table 1 verbatim (cites Dallas et al. 2020): kc 1000, kphi 1528600, n 2.1,
    c 204 Pa, phi 0.4712 rad, K 0.024 m. Kept as printed; ``terramj soils`` shows what it implies.
``seed_sand``
    Table 1 with n = 1.1, the default soil of every scenario. kc and kphi of Table 1 are Wong's
    dry-sand moduli (0.99 kN/m^(n+1), 1528.43 kN/m^(n+2)), whose exponent is n = 1.1; "2.1" is
    most likely the unit exponent n+1 copied as n.
``dry_sand``, ``sandy_loam`` (15 % moisture), ``clayey_soil`` (38 %), ``heavy_clay`` (WES, 25 %),
``lete_sand``, ``snow`` (US)
    Bekker values of J. Y. Wong, *Theory of Ground Vehicles*, Table 2.3 (after Bekker and the
    Land Locomotion Laboratory, LLL; Waterways Experiment Station, WES; Wong's LETE sand).
    K is not in that table: terramj uses Wong's typical values (loose sand about 2.5 cm,
    firm sandy terrain about 1 cm, clay at maximum compaction about 0.6 cm); snow takes the
    loose-sand value (assumed).
``lunar_nominal``
    Nominal lunar regolith (Lunar Sourcebook, Carrier, Olhoeft and Mendell 1991, after
    Bekker and Costes et al. 1972): n 1, kc 1.4 kN/m^2, kphi 820 kN/m^3, c 0.17 kPa,
    phi 35 deg, K 1.8 cm. (Earth gravity is what terramj simulates: the soil is lunar, the
    load is not scaled.)
``mars_simulant``
    A loose, dry Martian-soil simulant, *representative* values (not one measurement): c and
    phi in the range reported for Martian drift and its simulants (c about 0.5 kPa, phi about
    35 deg), Bekker moduli of a loose dry sand (n 1.0, kc 1 kN/m^2, kphi 1200 kN/m^3), K 1.5 cm.
    Replace with a measured set when one is adopted.

``cmu_sand``
    The loose sand of the single-wheel calibration set (``terramj/data/single_wheel``: a
    smooth wheel of radius 0.058 m and width 0.05 m, slip -1 to 0.9, slip angles 0-90 deg;
    Pavlov and Johnson, CMU Robomechanics Lab, MIT license), fitted by
    ``terramj calibrate --out FILE`` (the default data and options: seed 0, 100 generations);
    the preset is read from that command's output, ``terramj/data/single_wheel/
    cmu_sand_fit.json``, with its residuals and uncertainties. The extended
    model: slip-sinkage exponent, braking peak rule, rim friction, the leading side face
    (the wedge it pushes, against the travel) and the bearing reduction of the leaned rim
    stress with Vesic's exponent (W2b-W11, W15, W16, W16b; the face replaces W12's side
    wall); phi (29 deg, the measured angle of repose), the unit weight (1330 kg/m^3 x g),
    kc = 0 and the rim's friction angle (2/3 of phi) are not fitted. The fit carries the
    load at the measured sinkage as a residual of its own (docs/model.md V1); no fitted
    parameter ends within 2 % of a bound (n 1.8, kphi 7.7e7, q 2.2, zeta 34).
    Meant for wheels like the rig's; the README gives its errors.

a0 = 0.4 and a1 = 0.3 (Wong-Reece's commonly used values, also Table 1's scenario) are used
for every classic preset: no better source gives them per soil.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terramj.util.names import unknown_name

__all__ = ["Soil", "SoilMap", "PRESETS", "get"]

#: Order of the soil parameters in the row that the terramechanics kernel reads.
#: In the row, a1_brake None is -1 and phi_rim None is 0 (the kernel's "off").
PARAM_FIELDS = (
    "kc",
    "kphi",
    "n",
    "c",
    "phi",
    "K",
    "a0",
    "a1",
    "rebound",
    "n1",
    "n2",
    "K_lat",
    "a1_brake",
    "unit_weight",
    "phi_rim",
    "reload_modulus",
    "precompaction",
    "rft_scale",
    "inclination",
    "swept_exit",
)
#: The fields of the extended model terms and their neutral values: at these values each
#: term vanishes and the wheel model is the classic Wong-Reece model (docs/model.md W2b-W17).
EXTENDED_NEUTRAL = {
    "n1": 0.0,
    "n2": 0.0,
    "K_lat": 0.0,
    "a1_brake": None,
    "unit_weight": 0.0,
    "phi_rim": None,
    "precompaction": 0.0,
    "rft_scale": 0.0,
    "inclination": 0.0,
    "swept_exit": 0.0,
}
#: A_u (N/m^4) of every preset: the order of Wong's measurements of repetitive loading on
#: sand and sandy loam (Theory of Ground Vehicles, 4th ed., 2.4), not measured for these
#: presets; it matters only once a soil is precompacted (G4).
RELOAD_MODULUS = 5.0e8
#: Fields that may be None, and the value that stands for None in the kernel's row.
_OPTIONAL = {"a1_brake": -1.0, "phi_rim": 0.0}


@dataclasses.dataclass(frozen=True)
class Soil:
    """Bekker / Wong-Reece soil in SI units (see the module docstring for units)."""

    kc: float
    kphi: float
    n: float
    c: float
    phi: float
    K: float
    a0: float = 0.4
    a1: float = 0.3
    rebound: float = 0.0
    n1: float = 0.0
    n2: float = 0.0
    K_lat: float = 0.0
    a1_brake: float | None = None
    unit_weight: float = 0.0
    phi_rim: float | None = None
    reload_modulus: float = RELOAD_MODULUS
    precompaction: float = 0.0
    rft_scale: float = 0.0
    inclination: float = 0.0
    swept_exit: float = 0.0
    name: str = dataclasses.field(default="", compare=False)

    def __post_init__(self):
        for field in PARAM_FIELDS:
            if field in _OPTIONAL and getattr(self, field) is None:
                continue
            value = getattr(self, field)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"Soil.{field} must be a real number, got {value!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"Soil.{field} must be finite, got {value!r}")
            object.__setattr__(self, field, value)
        for field in ("kc", "kphi", "c"):
            if getattr(self, field) < 0.0:
                raise ValueError(f"Soil.{field} must be >= 0, got {getattr(self, field)!r}")
        if self.kc == 0.0 and self.kphi == 0.0:
            raise ValueError(
                "Soil.kphi and Soil.kc cannot both be 0 (the soil would carry no load)"
            )
        if self.n <= 0.0:
            raise ValueError(f"Soil.n must be > 0, got {self.n!r}")
        if not 0.0 < self.phi < math.pi / 2:
            raise ValueError(f"Soil.phi must be in (0, pi/2) rad, got {self.phi!r}")
        if self.K <= 0.0:
            raise ValueError(f"Soil.K must be > 0 m, got {self.K!r}")
        if not 0.0 <= self.a0 < 1.0:
            raise ValueError(f"Soil.a0 must be in [0, 1), got {self.a0!r}")
        if not 0.0 <= self.a1 <= 1.0:
            raise ValueError(f"Soil.a1 must be in [0, 1], got {self.a1!r}")
        if not 0.0 <= self.rebound <= 1.0:
            raise ValueError(f"Soil.rebound must be in [0, 1], got {self.rebound!r}")
        if self.reload_modulus <= 0.0:
            raise ValueError(f"Soil.reload_modulus must be > 0 N/m^4, got {self.reload_modulus!r}")
        for field in ("K_lat", "unit_weight", "precompaction", "rft_scale", "inclination"):
            if getattr(self, field) < 0.0:
                raise ValueError(f"Soil.{field} must be >= 0, got {getattr(self, field)!r}")
        if self.swept_exit not in (0.0, 1.0):
            raise ValueError(f"Soil.swept_exit must be 0 or 1, got {self.swept_exit!r}")
        if self.phi_rim is not None and not 0.0 < self.phi_rim < math.pi / 2:
            raise ValueError(f"Soil.phi_rim must be in (0, pi/2) rad or None, got {self.phi_rim!r}")
        if self.a1_brake is not None and not 0.0 <= self.a1_brake <= 1.0:
            raise ValueError(f"Soil.a1_brake must be in [0, 1] or None, got {self.a1_brake!r}")
        if self.rft_scale > 0.0 and self.unit_weight == 0.0:
            raise ValueError(
                "Soil.rft_scale needs Soil.unit_weight > 0 (the face stress is its multiple)"
            )
        if self.inclination > 0.0 and self.unit_weight > 0.0 and self.rft_scale == 0.0:
            raise ValueError(
                "Soil.inclination needs W15's face (Soil.rft_scale > 0) or no side wall "
                "(Soil.unit_weight = 0): W12's turned compaction resistance has no W16"
            )
        if self.swept_exit > 0.0 and self.unit_weight > 0.0 and self.rft_scale == 0.0:
            raise ValueError(
                "Soil.swept_exit needs W15's face (Soil.rft_scale > 0) or no side wall "
                "(Soil.unit_weight = 0): W12's turned compaction resistance has no W17"
            )
        if self.n + min(self.n1, 0.0) + min(self.n2, 0.0) <= 0.0:
            raise ValueError("Soil.n + Soil.n1 and Soil.n + Soil.n2 must stay > 0")
        row = np.array(
            [
                _OPTIONAL[f] if f in _OPTIONAL and getattr(self, f) is None else getattr(self, f)
                for f in PARAM_FIELDS
            ],
            dtype=np.float64,
        )[None, :]
        row.setflags(write=False)
        object.__setattr__(self, "_row", row)

    @property
    def model(self) -> str:
        """``"wong_reece"`` (the classic model) or ``"extended"`` (any W2b-W12 term active)."""
        neutral = all(getattr(self, f) == v for f, v in EXTENDED_NEUTRAL.items())
        return "wong_reece" if neutral else "extended"

    def replace(self, **changes) -> Soil:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def params(self) -> np.ndarray:
        """The (1, len(PARAM_FIELDS)) read-only row (``PARAM_FIELDS`` order) the kernels read."""
        return self._row


def _deg(x: float) -> float:
    return math.radians(x)


def _fitted(name: str) -> Soil:
    """A preset whose values are the output of ``terramj calibrate``, read from the fit it
    wrote (``terramj/data/single_wheel/<name>_fit.json``): the one copy of those numbers."""
    import json
    import pathlib

    path = (
        pathlib.Path(__file__).resolve().parents[1] / "data" / "single_wheel" / f"{name}_fit.json"
    )
    return Soil(**json.loads(path.read_text())["soil"], name=name)


_TABLE1 = dict(kc=1000.0, kphi=1528600.0, c=204.0, phi=0.4712, K=0.024)

PRESETS: dict[str, Soil] = {
    "seed_table1": Soil(n=2.1, name="seed_table1", **_TABLE1),
    "seed_sand": Soil(n=1.1, name="seed_sand", **_TABLE1),
    "dry_sand": Soil(
        kc=0.99e3, kphi=1528.43e3, n=1.1, c=1.04e3, phi=_deg(28.0), K=0.025, name="dry_sand"
    ),
    "sandy_loam": Soil(
        kc=5.27e3, kphi=1515.04e3, n=0.7, c=1.72e3, phi=_deg(29.0), K=0.010, name="sandy_loam"
    ),
    "clayey_soil": Soil(
        kc=13.19e3, kphi=692.15e3, n=0.5, c=4.14e3, phi=_deg(13.0), K=0.006, name="clayey_soil"
    ),
    "heavy_clay": Soil(
        kc=12.70e3, kphi=1555.95e3, n=0.13, c=68.95e3, phi=_deg(34.0), K=0.006, name="heavy_clay"
    ),
    "lete_sand": Soil(
        kc=102.0e3, kphi=5301.0e3, n=0.79, c=1.3e3, phi=_deg(31.1), K=0.010, name="lete_sand"
    ),
    "snow": Soil(kc=4.37e3, kphi=196.72e3, n=1.6, c=1.03e3, phi=_deg(19.7), K=0.025, name="snow"),
    "lunar_nominal": Soil(
        kc=1.4e3, kphi=820.0e3, n=1.0, c=170.0, phi=_deg(35.0), K=0.018, name="lunar_nominal"
    ),
    "mars_simulant": Soil(
        kc=1.0e3, kphi=1200.0e3, n=1.0, c=500.0, phi=_deg(35.0), K=0.015, name="mars_simulant"
    ),
    "cmu_sand": _fitted("cmu_sand"),
}


def get(soil) -> Soil:
    """A :class:`Soil` from a preset name or a Soil; ``ValueError`` lists the valid names."""
    if isinstance(soil, Soil):
        return soil
    if isinstance(soil, str) and soil in PRESETS:
        return PRESETS[soil]
    raise ValueError(unknown_name("soil", soil, PRESETS, "presets"))


@dataclasses.dataclass(frozen=True, eq=False)
class SoilMap:
    """Soil by position: ``base`` everywhere except inside circular ``patches`` and where a
    ``raster`` names another soil.

    patches: sequence of (center_x, center_y, radius, soil) in m; the first patch that holds
    a point wins. raster: a 2-D array of soil indices over the field, cells of
    ``raster_cell`` m from the origin (rows along y): 0 is ``base``, k is
    ``raster_soils[k - 1]``; outside it, ``base``. Patches come before the raster. Soils are
    :class:`terramj.physics.soil.Soil` or preset names.
    """

    base: object = "seed_sand"
    patches: tuple = ()
    raster: object = None
    raster_soils: tuple = ()
    raster_cell: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "base", get(self.base))
        if self.raster is not None:
            try:
                raster = np.array(self.raster)
            except (TypeError, ValueError):
                raise ValueError("SoilMap.raster must be a 2-D array of soil indices") from None
            if raster.ndim != 2 or raster.size == 0 or not np.issubdtype(raster.dtype, np.integer):
                raise ValueError("SoilMap.raster must be a non-empty 2-D array of integers")
            soils = tuple(get(s) for s in self.raster_soils)
            if raster.min() < 0 or raster.max() > len(soils):
                raise ValueError(
                    f"SoilMap.raster indices must be in [0, {len(soils)}] (0: base, k: "
                    "raster_soils[k - 1])"
                )
            if not (math.isfinite(self.raster_cell) and self.raster_cell > 0):
                raise ValueError(f"SoilMap.raster_cell must be > 0 m, got {self.raster_cell!r}")
            raster = raster.astype(np.int64)
            raster.setflags(write=False)
            object.__setattr__(self, "raster", raster)
            object.__setattr__(self, "raster_soils", soils)
            object.__setattr__(self, "raster_cell", float(self.raster_cell))
        elif self.raster_soils:
            raise ValueError("SoilMap.raster_soils need a raster")
        patches = []
        for i, patch in enumerate(self.patches):
            try:
                cx, cy, radius, soil = patch
            except (TypeError, ValueError):
                raise ValueError(f"SoilMap.patches[{i}] must be (x, y, radius, soil)") from None
            if not (np.isfinite([cx, cy, radius]).all() and radius > 0):
                raise ValueError(f"SoilMap.patches[{i}]: centre must be finite and radius > 0")
            patches.append((float(cx), float(cy), float(radius), get(soil)))
        object.__setattr__(self, "patches", tuple(patches))

    @classmethod
    def of(cls, soil) -> SoilMap:
        """``soil`` as a SoilMap: a SoilMap as it is, a preset name or Soil everywhere."""
        return soil if isinstance(soil, cls) else cls(soil)

    def soil_at(self, x: float, y: float):
        for cx, cy, r, soil in self.patches:
            if (x - cx) ** 2 + (y - cy) ** 2 <= r * r:
                return soil
        if self.raster is not None:
            i, j = math.floor(x / self.raster_cell), math.floor(y / self.raster_cell)
            rows, cols = self.raster.shape
            if 0 <= i < cols and 0 <= j < rows and self.raster[j, i] > 0:
                return self.raster_soils[self.raster[j, i] - 1]
        return self.base

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(rows, circles, raster rows, raster cell): soil rows [base, patch 0, ..., raster
        soil 0, ...], patch circles (x, y, r), and the raster as indices into the rows (a
        1 x 1 raster of the base where there is none)."""
        soils = [self.base] + [p[3] for p in self.patches] + list(self.raster_soils)
        rows = np.vstack([s.params() for s in soils])
        circles = np.array([p[:3] for p in self.patches], dtype=np.float64).reshape(-1, 3)
        if self.raster is None:
            return rows, circles, np.zeros((1, 1), dtype=np.int64), 1e9
        offset = len(self.patches)
        raster = np.where(self.raster > 0, self.raster + offset, 0).astype(np.int64)
        return rows, circles, raster, self.raster_cell

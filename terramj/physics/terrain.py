"""The ground: one interface (:class:`Ground`: height, normal, the grid the coupling reads,
deformation) with two kinds, the :class:`Plane` (the flat field by default) and the
:class:`Heightfield`, a regular grid of heights (m) with bilinear interpolation of height and
normal (docs/model.md G1-G2). The coupling, the scene and the planner see only the interface;
:func:`resolve` turns what a user names (None, a procedural kind, a Ground) into a Ground.

The grid covers the field [0, L_x] x [0, L_y] (the scene's origin at a corner, x east, y
north): node (j, i) at (i dx, j dy) with dx = L_x / (n_x - 1), dy = L_y / (n_y - 1), rows
along y, as MuJoCo's ``hfield`` stores them. Between nodes the height is bilinear in the
cell (G1), and the normal is that of the bilinear surface's gradient (G2); outside the grid
the border cell's surface continues (clamped). A plane is reproduced exactly.

Built by ``Heightfield.plane`` (a uniform slope), ``Heightfield.from_array`` (a user's DEM,
or a PNG read as an array) and ``Heightfield.procedural`` (seeded hills or craters, flat
around the start and the goal).
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from terramj.util.names import unknown_name

__all__ = ["Ground", "Plane", "FLAT", "Heightfield", "KINDS", "ground_at", "resolve"]

#: Procedural terrains.
KINDS = ("hills", "craters")
#: The field of every scene (m) and the start and goal of the navigation tasks.
FIELD = (105.0, 105.0)
_START, _GOAL = (5.0, 5.0), (100.0, 100.0)


@numba.njit(cache=True, nogil=True)
def ground_at(heights, dx, dy, x, y):
    """(z, n_x, n_y, n_z): G1's bilinear height (m) and G2's unit normal at (x, y)."""
    ny_, nx_ = heights.shape
    u = min(max(x / dx, 0.0), nx_ - 1.0)
    v = min(max(y / dy, 0.0), ny_ - 1.0)
    i = min(int(u), nx_ - 2)
    j = min(int(v), ny_ - 2)
    fu = x / dx - i  # outside the grid: the border cell continued
    fv = y / dy - j
    z00 = heights[j, i]
    z10 = heights[j, i + 1]
    z01 = heights[j + 1, i]
    z11 = heights[j + 1, i + 1]
    a = z10 - z00
    b = z01 - z00
    c = z11 - z10 - z01 + z00
    z = z00 + a * fu + b * fv + c * fu * fv
    gx = (a + c * fv) / dx
    gy = (b + c * fu) / dy
    norm = math.sqrt(gx * gx + gy * gy + 1.0)
    return z, -gx / norm, -gy / norm, 1.0 / norm


@numba.njit(cache=True, nogil=True)
def _ground_many(heights, dx, dy, x, y, out):
    for k in range(x.shape[0]):
        z, nx, ny, nz = ground_at(heights, dx, dy, x[k], y[k])
        out[k, 0] = z
        out[k, 1] = nx
        out[k, 2] = ny
        out[k, 3] = nz


def _size(size) -> tuple[float, float]:
    try:
        lx, ly = (float(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (L_x, L_y) in m, got {size!r}") from None
    if not (math.isfinite(lx) and math.isfinite(ly) and lx > 0 and ly > 0):
        raise ValueError(f"size must be two finite lengths > 0 m, got {size!r}")
    return lx, ly


def _nodes(length: float, resolution: float) -> int:
    return max(int(round(length / resolution)), 1) + 1


class Ground:
    """The ground the wheels meet (the interface of every kind): ``height`` (m) and unit
    ``normal`` at points (x, y), broadcasting; ``grid()``, the (heights, dx, dy) the
    coupling's kernel reads (G1 continued beyond the grid); ``deformable``, whether wheels
    leave ruts in it (G3-G4); ``over(surface)``, the ground as the wheels leave it;
    ``flat``, whether it is the level plane z = 0 (the scene's own ground, nothing to plan
    around); ``hfield()``, the scene's heightfield of a ground that is not flat."""

    deformable: bool = False
    flat: bool = False

    def height(self, x, y):
        raise NotImplementedError

    def normal(self, x, y) -> np.ndarray:
        raise NotImplementedError

    def grid(self) -> tuple[np.ndarray, float, float]:
        raise NotImplementedError

    def over(self, surface: np.ndarray) -> Ground:
        """The ground with ``surface`` (the coupling's deformed grid) as its heights."""
        return self

    def hfield(self, max_nodes: int = 128):
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class Plane(Ground):
    """Ground height z = z0 + gx*x + gy*y (m): a plane, rigid; the flat field by default."""

    z0: float = 0.0
    gx: float = 0.0
    gy: float = 0.0

    def height(self, x, y):
        """The plane's height (m) at (x, y)."""
        return self.z0 + self.gx * np.asarray(x, dtype=np.float64) + self.gy * np.asarray(y)

    def normal(self, x, y) -> np.ndarray:
        """The plane's unit normal (..., 3) at (x, y)."""
        n = np.array([-self.gx, -self.gy, 1.0]) / math.sqrt(self.gx**2 + self.gy**2 + 1.0)
        shape = np.broadcast(np.asarray(x), np.asarray(y)).shape
        return np.broadcast_to(n, (*shape, 3)).copy()

    def grid(self) -> tuple[np.ndarray, float, float]:
        """The plane as the kernel's grid (heights, dx, dy): one 1 m cell whose bilinear
        surface, continued beyond it (G1), is the plane everywhere."""
        z0, gx, gy = self.z0, self.gx, self.gy
        heights = np.array([[z0, z0 + gx], [z0 + gy, z0 + gx + gy]], dtype=np.float64)
        return heights, 1.0, 1.0

    @property
    def flat(self) -> bool:
        return (self.z0, self.gx, self.gy) == (0.0, 0.0, 0.0)

    def hfield(self, max_nodes: int = 128):
        """A plane has no hfield: the level one is the scene's own ground, and a tilted one
        is drawn as ``Heightfield.plane(slope_deg=...)``."""
        raise ValueError("a Plane has no hfield; use Heightfield.plane(slope_deg=...)")


#: The flat field.
FLAT = Plane()


@dataclasses.dataclass(frozen=True, eq=False)
class Heightfield(Ground):
    """Heights (m) on a regular grid over the field (module doc); ``heights[j, i]`` at
    (i dx, j dy). Read-only once built."""

    heights: np.ndarray
    size: tuple = FIELD
    deformable: bool = True  # wheels leave ruts in it (docs/model.md G3-G4)

    def __post_init__(self):
        size = _size(self.size)
        try:
            heights = np.array(self.heights, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("heights must be a 2-D array of numbers (m)") from None
        if heights.ndim != 2 or min(heights.shape) < 2:
            raise ValueError(f"heights must be a 2-D array of at least 2 x 2, got {heights.shape}")
        if not np.all(np.isfinite(heights)):
            raise ValueError("heights must be finite")
        heights.setflags(write=False)
        object.__setattr__(self, "heights", heights)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "deformable", bool(self.deformable))

    # --- construction --------------------------------------------------------------------
    @classmethod
    def plane(
        cls,
        size=FIELD,
        slope_deg: float = 0.0,
        uphill_heading_deg: float = 0.0,
        resolution: float = 0.1,
        deformable: bool = True,
    ) -> Heightfield:
        """A uniform slope rising at ``slope_deg`` toward ``uphill_heading_deg`` (counter-
        clockwise from +x), 0 m at the origin, nodes every ``resolution`` m."""
        lx, ly = _size(size)
        if not (math.isfinite(slope_deg) and 0.0 <= slope_deg < 90.0):
            raise ValueError(f"slope_deg must be in [0, 90), got {slope_deg!r}")
        if not math.isfinite(uphill_heading_deg):
            raise ValueError(f"uphill_heading_deg must be finite, got {uphill_heading_deg!r}")
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be > 0 m, got {resolution!r}")
        x = np.linspace(0.0, lx, _nodes(lx, resolution))
        y = np.linspace(0.0, ly, _nodes(ly, resolution))
        g = math.tan(math.radians(slope_deg))
        h = math.radians(uphill_heading_deg)
        gx, gy = g * math.cos(h), g * math.sin(h)
        return cls(gy * y[:, None] + gx * x[None, :], (lx, ly), deformable)

    @classmethod
    def from_array(cls, heights, size=FIELD, deformable: bool = True) -> Heightfield:
        """A user's grid of heights (m; rows along y from y = 0), e.g. a DEM, or a PNG read
        with imageio and scaled to metres, spread over ``size``."""
        return cls(heights, size, deformable)

    @classmethod
    def procedural(
        cls,
        seed: int,
        kind: str = "hills",
        size=FIELD,
        resolution: float = 0.1,
        relief: float = 1.0,
        deformable: bool = True,
    ) -> Heightfield:
        """Seeded terrain: ``"hills"`` (a sum of Gaussian hills and hollows, 3-12 m wide,
        up to ``relief`` m high) or ``"craters"`` (bowls 2-8 m in radius with raised rims,
        up to 0.6 ``relief`` m deep), flat within 4 m of the navigation tasks' start (5, 5)
        and goal (100, 100) and faded in smoothly from 4 to 10 m."""
        if kind not in KINDS:
            raise ValueError(unknown_name("kind", kind, KINDS))
        if not (math.isfinite(relief) and relief >= 0):
            raise ValueError(f"relief must be >= 0 m, got {relief!r}")
        from terramj.util.seeds import check_seed

        check_seed(seed)
        lx, ly = _size(size)
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be > 0 m, got {resolution!r}")
        rng = np.random.default_rng(seed)
        x = np.linspace(0.0, lx, _nodes(lx, resolution))
        y = np.linspace(0.0, ly, _nodes(ly, resolution))
        X, Y = np.meshgrid(x, y)
        z = np.zeros_like(X)
        area = lx * ly / 105.0**2
        if kind == "hills":
            for _ in range(max(int(round(40 * area)), 1)):
                cx, cy = rng.uniform(0, lx), rng.uniform(0, ly)
                width = rng.uniform(3.0, 12.0)
                height = relief * rng.uniform(-0.5, 1.0)
                z += height * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * width**2))
        else:
            for _ in range(max(int(round(25 * area)), 1)):
                cx, cy = rng.uniform(0, lx), rng.uniform(0, ly)
                radius = rng.uniform(2.0, 8.0)
                depth = relief * 0.6 * rng.uniform(0.3, 1.0) * radius / 8.0
                r = np.hypot(X - cx, Y - cy) / radius
                bowl = np.where(r < 1.0, -depth * (1.0 - r**2), 0.0)
                rim = 0.3 * depth * np.exp(-(((r - 1.0) / 0.25) ** 2))
                z += bowl + rim
        for px, py in (_START, _GOAL):  # flat where the tasks start and end: a smoothstep
            s = np.clip((np.hypot(X - px, Y - py) - 4.0) / 6.0, 0.0, 1.0)  # from 4 to 10 m
            z *= s * s * (3.0 - 2.0 * s)
        return cls(z, (lx, ly), deformable)

    def over(self, surface: np.ndarray) -> Heightfield:
        """This heightfield's grid and size over ``surface`` (an array of its shape, e.g.
        the coupling's deformed surface): a read-only view that follows it, not a copy."""
        surface = np.asarray(surface, dtype=np.float64)
        if surface.shape != self.heights.shape:
            raise ValueError(f"surface must have the shape {self.heights.shape}")
        view = object.__new__(Heightfield)
        live = surface.view()
        live.setflags(write=False)
        object.__setattr__(view, "heights", live)
        object.__setattr__(view, "size", self.size)
        object.__setattr__(view, "deformable", self.deformable)
        return view

    # --- queries -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(n_y, n_x) nodes."""
        return self.heights.shape

    @property
    def spacing(self) -> tuple[float, float]:
        """(dx, dy) between nodes, m."""
        ny, nx = self.heights.shape
        return self.size[0] / (nx - 1), self.size[1] / (ny - 1)

    def ground(self, x, y) -> np.ndarray:
        """(..., 4): height (m) and unit normal (n_x, n_y, n_z) at points (x, y) (G1-G2)."""
        xa, ya = np.broadcast_arrays(
            np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        )
        out = np.empty((xa.size, 4))
        dx, dy = self.spacing
        _ground_many(self.heights, dx, dy, xa.ravel().copy(), ya.ravel().copy(), out)
        return out.reshape(*xa.shape, 4)

    def grid(self) -> tuple[np.ndarray, float, float]:
        """(heights, dx, dy) for the coupling's kernel: a writable copy (the kernel is
        compiled for one array type, the plane's grid's)."""
        dx, dy = self.spacing
        return self.heights.copy(), float(dx), float(dy)

    def height(self, x, y):
        """G1's height (m) at (x, y), broadcasting."""
        return self.ground(x, y)[..., 0]

    def normal(self, x, y) -> np.ndarray:
        """G2's unit normal (..., 3) at (x, y)."""
        return self.ground(x, y)[..., 1:]

    def slope_deg(self, x, y):
        """The ground's inclination (deg) at (x, y)."""
        return np.degrees(np.arccos(np.clip(self.ground(x, y)[..., 3], -1.0, 1.0)))

    def hfield(self, max_nodes: int = 128) -> tuple[np.ndarray, tuple, float]:
        """MuJoCo's ``hfield`` of this grid: (data in [0, 1] (rows, columns), size (r_x, r_y,
        z_top, z_bottom), the geom's z offset): elevation = z_offset + data z_top, the geom
        centred on the field. The scene's hfield is for drawing and for the chassis's
        contact (the wheels meet G1 of the full grid in the coupling): every ``stride``-th
        node (``render_stride``), at most ``max_nodes`` a side where the node count allows."""
        sy, sx = self.render_stride(max_nodes)
        heights = self.heights[::sy, ::sx]
        lo, hi = float(heights.min()), float(heights.max())
        span = max(hi - lo, 1e-6)  # MuJoCo needs z_top > 0
        data = (heights - lo) / span
        return data, (self.size[0] / 2, self.size[1] / 2, span, 0.1), lo

    def render_stride(self, max_nodes: int = 128) -> tuple[int, int]:
        """(rows, columns) stride of the scene's hfield: the smallest divisor of n - 1 that
        leaves at most ``max_nodes`` nodes a side (so the last node is kept)."""

        def stride(n):
            for k in range(1, n):
                if (n - 1) % k == 0 and (n - 1) // k + 1 <= max_nodes:
                    return k
            return 1

        ny, nx = self.heights.shape
        return stride(ny), stride(nx)


def resolve(terrain, seed: int = 0, relief: float = 1.0, resolution: float = 0.1) -> Ground:
    """The Ground a user names: None (the flat field), a procedural kind of :data:`KINDS`
    (from ``seed``, up to ``relief`` m, nodes every ``resolution`` m) or a Ground itself."""
    if terrain is None:
        return FLAT
    if isinstance(terrain, Ground):
        return terrain
    if isinstance(terrain, str) and terrain in KINDS:
        return Heightfield.procedural(seed, terrain, relief=relief, resolution=resolution)
    raise ValueError(
        f"terrain must be None, one of {', '.join(KINDS)} or a terramj.terrain.Ground "
        f"(a Heightfield or a Plane), got {terrain!r}"
    )

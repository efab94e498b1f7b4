"""Per-physics-step wheel-soil coupling: MuJoCo kinematics in, soil forces out (xfrc_applied).

At every physics step, for each wheel body (whose frame origin is the axle centre and whose
local y axis is the spin axle):

1. Contact geometry against the ground (a ``terrain.Ground``: a plane or a heightfield, read
   by the kernel as its grid, G1-G2). With n the ground normal and a the axle, the wheel's forward
   direction is t = a x n / |a x n|, its lateral direction l = n x t, and its in-plane
   "down" direction -u with u = (n - (n.a) a)/|...|. Sinkage h = R - (n.(c - g))/(n.u), with c
   the axle centre and g the ground point under it.
2. Kinematics: axle-centre velocity v (from ``cvel``), longitudinal V_x = v.t, lateral
   V_y = v.l, normal V_n = v.n; rim speed R*omega with omega the wheel's absolute angular
   velocity about its axle.
3. Slip with memory (docs/model.md C3): three shear-displacement states per wheel relax over
   a length L (0.1 K by default, K the soil's Janosi-Hanamoto modulus: short enough that the
   states follow a wheel whose rim speed changes faster than it travels, which a lag of K
   did not, and that a slope load is taken up within millimetres):
       L dS/dt     = (R omega - V_x) - max(|R omega|, |V_x|) S      -> E6's S, either branch
       L ds_a/dt   = V_y - |(V_x, V_y)| s_a                           -> sin(alpha), E5
       L dpsi/dt   = V_x - |V_x| psi                                  -> sign(V_x): travel
   integrated implicitly (stable for any step). In steady motion they equal E6's slip, E5's
   slip angle and the travel direction at every speed, with no speed threshold; when the
   wheel stops they keep their values, so a wheel at rest holds a tangential load up to the
   soil's strength (|S| <= 1) after a take-up of a few L instead of creeping. The states are
   reset when the wheel leaves the ground. When the wheel rolls backward (R omega + V_x <
   -REVERSAL_SPEED = -2 cm/s, held until it rolls forward faster than that) the problem is
   mirrored (signs of the slip, the shear thrust and the torque flipped). The shear forces
   are scaled by max(|psi|, |S|), zero for a wheel that has neither rolled nor slipped since
   it touched the soil (a rover at rest stays at rest); the normal-stress part of fx
   (compaction resistance, fx_normal <= 0) opposes the travel, scaled by psi.
4. Forces: ``terramechanics`` (W1-W14) at the soil under the wheel (:class:`SoilMap`: a base
   soil and circular patches of other soil). Vertical damping for soil plasticity:
   fz += c_d * (sinkage rate), never below 0 (the soil does not pull); c_d = 800 N s/m, about
   critical for a 15 kg wheel share on seed_sand (k = dfz/dh = 11 kN/m).
5. Wrench on the wheel body (world frame, at its centre of mass xipos): the normal stress acts
   radially, through the axle, so fx t + fz n is applied at the axle centre c; the lateral
   force acts at its centroid on the rim (and side wall), (m_x t + m_z u)/fy from c, with
   m_x, m_z its moments from the wheel model (W14): ahead of the axle, so a castering wheel
   feels the right aligning moment; the shear's moment about the axle is the resisting
   torque -torque * a. Torque row:
   (c - xipos) x (fx t + fz n + fy l) + (m_x t + m_z u) x l - torque * a.

The kernel is compiled with numba and called between ``mj_step1`` and ``mj_step2``.
"""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from terramj.physics import soil as soil_lib
from terramj.physics import stresses
from terramj.physics import terramechanics as tm
from terramj.physics.soil import SoilMap  # re-exported: SoilCoupling takes one
from terramj.physics.terrain import FLAT, Ground, ground_at

__all__ = [
    "SoilMap",
    "SoilCoupling",
    "STATE_FIELDS",
    "MEMORY_FIELDS",
    "DEFAULT_VERTICAL_DAMPING",
    "soil_forces_kernel",
]

#: Columns of :attr:`SoilCoupling.state` (per wheel).
STATE_FIELDS = (
    "sinkage",
    "slip",
    "slip_angle",
    "fx",
    "fy",
    "fz",
    "torque",
    "vx",
    "vy",
    "rim_speed",
)
#: The sinkage and slip columns of the state.
SINKAGE_COLUMN, SLIP_COLUMN = STATE_FIELDS.index("sinkage"), STATE_FIELDS.index("slip")
#: Columns of :attr:`SoilCoupling.memory` (per wheel): the shear-displacement states (C3).
MEMORY_FIELDS = ("slip_state", "sin_slip_angle_state", "travel_state", "direction")
DEFAULT_VERTICAL_DAMPING = 800.0  # c_d, N s/m per wheel
#: Default relaxation length of the states over the soil's Janosi-Hanamoto K (C3).
RELAXATION_OVER_K = 0.1
#: |R omega + V_x| (m/s) beyond which the rolling direction is taken as changed (C3); below
#: it the last direction holds, so that a wheel at rest does not flip its mirrored states.
REVERSAL_SPEED = 0.02
#: Column of the Janosi-Hanamoto K in a soil row (the relaxation length's default scale).
_K_COLUMN = soil_lib.PARAM_FIELDS.index("K")
#: Columns of G4's precompaction and reload modulus in a soil row.
_PRECOMPACTION_COLUMN = soil_lib.PARAM_FIELDS.index("precompaction")
_RELOAD_COLUMN = soil_lib.PARAM_FIELDS.index("reload_modulus")


@numba.njit(cache=True, nogil=True)
def _press(surface, dx, dy, cx, cy, cz, thx, thy, travel, half_chord, R, b, rebound):
    """G3: the nodes under the rear half of a wheel's contact patch (within b/2 of its
    centre line, from the bottom back to where the rim leaves the surface) are pressed down
    to the rim, cz - sqrt(R^2 - s^2) at s behind the axle, less the elastic depth that
    springs back (G4); they keep the lowest level any wheel left."""
    if half_chord <= 0.0:
        return
    ny_, nx_ = surface.shape
    reach = max(half_chord, 0.5 * b)
    i0 = max(int(math.floor((cx - reach) / dx)), 0)
    i1 = min(int(math.ceil((cx + reach) / dx)), nx_ - 1)
    j0 = max(int(math.floor((cy - reach) / dy)), 0)
    j1 = min(int(math.ceil((cy + reach) / dy)), ny_ - 1)
    for j in range(j0, j1 + 1):
        for i in range(i0, i1 + 1):
            rx, ry = i * dx - cx, j * dy - cy
            s = travel * (rx * thx + ry * thy)  # ahead of the axle: > 0
            lat = -rx * thy + ry * thx
            if s > 0.0 or s < -half_chord or abs(lat) > 0.5 * b:
                continue
            level = cz - math.sqrt(max(R * R - s * s, 0.0)) + rebound
            if level < surface[j, i]:
                surface[j, i] = level


@numba.njit(cache=True, nogil=True, inline="always")
def _soil_index(cx, cy, circles, raster, raster_cell):
    """The soil row under (cx, cy): the first circular patch that holds it (rows 1...),
    else the raster's cell, else the base soil (row 0)."""
    for p in range(circles.shape[0]):
        dx = cx - circles[p, 0]
        dy = cy - circles[p, 1]
        if dx * dx + dy * dy <= circles[p, 2] * circles[p, 2]:
            return p + 1
    ri = int(math.floor(cx / raster_cell))
    rj = int(math.floor(cy / raster_cell))
    if 0 <= ri < raster.shape[1] and 0 <= rj < raster.shape[0]:
        return raster[rj, ri]
    return 0


@numba.njit(cache=True, nogil=True, inline="always")
def _point_velocity(cvel, subtree_com, bid, root, cx, cy, cz):
    """World velocity of the point (cx, cy, cz) of body ``bid``: cvel = [rot, lin] at its
    root subtree's centre of mass."""
    wx, wy, wz = cvel[bid, 0], cvel[bid, 1], cvel[bid, 2]
    rx = cx - subtree_com[root, 0]
    ry = cy - subtree_com[root, 1]
    rz = cz - subtree_com[root, 2]
    vx = cvel[bid, 3] + wy * rz - wz * ry
    vy = cvel[bid, 4] + wz * rx - wx * rz
    vz = cvel[bid, 5] + wx * ry - wy * rx
    return vx, vy, vz


@numba.njit(cache=True, nogil=True, inline="always")
def _relax(memory, k, dt, L, rim, v_long, v_lat):
    """C3's shear-displacement states of wheel k advanced by dt (implicit Euler, stable for
    any dt) toward their kinematic values over the relaxation length L: (S, sin(alpha),
    travel, rolling direction), stored in ``memory[k]``."""
    speed = math.sqrt(v_long * v_long + v_lat * v_lat)
    slip_velocity, ref = stresses.slip_terms(rim, v_long)
    sx = (memory[k, 0] + dt * slip_velocity / L) / (1.0 + dt * ref / L)
    sy = (memory[k, 1] + dt * v_lat / L) / (1.0 + dt * speed / L)
    psi = (memory[k, 2] + dt * v_long / L) / (1.0 + dt * abs(v_long) / L)
    sx = min(max(sx, -1.0), 1.0)
    sy = min(max(sy, -1.0), 1.0)
    memory[k, 0] = sx
    memory[k, 1] = sy
    memory[k, 2] = psi
    if abs(rim + v_long) > REVERSAL_SPEED:
        memory[k, 3] = 1.0 if rim + v_long > 0.0 else -1.0
    return sx, sy, psi, -1.0 if memory[k, 3] < 0.0 else 1.0


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _couple(
    bodies,
    roots,
    xpos,
    xmat,
    xipos,
    cvel,
    subtree_com,
    xfrc,
    state,
    memory,
    heights,
    spacing_x,
    spacing_y,
    surface,
    deform,
    soil_rows,
    circles,
    raster,
    raster_cell,
    R,
    b,
    dt,
    relaxation,
    damping,
    x,
    w,
):
    for k in range(bodies.shape[0]):
        bid = bodies[k]
        cx, cy, cz = xpos[bid, 0], xpos[bid, 1], xpos[bid, 2]
        ax, ay, az = xmat[bid, 1], xmat[bid, 4], xmat[bid, 7]  # body y axis = axle
        zg, nx, ny, nz = ground_at(heights, spacing_x, spacing_y, cx, cy)  # G1-G2
        # forward t = a x n
        tx, ty, tz = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx
        tn = math.sqrt(tx * tx + ty * ty + tz * tz)
        tx, ty, tz = tx / tn, ty / tn, tz / tn
        lx, ly, lz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx  # l = n x t
        na = nx * ax + ny * ay + nz * az
        ux, uy, uz = nx - na * ax, ny - na * ay, nz - na * az
        un = math.sqrt(ux * ux + uy * uy + uz * uz)
        ux, uy, uz = ux / un, uy / un, uz / un
        nu = nx * ux + ny * uy + nz * uz
        h = R - (nz * (cz - zg)) / nu
        # G3: on a deformable ground the sinkage is taken from the soil surface where the
        # rim enters it (ahead in the travel direction), rutted or not, and the soil there
        # was compacted to the rut's depth z_p (G4's precompaction)
        precompaction = 0.0
        half_chord = 0.0
        travel, thx, thy = 1.0, 0.0, 0.0
        if deform:
            travel = -1.0 if memory[k, 3] < 0.0 else 1.0
            thn = math.sqrt(tx * tx + ty * ty)
            thx, thy = tx / thn, ty / thn  # the travel direction on the ground, horizontal
        if deform and h > 0.0:
            half_chord = math.sqrt(max(h * (2.0 * R - h), 0.0))
            ex, ey = cx + travel * half_chord * thx, cy + travel * half_chord * thy
            z_now = ground_at(surface, spacing_x, spacing_y, ex, ey)[0]
            z_was = ground_at(heights, spacing_x, spacing_y, ex, ey)[0]
            precompaction = max(z_was - z_now, 0.0)
            h -= precompaction * nz / nu
        for j in range(6):
            xfrc[bid, j] = 0.0
        if h <= 0.0:
            for j in range(state.shape[1]):
                state[k, j] = 0.0
            for j in range(3):
                memory[k, j] = 0.0  # out of contact the soil forgets the wheel
            continue
        if h > 0.999 * R:
            h = 0.999 * R
        # velocity of the axle centre: cvel = [rot, lin] at the root subtree com
        wx, wy, wz = cvel[bid, 0], cvel[bid, 1], cvel[bid, 2]
        vx, vy, vz = _point_velocity(cvel, subtree_com, bid, roots[bid], cx, cy, cz)
        v_long = vx * tx + vy * ty + vz * tz
        v_lat = vx * lx + vy * ly + vz * lz
        v_norm = vx * nx + vy * ny + vz * nz
        rim = R * (wx * ax + wy * ay + wz * az)
        row = _soil_index(cx, cy, circles, raster, raster_cell)  # the soil under the wheel
        # shear-displacement states (C3): slip, sideslip and travel relax toward their
        # kinematic values over the relaxation length L; implicit Euler, stable for any dt
        L = relaxation if relaxation > 0.0 else RELAXATION_OVER_K * soil_rows[row, _K_COLUMN]
        sx, sy, psi, direction = _relax(memory, k, dt, L, rim, v_long, v_lat)
        slip = min(max(direction * sx, -1.0), 1.0 - 1e-9)
        tan_alpha = sy / max(math.sqrt(1.0 - sy * sy), 1e-3)
        soil_row = soil_rows[row]
        if precompaction > 0.0:  # the compacted soil of the rut (G4)
            soil_row = soil_row.copy()
            soil_row[_PRECOMPACTION_COLUMN] = precompaction
        fx, fy, fz, torque, fx_normal, my_lat, mz_lat = stresses._one_wheel(
            h, slip, tan_alpha, soil_row, R, b, x, w
        )
        if deform:
            _press(
                surface,
                spacing_x,
                spacing_y,
                cx,
                cy,
                cz,
                thx,
                thy,
                travel,
                half_chord,
                R,
                b,
                stresses.elastic_depth(
                    soil_row[0] / b + soil_row[1],
                    soil_row[2],
                    soil_row[_RELOAD_COLUMN],
                    precompaction,
                ),
            )
        # shear exists once the wheel has rolled or slipped (|psi| or |S| of order one);
        # the compaction resistance opposes the travel, as a Dahl-type state psi in [-1, 1]
        rolling = max(abs(psi), abs(sx))
        fx = direction * rolling * (fx - fx_normal) + psi * fx_normal
        torque *= direction * rolling
        fy *= rolling
        my_lat *= direction * rolling
        mz_lat *= rolling
        fz = max(fz - damping * v_norm, 0.0)
        # the wrench at the body's centre of mass (step 5 of the module doc)
        Fx_ = fx * tx + fz * nx + fy * lx
        Fy_ = fx * ty + fz * ny + fy * ly
        Fz_ = fx * tz + fz * nz + fy * lz
        ox, oy, oz = cx - xipos[bid, 0], cy - xipos[bid, 1], cz - xipos[bid, 2]
        mx_ = my_lat * tx + mz_lat * ux
        my_ = my_lat * ty + mz_lat * uy
        mz_ = my_lat * tz + mz_lat * uz
        xfrc[bid, 0] = Fx_
        xfrc[bid, 1] = Fy_
        xfrc[bid, 2] = Fz_
        xfrc[bid, 3] = oy * Fz_ - oz * Fy_ + my_ * lz - mz_ * ly - torque * ax
        xfrc[bid, 4] = oz * Fx_ - ox * Fz_ + mz_ * lx - mx_ * lz - torque * ay
        xfrc[bid, 5] = ox * Fy_ - oy * Fx_ + mx_ * ly - my_ * lx - torque * az
        state[k, 0] = h
        state[k, 1] = slip
        state[k, 2] = math.asin(sy)
        state[k, 3] = fx
        state[k, 4] = fy
        state[k, 5] = fz
        state[k, 6] = torque
        state[k, 7] = v_long
        state[k, 8] = v_lat
        state[k, 9] = rim


#: The compiled kernel of one physics step's soil forces: ``soil_forces_kernel(*arguments)``
#: with ``SoilCoupling.bound(data)``'s arguments (``terramj.physics.stepping`` calls it from
#: its compiled loop).
soil_forces_kernel = _couple


class SoilCoupling:
    """Soil forces for the named wheel bodies of a MuJoCo model, applied every physics step.

    ``apply(data)`` must run after ``mj_step1`` (kinematics and velocities of the current
    state) and before ``mj_step2`` (``terramj.physics.stepping.step`` does the three); it
    computes forces and advances the soil's memory, and never steps the simulation. ``state``
    holds the last computed wheel states (columns ``STATE_FIELDS``); ``steps`` counts the
    applications.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        wheel_bodies,
        wheel: tm.Wheel,
        soil_map: SoilMap | None = None,
        terrain: Ground | None = None,
        relaxation_length: float | None = None,
        vertical_damping: float = DEFAULT_VERTICAL_DAMPING,
        points: int = tm.DEFAULT_POINTS,
    ):
        if relaxation_length is not None and not relaxation_length > 0:
            raise ValueError(f"relaxation_length must be > 0 m or None, got {relaxation_length!r}")
        if not vertical_damping >= 0:
            raise ValueError(f"vertical_damping must be >= 0 N s/m, got {vertical_damping!r}")
        self.model = model
        self.names = tuple(wheel_bodies)
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in self.names]
        missing = [n for n, i in zip(self.names, ids) if i < 0]
        if missing:
            raise ValueError(f"wheel_bodies not in the model: {missing}")
        self.bodies = np.array(ids, dtype=np.int64)
        self.roots = np.ascontiguousarray(model.body_rootid, dtype=np.int64)
        self.wheel = wheel
        #: L of C3 (m); None: RELAXATION_OVER_K x the K of the soil under each wheel
        self.relaxation_length = relaxation_length
        self.vertical_damping = float(vertical_damping)
        self.set_terrain(terrain or FLAT)
        self.x, self.w = tm.gauss_legendre(points)
        self.state = np.zeros((len(ids), len(STATE_FIELDS)))
        self.memory = np.zeros((len(ids), len(MEMORY_FIELDS)))
        self.steps = 0
        self._views = None
        self.set_soil_map(soil_map or SoilMap())

    def set_terrain(self, terrain: Ground) -> None:
        """The ground the wheels meet (a ``terrain.Ground``); a deformable one keeps its ruts
        in ``surface`` (G3), the original heights give the ground's normal and the
        precompaction (G4)."""
        self._grid = terrain.grid()
        self.terrain = terrain
        self.deformable = terrain.deformable
        self.surface = self._grid[0].copy()  # the ruts: written only when deformable

    def set_soil_map(self, soil_map: SoilMap) -> None:
        self.soil_map = soil_map
        self._rows, self._circles, self._raster, self._raster_cell = soil_map.arrays()

    def reset(self) -> None:
        """Forget the shear-displacement states and the ruts (a new episode: undisturbed
        soil)."""
        self.memory[:] = 0.0
        self.state[:] = 0.0
        if self.deformable:
            self.surface[:] = self._grid[0]

    def apply(self, data: mujoco.MjData, dt: float | None = None) -> None:
        """Compute every wheel's soil forces from ``data`` and write its xfrc_applied row.

        Advances the shear-displacement states by ``dt`` (s; default the model's timestep);
        ``dt=0`` evaluates the forces of the present state without advancing it.
        """
        _couple(*self._arguments(data, self.model.opt.timestep if dt is None else dt))
        self.steps += 1

    def bound(self, data: mujoco.MjData) -> tuple:
        """``(kernel, arguments)``: ``kernel(*arguments)`` is ``apply(data)`` with the arguments
        built once, what a stepping loop calls at every physics step of ``data``
        (``terramj.physics.stepping``, which counts the steps in ``steps``)."""
        return _couple, self._arguments(data, self.model.opt.timestep)

    def _arguments(self, data: mujoco.MjData, dt: float) -> tuple:
        """``_couple``'s arguments for ``data`` and a step of ``dt`` s."""
        if self._views is None or self._views[0] is not data:
            # MjData's arrays are fixed views of its buffers: build them once per data
            self._views = (
                data,
                (data.xpos, data.xmat, data.xipos, data.cvel, data.subtree_com, data.xfrc_applied),
            )
        return (
            self.bodies,
            self.roots,
            *self._views[1],
            self.state,
            self.memory,
            *self._grid,
            self.surface,
            self.deformable,
            self._rows,
            self._circles,
            self._raster,
            self._raster_cell,
            self.wheel.radius,
            self.wheel.width,
            dt,
            self.relaxation_length or 0.0,
            self.vertical_damping,
            self.x,
            self.w,
        )

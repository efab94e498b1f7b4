"""The rover's :class:`Physics`: soil coupling, moving obstacles and contact counting at
every physics step, and small named accessors; :func:`resting_pose`."""

from __future__ import annotations

import collections
import math

import mujoco as mj
import numpy as np
from dm_control import mujoco

from terramj.physics import coupling as coupling_lib
from terramj.physics import soil as soil_lib
from terramj.physics import stepping
from terramj.physics.coupling import SINKAGE_COLUMN, SLIP_COLUMN
from terramj.physics.terrain import FLAT, ground_at
from terramj.physics.terramechanics import static_sinkage
from terramj.tasks.constants import (
    CHASSIS,
    IMU_SENSOR,
    SPIN_JOINTS,
    STEER_JOINTS,
    TRACKING_SITE,
    WHEELS,
)
from terramj.vehicle import sensing
from terramj.vehicle.rover import GRAVITY, ROVER
from terramj.viz.rendering import backend_problem
from terramj.world import obstacles as obstacles_lib

__all__ = ["Physics", "WheelState", "resting_pose", "apply_ruts", "RUT_PATCH_LIFT"]

#: m the drawn rut patch sits above the surface it shows: above the coarse ground's
#: triangles wherever they cut under the fine grid (hills curve them by about 1 cm).
RUT_PATCH_LIFT = 0.02

WheelState = collections.namedtuple(
    "WheelState", ("name", "sinkage", "slip", "slip_angle", "fx", "fy", "fz", "torque")
)


class Physics(mujoco.Physics):
    """Rover physics: soil coupling and moving obstacles updated at every physics step.

    ``world`` (a :class:`terramj.world.obstacles.World`, or None) is attached by the task's model
    builder; ``collisions`` counts rover-obstacle contact events (a contact that starts).
    """

    wheel = ROVER.wheel
    world = None
    #: The ground as the wheels leave it (a ``terrain.Ground``: the flat plane by default,
    #: or a heightfield with its ruts; ``set_terrain``): ``terrain.height(x, y)`` is what
    #: the wheels meet.
    terrain = FLAT
    #: The ground as given to ``set_terrain`` (undeformed): what a reload starts from.
    ground = FLAT

    def _reload_from_data(self, data):
        model = data.model.ptr
        self.coupling = coupling_lib.SoilCoupling(model, WHEELS, self.wheel)
        self.collisions = 0
        rover_root = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, CHASSIS)
        self._rover_geom = model.body_rootid[model.geom_bodyid] == rover_root
        self._rover_geoms = np.flatnonzero(self._rover_geom)
        self._obstacle_of_geom = np.full(model.ngeom, -1, dtype=np.int64)
        self._touching = np.zeros(0, dtype=bool)
        self._any_touching = False
        self._budget = (math.inf, 0.0, 0.0, -math.inf)  # _out_of_reach's, none yet
        self._chassis = rover_root
        self._sensors = _SensorAddresses(model)
        # moving obstacles: none until a world is attached (attach_world)
        self._looping, self._mocap = [], {}
        self._lin = tuple(np.zeros((0, 2)) for _ in range(4))
        self._lin_mocap = np.zeros(0, dtype=np.int64)
        self.set_terrain(self.ground)  # undeformed: a reload starts from the heightfield
        self._cameras = {}  # render's, by (height, width, camera): made for this model
        super()._reload_from_data(data)

    def attach_world(self, world) -> None:
        """Index the world's obstacles in this model (geoms named ``obstacle_<i>...``)."""
        self.world = world
        model = self.model.ptr
        n = len(world.obstacles)
        self._obstacle_of_geom[:] = -1
        for g in range(model.ngeom):
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_GEOM, g) or ""
            if name.startswith("obstacle_"):
                self._obstacle_of_geom[g] = int(name.split("_")[1])
        self._touching = np.zeros(n, dtype=bool)
        self._any_touching = False
        self._fastest = (
            max(
                (o.speed if o.waypoints is not None else math.hypot(*o.velocity))
                for o in world.obstacles
            )
            if n
            else 0.0
        )
        moving = [i for i, o in enumerate(world.obstacles) if not o.is_static]
        self._looping = [i for i in moving if world.obstacles[i].waypoints is not None]
        self._mocap = {
            i: model.body_mocapid[mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, f"obstacle_{i}_body")]
            for i in moving
        }
        # the moving rows of the world's constant-velocity motion arrays
        index, *arrays = world.linear_motion
        rows = np.array([k for k, i in enumerate(index) if i in self._mocap], dtype=np.int64)
        self._lin = tuple(np.ascontiguousarray(a[rows]) for a in arrays)
        self._lin_mocap = np.array([self._mocap[index[k]] for k in rows], dtype=np.int64)

    def set_terrain(self, terrain) -> None:
        """The ground under the soil: a ``terrain.Ground`` (a heightfield's scene hfield must
        be built from it: ``scene.make_physics(terrain=...)``), or None for the flat plane."""
        self.ground = FLAT if terrain is None else terrain
        self.coupling.set_terrain(self.ground)
        self.terrain = self.ground.over(self.coupling.surface)  # a view that follows the ruts
        # the moving obstacles ride the ground where it is not flat
        self._drape = None if self.ground.flat else self.coupling._grid

    def render(self, height=240, width=320, camera_id=-1, **kwargs):
        """dm_control's render, with the ruts around the rover drawn first (a deformable
        heightfield: the patch of the surface under and behind the rover, re-uploaded). The
        rendering backend is loaded at the first frame (``terramj.viz.rendering``).

        A plain RGB frame comes from a camera kept for its size and camera (dm_control's
        render makes a camera and its scene at every call, about 1 ms): the same pixels, a
        new array each call. Anything else (depth, segmentation, overlays, scene options)
        goes through dm_control's own render."""
        problem = backend_problem()
        if problem:
            raise RuntimeError(f"offscreen rendering is unavailable: {problem}")
        self.draw_ruts()
        if kwargs:
            return super().render(height, width, camera_id, **kwargs)
        key = (height, width, camera_id)
        camera = self._cameras.get(key)
        if camera is None:
            camera = self._cameras[key] = mujoco.Camera(self, height, width, camera_id)
        return np.ascontiguousarray(camera.render())  # a copy: the camera's buffer is reused

    def draw_ruts(self) -> bool:
        """Copy the deformed surface around the rover into the ``ruts`` hfield (the grid's
        resolution, a patch of RUT_PATCH_NODES a side, RUT_PATCH_LIFT above the surface) and
        upload it to the renderer; False where there is nothing to draw."""
        patch = self.ruts_patch()
        if patch is None:
            return False
        apply_ruts(self.model.ptr, self._contexts, patch, self.data)
        return True

    def ruts_patch(self):
        """What :meth:`draw_ruts` draws now: (hfield data (n * n,) float32, hfield size,
        geom position), or None where there is nothing to draw."""
        model = self.model.ptr
        field = mj.mj_name2id(model, mj.mjtObj.mjOBJ_HFIELD, "ruts")
        if field < 0 or not self.coupling.deformable:
            return None
        surface = self.coupling.surface
        _, dx, dy = self.coupling._grid
        n = int(model.hfield_nrow[field])
        rows, cols = surface.shape
        cx, cy = self.data.xpos[self._chassis, :2]
        i0 = min(max(int(round(cx / dx)) - n // 2, 0), max(cols - n, 0))
        j0 = min(max(int(round(cy / dy)) - n // 2, 0), max(rows - n, 0))
        patch = surface[j0 : j0 + n, i0 : i0 + n]
        lo, hi = float(patch.min()), float(patch.max())
        span = max(hi - lo, 1e-6)
        data = np.zeros((n, n), dtype=np.float32)
        data[: patch.shape[0], : patch.shape[1]] = (patch - lo) / span
        size = [0.5 * (n - 1) * dx, 0.5 * (n - 1) * dy, span, 0.05]
        pos = [(i0 + 0.5 * (n - 1)) * dx, (j0 + 0.5 * (n - 1)) * dy, lo + RUT_PATCH_LIFT]
        return data.ravel(), size, pos

    def ground_height(self, x: float, y: float) -> float:
        """Height (m) of the ground at (x, y) now: ``terrain.height``, the plane or G1 of the
        heightfield with the ruts the wheels left in it (G3)."""
        return float(self.terrain.height(x, y))

    def set_soil(self, soil_map) -> None:
        """Soil under the rover: a preset name, a Soil, or a :class:`terramj.soil.SoilMap`."""
        self.coupling.set_soil_map(soil_lib.SoilMap.of(soil_map))

    def place_rover(self, qpos) -> None:
        """Put the rover's free joint at ``qpos`` ([x, y, z, quat]) at rest on undisturbed
        soil: kinematics, the soil's memory reset and the wheel states of that pose."""
        self.data.qpos[:7] = qpos
        self.data.qvel[:6] = 0.0
        self.forward()
        self.coupling.reset()
        self.coupling.apply(self.data.ptr, dt=0.0)

    def apply_disturbance(self, disturbance, t: float, heading: float) -> None:
        """Write ``disturbance`` (a :class:`terramj.world.disturbance.Disturbance`) at time t (s)
        and rover heading (rad) onto the chassis (``xfrc_applied``)."""
        disturbance.apply(self.data, self._chassis, t, heading)

    def after_reset(self):
        self.collisions = 0
        self._budget = (math.inf, 0.0, 0.0, -math.inf)  # measured at the first step
        self._touching[:] = False
        self._any_touching = False
        self._move_obstacles()
        super().after_reset()
        self.coupling.reset()  # undisturbed soil
        self.coupling.apply(self.data.ptr, dt=0.0)  # wheel states of the initial state
        mj.mj_forward(self.model.ptr, self.data.ptr)  # its sensors (the IMU) with those forces

    def _move_obstacles(self) -> None:
        if self.world is None or not self._mocap:
            return
        data = self.data.ptr  # MjData itself: its attributes without dm_control's wrappers
        t = data.time
        mocap_pos = data.mocap_pos
        if self._lin_mocap.size:
            obstacles_lib.linear_positions_into(*self._lin, t, mocap_pos, self._lin_mocap)
        for i in self._looping:
            mocap_pos[self._mocap[i], :2] = self.world.obstacles[i].position(t, self.world.bounds)
        if self._drape is not None:  # on a heightfield the obstacles ride its surface
            for row in self._mocap.values():
                mocap_pos[row, 2] = ground_at(*self._drape, mocap_pos[row, 0], mocap_pos[row, 1])[0]

    def _count_contacts(self) -> None:
        data = self.data.ptr
        if not data.ncon and not self._any_touching:
            return  # the common case: nothing touches, nothing to allocate
        touching = np.zeros_like(self._touching)
        if data.ncon and touching.size:
            geoms = data.contact.geom[: data.ncon]
            for g1, g2 in geoms:
                for a, b in ((g1, g2), (g2, g1)):
                    k = self._obstacle_of_geom[b]
                    if k >= 0 and self._rover_geom[a]:
                        touching[k] = True
        self.collisions += int(np.count_nonzero(touching & ~self._touching))
        self._touching = touching
        self._any_touching = bool(touching.any())

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps; at each: obstacles moved, soil forces recomputed, contacts
        counted (``terramj.physics.stepping``). While no obstacle can reach the rover within
        the ``nstep`` steps (:meth:`_out_of_reach`) the first ``nstep - 1`` of them run in one
        compiled call (``stepping.free_steps``) and the obstacles are moved before the last:
        the rover's motion and the state left are the same, bit for bit (a mocap body acts
        on the rover only through a contact)."""
        model, data, coupling = self.model.ptr, self.data.ptr, self.coupling
        with self.check_invalid_state():
            free = nstep - 1 if nstep > 1 and self._out_of_reach(nstep) else 0
            stepping.free_steps(model, data, coupling, free)
            stepping.step(
                model,
                data,
                coupling,
                nstep - free,
                before=self._move_obstacles,
                after=self._count_contacts,
            )

    def _out_of_reach(self, nstep: int) -> bool:
        """Whether no obstacle can touch the rover within ``nstep`` physics steps.

        A budget is measured at some time t0: the nearest obstacle surface (static or
        moving) minus the rover's reach (the farthest point of its geoms' bounding spheres
        from the chassis origin) minus 0.25 m. Until the rover has moved (measured) plus what
        it can move in the coming steps (its speed plus 5 m/s) plus what the fastest
        obstacle can move since t0 exceeds the budget, no contact is possible; then the
        budget is measured again."""
        world = self.world
        if world is None or not world.obstacles:
            return True
        if self._any_touching:
            return False
        data = self.data.ptr
        t, horizon = data.time, nstep * self.model.ptr.opt.timestep
        here = data.xpos[self._chassis]
        ahead = (math.hypot(data.qvel[0], data.qvel[1]) + 5.0) * horizon
        t0, x0, y0, budget = self._budget
        moved = math.hypot(here[0] - x0, here[1] - y0)
        if t0 <= t and moved + ahead + self._fastest * (t + horizon - t0) < budget:
            return True
        rover = self._rover_geoms
        offsets = data.geom_xpos[rover] - here
        reach = np.max(
            np.sqrt(np.sum(offsets * offsets, axis=1)) + self.model.ptr.geom_rbound[rover]
        )
        budget = float(world.clearance(here[:2], t)) - reach - 0.25
        self._budget = (t, here[0], here[1], budget)
        return ahead + self._fastest * horizon < budget

    # --- accessors -----------------------------------------------------------------------
    def wheel_states(self) -> list[WheelState]:
        """Per wheel: name, sinkage (m), slip, slip_angle (rad), fx, fy, fz (N), torque (N m)."""
        return [WheelState(name, *row[:7]) for name, row in zip(WHEELS, self.coupling.state)]

    def wheel_sinkage(self) -> np.ndarray:
        """Sinkage of each wheel (m), order of ``WHEELS``."""
        return self.coupling.state[:, SINKAGE_COLUMN].copy()

    def wheel_slip(self) -> np.ndarray:
        """Slip of each wheel (the coupling's shear state), order of ``WHEELS``."""
        return self.coupling.state[:, SLIP_COLUMN].copy()

    def readings(self) -> np.ndarray:
        """The sensors' values now in one compiled call (``vehicle.sensing.read_into``: the
        accessors below, the same values): (x, y), heading, body velocity, yaw rate, spin
        rates, motor torques, IMU acceleration, caster angles."""
        d, sensors = self.data.ptr, self._sensors
        out = np.empty(sensing.READINGS)
        sensing.read_into(
            out,
            d.xpos,
            d.xmat,
            d.qvel,
            d.qpos,
            d.sensordata,
            d.actuator_force,
            self._chassis,
            sensors.spin,
            sensors.steer,
            sensors.imu.start,
            _GRAVITY,
        )
        return out

    def chassis_position(self) -> np.ndarray:
        """The chassis's origin (its C.G.) in the world, m."""
        return self.data.ptr.xpos[self._chassis].copy()

    def _chassis_frame(self) -> np.ndarray:
        return self.data.ptr.xmat[self._chassis].reshape(3, 3)

    def heading(self) -> float:
        """psi (rad), counter-clockwise from +x (the C library's atan2, as the compiled
        readings use: numpy's differs from it in the last bit on processors with AVX-512)."""
        xmat = self._chassis_frame()
        return math.atan2(float(xmat[1, 0]), float(xmat[0, 0]))

    def body_velocity(self) -> np.ndarray:
        """(forward, lateral) velocity of the C.G. in the chassis frame, m/s."""
        return (self._chassis_frame().T @ self.data.ptr.qvel[:3])[:2].copy()

    def yaw_rate(self) -> float:
        """r = dpsi/dt (rad/s), from the world angular velocity of the chassis."""
        # the free joint's angular velocity is in the chassis frame
        return float((self._chassis_frame() @ self.data.ptr.qvel[3:6])[2])

    def wheel_spin_rates(self) -> np.ndarray:
        """Spin joint velocities (rad/s), order of ``SPIN_JOINTS``."""
        return self.data.ptr.qvel[self._sensors.spin].copy()

    def steer_angles(self) -> np.ndarray:
        """The front casters' steering angles (rad), left then right."""
        return self.data.ptr.qpos[self._sensors.steer].copy()

    def motor_torques(self) -> np.ndarray:
        """The rear motors' torques over the last step (N m), left then right."""
        return self.data.ptr.actuator_force.copy()

    def imu_acceleration(self) -> np.ndarray:
        """The IMU's horizontal acceleration in the heading frame (m/s^2): its specific
        force (chassis frame) rotated to the world, plus gravity."""
        a = self._chassis_frame() @ self.data.ptr.sensordata[self._sensors.imu] + _GRAVITY
        c, s = math.cos(self.heading()), math.sin(self.heading())
        return np.array([c * a[0] + s * a[1], -s * a[0] + c * a[1]])

    def tracking_point(self) -> np.ndarray:
        return self.named.data.site_xpos[TRACKING_SITE][:2].copy()

    def to_body_frame(self, vectors) -> np.ndarray:
        """World-plane vectors (..., 2) expressed in the rover's heading frame."""
        c, s = math.cos(self.heading()), math.sin(self.heading())
        v = np.asarray(vectors, dtype=np.float64)
        return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)

    def obstacle_states(self):
        """(positions, velocities) of the world's obstacles now (from the obstacle model)."""
        return self.world.obstacle_states(self.data.time)

    def touching(self) -> bool:
        """True if the rover is in contact with an obstacle now."""
        return self._any_touching


_GRAVITY = np.array([0.0, 0.0, -GRAVITY])


class _SensorAddresses:
    """Where the sensors' values sit in MjData, looked up once per model (at reload)."""

    def __init__(self, model):
        sensor = mj.mj_name2id(model, mj.mjtObj.mjOBJ_SENSOR, IMU_SENSOR)
        adr, dim = int(model.sensor_adr[sensor]), int(model.sensor_dim[sensor])
        self.imu = slice(adr, adr + dim)

        def joints(names, table):
            ids = [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, n) for n in names]
            return np.array([table[i] for i in ids], dtype=np.int64)

        self.spin = joints(SPIN_JOINTS, model.jnt_dofadr)
        self.steer = joints(STEER_JOINTS, model.jnt_qposadr)


def resting_pose(soil, x: float, y: float, yaw: float, terrain=None) -> np.ndarray:
    """Free-joint qpos [x, y, z, quat] with every wheel at its static sinkage on ``soil``.

    The rear wheels carry more load and sink deeper than the front ones: the chassis rests
    pitched nose-up by atan((h_rear - h_front)/wheelbase). On a ``terrain`` (a Heightfield or
    a plane) the pose is lifted onto its surface at (x, y) and tilted to its normal there.
    """
    soil = soil_lib.get(soil)
    front, rear = ROVER.static_wheel_load
    h_front = static_sinkage(soil, ROVER.wheel, front)
    h_rear = static_sinkage(soil, ROVER.wheel, rear)
    wheelbase = ROVER.front_axle + ROVER.rear_axle
    pitch = -math.atan2(h_rear - h_front, wheelbase)  # about +y: negative = nose up
    z = ROVER.wheel_radius - h_rear + ROVER.rear_axle * math.tan(-pitch)
    q_yaw = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    q_pitch = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    quat = np.empty(4)
    mj.mju_mulQuat(quat, q_yaw, q_pitch)
    if terrain is None:
        return np.concatenate([[x, y, z], quat])
    zg = float(terrain.height(x, y))
    n = np.asarray(terrain.normal(x, y), dtype=np.float64).reshape(3)
    tilt = np.array([1.0, 0.0, 0.0, 0.0])
    axis = np.array([-n[1], n[0], 0.0])  # z x n
    if np.linalg.norm(axis) > 1e-12:
        angle = math.acos(min(max(n[2], -1.0), 1.0))
        mj.mju_axisAngle2Quat(tilt, axis / np.linalg.norm(axis), angle)
    tilted = np.empty(4)
    mj.mju_mulQuat(tilted, tilt, quat)
    return np.concatenate([[x + z * n[0], y + z * n[1], zg + z * n[2]], tilted])


def apply_ruts(model, contexts, patch, data=None) -> None:
    """Write a ``Physics.ruts_patch`` into ``model``'s ``ruts`` hfield and geom (and into
    ``data``'s geom position, where given) and upload the hfield to ``contexts`` (a
    dm_control Physics' rendering contexts; None: not made yet, they load it when made)."""
    values, size, pos = patch
    field = mj.mj_name2id(model, mj.mjtObj.mjOBJ_HFIELD, "ruts")
    adr = int(model.hfield_adr[field])
    model.hfield_data[adr : adr + values.size] = values
    model.hfield_size[field] = size
    geom = mj.mj_name2id(model, mj.mjtObj.mjOBJ_GEOM, "ruts")
    model.geom_pos[geom] = pos
    if data is not None:
        data.geom_xpos[geom] = pos
    if contexts is not None and contexts.mujoco is not None:
        with contexts.gl.make_current() as ctx:
            ctx.call(mj.mjr_uploadHField, model, contexts.mujoco.ptr, field)

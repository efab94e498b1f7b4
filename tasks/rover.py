"""Rover domain: the terramj rover on deformable soil (dm_control suite conventions).

Conventions: world frame x east, y north, z up (right-handed); heading psi counter-clockwise
from +x; yaw rate r = dpsi/dt > 0 turning left. With this convention E16 reads
r = (v_xr - v_xl)/(2e): the right wheel faster turns the rover left.
Action: the two rear motor commands [left, right] in [-1, 1] (1 = 0.5 N m motor torque,
40 N m at the wheel through the 80:1 gear). Physics at 1 kHz, control at 50 Hz; the soil
forces are recomputed, and the moving obstacles moved, at every physics step
(:meth:`Physics.step`).

Tasks
  * ``drive``: flat field, no obstacles; reward = forward speed toward +x.
  * ``navigate_static``: start (5, 5) m, goal (100, 100) m, static obstacles and entrapment
    regions (patches of snow) from a seeded layout (``terramj.obstacles.make_world``).
  * ``navigate_dynamic``: the same plus moving obstacles: bodies welded to mocap bodies that
    follow the obstacle model, with real contacts against the rover.
  * ``follow_path``: follow a time-parameterized reference path (default: a seeded smooth
    path); reward from the tracking error of the tracking point (d_o ahead of the C.G.).
"""

from __future__ import annotations

import collections
import math

import mujoco as mj
import numpy as np
from dm_control import mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers, rewards

from terramj import coupling as coupling_lib
from terramj import obstacles as obstacles_lib
from terramj import soil as soil_lib
from terramj.assets import SCENE_XML
from terramj.rover import CONTROL_PERIOD, ROVER
from terramj.seeds import check_seed
from terramj.terramechanics import static_sinkage

SUITE = containers.TaggedTasks()

WHEELS = ("rear_left_wheel", "rear_right_wheel", "front_left_wheel", "front_right_wheel")
SPIN_JOINTS = ("rear_left_spin", "rear_right_spin", "front_left_spin", "front_right_spin")
CONTROL_TIMESTEP = CONTROL_PERIOD  # s
_DRIVE_TIME_LIMIT = 20.0
_NAVIGATE_TIME_LIMIT = 90.0
_FOLLOW_TIME_LIMIT = 40.0
_DRIVE_TARGET_SPEED = 2.0  # m/s
GOAL_RADIUS = 1.5  # m
PLACEMENT_HORIZON = 120.0  # s, moving obstacles keep clear of start and goal this long
OBSTACLE_MASS = 500.0  # kg, moving obstacles
_OBSTACLE_RGBA = (0.55, 0.27, 0.2, 1.0)
_MOVING_RGBA = (0.8, 0.15, 0.15, 1.0)

WheelState = collections.namedtuple(
    "WheelState", ("name", "sinkage", "slip", "slip_angle", "fx", "fy", "fz", "torque")
)


class Physics(mujoco.Physics):
    """Rover physics: soil coupling and moving obstacles updated at every physics step.

    ``world`` (a :class:`terramj.obstacles.World`, or None) is attached by the task's model
    builder; ``collisions`` counts rover-obstacle contact events (a contact that starts).
    """

    wheel = ROVER.wheel
    world = None

    def _reload_from_data(self, data):
        model = data.model.ptr
        self.coupling = coupling_lib.SoilCoupling(model, WHEELS, self.wheel)
        self.collisions = 0
        rover_root = mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, "chassis")
        self._rover_geom = model.body_rootid[model.geom_bodyid] == rover_root
        self._obstacle_of_geom = np.full(model.ngeom, -1, dtype=np.int64)
        self._touching = np.zeros(0, dtype=bool)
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
        moving = [i for i, o in enumerate(world.obstacles) if not o.is_static]
        self._looping = [i for i in moving if world.obstacles[i].waypoints is not None]
        self._mocap = {
            i: model.body_mocapid[
                mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, f"obstacle_{i}_target")
            ]
            for i in moving
        }
        # the moving rows of the world's constant-velocity motion arrays
        index, *arrays = world.linear_motion
        rows = np.array([k for k, i in enumerate(index) if i in self._mocap], dtype=np.int64)
        self._lin = tuple(np.ascontiguousarray(a[rows]) for a in arrays)
        self._lin_pos = np.empty_like(self._lin[0])
        self._lin_vel = np.empty_like(self._lin[0])
        self._lin_mocap = np.array([self._mocap[index[k]] for k in rows], dtype=np.int64)

    def set_soil(self, soil_map) -> None:
        """Soil under the rover: a preset name, a Soil, or a coupling.SoilMap."""
        if not isinstance(soil_map, coupling_lib.SoilMap):
            soil_map = coupling_lib.SoilMap(soil_map)
        self.coupling.set_soil_map(soil_map)

    def after_reset(self):
        self.collisions = 0
        self._touching[:] = False
        self._move_obstacles()
        super().after_reset()
        self.coupling.reset()  # undisturbed soil
        self.coupling.apply(self.data.ptr, dt=0.0)  # wheel states of the initial state

    def _move_obstacles(self) -> None:
        if self.world is None or not self._mocap:
            return
        t = self.data.time
        mocap_pos = self.data.mocap_pos
        if self._lin_mocap.size:
            obstacles_lib.linear_states(*self._lin, t, self._lin_pos, self._lin_vel)
            mocap_pos[self._lin_mocap, :2] = self._lin_pos
        for i in self._looping:
            mocap_pos[self._mocap[i], :2] = self.world.obstacles[i].position(t, self.world.bounds)

    def _count_contacts(self) -> None:
        data = self.data.ptr
        if not data.ncon and not self._touching.any():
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

    def step(self, nstep: int = 1) -> None:
        """``nstep`` physics steps; at each: obstacles moved, soil forces recomputed."""
        with self.check_invalid_state():
            self.coupling.step(
                self.data.ptr, nstep, before=self._move_obstacles, after=self._count_contacts
            )

    # --- accessors -----------------------------------------------------------------------
    def wheel_states(self) -> list[WheelState]:
        """Per wheel: name, sinkage (m), slip, slip_angle (rad), fx, fy, fz (N), torque (N m)."""
        return [WheelState(name, *row[:7]) for name, row in zip(WHEELS, self.coupling.state)]

    def chassis_position(self) -> np.ndarray:
        return self.named.data.xpos["chassis"].copy()

    def heading(self) -> float:
        """psi (rad), counter-clockwise from +x."""
        xmat = self.named.data.xmat["chassis"]
        return float(np.arctan2(xmat[3], xmat[0]))

    def body_velocity(self) -> np.ndarray:
        """(forward, lateral) velocity of the C.G. in the chassis frame, m/s."""
        xmat = self.named.data.xmat["chassis"].reshape(3, 3)
        return (xmat.T @ self.data.qvel[:3])[:2].copy()

    def yaw_rate(self) -> float:
        """r = dpsi/dt (rad/s), from the world angular velocity of the chassis."""
        xmat = self.named.data.xmat["chassis"].reshape(3, 3)
        return float((xmat @ self.data.qvel[3:6])[2])  # free joint angular velocity is local

    def wheel_spin_rates(self) -> np.ndarray:
        """Spin joint velocities (rad/s), order of ``SPIN_JOINTS``."""
        return self.named.data.qvel[list(SPIN_JOINTS)].copy()

    def tracking_point(self) -> np.ndarray:
        return self.named.data.site_xpos["tracking_point"][:2].copy()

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
        return bool(self._touching.any())


def resting_pose(soil, x: float, y: float, yaw: float) -> np.ndarray:
    """Free-joint qpos [x, y, z, quat] with every wheel at its static sinkage on ``soil``.

    The rear wheels carry more load and sink deeper than the front ones: the chassis rests
    pitched nose-up by atan((h_rear - h_front)/wheelbase).
    """
    soil = soil_lib.get(soil)
    front, rear = ROVER.static_wheel_load
    h_front = static_sinkage(soil, ROVER.wheel, front)
    h_rear = static_sinkage(soil, ROVER.wheel, rear)
    wheelbase = ROVER.front_axle + ROVER.rear_axle
    pitch = -np.arctan2(h_rear - h_front, wheelbase)  # about +y: negative = nose up
    z = ROVER.wheel_radius - h_rear + ROVER.rear_axle * np.tan(-pitch)
    q_yaw = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    q_pitch = np.array([np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0])
    quat = np.empty(4)
    mj.mju_mulQuat(quat, q_yaw, q_pitch)
    return np.concatenate([[x, y, z], quat])


# --- model building -------------------------------------------------------------------------
def _cone_vertices(radius: float, height: float, sides: int = 24) -> list:
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(sides)], axis=1)
    return np.concatenate([ring.ravel(), [0.0, 0.0, height]]).tolist()


def _add_shape(spec, parent, name: str, obstacle, rgba, pos) -> None:
    if obstacle.shape == "cone":
        spec.add_mesh(
            name=f"{name}_mesh", uservert=_cone_vertices(obstacle.radius, obstacle.height)
        )
        geom = parent.add_geom(
            name=name,
            type=mj.mjtGeom.mjGEOM_MESH,
            meshname=f"{name}_mesh",
            pos=[pos[0], pos[1], 0.0],
        )
    else:
        geom = parent.add_geom(
            name=name,
            type=mj.mjtGeom.mjGEOM_CYLINDER,
            size=[obstacle.radius, obstacle.height / 2, 0.0],
            pos=[pos[0], pos[1], obstacle.height / 2],
        )
    geom.rgba = rgba
    geom.contype, geom.conaffinity = 1, 1


def _marker(parent, name, center, radius, rgba, z=0.004, height=0.004):
    geom = parent.add_geom(
        name=name,
        type=mj.mjtGeom.mjGEOM_CYLINDER,
        size=[radius, height, 0.0],
        pos=[center[0], center[1], z],
    )
    geom.rgba = rgba
    geom.contype, geom.conaffinity = 0, 0
    geom.group = 2


def build_model_xml(world=None, path=None) -> str:
    """The scene MJCF with the world's obstacles, entrapment regions, markers and path."""
    spec = mj.MjSpec.from_file(str(SCENE_XML))
    wb = spec.worldbody
    if world is not None:
        for i, o in enumerate(world.obstacles):
            if o.is_static:
                _add_shape(spec, wb, f"obstacle_{i}", o, _OBSTACLE_RGBA, o.center)
                continue
            wb.add_body(name=f"obstacle_{i}_target", mocap=True, pos=[*o.center, 0.0])
            body = wb.add_body(name=f"obstacle_{i}_body", pos=[*o.center, 0.0])
            body.add_freejoint(name=f"obstacle_{i}_free")
            _add_shape(spec, body, f"obstacle_{i}", o, _MOVING_RGBA, (0.0, 0.0))
            body.geoms[0].mass = OBSTACLE_MASS
            spec.add_equality(
                name=f"obstacle_{i}_weld",
                type=mj.mjtEq.mjEQ_WELD,
                name1=f"obstacle_{i}_body",
                name2=f"obstacle_{i}_target",
                objtype=mj.mjtObj.mjOBJ_BODY,
            )
        for i, e in enumerate(world.entrapments):
            _marker(wb, f"entrapment_{i}", e.center, e.radius, (0.95, 0.95, 1.0, 1.0))
        _marker(wb, "start_marker", world.start, 1.0, (0.1, 0.7, 0.2, 1.0), z=0.006)
        _marker(wb, "goal_marker", world.goal, GOAL_RADIUS, (0.85, 0.1, 0.1, 1.0), z=0.006)
    if path is not None:
        pts = np.asarray(path, dtype=np.float64)
        for k in range(len(pts) - 1):
            geom = wb.add_geom(
                name=f"path_{k}",
                type=mj.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*pts[k], 0.02, *pts[k + 1], 0.02],
                size=[0.06, 0, 0],
            )
            geom.rgba = (0.1, 0.4, 0.95, 1.0)
            geom.contype, geom.conaffinity, geom.group = 0, 0, 2
    return spec.to_xml()


def make_physics(world=None, path=None) -> Physics:
    physics = Physics.from_xml_string(build_model_xml(world, path))
    if world is not None:
        physics.attach_world(world)
    return physics


# --- tasks -----------------------------------------------------------------------------
class _RoverTask(base.Task):
    """Shared episode set-up and observations of the rover tasks."""

    def __init__(self, soil_map, start, heading, random=None):
        self.soil_map = soil_map
        self.start = tuple(float(v) for v in start)
        self.start_heading = float(heading)
        super().__init__(random=random)

    def before_step(self, action, physics):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            raise ValueError(
                f"action must be the 2 rear motor commands [left, right], got shape {action.shape}"
            )
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action.tolist()}")
        super().before_step(action, physics)

    def initialize_episode(self, physics):
        physics.set_soil(self.soil_map)
        mj.mj_resetDataKeyframe(physics.model.ptr, physics.data.ptr, 0)
        yaw = self.start_heading + self.random.uniform(-0.2, 0.2)
        physics.data.qpos[:7] = resting_pose(self.soil_map.soil_at(*self.start), *self.start, yaw)
        if physics.world is not None:
            for i, o in enumerate(physics.world.obstacles):
                if not o.is_static:  # moving obstacle bodies start on their targets
                    adr = physics.model.jnt_qposadr[
                        physics.model.name2id(f"obstacle_{i}_free", "joint")
                    ]
                    physics.data.qpos[adr : adr + 7] = (*o.center, 0.0, 1.0, 0.0, 0.0, 0.0)
        super().initialize_episode(physics)

    def rover_observation(self, physics) -> collections.OrderedDict:
        states = physics.coupling.state
        psi = physics.heading()
        obs = collections.OrderedDict()
        obs["position"] = physics.chassis_position()
        obs["heading"] = np.array([np.cos(psi), np.sin(psi)])
        obs["body_velocity"] = physics.body_velocity()
        obs["yaw_rate"] = np.array([physics.yaw_rate()])
        obs["wheel_spin"] = physics.wheel_spin_rates()
        obs["sinkage"] = states[:, 0].copy()
        obs["slip"] = states[:, 1].copy()
        return obs


class Drive(_RoverTask):
    """Drive toward +x on a flat field. Reward = forward speed toward +x, in [0, 1]."""

    def __init__(self, soil="seed_sand", random=None, start=(5.0, 52.5)):
        soil_map = soil if isinstance(soil, coupling_lib.SoilMap) else coupling_lib.SoilMap(soil)
        super().__init__(soil_map, start, 0.0, random=random)

    def get_observation(self, physics):
        return self.rover_observation(physics)

    def get_reward(self, physics):
        vx_world = float(physics.data.qvel[0])
        return rewards.tolerance(
            vx_world,
            bounds=(_DRIVE_TARGET_SPEED, np.inf),
            margin=_DRIVE_TARGET_SPEED,
            value_at_margin=0.0,
            sigmoid="linear",
        )


class Navigate(_RoverTask):
    """Reach the goal among obstacles and entrapment regions.

    Reward in [0, 1]: progress, 1 inside the goal circle falling linearly to 0 at the start's
    distance, halved while the rover touches an obstacle. The episode ends at the goal.
    Observations beyond the rover's own: ``goal`` (goal vector in the body frame), and per
    obstacle (rows padded with zeros up to ``max_obstacles``): ``obstacles`` = [dx, dy, dvx,
    dvy] relative to the rover in its body frame, ``obstacle_radius``, ``obstacle_mask``.
    """

    def __init__(self, world, soil="seed_sand", max_obstacles=None, random=None):
        self.world = world
        n = len(world.obstacles)
        self.max_obstacles = n if max_obstacles is None else int(max_obstacles)
        if self.max_obstacles < n:
            raise ValueError(f"max_obstacles must be >= the number of obstacles ({n})")
        start, goal = np.array(world.start), np.array(world.goal)
        heading = math.atan2(*(goal - start)[::-1])
        self._start_distance = float(np.linalg.norm(goal - start))
        super().__init__(world.soil_map(soil), world.start, heading, random=random)

    def get_observation(self, physics):
        obs = self.rover_observation(physics)
        here = physics.chassis_position()[:2]
        obs["goal"] = physics.to_body_frame(np.asarray(self.world.goal) - here)
        pos, vel = physics.obstacle_states()
        rover_vel = physics.data.qvel[:2]
        table = np.zeros((self.max_obstacles, 4))
        n = len(pos)
        table[:n, :2] = physics.to_body_frame(pos - here)
        table[:n, 2:] = physics.to_body_frame(vel - rover_vel)
        radius, mask = np.zeros(self.max_obstacles), np.zeros(self.max_obstacles)
        radius[:n], mask[:n] = self.world.radii, 1.0
        obs["obstacles"] = table
        obs["obstacle_radius"] = radius
        obs["obstacle_mask"] = mask
        return obs

    def distance_to_goal(self, physics) -> float:
        return float(np.linalg.norm(physics.chassis_position()[:2] - np.asarray(self.world.goal)))

    def get_reward(self, physics):
        progress = rewards.tolerance(
            self.distance_to_goal(physics),
            bounds=(0.0, GOAL_RADIUS),
            margin=self._start_distance,
            value_at_margin=0.0,
            sigmoid="linear",
        )
        return float(progress) * (0.5 if physics.touching() else 1.0)

    def get_termination(self, physics):
        if self.distance_to_goal(physics) <= GOAL_RADIUS:
            return 0.0
        return None


def default_reference_path(random, start=(10.0, 52.5), length=50.0, points=26):
    """A seeded smooth path: y = y0 + A sin(2 pi (x - x0)/L), A in [2, 5] m, L in [20, 40] m."""
    amplitude = random.uniform(2.0, 5.0)
    wavelength = random.uniform(20.0, 40.0)
    x = np.linspace(start[0], start[0] + length, points)
    y = start[1] + amplitude * np.sin(2 * np.pi * (x - start[0]) / wavelength)
    return np.stack([x, y], axis=1)


class FollowPath(_RoverTask):
    """Follow a path at constant speed with the tracking point (d_o ahead of the C.G.).

    The reference point moves along ``path`` (N x 2 waypoints, m) at ``speed`` (m/s) from t = 0.
    Reward in [0, 1]: Gaussian in the tracking error, 1 within 0.25 m, 0.1 at 2 m.
    Observations beyond the rover's own: ``reference`` (reference point minus tracking point,
    body frame) and ``reference_velocity`` (body frame).
    """

    def __init__(self, path, speed=1.0, soil="seed_sand", random=None):
        self.path = np.asarray(path, dtype=np.float64)
        if self.path.ndim != 2 or self.path.shape[1] != 2 or len(self.path) < 2:
            raise ValueError("path must be an (N >= 2) x 2 array of waypoints")
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be > 0 m/s, got {speed!r}")
        self.speed = float(speed)
        seg = np.diff(self.path, axis=0)
        self._arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg, axis=1))])
        heading = math.atan2(seg[0, 1], seg[0, 0])
        # the rover starts with its tracking point on the path's first point
        start = self.path[0] - ROVER.tracking_offset * np.array(
            [math.cos(heading), math.sin(heading)]
        )
        soil_map = soil if isinstance(soil, coupling_lib.SoilMap) else coupling_lib.SoilMap(soil)
        super().__init__(soil_map, start, heading, random=random)

    @property
    def duration(self) -> float:
        return float(self._arc[-1] / self.speed)

    def reference(self, t: float):
        """(point, velocity) of the reference at time t (s)."""
        s = min(self.speed * t, self._arc[-1])
        k = int(min(np.searchsorted(self._arc, s, side="right") - 1, len(self.path) - 2))
        seg = self.path[k + 1] - self.path[k]
        length = float(np.linalg.norm(seg))
        point = self.path[k] + seg * ((s - self._arc[k]) / length)
        velocity = seg / length * (self.speed if self.speed * t < self._arc[-1] else 0.0)
        return point, velocity

    def tracking_error(self, physics) -> float:
        point, _ = self.reference(physics.data.time)
        return float(np.linalg.norm(physics.tracking_point() - point))

    def get_observation(self, physics):
        obs = self.rover_observation(physics)
        point, velocity = self.reference(physics.data.time)
        obs["reference"] = physics.to_body_frame(point - physics.tracking_point())
        obs["reference_velocity"] = physics.to_body_frame(velocity - physics.data.qvel[:2])
        return obs

    def get_reward(self, physics):
        return float(
            rewards.tolerance(
                self.tracking_error(physics),
                bounds=(0.0, 0.25),
                margin=1.75,
                value_at_margin=0.1,
                sigmoid="gaussian",
            )
        )

    def get_termination(self, physics):
        if physics.data.time >= self.duration:
            return 1.0
        return None


def _time_limit(time_limit) -> float:
    """``time_limit`` in s, checked: > 0 (inf: no limit); 0, negatives and nan are refused."""
    try:
        limit = float(time_limit)
    except (TypeError, ValueError):
        raise ValueError(f"time_limit must be a number of seconds, got {time_limit!r}") from None
    if not limit > 0:  # nan would never end
        raise ValueError(f"time_limit must be > 0 s (or inf), got {time_limit!r}")
    return limit


def _environment(physics, task, time_limit, environment_kwargs):
    time_limit = _time_limit(time_limit)
    environment_kwargs = dict(environment_kwargs or {})
    environment_kwargs.setdefault("control_timestep", CONTROL_TIMESTEP)
    return control.Environment(physics, task, time_limit=time_limit, **environment_kwargs)


def _seeded(random):
    """A RandomState from ``random``: None, a seed (an integer in [0, 2**32)) or a RandomState."""
    if random is None or isinstance(random, np.random.RandomState):
        return random if random is not None else np.random.RandomState()
    return np.random.RandomState(check_seed(random, "random"))


@SUITE.add()
def drive(time_limit=_DRIVE_TIME_LIMIT, random=None, soil="seed_sand", environment_kwargs=None):
    """Drive on flat soil toward +x (``soil``: preset name, Soil or SoilMap)."""
    return _environment(
        make_physics(), Drive(soil=soil, random=_seeded(random)), time_limit, environment_kwargs
    )


def _navigate(
    moving,
    time_limit,
    random,
    soil,
    layout,
    n_static,
    n_moving,
    n_entrapment,
    speed,
    entrapment_soil,
    max_obstacles,
    world,
    environment_kwargs,
    placement_horizon=None,
):
    time_limit = _time_limit(time_limit)
    random = _seeded(random)
    if world is None:
        world = obstacles_lib.make_world(
            seed=random.randint(2**31),
            layout=layout,
            n_static=n_static,
            n_moving=n_moving if moving else 0,
            n_entrapment=n_entrapment,
            speed=speed,
            entrapment_soil=entrapment_soil,
            horizon=PLACEMENT_HORIZON if placement_horizon is None else placement_horizon,
        )
    elif not isinstance(world, obstacles_lib.World):
        raise ValueError(f"world must be a terramj.obstacles.World, got {type(world).__name__}")
    task = Navigate(world, soil=soil, max_obstacles=max_obstacles, random=random)
    return _environment(make_physics(world), task, time_limit, environment_kwargs)


@SUITE.add()
def navigate_static(
    time_limit=_NAVIGATE_TIME_LIMIT,
    random=None,
    soil="seed_sand",
    layout="random",
    n_static=8,
    n_entrapment=3,
    entrapment_soil="snow",
    max_obstacles=None,
    world=None,
    environment_kwargs=None,
):
    """Start (5, 5) to goal (100, 100) among static obstacles and entrapment regions.

    ``world``: a ready :class:`terramj.obstacles.World` instead of a seeded layout.
    """
    return _navigate(
        False,
        time_limit,
        random,
        soil,
        layout,
        n_static,
        0,
        n_entrapment,
        (0.0, 0.0),
        entrapment_soil,
        max_obstacles,
        world,
        environment_kwargs,
    )


@SUITE.add()
def navigate_dynamic(
    time_limit=_NAVIGATE_TIME_LIMIT,
    random=None,
    soil="seed_sand",
    layout="random",
    n_static=8,
    n_moving=3,
    n_entrapment=3,
    speed=(0.3, 1.0),
    entrapment_soil="snow",
    max_obstacles=None,
    world=None,
    environment_kwargs=None,
    placement_horizon=None,
):
    """``navigate_static`` plus moving obstacles (speeds in ``speed`` = (min, max) m/s).

    placement_horizon: s over which the moving obstacles keep clear of the start and goal
    (default PLACEMENT_HORIZON), a parameter of the world, never the episode's time limit:
    the same seed and layout give the same world whatever the time limit.
    """
    return _navigate(
        True,
        time_limit,
        random,
        soil,
        layout,
        n_static,
        n_moving,
        n_entrapment,
        speed,
        entrapment_soil,
        max_obstacles,
        world,
        environment_kwargs,
        placement_horizon,
    )


@SUITE.add()
def follow_path(
    time_limit=_FOLLOW_TIME_LIMIT,
    random=None,
    soil="seed_sand",
    path=None,
    speed=1.0,
    environment_kwargs=None,
):
    """Follow ``path`` (N x 2 waypoints; default: a seeded smooth path) at ``speed`` m/s."""
    random = _seeded(random)
    if path is None:
        path = default_reference_path(random)
    task = FollowPath(path, speed=speed, soil=soil, random=random)
    return _environment(make_physics(path=task.path), task, time_limit, environment_kwargs)

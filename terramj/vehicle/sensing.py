"""What the rover's sensors report, read from the simulation (never the soil's parameters).

GPS position and heading, body velocity (odometry/GPS fusion), gyro yaw rate, wheel encoders,
motor torques (current sensing: MuJoCo's actuator force is the motor torque), wheel sinkage
(the coupling's geometric sinkage; on a real rover from a camera or the suspension), caster
steering encoders, and the IMU's horizontal acceleration with gravity removed using the
attitude.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from terramj.physics.terramechanics import slip_terms
from terramj.vehicle.rover import ROVER, RoverParams

__all__ = ["Measurement", "measure", "wheel_kinematics", "wheel_centre_velocity"]

#: Below this speed (m/s) the slip estimated from encoders and velocity is regularized
#: (linear in the slip velocity), as a sensor-side estimate must be at rest.
DEFAULT_SLIP_SPEED = 0.1

_GRAVITY = np.array([0.0, 0.0, -9.81])


def measure(physics) -> Measurement:
    """What the sensors report now (the rover domain's Physics), read from MjData directly
    at addresses looked up once per physics (``_addresses``)."""
    data = physics.data
    chassis, imu, spin, steer = _addresses(physics)
    xmat = data.xmat[chassis].reshape(3, 3)
    specific = data.sensordata[imu]  # site frame = chassis frame
    accel_world = xmat @ specific + _GRAVITY
    heading = float(np.arctan2(xmat[1, 0], xmat[0, 0]))
    qvel = data.qvel
    c, s = math.cos(heading), math.sin(heading)
    ax, ay = accel_world[0], accel_world[1]
    return Measurement(
        t=float(data.time),
        position=data.xpos[chassis, :2].copy(),
        heading=heading,
        velocity=(xmat.T @ qvel[:3])[:2].copy(),
        yaw_rate=float((xmat @ qvel[3:6])[2]),  # free joint angular velocity is local
        wheel_speed=qvel[spin].copy(),
        motor_torque=data.actuator_force.copy(),
        sinkage=physics.wheel_sinkage(),
        acceleration=np.array([c * ax + s * ay, -s * ax + c * ay]),
        steer=data.qpos[steer].copy(),
    )


def _addresses(physics):
    """(chassis body id, IMU sensor slice, spin joints' qvel and steering joints' qpos
    addresses) of ``physics``, cached on it."""
    cached = getattr(physics, "_sensor_addresses", None)
    if cached is None or cached[0] is not physics.model.ptr:
        import mujoco

        from terramj.tasks.constants import CHASSIS, SPIN_JOINTS

        model = physics.model.ptr
        chassis = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, CHASSIS)
        sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "imu_accel")
        adr, dim = int(model.sensor_adr[sensor]), int(model.sensor_dim[sensor])

        def joints(names, table):
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
            return np.array([table[i] for i in ids], dtype=np.int64)

        spin = joints(SPIN_JOINTS, model.jnt_dofadr)
        steer = joints(("front_left_steer", "front_right_steer"), model.jnt_qposadr)
        cached = (model, (chassis, slice(adr, adr + dim), spin, steer))
        physics._sensor_addresses = cached
    return cached[1]


@dataclasses.dataclass
class Measurement:
    """What a real rover measures at one control step (SI units, z-up yaw convention)."""

    t: float  # s
    position: np.ndarray  # (2,) C.G. in the world, m (GPS)
    heading: float  # psi, rad
    velocity: np.ndarray  # (2,) (v_x, v_y) in the body frame, m/s
    yaw_rate: float  # r, rad/s (gyro)
    wheel_speed: np.ndarray  # (4,) spin rates rear_l, rear_r, front_l, front_r, rad/s
    motor_torque: np.ndarray  # (2,) motor torques applied over the last step, N m
    sinkage: np.ndarray  # (4,) wheel sinkage, m
    acceleration: np.ndarray  # (2,) horizontal body-frame acceleration (IMU), m/s^2
    steer: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))  # casters, rad

    def tracking_point(self, offset: float) -> np.ndarray:
        return self.position + offset * np.array([math.cos(self.heading), math.sin(self.heading)])


def wheel_positions(rover: RoverParams) -> np.ndarray:
    """(4, 2) wheel centres in the body frame: rear_l, rear_r, front_l, front_r."""
    e = rover.half_track
    return np.array(
        [
            [-rover.rear_axle, e],
            [-rover.rear_axle, -e],
            [rover.front_axle, e],
            [rover.front_axle, -e],
        ]
    )


def wheel_centre_velocity(m, rover: RoverParams) -> np.ndarray:
    """(2, 4) body-frame velocity of each wheel centre: body velocity + r x position."""
    pos = wheel_positions(rover)
    return np.array(
        [m.velocity[0] - m.yaw_rate * pos[:, 1], m.velocity[1] + m.yaw_rate * pos[:, 0]]
    )


def wheel_kinematics(m, rover: RoverParams = ROVER, v0: float = DEFAULT_SLIP_SPEED):
    """Slip (E6, the coupling's law: ``terramechanics.slip_terms``, its reference speed
    floored at ``v0`` m/s, as a sensor-side estimate without memory must be at rest) and slip
    angle (E5) of each wheel.

    Wheel-centre velocity = body velocity + r x position, in each wheel's own frame (casters
    turned by their steering angle); rim speed R omega from the wheel encoders.
    """
    v = wheel_centre_velocity(m, rover)
    steer = np.concatenate([[0.0, 0.0], m.steer])
    c, s = np.cos(steer), np.sin(steer)
    v_long = c * v[0] + s * v[1]
    v_lat = -s * v[0] + c * v[1]
    rim = rover.wheel_radius * m.wheel_speed
    direction = np.where(rim + v_long >= 0, 1.0, -1.0)
    slip_velocity, reference_speed = slip_terms(rim, v_long)
    slip = np.clip(direction * slip_velocity / np.maximum(reference_speed, v0), -1.0, 1 - 1e-9)
    alpha = np.arctan2(v_lat, np.maximum(np.abs(v_long), v0))
    return slip, alpha, steer, direction

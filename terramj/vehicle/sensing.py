"""What the rover's sensors report, read from the simulation (never the soil's parameters).

GPS position and heading, body velocity (odometry/GPS fusion), gyro yaw rate, wheel encoders,
motor torques (current sensing: MuJoCo's actuator force is the motor torque), wheel sinkage
(the coupling's geometric sinkage; on a real rover from a camera or the suspension), caster
steering encoders, and the IMU's horizontal acceleration with gravity removed using the
attitude.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numba
import numpy as np

from terramj.physics.stresses import slip_terms
from terramj.util.small import np_maximum, np_minimum
from terramj.vehicle.rover import ROVER, RoverParams

__all__ = ["Measurement", "measure", "wheel_kinematics", "wheel_centre_velocity"]

#: Below this speed (m/s) the slip estimated from encoders and velocity is regularized
#: (linear in the slip velocity), as a sensor-side estimate must be at rest.
DEFAULT_SLIP_SPEED = 0.1


def measure(physics) -> Measurement:
    """What the sensors report now, read in one compiled call (the rover Physics's
    ``readings``: the values of its accessors, ``terramj.tasks``)."""
    r = physics.readings()
    return Measurement(
        t=float(physics.data.ptr.time),
        position=r[0:2].copy(),
        heading=float(r[2]),
        velocity=r[3:5].copy(),
        yaw_rate=float(r[5]),
        wheel_speed=r[6:10].copy(),
        motor_torque=r[10:12].copy(),
        sinkage=physics.wheel_sinkage(),
        acceleration=r[12:14].copy(),
        steer=r[14:16].copy(),
    )


#: The length of :func:`read_into`'s output.
READINGS = 16


@numba.njit(cache=True, nogil=True)
def read_into(
    out, xpos, xmat, qvel, qpos, sensordata, actuator_force, body, spin, steer, imu, gravity
):
    """``out`` (READINGS,) = the chassis's (x, y), heading, body velocity (2), yaw rate, the
    spin rates (4), motor torques (2), IMU acceleration in the heading frame (2) and caster
    angles (2), from MjData's arrays: the rover Physics's accessors' expressions (the chassis
    frame's products as numpy's matmul computes them), the same bits."""
    frame = xmat[body].reshape(3, 3)
    out[0], out[1] = xpos[body, 0], xpos[body, 1]
    heading = np.arctan2(frame[1, 0], frame[0, 0])
    out[2] = heading
    v = frame.T @ qvel[:3]
    out[3], out[4] = v[0], v[1]
    out[5] = (frame @ qvel[3:6])[2]
    for i in range(4):
        out[6 + i] = qvel[spin[i]]
    out[10], out[11] = actuator_force[0], actuator_force[1]
    a = frame @ sensordata[imu : imu + 3] + gravity
    c, s = math.cos(heading), math.sin(heading)
    out[12] = c * a[0] + s * a[1]
    out[13] = -s * a[0] + c * a[1]
    out[14], out[15] = qpos[steer[0]], qpos[steer[1]]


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
    return _wheel_positions(rover).copy()


@functools.lru_cache(maxsize=8)
def _wheel_positions(rover: RoverParams) -> np.ndarray:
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
    pos = _wheel_positions(rover)
    return np.array(
        [m.velocity[0] - m.yaw_rate * pos[:, 1], m.velocity[1] + m.yaw_rate * pos[:, 0]]
    )


def wheel_kinematics(m, rover: RoverParams = ROVER, v0: float = DEFAULT_SLIP_SPEED):
    """Slip (E6, the coupling's law: ``terramechanics.slip_terms``, its reference speed
    floored at ``v0`` m/s, as a sensor-side estimate without memory must be at rest) and slip
    angle (E5) of each wheel: (slip, alpha, steer, direction), four wheels each.

    Wheel-centre velocity = body velocity + r x position, in each wheel's own frame (casters
    turned by their steering angle); rim speed R omega from the wheel encoders. One compiled
    call (:func:`kinematics_into`): numpy's operations on the four wheels, the same bits.
    """
    out = np.empty((4, 4))
    kinematics_into(
        out,
        m.velocity[0],
        m.velocity[1],
        m.yaw_rate,
        np.asarray(m.wheel_speed, dtype=np.float64),
        np.asarray(m.steer, dtype=np.float64),
        _wheel_positions(rover),
        rover.wheel_radius,
        v0,
    )
    return out[0], out[1], out[2], out[3]


@numba.njit(cache=True, nogil=True)
def kinematics_into(out, vx, vy, r, wheel_speed, steer, positions, radius, v0):
    """``out`` (4, 4) = (slip, alpha, steer, direction) of each wheel (rear_l, rear_r,
    front_l, front_r) from the body velocity (vx, vy) m/s, yaw rate r rad/s, spin rates
    (rad/s), the casters' steering angles (2,) and the wheel centres (4, 2) m: the
    operations of numpy's four-wheel expressions, one wheel at a time."""
    for i in range(4):
        u = vx - r * positions[i, 1]  # wheel-centre velocity, body frame
        v = vy + r * positions[i, 0]
        st = 0.0 if i < 2 else steer[i - 2]  # the driven wheels do not steer
        c, s = np.cos(st), np.sin(st)
        v_long = c * u + s * v
        v_lat = -s * u + c * v
        rim = radius * wheel_speed[i]
        direction = 1.0 if rim + v_long >= 0 else -1.0
        slip_velocity, reference_speed = slip_terms(rim, v_long)
        ratio = direction * slip_velocity / np_maximum(reference_speed, v0)
        out[0, i] = np_minimum(np_maximum(ratio, -1.0), 1 - 1e-9)
        out[1, i] = np.arctan2(v_lat, np_maximum(np.abs(v_long), v0))
        out[2, i] = st
        out[3, i] = direction

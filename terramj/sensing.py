"""What the rover's sensors report, read from the simulation (never the soil's parameters).

GPS position and heading, body velocity (odometry/GPS fusion), gyro yaw rate, wheel encoders,
motor torques (current sensing: MuJoCo's actuator force is the motor torque), wheel sinkage
(the coupling's geometric sinkage; on a real rover from a camera or the suspension), caster
steering encoders, and the IMU's horizontal acceleration with gravity removed using the
attitude.
"""

from __future__ import annotations

import numpy as np

from terramj.control.base import Measurement, wheel_kinematics

__all__ = ["measure", "wheel_kinematics"]

_GRAVITY = np.array([0.0, 0.0, -9.81])


def measure(physics) -> Measurement:
    data = physics.named.data
    xmat = data.xmat["chassis"].reshape(3, 3)
    specific = data.sensordata["imu_accel"]  # site frame = chassis frame
    accel_world = xmat @ specific + _GRAVITY
    return Measurement(
        t=float(physics.data.time),
        position=physics.chassis_position()[:2],
        heading=physics.heading(),
        velocity=physics.body_velocity(),
        yaw_rate=physics.yaw_rate(),
        wheel_speed=physics.wheel_spin_rates(),
        motor_torque=physics.data.actuator_force.copy(),
        sinkage=physics.wheel_sinkage(),
        acceleration=physics.to_body_frame(accel_world[:2]),
        steer=data.qpos[["front_left_steer", "front_right_steer"]].copy(),
    )

"""Rover parameters: the reference rover data (docs/model.md, E12-E25) plus the choices the
reference leaves open.

Table 2: total mass m = 60 kg, yaw inertia I_z = 6 kg m^2 about the C.G., wheel radius
R = 0.25 m, half track e = 0.2 m, rear axle d = 0.2 m behind the C.G., wheel spin inertia
I_w = 0.2 kg m^2 (motor included), gear ratio eta = 80, tracking point d_o = 0.3 m ahead of
the C.G.

Choices (not in the reference):
  * wheel width b = 0.15 m (a planetary-rover proportion, b/R = 0.6);
  * front wheel centres 0.6 m ahead of the C.G. (wheelbase 0.8 m), so the driven rear wheels
    carry 75 % of the weight (220.7 N each) and the towed front wheels 73.6 N each. With
    equal loads (front wheels 0.2 m ahead) the rover cannot drive on seed_sand: each towed
    front wheel (free-rolling slip -0.04) resists with 28 N, each rear wheel pulls 21 N at
    best, a net -14 N (compaction resistance of loose sand is 0.14-0.2 of the load).
    With the 0.8 m wheelbase the best net pull is +30 N.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

from terramj.physics.terramechanics import Wheel

#: The control period of every task and controller (s): 50 Hz.
CONTROL_PERIOD = 0.02
#: The physics timestep of the rover's scenes (s): 500 Hz, 10 steps a control step (its
#: convergence: docs/model.md C6; the MJCF's ``<option timestep>`` says the same, tested).
PHYSICS_TIMESTEP = 0.002
#: Nominal travel speed of the closed-loop scenario (m/s; README: why 2 and not 6.6).
NOMINAL_SPEED = 2.0

__all__ = ["RoverParams", "ROVER", "GRAVITY", "PHYSICS_TIMESTEP", "check_physics_timestep"]

GRAVITY = 9.81  # m/s^2


@dataclasses.dataclass(frozen=True)
class RoverParams:
    """Yaw-plane rover parameters (SI units; Table 2 names)."""

    mass: float = 60.0  # m, kg
    yaw_inertia: float = 6.0  # I_z, kg m^2
    wheel_radius: float = 0.25  # R, m
    wheel_width: float = 0.15  # b, m (choice)
    half_track: float = 0.2  # e, m
    rear_axle: float = 0.2  # d, m behind the C.G.
    front_axle: float = 0.6  # m ahead of the C.G. (choice: wheelbase 0.8 m)
    wheel_inertia: float = 0.2  # I_w, kg m^2, motor included
    gear_ratio: float = 80.0  # eta
    tracking_offset: float = 0.3  # d_o, m ahead of the C.G.
    footprint_radius: float = 0.9  # m: the circle about the C.G. that holds all of the rover
    #                                (chassis, wheels, casters: tests/test_rover.py, MJCF)
    motor_stall_torque: float = 0.5  # N m at the motor for action 1 (choice)
    motor_back_emf: float = 1.0416667e-4  # N m s/rad at the motor: no-load 60 rad/s at the wheel
    front_wheel_inertia: float = 0.1  # spin inertia of a caster wheel, kg m^2 (MJCF)
    front_wheel_mass: float = 2.0  # a caster wheel's mass, kg (MJCF)
    caster_trail: float = 0.05  # caster wheel centre behind its steering axis, m
    cg_height: float = 0.316  # C.G. above the ground, m: the MJCF's home keyframe
    #                                        (0.313 at rest on seed_sand: rear wheels sink more)
    cg_above_axle: float = 0.0867  # C.G. above the axles' plane, m (MJCF masses)
    chassis_com: tuple = (-0.0441, 0.0, 0.1)  # chassis body's centre of mass in the chassis
    #     frame (forward, left, up; origin on the axles' plane below the C.G.), m (MJCF inertial)

    # E25 (our reading, docs/model.md): r' = a_r + b_r u2, v_x' = a_v + b_v u1 with
    # u1 = T_l + T_r, u2 = T_r - T_l (motor torques, z-up yaw convention).
    @property
    def d1(self) -> float:
        R, e = self.wheel_radius, self.half_track
        return (
            R**2 * (self.yaw_inertia + self.mass * self.rear_axle**2)
            + 2 * e**2 * self.wheel_inertia
        )

    @property
    def d2(self) -> float:
        return 2 * self.wheel_inertia + self.mass * self.wheel_radius**2

    @property
    def b_speed(self) -> float:
        """dv_x/dt per N m of u1 (E25 B[1, 0])."""
        return self.gear_ratio * self.wheel_radius / self.d2

    @property
    def b_yaw(self) -> float:
        """dr/dt per N m of u2 (E25 B[0, 1])."""
        return self.gear_ratio * self.half_track * self.wheel_radius / self.d1

    def drift(self, vx, r):
        """E25 A terms (a_v, a_r): m d r^2 R^2/D2 and -m d v_x r R^2/D1."""
        k = self.mass * self.rear_axle * self.wheel_radius**2
        return k * r * r / self.d2, -k * vx * r / self.d1

    def _back_emf_torque(self, wheel_speed):
        """The motor line's speed term (N m at the motor) at ``wheel_speed`` (rad/s)."""
        return self.motor_back_emf * self.gear_ratio * wheel_speed

    def motor_torque_range(self, wheel_speed):
        """(lowest, highest) motor torque (N m, at the motor; x gear_ratio at the wheel) at
        ``wheel_speed`` (rad/s): +-stall torque minus the back EMF (the MJCF motor line)."""
        emf = self._back_emf_torque(wheel_speed)
        return -self.motor_stall_torque - emf, self.motor_stall_torque - emf

    def motor_action(self, torque, wheel_speed):
        """Normalized motor command that yields motor ``torque`` (N m) at ``wheel_speed``
        (rad/s)."""
        return (torque + self._back_emf_torque(wheel_speed)) / self.motor_stall_torque

    @property
    def top_speed(self) -> float:
        """The rim speed (m/s) at the motors' no-load wheel speed: no travel speed beyond it."""
        no_load = self.motor_stall_torque / (self.motor_back_emf * self.gear_ratio)
        return self.wheel_radius * no_load

    def check_speed(self, speed, field: str = "speed") -> float:
        """``speed`` (m/s) if a travel speed the motors can give (above 0, below
        :attr:`top_speed`), else ValueError naming ``field`` and the limit."""
        if not 0 < speed < self.top_speed:
            raise ValueError(
                f"{field} must be above 0 and below {self.top_speed:g} m/s (the motors' "
                f"no-load wheel speed at the rim), got {speed!r}"
            )
        return speed

    @property
    def wheel(self) -> Wheel:
        return Wheel(self.wheel_radius, self.wheel_width)

    @property
    def static_wheel_load(self) -> tuple[float, float]:
        """(front, rear) static load per wheel on level ground, N."""
        wb = self.front_axle + self.rear_axle
        weight = self.mass * GRAVITY
        return (0.5 * weight * self.rear_axle / wb, 0.5 * weight * self.front_axle / wb)


ROVER = RoverParams()


def check_physics_timestep(value, control_timestep=CONTROL_PERIOD) -> float:
    """``value`` (s) checked as a physics timestep: > 0 and a whole fraction of the control
    step (ValueError naming ``physics_timestep`` otherwise)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"physics_timestep must be a number of seconds, got {value!r}")
    dt = float(value)
    steps = control_timestep / dt if math.isfinite(dt) and dt > 0 else 0.0
    if not (steps >= 1 and abs(steps - round(steps)) <= 1e-9 * steps):
        raise ValueError(
            f"physics_timestep must be > 0 s and divide the control step "
            f"({control_timestep:g} s) into whole steps, got {value!r}"
        )
    return dt

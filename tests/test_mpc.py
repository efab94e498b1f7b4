"""The model-predictive follower (docs/model.md K10): its constraints hold on the applied
input, its QP solves at every step, and its prediction is the model it claims."""

import math

import numpy as np
import pytest

from terramj import tasks
from terramj.control import Reference, make
from terramj.vehicle.rover import ROVER
from terramj.vehicle.sensing import measure
from terramj.world.disturbance import HarmonicDisturbance

TOL = 2e-3  # N m at the motor: OSQP's tolerances (1e-4) on rows scaled by up to ~10


def _drive(seconds=12.0, disturbance=None):
    """The MPC on a line on seed_sand from rest; per step (measurement, torque applied)."""
    env = tasks.load("rover", "drive", task_kwargs={"random": 0, "time_limit": seconds + 1})
    env.reset()
    physics = env.physics
    m = measure(physics)
    p0, psi = m.tracking_point(ROVER.tracking_offset), m.heading
    # a line with a 20 degree bend at 20 m
    bend = p0 + 20.0 * np.array([math.cos(psi), math.sin(psi)])
    turn = psi + math.radians(20.0)
    path = np.array([p0, bend, bend + 40.0 * np.array([math.cos(turn), math.sin(turn)])])
    controller = make("mpc")
    controller.reset(Reference.from_path(path, 2.0, 0.5))
    chassis = physics.model.name2id("chassis", "body")
    steps = []
    for _ in range(int(seconds / env.control_timestep())):
        m = measure(physics)
        action = controller(m)
        steps.append((m, controller._torque.copy()))
        if disturbance is not None:
            physics.data.xfrc_applied[chassis, :3] = disturbance.world_force(m.t, m.heading)
        env.step(action)
    return steps, controller


@pytest.fixture(scope="module")
def pushed():
    return _drive(disturbance=HarmonicDisturbance(amplitude=40.0))


def test_the_applied_input_respects_the_motor_differential_and_traction_limits(pushed):
    steps, controller = pushed
    ts = ROVER.motor_stall_torque
    binding = {"motor": 0, "traction": 0}
    for m, torque in steps:
        lo, hi = ROVER.motor_torque_range(m.wheel_speed[:2])
        assert np.all(torque >= lo - TOL) and np.all(torque <= hi + TOL)
        assert abs(torque[1] - torque[0]) <= ts + TOL
        cap, direction = controller.traction_cap(m)
        driving = direction * torque
        assert np.all(driving <= cap + TOL)
        binding["motor"] += int(np.any(torque >= hi - TOL))
        binding["traction"] += int(np.any((driving >= cap - TOL) & (driving > 0)))
    # the limits are met because they are constraints, not because they never bind: the
    # standing start on loose sand asks for more than the motors and the soil give
    assert binding["motor"] + binding["traction"] > 10, binding
    assert controller.failures == 0 and controller.unsolved == 0
    assert max(controller.iterations) < controller.max_iterations


def test_the_prediction_is_the_euler_rollout_of_the_nonlinear_model(pushed):
    """The QP's predicted states against an independent forward-Euler simulation of K10's
    nonlinear model under the QP's own inputs and the disturbance estimate: the LTV model is
    linearized about the last prediction, so the two agree to second order."""
    _, controller = pushed
    z_pred, u = controller.plan
    rover, h = ROVER, controller.step
    D = rover.rear_axle + rover.tracking_offset
    z = z_pred[0].copy()
    rollout = [z.copy()]
    for k in range(controller.horizon):
        px, py, psi, v, r = z
        a_v, a_r = rover.drift(v, r)
        dz = np.array(
            [
                math.cos(psi) * v - D * math.sin(psi) * r,
                math.sin(psi) * v + D * math.cos(psi) * r,
                r,
                a_v + rover.b_speed * (u[k, 0] + u[k, 1]) + controller.disturbance[0],
                a_r + rover.b_yaw * (u[k, 1] - u[k, 0]) + controller.disturbance[1],
            ]
        )
        z = z + h * dz
        rollout.append(z.copy())
    rollout = np.array(rollout)
    assert np.max(np.linalg.norm(rollout[:, :2] - z_pred[:, :2], axis=1)) < 0.01  # m
    assert np.max(np.abs(rollout[:, 3] - z_pred[:, 3])) < 0.01  # m/s
    assert np.max(np.abs(rollout[:, 4] - z_pred[:, 4])) < 0.01  # rad/s


def test_the_disturbance_estimate_is_offset_free_on_the_push(pushed):
    """At steady speed the lumped f_v is what holds the speed against the soil: the model's
    b_v u1 + f_v ~ 0, so -f_v / b_v is the torque sum the rover needs (measured)."""
    steps, controller = pushed
    m, _ = steps[-1]
    u1 = float(np.sum(m.motor_torque))
    assert -controller.disturbance[0] / ROVER.b_speed == pytest.approx(u1, rel=0.25)

"""Slip and traction at rig speeds, and a wheel at rest that holds (coupling C3)."""

import math

import mujoco
import numpy as np
import pytest

from terramj import tasks
from terramj.assets import ASSETS_DIR
from terramj.physics import stepping
from terramj.physics.coupling import SoilCoupling, SoilMap
from terramj.physics.soil import PRESETS
from terramj.physics.terramechanics import Wheel, drawbar_pull


def soil_bin(speed, slip, seconds):
    """Run the single-wheel bin at a carriage speed and an imposed slip (E6, driving).

    Returns (kinematic slip of the rig, slip the coupling computes, drawbar pull, load).
    """
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "soil_bin.xml"))
    data = mujoco.MjData(model)
    soil, wheel = PRESETS["seed_sand"], Wheel(0.25, 0.15)
    load = -model.body_subtreemass[model.body("carriage").id] * model.opt.gravity[2]
    data.ctrl[:] = [speed, speed / (wheel.radius * (1 - slip))]
    data.qvel[:] = [speed, 0.0, data.ctrl[1]]
    coupling = SoilCoupling(model, ["wheel"], wheel, SoilMap(soil))
    mujoco.mj_forward(model, data)
    stepping.step(model, data, coupling, int(seconds / model.opt.timestep))
    rig_slip = 1 - data.qvel[0] / (wheel.radius * data.qvel[2])
    pull = -data.actuator("carriage_speed").force[0]
    return rig_slip, coupling.state[0, 1], pull, drawbar_pull(soil, wheel, load, rig_slip)


@pytest.mark.parametrize("speed", [0.01, 0.05, 0.5])
@pytest.mark.parametrize("slip", [0.1, 0.3])
def test_soil_bin_slip_and_pull_at_rig_speeds(speed, slip):
    # the states settle over a few relaxation lengths (0.1 K = 2.4 mm): 30 mm of travel
    rig_slip, coupled_slip, pull, expected = soil_bin(speed, slip, max(3.0, 0.03 / speed))
    assert rig_slip == pytest.approx(slip, abs=0.02)  # the rig holds its slip
    assert coupled_slip == pytest.approx(rig_slip, rel=0.03)
    assert pull == pytest.approx(expected, rel=0.05)


def tilted_rover(slope_deg, seconds_settle, seconds):
    """Rover with its four wheels locked (spin damping 1e6) on seed_sand tilted by gravity.

    Returns the chassis displacement (m) over ``seconds`` after ``seconds_settle`` and the
    rear wheels' slip states.
    """
    env = tasks.load("rover", "drive", task_kwargs={"soil": "seed_sand", "random": 0})
    env.reset()
    physics = env.physics
    model = physics.model
    for name in ("rear_left_spin", "rear_right_spin", "front_left_spin", "front_right_spin"):
        model.dof_damping[model.joint(name).dofadr[0]] = 1e6
    g = 9.81
    a = math.radians(slope_deg)
    model.opt.gravity[:] = [-g * math.sin(a), 0.0, -g * math.cos(a)]  # downhill = -x
    action = np.zeros(2)
    steps = int(round(seconds_settle / env.control_timestep()))
    for _ in range(steps):
        env.step(action)
    start = physics.chassis_position().copy()
    for _ in range(int(round(seconds / env.control_timestep()))):
        env.step(action)
    moved = np.linalg.norm(physics.chassis_position()[:2] - start[:2])
    return moved, start, physics.coupling.state[:, 1].copy()


def test_locked_wheels_hold_on_a_20_degree_slope():
    # from rest: the take-up of the load and all creep in the first 10 s stay under 5 mm
    # (the landed coupling crept 0.52 m), and once the load is taken up nothing creeps
    moved, _, slip = tilted_rover(20.0, 0.0, 10.0)
    assert moved < 0.005
    creep, _, slip = tilted_rover(20.0, 5.0, 10.0)
    assert creep < 0.0005
    # held, not sliding: the wheels' slip is the one that carries the slope load, |S| < 1
    assert np.all(np.abs(slip) < 1.0)

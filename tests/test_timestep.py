"""The physics timestep (docs/model.md C6): the scene's 2 ms, a ``physics_timestep`` of the
environment and of the closed loop, checked; and 2 ms converged against 0.25 ms on an
open-loop drive (the same equations at an eighth of the step: wheel forces and sinkage)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from terramj import tasks
from terramj.assets import SCENE_XML
from terramj.experiment import ExperimentConfig
from terramj.vehicle.rover import CONTROL_PERIOD, PHYSICS_TIMESTEP

#: Motor commands (left, right) and seconds: accelerate, turn both ways, reverse.
PROGRAM = (([0.6, 0.6], 3.0), ([0.9, 0.5], 3.0), ([0.3, 0.9], 2.0), ([-0.4, -0.4], 2.0))


def _drive(timestep, soil):
    """Per control step of PROGRAM: each wheel's (fx, fy, fz) and sinkage."""
    env = tasks.load(
        "rover",
        "drive",
        task_kwargs={"soil": soil, "random": 0},
        environment_kwargs={"physics_timestep": timestep},
    )
    env.reset()
    forces, sinkage = [], []
    for action, seconds in PROGRAM:
        for _ in range(int(round(seconds / CONTROL_PERIOD))):
            env.step(action)
            state = env.physics.coupling.state
            forces.append(state[:, 3:6].copy())
            sinkage.append(state[:, 0].copy())
    return np.array(forces), np.array(sinkage)


def _seconds(a):
    """Means over each second (50 control steps)."""
    return a.reshape(-1, 50, *a.shape[1:]).mean(axis=1)


def test_the_scene_runs_at_the_documented_timestep():
    option = ET.parse(SCENE_XML).getroot().find("option")
    assert float(option.get("timestep")) == PHYSICS_TIMESTEP
    env = tasks.load("rover", "drive", task_kwargs={"random": 0})
    assert env.physics.timestep() == PHYSICS_TIMESTEP
    assert env.control_timestep() == pytest.approx(CONTROL_PERIOD, rel=1e-12)


@pytest.mark.parametrize("soil", ["seed_sand", "sandy_loam"])
def test_two_ms_is_converged_against_a_quarter_ms(soil):
    """Every wheel's force, averaged over each second, within 1 % of the mean wheel load of
    the same drive at 0.25 ms, and its sinkage within 1 % (measured: 0.48 / 0.54 % on
    seed_sand, 0.09 / 0.06 % on sandy_loam)."""
    fine_f, fine_z = _drive(0.00025, soil)
    f, z = _drive(PHYSICS_TIMESTEP, soil)
    load = np.abs(fine_f[:, :, 2]).mean()
    assert load == pytest.approx(60.0 * 9.81 / 4, rel=0.01)  # the rover's weight, 4 wheels
    assert np.abs(_seconds(f) - _seconds(fine_f)).max() <= 0.01 * load
    assert np.abs(_seconds(z) - _seconds(fine_z)).max() <= 0.01 * np.abs(fine_z).mean()


def test_a_finer_timestep_takes_more_physics_steps_a_control_step():
    env = tasks.load(
        "rover", "drive", task_kwargs={"random": 0}, environment_kwargs={"physics_timestep": 5e-4}
    )
    env.reset()
    before = env.physics.coupling.steps
    env.step([0.5, 0.5])
    assert env.physics.coupling.steps - before == 40
    assert env.physics.data.time == pytest.approx(CONTROL_PERIOD, rel=1e-9)


@pytest.mark.parametrize("bad", [0.0, -0.001, math.nan, math.inf, 0.003, 0.03, "2ms", True])
def test_a_timestep_that_cannot_divide_the_control_step_is_refused(bad):
    with pytest.raises(ValueError, match="physics_timestep"):
        tasks.load("rover", "drive", environment_kwargs={"physics_timestep": bad})
    with pytest.raises(ValueError, match="physics_timestep"):
        ExperimentConfig(physics_timestep=bad)

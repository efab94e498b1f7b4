"""What every rover task shares: episode set-up, action checks, the rover's observations,
and the environment factory's argument checks."""

from __future__ import annotations

import collections
import math

import mujoco as mj
import numpy as np
from dm_control.rl import control
from dm_control.suite import base

from terramj.tasks.physics import resting_pose
from terramj.util.seeds import check_seed
from terramj.vehicle.rover import CONTROL_PERIOD, check_physics_timestep

__all__ = ["RoverTask", "environment", "seeded", "advance"]


class RoverTask(base.Task):
    """Shared episode set-up and observations of the rover tasks."""

    def __init__(self, soil_map, start, heading, random=None):
        self.soil_map = soil_map
        self.start = tuple(float(v) for v in start)
        self.start_heading = float(heading)
        self.heading_spread = 0.2  # rad: the start heading is drawn within +- this
        super().__init__(random=random)

    def face(self, heading: float) -> None:
        """Start every episode at exactly ``heading`` (rad), e.g. along a planned path."""
        self.start_heading, self.heading_spread = float(heading), 0.0

    def before_step(self, action, physics):
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (2,):
            raise ValueError(
                f"action must be the 2 rear motor commands [left, right], got shape {action.shape}"
            )
        if not (math.isfinite(action[0]) and math.isfinite(action[1])):
            raise ValueError(f"action must be finite, got {action.tolist()}")
        super().before_step(action, physics)

    def initialize_episode(self, physics):
        physics.set_soil(self.soil_map)
        mj.mj_resetDataKeyframe(physics.model.ptr, physics.data.ptr, 0)
        yaw = self.start_heading
        if self.heading_spread:
            yaw += self.random.uniform(-self.heading_spread, self.heading_spread)
        physics.data.qpos[:7] = resting_pose(
            self.soil_map.soil_at(*self.start), *self.start, yaw, terrain=physics.terrain
        )
        super().initialize_episode(physics)

    def rover_observation(self, physics) -> collections.OrderedDict:
        psi = physics.heading()
        obs = collections.OrderedDict()
        obs["position"] = physics.chassis_position()
        obs["heading"] = np.array([np.cos(psi), np.sin(psi)])
        obs["body_velocity"] = physics.body_velocity()
        obs["yaw_rate"] = np.array([physics.yaw_rate()])
        obs["wheel_spin"] = physics.wheel_spin_rates()
        obs["sinkage"] = physics.wheel_sinkage()
        obs["slip"] = physics.wheel_slip()
        return obs


def _time_limit(time_limit) -> float:
    """``time_limit`` in s, checked: > 0 (inf: no limit); 0, negatives and nan are refused."""
    if isinstance(time_limit, (bool, str, bytes)) or not isinstance(
        time_limit, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"time_limit must be a number of seconds, got {time_limit!r}")
    limit = float(time_limit)
    if not limit > 0:  # nan would never end
        raise ValueError(f"time_limit must be > 0 s (or inf), got {time_limit!r}")
    return limit


def environment(physics, task, time_limit, environment_kwargs):
    """The dm_control Environment of ``task`` on ``physics``: a control step of
    ``CONTROL_PERIOD`` unless ``environment_kwargs`` names another; ``physics_timestep``
    there (s) replaces the scene's (2 ms, docs/model.md C6) and must divide the control
    step."""
    time_limit = _time_limit(time_limit)
    environment_kwargs = dict(environment_kwargs or {})
    environment_kwargs.setdefault("control_timestep", CONTROL_PERIOD)
    timestep = environment_kwargs.pop("physics_timestep", None)
    if timestep is not None:
        physics.model.opt.timestep = check_physics_timestep(
            timestep, environment_kwargs["control_timestep"]
        )
    return control.Environment(physics, task, time_limit=time_limit, **environment_kwargs)


def seeded(random):
    """A RandomState from ``random``: None, a seed (an integer in [0, 2**32)) or a RandomState."""
    if random is None or isinstance(random, np.random.RandomState):
        return random if random is not None else np.random.RandomState()
    return np.random.RandomState(check_seed(random, "random"))


def advance(env, action) -> None:
    """``env.step(action)`` without its observation, reward and termination: the task's
    ``before_step``, the physics's sub-steps and ``after_step``, for a loop that measures the
    rover itself and ends by its own rules (the closed loop)."""
    physics, task = env.physics, env.task
    task.before_step(action, physics)
    physics.step(int(round(env.control_timestep() / physics.timestep())))
    task.after_step(physics)

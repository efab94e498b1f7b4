"""``follow_path``: follow a time-parameterized path with the tracking point."""

from __future__ import annotations

import math

import numpy as np
from dm_control.utils import rewards

from terramj.physics.soil import SoilMap
from terramj.planning.trajectory import Reference, arc_length
from terramj.tasks.common import RoverTask, environment, seeded
from terramj.tasks.scene import make_physics
from terramj.vehicle.rover import ROVER

__all__ = ["FollowPath", "follow_path", "default_reference_path"]

_FOLLOW_TIME_LIMIT = 40.0


def default_reference_path(random, start=(10.0, 52.5), length=50.0, points=26):
    """A seeded smooth path: y = y0 + A sin(2 pi (x - x0)/L), A in [2, 5] m, L in [20, 40] m."""
    amplitude = random.uniform(2.0, 5.0)
    wavelength = random.uniform(20.0, 40.0)
    x = np.linspace(start[0], start[0] + length, points)
    y = start[1] + amplitude * np.sin(2 * np.pi * (x - start[0]) / wavelength)
    return np.stack([x, y], axis=1)


class FollowPath(RoverTask):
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
        if np.any(np.linalg.norm(seg, axis=1) == 0.0):
            raise ValueError("path must not repeat a waypoint (zero-length segment)")
        self._schedule = Reference(self.path, arc_length(self.path) / self.speed)
        heading = math.atan2(seg[0, 1], seg[0, 0])
        # the rover starts with its tracking point on the path's first point
        start = self.path[0] - ROVER.tracking_offset * np.array(
            [math.cos(heading), math.sin(heading)]
        )
        super().__init__(SoilMap.of(soil), start, heading, random=random)

    @property
    def duration(self) -> float:
        return self._schedule.end_time

    def reference(self, t: float):
        """(point, velocity) of the reference at time t (s)."""
        return self._schedule.position(t), self._schedule.velocity(t)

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


def follow_path(
    time_limit=_FOLLOW_TIME_LIMIT,
    random=None,
    soil="seed_sand",
    path=None,
    speed=1.0,
    environment_kwargs=None,
    terrain=None,
):
    """Follow ``path`` (N x 2 waypoints; default: a seeded smooth path) at ``speed`` m/s
    (``terrain``: a ``terramj.physics.terrain.Heightfield``, default the flat field)."""
    random = seeded(random)
    if path is None:
        path = default_reference_path(random)
    task = FollowPath(path, speed=speed, soil=soil, random=random)
    physics = make_physics(path=task.path, terrain=terrain)
    return environment(physics, task, time_limit, environment_kwargs)

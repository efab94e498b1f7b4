"""``navigate_static`` and ``navigate_dynamic``: reach the goal among static (and moving)
obstacles and entrapment regions."""

from __future__ import annotations

import math

import numpy as np
from dm_control.utils import rewards

from terramj.physics.terrain import KINDS, resolve
from terramj.tasks.common import RoverTask, environment, seeded
from terramj.tasks.constants import GOAL_RADIUS, PLACEMENT_HORIZON
from terramj.tasks.scene import make_physics
from terramj.util.names import check_name
from terramj.util.seeds import terrain_seed
from terramj.world import obstacles as obstacles_lib

__all__ = ["Navigate", "navigate_static", "navigate_dynamic", "navigate_terrain"]

_NAVIGATE_TIME_LIMIT = 90.0


class Navigate(RoverTask):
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


def _navigate(
    time_limit,
    random,
    soil,
    max_obstacles,
    world,
    environment_kwargs,
    terrain=None,
    relief=1.0,
    resolution=0.1,
    **layout,
):
    """The navigate environment: ``world``, or one made by ``obstacles.make_world`` from
    ``layout`` (its layout, n_static, n_moving, n_entrapment, speed, entrapment_soil and
    placement_horizon) seeded from ``random``; on ``terrain``: a ``terrain.Ground``, or a
    procedural kind from ``seeds.terrain_seed`` (one rule: one seed gives one world and one
    terrain here and in the closed loop, which builds its scenario through this task)."""
    given = random
    random = seeded(random)
    procedural = isinstance(terrain, str) and terrain in KINDS
    seed = int(random.randint(2**31)) if world is None or procedural else None
    if world is None:
        horizon = layout.pop("placement_horizon", None)
        world = obstacles_lib.make_world(
            seed=seed,
            horizon=PLACEMENT_HORIZON if horizon is None else horizon,
            **layout,
        )
    elif not isinstance(world, obstacles_lib.World):
        raise ValueError(f"world must be a terramj.obstacles.World, got {type(world).__name__}")
    ground = resolve(terrain, terrain_seed(given, seed) if procedural else 0, relief, resolution)
    task = Navigate(world, soil=soil, max_obstacles=max_obstacles, random=random)
    return environment(make_physics(world, terrain=ground), task, time_limit, environment_kwargs)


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
    terrain=None,
    relief=1.0,
    resolution=0.1,
):
    """Start (5, 5) to goal (100, 100) among static obstacles and entrapment regions.

    ``world``: a ready :class:`terramj.obstacles.World` instead of a seeded layout;
    ``terrain``: a ``terramj.terrain.Ground`` (default the flat field), or "hills" or
    "craters" built from the seed (up to ``relief`` m, nodes every ``resolution`` m).
    """
    return _navigate(
        time_limit,
        random,
        soil,
        max_obstacles,
        world,
        environment_kwargs,
        terrain,
        relief,
        resolution,
        layout=layout,
        n_static=n_static,
        n_moving=0,
        n_entrapment=n_entrapment,
        speed=(0.0, 0.0),
        entrapment_soil=entrapment_soil,
    )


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
    terrain=None,
    relief=1.0,
):
    """``navigate_static`` plus moving obstacles (speeds in ``speed`` = (min, max) m/s).

    placement_horizon: s over which the moving obstacles keep clear of the start and goal
    (default PLACEMENT_HORIZON), a parameter of the world, never the episode's time limit:
    the same seed and layout give the same world whatever the time limit.
    """
    return _navigate(
        time_limit,
        random,
        soil,
        max_obstacles,
        world,
        environment_kwargs,
        terrain,
        relief,
        layout=layout,
        n_static=n_static,
        n_moving=n_moving,
        n_entrapment=n_entrapment,
        speed=speed,
        entrapment_soil=entrapment_soil,
        placement_horizon=placement_horizon,
    )


def navigate_terrain(
    time_limit=_NAVIGATE_TIME_LIMIT,
    random=None,
    soil="seed_sand",
    kind="hills",
    relief=1.0,
    resolution=0.1,
    layout="random",
    n_static=8,
    n_entrapment=3,
    entrapment_soil="snow",
    max_obstacles=None,
    world=None,
    environment_kwargs=None,
):
    """``navigate_static`` on seeded procedural terrain (``terrain.Heightfield.procedural``:
    ``kind`` "hills" or "craters", up to ``relief`` m, nodes every ``resolution`` m; flat
    around the start and the goal), its static obstacles standing on the ground."""
    check_name("kind", kind, KINDS)
    return navigate_static(
        time_limit,
        random,
        soil,
        layout,
        n_static,
        n_entrapment,
        entrapment_soil,
        max_obstacles,
        world,
        environment_kwargs,
        terrain=kind,
        relief=relief,
        resolution=resolution,
    )

"""``drive``: drive toward +x (a flat field, or a heightfield); reward = forward speed
toward +x."""

from __future__ import annotations

import numpy as np
from dm_control.utils import rewards

from terramj.physics.soil import SoilMap
from terramj.tasks.common import RoverTask, environment, seeded
from terramj.tasks.scene import make_physics

__all__ = ["Drive", "drive"]

_DRIVE_TIME_LIMIT = 20.0
_DRIVE_TARGET_SPEED = 2.0  # m/s


class Drive(RoverTask):
    """Drive toward +x on a flat field. Reward = forward speed toward +x, in [0, 1]."""

    def __init__(self, soil="seed_sand", random=None, start=(5.0, 52.5)):
        super().__init__(SoilMap.of(soil), start, 0.0, random=random)

    def get_observation(self, physics):
        return self.rover_observation(physics)

    def get_reward(self, physics):
        vx_world = float(physics.data.qvel[0])
        return rewards.tolerance(
            vx_world,
            bounds=(_DRIVE_TARGET_SPEED, np.inf),
            margin=_DRIVE_TARGET_SPEED,
            value_at_margin=0.0,
            sigmoid="linear",
        )


def drive(
    time_limit=_DRIVE_TIME_LIMIT,
    random=None,
    soil="seed_sand",
    environment_kwargs=None,
    terrain=None,
):
    """Drive toward +x (``soil``: preset name, Soil or SoilMap; ``terrain``: a
    ``terramj.physics.terrain.Heightfield``, default the flat field)."""
    return environment(
        make_physics(terrain=terrain),
        Drive(soil=soil, random=seeded(random)),
        time_limit,
        environment_kwargs,
    )

"""Rover domain: the terramj rover on deformable soil (dm_control suite conventions).

Conventions: world frame x east, y north, z up (right-handed); heading psi counter-clockwise
from +x; yaw rate r = dpsi/dt > 0 turning left. With this convention E16 reads
r = (v_xr - v_xl)/(2e): the right wheel faster turns the rover left.
Action: the two rear motor commands [left, right] in [-1, 1] (1 = 0.5 N m motor torque,
40 N m at the wheel through the 80:1 gear). Physics at 500 Hz, control at 50 Hz; the soil
forces are recomputed, and the moving obstacles moved, at every physics step
(:meth:`Physics.step`).

Tasks
  * ``drive``: flat field, no obstacles; reward = forward speed toward +x.
  * ``navigate_static``: start (5, 5) m, goal (100, 100) m, static obstacles and entrapment
    regions (patches of snow) from a seeded layout (``terramj.world.obstacles.make_world``).
  * ``navigate_dynamic``: the same plus moving obstacles: kinematic (mocap) bodies that
    follow the obstacle model, with real contacts against the rover (immovable by it).
  * ``navigate_terrain``: ``navigate_static`` on seeded procedural hills or craters (a
    ``terrain.Heightfield``, an hfield in the scene, the ground the wheels meet).
  * ``follow_path``: follow a time-parameterized reference path (default: a seeded smooth
    path); reward from the tracking error of the tracking point (d_o ahead of the C.G.).
"""

from __future__ import annotations

from dm_control.utils import containers

from terramj.tasks.constants import (
    GOAL_RADIUS,
    PLACEMENT_HORIZON,
    SPIN_JOINTS,
    WHEELS,
)
from terramj.tasks.drive import Drive, drive
from terramj.tasks.follow_path import FollowPath, default_reference_path, follow_path
from terramj.tasks.navigate import Navigate, navigate_dynamic, navigate_static, navigate_terrain
from terramj.tasks.physics import Physics, WheelState, resting_pose
from terramj.tasks.scene import build_model_xml, build_spec, make_physics
from terramj.vehicle.rover import CONTROL_PERIOD as CONTROL_TIMESTEP  # s, the agent's step

__all__ = [
    "SUITE",
    "Physics",
    "WheelState",
    "resting_pose",
    "build_model_xml",
    "build_spec",
    "make_physics",
    "Drive",
    "Navigate",
    "FollowPath",
    "default_reference_path",
    "WHEELS",
    "SPIN_JOINTS",
    "CONTROL_TIMESTEP",
    "GOAL_RADIUS",
    "PLACEMENT_HORIZON",
]

SUITE = containers.TaggedTasks()
for _factory in (drive, navigate_static, navigate_dynamic, navigate_terrain, follow_path):
    SUITE.add()(_factory)

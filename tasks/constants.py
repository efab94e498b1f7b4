"""Names and facts of the rover scene: one place for each (the MJCF and the Python side are
tied by tests/test_rover.py)."""

from terramj.physics.coupling import STATE_FIELDS
from terramj.vehicle.rover import CONTROL_PERIOD

#: The rover's root body, and the site of its tracking point (d_o ahead of the C.G.).
CHASSIS = "chassis"
TRACKING_SITE = "tracking_point"
#: Wheel bodies and their spin joints, in the order of every per-wheel array.
WHEELS = ("rear_left_wheel", "rear_right_wheel", "front_left_wheel", "front_right_wheel")
SPIN_JOINTS = ("rear_left_spin", "rear_right_spin", "front_left_spin", "front_right_spin")
#: Columns of the coupling's per-wheel state used by the tasks.
SINKAGE_COLUMN = STATE_FIELDS.index("sinkage")
SLIP_COLUMN = STATE_FIELDS.index("slip")
CONTROL_TIMESTEP = CONTROL_PERIOD  # s
GOAL_RADIUS = 1.5  # m
PLACEMENT_HORIZON = 120.0  # s, moving obstacles keep clear of start and goal this long
OBSTACLE_MASS = 500.0  # kg, moving obstacles
OBSTACLE_RGBA = (0.55, 0.27, 0.2, 1.0)
MOVING_RGBA = (0.8, 0.15, 0.15, 1.0)

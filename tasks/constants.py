"""Names and facts of the rover scene: one place for each (the MJCF and the Python side are
tied by tests/test_rover.py). Names and numbers only: it imports nothing."""

#: The rover's root body, and the site of its tracking point (d_o ahead of the C.G.).
CHASSIS = "chassis"
TRACKING_SITE = "tracking_point"
#: Wheel bodies and their spin joints, in the order of every per-wheel array.
WHEELS = ("rear_left_wheel", "rear_right_wheel", "front_left_wheel", "front_right_wheel")
SPIN_JOINTS = ("rear_left_spin", "rear_right_spin", "front_left_spin", "front_right_spin")
#: The front casters' steering joints, left then right, and the chassis's accelerometer.
STEER_JOINTS = ("front_left_steer", "front_right_steer")
IMU_SENSOR = "imu_accel"
GOAL_RADIUS = 1.5  # m
PLACEMENT_HORIZON = 120.0  # s, moving obstacles keep clear of start and goal this long
OBSTACLE_RGBA = (0.55, 0.27, 0.2, 1.0)
MOVING_RGBA = (0.8, 0.15, 0.15, 1.0)

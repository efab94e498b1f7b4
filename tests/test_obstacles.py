"""Obstacle model and its use by the tasks: motion, contacts, entrapment."""

import dataclasses
import math

import numpy as np
import pytest

from terramj import tasks
from terramj.vehicle.rover import ROVER
from terramj.world.obstacles import (
    FIELD,
    GOAL,
    START,
    EntrapmentRegion,
    Obstacle,
    World,
    make_world,
)


def test_constant_velocity_reflects_at_the_border():
    o = Obstacle((10.0, 50.0), 2.0, velocity=(-1.0, 0.0))
    # reaches x = r = 2 at t = 8, then comes back: x(12) = 2 + 4 = 6
    pos, vel = o.state(np.array([4.0, 8.0, 12.0]))
    np.testing.assert_allclose(pos[:, 0], [6.0, 2.0, 6.0])
    np.testing.assert_allclose(vel[:, 0], [-1.0, -1.0, 1.0])
    np.testing.assert_allclose(pos[:, 1], 50.0)
    # a long run stays inside the field with the footprint
    t = np.linspace(0, 1000, 20001)
    fast = Obstacle((30.0, 40.0), 1.5, velocity=(2.3, -1.7))
    p = fast.position(t)
    assert p.min() >= 1.5 - 1e-9 and p[:, 0].max() <= FIELD[0] - 1.5 + 1e-9
    # speed is conserved, and displacement is the integral of velocity (finite differences)
    _, v = fast.state(t)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), math.hypot(2.3, -1.7))
    inside = np.all(np.abs(np.diff(np.sign(v), axis=0)) == 0, axis=1)
    np.testing.assert_allclose(np.diff(p, axis=0)[inside], (v[:-1] * 0.05)[inside], atol=1e-9)


def test_waypoint_loop_closes():
    o = Obstacle((0, 0), 1.0, waypoints=[(10, 10), (20, 10), (20, 20)], speed=2.0)
    perimeter = 10 + 10 + math.hypot(10, 10)
    np.testing.assert_allclose(o.position(perimeter / 2.0), (10, 10), atol=1e-9)
    np.testing.assert_allclose(o.position(2.5), (15, 10))
    np.testing.assert_allclose(o.state(2.5)[1], (2.0, 0.0))


def test_world_states_match_each_obstacle_model():
    world = make_world(3, n_moving=4)
    for t in (0.0, 13.7, 250.0):
        pos, vel = world.obstacle_states(t)
        for i, o in enumerate(world.obstacles):
            p, v = o.state(t, world.bounds)
            np.testing.assert_allclose(pos[i], p, atol=1e-9)
            np.testing.assert_allclose(vel[i], v, atol=1e-12)


@pytest.mark.parametrize("layout", ["random", "reference", "corridor"])
def test_layouts_never_block_start_or_goal(layout):
    t = np.linspace(0, 90, 361)
    for seed in range(20):
        world = make_world(seed, layout=layout)
        assert len(world.static_obstacles) == 8 and len(world.moving_obstacles) == 3
        for point in (START, GOAL):
            for o in world.obstacles:
                d = np.linalg.norm(o.position(t, world.bounds) - point, axis=-1)
                assert d.min() >= o.radius + 4.0 - 1e-9
            for e in world.entrapments:
                assert math.dist(e.center, point) >= e.radius + 4.0
    if layout == "reference":
        world = make_world(0, layout="reference")
        near = [o for o in world.static_obstacles if max(o.center) <= 20.0]
        mid = [o for o in world.static_obstacles if 40.0 <= min(o.center) <= 62.0]
        assert len(near) >= 3 and len(mid) >= 3


def test_bad_obstacle_input():
    with pytest.raises(ValueError, match="radius"):
        Obstacle((1, 1), -1.0)
    with pytest.raises(ValueError, match="shape"):
        Obstacle((1, 1), 1.0, shape="pyramid")
    with pytest.raises(ValueError, match="center"):
        Obstacle((1, math.nan), 1.0)
    with pytest.raises(ValueError, match="layout"):
        make_world(layout="maze")
    with pytest.raises(ValueError, match="start"):
        World(start=(-1, 5))
    with pytest.raises(ValueError, match="snow|soil"):
        EntrapmentRegion((1, 1), 1.0, soil="lava")
    with pytest.raises(ValueError, match="world"):
        tasks.load("rover", "navigate_static", task_kwargs={"world": "big"})


def test_moving_obstacles_move_as_their_model_says():
    env = tasks.load("rover", "navigate_dynamic", task_kwargs={"random": 5})
    env.reset()
    physics = env.physics
    for _ in range(250):  # 5 s
        env.step([0.0, 0.0])
    pos, _ = physics.world.obstacle_states(physics.data.time)
    for i, o in enumerate(physics.world.obstacles):
        if not o.is_static:
            body = physics.named.data.xpos[f"obstacle_{i}_body"][:2]
            start = np.asarray(o.center)
            assert np.linalg.norm(body - start) > 1.0  # it moved ...
            np.testing.assert_allclose(body, pos[i], atol=0.05)  # ... as the model says


def _straight_world(**kwargs):
    return World(start=(5.0, 52.5), goal=(100.0, 52.5), **kwargs)


def test_driving_into_an_obstacle_registers_a_collision():
    world = _straight_world(obstacles=(Obstacle((9.5, 52.5), 1.0),))
    env = tasks.load("rover", "navigate_static", task_kwargs={"world": world, "random": 0})
    env.reset()
    physics = env.physics
    touched = False
    for _ in range(400):
        env.step([1.0, 1.0])
        touched |= physics.touching()
    assert touched and physics.collisions >= 1
    # the obstacle is solid: the front of the chassis (0.7 m ahead of the C.G.) stays out
    assert physics.chassis_position()[0] < 9.5 - 1.0 - 0.5
    free = tasks.load(
        "rover", "navigate_static", task_kwargs={"world": _straight_world(), "random": 0}
    )
    free.reset()
    for _ in range(400):
        free.step([1.0, 1.0])
    assert free.physics.collisions == 0 and free.physics.chassis_position()[0] > 9.5


def test_a_moving_obstacle_driven_into_registers_a_contact_and_a_collision():
    # a kinematic (mocap) obstacle meets the rover head on: 1 m/s against the rover's way
    coming = Obstacle((14.0, 52.5), 1.0, velocity=(-1.0, 0.0))
    env = tasks.load(
        "rover",
        "navigate_dynamic",
        task_kwargs={"world": _straight_world(obstacles=(coming,)), "random": 0},
    )
    env.reset()
    physics = env.physics
    touched, closest = False, np.inf
    for _ in range(400):  # 8 s: they meet after about 4 s
        env.step([1.0, 1.0])
        touched |= physics.touching()
        centre = coming.position(physics.data.time, physics.world.bounds)
        closest = min(closest, float(np.linalg.norm(physics.chassis_position()[:2] - centre)))
    assert touched and physics.collisions >= 1
    # solid: the chassis front (0.7 m ahead of the C.G.) never enters the 1 m footprint
    assert closest > 1.0 + 0.5
    # and it drove the rover back: past the meeting point the C.G. is behind where it was
    assert physics.chassis_position()[0] < 9.0


def test_entrapment_patch_bogs_the_rover_down():
    def drive(world):
        env = tasks.load("rover", "navigate_static", task_kwargs={"world": world, "random": 0})
        env.reset()
        sinkage, speed = [], []
        for _ in range(500):  # 10 s
            env.step([0.8, 0.8])
            sinkage.append(max(w.sinkage for w in env.physics.wheel_states()))
            speed.append(env.physics.body_velocity()[0])
        return np.array(sinkage), np.array(speed), env.physics.chassis_position()[0]

    patch = EntrapmentRegion((14.0, 52.5), 5.0, "snow")
    s_free, v_free, x_free = drive(_straight_world())
    s_bog, v_bog, x_bog = drive(_straight_world(entrapments=(patch,)))
    assert s_bog.max() > 3 * s_free.max()  # sinks much deeper in the snow
    assert v_bog[-50:].mean() < 0.5 * v_free[-50:].mean()  # and slows down
    assert x_bog < x_free - 2.0
    assert s_free.max() < 0.05 and s_bog.max() > 0.1 * ROVER.wheel_radius


@pytest.mark.parametrize("looping", [False, True])
def test_clearances_at_their_own_times_equal_one_call_each(looping):
    world = make_world(seed=3)
    if looping:  # a waypoint loop among the constant-velocity ones
        corners = ((40.0, 40.0), (60.0, 45.0), (50.0, 70.0))
        loop = Obstacle(corners[0], 1.0, waypoints=corners, speed=0.7)
        world = dataclasses.replace(world, obstacles=(*world.obstacles, loop))
    rng = np.random.default_rng(1)
    points, times = rng.uniform(0, 105, (300, 2)), rng.uniform(0, 100, 300)
    one_by_one = [float(world.clearance(p, t)) for p, t in zip(points, times)]
    np.testing.assert_array_equal(world.clearances(points, times), one_by_one)

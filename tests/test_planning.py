"""Path planning: cost closed forms, swarm rules, chaotic maps, collision-free plans."""

import math

import numpy as np
import pytest

from terramj.planning import PlanningError, PlanningProblem, plan, replan, swarm
from terramj.planning.chaos import MAPS, ChaoticSequence
from terramj.planning.visibility import shortest_path
from terramj.world.obstacles import EntrapmentRegion, Obstacle, make_world, surface_distance


def test_j1_of_a_straight_line_matches_closed_form():
    for speed, horizon in ((1.0, None), (6.6, 40.0)):
        problem = PlanningProblem((5, 5), (100, 100), (), speed=speed, horizon=horizon, w2=0.0)
        D = math.hypot(95, 95)
        out = problem.evaluate(np.array([[5, 5], [100, 100]]), goal_leg=False)[0]
        assert out[1] == pytest.approx(D**3 / (3 * speed), rel=1e-12)  # resting at the goal adds 0
        # stopping halfway: the rest of the horizon is spent D/2 from the goal
        half = problem.evaluate(np.array([[5, 5], [52.5, 52.5]]), goal_leg=False)[0]
        T = problem.horizon
        expected = (D**3 - (D / 2) ** 3) / (3 * speed) + (T - D / 2 / speed) * (D / 2) ** 2
        assert half[1] == pytest.approx(expected, rel=1e-12)


def test_j2_risk_integral_matches_closed_form_past_one_obstacle():
    """Straight line at distance y0 from a point-like obstacle: int exp(-k (x^2+y0^2)) dx/v."""
    kappa, y0, v = 0.5, 2.0, 2.0
    obstacle = Obstacle((50.0, 50.0 + y0), 1e-9)
    problem = PlanningProblem(
        (0.0, 50.0),
        (100.0, 50.0),
        (obstacle,),
        speed=v,
        kappa=kappa,
        ds=0.05,
        footprint=0.0,
        margin=0.0,
    )
    j2 = problem.evaluate(np.array([[0.0, 50.0], [100.0, 50.0]]), goal_leg=False)[0, 2]
    expected = math.sqrt(math.pi / kappa) * math.exp(-kappa * y0**2) / v
    assert j2 == pytest.approx(expected, rel=1e-4)


def test_moving_clearance_is_taken_where_an_accelerating_rover_arrives():
    """P1: a rover leaving at 0.5 m/s and reaching 2 m/s at 0.4 m/s^2 reaches arc length S at
    t(S) = (sqrt(v0^2 + 2 a S) - v0) / a (then at 2 m/s); the kernel's clearance to an
    obstacle crossing the path equals the clearance sampled at those times."""
    v0, a, v = 0.5, 0.4, 2.0
    # crossing the path at x = 30 m as the accelerating rover gets there (t = 16.4 s)
    crossing = Obstacle((30.0, 0.8), 1.0, velocity=(0.0, 3.0))
    problem = PlanningProblem(
        (0.0, 50.0),
        (100.0, 50.0),
        (crossing,),
        speed=v,
        ds=0.05,
        moving_dt=0.01,
        start_speed=v0,
        accel=a,
    )
    ramp = (v * v - v0 * v0) / (2 * a)
    for arc in (0.0, 2.0, ramp, 40.0):
        expected = (math.sqrt(v0**2 + 2 * a * min(arc, ramp)) - v0) / a + max(arc - ramp, 0.0) / v
        assert problem.arrival_time(arc) == pytest.approx(expected, rel=1e-12)
    x = np.linspace(0.0, 100.0, 20001)
    # the arrival times by quadrature of ds / v(s), v(s) = min(sqrt(v0^2 + 2 a s), v)
    speed = np.minimum(np.sqrt(v0**2 + 2 * a * x), v)
    t = np.concatenate([[0.0], np.cumsum(np.diff(x) / (0.5 * (speed[1:] + speed[:-1])))])
    gap = (
        surface_distance(
            [crossing], np.column_stack([x, np.full_like(x, 50.0)]), t, (105.0, 105.0)
        ).min()
        - problem.footprint
    )
    kernel = problem.evaluate(np.array([[0.0, 50.0], [100.0, 50.0]]), goal_leg=False)[0, 4]
    assert kernel == pytest.approx(gap, abs=0.03) and gap < 0.0  # it hits the rover
    at_speed = PlanningProblem(
        (0.0, 50.0), (100.0, 50.0), (crossing,), speed=v, ds=0.05, moving_dt=0.01
    )
    assert (
        at_speed.evaluate(np.array([[0.0, 50.0], [100.0, 50.0]]), goal_leg=False)[0, 4] > gap + 2.0
    )  # timed at 2 m/s: a miss
    with pytest.raises(ValueError, match="accel"):
        PlanningProblem((0.0, 50.0), (100.0, 50.0), start_speed=0.5)


def test_risk_field_is_the_integrand_of_the_kernels_j2():
    """The figures' risk field (PlanningProblem.risk, numpy) integrated in time along a
    straight path at 2 m/s equals the compiled kernel's J2, with a static obstacle, an
    entrapment region and a moving obstacle; the goal field is |X - X_g|^2."""
    v = 2.0
    obstacles = (
        Obstacle((30.0, 52.0), 1.5),
        EntrapmentRegion((60.0, 48.0), 3.0),
        Obstacle((45.0, 40.0), 1.0, velocity=(0.0, 0.5)),
    )
    problem = PlanningProblem(
        (0.0, 50.0),
        (100.0, 50.0),
        obstacles,
        speed=v,
        ds=0.05,
        moving_dt=0.01,
        footprint=0.0,
        margin=0.0,
    )
    j2 = problem.evaluate(np.array([[0.0, 50.0], [100.0, 50.0]]), goal_leg=False)[0, 2]
    s = np.arange(0.0, 100.0, 0.01) + 0.005
    pts = np.column_stack([s, np.full_like(s, 50.0)])
    times = s / v
    integrand = np.array([problem.risk(p, t) for p, t in zip(pts, times)])
    assert j2 == pytest.approx(np.sum(integrand) * 0.01 / v, rel=2e-3)
    assert problem.goal_cost([[3.0, 54.0]]) == pytest.approx([97.0**2 + 16.0])


def test_visibility_optimum_around_one_circle_matches_closed_form():
    rho, a = 10.0, 40.0  # start and goal at distance a on either side of a circle
    length, path = shortest_path((10.0, 50.0), (90.0, 50.0), [(50.0, 50.0)], [rho])
    expected = 2 * math.sqrt(a * a - rho * rho) + rho * (math.pi - 2 * math.acos(rho / a))
    assert length == pytest.approx(expected, rel=1e-3)
    assert path[0].tolist() == [10.0, 50.0] and path[-1].tolist() == [90.0, 50.0]


@pytest.mark.parametrize("name", list(MAPS))
def test_chaotic_maps_stay_inside_and_keep_moving(name):
    seq = ChaoticSequence(name, x0=0.37).take(20000)
    assert np.all((seq > 0) & (seq < 1))
    assert np.unique(np.round(seq, 9)).size > 1000  # not stuck on a fixed point or cycle
    assert np.all(np.abs(np.diff(seq)) > 0)
    assert seq.std() > 0.1


def test_bad_planner_input():
    with pytest.raises(ValueError, match="method"):
        plan((5, 5), (100, 100), [], method="gradient")
    with pytest.raises(ValueError, match="chaotic map"):
        ChaoticSequence("lorenz")
    with pytest.raises(ValueError, match="start"):
        plan((-5, 5), (100, 100), [])
    with pytest.raises(ValueError, match="obstacles"):
        plan((5, 5), (100, 100), ["rock"])


def _check_clear(result, world, required):
    """Independent check along the time-parameterized path, moving obstacles included."""
    t = np.linspace(result.times[0], result.times[-1], 4000)
    points = result.position(t)
    for o in world.obstacles:
        d = np.linalg.norm(points - o.position(t, world.bounds), axis=1) - o.radius
        assert d.min() >= required - 0.05
    for e in world.entrapments:
        assert (np.linalg.norm(points - e.center, axis=1) - e.radius).min() >= required - 0.05
    assert np.all(points >= 0) and np.all(points <= np.asarray(world.bounds))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("n_moving", [0, 3])
def test_plans_are_collision_free_and_within_bounds(seed, n_moving):
    world = make_world(seed, layout="reference" if seed % 2 == 0 else "random", n_moving=n_moving)
    result = plan(
        world.start,
        world.goal,
        list(world.obstacles) + list(world.entrapments),
        world.bounds,
        seed=seed,
        speed=6.6,
    )
    assert result.feasible
    np.testing.assert_allclose(result.waypoints[0], world.start)
    np.testing.assert_allclose(result.waypoints[-1], world.goal)
    assert np.all(np.diff(result.times) > 0)
    _check_clear(result, world, required=0.9 + 0.5)
    assert result.history.shape[1] == 3 and result.history.shape[0] <= result.iterations
    # Fig. 8 data: the best path's end converges toward the goal (a corridor swarm's starts
    # on it, and stays within the planner's 0.5 m snap)
    gap = np.linalg.norm(result.history[:, 1:] - np.asarray(world.goal), axis=1)
    assert gap[-1] < 0.03 * math.dist(world.start, world.goal)
    assert gap[-1] <= gap[0] or gap[-1] <= 0.5


def test_same_seed_same_path():
    world = make_world(7, n_moving=2)
    obstacles = list(world.obstacles) + list(world.entrapments)
    a = plan(world.start, world.goal, obstacles, world.bounds, seed=3)
    b = plan(world.start, world.goal, obstacles, world.bounds, seed=3)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    c = plan(world.start, world.goal, obstacles, world.bounds, seed=4)
    assert not np.array_equal(a.waypoints, c.waypoints)


def test_capso_beats_random_search_at_equal_budget():
    world = make_world(11, layout="reference", n_moving=0)
    obstacles = list(world.obstacles) + list(world.entrapments)
    result = plan(world.start, world.goal, obstacles, world.bounds, seed=0, restarts=1)
    problem = PlanningProblem(world.start, world.goal, tuple(obstacles), world.bounds)
    rng = np.random.default_rng(0)
    lo, hi = np.zeros(8), np.tile(problem.bounds, 4)
    best = min(
        problem.cost(rng.uniform(lo, hi, (1000, 8))).min()
        for _ in range(result.evaluations // 1000 + 1)
    )
    assert result.cost < best


def test_capso_near_the_visibility_optimum_on_a_static_field():
    world = make_world(2, layout="reference", n_moving=0)
    obstacles = list(world.obstacles) + list(world.entrapments)
    result = plan(world.start, world.goal, obstacles, world.bounds, seed=0, speed=6.6)
    optimum, _ = shortest_path(
        world.start,
        world.goal,
        [o.center for o in obstacles],
        [o.radius for o in obstacles],
        clearance=1.4,
    )
    assert optimum <= result.length <= 1.05 * optimum


def test_swarm_rules_minimize_a_convex_bowl():
    def bowl(x):
        return np.sum((x - 0.3) ** 2, axis=1)

    for rule in swarm.RULES:
        r = swarm.minimize(
            bowl, np.full(4, -1.0), np.full(4, 1.0), rule=rule, seed=1, iterations=300
        )
        assert r.cost < 1e-3, rule
        assert np.all(np.diff(r.history_cost) <= 0)


def test_no_path_is_reported_clearly():
    wall = [Obstacle((x, 52.5), 4.0) for x in np.arange(2.0, 105.0, 6.0)]
    with pytest.raises(PlanningError, match="no collision-free path") as info:
        plan((5, 5), (100, 100), wall, iterations=60, restarts=1)
    assert info.value.best is not None and not info.value.best.feasible


def test_replan_from_midway_avoids_a_new_obstacle():
    world = make_world(4, n_moving=0)
    obstacles = list(world.obstacles) + list(world.entrapments)
    first = plan(world.start, world.goal, obstacles, world.bounds, seed=0)
    t_mid = 0.5 * first.times[-1]
    here = first.position(t_mid)
    ahead = first.position(t_mid + 10.0)
    intruder = Obstacle(tuple(ahead), 2.0)
    again = replan(first, here, t_mid, obstacles + [intruder], bounds=world.bounds, seed=1)
    np.testing.assert_allclose(again.waypoints[0], here)
    assert again.times[0] == pytest.approx(t_mid)
    t = np.linspace(again.times[0], again.times[-1], 3000)
    assert (np.linalg.norm(again.position(t) - ahead, axis=1) - 2.0).min() >= 1.4 - 0.05


def test_entrapment_regions_are_avoided():
    region = EntrapmentRegion((52.5, 52.5), 8.0)
    result = plan((5, 5), (100, 100), [region], seed=0)
    t = np.linspace(0, result.times[-1], 2000)
    assert (np.linalg.norm(result.position(t) - region.center, axis=1) - 8.0).min() >= 1.35


@pytest.mark.slow
def test_every_reference_seed_plans_a_path_that_keeps_clear_of_moving_obstacles():
    """Seeds 0-9 of the reference layout (the compare seeds): the first plan exists and,
    checked independently along its timed path every 0.1 m, keeps the footprint plus margin
    from every obstacle, moving ones where they are when the rover passes. (Seed 9 needs
    the stage-2 fallback: its first detour attempts around a moving obstacle fail.)"""
    from terramj import tasks as suite
    from terramj.planning.planner import _resample

    for seed in range(10):
        env = suite.load(
            "rover", "navigate_dynamic", task_kwargs=dict(random=seed, layout="reference")
        )
        env.reset()
        world = env.physics.world
        result = plan(
            world.start,
            world.goal,
            list(world.obstacles) + list(world.entrapments),
            world.bounds,
            seed=seed,
            speed=2.0,
        )
        n = int(result.length / 0.1) + 2
        points = _resample(result.waypoints, n)
        times = result.times[0] + np.linspace(0.0, result.length, n) / 2.0
        d = surface_distance(list(world.obstacles), points, times, world.bounds)
        for region in world.entrapments:  # soft patches: kept clear of as obstacles
            d = np.minimum(d, np.linalg.norm(points - region.center, axis=1) - region.radius)
        assert d.min() >= 0.9 + 0.5 - 0.05, seed


@pytest.mark.parametrize("seed", [3, 15, 16])
def test_capso_is_within_3pct_of_the_optimum_among_16_obstacles(seed):
    """Random fields with 16 static obstacles (the worst three of seeds 0-19 as measured):
    CAPSO's path keeps the clearance and is within 3 % of the clearance-aware shortest path
    (the visibility graph's)."""
    from terramj.planning import plan
    from terramj.planning.cost import PlanningProblem
    from terramj.planning.visibility import shortest_path
    from terramj.world.obstacles import make_world

    world = make_world(seed, layout="random", n_static=16, n_moving=0)
    obstacles = list(world.obstacles) + list(world.entrapments)
    problem = PlanningProblem(world.start, world.goal, tuple(obstacles), world.bounds, speed=6.6)
    optimum, _ = shortest_path(
        problem.start,
        problem.goal,
        problem.static_centers,
        problem.static_radii,
        problem.required_clearance,
        problem.bounds,
    )
    result = plan(world.start, world.goal, obstacles, world.bounds, seed=seed, speed=6.6)
    assert result.feasible and result.min_clearance >= problem.margin - 1e-9
    assert result.length <= 1.03 * optimum

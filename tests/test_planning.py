"""Path planning: cost closed forms, swarm rules, chaotic maps, collision-free plans."""

import math

import numpy as np
import pytest

from terramj.planning import PlanningError, PlanningProblem, plan, replan, swarm, trajectory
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


#: The worst three fields of each kind of plan-bench's seeds 0-19 (16 static obstacles), as
#: measured by `terramj plan-bench --layout random|corridor --obstacles 16` (docs/planning.md).
WORST_FIELDS = [
    ("random", 0, 16),
    ("random", 0, 3),
    ("random", 0, 15),
    ("random", 3, 16),
    ("corridor", 0, 14),
    ("corridor", 0, 16),
    ("corridor", 0, 0),
    ("corridor", 3, 14),
    ("corridor", 3, 8),
    ("corridor", 3, 10),
]


@pytest.mark.parametrize("layout,n_moving,seed", WORST_FIELDS)
def test_capso_is_within_3pct_of_the_optimum_among_16_obstacles(layout, n_moving, seed):
    """Fields with 16 static obstacles, random or a cluttered corridor (the worst three of
    seeds 0-19 as measured): CAPSO's path keeps the clearance, from moving obstacles too,
    and is within 3 % of the clearance-aware shortest path among the static ones (the
    64-gon visibility graph's; with moving obstacles a lower bound)."""
    world = make_world(seed, layout=layout, n_static=16, n_moving=n_moving)
    obstacles = world.planning_obstacles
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
    if n_moving:
        _check_clear(result, world, required=0.9 + 0.5)
    assert result.length <= 1.03 * optimum


def test_a_wall_with_one_gap_is_crossed_through_the_gap():
    """A wall of touching circles across the field (y 0 to 108), with one gap 22 m off the line
    (wide enough for the clearance): the path crosses the wall's line inside the gap, and
    as short as the graph's optimum within 3 %."""
    radius, step = 3.0, 6.0
    ys = [y for y in np.arange(3.0, 106.0, step) if not 68.0 < y < 80.0]  # the gap: y 66-78
    wall = [Obstacle((52.0, float(y)), radius) for y in ys]
    start, goal = (5.0, 50.0), (100.0, 50.0)
    problem = PlanningProblem(start, goal, tuple(wall), speed=6.6)
    optimum, _ = shortest_path(
        start, goal, problem.static_centers, problem.static_radii, problem.required_clearance
    )
    result = plan(start, goal, wall, seed=0, speed=6.6)
    assert result.feasible
    path = result.waypoints
    k = int(np.nonzero(np.diff(np.sign(path[:, 0] - 52.0)))[0][0])  # the segment across x = 52
    a, b = path[k], path[k + 1]
    y = a[1] + (52.0 - a[0]) * (b[1] - a[1]) / (b[0] - a[0])
    gap_lo, gap_hi = max(y for y in ys if y < 74) + radius, min(y for y in ys if y > 74) - radius
    assert gap_lo + problem.required_clearance <= y <= gap_hi - problem.required_clearance
    assert result.length <= 1.03 * optimum


def test_corridors_around_one_circle_are_its_two_sides():
    """One circle on the straight line: exactly two homotopy classes (above, below), each
    as long as the closed-form detour within the 16-gon's 2 %; a loop of the two encloses
    the circle."""
    from terramj.planning.corridors import SLACK, corridors, encloses

    problem = PlanningProblem((10.0, 50.0), (90.0, 50.0), (Obstacle((50.0, 50.0), 8.6),))
    found = corridors(problem, count=3)
    assert len(found) == 2
    rho, a = 8.6 + problem.required_clearance + SLACK, 40.0
    expected = 2 * math.sqrt(a * a - rho * rho) + rho * (math.pi - 2 * math.acos(rho / a))
    for path in found:
        length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
        assert expected <= length <= 1.02 * expected
    sides = sorted(np.sign(path[1:-1, 1] - 50.0).mean() for path in found)
    assert sides == [-1.0, 1.0]
    assert encloses(np.vstack([found[0], found[1][::-1]]), [(50.0, 50.0)]).all()


def test_encloses_and_string_pulling_match_closed_forms():
    from terramj.planning.corridors import encloses, pull_string

    square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
    inside = encloses(square, [(1.0, 1.0), (3.0, 1.0), (1.0, -0.5), (1.9, 0.1)])
    assert inside.tolist() == [True, False, False, True]
    line = np.column_stack([np.linspace(0.0, 10.0, 11), np.zeros(11)])
    assert pull_string(line, np.zeros((0, 2)), np.zeros(0)).tolist() == [[0.0, 0.0], [10.0, 0.0]]
    # a circle at (5, 0) keeps the bend that clears it
    bent = np.array([[0.0, 0.0], [5.0, 3.0], [10.0, 0.0]])
    assert len(pull_string(bent, np.array([[5.0, 0.0]]), np.array([2.0]))) == 3


def test_corridor_layout_blocks_the_straight_line():
    """The corridor layout: radii 4-10 m, at least 6 of 16 centres within 4 m of the
    straight line (as many as it holds), start and goal clear; the line meets obstacles."""
    from terramj.world.obstacles import CORRIDOR_RADII, CORRIDOR_WIDTH

    for seed in range(10):
        world = make_world(seed, layout="corridor", n_static=16, n_moving=0)
        a, b = np.asarray(world.start), np.asarray(world.goal)
        u = (b - a) / np.linalg.norm(b - a)
        centers = np.array([o.center for o in world.obstacles])
        radii = np.array([o.radius for o in world.obstacles])
        off = np.abs((centers - a) @ np.array([-u[1], u[0]]))
        assert CORRIDOR_RADII[0] <= radii.min() and radii.max() <= CORRIDOR_RADII[1]
        assert 6 <= np.sum(off <= CORRIDOR_WIDTH + 1e-9)
        assert np.sum(off < radii) >= 6  # the straight line crosses them
        for p in (a, b):
            assert np.all(np.linalg.norm(centers - p, axis=1) - radii >= 4.0 - 1e-9)


def test_the_pyswarms_baseline_leaves_no_log_file_and_the_root_logger_alone(tmp_path):
    """plan-bench's pyswarms baseline (from the corridor swarm's initialization), in a fresh
    process: pyswarms' reporter would write report.log into the working folder and give the
    root logger a handler; neither happens, and the path starts and ends where asked."""
    import subprocess
    import sys

    pytest.importorskip("pyswarms")
    script = (
        "import logging\n"
        "from terramj.planning.bench import _pyswarms\n"
        "from terramj.planning.cost import PlanningProblem\n"
        "from terramj.world.obstacles import Obstacle\n"
        "p = PlanningProblem((10.0, 50.0), (90.0, 50.0), (Obstacle((50.0, 50.0), 8.0),))\n"
        "path = _pyswarms(p, 400, 20, 3, seed=0, corridor=True)\n"
        "print(len(logging.getLogger().handlers), path[0].tolist(), path[-1].tolist())\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split("\n")[0] == "0 [10.0, 50.0] [90.0, 50.0]"
    assert not (tmp_path / "report.log").exists()


def test_bad_search_options_name_the_option():
    world = make_world(0, layout="reference", n_moving=0)
    for options, name in (
        ({"detour": "best"}, "detour"),
        ({"restarts": 0, "corridors": 0}, "restarts"),
        ({"corridors": -1}, "corridors"),
        ({"max_restarts": 1.5}, "max_restarts"),
    ):
        with pytest.raises(ValueError, match=name):
            plan(world.start, world.goal, world.planning_obstacles, world.bounds, **options)


def test_the_closed_loop_checks_its_plan_options():
    from terramj.experiment import ExperimentConfig
    from terramj.experiment.config import LOOP_PLAN_OPTIONS

    assert ExperimentConfig().plan_options == LOOP_PLAN_OPTIONS
    with pytest.raises(ValueError, match="plan_options: unknown option.*bogus"):
        ExperimentConfig(plan_options={"bogus": 1})


def test_contour_errors_of_many_points_equal_one_call_each():
    rng = np.random.default_rng(1)
    path = np.cumsum(rng.normal(size=(300, 2)), axis=0)
    points = rng.uniform(-20, 20, (400, 2))
    nears = rng.integers(0, len(path) + 1, len(points))  # the windows cut at both ends too
    one_by_one = [trajectory.contour_error(p, path, n) for p, n in zip(points, nears)]
    np.testing.assert_array_equal(trajectory.contour_errors(points, path, nears), one_by_one)
    # a point on a segment is 0 away from the path; one 1 m off its middle, 1 m
    line = np.array([[0.0, 0.0], [10.0, 0.0]])
    np.testing.assert_allclose(
        trajectory.contour_errors([[3.0, 0.0], [5.0, 1.0]], line, [0, 1]), [0.0, 1.0]
    )

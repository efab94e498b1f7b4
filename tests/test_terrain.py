"""The heightfield (docs/model.md G1-G2): planes exactly, bilinear cells, round trips, seeded
procedural terrain, clear errors."""

import math

import mujoco
import numpy as np
import pytest

from terramj.physics import stepping
from terramj.physics.terrain import Heightfield
from terramj.physics.terrain import Plane as Terrain


@pytest.mark.parametrize("slope,heading", [(0.0, 0.0), (10.0, 30.0), (25.0, -120.0)])
def test_a_plane_is_the_coupling_plane_everywhere(slope, heading):
    """Heights and normals of Heightfield.plane against the closed form of the plane the
    coupling kernel takes (z = z0 + gx x + gy y), inside the grid and beyond it."""
    hf = Heightfield.plane(
        size=(20.0, 10.0), slope_deg=slope, uphill_heading_deg=heading, resolution=0.5
    )
    g = math.tan(math.radians(slope))
    gx, gy = g * math.cos(math.radians(heading)), g * math.sin(math.radians(heading))
    plane = Terrain(0.0, gx, gy)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-2, 22, 200), rng.uniform(-2, 12, 200)
    ground = hf.ground(x, y)
    assert np.allclose(ground[:, 0], plane.z0 + plane.gx * x + plane.gy * y, atol=1e-12)
    n = np.array([-gx, -gy, 1.0]) / math.sqrt(gx * gx + gy * gy + 1.0)
    assert np.allclose(ground[:, 1:], n, atol=1e-12)
    assert np.allclose(hf.slope_deg(x, y), slope, atol=1e-6)


def test_a_cell_is_bilinear_and_its_normal_is_the_gradients():
    """One cell with corner heights 0, 1, 2, 5: the closed form at its centre, and the normal
    against a central finite difference of the height."""
    hf = Heightfield.from_array([[0.0, 1.0], [2.0, 5.0]], size=(2.0, 4.0))
    assert hf.height(1.0, 2.0) == pytest.approx((0 + 1 + 2 + 5) / 4)
    assert hf.height(2.0, 4.0) == pytest.approx(5.0) and hf.height(0.0, 4.0) == pytest.approx(2.0)
    x, y, e = 0.7, 1.3, 1e-6
    zx = (hf.height(x + e, y) - hf.height(x - e, y)) / (2 * e)
    zy = (hf.height(x, y + e) - hf.height(x, y - e)) / (2 * e)
    n = np.array([-zx, -zy, 1.0]) / math.sqrt(zx * zx + zy * zy + 1.0)
    assert np.allclose(hf.normal(x, y), n, atol=1e-8)


def test_an_array_round_trips_at_the_nodes():
    rng = np.random.default_rng(1)
    heights = rng.normal(0.0, 0.3, (31, 41))
    hf = Heightfield.from_array(heights, size=(40.0, 30.0))
    assert hf.spacing == (1.0, 1.0) and hf.shape == (31, 41)
    assert np.array_equal(Heightfield.from_array(hf.heights, hf.size).heights, heights)
    rows, cols = np.meshgrid(np.arange(31), np.arange(41), indexing="ij")
    assert np.allclose(hf.height(cols * 1.0, rows * 1.0), heights, atol=1e-12)
    heights[0, 0] = 99.0  # the heightfield keeps its own copy
    assert hf.heights[0, 0] != 99.0


def test_the_hfield_elevation_is_the_grid():
    """MuJoCo's elevation from hfield(): z_offset + data * z_top, node for node, and MuJoCo
    compiles the hfield (its size and data as built)."""
    hf = Heightfield.procedural(3, "craters", size=(30.0, 20.0), resolution=0.5)
    data, size, offset = hf.hfield()
    assert np.allclose(offset + data * size[2], hf.heights, atol=1e-9)
    ny, nx = data.shape
    spec = mujoco.MjSpec()
    field = spec.add_hfield(name="terrain", size=list(size), nrow=ny, ncol=nx)
    field.userdata = data.ravel().tolist()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="terrain")
    model = spec.compile()
    assert model.hfield_nrow[0] == ny and model.hfield_ncol[0] == nx
    assert np.allclose(model.hfield_data.reshape(ny, nx), data, atol=1e-6)


@pytest.mark.parametrize("kind", ["hills", "craters"])
def test_procedural_terrain_is_seeded_and_flat_at_the_start_and_goal(kind):
    a = Heightfield.procedural(7, kind, resolution=0.5)
    assert np.array_equal(a.heights, Heightfield.procedural(7, kind, resolution=0.5).heights)
    assert not np.array_equal(a.heights, Heightfield.procedural(8, kind, resolution=0.5).heights)
    assert np.ptp(a.heights) > 0.3  # there is relief
    for x, y in ((5.0, 5.0), (100.0, 100.0)):
        ring = np.linspace(0, 2 * np.pi, 16)
        # within 3 m every node of the cells is within 4 m of the centre: exactly flat
        assert np.all(a.height(x + 3.0 * np.cos(ring), y + 3.0 * np.sin(ring)) == 0.0)


@pytest.mark.parametrize(
    "build,field",
    [
        (lambda: Heightfield.from_array([[0.0, 1.0]], (1.0, 1.0)), "heights"),
        (lambda: Heightfield.from_array([[0.0, np.nan], [0.0, 0.0]], (1.0, 1.0)), "heights"),
        (lambda: Heightfield.from_array(np.zeros((3, 3)), (0.0, 1.0)), "size"),
        (lambda: Heightfield.plane(slope_deg=95.0), "slope_deg"),
        (lambda: Heightfield.plane(resolution=0.0), "resolution"),
        (lambda: Heightfield.procedural(0, "dunes"), "kind"),
        (lambda: Heightfield.procedural(-1), "seed"),
    ],
)
def test_bad_input_names_the_field(build, field):
    with pytest.raises(ValueError, match=field):
        build()


def _drive(terrain, steps, action=(0.7, 0.6)):
    from terramj import tasks

    kwargs = {"random": 0, "time_limit": 100.0}
    if terrain is not None:
        kwargs["terrain"] = terrain
    env = tasks.load("rover", "drive", task_kwargs=kwargs)
    env.reset()
    states = []
    for _ in range(steps):
        env.step(list(action))
        states.append([w[1:] for w in env.physics.wheel_states()])
    return np.array(states), env


def test_a_flat_heightfield_gives_the_planes_wheel_forces():
    """3 s of the same commands on the flat plane and on a flat, rigid 1051 x 1051 heightfield:
    every wheel's forces agree within 0.1 % of the largest."""
    plane, _ = _drive(None, 150)
    field, env = _drive(Heightfield.plane(deformable=False), 150)
    assert env.physics.terrain.shape == (1051, 1051)  # the wheels meet the full grid
    forces = slice(3, 7)  # fx, fy, fz, torque
    scale = np.abs(plane[:, :, forces]).max()
    assert np.abs(field[:, :, forces] - plane[:, :, forces]).max() < 1e-3 * scale


def test_the_scenes_hfield_is_the_ground_the_coupling_reads():
    """A ray cast down onto MuJoCo's hfield at its nodes (every 10th of the 0.1 m grid: the
    scene draws a 106 x 106 hfield) and on its edges at a coarse resolution (where its
    triangles and G1's bilinear cells coincide) hits the height the coupling reads."""
    from terramj import tasks

    for resolution, stride, shift in ((0.1, 10, 0.0), (1.0, 1, 0.2)):
        env = tasks.load(
            "rover",
            "navigate_terrain",
            task_kwargs={"random": 5, "resolution": resolution, "kind": "craters"},
        )
        env.reset()
        physics = env.physics
        model, data = physics.model.ptr, physics.data.ptr
        assert model.hfield_nrow[0] == 106 and physics.terrain.render_stride() == (stride, stride)
        ground = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
        rng = np.random.default_rng(0)
        step = resolution * stride
        for a, b in zip(rng.integers(20, 100, 60), rng.integers(20, 100, 60)):
            x, y = step * a + shift * step, step * b
            top = 10.0
            dist = mujoco.mj_rayHfield(
                model, data, ground, np.array([x, y, top]), np.array([0.0, 0.0, -1.0])
            )
            assert top - dist == pytest.approx(physics.ground_height(x, y), abs=2e-4)


def test_obstacles_stand_on_the_terrain():
    from terramj import tasks

    env = tasks.load("rover", "navigate_terrain", task_kwargs={"random": 2, "resolution": 0.5})
    env.reset()
    physics = env.physics
    world = physics.world
    model = physics.model.ptr
    for k, o in enumerate(world.obstacles):
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle_{k}")
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]  # in the geom frame
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        corners = (centre + signs * half) @ physics.data.geom_xmat[g].reshape(3, 3).T
        bottom = physics.data.geom_xpos[g, 2] + corners[:, 2].min()
        assert bottom == pytest.approx(physics.ground_height(*o.center), abs=1e-6)


@pytest.mark.slow
def test_the_rover_climbs_below_the_envelopes_slope_and_stalls_above_it():
    """Full throttle up a plane on seed_sand: 1 degree below the envelope's steepest
    climbable slope (4.3 degrees) it keeps moving up; 1 degree above it stalls, wheels
    spinning (docs/model.md M1-M4 against the simulation)."""
    from terramj.vehicle.mobility import envelope

    limit = envelope("seed_sand", speed=2.0).max_slope_deg
    for slope, climbs in ((limit - 1.0, True), (limit + 1.0, False)):
        hf = Heightfield.plane(slope_deg=slope, resolution=0.5)
        states, env = _drive(hf, 750, action=(1.0, 1.0))
        speed = env.physics.body_velocity()[0]
        if climbs:
            assert speed > 0.5, (slope, speed)
        else:
            assert abs(speed) < 0.05 and states[-1, 0, 1] > 0.9, (slope, speed)  # slip ~ 1


@pytest.mark.parametrize("slope", [3.0, 6.0])
def test_traversability_of_a_plane_is_its_closed_form(slope):
    """P6 on a uniform slope on seed_sand: below the envelope's climb limit every cell's
    risk is (theta / theta_max)^2 and none is no-go; above it every cell is no-go."""
    from terramj.planning.traversability import traversability
    from terramj.vehicle.mobility import envelope

    limit = envelope("seed_sand", speed=2.0).max_slope_deg
    tr = traversability(Heightfield.plane(slope_deg=slope, resolution=0.5), "seed_sand")
    assert np.allclose(tr.slope_deg, slope, atol=1e-6)
    if slope < limit:
        assert not tr.nogo.any()
        assert np.allclose(tr.risk, (slope / limit) ** 2)
    else:
        assert tr.nogo.all() and np.all(tr.risk == 1.0)


def _ridge_with_a_gap():
    """A 3 m ridge (up to 40 degrees) across the start-goal diagonal, flattened around
    (70, 35)."""
    x = np.linspace(0.0, 105.0, 526)
    X, Y = np.meshgrid(x, x)
    d = (X + Y - 105.0) / math.sqrt(2.0)
    gap = np.exp(-((X - 70.0) ** 2 + (Y - 35.0) ** 2) / (2 * 15.0**2))
    return Heightfield.from_array(3.0 * np.exp(-((d / 3.0) ** 2)) * (1.0 - gap), (105.0, 105.0))


def test_plans_go_around_no_go_terrain_and_never_cross_it():
    from terramj.planning import plan
    from terramj.planning.traversability import traversability

    tr = traversability(_ridge_with_a_gap(), "seed_sand")
    assert tr.nogo.sum() > 1000  # the ridge's walls
    result = plan((5, 5), (100, 100), [], (105, 105), seed=0, speed=2.0, terrain=tr)
    assert result.feasible
    pts = result.waypoints
    dense = np.concatenate(
        [a + (b - a) * np.linspace(0, 1, 400)[:, None] for a, b in zip(pts[:-1], pts[1:])]
    )
    j, i = tr.at(dense[:, 0], dense[:, 1])
    assert not tr.nogo[j, i].any()
    # it crosses the diagonal in the gap
    k = int(np.argmin(np.abs(dense[:, 0] + dense[:, 1] - 105.0)))
    assert np.hypot(dense[k, 0] - 70.0, dense[k, 1] - 35.0) < 10.0
    # and the problem's risk field (Fig. 5) carries the terrain's risk: 1 on the ridge
    from terramj.planning.cost import PlanningProblem

    problem = PlanningProblem((5, 5), (100, 100), speed=2.0, terrain=tr)
    assert problem.risk(np.array([[50.0, 55.0], [10.0, 10.0]])) == pytest.approx([1.0, 0.0])


def test_flat_terrain_leaves_the_plan_unchanged():
    from terramj.planning import plan
    from terramj.world.obstacles import make_world

    world = make_world(0, layout="reference")
    obstacles = list(world.obstacles) + list(world.entrapments)
    bare = plan(world.start, world.goal, obstacles, world.bounds, seed=0, speed=2.0)
    flat = plan(
        world.start,
        world.goal,
        obstacles,
        world.bounds,
        seed=0,
        speed=2.0,
        terrain=Heightfield.plane(resolution=1.0),
    )
    assert np.array_equal(bare.waypoints, flat.waypoints)


def test_experiment_terrain_is_checked_by_name():
    from terramj.experiment import ExperimentConfig

    with pytest.raises(ValueError, match="terrain"):
        ExperimentConfig(terrain="dunes")
    with pytest.raises(ValueError, match="relief"):
        ExperimentConfig(terrain="hills", relief=-1.0)


@pytest.mark.slow
def test_the_closed_loop_crosses_procedural_hills():
    """Seed 0 on 1 m hills: planned around the slopes beyond the climb limit, followed to
    the goal without a collision, the plan longer than on the flat field."""
    from terramj.experiment import run_experiment

    hills = run_experiment(seed=0, terrain="hills").metrics
    assert hills["reached_goal"] and hills["collisions"] == 0
    assert hills["contour_rms_m"] < 0.1
    assert hills["planned_length_m"] > 136.4  # the flat field's plan (README)


def _bin_passes(passes=2, speed=0.5, slip=0.1):
    """The single-wheel soil bin (the rover's rear wheel, 220.7 N, seed_sand) driven over a
    deformable flat heightfield (0.02 m nodes) ``passes`` times along y = 1 m from x = 0;
    per pass the wheel's mean sinkage over x in (0.6, 1.4) m and the surface after it."""
    from terramj.assets import ASSETS_DIR
    from terramj.physics.coupling import SoilCoupling, SoilMap
    from terramj.physics.soil import PRESETS
    from terramj.physics.terramechanics import Wheel

    soil, wheel = PRESETS["seed_sand"], Wheel(0.25, 0.15)
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "soil_bin.xml"))
    model.body("carriage").pos[1] = 1.0
    data = mujoco.MjData(model)
    coupling = SoilCoupling(
        model,
        ["wheel"],
        wheel,
        SoilMap(soil),
        terrain=Heightfield.plane((6.0, 2.0), resolution=0.02),
    )
    out = []
    for _ in range(passes):
        mujoco.mj_resetData(model, data)  # the carriage back at x = 0; the soil keeps its ruts
        data.ctrl[:] = [speed, speed / (wheel.radius * (1 - slip))]
        data.qvel[:] = [speed, 0.0, data.ctrl[1]]
        coupling.memory[:] = 0.0
        mujoco.mj_forward(model, data)
        sinkage = []
        for _ in range(200):
            stepping.step(model, data, coupling, 20)
            if 0.6 < data.qpos[0] < 1.4:
                sinkage.append(coupling.state[0, 0])
        out.append((float(np.mean(sinkage)), coupling.surface.copy()))
    load = -model.body_subtreemass[model.body("carriage").id] * model.opt.gravity[2]
    return out, soil, wheel, load, slip


def test_a_pass_leaves_a_rut_as_deep_as_the_wheel_sank_and_nothing_beside_it():
    (first, surface), *_ = _bin_passes(passes=1)[0]
    ys = np.arange(surface.shape[0]) * 0.02
    xs = np.arange(surface.shape[1]) * 0.02
    along = (xs > 0.6) & (xs < 1.4)
    rut = -surface[np.ix_(np.abs(ys - 1.0) <= 0.03, along)].min(axis=0)
    assert np.allclose(rut, first, rtol=0.10)  # goal: within 10 % (measured: exact)
    beside = surface[np.ix_(np.abs(ys - 1.0) >= 0.1, along)]
    assert np.abs(beside).max() < 1e-3  # the ground between tracks, within 1 mm


def test_a_second_pass_sinks_less_as_the_reloading_law_predicts():
    from terramj.physics.terramechanics import contact_at_load

    (passes, soil, wheel, load, slip) = _bin_passes(passes=2)
    (first, surface1), (second, surface2) = passes
    ys = np.arange(surface1.shape[0]) * 0.02
    xs = np.arange(surface1.shape[1]) * 0.02
    track = np.ix_(np.abs(ys - 1.0) <= 0.03, (xs > 0.6) & (xs < 1.4))
    rut1 = float(-surface1[track].min(axis=0).mean())
    assert second < 0.5 * first
    # G4: the wheel on the soil compacted to the first rut's depth, at the same load and slip
    predicted = contact_at_load(soil.replace(precompaction=rut1), wheel, load, slip).sinkage
    assert second == pytest.approx(predicted, rel=0.05)
    # the rut deepens by the plastic part: the second sinkage less what springs back
    k = soil.kc / wheel.width + soil.kphi
    elastic = k * rut1**soil.n / (soil.reload_modulus * rut1)
    rut2 = float(-surface2[track].min(axis=0).mean())
    assert rut2 == pytest.approx(rut1 + second - elastic, abs=5e-4)


def test_the_reloading_law_is_continuous_and_virgin_soil_is_unchanged():
    """G4's stress at the elastic depth meets the plastic branch (no jump in fz), and a
    precompaction of 0 is the classic model exactly."""
    from terramj.physics.soil import PRESETS
    from terramj.physics.terramechanics import Wheel, wheel_forces

    soil, wheel = PRESETS["seed_sand"], Wheel(0.25, 0.15)
    assert wheel_forces(soil.replace(precompaction=0.0), wheel, 0.02, 0.2) == wheel_forces(
        soil, wheel, 0.02, 0.2
    )
    pre = soil.replace(precompaction=0.02)
    k = soil.kc / wheel.width + soil.kphi
    de = k * 0.02**soil.n / (soil.reload_modulus * 0.02)
    h = np.linspace(0.2 * de, 3 * de, 200)
    fz = wheel_forces(pre, wheel, h, 0.0).fz
    assert np.all(np.diff(fz) > 0)
    steps = np.diff(fz)
    assert steps.max() < 3 * np.median(steps)  # smooth through h = de


def test_the_drawn_rut_patch_is_the_deformed_surface():
    from terramj.tasks.physics import RUT_PATCH_LIFT

    """After 3 s on a deformable flat field the rover has left ruts; the patch the renderer
    draws (the ``ruts`` hfield) holds the coupling's deformed surface around the rover,
    node for node (float32 data), RUT_PATCH_LIFT above it."""
    _, env = _drive(Heightfield.plane(), 150)
    physics = env.physics
    surface = physics.coupling.surface
    assert surface.min() < -0.02  # ruts as deep as the rear wheels sank
    # physics.terrain is the ground as the wheels left it
    j, i = np.unravel_index(np.argmin(surface), surface.shape)
    assert physics.terrain.height(i * 0.1, j * 0.1) == pytest.approx(surface.min(), abs=1e-12)
    assert physics.ground_height(i * 0.1, j * 0.1) == pytest.approx(surface.min(), abs=1e-12)
    assert physics.draw_ruts()
    model = physics.model.ptr
    field = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_HFIELD, "ruts")
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ruts")
    n = model.hfield_nrow[field]
    adr = model.hfield_adr[field]
    data = model.hfield_data[adr : adr + n * n].reshape(n, n)
    rx, ry, span, _ = model.hfield_size[field]
    pos = model.geom_pos[geom]
    i0 = int(round((pos[0] - rx) / 0.1))
    j0 = int(round((pos[1] - ry) / 0.1))
    drawn = pos[2] - RUT_PATCH_LIFT + data * span
    assert np.allclose(drawn, surface[j0 : j0 + n, i0 : i0 + n], atol=1e-6)
    chassis = physics.chassis_position()
    assert abs(pos[0] - chassis[0]) < 0.2 and abs(pos[1] - chassis[1]) < 0.2


def test_soil_by_raster_is_what_the_wheels_meet():
    """A raster of soil indices (0: base, k: raster_soils[k - 1]) beside the circular patches:
    a wheel on a snow cell of the raster sinks as deep as on snow everywhere, and patches
    come before the raster."""
    from terramj import tasks
    from terramj.physics.soil import SoilMap

    raster = np.zeros((105, 105), dtype=int)
    raster[:, :] = 1  # the whole field snow by the raster ...
    soils = SoilMap(
        "seed_sand", patches=[(5.0, 52.5, 3.0, "sandy_loam")], raster=raster, raster_soils=("snow",)
    )
    assert (
        soils.soil_at(50.0, 50.0).name == "snow" and soils.soil_at(5.0, 52.5).name == "sandy_loam"
    )
    assert soils.soil_at(-1.0, 50.0).name == "seed_sand"  # outside the raster: the base
    sinkage = {}
    for name, soil in (
        ("raster", SoilMap("seed_sand", raster=raster[:, :], raster_soils=("snow",))),
        ("snow", "snow"),
    ):
        env = tasks.load("rover", "drive", task_kwargs={"random": 0, "soil": soil})
        env.reset()
        for _ in range(25):
            env.step([0.0, 0.0])
        sinkage[name] = env.physics.wheel_sinkage()
    assert np.allclose(sinkage["raster"], sinkage["snow"], rtol=1e-9)
    with pytest.raises(ValueError, match="raster"):
        SoilMap("seed_sand", raster=raster * 2, raster_soils=("snow",))

"""MJCF rover and the per-step soil coupling in MuJoCo."""

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from terramj import tasks
from terramj.assets import ASSETS_DIR, ROVER_XML, SCENE_XML
from terramj.physics import stepping
from terramj.physics.coupling import SoilCoupling, SoilMap
from terramj.physics.soil import PRESETS
from terramj.physics.terramechanics import Wheel, drawbar_pull, static_sinkage
from terramj.tasks import constants
from terramj.tasks import rover as rover_domain
from terramj.vehicle.mobility import rover_net_pull
from terramj.vehicle.rover import CONTROL_PERIOD, GRAVITY, PHYSICS_TIMESTEP, ROVER


def make_env(soil="seed_sand", seed=0, **kwargs):
    return tasks.load("rover", "drive", task_kwargs={"soil": soil, "random": seed, **kwargs})


def run(env, action, seconds):
    for _ in range(int(round(seconds / env.control_timestep()))):
        env.step(action)


@pytest.fixture(scope="module")
def scene():
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    return model, mujoco.MjData(model)


def test_table2_mass_properties(scene):
    model, data = scene
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    chassis = model.body("chassis").id
    assert model.body_subtreemass[chassis] == pytest.approx(ROVER.mass, rel=1e-9)
    com = data.subtree_com[chassis]
    inertia = np.zeros((3, 3))
    for b in range(1, model.nbody):
        rot = data.ximat[b].reshape(3, 3)
        r = data.xipos[b] - com
        inertia += rot @ np.diag(model.body_inertia[b]) @ rot.T
        inertia += model.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    assert inertia[2, 2] == pytest.approx(ROVER.yaw_inertia, rel=0.01)
    chassis_x = data.xpos[chassis]
    # C.G. at the chassis origin; rear axle d behind, half track e, tracking point d_o ahead
    assert np.allclose(com[:2], chassis_x[:2], atol=1e-3)
    for side, sign in (("left", 1), ("right", -1)):
        axle = data.xpos[model.body(f"rear_{side}_wheel").id] - chassis_x
        assert axle[:2] == pytest.approx([-ROVER.rear_axle, sign * ROVER.half_track])
        front = data.xpos[model.body(f"front_{side}_wheel").id] - chassis_x
        assert front[:2] == pytest.approx([ROVER.front_axle, sign * ROVER.half_track])
        joint = model.joint(f"rear_{side}_spin")
        spin_inertia = model.body_inertia[model.body(f"rear_{side}_wheel").id][1]
        assert spin_inertia + model.dof_armature[joint.dofadr[0]] == pytest.approx(
            ROVER.wheel_inertia
        )
        assert model.actuator(f"rear_{side}_motor").gear[0] == ROVER.gear_ratio
    site = data.site_xpos[model.site("tracking_point").id] - chassis_x
    assert site[:2] == pytest.approx([ROVER.tracking_offset, 0.0])
    assert model.geom("rear_left_wheel_visual").size[0] == ROVER.wheel_radius
    assert 2 * model.geom("rear_left_wheel_visual").size[1] == ROVER.wheel_width


def test_rover_facts_are_the_mjcf(scene):
    """The RoverParams the envelope, the disturbance and the estimators use, derived here
    from the MJCF: chassis centre of mass, caster wheel spin inertia, mass and trail,
    C.G. height."""
    model, data = scene
    chassis = model.body("chassis").id
    assert np.allclose(model.body_ipos[chassis], ROVER.chassis_com)
    wheel = model.body("front_left_wheel").id
    armature = model.dof_armature[model.joint("front_left_spin").dofadr[0]]
    assert model.body_inertia[wheel][1] + armature == pytest.approx(ROVER.front_wheel_inertia)
    assert model.body_mass[wheel] == pytest.approx(ROVER.front_wheel_mass)
    assert -model.body_pos[wheel][0] == pytest.approx(ROVER.caster_trail)  # trail
    caster = model.body("front_left_caster").id  # chassis frame = C.G. frame (below)
    assert model.body_pos[caster][0] - ROVER.caster_trail == pytest.approx(ROVER.front_axle)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    com = data.subtree_com[chassis]
    assert com[0] - data.xpos[chassis][0] == pytest.approx(0.0, abs=2e-3)  # C.G. frame
    assert com[2] - data.xpos[chassis][2] == pytest.approx(ROVER.cg_above_axle, abs=2e-4)
    # the home keyframe's C.G. height, and within 3 mm of the resting pose on seed_sand
    # (0.313 m: the rear wheels sink 26 mm there, the keyframe has 20.7 mm under every wheel)
    assert com[2] == pytest.approx(ROVER.cg_height, abs=2e-4)
    pose = rover_domain.resting_pose("seed_sand", 0.0, 0.0, 0.0)
    pitch = 2.0 * np.arcsin(pose[5])
    at_rest = pose[2] + ROVER.cg_above_axle * np.cos(pitch)
    assert at_rest == pytest.approx(ROVER.cg_height, abs=3e-3)


def test_motor_line_and_scene_names_are_the_mjcf(scene):
    """The DC motor line of RoverParams is the MJCF's actuator (torque = stall x action -
    back EMF x motor speed), and the names the tasks index by exist in the scene."""
    model, data = scene
    for side in ("left", "right"):
        act = model.actuator(f"rear_{side}_motor")
        assert act.gainprm[0] == pytest.approx(ROVER.motor_stall_torque)
        assert act.biasprm[:3] == pytest.approx([0.0, 0.0, -ROVER.motor_back_emf])
        # the motor speed is the gear times the joint's: the action that holds a torque
        omega = 10.0
        action = ROVER.motor_action(0.2, omega)
        motor = act.gainprm[0] * action + act.biasprm[2] * omega * ROVER.gear_ratio
        assert motor == pytest.approx(0.2)
    chassis = model.body(constants.CHASSIS).id
    assert model.body_rootid[chassis] == chassis  # the rover's root body
    site = model.site(constants.TRACKING_SITE)
    assert model.body_rootid[site.bodyid[0]] == chassis  # on the rover
    for body, joint in zip(constants.WHEELS, constants.SPIN_JOINTS, strict=True):
        assert model.jnt_bodyid[model.joint(joint).id] == model.body(body).id


def test_footprint_holds_every_rover_geom(scene):
    """ROVER.footprint_radius (the planner's clearance) holds the rover's geoms: the largest
    horizontal reach of any geom's bounding sphere from the C.G., and is at most 10 cm more."""
    model, data = scene
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    chassis = model.body("chassis").id
    cg = data.subtree_com[chassis][:2]
    rover = model.body_rootid[model.geom_bodyid] == chassis
    reach = [
        np.linalg.norm(data.geom_xpos[g][:2] - cg) + model.geom_rbound[g]
        for g in np.flatnonzero(rover)
    ]
    assert max(reach) <= ROVER.footprint_radius
    assert max(reach) >= ROVER.footprint_radius - 0.1


def test_every_element_is_named_and_menagerie_style():
    for path in (ROVER_XML, SCENE_XML, ASSETS_DIR / "soil_bin.xml"):
        root = ET.parse(path).getroot()
        for default in root.iter("default"):
            default.clear()  # class defaults carry no names
        for tag in (
            "body",
            "joint",
            "freejoint",
            "geom",
            "site",
            "camera",
            "light",
            "general",
            "velocity",
            "gyro",
            "accelerometer",
            "framepos",
            "framequat",
            "jointvel",
        ):
            for element in root.iter(tag):
                assert element.get("name"), f"unnamed <{tag}> in {path.name}"
        text = path.read_text()
        indents = {
            len(line) - len(line.lstrip(" "))
            for line in text.splitlines()
            if line.strip()
            and not line.lstrip().startswith(("<!--", "-->"))
            and line.lstrip().startswith("<")
        }
        assert all(i % 2 == 0 for i in indents), path.name
    model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
    assert model.key("home") is not None
    assert {model.cam(i).name for i in range(model.ncam)} >= {"chase", "overhead"}


def test_wheels_make_no_mujoco_contact_with_the_ground(scene):
    model, _ = scene
    ground = model.geom("ground")
    for name in ("rear_left", "rear_right", "front_left", "front_right"):
        wheel = model.geom(f"{name}_wheel_collision")
        assert not (wheel.contype & ground.conaffinity or ground.contype & wheel.conaffinity)
    chassis = model.geom("chassis_collision")
    assert chassis.contype & 1 and chassis.conaffinity & 1  # meets obstacles


def test_at_rest_the_soil_carries_the_weight():
    env = make_env()
    env.reset()
    run(env, [0.0, 0.0], 1.0)
    settled = env.physics.data.qpos[:2].copy()
    run(env, [0.0, 0.0], 1.0)
    physics = env.physics
    states = physics.wheel_states()
    assert sum(w.fz for w in states) == pytest.approx(ROVER.mass * GRAVITY, rel=0.01)
    for w in states:
        assert w.sinkage == pytest.approx(
            static_sinkage(PRESETS["seed_sand"], physics.wheel, w.fz), rel=0.03
        )
    assert abs(physics.data.qvel[2]) < 1e-3
    # stays put: no creep over the second second (the speed jitters at about 1 mm/s at
    # every timestep from 0.25 to 2 ms, the position by microns)
    assert np.linalg.norm(physics.data.qpos[:2] - settled) < 1e-4


@pytest.mark.parametrize("slip", [0.1, 0.2, 0.4, 0.6])
def test_soil_bin_drawbar_pull_matches_wheel_forces(slip):
    model = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "soil_bin.xml"))
    data = mujoco.MjData(model)
    soil, wheel = PRESETS["seed_sand"], Wheel(0.25, 0.15)
    load = model.body_subtreemass[model.body("carriage").id] * model.opt.gravity[2] * -1
    speed = 0.5
    data.ctrl[:] = [speed, speed / (wheel.radius * (1 - slip))]
    data.qvel[:] = [speed, 0.0, data.ctrl[1]]
    coupling = SoilCoupling(model, ["wheel"], wheel, SoilMap(soil))
    mujoco.mj_forward(model, data)
    stepping.step(model, data, coupling, 3000)
    measured_slip = 1 - data.qvel[0] / (wheel.radius * data.qvel[2])
    assert measured_slip == pytest.approx(slip, abs=0.01)
    pull = -data.actuator("carriage_speed").force[0]
    expected = drawbar_pull(soil, wheel, load, measured_slip)
    assert pull == pytest.approx(expected, rel=0.03, abs=0.03 * 0.02 * load)
    assert coupling.state[0, 5] == pytest.approx(load, rel=1e-3)


def test_soil_forces_are_recomputed_every_physics_step():
    """A control step (its first 9 physics steps in one compiled call where nothing can
    touch the rover) equals 10 single physics steps, after each of which the wheel's soil
    wrench is seen to change: the forces are recomputed at every one."""
    compiled, single = make_env(), make_env()
    compiled.reset()
    single.reset()
    n_sub = int(round(compiled.control_timestep() / compiled.physics.timestep()))
    assert n_sub == round(CONTROL_PERIOD / PHYSICS_TIMESTEP) == 10
    before = compiled.physics.coupling.steps
    compiled.step([0.8, 0.8])
    assert compiled.physics.coupling.steps - before == n_sub
    physics, wheel = single.physics, single.physics.model.body("rear_left_wheel").id
    single.task.before_step(np.array([0.8, 0.8]), physics)
    seen = []
    for _ in range(n_sub):
        physics.step(1)
        seen.append(physics.data.xfrc_applied[wheel].copy())
    # a spinning-up wheel: its soil wrench changes from one physics step to the next
    assert np.all(np.any(np.diff(np.array(seen), axis=0) != 0, axis=1))
    np.testing.assert_array_equal(physics.data.qpos, compiled.physics.data.qpos)
    np.testing.assert_array_equal(physics.data.qvel, compiled.physics.data.qvel)
    np.testing.assert_array_equal(physics.data.xfrc_applied, compiled.physics.data.xfrc_applied)


def test_standing_start_accelerates_with_rear_slip_and_towed_front_wheels():
    env = make_env()
    env.reset()
    run(env, [0.6, 0.6], 3.0)
    physics = env.physics
    assert physics.body_velocity()[0] > 0.5
    states = {w.name: w for w in physics.wheel_states()}
    for side in ("left", "right"):
        assert 0.0 < states[f"rear_{side}_wheel"].slip < 1.0
        assert states[f"front_{side}_wheel"].slip <= 0.0


def test_stops_when_the_motors_stop():
    env = make_env()
    env.reset()
    run(env, [0.6, 0.6], 2.0)
    run(env, [0.0, 0.0], 6.0)
    assert np.linalg.norm(env.physics.data.qvel[:3]) < 0.02


def test_differential_torque_turns_left_and_casters_follow():
    """Yaw convention: z up, psi counter-clockwise; the right wheel faster turns left."""
    env = make_env()
    env.reset()
    run(env, [0.6, 0.6], 1.5)
    run(env, [0.5, 1.0], 2.0)
    physics = env.physics
    assert physics.yaw_rate() > 0.1
    steer = physics.named.data.qpos[["front_left_steer", "front_right_steer"]]
    assert np.all(steer > 0.05)  # the casters turned into the (left) turn
    mirror = make_env()
    mirror.reset()
    run(mirror, [0.6, 0.6], 1.5)
    run(mirror, [1.0, 0.5], 2.0)
    assert mirror.physics.yaw_rate() < -0.1


def test_table1_soil_rover_does_not_drive_away():
    soil = PRESETS["seed_table1"]
    assert rover_net_pull(soil) < 0  # the table says: immobile
    env = make_env("seed_table1")
    env.reset()
    start = env.physics.chassis_position()
    run(env, [1.0, 1.0], 5.0)
    assert np.linalg.norm(env.physics.chassis_position()[:2] - start[:2]) < 0.25
    assert abs(env.physics.body_velocity()[0]) < 0.05
    assert rover_net_pull(PRESETS["seed_sand"]) > 0  # while seed_sand is drivable


def test_random_torques_for_60_s_stay_finite_without_warnings():
    env = make_env(time_limit=60.0)
    env.reset()
    rng = np.random.default_rng(1)
    action = np.zeros(2)
    for k in range(int(60.0 / env.control_timestep())):
        if k % 10 == 0:
            action = rng.uniform(-1, 1, 2)
        env.step(action)
    physics = env.physics
    assert np.all(np.isfinite(physics.data.qpos)) and np.all(np.isfinite(physics.data.qvel))
    assert physics.data.time == pytest.approx(60.0)
    assert all(w.number == 0 for w in physics.data.warning)
    assert all(0 <= w.sinkage < ROVER.wheel_radius for w in physics.wheel_states())


def test_e25_state_space_predicts_torque_step_response():
    """E25 (our reading, z-up yaw: u2 = T_r - T_l) against MuJoCo on a stiff soil.

    The lumped term C*zeta is taken constant, from the steady state before the step.
    Stated tolerance, over the first 0.3 s after a differential torque step: yaw rate within
    15 % of its change, forward speed within 50 % of its change.
    """
    p = ROVER
    m, R, e, d, eta = p.mass, p.wheel_radius, p.half_track, p.rear_axle, p.gear_ratio
    D1 = R**2 * (p.yaw_inertia + m * d**2) + 2 * e**2 * p.wheel_inertia
    D2 = 2 * p.wheel_inertia + m * R**2
    env = make_env("lete_sand")
    env.reset()
    run(env, [0.4, 0.4], 3.0)
    physics = env.physics
    T = physics.data.actuator_force.copy()
    zeta_v = -eta * R / D2 * T.sum()
    zeta_r = -eta * e * R / D1 * (T[1] - T[0])
    vx, r = physics.body_velocity()[0], physics.yaw_rate()
    vx0, r0 = vx, r
    dt = env.control_timestep()
    for _ in range(int(round(0.3 / dt))):
        env.step([0.2, 0.8])
        T = physics.data.actuator_force
        u1, u2 = T.sum(), T[1] - T[0]
        r_dot = -m * d * vx * r * R**2 / D1 + eta * e * R / D1 * u2 + zeta_r
        v_dot = m * d * r**2 * R**2 / D2 + eta * R / D2 * u1 + zeta_v
        r, vx = r + r_dot * dt, vx + v_dot * dt
    r_sim, v_sim = physics.yaw_rate(), physics.body_velocity()[0]
    assert r_sim - r0 > 0.2
    assert abs(r - r_sim) <= 0.15 * abs(r_sim - r0)
    assert abs(vx - v_sim) <= 0.5 * abs(v_sim - vx0)


def test_soil_map_patch_is_used_under_the_wheel():
    snow_patch = SoilMap("seed_sand", patches=[(5.0, 52.5, 3.0, "snow")])
    env = make_env(soil=snow_patch)
    env.reset()
    run(env, [0.0, 0.0], 1.0)
    sinkage = [w.sinkage for w in env.physics.wheel_states()]
    front, rear = ROVER.static_wheel_load
    assert sinkage[0] == pytest.approx(static_sinkage(PRESETS["snow"], ROVER.wheel, rear), rel=0.1)
    with pytest.raises(ValueError, match="patches"):
        SoilMap("seed_sand", patches=[(0.0, 0.0, -1.0, "snow")])


def test_bad_task_names():
    with pytest.raises(ValueError, match="drive"):
        tasks.load("rover", "fly")
    with pytest.raises(ValueError, match="rover"):
        tasks.load("boat", "drive")
    with pytest.raises(ValueError, match="seed_sand"):
        make_env(soil="quicksand")
    assert ("rover", "drive") in tasks.ALL_TASKS


@pytest.mark.parametrize("task,seed", [("navigate_dynamic", 0), ("navigate_terrain", 1)])
def test_one_call_readings_equal_the_accessors(task, seed):
    """``measure`` reads the sensors in one compiled call (``Physics.readings``): every field
    equals, to the last bit (the sign of zero included), what the Physics's accessors give
    (the second method: numpy's expressions), along 200 steps of random driving on flat
    ground and on a heightfield."""
    from terramj.vehicle.sensing import Measurement, measure

    env = tasks.load("rover", task, task_kwargs={"random": seed})
    env.reset()
    physics = env.physics
    assert physics.model.nu == 2  # the two motors: the readings hold two torques

    def by_accessors():
        return Measurement(
            t=float(physics.data.ptr.time),
            position=physics.chassis_position()[:2],
            heading=physics.heading(),
            velocity=physics.body_velocity(),
            yaw_rate=physics.yaw_rate(),
            wheel_speed=physics.wheel_spin_rates(),
            motor_torque=physics.motor_torques(),
            sinkage=physics.wheel_sinkage(),
            acceleration=physics.imu_acceleration(),
            steer=physics.steer_angles(),
        )

    rng = np.random.default_rng(seed)
    for k in range(200):
        env.step(rng.uniform(-1.0, 1.0, 2) if k % 50 > 10 else [0.9, 0.3])
        one, each = measure(physics), by_accessors()
        for field in one.__dataclass_fields__:
            a, b = np.asarray(getattr(one, field)), np.asarray(getattr(each, field))
            assert a.shape == b.shape and np.array_equal(a, b), field
            assert np.array_equal(np.signbit(a), np.signbit(b)), field
    assert abs(one.velocity[0]) + abs(one.yaw_rate) > 0.01  # it moved: real readings

"""dm_control suite checks over every task in ALL_TASKS (after dm_control's suite_test)."""

import numpy as np
import pytest
from dm_control.rl import control

from terramj import tasks

ALL = list(tasks.ALL_TASKS)
# Documented constants of the obstacle table (radius, padding mask): by nature not varying.
CONSTANT_BY_DESIGN = {"obstacle_radius", "obstacle_mask"}
OBJECT_TYPES = [
    ("body", "nbody"),
    ("joint", "njnt"),
    ("geom", "ngeom"),
    ("site", "nsite"),
    ("camera", "ncam"),
    ("light", "nlight"),
    ("mesh", "nmesh"),
    ("texture", "ntex"),
    ("material", "nmat"),
    ("equality", "neq"),
    ("actuator", "nu"),
    ("sensor", "nsensor"),
]


def rollout(domain, task, seed, episodes=2, steps=250):
    env = tasks.load(domain, task, task_kwargs={"random": seed})
    rng = np.random.RandomState(seed)
    spec = env.action_spec()
    steps_out = []
    for _ in range(episodes):
        ts = env.reset()
        steps_out.append(ts)
        for _ in range(steps):
            ts = env.step(rng.uniform(spec.minimum, spec.maximum))
            steps_out.append(ts)
            if ts.last():
                break
    return env, steps_out


@pytest.fixture(scope="module", params=ALL, ids=["/".join(t) for t in ALL])
def trajectory(request):
    domain, task = request.param
    env, steps = rollout(domain, task, seed=0)
    return request.param, env, steps


def test_components_have_names(trajectory):
    _, env, _ = trajectory
    model = env.physics.model
    for kind, size in OBJECT_TYPES:
        for i in range(getattr(model, size)):
            assert model.id2name(i, kind), f"unnamed {kind} {i}"


def test_specs_rewards_and_actions(trajectory):
    _, env, steps = trajectory
    spec = env.action_spec()
    assert np.all(spec.minimum == -1.0) and np.all(spec.maximum == 1.0) and spec.shape == (2,)
    obs_spec = env.observation_spec()
    for ts in steps:
        for name, value in ts.observation.items():
            assert value.shape == obs_spec[name].shape and value.dtype == obs_spec[name].dtype
        if ts.first():
            assert ts.reward is None
        else:
            assert 0.0 <= ts.reward <= 1.0 and 0.0 <= ts.discount <= 1.0


def test_determinism(trajectory):
    (domain, task), _, steps = trajectory
    _, again = rollout(domain, task, seed=0)
    assert len(again) == len(steps)
    for a, b in zip(steps, again):
        assert a.reward == b.reward
        for name in a.observation:
            np.testing.assert_array_equal(a.observation[name], b.observation[name])


def test_new_seed_new_layout_and_randomized_initial_state(trajectory):
    (domain, task), env, steps = trajectory
    other = tasks.load(domain, task, task_kwargs={"random": 1}).reset().observation
    first = steps[0].observation
    assert any(np.any(first[k] != other[k]) for k in first)
    if env.physics.world is not None:
        mine = np.array([o.center for o in env.physics.world.obstacles])
        env1 = tasks.load(domain, task, task_kwargs={"random": 1})
        theirs = np.array([o.center for o in env1.physics.world.obstacles])
        assert mine.shape != theirs.shape or np.any(mine != theirs)
    second_reset = env.reset().observation
    assert any(np.any(second_reset[k] != env.reset().observation[k]) for k in second_reset)


def test_no_constant_observation_elements(trajectory):
    _, _, steps = trajectory
    names = steps[0].observation.keys()
    for name in names:
        if name in CONSTANT_BY_DESIGN:
            continue
        stacked = np.array([ts.observation[name] for ts in steps])
        constant = np.all(stacked == stacked[0], axis=0)
        assert not np.any(constant), f"{name} has constant elements: {constant}"


def test_observations_do_not_share_memory(trajectory):
    (domain, task), _, _ = trajectory
    env = tasks.load(domain, task, task_kwargs={"random": 3})
    first = env.reset()
    second = env.step(np.zeros(2))
    for name, value in first.observation.items():
        assert not np.may_share_memory(value, second.observation[name]), name


def test_every_camera_renders_a_non_blank_frame(trajectory):
    _, env, _ = trajectory
    physics = env.physics
    assert physics.model.ncam >= 2
    for cam in range(physics.model.ncam):
        frame = physics.render(120, 160, camera_id=cam)
        assert frame.shape == (120, 160, 3)
        assert frame.std() > 5.0, physics.model.id2name(cam, "camera")


def test_a_kept_camera_renders_what_dm_control_renders_into_a_new_array(trajectory):
    """Physics.render keeps a camera per size (dm_control's makes one a call): its frame
    equals dm_control's own render of the same state, and an earlier frame is not
    overwritten by the next (each call returns an array of its own)."""
    from dm_control.mujoco import Physics as Plain

    _, env, _ = trajectory
    physics = env.physics
    first = physics.render(60, 80, camera_id="chase")
    kept = first.copy()
    physics.draw_ruts()
    assert np.array_equal(first, Plain.render(physics, 60, 80, camera_id="chase"))
    env.step(np.full(2, 0.8))
    for _ in range(10):
        env.step(np.full(2, 0.8))
    later = physics.render(60, 80, camera_id="chase")
    assert np.array_equal(first, kept) and not np.may_share_memory(first, later)
    assert np.abs(later.astype(int) - first).mean() > 0.1  # the rover moved: a new picture


def test_environment_kwargs_pass_through(trajectory):
    (domain, task), _, _ = trajectory
    env = tasks.load(
        domain, task, task_kwargs={"random": 0}, environment_kwargs={"flat_observation": True}
    )
    assert list(env.observation_spec()) == [control.FLAT_OBSERVATION_KEY]


def test_a_scene_built_again_is_the_model_of_its_text_and_its_own():
    """``make_physics`` compiles a flat scene's MJCF once per world: built again, every array
    of its model equals a model compiled anew from the same text, and each Physics owns its
    copy (changing one leaves the next one built as it was)."""
    import mujoco

    from terramj.tasks import scene

    world = tasks.load("rover", "navigate_dynamic", task_kwargs={"random": 4}).physics.world
    first = scene.make_physics(world)
    first.model.geom_rgba[:] = 0.5
    first.model.opt.timestep = 0.123
    again = scene.make_physics(world)
    fresh = mujoco.MjModel.from_xml_string(scene.build_model_xml(world))
    arrays = [k for k in dir(fresh) if isinstance(getattr(fresh, k, None), np.ndarray)]
    assert len(arrays) > 50 and again.model.ngeom == fresh.ngeom > 10
    for name in arrays:
        assert np.array_equal(getattr(again.model.ptr, name), getattr(fresh, name)), name
    assert again.model.opt.timestep == fresh.opt.timestep != 0.123

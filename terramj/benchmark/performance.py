"""``terramj bench``: measured rates of the simulator's hot paths (medians of repeats)."""

from __future__ import annotations

import statistics
import time

import numpy as np

from terramj.physics import stepping
from terramj.physics import terramechanics as tm
from terramj.physics.soil import PRESETS
from terramj.vehicle.rover import ROVER


def _median_seconds(fn, calls: int, repeats: int = 7) -> float:
    """Median over ``repeats`` of the mean time of one call, in seconds."""
    fn()  # warm up (compilation)
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - t0) / calls)
    return statistics.median(samples)


def bench_wheel_forces(batch: int = 4096, seed: int = 0) -> dict:
    soil = PRESETS["seed_sand"]
    wheel = ROVER.wheel
    rng = np.random.default_rng(seed)
    h4, s4, a4 = np.full(4, 0.02), np.array([0.2, 0.2, -0.05, -0.05]), np.zeros(4)
    hb = rng.uniform(0.002, 0.08, batch)
    sb = rng.uniform(-0.6, 0.9, batch)
    ab = rng.uniform(-0.4, 0.4, batch)
    out4, outb = np.empty((4, 4)), np.empty((batch, 4))
    x, w = tm.gauss_legendre(tm.DEFAULT_POINTS)
    row = soil.params()
    four = _median_seconds(lambda: tm.wheel_forces(soil, wheel, h4, s4, a4), 2000)
    four_kernel = _median_seconds(
        lambda: tm.forces_into(out4, h4, s4, a4, row, wheel.radius, wheel.width, x, w), 5000
    )
    serial = _median_seconds(
        lambda: tm.forces_into(outb, hb, sb, ab, row, wheel.radius, wheel.width, x, w), 10
    )
    batch_call = _median_seconds(lambda: tm.wheel_forces(soil, wheel, hb, sb, ab), 10)
    return {
        "wheel_forces_4_wheels_us": four * 1e6,
        "forces_into_4_wheels_us": four_kernel * 1e6,
        "batch_wheels": batch,
        "batch_serial_wheels_per_s": batch / serial,
        "batch_wheel_forces_wheels_per_s": batch / batch_call,
        "batch_wheel_forces_threads": int(__import__("numba").get_num_threads()),
        "quadrature_points_per_region": tm.DEFAULT_POINTS,
    }


def _resting_drive_scene():
    """The drive task's rover at rest on seed_sand: (env, restore), ``restore()`` putting
    back that state with the resting soil forces frozen in xfrc_applied (so that bare
    ``mj_step`` keeps the rover put and its work is comparable with the coupled step's)."""
    import mujoco

    from terramj import tasks

    env = tasks.load("rover", "drive", task_kwargs={"random": 0})
    env.reset()
    for _ in range(50):
        env.step([0.0, 0.0])
    model, data = env.physics.model.ptr, env.physics.data.ptr
    state = (data.qpos.copy(), data.qvel.copy(), data.xfrc_applied.copy(), data.ctrl.copy())

    def restore():  # the motors' commands too: the drive task's timing leaves its last one
        data.qpos[:], data.qvel[:], data.xfrc_applied[:], data.ctrl[:] = state
        mujoco.mj_forward(model, data)

    return env, restore


def _bare_step_seconds(scene, steps: int = 2000, repeats: int = 7) -> float:
    """s of one bare ``mj_step`` of the resting drive scene (median of ``repeats``)."""
    import mujoco

    env, restore = scene
    model, data = env.physics.model.ptr, env.physics.data.ptr
    restore()
    return _median_seconds(lambda: mujoco.mj_step(model, data, steps), 1, repeats) / steps


def _paired_over_bare(scene, fn, steps: int, pairs: int) -> tuple[float, float, float]:
    """``fn(steps)`` (``steps`` coupled steps from the resting state) timed between two
    bare ``mj_step`` blocks of as many steps, ``pairs`` times: (median s of one coupled
    step, median s of one bare step, median over the pairs of coupled / the mean of its
    two bare blocks). Each ratio's two sides are measured within milliseconds of each
    other, so a shared machine's changing load cancels from it."""
    import mujoco

    env, restore = scene
    model, data = env.physics.model.ptr, env.physics.data.ptr

    def timed(run):
        restore()
        t0 = time.perf_counter()
        run()
        return (time.perf_counter() - t0) / steps

    def bare():
        return timed(lambda: mujoco.mj_step(model, data, steps))

    timed(lambda: fn(steps))  # warm up (compilation)
    coupled, bares, ratios = [], [], []
    for _ in range(pairs):
        before, step, after = bare(), timed(lambda: fn(steps)), bare()
        coupled.append(step)
        bares.extend((before, after))
        ratios.append(step / (0.5 * (before + after)))
    return statistics.median(coupled), statistics.median(bares), statistics.median(ratios)


def bench_physics(steps: int = 2000, scene=None, pairs: int = 9) -> dict:
    """Bare mj_step of the rover scene vs the step with soil coupling, and the drive task.

    Both steps run from the same resting state on seed_sand (``scene``, default a new
    :func:`_resting_drive_scene`). The coupled step is timed two ways, each in ``pairs``
    blocks between two bare blocks (:func:`_paired_over_bare`): compiled
    (``stepping.free_steps``: the soil kernel, ``mj_step2`` and ``mj_step1`` in one
    compiled loop, as the closed loop and the tasks run the physics steps of a control
    step but its last, which moves the obstacles and counts contacts, while no obstacle is
    within reach; in Python where MuJoCo's library was not linked,
    ``coupled_step_compiled`` false), and stepped from Python (``stepping.step``: three
    calls through the bindings a step, the interpreter's cost included; every step while an
    obstacle is within reach).
    """
    scene = scene or _resting_drive_scene()
    env, restore = scene
    physics = env.physics
    model, data = physics.model.ptr, physics.data.ptr
    coupling = physics.coupling
    bare = _bare_step_seconds(scene, steps)
    coupled, bare_c, ratio = _paired_over_bare(
        scene, lambda n: stepping.free_steps(model, data, coupling, n), steps, pairs
    )
    python, bare_p, ratio_p = _paired_over_bare(
        scene, lambda n: stepping.step(model, data, coupling, n), steps, pairs
    )
    restore()
    kernel = _median_seconds(lambda: coupling.apply(data), 2000)

    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (250, 2))
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    wall = time.perf_counter() - t0
    sim = len(actions) * env.control_timestep()
    return {
        "bare_mj_step_us": bare * 1e6,
        "coupled_step_us": coupled * 1e6,
        "coupled_over_bare": ratio,
        "coupled_step_compiled": stepping.LINKED,
        "bare_mj_step_beside_coupled_us": bare_c * 1e6,
        "coupled_step_python_us": python * 1e6,
        "coupled_python_over_bare": ratio_p,
        "bare_mj_step_beside_python_us": bare_p * 1e6,
        "coupling_apply_us": kernel * 1e6,
        "drive_task_real_time_factor": sim / wall,
        "physics_hz": 1.0 / physics.timestep(),
        "control_hz": 1.0 / env.control_timestep(),
    }


#: s: the physics step of the bare rate the closed loop's goal (0.30 of it) was set against.
REFERENCE_STEP = 1e-3


def bench_closed_loop(duration: float = 20.0, repeats: int = 5, scene=None) -> dict:
    """The closed loop without video (``run_experiment``, default scenario, seed 0) on one
    core: simulated over wall time for ``duration`` s, and the runs per core-minute that
    rate gives a whole default run (its nominal schedule). The envelope (cached) and the
    planner's time are left out. Each of ``repeats`` runs is paired with bare ``mj_step``
    of the rover measured just before and just after it (their mean, as a real-time factor
    at 1 kHz, ``REFERENCE_STEP``: the rate the goal of 0.30 was set against, before the
    scenes moved to 2 ms steps; and at the scene's own step), so that a shared machine's
    changing load shifts both sides of the ratio alike (``scene``: the resting drive scene
    of :func:`_resting_drive_scene`, default a new one); the medians over the repeats are
    reported, of the ratios too."""
    from terramj.experiment import run_experiment
    from terramj.experiment.loop import clear_plan_cache

    scene = scene or _resting_drive_scene()
    run_experiment(seed=0, duration=0.1)  # compilation, the envelope's cache
    factors, bares, ratios, own = [], [], [], []
    for _ in range(repeats):
        before = _bare_step_seconds(scene, repeats=3)
        clear_plan_cache()  # the timed run plans (its planner's time is then subtracted)
        t0 = time.perf_counter()
        result = run_experiment(seed=0, duration=duration)
        wall = time.perf_counter() - t0 - result.metrics["planner_time_s"]
        step = 0.5 * (before + _bare_step_seconds(scene, repeats=3))  # s of a bare mj_step
        factors.append(float(result.log["t"][-1]) / wall)
        bares.append(REFERENCE_STEP / step)  # x real time
        ratios.append(factors[-1] / bares[-1])
        own.append(factors[-1] / (scene[0].physics.timestep() / step))
    factor = statistics.median(factors)
    # the MPC follower's QP (K10) on the same run: its solve time per 20 ms control step,
    # after a short run that pays its first-call costs (compiling its kernels: seconds)
    run_experiment(seed=0, duration=0.1, controller="mpc")
    mpc = run_experiment(seed=0, duration=duration, controller="mpc")
    solve = mpc.log["ctl_solve_ms"]
    return {
        "closed_loop_real_time_factor": factor,
        "bare_physics_real_time_factor": statistics.median(bares),
        "loop_over_bare_physics": statistics.median(ratios),
        "loop_over_bare_physics_at_scene_step": statistics.median(own),
        "scene_step_ms": 1e3 * scene[0].physics.timestep(),
        "closed_loop_runs_per_core_minute": 60.0 * factor / result.metrics["nominal_time_s"],
        "mpc_solve_ms_median": float(np.median(solve)),
        "mpc_solve_ms_p99": float(np.percentile(solve, 99)),
        "mpc_solve_ms_max": float(np.max(solve)),
        "control_period_ms": 1e3 * float(np.median(np.diff(mpc.log["t"]))),
    }


def bench_suite(steps: int = 250, seed: int = 0) -> dict:
    """For reinforcement learning: ``env.step`` calls per second of every task of the suite
    (seeded random motor commands, observation and reward included), each task reset once
    before it is timed."""
    from terramj import tasks

    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, 2))
    out = {}
    for domain, task in tasks.ALL_TASKS:
        env = tasks.load(domain, task, task_kwargs={"random": seed})
        env.reset()
        t0 = time.perf_counter()
        for action in actions:
            if env.step(action).last():
                env.reset()
        out[f"{domain}/{task}"] = steps / (time.perf_counter() - t0)
    return out


def bench_pixels(frames: int = 10) -> dict:
    """Pixel observations: frames per second the chase camera renders (offscreen, the
    backend MUJOCO_GL names) at 84 x 84 and 320 x 240, on the drive task."""
    from terramj import tasks

    env = tasks.load("rover", "drive", task_kwargs={"random": 0})
    env.reset()
    out = {}
    for width, height in ((84, 84), (320, 240)):
        env.physics.render(height, width, camera_id="chase")  # the context, once
        seconds = _median_seconds(
            lambda w=width, h=height: env.physics.render(h, w, camera_id="chase"), frames, 3
        )
        out[f"frames_per_s_{width}x{height}"] = 1.0 / seconds
    return out


def _processor_time() -> float:
    """s of processor time (user and system) of this process and of its waited-for
    children."""
    import resource

    own, children = (
        resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def bench_video(duration: float = 20.0, repeats: int = 2) -> dict:
    """``terramj run --duration 20`` in this process with and without its video (the same
    run: planning, simulation, figures, and the frames), and the ratio of their medians
    (goal <= 1.5). A 1 s run with video first pays what only a first run pays (imports,
    compiled kernels, the renderer); then the two kinds alternate, ``repeats`` each."""
    import io
    import tempfile

    from terramj.experiment import ExperimentConfig
    from terramj.experiment.job import run_job
    from terramj.experiment.loop import clear_plan_cache
    from terramj.viz.video import rendering_unavailable

    problem = rendering_unavailable()
    if problem:
        return {"unavailable": problem}

    def timed(config, video):
        with tempfile.TemporaryDirectory() as folder:
            clear_plan_cache()  # each run plans, as a run of its own would
            cpu, tic = _processor_time(), time.perf_counter()
            metrics = run_job(folder, config, video=video, stream=io.StringIO())
            return time.perf_counter() - tic, _processor_time() - cpu, metrics

    timed(ExperimentConfig(duration=1.0), True)
    config = ExperimentConfig(duration=duration)
    seconds, processor = {False: [], True: []}, {False: [], True: []}
    for _ in range(repeats):
        for video in (False, True):
            wall, cpu, metrics = timed(config, video)
            seconds[video].append(wall)
            processor[video].append(cpu)
    out = {
        "run_without_video_s": float(np.median(seconds[False])),
        "run_with_video_s": float(np.median(seconds[True])),
        # processor time of the process and of the children it waited for (ffmpeg): what
        # the video's work adds, which bounds the ratio on a machine's cores
        "run_without_video_processor_s": float(np.median(processor[False])),
        "run_with_video_processor_s": float(np.median(processor[True])),
        "video_frames": metrics["video"]["frames"],
    }
    out["video_over_no_video"] = out["run_with_video_s"] / out["run_without_video_s"]
    return out


#: ``terramj bench --quick``: the same measurements, shorter (the test suite's; the docs
#: quote the full one): closed loop and video over 2 s of simulation, the video's runs once.
QUICK = {"duration": 2.0, "repeats": 1}


def run_bench(quick: bool = False) -> dict:
    """Every rate, each beside the bare-physics rate it is measured against: the rover's
    scene stepped by ``mj_step`` alone (``physics.bare_mj_step_us``; for the closed loop,
    measured beside each of its runs), as a real-time factor.
    ``quick``: the closed loop and the video over :data:`QUICK`'s shorter runs."""
    duration = QUICK["duration"] if quick else 20.0
    scene = _resting_drive_scene()  # bare physics' scene, for both of them
    physics = bench_physics(scene=scene)
    loop = bench_closed_loop(duration, QUICK["repeats"] if quick else 5, scene)
    suite = bench_suite()
    pixels = bench_pixels()
    return {
        "wheel_forces": bench_wheel_forces(),
        "physics": physics,
        "closed_loop": loop,
        "suite_env_steps_per_s": suite,
        "pixels": {**pixels, "bare_physics_steps_per_s": 1e6 / physics["bare_mj_step_us"]},
        "video": bench_video(duration, QUICK["repeats"] if quick else 2),
    }

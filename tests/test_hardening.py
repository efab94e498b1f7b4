"""Bad environments, bad arguments, interruptions, full disks, busy folders: every command
says what went wrong, exits with the documented status and leaves no false success."""

import errno
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np
import pytest

from terramj import tasks
from terramj.cli import main
from terramj.physics.soil import PRESETS
from terramj.physics.terramechanics import Wheel, static_sinkage, wheel_forces


def terramj(*args, env=None, cwd=None, timeout=300):
    """``python -m terramj ARGS`` run outside the source tree (so that the installed package,
    not the checkout's ``terramj/`` folder, is what ``-m`` finds)."""
    full = dict(os.environ, **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", "terramj", *args],
        capture_output=True,
        text=True,
        env=full,
        cwd=cwd or tempfile.gettempdir(),
        timeout=timeout,
    )


# 1. an unusable MUJOCO_GL breaks only the drawing of a frame
@pytest.mark.slow
@pytest.mark.parametrize("backend", ["bogus", "osmesa-missing"])
def test_unusable_mujoco_gl_breaks_only_rendering(tmp_path, backend):
    env = {"MUJOCO_GL": backend}
    assert terramj("--help", env=env).returncode == 0
    ok = terramj("run", "--out", str(tmp_path / "a"), "--no-video", "--duration", "0.5", env=env)
    assert ok.returncode == 0, ok.stderr
    bad = terramj("run", "--out", str(tmp_path / "b"), "--duration", "0.5", env=env)
    assert bad.returncode == 1
    assert "MUJOCO_GL" in bad.stderr and "--no-video" in bad.stderr
    assert "Traceback" not in bad.stderr
    assert not (tmp_path / "b" / "metrics.json").exists()


# 2. Ctrl-C (and SIGTERM): exit 130 (143), no metrics.json, the video closed and playable
@pytest.mark.slow
@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interruption_exits_and_keeps_a_playable_video(tmp_path, signum, status):
    proc = subprocess.Popen(
        [sys.executable, "-m", "terramj", "run", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        cwd=tmp_path,
        # as a terminal's foreground job: a test run started in the background (`cmd &` in
        # a script) hands its children SIGINT ignored, and Python then installs no handler
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    part = None
    while time.time() < deadline:  # wait until frames are being written
        parts = list(tmp_path.glob(".run.part*.mp4"))
        if parts and parts[0].stat().st_size > 20000:
            part = parts[0]
            break
        time.sleep(0.2)
    assert part is not None, "the run never started its video"
    os.killpg(proc.pid, signum)  # what a terminal's Ctrl-C does: the whole group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err[-2000:]
    assert "interrupted" in err and "Traceback" not in err
    assert not (tmp_path / "metrics.json").exists() and not (tmp_path / "run.mp4").exists()
    from terramj.viz.video import read

    assert len(read(tmp_path / "run.interrupted.mp4")) > 0  # playable: it reads back
    assert not (tmp_path / ".terramj.lock").exists()


def test_an_interruption_that_comes_inside_the_pools_locks_waits_for_the_block_to_end():
    """A SIGTERM (or Ctrl-C) while the main thread hands a frame to the video's pools
    (``viz.video.interruptions_deferred``) runs the handler in place when the block ends,
    never inside it (a handler's exception raised inside a ``with`` on a lock can leave the
    lock taken: a run hung at its close that way), and the handler is the same after."""
    from terramj.viz.video import interruptions_deferred

    seen, inside = [], []

    def handler(signum, frame):
        seen.append(signum)
        raise RuntimeError("terminated")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        with pytest.raises(RuntimeError, match="terminated"):
            with interruptions_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # a handler not held back has run by now
                inside.append(list(seen))
        assert inside == [[]] and seen == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is handler
    finally:
        signal.signal(signal.SIGTERM, old)


def test_an_unusable_context_is_released_once_and_quietly():
    """An interrupted run's GL context that cannot be destroyed (EGL_BAD_CONTEXT) is freed
    once, its error dropped; the exit hook that dm_control registered then frees nothing."""
    from terramj.viz.rendering import release

    physics = tasks.load("rover", "drive").physics
    assert physics.render(24, 32, camera_id="chase").shape == (24, 32, 3)
    gl = physics.contexts.gl
    calls = []

    def broken():
        calls.append(1)
        raise RuntimeError("EGL_BAD_CONTEXT")

    gl._platform_free = broken
    release(physics)
    gl._free_unconditionally()  # what dm_control's atexit hook does
    assert len(calls) == 1 and physics._contexts is None


# 3. arguments that parse but cannot run
@pytest.mark.parametrize(
    "args",
    [
        ["--seed", "-1"],
        ["--seed", str(2**32)],
        ["--duration", "inf"],
        ["--duration", "nan"],
        ["--duration", "0.001"],
        ["--video-speed", "inf"],
    ],
)
def test_bad_run_arguments_exit_2_before_any_work(tmp_path, args):
    out = tmp_path / "never"
    proc = terramj("run", "--out", str(out), *args)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert args[0] in proc.stderr
    assert not out.exists()


def test_empty_out_is_refused(tmp_path):
    proc = terramj("run", "--out", "", "--no-video", cwd=tmp_path)
    assert proc.returncode == 2 and "--out" in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_duration_of_one_control_step_runs(tmp_path):
    assert main(["run", "--out", str(tmp_path), "--no-video", "--duration", "0.02"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["sim_time_s"] == pytest.approx(0.02)


# 4. busy and used folders
def test_a_used_folder_needs_force_and_force_leaves_nothing_stale(tmp_path, capsys):
    (tmp_path / "run.mp4").write_bytes(b"old video")
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["run", "--out", str(tmp_path), "--no-video", "--duration", "0.1"]) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "run.mp4").exists()
    assert main(["run", "--out", str(tmp_path), "--no-video", "--duration", "0.1", "--force"]) == 0
    assert not (tmp_path / "run.mp4").exists()  # no old video beside new metrics
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "metrics.json").exists()


def test_a_folder_claimed_by_a_running_job_is_refused(tmp_path, capsys):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / ".terramj.lock").write_text(str(sleeper.pid))
        assert main(["run", "--out", str(tmp_path), "--no-video", "--duration", "0.1"]) == 2
        assert f"pid {sleeper.pid}" in capsys.readouterr().err
    finally:
        sleeper.kill()
        sleeper.wait()
    # the job that held it is gone: its lock is stale and taken over
    assert main(["run", "--out", str(tmp_path), "--no-video", "--duration", "0.1"]) == 0
    assert not (tmp_path / ".terramj.lock").exists()


# 5. a full disk
def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def test_full_disk_while_writing_figures(tmp_path, monkeypatch, capsys):
    import terramj.viz.figures as figures

    monkeypatch.setattr(figures.plt.Figure, "savefig", _disk_full)
    assert main(["run", "--out", str(tmp_path), "--no-video", "--duration", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "disk is full" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_full_disk_while_recording_stops_the_run_at_once(tmp_path, monkeypatch, capsys):
    import terramj.viz.video as video

    calls = []

    def full(self, physics):
        calls.append(physics.data.time)
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(video.VideoRecorder, "__call__", full)
    assert main(["run", "--out", str(tmp_path), "--duration", "20"]) == 1
    assert "disk is full" in capsys.readouterr().err
    assert len(calls) == 1  # found at the first frame, not at the end
    assert not (tmp_path / "metrics.json").exists() and not (tmp_path / "run.mp4").exists()


# 6. the minimap's trail is a layer: a frame's cost does not grow with the run
def test_minimap_trail_layer_equals_a_full_redraw():
    from terramj.viz.video import MINIMAP, TRAIL_COLOUR, VideoRecorder

    env = tasks.load("rover", "navigate_dynamic", task_kwargs={"random": 0})
    env.reset()
    physics = env.physics
    rec = VideoRecorder.__new__(VideoRecorder)  # the drawing part, without ffmpeg
    rec.physics, rec.world = physics, physics.world
    rec._background = np.zeros((MINIMAP, MINIMAP, 3), dtype=np.uint8)
    rec._centre, rec._half = np.array([52.5, 52.5]), 60.0
    rec._map = rec._background.copy()
    rng = np.random.default_rng(0)
    points = rng.uniform(0, 105, (500, 2))
    for p in points:  # what each frame adds
        rec._mark(p)
    img = rec._minimap()
    expected = np.zeros((MINIMAP, MINIMAP), dtype=bool)
    for p in points:  # the old full redraw of the trail
        u, v = rec._to_pixel(p)
        expected[max(v, 0) : v + 1, max(u, 0) : u + 1] = True
    trail = np.all(img == TRAIL_COLOUR, axis=-1)
    # the rover (blue) and the moving obstacles (red) are drawn over the trail
    drawn_over = np.all(img == (0, 90, 255), axis=-1) | np.all(img == (200, 0, 0), axis=-1)
    assert drawn_over.sum() < 200
    np.testing.assert_array_equal(trail[~drawn_over], expected[~drawn_over])


# 7. same seed, same numbers: a fresh compile equals a cached one
@pytest.mark.slow
def test_first_run_equals_later_runs(tmp_path):
    script = textwrap.dedent("""
        import numpy as np
        from terramj import tasks
        env = tasks.load("rover", "drive", task_kwargs={"random": 0})
        env.reset()
        for a in np.random.default_rng(0).uniform(-1, 1, (150, 2)):
            env.step(a)
        print(repr(env.physics.data.qpos.tolist()), repr(env.physics.coupling.state.tolist()))
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    runs = [
        subprocess.run(
            [sys.executable, "-c", script],
            capture_output=True,
            text=True,
            env=env,
            check=True,
            cwd=tmp_path,
        ).stdout
        for _ in range(2)
    ]
    assert runs[0] == runs[1]
    assert any((tmp_path / "numba").rglob("*.nbc"))  # the second run did load a cache


# 8. progress and help
def test_progress_never_goes_back_and_ends_full_off_a_terminal():
    import io

    from terramj.cli.progress import Progress

    stream = io.StringIO()
    bar = Progress("simulate", stream=stream)
    for done in (0.0, 0.15, 0.31, 0.22, 0.58, 0.4, 0.97, 1.0):
        bar(done, 1.0)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    percents = [int(line.split("]")[1].split("%")[0]) for line in lines]
    assert percents == sorted(percents) and percents[-1] == 100
    assert len(lines) <= 11


@pytest.mark.slow
def test_run_progress_reaches_100_percent_with_duration(tmp_path):
    proc = terramj("run", "--out", str(tmp_path), "--no-video", "--duration", "1")
    assert proc.returncode == 0
    assert proc.stderr.strip().splitlines()[-1].split("]")[1].strip().startswith("100%")
    assert "plan" in proc.stdout.splitlines()[0]


def test_help_lists_the_valid_names_and_version():
    proc = terramj("run", "--help")
    for name in ("seed_sand", "cmu_sand", "eismc_rbf", "kanayama", "reference", "random"):
        assert name in proc.stdout
    version = terramj("--version")
    assert version.returncode == 0 and version.stdout.startswith("terramj ")


# 9. plan-bench says up front what it leaves out
def test_plan_bench_names_missing_baselines(tmp_path, monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name in ("pyswarms", "ompl") else real(name, *a),
    )
    from terramj.planning.bench import missing_baselines

    assert set(missing_baselines()) == {"pyswarms", "pyswarms_corridor", "ompl_rrtstar"}
    out = tmp_path / "pb.json"
    assert main(["plan-bench", "--out", str(out), "--fields", "1", "--ompl-seconds", "0.1"]) == 0
    captured = capsys.readouterr()
    assert "pyswarms left out" in captured.err and 'pip install ".[bench]"' in captured.err
    assert "of 0 fields" not in captured.out


# 10. tasks.load and env.step
@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"time_limit": 0}, "time_limit"),
        ({"time_limit": -1}, "time_limit"),
        ({"time_limit": math.nan}, "time_limit"),
        ({"random": -1}, "random"),
        ({"random": 1.5}, "random"),
        ({"random": 2**32}, "random"),
    ],
)
@pytest.mark.parametrize("task", ["drive", "navigate_dynamic", "follow_path"])
def test_bad_task_kwargs_name_the_field(task, kwargs, match):
    with pytest.raises(ValueError, match=match):
        tasks.load("rover", task, task_kwargs=kwargs)


@pytest.mark.parametrize("action", [[1.0], [1.0, 0.5, 0.2], [np.nan, 0.0]])
def test_step_rejects_a_wrong_action(action):
    env = tasks.load("rover", "drive", task_kwargs={"random": 0})
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(action)


# 11. the wheel model's inputs
def test_wheel_model_rejects_nan_load_and_absurd_quadrature():
    soil, wheel = PRESETS["seed_sand"], Wheel(0.25, 0.15)
    with pytest.raises(ValueError, match="load must be finite"):
        static_sinkage(soil, wheel, load=math.nan)
    with pytest.raises(ValueError, match="points"):
        wheel_forces(soil, wheel, 0.02, 0.1, points=100000)


# 12. the threaded batch is chosen only when it is faster
def test_batch_kernel_falls_back_to_serial_when_threads_are_slower(monkeypatch):
    import terramj.physics.terramechanics as tm

    soil, wheel = PRESETS["seed_sand"], Wheel(0.25, 0.15)
    h = np.full(4096, 0.02)
    slip = np.linspace(-0.5, 0.9, 4096)
    reference = wheel_forces(soil, wheel, h[:10], slip[:10]).fx
    serial = tm.forces_into

    def slow_parallel(*args):
        time.sleep(0.05)  # a machine whose cores are taken
        serial(*args)

    monkeypatch.setattr(tm, "forces_into_parallel", slow_parallel)
    monkeypatch.setattr(tm, "_CHOICE", {"parallel": None, "time": -math.inf})
    monkeypatch.setattr(tm.numba, "get_num_threads", lambda: 2)
    out = wheel_forces(soil, wheel, h, slip)
    assert tm._CHOICE["parallel"] is False
    np.testing.assert_array_equal(out.fx[:10], reference)
    calls = []
    monkeypatch.setattr(tm, "forces_into_parallel", lambda *a: calls.append(1))
    wheel_forces(soil, wheel, h, slip)
    assert calls == []  # the serial choice holds for the next batches


def test_an_interruption_inside_a_compiled_kernel_is_still_an_interruption():
    """A signal handler's exception raised while a numba dispatcher returns reaches Python
    as a SystemError caused by it (seen in CI under SIGTERM): the command line maps it to
    the interruption's exit status, and leaves any other SystemError alone."""
    from terramj.cli.outcomes import Terminated
    from terramj.cli.outcomes import interrupted_status as _interrupted_status
    from terramj.cli.outcomes import interruption as _interruption

    try:
        try:
            raise Terminated()
        except Terminated as signal_exc:
            raise SystemError("returned a result with an exception set") from signal_exc
    except SystemError as exc:
        assert _interrupted_status(_interruption(exc)) == 143
    assert _interruption(SystemError("a real one")) is None


@pytest.mark.parametrize("signalled", [True, False])
def test_what_ray_raises_after_a_sigterm_is_the_sigterm(monkeypatch, signalled):
    """Ray's core, stopped by a SIGTERM, may swallow the handler's exception and raise an
    error of its own (a RuntimeError of a worker shutting down), and fail again in
    ``ray.shutdown``: after a SIGTERM the run ends as the SIGTERM (the caller's handler's
    exception, exit status 143), the same error without one stays the error (exit 1). A
    stand-in for Ray's module, which raises as that core would."""
    import types

    from terramj.benchmark.executor import run_tasks
    from terramj.cli.outcomes import Terminated, on_sigterm

    def wait(pending, num_returns):
        if signalled:
            try:
                signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)  # the signal comes
            except BaseException:
                pass  # and Ray's core swallows its handler's exception
        raise RuntimeError("the core worker is shutting down")

    def shutdown():
        if signalled:
            raise RuntimeError("the core worker has gone")

    fake = types.SimpleNamespace(
        is_initialized=lambda: False,
        init=lambda **options: None,
        shutdown=shutdown,
        remote=lambda **options: lambda f: types.SimpleNamespace(remote=lambda *a: object()),
        wait=wait,
        cancel=lambda ref, force: None,
        get=lambda ref: None,
    )
    monkeypatch.setitem(sys.modules, "ray", fake)
    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        expected = Terminated if signalled else RuntimeError
        with pytest.raises(expected):
            run_tasks(pow, [(2, 3), (3, 2)], workers=2, backend="ray")
        assert signal.getsignal(signal.SIGTERM) is on_sigterm  # the caller's handler back
    finally:
        signal.signal(signal.SIGTERM, previous)


# 11. the video's frames are drawn on a thread of their own, from a snapshot of the state
def test_the_painter_draws_the_frame_the_run_would_draw():
    """A frame of the painter (a copy of the model, the state and the ruts patch sent to
    its thread) against the run's own render of the same state, on a deformable terrain
    after 3 s of driving: equal within a tolerance (the same renderer and scene; the rover
    moved by 5 cm gives a mean difference of 3.7 and 9 % of the pixels off by more than 8)."""
    from terramj.viz.video import MINIMAP, Painter

    env = tasks.load("rover", "navigate_terrain", task_kwargs={"random": 1})
    env.reset()
    for _ in range(150):
        env.step([0.8, 0.6])
    physics = env.physics
    assert physics.ruts_patch() is not None
    minimap = np.full((MINIMAP, MINIMAP, 3), 77, dtype=np.uint8)
    painter = Painter(physics, 320, 240)
    try:
        drawn = painter.draw(Painter.state(physics, minimap)).result()
    finally:
        painter.close()
    own = physics.render(240, 320, camera_id="chase").copy()
    own[4 : 4 + MINIMAP, -4 - MINIMAP : -4] = minimap
    diff = np.abs(drawn.astype(int) - own.astype(int))
    assert drawn.shape == own.shape == (240, 320, 3)
    assert diff.mean() < 0.5 and np.mean(diff.max(axis=-1) > 8) < 0.001
    assert own.std() > 10  # a real picture, not a blank one


def test_the_run_does_not_wait_for_its_frames_yet_keeps_them_in_order(tmp_path, monkeypatch):
    """Frames are drawn and written behind the run: with a painter slower than the
    simulation the run goes on until BACKLOG frames wait, then waits for the oldest; every
    frame reaches the file, in the order of the states it was drawn from (each frame here is
    one grey level that says its state's time)."""
    import terramj.viz.video as video

    monkeypatch.setattr(video, "BACKLOG", 3)
    state_times = []

    def grey(self, state):
        time.sleep(0.03)  # slower than the simulation's 4 steps a frame
        state_times.append(state["time"])
        level = 40 + int(round(state["time"] / recorder.period)) * 12
        return np.full((self.height, self.width, 3), level, dtype=np.uint8)

    monkeypatch.setattr(video.Painter, "_draw", grey)
    env = tasks.load("rover", "navigate_dynamic", task_kwargs={"random": 0})
    env.reset()
    physics = env.physics
    recorder = video.VideoRecorder(tmp_path / "v.mp4", physics, physics.world, speed=0.6)
    waiting = []
    steps = int(round(recorder.period / physics.timestep()))
    for _ in range(15):
        recorder(physics)  # 15 frames, one a period (0.02 s of simulation)
        waiting.append(len(recorder._sent))
        for _ in range(steps):
            physics.step()
    recorder.close()
    assert max(waiting) <= video.BACKLOG + 1  # the run waited once the backlog was full
    assert max(waiting) >= 2  # and did not wait before: frames were still being drawn
    assert state_times == sorted(state_times) and len(state_times) == 15
    frames = video.read(tmp_path / "v.mp4")
    levels = frames.reshape(len(frames), -1).mean(axis=1)
    assert len(frames) == recorder.frames == 15
    np.testing.assert_allclose(levels, 40 + 12 * np.arange(15), atol=3)

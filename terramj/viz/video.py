"""Offscreen video of a run: the chase camera with an overhead minimap.

Frames are streamed (never held in memory) to ffmpeg through imageio-ffmpeg, which ships
the binary, so no system package is needed, and starts ffmpeg in its own process group: a
Ctrl-C in the terminal reaches terramj only, which then closes the file properly. Shadows
are switched off for the video: with Mesa's software renderer they cost three times the
frame time.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import copy
import errno
import functools
import math
import os
import signal
import tempfile
import threading

import numpy as np

WIDTH, HEIGHT, FPS = 640, 480, 30
MINIMAP = 160
#: The video's frames: no multisampling (4 samples drew a frame in 29 ms with Mesa's
#: software renderer, none in 13 ms; edges lose their smoothing, nothing else changes),
#: x264's "ultrafast" preset at imageio-ffmpeg's quality 6 (x264's constant rate factor 20):
#: 2.7 ms of processor time a frame against "veryfast" at quality 7 (factor 15) 8.6 ms, for
#: a file 1.5 x the size and frames 43.6 dB from veryfast's against its own 44.2
#: (docs/performance.md). On 2 cores the encoder's time is taken from the run's.
OFFSAMPLES = 0
PRESET = "ultrafast"
QUALITY = 6
TRAIL_COLOUR = (255, 220, 0)
#: Frames that may wait to be drawn and written while the run goes on (a snapshot of the
#: state each: about 1 kB on flat ground, 40 kB with a ruts patch); past it the run waits
#: for the oldest.
BACKLOG = 2000

__all__ = [
    "VideoRecorder",
    "Painter",
    "check_rendering",
    "rendering_unavailable",
    "read",
    "show",
    "WIDTH",
    "HEIGHT",
    "FPS",
]


FIX = (
    "Install an EGL or OSMesa library (Debian: libegl1 or libosmesa6), set MUJOCO_GL=egl "
    "or osmesa, or run with --no-video."
)


def rendering_unavailable() -> str | None:
    """The message for a MUJOCO_GL whose backend cannot be loaded, else None (loads the
    backend but draws nothing: safe before any work)."""
    from terramj import tasks  # noqa: F401  (dm_control imported, its backend deferred)
    from terramj.viz.rendering import backend_problem

    problem = backend_problem()
    return f"offscreen rendering is unavailable: {problem}. {FIX}" if problem else None


def check_rendering(physics) -> str | None:
    """None if offscreen rendering works, else a message saying what to do."""
    import os

    problem = rendering_unavailable()
    if problem:
        return problem
    try:
        frame = physics.render(24, 32, camera_id="chase")
        if frame.shape != (24, 32, 3):
            raise RuntimeError("unexpected frame shape")
    except Exception as exc:  # no GL backend
        return (
            f"offscreen rendering failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r} "
            f"({type(exc).__name__}: {exc}). {FIX}"
        )
    return None


def read(path) -> np.ndarray:
    """A video's frames, (frames, height, width, 3) uint8, its ``metadata.fps`` beside them
    (mediapy, on imageio-ffmpeg's ffmpeg)."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy.read_video(str(path))


def show(path, **kwargs):
    """Show a run's video (``run.mp4``) in a notebook, at its own frame rate
    (``mediapy.show_video``; ``return_html=True`` gives the HTML instead)."""
    import mediapy

    video = read(path)
    return mediapy.show_video(video, fps=video.metadata.fps, **kwargs)


#: The signals an interruption comes by (Ctrl-C, SIGTERM).
INTERRUPTIONS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def interruptions_deferred():
    """Hold Ctrl-C and SIGTERM back while the main thread is inside the thread pools' and
    the futures' locks, and act on them when the block ends. Python runs a signal's handler
    between any two bytecodes, and an exception it raises there can leave a lock taken (the
    ``with`` statement is not safe against it): traced, a SIGTERM while a frame was handed to
    the writer's pool left the pool's semaphore taken, the writer's thread waited on it for
    ever and ``terramj run`` hung at its close instead of exiting 143. Off the main thread
    (where no handler runs) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {}
    try:
        for signum in INTERRUPTIONS:
            if signal.getsignal(signum) is not None:  # None: a handler not set from Python
                previous[signum] = signal.signal(signum, lambda s, _frame: caught.append(s))
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if caught:
            handler = previous[caught[0]]
            if callable(handler):
                handler(caught[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(caught[0])


class VideoRecorder:
    """Frame callback for ``run_experiment``: records every 1/fps s of video time.

    ``speed`` is the playback speed (2 = the video runs twice as fast as the simulation).
    """

    def __init__(self, path, physics, world, fps=FPS, speed=2.0, width=WIDTH, height=HEIGHT):
        import imageio_ffmpeg

        self.physics, self.world = physics, world
        self.width, self.height = width, height
        self.period = speed / fps
        self.next_time = 0.0
        self.frames = 0
        physics.model.light_castshadow[:] = 0
        if physics.model.vis.quality.offsamples != OFFSAMPLES:  # made with the next frame
            from terramj.viz.rendering import release

            physics.model.vis.quality.offsamples = OFFSAMPLES
            release(physics)
        self._background = physics.render(MINIMAP, MINIMAP, camera_id="overhead").copy()
        cam = physics.model.camera("overhead")  # looks straight down
        self._centre = cam.pos[:2].copy()
        self._half = float(cam.pos[2] * math.tan(math.radians(cam.fovy[0] / 2)))
        self._map = self._background.copy()  # the background with the trail drawn in
        # ffmpeg's own messages go to a log of ours, not to the terminal: a failure is then
        # said in one line, by what ffmpeg reported (a full disk, or another reason)
        self._log = tempfile.TemporaryFile()
        terminal = os.dup(2)
        try:
            os.dup2(self._log.fileno(), 2)  # ffmpeg inherits fd 2 when it starts
            self._writer = imageio_ffmpeg.write_frames(
                str(path),
                (width, height),
                fps=fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=QUALITY,
                macro_block_size=16,
                output_params=["-f", "mp4", "-preset", PRESET],
                ffmpeg_log_level="error",
            )
            self._writer.send(None)  # starts ffmpeg
        finally:
            os.dup2(terminal, 2)
            os.close(terminal)
        self._painter = Painter(physics, width, height)
        self._sender = concurrent.futures.ThreadPoolExecutor(1, "terramj-ffmpeg")
        self._sent = collections.deque()  # (drawing, writing) of frames not known written

    def _failure(self, exc: Exception) -> OSError:
        """ffmpeg stopped: an OSError that says why (ENOSPC where it ran out of disk)."""
        self._log.seek(0)
        said = self._log.read().decode(errors="replace").strip().splitlines()
        if any("No space left on device" in line or "Disk quota" in line for line in said):
            return OSError(errno.ENOSPC, "No space left on device")
        reason = said[-1] if said else str(exc).split("\n")[0]
        return OSError(errno.EPIPE, f"ffmpeg stopped: {reason}")

    def _to_pixel(self, xy):
        u = (xy[0] - self._centre[0]) / self._half * (MINIMAP / 2) + MINIMAP / 2
        v = (self._centre[1] - xy[1]) / self._half * (MINIMAP / 2) + MINIMAP / 2
        return int(round(u)), int(round(v))

    def _mark(self, xy) -> None:
        """Add a point to the trail drawn in the map (once: no frame redraws the trail)."""
        u, v = self._to_pixel(xy)
        if 0 <= u < MINIMAP and 0 <= v < MINIMAP:
            self._map[v, u] = TRAIL_COLOUR

    def _minimap(self, rover=None, moving=None):
        """The overhead map with the trail, the moving obstacles and the rover (at
        ``rover``, ``moving``: xy; where not given, where they are now). The trail is drawn
        into the map one point a frame, so a frame costs the same at any length."""
        if rover is None:
            rover, moving = self._positions(self.physics)
        img = self._map.copy()

        def dot(xy, color, r):
            u, v = self._to_pixel(xy)
            img[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1] = color

        for xy in moving:
            dot(xy, (200, 0, 0), 2)
        dot(rover, (0, 90, 255), 2)
        return img

    def _positions(self, physics):
        """The rover's and the moving obstacles' xy now (copies)."""
        pos, _ = self.world.obstacle_states(physics.data.time)
        moving = [pos[i].copy() for i, o in enumerate(self.world.obstacles) if not o.is_static]
        return physics.chassis_position()[:2].copy(), moving

    def _map_frame(self, rover, moving):
        """The minimap of a frame, on the painter's thread (frames come in order): the
        trail gets the rover's point, then the map is drawn."""
        self._mark(rover)
        return self._minimap(rover, moving)

    def __call__(self, physics) -> None:
        """Snapshot the state for a frame every period; the frame is drawn and written on
        threads of their own, so the run does not wait for it (up to ``BACKLOG`` frames).
        A failure of the writer (ffmpeg stopped by a full disk) is raised here, at the next
        frame."""
        if physics.data.time + 1e-9 < self.next_time:
            return
        self.next_time += self.period
        minimap = functools.partial(self._map_frame, *self._positions(physics))
        state = Painter.state(physics, minimap)
        with interruptions_deferred():  # the pools' locks: no interruption inside them
            drawing = self._painter.draw(state)
            self._sent.append((drawing, self._sender.submit(self._write, drawing)))
            while self._sent and (self._sent[0][1].done() or len(self._sent) > BACKLOG):
                self._sent.popleft()[1].result()

    def _write(self, drawing) -> None:
        """Send a frame to ffmpeg once drawn, on the writer's thread: an interruption,
        raised on the main thread, then never lands inside imageio-ffmpeg's writer, which
        kills ffmpeg before it writes the file's index when one does."""
        frame = drawing.result()
        try:
            self._writer.send(frame)
        except OSError as exc:
            raise self._failure(exc) from None
        self.frames += 1

    def close(self, flush: bool = True) -> None:
        """Finish the file (ffmpeg writes the index) after the frames still being drawn and
        written (``flush``: their failure is raised; an interrupted run passes False: what
        was written is kept, the frames not yet written are left out); a second call does
        nothing."""
        sent, self._sent = self._sent, collections.deque()
        writer = self._writer
        try:
            if not flush:
                for drawing, written in sent:  # those not started
                    written.cancel()
                    drawing.cancel()
            for _, written in sent:
                try:
                    written.result()
                except Exception:  # a write that failed, or was cancelled
                    if flush:
                        raise
        finally:
            self._painter.close()
            self._sender.shutdown(wait=True)
            self._writer = None
            if writer is not None:
                try:
                    writer.close()
                except (OSError, RuntimeError) as exc:
                    raise self._failure(exc) from None
                finally:
                    self._log.close()


class Painter:
    """Draws the chase camera's frames on a thread of its own, from a copy of the model
    and a snapshot of the state (:meth:`state`), while the simulation goes on: MuJoCo's
    renderer releases the interpreter lock, so the frame and the next control steps share
    the two cores instead of taking turns. Its dm_control Physics renders exactly as the
    run's would (the same backend and code); the ruts patch travels with the state."""

    def __init__(self, physics, width, height, camera="chase"):
        from terramj.viz.rendering import backend_problem

        problem = backend_problem()  # loaded here, before the thread draws with it
        if problem:
            raise RuntimeError(f"offscreen rendering is unavailable: {problem}")
        self._model = copy.copy(physics.model.ptr)  # the run's model goes on changing
        self.width, self.height, self.camera = width, height, camera
        self._physics = self._camera = None  # made on the painter's thread (its GL context)
        self._pool = concurrent.futures.ThreadPoolExecutor(1, "terramj-frames")

    @staticmethod
    def state(physics, minimap) -> dict:
        """What a frame needs of the run now: positions, mocap poses, time, ruts, minimap."""
        d = physics.data
        ruts = physics.ruts_patch() if hasattr(physics, "ruts_patch") else None
        return dict(
            time=float(d.time),
            qpos=d.qpos.copy(),
            mocap_pos=d.mocap_pos.copy(),
            mocap_quat=d.mocap_quat.copy(),
            ruts=ruts,
            minimap=minimap,
        )

    def draw(self, state):
        """A future of the frame (height, width, 3) uint8 of ``state``."""
        return self._pool.submit(self._draw, state)

    def _draw(self, state) -> np.ndarray:
        import mujoco

        if self._physics is None:
            from dm_control.mujoco import Physics as Plain
            from dm_control.mujoco import engine, wrapper

            self._physics = Plain.from_model(wrapper.MjModel(self._model))
            # one camera for every frame: dm_control's render makes a camera, and its
            # scene, at each call (about 1 ms a frame)
            self._camera = engine.Camera(self._physics, self.height, self.width, self.camera)
        physics = self._physics
        data = physics.data
        data.time = state["time"]
        data.qpos[:] = state["qpos"]
        data.mocap_pos[:] = state["mocap_pos"]
        data.mocap_quat[:] = state["mocap_quat"]
        mujoco.mj_forward(physics.model.ptr, data.ptr)
        if state["ruts"] is not None:
            from terramj.tasks.physics import apply_ruts

            contexts = physics._contexts
            apply_ruts(physics.model.ptr, contexts, state["ruts"], data)
        frame = np.ascontiguousarray(self._camera.render())
        minimap = state["minimap"]  # a picture, or what draws it (on this thread)
        frame[4 : 4 + MINIMAP, -4 - MINIMAP : -4] = minimap() if callable(minimap) else minimap
        return frame

    def close(self) -> None:
        """Free the painter's GL context on its thread, then end the thread."""
        from terramj.viz.rendering import release

        physics, self._physics, self._camera = self._physics, None, None
        if physics is not None:
            self._pool.submit(release, physics).result()
        self._pool.shutdown(wait=True)

"""Offscreen video of a run: the chase camera with an overhead minimap.

Frames are streamed (never held in memory) to ffmpeg through imageio-ffmpeg, which ships
the binary, so no system package is needed, and starts ffmpeg in its own process group: a
Ctrl-C in the terminal reaches terramj only, which then closes the file properly. Shadows
are switched off for the video: with Mesa's software renderer they cost three times the
frame time.
"""

from __future__ import annotations

import concurrent.futures
import copy
import errno
import math
import os
import tempfile

import numpy as np

WIDTH, HEIGHT, FPS = 640, 480, 30
MINIMAP = 160
#: The video's frames: no multisampling (4 samples drew a frame in 29 ms with Mesa's
#: software renderer, none in 13 ms; edges lose their smoothing, nothing else changes)
#: and x264's "veryfast" preset (the default "medium" kept a core busy beside the run).
OFFSAMPLES = 0
PRESET = "veryfast"
TRAIL_COLOUR = (255, 220, 0)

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
                quality=7,
                macro_block_size=16,
                output_params=["-f", "mp4", "-preset", PRESET],
                ffmpeg_log_level="error",
            )
            self._writer.send(None)  # starts ffmpeg
        finally:
            os.dup2(terminal, 2)
            os.close(terminal)
        self._painter, self._drawing = Painter(physics, width, height), None
        self._sender = concurrent.futures.ThreadPoolExecutor(1, "terramj-ffmpeg")
        self._sent = None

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

    def _minimap(self):
        """The overhead map with the trail, the moving obstacles and the rover. The trail is
        drawn into the map one point a frame, so a frame costs the same at any length."""
        img = self._map.copy()
        t = self.physics.data.time

        def dot(xy, color, r):
            u, v = self._to_pixel(xy)
            img[max(v - r, 0) : v + r + 1, max(u - r, 0) : u + r + 1] = color

        pos, _ = self.world.obstacle_states(t)
        for i, o in enumerate(self.world.obstacles):
            if not o.is_static:
                dot(pos[i], (200, 0, 0), 2)
        dot(self.physics.chassis_position()[:2], (0, 90, 255), 2)
        return img

    def __call__(self, physics) -> None:
        if physics.data.time + 1e-9 < self.next_time:
            return
        self.next_time += self.period
        self._mark(physics.chassis_position()[:2])
        state = Painter.state(physics, self._minimap())
        drawn, self._drawing = self._drawing, self._painter.draw(state)
        if drawn is not None:  # the frame before, drawn while the run went on
            self._send(drawn.result())

    def _send(self, frame) -> None:
        """Hand a frame to the writer's thread, once the one before is written (its
        failure, ffmpeg stopped by a full disk, is raised here)."""
        sent, self._sent = self._sent, None
        if sent is not None:
            sent.result()
        self._sent = self._sender.submit(self._write, frame)

    def _write(self, frame) -> None:
        """Send a frame to ffmpeg, on the writer's thread: an interruption, raised on the
        main thread, then never lands inside imageio-ffmpeg's writer, which kills ffmpeg
        before it writes the file's index when one does."""
        try:
            self._writer.send(frame)
        except OSError as exc:
            raise self._failure(exc) from None
        self.frames += 1

    def close(self, flush: bool = True) -> None:
        """Finish the file (ffmpeg writes the index) after the frames still being drawn and
        written (``flush``: their failure is raised; an interrupted run passes False: what
        was written is kept, the frame in the painter left out); a second call does
        nothing."""
        drawing, self._drawing = self._drawing, None
        writer = self._writer
        try:
            if drawing is not None and flush:
                self._send(drawing.result())
            sent, self._sent = self._sent, None
            if sent is not None:
                try:
                    sent.result()
                except OSError:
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
        self._physics = None  # made on the painter's thread: its GL context lives there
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
            from dm_control.mujoco import wrapper

            self._physics = Plain.from_model(wrapper.MjModel(self._model))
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
        frame = physics.render(self.height, self.width, camera_id=self.camera)
        frame = np.ascontiguousarray(frame)
        frame[4 : 4 + MINIMAP, -4 - MINIMAP : -4] = state["minimap"]
        return frame

    def close(self) -> None:
        """Free the painter's GL context on its thread, then end the thread."""
        from terramj.viz.rendering import release

        physics, self._physics = self._physics, None
        if physics is not None:
            self._pool.submit(release, physics).result()
        self._pool.shutdown(wait=True)

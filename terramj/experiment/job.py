"""``terramj run``: the reference scenario end to end, with metrics, figures and a video.

Plans with CAPSO, follows with the chosen controller among moving obstacles with the
disturbance on (``experiment.run_experiment``), then writes into the output folder:
``run.mp4`` (unless ``--no-video``), the figures (``viz.figures``) and, last, ``metrics.json``.
metrics.json is written atomically once everything else is done. An interrupted or failed
run leaves none, and a stale one from an earlier run is removed before any work starts.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys
import time

__all__ = ["run_job", "OUTPUTS"]


#: What ``terramj run`` writes into its folder (``outdir.claim`` refuses or, with --force,
#: removes an earlier run's files of these names).
OUTPUTS = ("metrics.json", "run.mp4", "run.interrupted.mp4", "fig*.png", "wheels_*.png")


def _write_failed(what, exc) -> RuntimeError:
    from terramj.util.outdir import write_error_reason

    return RuntimeError(f"writing {what} failed: {write_error_reason(exc)}")


class _Video:
    """``run.mp4`` of a run, recorded as it goes: the frame callback of ``run_experiment``
    (the recorder made, and rendering checked, at the first frame), written under a
    temporary name until :meth:`keep`."""

    def __init__(self, out: pathlib.Path, speed: float):
        from terramj.util.outdir import atomic_path

        self.out, self.speed, self.recorder = out, speed, None
        self.part = atomic_path(out / "run.mp4")
        self.failed = False  # the file could not be written: nothing of it is kept

    def __call__(self, physics) -> None:
        if self.recorder is None:
            from terramj.viz.video import VideoRecorder, check_rendering

            problem = check_rendering(physics)
            if problem:
                raise RuntimeError(problem)
            self.recorder = VideoRecorder(self.part, physics, physics.world, speed=self.speed)
        try:
            self.recorder(physics)
        except OSError as exc:  # ffmpeg stopped: a full disk, found at the frame
            self.failed = True
            raise _write_failed("run.mp4", exc) from None

    def close(self, finished: bool) -> None:
        """Close the file; an interrupted run's video is kept, playable, under a name that
        claims no success (``run.interrupted.mp4``); a file that could not be written (a full
        disk) is removed, so that nothing unplayable is left and the folder stays usable."""
        if self.recorder is not None:
            from terramj.viz.rendering import release

            release(self.recorder.physics)  # no frame is drawn after the run
            try:
                self.recorder.close(flush=finished)
            except OSError as exc:
                self.failed = True
                if finished:
                    self.discard()
                    raise _write_failed("run.mp4", exc) from None
        if self.failed:
            self.discard()
        elif not finished and self.part.exists():
            os.replace(self.part, self.out / "run.interrupted.mp4")

    def metrics(self):
        """metrics.json's ``video`` entry (None: no video)."""
        if self.recorder is None:
            return None
        return {
            "path": "run.mp4",
            "frames": self.recorder.frames,
            "fps": 30,
            "playback_speed": self.speed,
        }

    def keep(self) -> None:
        if self.recorder is not None:
            os.replace(self.part, self.out / "run.mp4")

    def discard(self) -> None:
        self.part.unlink(missing_ok=True)


def run_job(out_dir, config, video=True, video_speed=2.0, stream=None, progress=None) -> dict:
    """Run ``config`` (an ExperimentConfig) into ``out_dir`` (claimed by the caller, see
    ``outdir.claim``); ``progress(done, total)`` as the run goes.

    ``RuntimeError`` for a failure the user can act on (rendering, a full disk); an
    interruption (KeyboardInterrupt) propagates after the video is closed, playable, as
    ``run.interrupted.mp4``. metrics.json is written last and only on success.
    """
    from terramj.experiment import run_experiment
    from terramj.viz.video import rendering_unavailable

    problem = rendering_unavailable() if video else None
    if problem:  # before any work, not at the first frame
        raise RuntimeError(problem)
    stream = stream or sys.stdout
    out = pathlib.Path(out_dir)
    (out / "metrics.json").unlink(missing_ok=True)  # no old success next to a new attempt
    recording = _Video(out, video_speed) if video else None
    wall0 = time.perf_counter()
    duration = config.duration
    stream.write(
        f"plan       CAPSO on the {config.layout} layout (seed {config.seed}), then simulate "
        f"{'until the goal' if duration is None else f'{duration:g} s'}\n"
    )
    stream.flush()
    finished = False
    try:
        result = run_experiment(config, frame_callback=recording, progress=progress)
        finished = True
    finally:
        if hasattr(progress, "close"):  # a bar ends its line before anything else is said
            progress.close()
        if recording is not None and not finished:
            recording.close(False)
    try:
        metrics = _write_results(out, result, recording, wall0, stream)
    except BaseException:  # an interruption (or a failure) while the figures are drawn
        if recording is not None:
            recording.close(False)  # what was written is kept (a second close does nothing)
        raise
    _summary(stream, out, metrics)
    return metrics


def _write_results(out, result, recording, wall0, stream) -> dict:
    """The figures (drawn while the video's last frames are: they wait on threads of their
    own), the video finished and moved into place and, last, metrics.json. A video that
    cannot be finished (a full disk) takes the figures with it: nothing is left."""
    from terramj.util.outdir import write_atomic
    from terramj.viz.figures import save_figures

    tic = time.perf_counter()
    figures = []
    try:
        figures = save_figures(result, out)
        if recording is not None:
            try:
                recording.close(True)
            except RuntimeError:
                for path in figures:
                    path.unlink(missing_ok=True)
                raise
        metrics = dict(result.metrics)
        metrics["wall_time_s"] = time.perf_counter() - wall0
        metrics["video"] = recording.metrics() if recording is not None else None
        metrics["figures"] = [p.name for p in figures]
        if recording is not None:
            recording.keep()
        text = json.dumps(metrics, indent=2, allow_nan=False)
        write_atomic(out / "metrics.json", lambda p: p.write_text(text))
    except OSError as exc:
        if recording is not None:
            recording.discard()
        raise _write_failed(f"the results into {out}", exc) from None
    stream.write(f"figures    {len(figures)} PNG files in {time.perf_counter() - tic:.1f} s\n")
    return metrics


def _summary(stream, out, m) -> None:
    stream.write(
        f"summary    {m['controller']} on {m['soil']}, seed {m['seed']}: goal "
        f"{'reached' if m['reached_goal'] else 'NOT reached'} in {m['sim_time_s']:.1f} s, "
        f"rms X {m['rms_x_m']:.3f} m, rms Y {m['rms_y_m']:.3f} m, collisions {m['collisions']}, "
        f"min clearance {m['min_clearance_m']:.2f} m, n {m['estimates']['n']['final']:.3f} "
        f"(true {m['estimates']['n']['true']}), wall {m['wall_time_s']:.1f} s\n"
        f"wrote      {out}/metrics.json" + (", run.mp4" if m["video"] else "") + ", figures\n"
    )

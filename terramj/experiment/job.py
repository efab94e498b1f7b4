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

__all__ = ["run_job", "Progress"]


class Progress:
    """A progress bar on stderr that never goes backward.

    On a terminal it redraws one line; elsewhere (a log file, CI) it writes a line at each
    tenth, so that logs are not flooded with carriage returns.
    """

    def __init__(self, label: str, stream=None, width: int = 30):
        self.label, self.stream, self.width = label, stream or sys.stderr, width
        self.start = time.perf_counter()
        self.fraction = 0.0
        self._shown = -1
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, done: float, total: float) -> None:
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        self.fraction = max(self.fraction, fraction)
        step = int(100 * self.fraction) if self._tty else 10 * int(10 * self.fraction)
        if step == self._shown:
            return
        self._shown = step
        filled = int(self.width * self.fraction)
        elapsed = time.perf_counter() - self.start
        line = (
            f"{self.label:<10} [{'#' * filled}{'.' * (self.width - filled)}] "
            f"{int(100 * self.fraction):3d}% {elapsed:5.1f} s"
        )
        self.stream.write(f"\r{line}" if self._tty else f"{line}\n")
        self.stream.flush()

    def close(self) -> None:
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()


#: What ``terramj run`` writes into its folder (``outdir.claim`` refuses or, with --force,
#: removes an earlier run's files of these names).
OUTPUTS = ("metrics.json", "run.mp4", "run.interrupted.mp4", "fig*.png", "wheels_*.png")


def _write_failed(what, exc) -> RuntimeError:
    from terramj.util.outdir import write_error_reason

    return RuntimeError(f"writing {what} failed: {write_error_reason(exc)}")


def run_job(
    out_dir,
    controller="eismc_rbf",
    soil="seed_sand",
    seed=0,
    layout="reference",
    video=True,
    duration=None,
    video_speed=2.0,
    stream=None,
    disturbance="default",
    speed=None,
    governor=True,
    terrain=None,
) -> dict:
    """Run the job into ``out_dir`` (claimed by the caller, see ``outdir.claim``).

    ``RuntimeError`` for a failure the user can act on (rendering, a full disk); an
    interruption (KeyboardInterrupt) propagates after the video is closed, playable, as
    ``run.interrupted.mp4``. metrics.json is written last and only on success.
    """
    from terramj.experiment import ExperimentConfig, run_experiment
    from terramj.util.outdir import atomic_path, write_atomic
    from terramj.vehicle.rover import NOMINAL_SPEED
    from terramj.viz.figures import save_figures
    from terramj.viz.video import rendering_unavailable

    problem = rendering_unavailable() if video else None
    if problem:  # before any work, not at the first frame
        raise RuntimeError(problem)
    stream = stream or sys.stdout
    out = pathlib.Path(out_dir)
    metrics_path = out / "metrics.json"
    if metrics_path.exists():
        metrics_path.unlink()  # never leave an old success next to a new attempt
    config = ExperimentConfig(
        controller=controller,
        soil=soil,
        seed=seed,
        layout=layout,
        duration=duration,
        disturbance=disturbance,
        speed=NOMINAL_SPEED if speed is None else speed,
        governor=governor,
        terrain=terrain,
    )
    video_path, video_part = out / "run.mp4", atomic_path(out / "run.mp4")
    recorder, progress = None, Progress("simulate")
    wall0 = time.perf_counter()

    def frames(physics):
        nonlocal recorder
        if recorder is None:
            from terramj.viz.video import VideoRecorder, check_rendering

            problem = check_rendering(physics)
            if problem:
                raise RuntimeError(problem)
            recorder = VideoRecorder(video_part, physics, physics.world, speed=video_speed)
        try:
            recorder(physics)
        except OSError as exc:  # ffmpeg stopped: a full disk, found at the frame
            raise _write_failed("run.mp4", exc) from None

    stream.write(
        f"plan       CAPSO on the {layout} layout (seed {seed}), then simulate "
        f"{'until the goal' if duration is None else f'{duration:g} s'}\n"
    )
    stream.flush()
    finished = False
    try:
        result = run_experiment(config, frame_callback=frames if video else None, progress=progress)
        finished = True
    finally:
        progress.close()
        if recorder is not None:
            try:
                recorder.close()
            except OSError as exc:
                video_part.unlink(missing_ok=True)
                if finished:
                    raise _write_failed("run.mp4", exc) from None
        if not finished and video_part.exists():
            # keep what was recorded, playable, under a name that claims no success
            os.replace(video_part, out / "run.interrupted.mp4")
    tic = time.perf_counter()
    try:
        figures = save_figures(result, out)
        metrics = dict(result.metrics)
        metrics["wall_time_s"] = time.perf_counter() - wall0
        metrics["video"] = (
            {"path": "run.mp4", "frames": recorder.frames, "fps": 30, "playback_speed": video_speed}
            if recorder is not None
            else None
        )
        metrics["figures"] = [p.name for p in figures]
        if recorder is not None:
            os.replace(video_part, video_path)
        text = json.dumps(metrics, indent=2, allow_nan=False)
        write_atomic(metrics_path, lambda p: p.write_text(text))
    except OSError as exc:
        video_part.unlink(missing_ok=True)
        raise _write_failed(f"the results into {out}", exc) from None
    stream.write(f"figures    {len(figures)} PNG files in {time.perf_counter() - tic:.1f} s\n")
    m = metrics
    stream.write(
        f"summary    {m['controller']} on {m['soil']}, seed {m['seed']}: goal "
        f"{'reached' if m['reached_goal'] else 'NOT reached'} in {m['sim_time_s']:.1f} s, "
        f"rms X {m['rms_x_m']:.3f} m, rms Y {m['rms_y_m']:.3f} m, collisions {m['collisions']}, "
        f"min clearance {m['min_clearance_m']:.2f} m, n {m['estimates']['n']['final']:.3f} "
        f"(true {m['estimates']['n']['true']}), wall {m['wall_time_s']:.1f} s\n"
        f"wrote      {out}/metrics.json" + (", run.mp4" if recorder else "") + ", figures\n"
    )
    return metrics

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


def run_job(out_dir, config, video=True, video_speed=2.0, stream=None, progress=None) -> dict:
    """Run ``config`` (an ExperimentConfig) into ``out_dir`` (claimed by the caller, see
    ``outdir.claim``); ``progress(done, total)`` as the run goes.

    ``RuntimeError`` for a failure the user can act on (rendering, a full disk); an
    interruption (KeyboardInterrupt) propagates after the video is closed, playable, as
    ``run.interrupted.mp4``. metrics.json is written last and only on success.
    """
    from terramj.experiment import run_experiment
    from terramj.util.outdir import atomic_path, write_atomic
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
    video_path, video_part = out / "run.mp4", atomic_path(out / "run.mp4")
    recorder = None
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

    duration = config.duration
    stream.write(
        f"plan       CAPSO on the {config.layout} layout (seed {config.seed}), then simulate "
        f"{'until the goal' if duration is None else f'{duration:g} s'}\n"
    )
    stream.flush()
    finished = False
    try:
        result = run_experiment(config, frame_callback=frames if video else None, progress=progress)
        finished = True
    finally:
        if hasattr(progress, "close"):  # a bar ends its line before anything else is said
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

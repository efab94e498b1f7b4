"""terramj run: every file written, bad input, interrupted runs."""

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from terramj.cli import main
from terramj.viz.figures import FIGURES

pytestmark = pytest.mark.slow  # every test here runs `terramj run`


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["run", "--out", str(out), "--duration", "6"]) == 0
    return out


def test_run_writes_metrics_figures_and_video(short_run):
    metrics = json.loads((short_run / "metrics.json").read_text())
    for key in (
        "reached_goal",
        "final_distance_m",
        "rms_x_m",
        "rms_y_m",
        "min_clearance_m",
        "collisions",
        "path_length_m",
        "planner_time_s",
        "sim_time_s",
        "wall_time_s",
    ):
        assert key in metrics
    assert set(metrics["estimates"]) >= {"n", "c", "disturbance_within_10pct"}
    assert metrics["sim_time_s"] == pytest.approx(6.0, abs=0.05)
    for name in FIGURES:
        img = np.asarray(Image.open(short_run / f"{name}.png").convert("L"), dtype=float)
        assert img.shape[0] > 200 and img.std() > 10.0, name  # not blank
    from terramj.viz.video import read, show

    video = read(short_run / "run.mp4")  # read back with mediapy
    frames = len(video)
    period = 2.0 / 30.0  # playback twice real time
    expected = int(metrics["sim_time_s"] / period + 1e-6) + 1
    assert abs(frames - expected) <= 1 and metrics["video"]["frames"] == frames
    assert video.shape[1:] == (480, 640, 3) and video.metadata.fps == 30.0
    assert video[-1].std() > 10.0  # the last frame is a picture, not a blank
    html = show(short_run / "run.mp4", return_html=True)  # what a notebook shows
    assert "<video" in html


@pytest.mark.parametrize(
    "flag,value,valid",
    [
        ("--soil", "mud", "seed_sand"),
        ("--controller", "pid", "eismc_rbf"),
        ("--layout", "maze", "reference"),
    ],
)
def test_bad_names_exit_2_with_the_valid_list(tmp_path, flag, value, valid):
    proc = subprocess.run(
        [sys.executable, "-m", "terramj", "run", "--out", str(tmp_path), flag, value],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert valid in proc.stderr and value in proc.stderr
    assert not (tmp_path / "metrics.json").exists()


def test_unwritable_output_is_an_error_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["run", "--out", str(blocker / "sub"), "--no-video"]) == 2
    assert "cannot" in capsys.readouterr().err


def test_interrupted_run_leaves_no_metrics(tmp_path, monkeypatch, capsys):
    (tmp_path / "metrics.json").write_text('{"reached_goal": true}')  # a stale success
    import terramj.experiment

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(terramj.experiment, "run_experiment", interrupted)
    assert main(["run", "--out", str(tmp_path), "--no-video", "--force"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not (tmp_path / "metrics.json").exists()

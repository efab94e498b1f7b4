"""Nothing a user types crashes, nothing finished is lost (docs/cli.md, "When something goes
wrong"): each probe with its exact exit status and the message's key words."""

import ctypes.util
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import pytest

from terramj import tasks
from terramj.cli import main


def terramj(*args, env=None, stdout=subprocess.PIPE, timeout=300):
    """``python -m terramj ARGS`` in a fresh process (PyOpenGL's platform as a user's shell
    has it: unset, not what this test process's imports chose)."""
    full = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    return subprocess.run(
        [sys.executable, "-m", "terramj", *args],
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(full, **(env or {})),
        cwd=tempfile.gettempdir(),
        timeout=timeout,
    )


# 1. a soil the rover cannot drive on: refused, or a result
def test_a_soil_the_rover_sinks_into_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", "--out", str(out), "--soil", "snow", "--no-video"]) == 2
    err = capsys.readouterr().err
    assert "cannot drive on soil 'snow'" in err and "bearing capacity" in err
    assert not out.exists()


def test_a_soil_that_holds_the_rover_is_a_stall_in_the_metrics(tmp_path):
    """On seed_table1 the rover cannot drive away (the mobility table says so): the run
    ends, the metrics say it stalled."""
    assert main(["run", "--out", str(tmp_path), "--soil", "seed_table1", "--no-video",
                 "--duration", "12"]) == 0  # fmt: skip
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["reached_goal"] is False and metrics["failure"] == "stall"
    assert metrics["path_length_m"] < 1.0


def test_a_failed_run_of_a_benchmark_records_its_cause():
    from terramj.benchmark.conditions import run_one

    run = run_one("nominal", "eismc_rbf", 0, extra={"soil": "snow", "duration": 1.0})
    assert run["status"] == "error" and run["failure"] == "error"
    assert "cannot drive on soil 'snow'" in run["error"]


# 2. a renderer that cannot draw: one line, exit 1, before any work
@pytest.mark.slow
@pytest.mark.skipif(bool(ctypes.util.find_library("OSMesa")), reason="OSMesa is installed")
def test_a_missing_renderer_library_is_one_line_before_any_work(tmp_path):
    out = tmp_path / "never"
    proc = terramj("run", "--out", str(out), "--duration", "0.5", env={"MUJOCO_GL": "osmesa"})
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "MUJOCO_GL='osmesa' cannot be used" in lines[0] and "--no-video" in lines[0]
    assert not out.exists()


# 3. a full disk and a full standard output
def test_a_full_disk_under_the_video_leaves_nothing_and_the_folder_usable(
    tmp_path, monkeypatch, capsys
):
    """ffmpeg itself writes onto a full device (/dev/full behind the video's temporary
    name): the run says the disk is full, leaves no file, and a re-run needs no --force."""
    from terramj.util import outdir

    real = outdir.atomic_path

    def onto_a_full_disk(path):
        part = real(path)
        if part.suffix == ".mp4" and not part.is_symlink():
            part.symlink_to("/dev/full")
        return part

    monkeypatch.setattr(outdir, "atomic_path", onto_a_full_disk)
    assert main(["run", "--out", str(tmp_path), "--duration", "3"]) == 1
    err = capsys.readouterr().err
    assert "writing run.mp4 failed: the disk is full" in err and "FFMPEG" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing unplayable left
    monkeypatch.setattr(outdir, "atomic_path", real)
    assert main(["run", "--out", str(tmp_path), "--duration", "0.1", "--no-video"]) == 0


@pytest.mark.slow
def test_a_full_standard_output_is_one_line_and_exit_1():
    with open("/dev/full", "w") as full:
        proc = terramj("soils", stdout=full)
    assert proc.returncode == 1
    assert (
        proc.stderr.strip() == "terramj soils: writing to standard output failed: the disk is full"
    )


# 5. options within physics, one rule each
@pytest.mark.parametrize(
    "args,message",
    [
        (["run", "--speed", "100"], "below 15 m/s"),
        (["run", "--speed", "0"], "must be > 0"),
        (["tune", "kanayama", "--budget", "0"], "multiple of 8 and >= 16"),
        (["tune", "kanayama", "--budget", "17"], "multiple of 8 and >= 16"),
    ],
)
def test_options_beyond_physics_are_refused_with_their_limit(args, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(tmp_path / "never")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_the_speed_limit_is_the_motors_no_load_speed():
    from terramj.experiment import ExperimentConfig
    from terramj.vehicle.rover import ROVER

    no_load = ROVER.motor_stall_torque / (ROVER.motor_back_emf * ROVER.gear_ratio)  # rad/s
    assert ROVER.top_speed == pytest.approx(ROVER.wheel_radius * no_load)
    assert ROVER.top_speed == pytest.approx(15.0, rel=1e-6)  # 60 rad/s x 0.25 m
    with pytest.raises(ValueError, match="speed"):
        ExperimentConfig(speed=ROVER.top_speed)


@pytest.mark.parametrize("value", ["10", True, None, [10]])
def test_a_time_limit_must_be_a_number(value):
    with pytest.raises(ValueError, match="time_limit"):
        tasks.load("rover", "drive", task_kwargs={"time_limit": value})


# 6. nothing finished is lost
def test_a_journal_keeps_what_finished_and_ignores_a_cut_line(tmp_path):
    from terramj.benchmark.journal import Journal

    journal = Journal(tmp_path / "j.jsonl")
    journal.add(("nominal", "kanayama", 0, {}), {"status": "ok", "x": 0.1})
    journal.add(("nominal", "kanayama", 1, {}), {"status": "ok", "x": 0.2})
    with open(tmp_path / "j.jsonl", "a") as f:
        f.write('{"key": "cut sh')  # the interruption mid-line
    again = Journal(tmp_path / "j.jsonl", resume=True)
    assert again.resumed == 2
    assert again.done[Journal.key(("nominal", "kanayama", 1, {}))] == {"status": "ok", "x": 0.2}
    # the resumed journal's next line is not glued to the cut one: a third resume finds all three
    again.add(("nominal", "kanayama", 2, {}), {"status": "ok", "x": 0.3})
    assert Journal(tmp_path / "j.jsonl", resume=True).resumed == 3
    assert Journal(tmp_path / "j.jsonl").resumed == 0  # not resuming: a fresh journal


def test_a_journal_reports_what_its_file_holds(tmp_path):
    # a signal landing between a line's write and its entry in memory: the message after
    # the interruption counts what --resume will find, the file's complete lines
    from terramj.benchmark.journal import Journal

    journal = Journal(tmp_path / "j.jsonl")
    journal.add(("nominal", "kanayama", 0, {}), {"status": "ok"})
    other = Journal(tmp_path / "j.jsonl", resume=True)  # the same file, written by another
    other.add(("nominal", "kanayama", 1, {}), {"status": "ok"})
    assert (len(journal.done), journal.kept()) == (1, 2)


def test_an_interrupted_tuning_is_not_restarted_by_accident(tmp_path, capsys):
    out = tmp_path / "k.json"
    out.with_suffix(".runs.jsonl").write_text("")
    assert main(["tune", "kanayama", "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err


def test_a_folder_with_an_interrupted_comparison_suggests_resume(tmp_path, capsys):
    (tmp_path / "runs.jsonl").write_text("")
    assert main(["compare", "--out", str(tmp_path), "--seeds", "0", "--backend", "processes"]) == 2
    err = capsys.readouterr().err
    assert "--resume" in err and "--force" in err


# 4. data: refused with the file, row and column
def _csv(tmp_path, edit, name="trials.csv"):
    import csv

    from terramj.singlewheel.trials import CALIBRATION_CSV

    rows = list(csv.DictReader(CALIBRATION_CSV.open()))
    fields = list(rows[0])
    rows, fields = edit(rows, fields)
    path = tmp_path / name
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def _without_the_pull(rows, fields):
    return rows, [f for f in fields if f != "longitudinal_force_N"]


def _a_blank_sinkage(rows, fields):
    rows[1]["sinkage_mm"] = ""
    return rows, fields


@pytest.mark.parametrize("command", ["validate", "calibrate"])
@pytest.mark.parametrize(
    "edit,words",
    [
        (_without_the_pull, "lacks the columns longitudinal_force_N"),
        (_a_blank_sinkage, "row 3: column sinkage_mm is empty"),
    ],  # fmt: skip
)
def test_bad_data_is_refused_naming_file_row_and_column(command, edit, words, tmp_path, capsys):
    data = _csv(tmp_path, edit)
    out = tmp_path / ("v" if command == "validate" else "fit.json")
    assert main([command, "--data", str(data), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert words in err and "trials.csv" in err
    assert not out.exists()


def test_a_binary_file_is_refused_by_name(tmp_path, capsys):
    png = pathlib.Path(__file__).resolve().parents[1] / "docs" / "run_frame.png"
    assert main(["validate", "--data", str(png), "--out", str(tmp_path / "v")]) == 2
    err = capsys.readouterr().err
    assert "run_frame.png" in err and "not a CSV text file" in err


def test_calibrate_refuses_a_set_too_small_for_its_parameters(tmp_path, capsys):
    data = _csv(tmp_path, lambda rows, fields: (rows[:3], fields))
    assert main(["calibrate", "--data", str(data), "--out", str(tmp_path / "f.json")]) == 2
    err = capsys.readouterr().err
    from terramj.singlewheel.calibration import FREE_PARAMETERS

    # 3 rows x 3 quantities; the load residual reuses each row's sinkage, no new measurement
    assert f"9 measurements cannot identify {len(FREE_PARAMETERS)} free parameters" in err
    assert len(FREE_PARAMETERS) > 9
    assert not (tmp_path / "f.json").exists()


def test_calibrate_names_the_parameters_a_narrow_set_cannot_identify(tmp_path, capsys):
    """Trials that never brake (slip >= 0.05) carry no information on the braking peak
    shift a1_brake (W8b): its column of the Jacobian is zero."""

    def driving_only(rows, fields):
        keep = [r for r in rows if r["slip_angle_deg"] in ("0", "30") and float(r["slip"]) >= 0.05]
        return keep, fields

    data = _csv(tmp_path, driving_only)
    out = tmp_path / "f.json"
    args = ["calibrate", "--data", str(data), "--out", str(out), "--generations", "0"]
    assert main([*args, "--max-evaluations", "30"]) == 2
    err = capsys.readouterr().err
    assert "cannot identify a1_brake" in err
    assert not out.exists()


def test_an_out_that_is_a_file_is_refused_as_not_a_folder(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    assert main(["run", "--out", str(afile), "--no-video", "--duration", "0.1"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    assert afile.read_text() == "mine"

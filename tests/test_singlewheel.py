"""Single-wheel trials: reading, prediction, validate (never fits) and calibrate."""

import csv
import json
import math

import numpy as np
import pytest

from terramj.cli import main
from terramj.physics.soil import PRESETS
from terramj.singlewheel import trials as sw
from terramj.singlewheel.calibration import calibrate, repeatability
from terramj.singlewheel.validation import validate

WHEEL = sw.RIG_WHEEL


@pytest.fixture(scope="module")
def trials():
    return sw.load_trials()


def test_calibration_set_ships_with_its_license(trials):
    assert len(trials) == 108
    assert sorted(set(trials.slip_angle_deg.tolist())) == [0.0, 30.0, 60.0, 90.0]
    assert (
        "MIT" in (sw.DATA_DIR / "LICENSE").read_text()
        or "Permission is hereby granted" in (sw.DATA_DIR / "LICENSE").read_text()
    )
    assert (sw.DATA_DIR / "README.md").exists()


def test_row_kinematics_reproduce_the_sources_slip(trials):
    # V2: the source's slip is E6 on the travel speed |(V_x, V_y)| and the rim speed
    u, vx, vy = sw.wheel_velocities(trials)
    V = np.hypot(vx, vy)
    slip = (u - V) / np.maximum(u, V)
    np.testing.assert_allclose(slip, trials.slip, atol=0.012)


def _write_rows(path, rows):
    """The CSV of ``rows`` (dicts in the calibration set's columns) at ``path``."""
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_validate_never_reads_the_measurements(trials, tmp_path):
    """Same predictions whatever the measured columns hold (scrambled, absurd; a blank cell
    is refused by load_trials, tests/test_reliability.py)."""
    rows = list(csv.DictReader(sw.CALIBRATION_CSV.open()))
    rng = np.random.default_rng(0)
    for row in rows:
        row["longitudinal_force_N"] = f"{rng.normal(0, 100):.3f}"
        row["lateral_force_N"] = f"{rng.normal(0, 100):.3f}"
        row["sinkage_mm"] = "1e6"
    path = _write_rows(tmp_path / "scrambled.csv", rows)
    soil = PRESETS["cmu_sand"]
    a = validate(trials, soil, WHEEL)["rows"]
    b = validate(sw.load_trials(path), soil, WHEEL)["rows"]
    carried = "normal_load_at_measured_sinkage_N"  # the one figure made from a measurement

    def predictions(rows):
        return [{k: v for k, v in r["predicted"].items() if k != carried} for r in rows]

    assert predictions(a) == predictions(b)
    assert all(r["measured"]["sinkage_mm"] == 1e6 for r in b)
    assert all(r["predicted"][carried] is None for r in b)  # 1 km deep: beyond the model


def test_repeatability_is_the_spread_of_repeats(trials):
    sigma = repeatability(trials)
    g = trials.group[0]
    same = trials.group == g
    spread = np.std(trials.measured["sinkage_mm"][same], ddof=1)
    assert sigma["sinkage_mm"][0] >= spread - 1e-12
    assert np.all(np.isfinite(sigma["sinkage_mm"])) and np.all(sigma["sinkage_mm"] > 0)


def _measured_as(trials, predicted):
    """``trials`` with ``predicted`` in place of their measurements."""
    return sw.Trials(
        trials.slip_angle_deg,
        trials.carriage_speed_mm_s,
        trials.rim_speed_mm_s,
        trials.slip,
        trials.normal_load_N,
        predicted,
        trials.group,
    )


def test_calibrate_recovers_known_parameters_from_synthetic_trials(trials):
    """Trials predicted with a known soil, then fitted from a wrong start: the fit must
    find the truth (a second method: the model generated the data)."""
    truth = PRESETS["cmu_sand"]
    subset = trials.subset(np.isin(trials.slip_angle_deg, [0.0, 30.0, 60.0]))
    predicted = sw.predict(truth, WHEEL, subset)
    synthetic = _measured_as(subset, predicted)
    start = truth.replace(kphi=truth.kphi * 2.0, n1=truth.n1 * 0.5 + 0.05, c=truth.c * 1.5 + 100)
    fit = calibrate(
        synthetic, WHEEL, start, free=("kphi", "n1", "c"), generations=0, max_evaluations=200
    )
    assert fit.values["kphi"] == pytest.approx(truth.kphi, rel=0.02)
    assert fit.values["n1"] == pytest.approx(truth.n1, abs=0.01)
    assert fit.values["c"] == pytest.approx(truth.c, rel=0.03, abs=10.0)
    assert max(fit.mean_abs_error.values()) < 1e-3


def test_calibrate_by_angle_recovers_each_angles_own_value(trials):
    """Trials generated with n1 differing by slip angle (the rest shared), fitted with n1 by
    angle from a wrong start: each angle's value comes back (the generator is the second
    method), and a parameter outside the free ones is refused by name."""
    truth = PRESETS["cmu_sand"]
    own = {0.0: 0.10, 30.0: 0.30, 60.0: 0.55}
    subset = trials.subset(np.isin(trials.slip_angle_deg, list(own)))
    predicted = {q: np.full(len(subset), np.nan) for q in sw.QUANTITIES}
    for angle, n1 in own.items():
        rows = subset.slip_angle_deg == angle
        part = sw.predict(truth.replace(n1=n1), WHEEL, subset.subset(rows))
        for q in predicted:
            predicted[q][rows] = part[q]
    synthetic = _measured_as(subset, predicted)
    start = truth.replace(kphi=truth.kphi * 2.0, n1=0.2, c=truth.c * 1.5 + 100)
    fit = calibrate(
        synthetic,
        WHEEL,
        start,
        free=("kphi", "n1", "c"),
        by_angle=("n1",),
        generations=0,
        max_evaluations=200,
    )
    assert fit.free == ("kphi", "c", "n1@0", "n1@30", "n1@60")
    assert set(fit.values) == set(fit.std) == set(fit.free)
    for angle, n1 in own.items():
        assert fit.by_angle["n1"][f"{angle:g}"] == pytest.approx(n1, abs=0.01)
    assert fit.values["kphi"] == pytest.approx(truth.kphi, rel=0.02)
    assert max(fit.mean_abs_error.values()) < 1e-3
    assert fit.as_dict()["by_angle"] == fit.by_angle
    with pytest.raises(ValueError, match="by_angle"):
        calibrate(synthetic, WHEEL, start, free=("kphi",), by_angle=("n1",), generations=0)


@pytest.mark.parametrize(
    "text,match",
    [
        ("slip_angle_deg,slip\n0,0.1\n", "lacks the columns"),
        ("", "no rows"),
    ],
)
def test_bad_csv_names_the_problem(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        sw.load_trials(path)


def test_bad_csv_value_names_row_and_column(tmp_path):
    lines = sw.CALIBRATION_CSV.read_text().splitlines()
    head = lines[0].split(",")
    row = lines[1].split(",")
    row[head.index("normal_load_N")] = "heavy"
    path = tmp_path / "bad.csv"
    path.write_text("\n".join([lines[0], ",".join(row)]) + "\n")
    with pytest.raises(ValueError, match=r"row 2: column normal_load_N is not a number"):
        sw.load_trials(path)


def test_validate_command_writes_the_documented_document(tmp_path, capsys):
    out = tmp_path / "val"
    assert main(["validate", "--out", str(out)]) == 0
    doc = json.loads((out / "validation.json").read_text())
    assert len(doc["rows"]) == 108
    first = doc["rows"][0]
    assert set(first) == {"slip_angle_deg", "slip", "normal_load_N", "predicted", "measured"}
    assert set(first["predicted"]) == {
        "longitudinal_force_N",
        "lateral_force_N",
        "sinkage_mm",
        "normal_load_at_measured_sinkage_N",
    }
    assert doc["summary"]["all"]["rows"] == 108
    for name in ("longitudinal_force", "lateral_force", "sinkage", "by_slip_angle"):
        assert (out / f"validation_{name}.png").stat().st_size > 10000
    # the summary is the mean of the per-row errors the document holds
    errs = [
        abs(r["predicted"]["sinkage_mm"] - r["measured"]["sinkage_mm"]) / 58.0
        for r in doc["rows"]
        if r["predicted"]["sinkage_mm"] is not None
    ]
    assert doc["summary"]["all"]["sinkage_mae_over_radius"] == pytest.approx(np.mean(errs))
    assert "wrote" in capsys.readouterr().out


def test_bad_command_input_exits_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["validate", "--out", str(tmp_path), "--soil", "mud"])
    assert exc.value.code == 2
    assert "cmu_sand" in capsys.readouterr().err
    assert main(["validate", "--out", str(tmp_path / "v"), "--data", str(tmp_path / "no.csv")]) == 2
    assert "cannot read data file" in capsys.readouterr().err
    assert main(["calibrate", "--out", str(tmp_path / "nofolder" / "fit.json")]) == 2
    assert not (tmp_path / "nofolder").exists()
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", "--out", str(tmp_path / "f.json"), "--by-angle", "mud"])
    assert exc.value.code == 2
    assert "rft_scale" in capsys.readouterr().err  # the valid choices
    cv = ["calibrate", "--out", str(tmp_path / "f.json"), "--by-angle", "n1", "--cv"]
    assert main(cv) == 2
    assert "no --cv" in capsys.readouterr().err
    assert not (tmp_path / "f.json").exists()


def test_calibrate_command_writes_fit_and_uncertainty(tmp_path, capsys):
    small = tmp_path / "small.csv"
    lines = sw.CALIBRATION_CSV.read_text().splitlines()
    small.write_text("\n".join(lines[:55]) + "\n")  # the 54 trials at 0 and 30 deg
    out = tmp_path / "fit.json"
    assert (
        main(
            [
                "calibrate",
                "--data",
                str(small),
                "--out",
                str(out),
                "--generations",
                "0",
                "--max-evaluations",
                "30",
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    assert set(doc["values"]) == set(doc["std"]) == set(doc["free"])
    assert doc["evaluations"] <= 30 + len(doc["free"]) + 1
    assert all(math.isfinite(v) for v in doc["values"].values())
    # from a preset, one parameter by angle: its values by angle, the start recorded
    by_angle = tmp_path / "by_angle.json"
    command = ["calibrate", "--data", str(small), "--out", str(by_angle), "--generations", "0"]
    command += ["--max-evaluations", "5", "--start", "cmu_sand", "--by-angle", "n1"]
    assert main(command) == 0
    doc = json.loads(by_angle.read_text())
    assert doc["start"] == "cmu_sand"
    assert doc["by_angle"]["n1"] == {a: doc["values"][f"n1@{a}"] for a in ("0", "30")}
    assert "n1" not in doc["free"] and "n1@30" in capsys.readouterr().out


def test_cmu_sand_reproduces_the_calibration_set(trials):
    """Regression of the shipped fit (README: the errors by slip angle, and the goals of
    0.06 / 0.08 / 0.06 it does not meet beyond 0 deg). Fails if the model or the preset
    drift from what was measured."""
    doc = validate(trials, PRESETS["cmu_sand"], WHEEL)["summary"]
    assert doc["all"]["rows_without_equilibrium"] == 0
    # measured 0.175 / 0.195 / 0.102; 0.206 / 0.235 / 0.104 with W15's face resisting its
    # own normal and W16 without W16b, 0.218 / 0.260 / 0.108 before W16
    assert doc["all"]["longitudinal_mae_over_load"] <= 0.18
    assert doc["all"]["lateral_mae_over_load"] <= 0.20
    assert doc["all"]["sinkage_mae_over_radius"] <= 0.104
    zero = doc["by_slip_angle_deg"]["0"]
    assert zero["longitudinal_mae_over_load"] <= 0.06  # 0.048 (0.082 before)
    # the side face (W15) at 30 deg: the longitudinal error of the side wall's fit was 0.264
    assert doc["by_slip_angle_deg"]["30"]["longitudinal_mae_over_load"] <= 0.12  # 0.106
    # W16 at 60 deg: the lateral error was 0.219 without it
    assert doc["by_slip_angle_deg"]["60"]["lateral_mae_over_load"] <= 0.14
    # 0.063 (0.060 before W15 as written and W16b, 0.051 before W16; goal 0.06)
    assert zero["sinkage_mae_over_radius"] <= 0.065
    # against the classic model with the source's values, the fit is a real improvement
    from terramj.physics.soil import EXTENDED_NEUTRAL
    from terramj.singlewheel.calibration import START

    classic = START.replace(**EXTENDED_NEUTRAL)
    before = validate(trials, classic, WHEEL)["summary"]["all"]
    assert doc["all"]["lateral_mae_over_load"] < 0.5 * before["lateral_mae_over_load"]
    assert doc["all"]["sinkage_mae_over_radius"] < 0.5 * before["sinkage_mae_over_radius"]


def test_cmu_sand_carries_the_load_with_no_fitted_parameter_at_a_bound(trials):
    """The pressure law of the shipped fit (V1 with V3's load residual): every fitted
    parameter more than 2 % of its range (log range for kphi) from either bound, and the load
    carried at the measured sinkage within 35 % of the load at every slip angle (median;
    0.30 / 0.24 / 0.25 / 0.30 at 0 / 30 / 60 / 90 deg measured; 0.29 / 0.29 / 0.29 / 0.34
    before W15 as written and W16b, 0.21 / 0.29 / 0.36 / 0.35 before W16, 0.23 / 0.37 /
    0.41 / 0.37 with the fit before the load residual, n near its bound). Fails if a refit
    parks a parameter at a bound or the pressure law drifts."""
    from terramj.singlewheel.calibration import BOUNDS, LOG_PARAMETERS

    doc = json.loads((sw.DATA_DIR / "cmu_sand_fit.json").read_text())
    assert "phi_rim" not in doc["free"]
    for name, value in doc["values"].items():
        lo, hi = BOUNDS[name]
        if name in LOG_PARAMETERS:
            lo, hi, value = math.log(lo), math.log(hi), math.log(value)
        assert lo + 0.02 * (hi - lo) < value < hi - 0.02 * (hi - lo), name
    by_angle = validate(trials, PRESETS["cmu_sand"], WHEEL)["summary"]["by_slip_angle_deg"]
    assert set(by_angle) == {"0", "30", "60", "90"}
    for angle, block in by_angle.items():
        assert block["load_carried_error_median"] <= 0.35, angle


def test_the_load_carried_at_the_predicted_sinkage_is_the_load(trials):
    """normal_load_at_sinkage against the load balance predict solves (fz = W), a second
    method; at the measured sinkage it is what the summary's medians are made of."""
    soil = PRESETS["cmu_sand"]
    predicted = sw.predict(soil, WHEEL, trials)
    at_predicted = sw.normal_load_at_sinkage(soil, WHEEL, trials, predicted["sinkage_mm"])
    W = trials.normal_load_N
    exact = np.isclose(at_predicted, W, rtol=1e-6, atol=0.0)
    # where fz steps across W (the quadrature's piecewise smoothness: a locked wheel's shear
    # changes sign between its points, docs/model.md), the root is the step: fz just below
    # it under W and just above it over W
    h = predicted["sinkage_mm"][~exact]
    below = sw.normal_load_at_sinkage(soil, WHEEL, trials.subset(~exact), h - 1e-6)
    above = sw.normal_load_at_sinkage(soil, WHEEL, trials.subset(~exact), h + 1e-6)
    assert np.all((below < W[~exact]) & (W[~exact] <= above))
    assert np.count_nonzero(~exact) <= 2
    assert np.all(np.abs(at_predicted / W - 1.0) < 0.01)  # such a step is small
    carried = sw.normal_load_at_sinkage(soil, WHEEL, trials)  # at the measured sinkage
    doc = validate(trials, soil, WHEEL)["summary"]
    zero = trials.slip_angle_deg == 0
    ratio = carried[zero] / trials.normal_load_N[zero]
    assert doc["by_slip_angle_deg"]["0"]["load_carried_at_measured_sinkage"] == pytest.approx(
        np.median(ratio)
    )
    assert doc["by_slip_angle_deg"]["0"]["load_carried_error_median"] == pytest.approx(
        np.median(np.abs(ratio - 1))
    )


def _cv(tmp_path, name, data, capsys):
    out = tmp_path / f"{name}.json"
    args = ["calibrate", "--cv", "--data", str(data), "--out", str(out)]
    args += ["--generations", "0", "--max-evaluations", "10", "--workers", "1"]
    assert main(args) == 0
    return json.loads(out.read_text()), capsys.readouterr().out


def test_cross_validation_prints_what_its_folds_reproduce_and_never_sees_the_left_out(
    trials, tmp_path, capsys
):
    """terramj calibrate --cv: each printed row is the held-out errors of the soil its fold
    fitted, re-computed here from the fitted values; a fold's fit does not change when the
    left-out angle's measurements are scrambled (it never saw them)."""
    from terramj.singlewheel.calibration import START
    from terramj.singlewheel.cross_validation import FOLD_KEYS, held_out_errors

    doc, printed = _cv(tmp_path, "cv", sw.CALIBRATION_CSV, capsys)
    assert [f["slip_angle_deg"] for f in doc["folds"]] == [0.0, 30.0, 60.0, 90.0]
    lines = {line.split(" deg")[0]: line for line in printed.splitlines() if " deg " in line}
    for fold in doc["folds"]:
        soil = START.replace(**fold["values"])
        held = trials.subset(trials.slip_angle_deg == fold["slip_angle_deg"])
        again = held_out_errors(soil, WHEEL, held)
        for key in FOLD_KEYS:
            assert again[key] == pytest.approx(fold["held_out"][key], rel=1e-9)
        cells = lines[f"{fold['slip_angle_deg']:g}"].split()[2:]
        assert [float(c) for c in cells] == [round(again[k], 3) for k in FOLD_KEYS]
    assert doc["mean"]["sinkage_mae_over_radius"] == pytest.approx(
        np.mean([f["held_out"]["sinkage_mae_over_radius"] for f in doc["folds"]])
    )
    # the interior folds (30 and 60 deg: between the data's 0 and 90) interpolate
    inner = [f["held_out"] for f in doc["folds"] if f["slip_angle_deg"] in (30.0, 60.0)]
    printed_inner = next(line for line in printed.splitlines() if line.startswith("interior"))
    for key, cell in zip(FOLD_KEYS, printed_inner.split()[1:], strict=True):
        assert doc["interior"][key] == pytest.approx(np.mean([h[key] for h in inner]))
        assert float(cell) == round(doc["interior"][key], 3)
    # scramble the 90 deg trials' measured forces and sinkage: the 90 deg fold is unchanged
    rows = list(csv.DictReader(sw.CALIBRATION_CSV.open()))
    for row in rows:
        if float(row["slip_angle_deg"]) == 90:
            row["longitudinal_force_N"], row["lateral_force_N"] = "123.0", "-45.0"
            row["sinkage_mm"] = "5.0"
    scrambled = _write_rows(tmp_path / "scrambled.csv", rows)
    other, _ = _cv(tmp_path, "cv_scrambled", scrambled, capsys)
    assert other["folds"][3]["values"] == doc["folds"][3]["values"]
    assert other["folds"][0]["values"] != doc["folds"][0]["values"]  # the others saw them
    one_angle = tmp_path / "one.csv"
    one_angle.write_text("\n".join(sw.CALIBRATION_CSV.read_text().splitlines()[:28]) + "\n")
    assert main(["calibrate", "--cv", "--data", str(one_angle), "--out", str(tmp_path / "x")]) == 2
    assert "two or more" in capsys.readouterr().err

"""Command line, README and CI agree."""

import pathlib
import re
import subprocess
import sys

import pytest

from terramj.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_soils_prints_every_preset_and_table1_is_immobile(capsys):
    from terramj.physics.soil import PRESETS

    assert main(["soils"]) == 0
    out = capsys.readouterr().out
    for name in PRESETS:
        assert re.search(rf"^{name}\s", out, re.M)
    assert re.search(r"^seed_table1\s.*\bNO$", out, re.M)
    assert re.search(r"^seed_sand\s.*\byes$", out, re.M)


def test_bad_width_exits_2():
    with pytest.raises(SystemExit) as exc:
        main(["soils", "--width", "-1"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["nonsense"])
    assert exc.value.code == 2


def test_the_documented_table_is_what_soils_prints(capsys):
    main(["soils"])
    printed = capsys.readouterr().out.splitlines()
    documented = (ROOT / "docs" / "wheel-soil.md").read_text()
    for line in printed[3:]:
        assert line in documented


def test_ci_runs_the_readme_quick_start():
    commands = subprocess.run(
        ["bash", str(ROOT / ".ci" / "run"), "--print"], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert len(commands) == 2
    assert "pip install" in commands[0] and "terramj" in commands[0]
    assert commands[1].endswith("pytest")


@pytest.mark.slow
def test_readme_python_examples_run():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert len(blocks) >= 2
    namespace = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)
    assert namespace["h"] == pytest.approx(0.0207, abs=5e-5)  # the value the README states
    assert namespace["timestep"].observation["position"][0] > 5.0  # the rover moved


# Shortening flags for the README's long commands (same code paths, less work).
_FAST = {
    "plan-bench": ["--fields", "1", "--ompl-seconds", "0.2"],
    "compare": ["--conditions", "nominal", "--controllers", "eismc_rbf,kanayama", "--seeds", "1"],
    "run": ["--duration", "4"],
    "calibrate": ["--generations", "0", "--max-evaluations", "5"],
    "tune": ["--seeds", "100", "--duration", "1", "--backend", "processes"],
    "bench": ["--quick"],
    "soils": ["--width", "0.2"],  # `python -m terramj` with an option that reaches the table
}


def _readme_commands():
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Commands", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [line.split() for line in block.splitlines() if line.startswith("terramj ")]


@pytest.mark.slow
@pytest.mark.parametrize("command", _readme_commands(), ids=lambda c: " ".join(c[:2]))
def test_readme_commands_run(command, tmp_path):
    args = command[1:] + _FAST.get(command[1], [])
    proc = subprocess.run(
        [sys.executable, "-m", "terramj", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    if "--out" in args:
        out = tmp_path / args[args.index("--out") + 1]
        assert out.exists()
    if command[1] == "soils":
        assert "b = 0.2 m" in proc.stdout
    if command[1] == "bench":
        import json

        from terramj import tasks
        from terramj.benchmark.performance import QUICK
        from terramj.viz import video as video_lib

        rates = json.loads(proc.stdout)
        assert rates["physics"]["coupled_over_bare"] > 1.0
        # every rate beside the bare physics it is measured against (a fraction of it)
        assert 0.0 < rates["closed_loop"]["loop_over_bare_physics"] < 1.0
        assert set(rates["suite_env_steps_per_s"]) == {f"{d}/{t}" for d, t in tasks.ALL_TASKS}
        physics = rates["physics"]
        sub_steps = physics["physics_hz"] / physics["control_hz"]  # physics steps an env step
        most = rates["pixels"]["bare_physics_steps_per_s"] / sub_steps
        assert all(0 < v < most for v in rates["suite_env_steps_per_s"].values())
        # the run's frames: one at t = 0, then one every 2/30 s of simulation (twice real
        # time at 30 frames a second)
        video = rates["video"]
        period = 2.0 / video_lib.FPS
        assert video["video_frames"] == round(QUICK["duration"] / period) + 1
        assert video["video_over_no_video"] > 1.0
        # the frames and their encoding cost processor time of their own (ffmpeg counted)
        assert video["run_with_video_processor_s"] > video["run_without_video_processor_s"]


def test_every_subpackage_is_packaged():
    """A non-editable install ships only the listed packages (a missing one broke CI once)."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {
        ".".join(("terramj",) + p.parent.relative_to(ROOT / "terramj").parts)
        for p in (ROOT / "terramj").rglob("__init__.py")
    }
    assert found <= listed, found - listed
    assert {"terramj.tasks", "terramj.assets"} <= listed
    # every data file the package reads at run time is package data (the fit behind
    # cmu_sand was not, and a non-editable install could not import terramj.physics.soil)
    import fnmatch

    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]["terramj"]
    data = [
        p.relative_to(ROOT / "terramj").as_posix()
        for p in (ROOT / "terramj" / "data").rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    ]
    assert data and all(any(fnmatch.fnmatch(d, g) for g in globs) for d in data), data


def test_every_cited_document_is_in_the_repository():
    """Citations point into the repository (docs/model.md), never at a file a clone lacks."""
    outside = ("REFERENCE" + ".md", "../" + "shared")
    sources = [
        p
        for folder in ("terramj", "tasks", "assets", "tests", "docs")
        for p in (ROOT / folder).rglob("*")
        if p.suffix in (".py", ".xml", ".md")
    ]
    sources.append(ROOT / "README.md")
    cited = set()
    for path in sources:
        text = path.read_text(errors="replace")
        for mark in outside:
            assert mark not in text, f"{path.relative_to(ROOT)} cites {mark}"
        cited.update(re.findall(r"\bdocs/[\w.-]+\.(?:md|png)", text))
    assert "docs/model.md" in cited
    missing = sorted(c for c in cited if not (ROOT / c).exists())
    assert not missing, missing


def test_every_option_of_every_command_is_documented():
    import argparse

    from terramj.cli import build_parser

    documented = (ROOT / "docs" / "cli.md").read_text()
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert len(sub.choices) == 8
    for name, parser in sub.choices.items():
        section = documented.split(f"### terramj {name}\n", 1)[1].split("\n### ", 1)[0]
        for action in parser._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}" in section, (name, flag)


def test_every_promised_test_exists():
    """Every test docs/cli.md names for a promise is a test of the suite."""
    documented = (ROOT / "docs" / "cli.md").read_text()
    named = set(re.findall(r"`(test_\w+)`", documented))
    defined = {
        m
        for path in (ROOT / "tests").glob("test_*.py")
        for m in re.findall(r"^def (test_\w+)", path.read_text(), re.M)
    }
    assert len(named) >= 20
    assert named <= defined, sorted(named - defined)


def test_the_readme_is_a_front_page_that_links_every_manual_page():
    readme = (ROOT / "README.md").read_text()
    assert readme.count("\n") < 250
    pages = sorted(p.name for p in (ROOT / "docs").glob("*.md"))
    assert len(pages) >= 8
    for page in pages:
        assert f"(docs/{page})" in readme, page


def test_every_cited_equation_is_defined_in_the_model_document():
    """A citation "docs/model.md W7" (or "R1-R4") names equations that docs/model.md defines
    (as a bold **W7 ... entry), in the code, the MJCF and the README."""
    model = (ROOT / "docs" / "model.md").read_text()
    defined = set(re.findall(r"\*\*([A-Z]\d+b?)\b", model))
    sources = [
        p
        for folder in ("terramj", "tasks", "assets")
        for p in (ROOT / folder).rglob("*")
        if p.suffix in (".py", ".xml")
    ] + [ROOT / "README.md"]
    cited = {}
    for path in sources:
        text = path.read_text(errors="replace")
        for match in re.finditer(r"docs/model\.md([^)\n]{0,60})", text):
            window = re.split(r"[;:.]\s", match.group(1))[0]
            for a, b, hi in re.findall(r"\b([A-DF-Z])(\d+)(?:-[A-Z](\d+))?\b", window):
                ids = [f"{a}{k}" for k in range(int(b), int(hi or b) + 1)]
                for i in ids:
                    cited.setdefault(i, path.relative_to(ROOT))
    assert len(cited) >= 10
    missing = {i: str(p) for i, p in cited.items() if i not in defined}
    assert not missing, missing

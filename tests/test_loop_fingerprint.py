"""The closed loop's metrics are bit-identical to the stored ones (seed 0, 30 s; the MPC on
seed 9, 30 s): a change that makes the loop faster without changing its physics or its
arithmetic passes, anything that changes one floating-point operation on the way fails (a
closed loop carries a last-digit difference into the metrics within seconds).

The stored values (``data/loop_metrics.json``) hold for the versions of MuJoCo, numpy and
numba and the processor they were made with (recorded beside them): elsewhere the test is
skipped, and ``python tests/test_loop_fingerprint.py`` writes them anew.
"""

from __future__ import annotations

import json
import pathlib
import platform
import sys

import pytest

STORED = pathlib.Path(__file__).with_name("data") / "loop_metrics.json"
RUNS = {
    "seed0": dict(seed=0, duration=30.0),
    "mpc9": dict(seed=9, duration=30.0, controller="mpc"),
}


def _environment() -> dict:
    import mujoco
    import numba
    import numpy

    return {
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "machine": platform.machine(),
        "processor": _cpu(),
    }


def _cpu() -> str:
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _metrics(name: str) -> dict:
    from terramj.experiment import run_experiment

    metrics = dict(run_experiment(**RUNS[name]).metrics)
    return {
        k: v
        for k, v in metrics.items()
        if not ("wall" in k or "planner_time" in k or "_ms_" in k)  # measured times
    }


def _jsonable(value):
    return json.loads(json.dumps(value, default=str))


@pytest.mark.parametrize("name", sorted(RUNS))
def test_closed_loop_metrics_are_bit_identical_to_the_stored_ones(name):
    stored = json.loads(STORED.read_text())
    if stored["environment"] != _environment():
        pytest.skip(f"stored with {stored['environment']}, running {_environment()}")
    assert _jsonable(_metrics(name)) == stored["runs"][name]


if __name__ == "__main__":  # write the stored values anew
    out = {"environment": _environment(), "runs": {n: _jsonable(_metrics(n)) for n in RUNS}}
    STORED.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")
    sys.exit(0)

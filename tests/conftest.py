import pytest


@pytest.fixture(scope="session")
def closed_loop():
    """One closed-loop run on the reference scenario (seed 0), shared by the tests."""
    from terramj.experiment import run_experiment

    return run_experiment(controller="eismc_rbf", seed=0)


@pytest.fixture(scope="session")
def traced_gains():
    """The gains at which the recovery tests' standstills were traced (tests/data/
    traced_gains.json: the budget-16 tunings), by controller, as ``tuned_gains`` gives them."""
    import json
    import pathlib

    doc = json.loads((pathlib.Path(__file__).parent / "data" / "traced_gains.json").read_text())
    return {
        name: {k: tuple(v) if isinstance(v, list) else v for k, v in gains.items()}
        for name, gains in doc.items()
        if name != "about"
    }

import pytest


@pytest.fixture(scope="session")
def closed_loop():
    """One closed-loop run on the reference scenario (seed 0), shared by the tests."""
    from terramj.experiment import run_experiment

    return run_experiment(controller="eismc_rbf", seed=0)

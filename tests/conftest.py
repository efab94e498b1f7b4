import pytest


@pytest.fixture(scope="session")
def closed_loop():
    """One closed-loop run on the reference scenario (seed 0), shared by the tests."""
    from terramj.experiment import run_experiment

    return run_experiment(controller="eismc_rbf", seed=0)


@pytest.fixture(scope="session")
def traced_gains():
    """The gains at which the recovery tests' standstills were traced (tests/data/
    traced_gains/NAME.json: the budget-16 tunings of eismc_rbf and stanley; pure_pursuit's
    budget-96 one, kanayama's and eismc_rbf's budget-144 ones (``eismc_rbf_budget144``) from
    the campaigns' records, tuning/budget96/ and tuning/budget144/), by controller, as
    ``tuned_gains`` gives the shipped ones."""
    import pathlib

    from terramj.benchmark.tuning import tuned_gains

    folder = pathlib.Path(__file__).parent / "data" / "traced_gains"
    gains = {name: tuned_gains(name, folder) for name in ("eismc_rbf", "stanley")}
    campaigns = pathlib.Path(__file__).parents[1] / "tuning"
    return {
        **gains,
        "pure_pursuit": tuned_gains("pure_pursuit", campaigns / "budget96"),
        "kanayama": tuned_gains("kanayama", campaigns / "budget144"),
        "eismc_rbf_budget144": tuned_gains("eismc_rbf", campaigns / "budget144"),
    }

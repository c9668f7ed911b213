import pytest

import evpowertrain as evpt


@pytest.fixture(scope="session")
def leaf():
    """The packaged LEAF baseline vehicle."""
    return evpt.load_vehicle()


@pytest.fixture(scope="session")
def study():
    """The packaged study of the paper (test_study.py has its own `study`)."""
    from evpowertrain.optimisation.study import load_study

    return load_study("paper")


@pytest.fixture(scope="session")
def problem(study):
    """The paper study's IWM-SA problem, unladen: two variables, fast to evaluate."""
    from evpowertrain.optimisation.run import problem_for

    return problem_for(study, study.cases[0], "IWM-SA")

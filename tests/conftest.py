import pytest

import evpowertrain as evpt


@pytest.fixture(scope="session")
def leaf():
    """The packaged LEAF baseline vehicle."""
    return evpt.load_vehicle()

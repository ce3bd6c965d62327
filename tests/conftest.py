import numpy as np
import pytest

import flexarm_sym as fa


@pytest.fixture(scope="session")
def paper():
    return fa.paper_settings()


@pytest.fixture(scope="session")
def paper_model(paper):
    return fa.build_model(paper)


@pytest.fixture
def rng():
    return np.random.default_rng(20231019)

import numpy as np
import pytest

import flexarm_sym as fa

# The suite runs in pytest-xdist workers (pyproject.toml: -n auto --dist loadgroup). A module- or
# session-scoped fixture is set up once per worker that runs a test using it, so the tests of an
# expensive one are kept in one worker: each test that uses a fixture named here (directly or
# through another fixture) gets the xdist_group of the first such fixture it uses. A test that
# must not share its worker's run with another test, or must follow another one, is marked
# @pytest.mark.xdist_group("name") by hand (docs/testing.md).
SHARED_SETUP = {
    "validated": "validate-c",  # one validate() of generated/ (two minutes: compiles every build)
    "sanitized": "sanitizers",  # both builds compiled under ASan + UBSan (over a minute)
    "user_folder": "validate-c",  # its check against the validated library uses both fixtures
    "one_go": "tune",  # a three-trial tune study
    "robust_runs": "robust-runs",  # two 20-s runs of the robust preset
    "join5": "join5",  # the least-voltage plan
    "designed_20s": "designed-20s",  # the designed 20-s run by cvodes at rtol 1e-10 (the C pairs' yardstick)
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.get_closest_marker("xdist_group"):
            continue
        group = next((SHARED_SETUP[f] for f in getattr(item, "fixturenames", ()) if f in SHARED_SETUP), None)
        if group:
            item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def paper():
    return fa.paper_settings()


@pytest.fixture(scope="session")
def paper_model(paper):
    return fa.build_model(paper)


@pytest.fixture
def rng():
    return np.random.default_rng(20231019)


@pytest.fixture(scope="session")
def designed_20s():
    """The designed preset over 20 s and y on its grid by cvodes at rtol 1e-10, atol 1e-12: the
    yardstick of the C fast path's methods (tests/test_rk_pairs.py, tests/test_adams.py)."""
    s = fa.designed_settings().replace({"simulation.t_final": 20.0})
    ref = fa.simulate(s.replace({"simulation.rtol": 1e-10, "simulation.atol": 1e-12}))
    assert ref.status == "ok"
    return s, ref.X[: ref.n_grid, 0]

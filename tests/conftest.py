import pytest

from sim.scenario import load_scenario


@pytest.fixture(scope="session")
def env1():
    return load_scenario("env1")


@pytest.fixture(scope="session")
def env2():
    return load_scenario("env2")

"""Fixtures shared by the roadmap tests."""

import pytest

from service.robots import RobotModel, load_robot


@pytest.fixture(scope="module")
def gen3() -> RobotModel:
    return load_robot("gen3")

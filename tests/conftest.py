"""Shared fixtures.  The suite runs against the installed workspace (scripts/test sources
ros_ws/install/setup.bash), so the nodes under test are the ones `ros2 run` starts.
Every test under tests/ros is marked `ros` (it runs nodes over DDS): `pytest -m "not ros"`
(or `pytest tests/unit`) runs the pure tests alone."""

from pathlib import Path

import pytest

ROS_TESTS = Path(__file__).parent / 'ros'


def pytest_collection_modifyitems(items):
    for item in items:
        if ROS_TESTS in Path(item.fspath).parents:
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def bag_path(tmp_path):
    return lambda name='bag': str(tmp_path / name)

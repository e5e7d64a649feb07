"""Shared fixtures.  The suite runs against the installed workspace (scripts/test sources
ros_ws/install/setup.bash), so the nodes under test are the ones `ros2 run` starts.
Every test under tests/ros is marked `ros` (it runs nodes over DDS): `pytest -m "not ros"`
(or `pytest tests/unit`) runs the pure tests alone."""

import signal
from pathlib import Path

import pytest

ROS_TESTS = Path(__file__).parent / 'ros'

# A suite started as a background job of a script (`scripts/test &`) inherits SIGINT
# ignored, and every command a test starts would inherit that too: the tests of Ctrl-C
# would then interrupt nothing.  A handler here is reset to the default on exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(items):
    for item in items:
        if ROS_TESTS in Path(item.fspath).parents:
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def bag_path(tmp_path):
    return lambda name='bag': str(tmp_path / name)


# Skips: each must be one tests/skips.py declares and allows here, or the run fails.
_UNEXPECTED_SKIPS = []


def pytest_runtest_logreport(report):
    from skips import unexpected
    if report.skipped and not hasattr(report, 'wasxfail'):
        why = unexpected(str(report.longrepr[2]) if isinstance(report.longrepr, tuple)
                         else str(report.longrepr))
        if why:
            _UNEXPECTED_SKIPS.append(f'{report.nodeid}: {why}')


def pytest_terminal_summary(terminalreporter):
    for line in _UNEXPECTED_SKIPS:
        terminalreporter.write_line(f'UNEXPECTED SKIP {line}', red=True)


def pytest_sessionfinish(session):
    if _UNEXPECTED_SKIPS and session.exitstatus == 0:
        session.exitstatus = 1

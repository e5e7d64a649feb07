"""The skips this suite knows, each declared once with its reason and where it is allowed.

A test that cannot run here skips through `skip` or `skip_unless` with one of these keys.
Any other skip, and a known one on a machine where it is not allowed, fails the run at
its end (tests/conftest.py): a CI machine that lacks a permission must not stay green
while the tests of real-time priority, two hosts or a full disk never run.  A machine
known to lack one names its keys in VDP_TEST_ALLOW_SKIPS (comma-separated).
"""

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOW_VARIABLE = 'VDP_TEST_ALLOW_SKIPS'


def _no_ros2_tools() -> bool:
    """A user's clone: no ros2 on PATH and no ../shared/ros2-tools to install it from."""
    return shutil.which('ros2') is None and not (ROOT.parent / 'shared' / 'ros2-tools').exists()


def _no_c_toolchain() -> bool:
    """scripts/setup builds vdp_native only where there are a C compiler and cmake."""
    return shutil.which('cc') is None or shutil.which('cmake') is None


def _one_cpu() -> bool:
    return len(os.sched_getaffinity(0)) < 2


def _nowhere() -> bool:
    return False


@dataclass(frozen=True)
class KnownSkip:
    reason: str
    expected_here: Callable[[], bool] = _nowhere  # where the skip is the machine's nature

    def allowed(self, key: str) -> bool:
        named = os.environ.get(ALLOW_VARIABLE, '').split(',')
        return key in named or self.expected_here()


SKIPS = {
    'ros2-tools': KnownSkip('no ros2 on PATH and no ../shared/ros2-tools to install it from',
                            _no_ros2_tools),
    'netns': KnownSkip('needs root and iproute2 to make network namespaces'),
    'tmpfs': KnownSkip('mounting a small tmpfs needs root'),
    'sched-fifo': KnownSkip('SCHED_FIFO is not permitted on this machine'),
    'setpriv': KnownSkip('setpriv (util-linux) cannot drop CAP_SYS_NICE here'),
    'one-cpu': KnownSkip('pinning the loop apart from its recorder needs 2 CPUs', _one_cpu),
    'native': KnownSkip('vdp_native is not built (scripts/setup needs a C compiler and cmake)',
                        _no_c_toolchain),
}


def reason(key: str, detail: str = '') -> str:
    """The skip reason of `key`: 'KEY: REASON[ (DETAIL)]', read back by the conftest."""
    text = f'{key}: {SKIPS[key].reason}'
    return f'{text} ({detail})' if detail else text


def skip(key: str, detail: str = '') -> None:
    pytest.skip(reason(key, detail))


def skip_unless(condition: bool, key: str):
    return pytest.mark.skipif(not condition, reason=reason(key))


def is_root_with_ip() -> bool:
    return os.geteuid() == 0 and shutil.which('ip') is not None


def unexpected(skip_reason: str) -> str | None:
    """Why a skip with this reason fails the run, or None where it is allowed here."""
    key = skip_reason.removeprefix('Skipped: ').split(':', 1)[0]
    if key not in SKIPS:
        return 'a skip the suite does not know (tests/skips.py declares the known ones)'
    if not SKIPS[key].allowed(key):
        return f'not allowed on this machine (set {ALLOW_VARIABLE}={key} where it is expected)'
    return None

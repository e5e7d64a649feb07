"""An unexpected skip fails the run: the suite's own conftest and skip table, run by pytest
on tests that skip in each way."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
SKIPPING = '''
import pytest
from skips import skip, skip_unless

def test_unknown():
    pytest.skip('some reason nobody declared')

@skip_unless(False, 'tmpfs')
def test_known():
    pass

def test_user_clone():
    skip('ros2-tools')
'''


def suite_of(tmp_path, *selected, env=None):
    for name in ('conftest.py', 'skips.py'):
        shutil.copy(TESTS / name, tmp_path / name)
    (tmp_path / 'pytest.ini').write_text('[pytest]\npythonpath = .\n')
    (tmp_path / 'test_skipping.py').write_text(SKIPPING)
    return subprocess.run([sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', '-q',
                           *[f'test_skipping.py::{name}' for name in selected]],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120, env=env)


@pytest.mark.parametrize('name, why', [
    ('test_unknown', 'a skip the suite does not know'),
    ('test_known', 'not allowed on this machine (set VDP_TEST_ALLOW_SKIPS=tmpfs')])
def test_a_skip_not_allowed_here_fails_the_run_and_says_why(tmp_path, name, why):
    done = suite_of(tmp_path, name)
    assert done.returncode == 1, done.stdout
    assert f'UNEXPECTED SKIP test_skipping.py::{name}: {why}' in done.stdout, done.stdout


def test_a_skip_allowed_here_leaves_the_run_green(tmp_path):
    import os
    done = suite_of(tmp_path, 'test_known', env=dict(os.environ, VDP_TEST_ALLOW_SKIPS='x,tmpfs'))
    assert done.returncode == 0 and '1 skipped' in done.stdout, done.stdout
    assert 'UNEXPECTED' not in done.stdout


def test_the_ros2_tools_skip_is_allowed_only_in_a_clone_without_them(tmp_path):
    # The copied skips.py looks for ../shared/ros2-tools beside tmp_path's parent: absent.
    done = suite_of(tmp_path, 'test_user_clone')
    assert done.returncode == 0 and '1 skipped' in done.stdout, done.stdout

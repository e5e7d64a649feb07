"""The bounded teardown (vdp_plant/teardown.py) in a process of its own, without ROS: a
block that hangs ends the process with the code it was given, after one WARN line and
every thread's stack, whether the hang leaves the GIL free or holds it."""

import re
import subprocess
import sys
import textwrap
import time

import pytest

from vdp_plant.teardown import NATIVE_GRACE_S, TEARDOWN_LIMIT_S

pytestmark = pytest.mark.waits  # hung teardowns waited out: next to no CPU

HANGS = {
    'free': 'threading.Event().wait()',  # a wait that lets other threads run
    'gil': 'ctypes.PyDLL(None).pause()',  # a C call that keeps the GIL, as rcl's does
    'none': 'pass',
}


def run_teardown(hang, code):
    script = textwrap.dedent(f'''
        import ctypes, threading, time
        from vdp_plant.teardown import bounded_teardown
        entered = time.monotonic()
        with bounded_teardown('tester', {code}):
            {HANGS[hang]}
        print(f'teardown done in {{time.monotonic() - entered:.3f}} s')
        ''')
    started = time.monotonic()
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=60)
    return done, time.monotonic() - started


@pytest.mark.parametrize('hang, code', [('free', 0), ('free', 1), ('gil', 0), ('gil', 130)])
def test_a_hung_teardown_ends_the_process_with_its_code(hang, code):
    done, wall = run_teardown(hang, code)
    assert done.returncode == code, done.stderr
    limit = TEARDOWN_LIMIT_S + (NATIVE_GRACE_S if hang == 'gil' else 0.0)
    assert limit <= wall < limit + 20  # a generous bound
    lines = (done.stdout + done.stderr).splitlines()
    warning = [line for line in lines if line.startswith('[WARN]')]
    assert len(warning) == 1, lines
    assert f'[tester]: teardown cut short after {limit:g} s' in warning[0]
    assert warning[0].endswith(f'exiting with code {code}')
    if hang == 'gil':
        assert 'in native code holding the GIL' in warning[0]
    else:  # where: the script's own line, the standard library's wait frames left out
        assert 'hung at <string>:6 in <module>;' in warning[0]
    assert 'most recent call first' in done.stderr  # every thread's stack
    assert 'teardown done' not in done.stdout


def test_a_teardown_that_ends_in_time_leaves_the_process_alone():
    done, _ = run_teardown('none', 5)
    assert done.returncode == 0 and done.stderr == '', done.stderr
    # the block's own time, not the interpreter's start: nothing waited for the bound
    (seconds,) = re.fullmatch(r'teardown done in (\S+) s\n', done.stdout).groups()
    assert float(seconds) < TEARDOWN_LIMIT_S

"""scripts/test's closing line (scripts/parts.sh): each part's wall time and the CPU of the
processes the shell waited for, then the whole run's."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

PARTS = Path(__file__).resolve().parents[2] / 'scripts' / 'parts.sh'
BURN = shlex.join([sys.executable, '-c', 'import time\nt = time.process_time()\n'
                   'while time.process_time() - t < 1.2: pass'])


def test_each_part_says_its_wall_time_and_its_childrens_cpu():
    script = f'''set -euo pipefail
source {shlex.quote(str(PARTS))}
{BURN}
part_done busy
sleep 1.2
part_done idle
( {BURN} )  # a grandchild, waited for by its subshell
part_done nested
parts_line vdp'''
    done = subprocess.run(['bash', '-c', script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    line = done.stdout.strip()
    match = re.fullmatch(r'vdp: busy 0:0(\d) \((\d) s CPU\), idle 0:0(\d) \((\d) s CPU\), '
                         r'nested 0:0(\d) \((\d) s CPU\); 0:0(\d) in all, (\d) s of CPU on '
                         r'\d+ cores', line)
    assert match, line
    busy_s, busy_cpu, idle_s, idle_cpu, nested_s, nested_cpu, all_s, all_cpu = \
        map(int, match.groups())
    assert busy_s >= 1 and busy_cpu == 1, line  # 1.2 s of CPU, whole seconds
    assert idle_s >= 1 and idle_cpu == 0, line
    assert nested_s >= 1 and nested_cpu == 1, line
    # The parts are the run's, each counted once: the whole is their sum (its time may
    # have passed one more second since the last part closed).
    assert all_s - (busy_s + idle_s + nested_s) in (0, 1), line
    assert all_cpu == busy_cpu + idle_cpu + nested_cpu, line

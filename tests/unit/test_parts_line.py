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
    # A loaded machine stretches each part's wall time (a 1.2 s burn once took 4 s): any
    # m:ss is read, not only single seconds.
    part = r'(\d+:\d\d) \((\d+) s CPU\)'
    match = re.fullmatch(rf'vdp: busy {part}, idle {part}, nested {part}; (\d+:\d\d) in all, '
                         r'(\d+) s of CPU on \d+ cores', line)
    assert match, line
    seconds = [int(m) * 60 + int(s) for m, s in (f.split(':') for f in match.groups()[::2])]
    busy_s, idle_s, nested_s, all_s = seconds
    busy_cpu, idle_cpu, nested_cpu, all_cpu = map(int, match.groups()[1::2])
    assert busy_s >= 1 and busy_cpu == 1, line  # 1.2 s of CPU, whole seconds
    assert idle_s >= 1 and idle_cpu == 0, line
    assert nested_s >= 1 and nested_cpu == 1, line
    # The parts are the run's, each counted once: the whole is their sum (its time may
    # have passed one more second since the last part closed).
    assert all_s - (busy_s + idle_s + nested_s) in (0, 1), line
    assert all_cpu == busy_cpu + idle_cpu + nested_cpu, line

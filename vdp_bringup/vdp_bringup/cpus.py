"""The CPUs a wall-clock run's processes are pinned to (the loop_cpus axis): the plant and
the controller on the CPUs given, the recorder on the others (docs/real-time.md)."""

import os
import re
import shutil
from typing import Any

from vdp_plant.errors import ParameterError

CPU_RANGE = re.compile(r'(\d+)(?:-(\d+))?')  # '3' or '2-5'


def parse_cpus(name: str, value: Any) -> str:
    """A set of CPUs as `taskset -c` takes them ('1', '0,2', '2-3'; '' for none), as its
    canonical text: the CPUs in order, comma-separated ('2-3' is '2,3')."""
    text = str(value).strip()
    cpus = set()
    for part in text.split(',') if text else ():
        match = CPU_RANGE.fullmatch(part.strip())
        if not match or int(match[1]) > int(match[2] or match[1]):
            raise ParameterError(f"{name}: must be CPUs as taskset takes them ('1', '0,2', "
                                 f"'2-3'), got {value!r}")
        cpus.update(range(int(match[1]), int(match[2] or match[1]) + 1))
    return ','.join(map(str, sorted(cpus)))


def recorder_cpus(loop_cpus: str) -> str:
    """The CPUs this process may run on that `loop_cpus` leaves: the recorder's, as
    parse_cpus writes them."""
    loop = {int(cpu) for cpu in loop_cpus.split(',')}
    return ','.join(map(str, sorted(os.sched_getaffinity(0) - loop)))


def check_loop_cpus(loop_cpus: str, composed: bool) -> None:
    """Refuse CPUs this process may not run on (taskset would fail as the run starts), and,
    with separate processes, CPUs that leave none for the recorder."""
    if shutil.which('taskset') is None:
        raise ParameterError('loop_cpus: needs taskset (util-linux) on the PATH to pin CPUs')
    allowed = os.sched_getaffinity(0)
    allowed_text = ','.join(map(str, sorted(allowed)))
    outside = sorted({int(cpu) for cpu in loop_cpus.split(',')} - allowed)
    if outside:
        raise ParameterError(f'loop_cpus: CPU {outside[0]} is not one this machine lets the '
                             f'run use (it may use {allowed_text})')
    if not composed and not recorder_cpus(loop_cpus):
        raise ParameterError(f'loop_cpus: {loop_cpus} leaves no CPU for the recorder (the run '
                             f'may use {allowed_text}); leave it one, or give --composed')

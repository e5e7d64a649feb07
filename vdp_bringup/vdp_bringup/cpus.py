"""The CPUs a wall-clock run's processes are pinned to (the loop_cpus axis): the plant and
the controller on the CPUs given, the recorder on the others (docs/real-time.md)."""

import os
import re
import shutil
from typing import Any

from vdp_plant.errors import ParameterError

CPU_RANGE = re.compile(r'(\d+)(?:-(\d+))?')  # '3' or '2-5'


def cpu_set(name: str, value: Any) -> set[int]:
    """The CPUs of `value` as `taskset -c` takes them ('1', '0,2', '2-3'; '' for none)."""
    text = str(value).strip()
    cpus = set()
    for part in text.split(',') if text else ():
        match = CPU_RANGE.fullmatch(part.strip())
        if not match or int(match[1]) > int(match[2] or match[1]):
            raise ParameterError(f"{name}: must be CPUs as taskset takes them ('1', '0,2', "
                                 f"'2-3'), got {value!r}")
        cpus.update(range(int(match[1]), int(match[2] or match[1]) + 1))
    return cpus


def parse_cpus(name: str, value: Any) -> str:
    """`value`'s CPUs (cpu_set) as their canonical text: in order, each run of consecutive
    ones as a range ('3,0,1' is '0-1,3'), so that a sweep's value (commas separate those)
    can name several."""
    return cpu_text(cpu_set(name, value))


def cpu_text(cpus) -> str:
    """The CPUs as parse_cpus writes them."""
    ranges = []
    for cpu in sorted(cpus):
        if ranges and ranges[-1][1] == cpu - 1:
            ranges[-1][1] = cpu
        else:
            ranges.append([cpu, cpu])
    return ','.join(f'{low}' if low == high else f'{low}-{high}' for low, high in ranges)


def recorder_cpus(loop_cpus: str) -> str:
    """The CPUs this process may run on that `loop_cpus` leaves: the recorder's, as
    parse_cpus writes them."""
    return cpu_text(os.sched_getaffinity(0) - cpu_set('loop_cpus', loop_cpus))


def check_loop_cpus(loop_cpus: str, composed: bool) -> None:
    """Refuse CPUs this process may not run on (taskset would fail as the run starts), and,
    with separate processes, CPUs that leave none for the recorder."""
    if shutil.which('taskset') is None:
        raise ParameterError('loop_cpus: needs taskset (util-linux) on the PATH to pin CPUs')
    allowed = os.sched_getaffinity(0)
    allowed_text = cpu_text(allowed)
    outside = sorted(cpu_set('loop_cpus', loop_cpus) - allowed)
    if outside:
        raise ParameterError(f'loop_cpus: CPU {outside[0]} is not one this machine lets the '
                             f'run use (it may use {allowed_text})')
    if not composed and not recorder_cpus(loop_cpus):
        raise ParameterError(f'loop_cpus: {loop_cpus} leaves no CPU for the recorder (the run '
                             f'may use {allowed_text}); leave it one, or give --composed')

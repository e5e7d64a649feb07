"""Where the run's executables are, and the command line of each process."""

import os
import shlex
from pathlib import Path

from ament_index_python.packages import (
    PackageNotFoundError,
    get_package_prefix,
    get_package_share_directory,
)

from vdp_plant.errors import RunError

from ..controllers import COMPOSED, CONTROLLERS, PLANTS, RECORDER, ExternalSpec
from ..cpus import recorder_cpus

DDS_PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
BLAS_THREADS_VARIABLE = 'OPENBLAS_NUM_THREADS'


def dds_profiles() -> str:
    """The loop's Fast DDS settings (share/vdp_plant/dds/fastdds.xml): fast heartbeats."""
    try:
        return str(Path(get_package_share_directory('vdp_plant'), 'dds', 'fastdds.xml'))
    except PackageNotFoundError:
        raise RunError('package vdp_plant not found: build ros_ws and source '
                       'ros_ws/install/setup.bash (scripts/setup does both)') from None


def loop_environment() -> dict[str, str]:
    """The variables every process of the loop gets unless the user has set them: the
    loop's Fast DDS settings, and numpy's BLAS on one thread.  A node's loop is one thread
    that does no BLAS call large enough to share; OpenBLAS's other threads only spin at
    the import (measured: about 0.1 s of CPU a process on 2 cores, docs/benchmark.md)."""
    return {DDS_PROFILES_VARIABLE: dds_profiles(), BLAS_THREADS_VARIABLE: '1'}


def executable(package, name):
    """Path of an installed executable, looked up the way `ros2 run` does."""
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise RunError(f'package {package!r} not found: build ros_ws and source '
                       'ros_ws/install/setup.bash (scripts/setup does both)') from None
    path = Path(prefix, 'lib', package, name)
    if not os.access(path, os.X_OK):
        raise RunError(f'executable {name!r} not found in package {package!r} ({path})')
    return str(path)


def controller_ros_args(mu: float, lam: float) -> list[str]:
    """The ROS arguments a controller started by its own command gets: its model and
    amplitude, and simulated time."""
    return ['--ros-args', '-p', f'mu:={float(mu)!r}', '-p', f'lam:={float(lam)!r}',
            '-p', 'use_sim_time:=true']


def commands(config, params_files):
    """{role: argv} of the processes of the run, each given `params_files` in order (the
    run's, then the user's as params_file.write_params_files typed them)."""
    ros_args = ['--ros-args']
    for path in params_files:
        ros_args += ['--params-file', str(Path(path).resolve())]
    if config.composed:
        chosen = [arg for c in config.controllers() for arg in ('--controller', c)]
        return with_prefixes({'composed': [executable(*COMPOSED), *chosen, *ros_args]}, config)
    argvs = {'recorder': [executable(*RECORDER), *ros_args]}
    for i, controller in enumerate(config.controllers()):  # the first active, the others
        argv = controller_argv(config, controller, ros_args)  # inactive until switched to
        if argv:
            argvs['controller' if i == 0 else f'controller_{controller}'] = argv
    argvs['plant'] = [executable(*PLANTS[config.plant]), *ros_args]
    return with_prefixes(argvs, config)


def controller_argv(config, controller, ros_args):
    """How a controller of the run starts: its executable with the run's parameter files,
    or a node of the user's own with its command (declared, or --controller-cmd) and its
    model and amplitude as -p; None where the user starts it."""
    spec = CONTROLLERS[controller]
    if not isinstance(spec, ExternalSpec):
        return [executable(spec.executable_package, spec.executable), *spec.arguments, *ros_args]
    command = getattr(spec, 'command', '') or config.controller_cmd
    if not command:
        return None
    values = config.node_parameters()['controller']
    return [*shlex.split(command), *controller_ros_args(values['mu'], values['lam'])]


def role_prefix(config, role: str) -> list[str]:
    """What a process of the run (its role: recorder, plant, controller..., composed) is
    started under: SCHED_FIFO at the run's rt_priority (config.check_rt_priority has checked
    that it is granted), and pinned to its CPUs (config.check_loop_cpus has checked them).
    The recorder gets the priority too: the plant's reliable writers wait for its
    acknowledgements, and a recorder starved by a real-time plant and controller stops its
    heartbeat (measured at 2 and 5 kHz here: 4 of 6 runs failed so).  It is pinned apart
    from the loop: on 2 cores, a recorder that shares the loop's core delays its wake-ups
    (docs/real-time.md)."""
    prefix, loop_cpus = [], config.pinned_cpus
    if loop_cpus:
        prefix += ['taskset', '-c', recorder_cpus(loop_cpus) if role == 'recorder' else loop_cpus]
    if config.rt_priority:
        prefix += ['chrt', '-f', str(config.rt_priority)]
    return prefix


def with_prefixes(argvs, config):
    """The command lines, each under its role's prefix."""
    return {role: [*role_prefix(config, role), *argv] for role, argv in argvs.items()}

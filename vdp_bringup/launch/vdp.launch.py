"""One run of the van der Pol loop: recorder, the chosen controllers and the plant.

  ros2 launch vdp_bringup vdp.launch.py controller:=c mu:=1.0 lam:=5.0 bag:=runs/c
  ros2 launch vdp_bringup vdp.launch.py controller:=c noise_std:=0.05 delay_steps:=2 \\
      switch_at:=20:fb bag:=runs/c-then-fb
  ros2 launch vdp_bringup vdp.launch.py controller:=ff \\
      params_file:=$(ros2 pkg prefix vdp_bringup)/share/vdp_bringup/config/paper_mu3_lam5.yaml

Every option of `vdp run` is a launch argument of the same name (underscores for dashes),
read by the same checks into the same RunConfig, whose nodes get the same parameter files
`vdp run` writes (vdp_bringup/axes.py declares the loop variables once).
"""

import os
import shlex
import shutil
import sys
import tempfile

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    ExecuteProcess,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
)
from launch.event_handlers import OnShutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vdp_bringup.axes import run_axes
from vdp_bringup.controllers import COMPOSED, CONTROLLERS, EXTERNAL, PLANTS, RECORDER
from vdp_bringup.launcher import RunConfig
from vdp_bringup.launcher.executables import loop_environment, role_prefix
from vdp_bringup.launcher.load import BUSY_LOOP
from vdp_bringup.launcher.params_file import write_params_files
from vdp_plant.bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION
from vdp_plant.errors import ParameterError
from vdp_plant.topics import PLANT_NODE, RECORDER_NODE

# The run's own arguments; the loop variables' follow from axes.py.
RUN_ARGUMENTS = {
    'controller': ('ff', f"one of {', '.join(CONTROLLERS)} (external: a node you start)"),
    'mu': ('1.0', 'van der Pol mu of the plant and of the controller model'),
    'lam': ('5.0', 'amplitude L of the desired trajectory'),
    't_end': ('50.0', 'end of the run, s'),
    'x0': ('1.0,0.0', 'initial state X,V'),
    'integrator': ('rk4', 'plant integrator: rk4 or dopri5'),
    'switch_at': ('', "switches of the active controller 'T:CONTROLLER;T:CONTROLLER'"),
    'standby': ('', 'more controllers side by side, C1,C2'),
    'bag': ('vdp_bag', 'rosbag2 directory the recorder creates'),
    'params_file': ('', 'optional parameter file applied to every node (e.g. a paper case)'),
    'compression': (DEFAULT_COMPRESSION, f"of the bag's chunks: {', '.join(COMPRESSIONS)}"),
}


def axis_arguments():
    """{name: (default text, description)} of the loop variables that are `vdp run` options."""
    def text(value):
        if value is None:
            return ''
        if isinstance(value, tuple):
            return ':'.join(str(item) for item in value)
        return str(value).lower() if isinstance(value, bool) else str(value)
    return {name: (text(axis.axis.default), axis.axis.help)
            for name, axis in run_axes().items() if axis.option}


def config_from(value) -> RunConfig:
    """The RunConfig of the launch arguments, checked as `vdp run` checks its options."""
    switches = []
    for item in filter(None, value['switch_at'].split(';')):
        when, _, controller = item.partition(':')
        switches.append((float(when), controller))
    config = RunConfig(
        bag=value['bag'], controller=value['controller'], mu=float(value['mu']),
        lam=float(value['lam']), t_end=float(value['t_end']),
        x0=tuple(float(v) for v in value['x0'].split(',')), integrator=value['integrator'],
        switch_at=tuple(switches), standby=tuple(filter(None, value['standby'].split(','))),
        params_files=(value['params_file'],) if value['params_file'] else (),
        compression=value['compression'], overwrite=False)
    for name in axis_arguments():
        if value[name] != '':
            config.set_axis(name, value[name])
    if config.backend != 'dds':  # launch starts processes: the nodes meet over DDS
        raise ParameterError('backend: ros2 launch starts the nodes over DDS; for the direct '
                             'backend use vdp run --backend direct')
    config.validated()
    return config


def nodes(config, files):
    """The run's processes: every node reads the run's parameter files, and is started
    under its role's prefix (SCHED_FIFO, pinned CPUs), as vdp run starts it."""
    def prefix(role):
        return shlex.join(role_prefix(config, role)) or None
    if config.composed:
        chosen = [arg for c in config.controllers() for arg in ('--controller', c)]
        return [Node(package=COMPOSED[0], executable=COMPOSED[1], output='screen',
                     arguments=chosen, parameters=files, prefix=prefix('composed'))]
    controllers = [CONTROLLERS[c] for c in config.controllers() if c != EXTERNAL]
    return [
        Node(package=RECORDER[0], executable=RECORDER[1], name=RECORDER_NODE, output='screen',
             parameters=files, prefix=prefix('recorder')),
        # controller:=external: the user starts their own node (docs/protocol.md).
        *(Node(package=spec.executable_package, executable=spec.executable,
               name=spec.node_name, output='screen', arguments=list(spec.arguments),
               parameters=files, prefix=prefix('controller')) for spec in controllers),
        Node(package=PLANTS[config.plant][0], executable=PLANTS[config.plant][1],
             name=PLANT_NODE, output='screen', parameters=files, prefix=prefix('plant')),
    ]


def launch_setup(context):
    names = {**RUN_ARGUMENTS, **axis_arguments()}
    value = {name: LaunchConfiguration(name).perform(context) for name in names}
    try:
        config = config_from(value)
    except (ParameterError, ValueError) as error:
        raise RuntimeError(f'vdp.launch.py: {str(error).splitlines()[0]}') from None
    folder = tempfile.mkdtemp(prefix='vdp-launch-')
    files = write_params_files(folder, config)
    # The nodes read their parameter files as they start: the folder goes with the launch.
    removal = RegisterEventHandler(OnShutdown(
        on_shutdown=lambda event, context: shutil.rmtree(folder, ignore_errors=True)))
    load = [ExecuteProcess(cmd=[sys.executable, '-c', BUSY_LOOP], output='log')
            for _ in range(config.cpu_load)]
    return [removal, *load, *nodes(config, files)]


def generate_launch_description():
    # The loop's environment (its Fast DDS settings, ...), as vdp run gives it, but for the
    # variables the user has set.
    loop = [SetEnvironmentVariable(name, value) for name, value in loop_environment().items()
            if name not in os.environ]
    arguments = {**RUN_ARGUMENTS, **axis_arguments()}
    return LaunchDescription(
        loop + [DeclareLaunchArgument(name, default_value=default, description=description)
               for name, (default, description) in arguments.items()]
        + [OpaqueFunction(function=launch_setup)])

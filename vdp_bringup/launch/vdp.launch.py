"""One run of the van der Pol loop: recorder, a chosen controller and the plant.

  ros2 launch vdp_bringup vdp.launch.py controller:=c mu:=1.0 lam:=5.0 bag:=runs/c
  ros2 launch vdp_bringup vdp.launch.py controller:=ff \\
      params_file:=$(ros2 pkg prefix vdp_bringup)/share/vdp_bringup/config/paper_mu3_lam5.yaml

The same nodes and parameters as `vdp run`.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vdp_bringup.controllers import CONTROLLERS, EXTERNAL, PLANT, RECORDER
from vdp_bringup.launcher.config import recorded_topics
from vdp_bringup.launcher.executables import DDS_PROFILES_VARIABLE, dds_profiles
from vdp_plant.bag_storage import COMPRESSIONS, DEFAULT_COMPRESSION
from vdp_plant.topics import DEFAULT_RECORDED_TOPICS, PLANT_NODE, RECORDER_NODE

ARGUMENTS = {
    'controller': ('ff', f"one of {', '.join(CONTROLLERS)} (external: a node you start)"),
    'mu': ('1.0', 'van der Pol mu of the plant and of the controller model'),
    'lam': ('5.0', 'amplitude L of the desired trajectory'),
    't_end': ('50.0', 'end of the run, s'),
    'dt': ('0.01', 'loop step, s'),
    'delay_steps': ('0', 'steps a command waits before it acts'),
    'force_limit': ('0.0', "the actuator's |F| at most (0: no limit)"),
    'clock': ('lockstep', 'lockstep, or wall: the plant steps every dt / real_time_factor of '
              'wall time and records each command\'s latency on /vdp/timing'),
    'real_time_factor': ('1.0', 'on the wall clock, simulated s per wall s'),
    'bag': ('vdp_bag', 'rosbag2 directory the recorder creates'),
    'params_file': ('', 'optional parameter file applied to every node (e.g. a paper case)'),
    'compression': (DEFAULT_COMPRESSION, f"of the bag's chunks: {', '.join(COMPRESSIONS)}"),
}


def launch_setup(context):
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    spec = CONTROLLERS[value['controller']]
    extra = [value['params_file']] if value['params_file'] else []
    mu, lam = float(value['mu']), float(value['lam'])
    recorder = {'bag': value['bag'], 'use_sim_time': True, 'compression': value['compression']}
    controller = {'mu': mu, 'lam': lam, 'use_sim_time': True}
    if spec.needs_dt:
        controller['dt'] = float(value['dt'])
    actuator = {'delay_steps': int(value['delay_steps']),
                'force_limit': float(value['force_limit'])}
    if spec.knows_actuator:
        controller.update(actuator)
    topics = recorded_topics(spec.name)
    if topics != DEFAULT_RECORDED_TOPICS:
        recorder['topics'] = topics
    # controller:=external: the user starts their own node (docs/protocol.md).
    controllers = [] if spec.name == EXTERNAL else [
        Node(package=spec.executable_package, executable=spec.executable, name=spec.node_name,
             output='screen', arguments=list(spec.arguments), parameters=[controller, *extra])]
    return [
        Node(package=RECORDER[0], executable=RECORDER[1], name=RECORDER_NODE, output='screen',
             parameters=[recorder, *extra]),
        *controllers,
        Node(package=PLANT[0], executable=PLANT[1], name=PLANT_NODE, output='screen',
             parameters=[{'mu': mu, 't_end': float(value['t_end']), 'dt': float(value['dt']),
                          'clock': value['clock'],
                          'real_time_factor': float(value['real_time_factor']), **actuator},
                         *extra]),
    ]


def generate_launch_description():
    # The loop's Fast DDS settings, as vdp run gives them, unless the user has their own.
    dds = [] if DDS_PROFILES_VARIABLE in os.environ else \
        [SetEnvironmentVariable(DDS_PROFILES_VARIABLE, dds_profiles())]
    return LaunchDescription(
        dds + [DeclareLaunchArgument(name, default_value=default, description=description)
               for name, (default, description) in ARGUMENTS.items()]
        + [OpaqueFunction(function=launch_setup)])

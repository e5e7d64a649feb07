"""One run of the van der Pol loop: recorder, a chosen controller and the plant.

  ros2 launch vdp_plant vdp.launch.py controller:=c mu:=1.0 lam:=5.0 bag:=runs/c
  ros2 launch vdp_plant vdp.launch.py controller:=ff \\
      params_file:=$(ros2 pkg prefix vdp_plant)/share/vdp_plant/config/paper_mu3_lam5.yaml

The same nodes and parameters as `vdp run`, which is the tested way to start a
run; this file is for a full ROS 2 install with launch_ros.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from vdp_plant.protocol import DEFAULT_RECORDED_TOPICS
from vdp_plant.registry import CONTROLLERS

ARGUMENTS = {
    'controller': ('ff', f"one of {', '.join(CONTROLLERS)}"),
    'mu': ('1.0', 'van der Pol mu of the plant and of the controller model'),
    'lam': ('5.0', 'amplitude L of the desired trajectory'),
    't_end': ('50.0', 'end of the run, s'),
    'dt': ('0.01', 'loop step, s'),
    'bag': ('vdp_bag', 'rosbag2 directory the recorder creates'),
    'params_file': ('', 'optional parameter file applied to every node (e.g. a paper case)'),
}


def launch_setup(context):
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    spec = CONTROLLERS[value['controller']]
    extra = [value['params_file']] if value['params_file'] else []
    mu, lam = float(value['mu']), float(value['lam'])
    recorder = {'bag': value['bag'], 'use_sim_time': True}
    if spec.extra_topics:
        recorder['topics'] = DEFAULT_RECORDED_TOPICS + list(spec.extra_topics)
    return [
        Node(package='vdp_plant', executable='recorder', name='recorder', output='screen',
             parameters=[recorder, *extra]),
        Node(package=spec.package, executable=spec.executable, name=spec.node_name,
             output='screen', parameters=[{'mu': mu, 'lam': lam, 'use_sim_time': True}, *extra]),
        Node(package='vdp_plant', executable='plant', name='plant', output='screen',
             parameters=[{'mu': mu, 't_end': float(value['t_end']), 'dt': float(value['dt'])},
                         *extra]),
    ]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, (default, description) in ARGUMENTS.items()]
        + [OpaqueFunction(function=launch_setup)])

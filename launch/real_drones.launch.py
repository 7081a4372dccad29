"""ros2 launch angle_coverage_ros real_drones.launch.py config:=FILE drones:=FILE
[model:=compressed|exact] [drone_namespace:=drone{id}] [rviz:=true]
[nodes:=all|importance,controllers]

Real drones (docs/real_drones.md): the importance node and one controller per drone, no
simulator, free-running on wall time (use_sim_time false). Each drone's pose and cmd_vel are
remapped onto its own topics, and the pose subscriptions take the QoS of the drones file
(config/real_drones.yaml), both from angle_coverage_ros/launcher/graph.py.
"""
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from angle_coverage_ros.launcher.graph import PACKAGE, launch_arguments, launch_graph

SHARE = Path(get_package_share_directory(PACKAGE))


def nodes(context):
    values = {name: LaunchConfiguration(name).perform(context) for name, _, _ in
              launch_arguments(SHARE, real=True)}
    config, specs, overrides = launch_graph(values, simulated=False)
    return [Node(package=PACKAGE, executable=spec.executable, namespace=spec.namespace or None,
                 parameters=[str(config), overrides, spec.parameters],
                 remappings=list(spec.remappings), output="screen", emulate_tty=True)
            for spec in specs]


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default, description=text)
            for name, default, text in launch_arguments(SHARE, real=True)]
    rviz = Node(package="rviz2", executable="rviz2", arguments=["-d", str(SHARE / "rviz" / "mission.rviz")],
                condition=IfCondition(LaunchConfiguration("rviz")), output="screen")
    return LaunchDescription(args + [OpaqueFunction(function=nodes), rviz])

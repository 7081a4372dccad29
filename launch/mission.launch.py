"""ros2 launch angle_coverage_ros mission.launch.py [config:=FILE] [timing:=lock_step|free_running]
[model:=compressed|exact] [drone_namespace:=drone{id}] [rviz:=true] [drones_per_process:=1]
[nodes:=all|importance,controllers,simulator]

The simulated mission: the importance node, one controller per drone of the config's team and
the simulator, the same nodes with the same parameters and remaps as angle-coverage-launch
starts (angle_coverage_ros/launcher/graph.py). Without a recorder nothing is written; record
with `ros2 bag record -s mcap -a`, or use angle-coverage-launch for the results folder.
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
              launch_arguments(SHARE)}
    config, specs, overrides = launch_graph(values, simulated=True)
    return [Node(package=PACKAGE, executable=spec.executable, namespace=spec.namespace or None,
                 arguments=list(spec.arguments), parameters=[str(config), overrides, spec.parameters],
                 remappings=list(spec.remappings), output="screen", emulate_tty=True)
            for spec in specs]


def generate_launch_description():
    args = [DeclareLaunchArgument(name, default_value=default, description=text)
            for name, default, text in launch_arguments(SHARE)]
    rviz = Node(package="rviz2", executable="rviz2", arguments=["-d", str(SHARE / "rviz" / "mission.rviz")],
                condition=IfCondition(LaunchConfiguration("rviz")), output="screen")
    return LaunchDescription(args + [OpaqueFunction(function=nodes), rviz])

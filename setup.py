from glob import glob

from setuptools import find_packages, setup

package_name = "angle_coverage_ros"

# The ROS 2 Jazzy wheels make a plain venv a ROS prefix; in a colcon workspace the same
# packages come from the ROS installation, so they are an extra, not a hard requirement.
ros = ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "benchmarks"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
        ("share/" + package_name + "/config/sites", glob("config/sites/*")),
        ("share/" + package_name + "/config/scale", glob("config/scale/*")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/rviz", glob("rviz/*")),
        # ros2 run looks for executables in lib/<package>; pip ignores setup.cfg's script
        # dirs, so the node executables travel as data files (colcon installs them too).
        # (the two command lines too, so that a pip install lists the same five executables
        # as a colcon build, whose console scripts land there)
        ("lib/" + package_name, ["scripts/importance_node", "scripts/controller_node",
                                 "scripts/controller_group",
                                 "scripts/simulator_node", "scripts/angle-coverage-sim",
                                 "scripts/angle-coverage-launch"]),
    ],
    python_requires=">=3.11",
    install_requires=["setuptools", "numpy>=1.24", "numba>=0.60", "pyyaml>=6",
                      "mcap-ros2-support>=0.5", "matplotlib>=3.7", "pillow>=9", "scipy>=1.10",
                      "quadprog>=0.1.12",
                      "daqp>=0.6", "cvxopt>=1.3", "qpsolvers>=4.0", "osqp>=1.0"],
    # live: angle-coverage-launch --foxglove (a WebSocket server for Foxglove)
    extras_require={"ros": ros, "live": ["foxglove-sdk>=0.30"],
                    "test": ros + ["pytest>=8", "hypothesis>=6", "colcon-common-extensions",
                                   "foxglove-sdk>=0.30", "websockets>=12"]},
    zip_safe=True,
    maintainer="angle_coverage_ros maintainers",
    maintainer_email="maintainers@angle-coverage-ros.dev",
    description="Angle-aware coverage control for drone networks (ROS 2 Jazzy)",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "angle-coverage-sim = angle_coverage_ros.commands:sim",
            "angle-coverage-launch = angle_coverage_ros.commands:launch",
        ],
    },
)

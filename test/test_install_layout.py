"""ros2 run's view of an install: colcon into a workspace, and pip into a prefix.

`ros2 run <pkg> <exe>` looks, in every prefix on AMENT_PREFIX_PATH, for the marker
share/ament_index/resource_index/packages/<pkg> and runs lib/<pkg>/<exe>; `ros2_run` below
does exactly that, since ros2cli is not on PyPI.
"""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import Twist
from rclpy.executors import SingleThreadedExecutor

from angle_coverage_ros.ros.interface import STREAM_QOS
from support import REPO, node_result

PACKAGE = "angle_coverage_ros"
NODES = ("importance_node", "controller_node", "simulator_node")
EXECUTABLES = sorted(NODES + ("controller_group", "angle-coverage-sim", "angle-coverage-launch"))
LAUNCH_FILES = ["mission.launch.py", "real_drones.launch.py"]
SOURCES = ("package.xml", "setup.py", "setup.cfg", "resource", "angle_coverage_ros", "config",
           "launch", "rviz", "scripts", "README.md")


def installed(prefix: Path) -> None:
    """What `ros2 pkg executables` and `ros2 launch` find: the six executables in
    lib/<pkg>, the launch files and the RViz config in share/<pkg>."""
    exes = sorted(p.name for p in (prefix / "lib" / PACKAGE).iterdir()
                  if p.is_file() and os.access(p, os.X_OK))
    assert exes == EXECUTABLES
    share = prefix / "share" / PACKAGE
    assert sorted(p.name for p in (share / "launch").glob("*.launch.py")) == LAUNCH_FILES
    assert (share / "rviz" / "mission.rviz").is_file()
    assert (share / "config" / "real_drones.yaml").is_file()


def ros2_run(prefixes: list[Path], exe: str) -> Path:
    for prefix in prefixes:
        if (prefix / "share/ament_index/resource_index/packages" / PACKAGE).is_file():
            path = prefix / "lib" / PACKAGE / exe
            if path.is_file() and os.access(path, os.X_OK):
                return path
    raise FileNotFoundError(f"no executable {exe} of {PACKAGE} in {prefixes}")


def copy_sources(dest: Path) -> None:
    for name in SOURCES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dest / name)


def venv_env(**extra) -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.update(extra)
    return env


def answers_on_its_topic(exe: Path, config: Path, env: dict, domain: int) -> None:
    """Start the installed controller of drone 1 free-running (on wall time) and receive its
    command: with no psi or pose yet, the documented zero velocity."""
    env = {**env, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    proc = subprocess.Popen([str(exe), "--ros-args", "--params-file", str(config),
                             "-p", "ros.timing:=free_running", "-r", "__ns:=/drone1",
                             "-p", "drone_id:=1"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("layout_probe", context=ctx)
        got = []
        node.create_subscription(Twist, "/drone1/cmd_vel", got.append, STREAM_QOS)   # free-running cmd_vel
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 60
        while not got and time.monotonic() < deadline and proc.poll() is None:
            ex.spin_once(timeout_sec=0.1)
        assert got, proc.stdout.read().decode() if proc.poll() is not None else "no pose in 60 s"
        assert (got[0].linear.x, got[0].linear.y) == (0.0, 0.0)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
        assert node_result(proc.returncode, out.decode(errors="replace")) == 0


def test_colcon_build_installs_executables_and_marker(tmp_path):
    ws = tmp_path / "ws"
    src = ws / "src" / PACKAGE
    src.mkdir(parents=True)
    copy_sources(src)
    colcon = Path(sys.executable).parent / "colcon"
    proc = subprocess.run([str(colcon), "build"], cwd=ws, env=venv_env(), capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    prefix = ws / "install" / PACKAGE
    for exe in NODES:
        assert ros2_run([prefix], exe).parent == prefix / "lib" / PACKAGE
    installed(prefix)
    assert (prefix / "share" / PACKAGE / "package.xml").is_file()
    config = prefix / "share" / PACKAGE / "config" / "paper.yaml"
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = venv_env(PYTHONPATH=f"{site}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
                   AMENT_PREFIX_PATH=f"{prefix}{os.pathsep}{sys.prefix}")
    answers_on_its_topic(ros2_run([prefix], "controller_node"), config, env, 190)


def test_pip_install_puts_executables_where_ros2_run_looks(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    copy_sources(src)
    prefix = tmp_path / "prefix"
    # --ignore-installed: without it pip would first uninstall the copy this venv runs on
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--ignore-installed", "--prefix", str(prefix), str(src)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for exe in NODES:
        ros2_run([prefix], exe)
    installed(prefix)
    assert (prefix / "share" / PACKAGE / "config" / "paper.yaml").is_file()
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = venv_env(PYTHONPATH=str(site))
    answers_on_its_topic(ros2_run([prefix], "controller_node"),
                    prefix / "share" / PACKAGE / "config" / "paper.yaml", env, 191)


def test_package_xml_declares_every_python_dependency():
    """rosdep installs what package.xml names: each of setup.py's requirements has its
    exec_depend (rosdep's key: python3-<name>, or python3-<name>-pip for pip-only ones)."""
    import re
    setup = (REPO / "setup.py").read_text()
    required = re.search(r"install_requires=\[(.*?)\]", setup, flags=re.S).group(1)
    names = {re.match(r"[A-Za-z0-9_\-]+", r).group(0).lower()
             for r in re.findall(r'"([^"]+)"', required)} - {"setuptools"}
    keys = set(re.findall(r"<exec_depend>(.*?)</exec_depend>", (REPO / "package.xml").read_text()))
    rosdep = {"pillow": "pil", "pyyaml": "yaml"}
    missing = [n for n in sorted(names)
               if not {f"python3-{rosdep.get(n, n)}", f"python3-{n}-pip"} & keys]
    assert not missing, missing

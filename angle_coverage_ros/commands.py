"""The two commands as the console scripts, `ros2 run` and `python -m` start them. Each
imports its module inside the guard: Ctrl-C while Python loads numpy, numba and rclpy (a
second or two), or before the command handles signals itself, ends it with one line and the
shell's code, not a traceback."""
from __future__ import annotations

import importlib
import sys


def _start(module: str, prog: str) -> int:
    try:
        return importlib.import_module(module).main()
    except KeyboardInterrupt as e:      # Interrupted (analysis/record.py) carries SIGTERM's code
        print(f"{prog}: interrupted while starting: nothing written", file=sys.stderr)
        return getattr(e, "exit_code", 130)


def launch() -> int:
    return _start("angle_coverage_ros.launcher.cli", "angle-coverage-launch")


def sim() -> int:
    return _start("angle_coverage_ros.sim.cli", "angle-coverage-sim")

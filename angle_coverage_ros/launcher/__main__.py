"""python -m angle_coverage_ros.launcher: the same as angle-coverage-launch."""
import sys

from angle_coverage_ros.commands import launch

sys.exit(launch())

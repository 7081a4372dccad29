"""python -m angle_coverage_ros.launcher: the same as angle-coverage-launch."""
import sys

from angle_coverage_ros.launcher.cli import main

sys.exit(main())

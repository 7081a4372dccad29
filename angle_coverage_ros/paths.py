"""Where the package's data files are, installed (share/angle_coverage_ros) or in a checkout."""
from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = "angle_coverage_ros"


def share_dir() -> Path:
    """share/angle_coverage_ros of the prefix this package is installed in, else the checkout."""
    here = Path(__file__).resolve().parent
    for prefix in (Path(sys.prefix), here.parents[3] if len(here.parents) > 3 else None):
        if prefix is not None and (prefix / "share" / PACKAGE / "config").is_dir():
            return prefix / "share" / PACKAGE
    return here.parent


def default_config() -> Path:
    return share_dir() / "config" / "paper.yaml"

"""Where the package's data files are: a checkout's own, else its install prefix's share/."""
from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = "angle_coverage_ros"


def share_dir() -> Path:
    """The checkout (editable installs use its files, not the copies made at install time),
    else share/angle_coverage_ros of the prefix: the venv (pip) or the colcon install space."""
    here = Path(__file__).resolve().parent
    if (here.parent / "config" / "paper.yaml").is_file() and (here.parent / "package.xml").is_file():
        return here.parent
    prefixes = [Path(sys.prefix)]
    if len(here.parents) > 3:   # <prefix>/lib/pythonX.Y/site-packages/angle_coverage_ros
        prefixes.insert(0, here.parents[3])
    for prefix in prefixes:
        if (prefix / "share" / PACKAGE / "config").is_dir():
            return prefix / "share" / PACKAGE
    return here.parent


def default_config() -> Path:
    return share_dir() / "config" / "paper.yaml"


def udp_only_profile() -> Path:
    """Fast DDS profile with UDP as the only transport (see the file for why)."""
    return share_dir() / "config" / "fastdds_udp.xml"


def network_profile() -> Path:
    """Fast DDS profile of a graph on several hosts: UDP on every interface, peers through
    the discovery server (see the file)."""
    return share_dir() / "config" / "fastdds_network.xml"

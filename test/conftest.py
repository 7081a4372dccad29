import os

import numpy as np
import pytest

from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters, load_parameters
from angle_coverage_ros.paths import default_config, udp_only_profile

# The tests kill nodes with SIGKILL: every participant of this process too talks UDP only,
# as the launcher's nodes do (a killed shared-memory peer can stall its readers).
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(udp_only_profile()))


@pytest.fixture(scope="session")
def paper() -> MissionParameters:
    return load_parameters(default_config())


@pytest.fixture(scope="session")
def paper_ros():
    """The ros.* settings of config/paper.yaml."""
    from angle_coverage_ros.ros.settings import load_settings
    return load_settings(default_config())


@pytest.fixture(scope="session")
def paper_importance(paper):
    """psi of the paper's case after a few steps of decay, so that it is not uniform."""
    imp, _ = ImportanceGrid.from_parameters(paper)
    rng = np.random.default_rng(7)
    pos = paper.initial_positions_array()
    for _ in range(30):
        pos = pos + rng.uniform(-0.05, 0.05, pos.shape)
        imp.decay(pos, 0.1)
    return imp

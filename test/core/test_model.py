"""Both importance models implement the one ImportanceModel protocol, with the protocol's
signatures: code above core calls any of them on either model."""
import inspect

import pytest

from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.model import ImportanceModel


PROTOCOL = {name: inspect.signature(f) for name, f in vars(ImportanceModel).items()
            if inspect.isfunction(f) and not name.startswith("_")}


def test_the_protocol_names_what_the_layers_above_call():
    assert {"objective", "partition_sums", "team_sums", "covering_sums", "cell_moments",
            "block_mass", "per_square", "decay", "copy"} <= set(PROTOCOL)


@pytest.mark.parametrize("cls", [ImportanceGrid, ExactImportance])
def test_each_model_has_every_protocol_method_with_its_parameters(cls):
    for name, sig in PROTOCOL.items():
        method = getattr(cls, name, None)
        assert callable(method), f"{cls.__name__}.{name} is missing"
        got = list(inspect.signature(method).parameters)
        assert got[:len(sig.parameters)] == list(sig.parameters), (cls.__name__, name, got)

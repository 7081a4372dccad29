"""The parameter file a run's nodes read: the user's file with the run's overrides written in.

Given a parameter twice (a file, then `-p key:=value`), rcl keeps the kind it meets first in
its order (bool, int, double, string, arrays), whichever came last: `--duration 60` passed as
`-p control.duration:=60.0` over a file's `duration: 40` would leave the nodes flying 40 s.
One file with each value once cannot disagree with itself."""
from __future__ import annotations

from pathlib import Path

import yaml

from angle_coverage_ros.core.parameters import ParameterFileLoader, read_yaml


def _set(block: dict, key: str, value, create: bool) -> bool:
    """block's entry for the dotted key (flat or nested) set to value; False if it has none
    and create is False."""
    if key in block:
        block[key] = value
        return True
    *path, last = key.split(".")
    node = block
    for part in path:
        if not isinstance(node.get(part), dict):
            if not create:
                return False
            node[part] = {}
        node = node[part]
    if last in node or create:
        node[last] = value
        return True
    return False


def write_run_parameters(config: Path, overrides: list[str], path: Path) -> Path:
    """`config` with every override (key:=value, the value read as a parameter file reads
    it) set in each section that gives the key and in '/**', written to `path`."""
    doc = read_yaml(Path(config), "config")
    common = doc.setdefault("/**", {}).setdefault("ros__parameters", {})
    for text in overrides:
        key, _, raw = text.partition(":=")
        value = yaml.load(raw, Loader=ParameterFileLoader)
        for body in doc.values():
            if isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict):
                _set(body["ros__parameters"], key, value, create=False)
        _set(common, key, value, create=True)
    head = (f"# The parameters this run's nodes read: {config}\n"
            + "".join(f"# with {o}\n" for o in overrides))
    path.write_text(head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return path

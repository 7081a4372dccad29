"""The parameter file a run's nodes read: the user's file with the run's overrides written in.

Given a parameter twice (a file, then `-p key:=value`), rcl keeps the kind it meets first in
its order (bool, int, double, string, arrays), whichever came last: `--duration 60` passed as
`-p control.duration:=60.0` over a file's `duration: 40` would leave the nodes flying 40 s.
One file with each value once cannot disagree with itself."""
from __future__ import annotations

from pathlib import Path

import yaml

from angle_coverage_ros.core.parameters import read_yaml, resolve_map_path
from angle_coverage_ros.ros.parameters import RCL_TRUE, rcl_kind


class RclDumper(yaml.SafeDumper):
    """Quotes every string rcl would read as something else (1e3, inf, y, 0x10), where
    PyYAML quotes only what it would read so itself."""


RclDumper.add_representer(str, lambda dumper, s: dumper.represent_scalar(
    "tag:yaml.org,2002:str", s, style="'" if s and rcl_kind(s) != "string" else None))


def rcl_value(text: str):
    """The value rcl gives `-p key:=text`: a string as it stands (a path with ' #' or ': '
    included), numbers and booleans as rcl reads them, an array through YAML."""
    kind = rcl_kind(text)
    if kind == "string":
        return text[1:-1] if text[:1] in ("'", '"') and text[-1:] == text[:1] else text
    if kind == "bool":
        return text.strip() in RCL_TRUE
    if kind == "int":
        return int(text, 0)
    if kind == "double":
        t = text.strip().lower()
        return float(t.replace(".", "", 1)) if t.lstrip("+-") in (".inf", ".nan") else (
            float.fromhex(t) if t.lstrip("+-").startswith("0x") else float(t))
    return yaml.safe_load(text)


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


def _get(block: dict, key: str):
    """block's value for the dotted key (flat or nested), or None."""
    if key in block:
        return block[key]
    node = block
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def write_run_parameters(config: Path, overrides: list[str], path: Path) -> Path:
    """`config` with every override (key:=value, the value read as a parameter file reads
    it) set in each section that gives the key and in '/**', written to `path`. A relative
    target.importance_map in any section is made absolute against `config`'s folder: the
    nodes read this copy from another folder."""
    doc = read_yaml(Path(config), "config")
    for body in doc.values():
        if isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict):
            block = body["ros__parameters"]
            key = "target.importance_map"
            for k, v in resolve_map_path({key: _get(block, key)}, Path(config).parent).items():
                _set(block, k, v, create=False)
    common = doc.setdefault("/**", {}).setdefault("ros__parameters", {})
    for text in overrides:
        key, _, raw = text.partition(":=")
        value = rcl_value(raw)
        for body in doc.values():
            if isinstance(body, dict) and isinstance(body.get("ros__parameters"), dict):
                _set(body["ros__parameters"], key, value, create=False)
        _set(common, key, value, create=True)
    head = (f"# The parameters this run's nodes read: {config}\n"
            + "".join(f"# with {o}\n" for o in overrides))
    path.write_text(head + yaml.dump(doc, Dumper=RclDumper, sort_keys=False,
                                       default_flow_style=None))
    return path

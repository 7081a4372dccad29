"""The core stays pure numpy: nothing under core/ imports rclpy."""
import ast
from pathlib import Path

import angle_coverage_ros.core as core


def test_core_never_imports_rclpy():
    root = Path(core.__file__).parent
    files = list(root.rglob("*.py"))
    assert files
    for f in files:
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n.split(".")[0] == "rclpy" for n in names), f

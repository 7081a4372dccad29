"""OUT/parameters.yaml, the one file a launched run's nodes read, read back by rcl itself: every
shipped configuration keeps every value and its kind, and the run's options land as given
(paths with '#' or ': ' in them, numbers over a file's integers, strings rcl would read as
numbers or booleans)."""
import rclpy

from angle_coverage_ros.launcher.run_parameters import write_run_parameters
from angle_coverage_ros.paths import share_dir


def rcl_reads(path, node="controller_node"):
    """{name: value} of what rcl gives a node started with --params-file path."""
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(path)])
    try:
        n = rclpy.create_node(node, context=context)
        out = {k: v.value for k, v in n._parameter_overrides.items()}
        n.destroy_node()
        return out
    finally:
        rclpy.shutdown(context=context)


def same(a, b) -> bool:
    return type(a) is type(b) and (a == b or (isinstance(a, float) and a != a and b != b)) or (
        not isinstance(a, (str, bool, int, float)) and list(a) == list(b)
        and [type(x) for x in a] == [type(x) for x in b])


def test_every_shipped_configuration_reads_back_the_same(tmp_path):
    configs = sorted((share_dir() / "config").rglob("*.yaml"))
    configs = [c for c in configs if "ros__parameters" in c.read_text()]
    assert len(configs) >= 6
    for config in configs:
        written = write_run_parameters(config, [], tmp_path / f"{config.stem}.yaml")
        before, after = rcl_reads(config), rcl_reads(written)
        assert before.keys() == after.keys(), config
        for key in before:
            assert same(before[key], after[key]), (config, key, before[key], after[key])


def test_the_run_s_options_land_as_given(tmp_path):
    config = tmp_path / "user.yaml"
    text = (share_dir() / "config" / "paper.yaml").read_text()
    config.write_text(text.replace("duration: 40.0 ", "duration: 40   ").replace(
        'drone_namespace: drone{id}', "drone_namespace: '1e3'"))
    written = write_run_parameters(config, [
        "control.duration:=60.0", "ros.pace:=2", "ros.checkpoint_path:=/runs/run #2: a/ck.npz",
        "coverage.model:=exact", "ros.timing:=free_running"], tmp_path / "run.yaml")
    got = rcl_reads(written)
    assert got["control.duration"] == 60.0 and type(got["control.duration"]) is float
    assert got["ros.pace"] == 2
    assert got["ros.checkpoint_path"] == "/runs/run #2: a/ck.npz"
    assert got["coverage.model"] == "exact" and got["ros.timing"] == "free_running"
    assert got["ros.drone_namespace"] == "1e3"            # a string, as the user quoted it

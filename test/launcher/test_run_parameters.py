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
            if key == "target.importance_map" and before[key]:   # the copy's is absolute
                before[key] = str(config.parent / before[key])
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


def test_a_relative_map_in_any_section_is_made_absolute_against_the_file(tmp_path, monkeypatch):
    """The nodes read the run's copy from the output folder: a relative target.importance_map
    in a node's own section (nested or dotted) would be read from there. It is written
    absolute, against the user's file's folder; '~/' is the home folder; '/**' too."""
    site = tmp_path / "site"
    site.mkdir()
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    config = site / "c.yaml"
    config.write_text('/**:\n  ros__parameters:\n    target: {importance_map: "maps/w.npy"}\n'
                      '/**/controller_node:\n  ros__parameters:\n'
                      '    target: {importance_map: "m.npy"}\n'
                      'importance_node:\n  ros__parameters:\n'
                      '    target.importance_map: "~/w.png"\n'
                      'simulator_node:\n  ros__parameters:\n'
                      '    target.importance_map: "/abs/x.npy"\n')
    (tmp_path / "out").mkdir()
    written = write_run_parameters(config, [], tmp_path / "out" / "parameters.yaml")
    assert rcl_reads(written, "controller_node")["target.importance_map"] == str(site / "m.npy")
    assert rcl_reads(written, "importance_node")["target.importance_map"] == str(tmp_path / "home" / "w.png")
    assert rcl_reads(written, "simulator_node")["target.importance_map"] == "/abs/x.npy"
    assert rcl_reads(written, "other")["target.importance_map"] == str(site / "maps" / "w.npy")

"""The ros.* parameters (ros/settings.py): read from the same file as the mission's, each bad
value refused with its name and what is allowed, and the mission loader leaves them alone."""
import subprocess
import sys

import pytest
import yaml

from angle_coverage_ros.core.parameters import ParameterError, load_parameters
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.ros.settings import RosSettings, load_settings


def with_ros(tmp_path, **ros):
    doc = yaml.safe_load(default_config().read_text())
    doc["/**"]["ros__parameters"]["ros"].update(ros)
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_paper_file_settings():
    r = load_settings(default_config())
    assert (r.timing, r.command_type, r.drone_namespace) == ("lock_step", "twist", "drone{id}")
    assert r.namespace(3) == "/drone3"
    assert RosSettings(drone_namespace="/fleet/cf{id}").namespace(12) == "/fleet/cf12"
    assert r == RosSettings()       # the defaults are the paper file's


BAD = [("timing", "sometimes"), ("command_type", "pose"), ("drone_namespace", "drone"),
       ("drone_namespace", "9drone{id}"), ("drone_namespace", "{id}"),
       ("drone_namespace", "/fleet/{id}"), ("input_timeout", 0.0), ("command_timeout", -1.0),
       ("lockstep_timeout", float("nan")), ("visualization_period", 0.0),
       ("checkpoint_period", "often"), ("checkpoint_path", 3.0)]


@pytest.mark.parametrize("attr,value", BAD, ids=[f"{a}={v!r}" for a, v in BAD])
def test_each_bad_setting_is_refused_with_its_name(tmp_path, attr, value):
    path = with_ros(tmp_path, **{attr: value})
    with pytest.raises(ParameterError) as err:
        load_settings(path)
    assert err.value.name == f"ros.{attr}"
    assert str(err.value).split(": ", 1)[1]
    load_parameters(path)       # the mission's loader does not judge ros.* keys


def test_team_poses_need_lock_step(tmp_path):
    """The free-running simulator emulates each drone's poses on its own topic, late and at its
    own times: one team message a round is a lock-step thing."""
    with pytest.raises(ParameterError, match="'ros.pose_topics' = 'team'.*needs ros.timing lock_step"):
        load_settings(with_ros(tmp_path, pose_topics="team", timing="free_running"))
    with pytest.raises(ParameterError, match="'ros.pose_topics'.*per_drone, team"):
        load_settings(with_ros(tmp_path, pose_topics="swarm"))
    assert load_settings(with_ros(tmp_path, pose_topics="team")).pose_topics == "team"


def test_team_commands_need_lock_step(tmp_path):
    """Real drones and the free-running simulator read each drone's cmd_vel."""
    with pytest.raises(ParameterError,
                       match="'ros.command_topics' = 'team'.*needs ros.timing lock_step"):
        load_settings(with_ros(tmp_path, command_topics="team", timing="free_running"))
    with pytest.raises(ParameterError, match="'ros.command_topics'.*per_drone, team"):
        load_settings(with_ros(tmp_path, command_topics="each"))
    assert load_settings(with_ros(tmp_path, command_topics="team")).command_topics == "team"


def test_unknown_and_missing_settings_are_named(tmp_path):
    with pytest.raises(ParameterError, match="'ros.timeing'.*unknown"):
        load_settings(with_ros(tmp_path, timeing="lock_step"))
    doc = yaml.safe_load(default_config().read_text())
    del doc["/**"]["ros__parameters"]["ros"]["timing"]
    path = tmp_path / "missing.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ParameterError, match="'ros.timing'.*missing"):
        load_settings(path)


def test_offline_simulator_refuses_a_bad_setting(tmp_path):
    """One file, one verdict: the offline driver reads no ros.* key but refuses a bad one."""
    path = with_ros(tmp_path, timing="sometimes")
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.sim.cli", "--config",
                           str(path), "--out", str(tmp_path / "o")], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert "'ros.timing'" in proc.stderr and "lock_step" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_checkpoint_path_that_would_lose_a_file_or_cannot_be_written_is_refused(tmp_path):
    """A folder, a file in a missing folder or under a file, and a file that is not a
    checkpoint (the launcher removes an earlier run's, the node overwrites it) are refused
    where the importance node runs, naming why; the file is left as it was. A new file and an
    earlier checkpoint pass."""
    import numpy as np
    from angle_coverage_ros.ros.checkpoint import save_checkpoint
    precious = tmp_path / "notes.txt"
    precious.write_text("field notes")
    (tmp_path / "plain").write_text("")
    for path, says in ((tmp_path, "is a folder"), (precious, "is a file that is not a checkpoint"),
                       (tmp_path / "plain" / "x.npz", "is not a folder"),
                       (tmp_path / "missing" / "x.npz", "does not exist")):
        with pytest.raises(ParameterError) as err:
            RosSettings(checkpoint_path=str(path)).check_checkpoint_path()
        assert err.value.name == "ros.checkpoint_path" and says in str(err.value), str(err.value)
    assert precious.read_text() == "field notes"
    array = tmp_path / "psi.npy"                # an array, not a checkpoint archive
    np.save(array, np.ones(3))
    with pytest.raises(ParameterError, match="is a file that is not a checkpoint"):
        RosSettings(checkpoint_path=str(array)).check_checkpoint_path()
    earlier = tmp_path / "earlier.npz"
    save_checkpoint(earlier, np.ones((3, 3)), 0, load_parameters(default_config()))
    for path in (tmp_path / "new.npz", earlier):
        RosSettings(checkpoint_path=str(path)).check_checkpoint_path()
    # only where the importance node runs: a host without the folder may still hold the file
    assert RosSettings(checkpoint_path=str(tmp_path / "missing" / "x.npz")).checkpoint_path


def test_each_nodes_own_section_is_judged_as_that_node_reads_it(tmp_path):
    """A bad value in a node's own section (read on top of '/**' only by that node) is refused
    by every command naming the section; node keys and QoS overrides there are not refused;
    a value beside ros__parameters (rcl refuses the file) and an integer rcl would read as a
    double are refused too."""
    from angle_coverage_ros.ros.settings import check_node_sections
    base = default_config().read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(base + "/**/simulator_node:\n  ros__parameters:\n    coverage:\n"
                   "      sigma: -1.0\n")
    with pytest.raises(ParameterError) as err:
        check_node_sections(bad)
    assert err.value.name == "coverage.sigma" and "(in section /**/simulator_node)" in str(err.value)
    good = tmp_path / "good.yaml"
    good.write_text(base + "/drone1/controller_node:\n  ros__parameters:\n    drone_id: 1\n"
                    "    expected_readers: 2\n    qos_overrides:\n      /drone1/pose:\n"
                    "        subscription:\n          depth: 5\n"
                    "crazyflie_server:\n  ros__parameters:\n    robots: 3\n")   # not ours
    check_node_sections(good)
    load_parameters(good)
    beside = tmp_path / "beside.yaml"
    beside.write_text(base.replace("/**:\n  ros__parameters:\n", "/**:\n  foo: 1\n  ros__parameters:\n", 1))
    with pytest.raises(ParameterError, match="section '/\\*\\*' holds 'foo' beside ros__parameters"):
        load_parameters(beside)
    doc = yaml.safe_load(base)
    doc["/**"]["ros__parameters"]["ros"]["emulator"]["seed"] = 2 ** 63
    wide = tmp_path / "wide.yaml"
    wide.write_text(yaml.safe_dump(doc))
    with pytest.raises(ParameterError, match="must be a 64-bit integer"):
        load_settings(wide)
    doc["/**"]["ros__parameters"]["ros"]["emulator"]["seed"] = 2 ** 63 - 1
    wide.write_text(yaml.safe_dump(doc))
    assert load_settings(wide).emulator_seed == 2 ** 63 - 1

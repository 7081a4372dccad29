"""The graph on two hosts: two network namespaces made here (each its own interfaces, loopback
included), joined by a veth pair, the importance node, simulator and Fast DDS discovery server
on one, the controllers on the other, each host its own launcher. Needs root (CI runs as
root), as network namespaces do."""
import contextlib
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from angle_coverage_ros.launcher.hosts import HostsError, parse_discovery_servers, parse_node_parts
from angle_coverage_ros.sim.mission import run_mission
from support import until_mission_time

DOMAIN = 157


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def namespaces() -> set[str]:
    return {line.split()[0] for line in ip("netns", "list").stdout.splitlines() if line.strip()}


@contextlib.contextmanager
def two_hosts(tag: str):
    """(name, address) of two namespaces joined by a veth pair on 10.231.<k>.0/24; on leaving,
    even on an error, every process still in them is killed and both are deleted (with them
    the veth pair)."""
    k = os.getpid() % 250 + 1
    hosts = [(f"acr_{tag}_{side}_{os.getpid()}", f"10.231.{k}.{j + 1}")
             for j, side in enumerate(("ground", "air"))]
    links = [f"acr{side}{os.getpid()}"[:15] for side in "ga"]
    try:
        for name, _ in hosts:
            ip("netns", "add", name)
        ip("link", "add", links[0], "type", "veth", "peer", "name", links[1])
        for (name, address), link in zip(hosts, links):
            ip("link", "set", link, "netns", name)
            ip("-n", name, "addr", "add", f"{address}/24", "dev", link)
            ip("-n", name, "link", "set", "lo", "up")
            ip("-n", name, "link", "set", link, "up")
        yield hosts
    finally:
        for name, _ in hosts:
            for pid in ip("netns", "pids", name, check=False).stdout.split():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), 9)
            ip("netns", "del", name, check=False)
        ip("link", "del", links[0], check=False)     # if it never moved into a namespace


def launcher(host: str, out: Path, *args: str) -> list[str]:
    return ["ip", "netns", "exec", host, sys.executable, "-m", "angle_coverage_ros.launcher",
            "--out", str(out), "--timeout", "120", *args]


def start_ground(host: str, out: Path, server: str, duration: str, env: dict):
    """The simulator's host: the simulator, the importance node and the discovery server,
    paced at twice real time."""
    return subprocess.Popen(
        launcher(host, out, "--nodes", "importance,simulator", "--discovery-server", server,
                 "--serve-discovery", "--duration", duration, "--evaluation", "sampled",
                 "--pace", "2", "--no-report"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def test_the_mission_on_two_hosts_equals_the_offline_mission(tmp_path, paper):
    """Lock-step over the veth pair, discovery through the server: J(t), J_near and every
    position equal the offline simulator's bit for bit, so equal the single-host graph's
    (test_ros_system: lock-step equals offline). The controllers' host ends once the
    simulator's says the mission is complete. Both take the exported ROS_DOMAIN_ID; the
    ground's --pace 2 runs 2 s of mission in no less than 1 s of wall time (round 20 opens
    20 dt / 2 = 1 s after round 0)."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN)}
    with two_hosts("mission") as ((ground, ground_address), (air, _)):
        server = f"{ground_address}:11811"
        ground_run = start_ground(ground, tmp_path / "ground", server, "2", env)
        air_run = subprocess.run(launcher(air, tmp_path / "air", "--nodes", "controllers",
                                          "--discovery-server", server),
                                 capture_output=True, text=True, timeout=300, env=env)
        out, err = ground_run.communicate(timeout=300)
        assert ground_run.returncode == 0, out + err
        assert air_run.returncode == 0, air_run.stdout + air_run.stderr
    assert "the mission is complete; stopping this host's 3 processes" in air_run.stdout
    assert f"ROS_DOMAIN_ID={DOMAIN} ros2 topic list" in out
    assert sorted(p.name for p in (tmp_path / "ground" / "logs").iterdir()) == [
        "discovery_server.log", "importance_node.log", "simulator_node.log"]
    assert sorted(p.name for p in (tmp_path / "air" / "logs").iterdir()) == [
        "drone1_controller_node.log", "drone2_controller_node.log", "drone3_controller_node.log"]
    s = json.loads((tmp_path / "ground" / "summary.json").read_text())
    assert s["nodes_on_other_hosts"] == ["controllers"] and s["discovery_server"] == server
    assert s["domain_id"] == DOMAIN and s["mission_wall_seconds"] >= 0.9
    ros = np.genfromtxt(tmp_path / "ground" / "timeseries.csv", delimiter=",", names=True)
    offline, _ = run_mission(paper, duration=2.0)
    assert len(ros) == 21
    np.testing.assert_array_equal(ros["J"], offline.J)
    np.testing.assert_array_equal(ros["J_near"], offline.J_near)
    for i in range(paper.n):
        np.testing.assert_array_equal(ros[f"x{i + 1}"], offline.positions[:, i, 0])
        np.testing.assert_array_equal(ros[f"y{i + 1}"], offline.positions[:, i, 1])


def test_the_controllers_host_leaving_stops_the_simulators_host_with_the_rounds_flown(tmp_path):
    """The controllers' launcher is stopped (SIGINT) once the mission flies: under the default
    --on-node-death stop the simulator's host says which nodes left the graph and stops at
    once with 1, keeping the rounds flown (before, it held every drone, a round per lock-step
    timeout, until --timeout)."""
    import signal
    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN)}
    with two_hosts("leave") as ((ground, ground_address), (air, _)):
        server = f"{ground_address}:11811"
        ground_run = start_ground(ground, tmp_path / "ground", server, "40", env)
        air_run = subprocess.Popen(launcher(air, tmp_path / "air", "--nodes", "controllers",
                                            "--discovery-server", server),
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                   env=env)
        try:
            until_mission_time(ground_run, 1.0)
            air_run.send_signal(signal.SIGINT)
            assert air_run.wait(60) == 130
            out, err = ground_run.communicate(timeout=60)
        finally:
            for proc in (ground_run, air_run):
                if proc.poll() is None:
                    proc.kill()
    assert ground_run.returncode == 1, out + err
    # the first to go is named (the others may go in the same second or the next)
    assert re.search(r"/drone[123]/controller_node(, /drone[123]/controller_node)* \(on another "
                     r"host\) left the graph at t = [0-9.]+ s; stopping \(--on-node-death stop\)",
                     err), err
    s = json.loads((tmp_path / "ground" / "summary.json").read_text())
    assert s["stopped"] == "while flying" and 11 <= s["rounds_flown"] < 200, err
    assert "timed out" not in err


def test_the_namespaces_are_gone_after_a_failure_inside():
    sleeper = None
    try:
        with pytest.raises(RuntimeError):
            with two_hosts("teardown") as hosts:
                made = {name for name, _ in hosts}
                assert made <= namespaces()
                sleeper = subprocess.Popen(["ip", "netns", "exec", hosts[0][0], "sleep", "60"])
                # `ip netns exec` enters the namespace after it has started: until then the
                # namespace lists no such process and the teardown could not find it
                deadline = time.monotonic() + 10
                while str(sleeper.pid) not in ip("netns", "pids", hosts[0][0]).stdout.split():
                    assert time.monotonic() < deadline and sleeper.poll() is None, \
                        "the sleeper never entered the namespace"
                    time.sleep(0.01)
                raise RuntimeError("a failing test")
        assert not made & namespaces()
        assert sleeper.wait(10) == -9
    finally:
        if sleeper is not None and sleeper.poll() is None:
            sleeper.kill()
            sleeper.wait()


@pytest.mark.parametrize("value, says", [
    ("10.0.0.300", "must be ADDRESS[:PORT]"), ("10.0.0.1:0", "port must be an integer in 1..65535"),
    ("host:x", "port must be"), ("", "must be ADDRESS[:PORT]")])
def test_a_bad_discovery_server_is_named(value, says):
    with pytest.raises(HostsError, match=says.replace("[", r"\[").replace("]", r"\]")):
        parse_discovery_servers(value)


def test_discovery_servers_and_node_parts_are_read():
    assert parse_discovery_servers("10.1.2.3;ground-station:11900") == [
        ("10.1.2.3", 11811), ("ground-station", 11900)]
    assert parse_node_parts("controllers, simulator") == {"controllers", "simulator"}
    assert parse_node_parts("all") == {"importance", "controllers", "simulator"}
    with pytest.raises(HostsError, match="importance, controllers, simulator"):
        parse_node_parts("controller")


@pytest.mark.parametrize("args, says", [
    (["--nodes", "controllers"], "the other parts run on other hosts, which must share the "
                                 "domain: give --domain-id"),
    (["--nodes", "drones", "--domain-id", "3"], "--nodes 'drones': must be 'all' or"),
    (["--serve-discovery"], "--serve-discovery needs --discovery-server"),
    (["--nodes", "controllers", "--domain-id", "3", "--compare"], "--compare: only on the host "
                                                                  "that runs the simulator"),
    (["--discovery-server", "10.0.0.1:99999"], "--discovery-server '10.0.0.1:99999': the port")])
def test_the_launcher_refuses_bad_host_options_before_any_work(tmp_path, monkeypatch, capsys,
                                                               args, says):
    from angle_coverage_ros.launcher.cli import main
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.delenv("ROS_DISCOVERY_SERVER", raising=False)
    assert main(["--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()

"""No silent waits: real node processes that wait for something say what, naming the topics
after remapping and the likely fix."""
import os
import signal
import subprocess
import sys
import time

from angle_coverage_ros.launcher.supervisor import run_environment
from angle_coverage_ros.paths import default_config
from support import node_result


def start(module, *args, domain):
    return subprocess.Popen([sys.executable, "-m", f"angle_coverage_ros.ros.{module}",
                             "--ros-args", "--params-file", str(default_config()), *args],
                            env=run_environment(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)


def output_until(procs, wanted, timeout=60.0, stop=True):
    """Each process's output once every one holds its wanted text (or at the timeout), after
    SIGINT, which each must answer with exit code 0 (stop=False: left running, the output so
    far)."""
    deadline = time.monotonic() + timeout
    buf = [b"" for _ in procs]
    try:
        for p in procs:
            os.set_blocking(p.stdout.fileno(), False)
        while time.monotonic() < deadline and not all(w.encode() in b
                                                      for w, b in zip(wanted, buf)):
            for k, p in enumerate(procs):
                try:
                    buf[k] += os.read(p.stdout.fileno(), 65536)
                except BlockingIOError:
                    pass
            time.sleep(0.2)
    except BaseException:
        for p in procs:
            p.kill()
        raise
    if not stop:
        return [b.decode(errors="replace") for b in buf]
    texts = []
    for k, p in enumerate(procs):
        p.send_signal(signal.SIGINT)
        os.set_blocking(p.stdout.fileno(), True)
        rest, _ = p.communicate(timeout=30)
        texts.append((buf[k] + (rest or b"")).decode(errors="replace"))
        assert node_result(p.returncode, texts[-1]) == 0, texts[-1]
    return texts


def test_a_sim_time_controller_without_simulator_says_so_and_the_simulator_names_whom_it_waits_for():
    domain = 141
    ctrl = start("controller_node", "-r", "__ns:=/drone1", "-p", "drone_id:=1",
                 "-p", "use_sim_time:=true", "-r", "/drone1/cmd_vel:=/cf1/cmd_vel",
                 domain=domain)
    # a simulator on another domain: it sees no node at all
    sim = start("simulator_node", "-p", "ros.timing:=free_running", domain=domain + 10)
    c, s = output_until([ctrl, sim], ["no node publishes /clock", "waiting before the start"])
    assert "use_sim_time is true but no node publishes /clock" in c and "use_sim_time:=false" in c
    line = next(l for l in s.splitlines() if "waiting before the start" in l)
    assert "/drone1/pose has 0 of 4 readers" in line and "/clock has 0 of 4 readers" in line
    assert "no publisher on /drone3/cmd_vel (drone 3's controller)" in line
    assert "use_sim_time:=true" in line


def test_lock_step_nodes_waiting_for_their_first_input_name_the_remapped_topics():
    """Lock-step, no simulator: the controller waits for psi, the importance node for poses;
    each says so naming its topics after remapping."""
    domain = 143
    ctrl = start("controller_node", "-r", "__ns:=/drone1", "-p", "drone_id:=1",
                 "-r", "/importance:=/team1/importance", domain=domain)
    imp = start("importance_node", "-r", "/drone1/pose:=/cf1/pose", domain=domain + 1)
    c, i = output_until([ctrl, imp], ["waiting before the first command",
                                      "waiting before the first psi"])
    assert "waiting before the first command: no message yet on /team1/importance" in c
    assert ("waiting before the first psi: no complete set of poses yet on /cf1/pose, "
            "/drone2/pose, /drone3/pose") in i


def test_sigusr1_writes_every_threads_stack_and_the_node_goes_on():
    """What the launcher sends a node that does not stop in time, before SIGKILL: its log then
    says where each thread was; the node itself runs on and still stops with 0 on SIGINT."""
    proc = start("controller_node", "-r", "__ns:=/drone1", "-p", "drone_id:=1", domain=145)
    (first,) = output_until([proc], ["drone 1 of 3"], timeout=60, stop=False)
    proc.send_signal(signal.SIGUSR1)
    (text,) = output_until([proc], ["most recent call first"])
    assert "drone 1 of 3" in first + text
    assert "Current thread" in text and "most recent call first" in text and "runtime.py" in text

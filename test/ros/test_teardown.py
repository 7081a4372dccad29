"""A node whose middleware teardown never returns still ends, by itself, and the launcher
counts the result its work ended with; one stuck before that is killed, its stacks kept."""
import shutil
import sys
import time

from angle_coverage_ros.launcher.supervisor import Child, Supervisor, run_environment
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.ros.runtime import announced_result
from angle_coverage_ros.ros.settings import RosSettings

# destroy_node deadlocks on a mutex in a C call that keeps the GIL (ctypes.PyDLL does not
# release it), as the rare hang inside Fast DDS's teardown does: no signal ends the wait and
# no Python thread can act
STUCK_NODE = """
import ctypes, sys
from rclpy.node import Node
from angle_coverage_ros.ros.runtime import run_node

def deadlock():
    libc, mutex = ctypes.PyDLL(None), ctypes.create_string_buffer(64)   # zeros: unlocked
    libc.pthread_mutex_lock(mutex)
    libc.pthread_mutex_lock(mutex)

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck")
        self.get_logger().info("spinning")

    def destroy_node(self):
        deadlock()

sys.exit(run_node(Stuck, "stuck_node"))
"""

# deadlocked in a callback the same way: SIGINT's Python handler never runs
STUCK_CALLBACK = STUCK_NODE.replace(
    'self.get_logger().info("spinning")',
    'self.get_logger().info("spinning")\n        self.create_timer(0.1, deadlock)')


def test_the_result_line_is_read_back_last_one_first():
    log = ("[INFO] spinning\nx_node: stopped with exit code 3; shutting down the middleware\n"
           "restarted\nx_node: stopped with exit code 0; shutting down the middleware\n"
           "Timeout (0:00:05)!\n")
    assert announced_result(log) == 0
    assert announced_result(log.split("restarted")[0]) == 3
    assert announced_result("[INFO] spinning\n") is None
    assert announced_result("x: stopped with exit code ?; shutting down") is None


def test_a_direct_run_counts_like_the_launcher():
    """The work's announced result counts, whatever the teardown after it did (stuck and
    ended by faulthandler with 1, failed with 1, killed with -9); without one, the exit code."""
    from support import node_result
    done = "x_node: stopped with exit code 0; shutting down the middleware\n"
    failed = "x_node: stopped with exit code 3; shutting down the middleware\n"
    assert node_result(1, done + "Timeout (0:00:05)!\nThread 0x...\n") == 0
    assert node_result(1, done + "Traceback (most recent call last):\n") == 0
    assert node_result(-9, done + "Timeout (0:00:05)!\n") == 0
    assert node_result(0, failed) == 3
    assert node_result(-9, "[INFO] spinning\n") == -9      # killed before its work ended
    assert node_result(1, "Timeout (0:00:05)!\n") == 1
    assert node_result(0, "") == 0


def spinning(tmp_path, paper, script, domain):
    """A Supervisor with one running child of `script`, and the lines it says."""
    said = []
    sup = Supervisor(paper, RosSettings(), default_config(), [], tmp_path, tmp_path / "c.npz",
                     "stop", 0, lambda text, err=False: said.append(text), lambda: 0)
    child = Child("stuck_node", [sys.executable, "-c", script], tmp_path / "stuck.log")
    child.start(run_environment(domain))
    sup.children.append(child)
    deadline = time.monotonic() + 60
    while "spinning" not in child.log.read_text() and time.monotonic() < deadline:
        assert child.proc.poll() is None, child.log.read_text()
        time.sleep(0.2)
    return sup, child, said


def test_a_teardown_that_never_returns_ends_the_node_and_its_work_counts(tmp_path, paper):
    sup, child, said = spinning(tmp_path, paper, STUCK_NODE, 147)
    # a grace far beyond the teardown limit: the process must end itself, not be killed
    bad = sup.stop_children(grace=120)
    log = child.log.read_text()
    assert bad == [], (said, log)
    assert child.proc.returncode == 1, log               # faulthandler's exit, not SIGKILL
    assert "stuck_node: stopped with exit code 0; shutting down the middleware" in log
    assert "Timeout (0:00:05)!" in log and "destroy_node" in log      # where it was stuck
    (line,) = said
    assert "stuck_node: its work ended with exit code 0" in line and "exit code 1)" in line


def test_a_node_stuck_before_its_result_is_killed_with_its_stacks_in_its_log(tmp_path, paper):
    sup, child, said = spinning(tmp_path, paper, STUCK_CALLBACK, 149)
    time.sleep(0.5)                                     # inside the stuck callback
    bad = sup.stop_children(grace=3)
    log = child.log.read_text()
    assert bad == [("stuck_node", -9)], (said, log)
    (line,) = said
    assert "stuck_node did not stop within 3 s of SIGINT: killed" in line
    assert "stopped with exit code" not in log
    assert "most recent call first" in log and "in deadlock" in log    # SIGUSR1: Python's
    if shutil.which("gdb"):                                           # and the native stacks
        assert "native stacks (gdb):" in log
        assert "pthread_mutex_lock" in log.split("native stacks")[1]


# two nodes in one process, the first one's last work failing: the second's still runs
FAILING_LAST_WORK = """
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from angle_coverage_ros.ros.runtime import stop_nodes

class Worker(Node):
    def __init__(self, name, fails):
        super().__init__(name)
        self.fails = fails

    def last_work(self):
        print(f"{self.get_name()}: last work", flush=True)
        if self.fails:
            raise OSError("disk full")

rclpy.init()
nodes = [Worker("first", True), Worker("second", False)]
executor = SingleThreadedExecutor()
for n in nodes:
    executor.add_node(n)
try:
    stop_nodes(nodes, executor, "pair_node", 0)
except OSError as e:
    print(f"raised after the teardown: {e}; rclpy.ok() = {rclpy.ok()}", flush=True)
"""


def test_every_nodes_last_work_runs_and_the_first_failure_is_raised_after_the_teardown():
    import subprocess
    out = subprocess.run([sys.executable, "-c", FAILING_LAST_WORK], env=run_environment(148),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines == ["first: last work", "second: last work",
                     "pair_node: stopped with exit code 1; shutting down the middleware",
                     "raised after the teardown: disk full; rclpy.ok() = False"], out.stdout


def test_continue_goes_on_while_a_controller_is_left_and_stops_when_none_is(tmp_path, paper):
    """--on-node-death continue: two controller processes (drones 1-2 and 3) killed one after
    the other; the first death is survived with its drones held, the second would leave no
    drone flying and stops the run."""
    said = []
    sup = Supervisor(paper, RosSettings(), default_config(), [], tmp_path, tmp_path / "c.npz",
                     "continue", 0, lambda text, err=False: said.append(text), lambda: 0)
    children = []
    for name, drones in (("group_a", (1, 2)), ("group_b", (3,)), ("importance_node", ())):
        child = Child(name, [sys.executable, "-c", "raise SystemExit(9)"], tmp_path / f"{name}.log")
        child.drones = drones
        child.start(run_environment(152))
        child.proc.wait(60)
        children.append(child)
    sup.children.extend(children)
    assert sup.handle_death(children[0], {}, "mission") is True
    assert "group_a exited with code 9" in said[-1] and "(drones 1, 2 held still)" in said[-1]
    assert sup.handle_death(children[1], {}, "mission") is False
    assert "(no controller would be left: every drone would be held)" in said[-1]

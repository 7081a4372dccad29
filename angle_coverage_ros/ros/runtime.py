"""How a node process runs: start-up, waiting for its readers, spinning, SIGINT and exit codes."""
from __future__ import annotations

import os
import sys
import time
from typing import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.interface import CLOCK_TOPIC


# For timers that must run while sim time stands still (lock-step start-up, watchdogs).
STEADY_CLOCK = Clock(clock_type=ClockType.STEADY_TIME)


def readers_matched(publishers, expected: int) -> bool:
    """Every publisher sees `expected` readers. Checked on the writer's side: a reader can
    match a writer before the writer matches it, and what is published in between is lost."""
    return all(p.get_subscription_count() >= expected for p in publishers)


CLOCK_SILENCE = 5.0     # wall seconds on sim time without /clock before a node says so
WAITING_REPORT = 5.0    # wall seconds between the simulator's "waiting for" lines


def say_if_no_clock(node: Node, after: float = CLOCK_SILENCE):
    """A node on sim time whose clock has not started `after` wall seconds on says so once,
    with the likely fix: nothing else would tell, since its timers stand still."""
    if not node.get_parameter("use_sim_time").value:
        return None

    def check():
        timer.cancel()
        if node.get_clock().now().nanoseconds:
            return
        if node.count_publishers(CLOCK_TOPIC) == 0:
            node.get_logger().warning(
                f"use_sim_time is true but no node publishes /clock ({after:g} s): start "
                "simulator_node, or set use_sim_time:=false to fly real drones on wall time")
        else:
            node.get_logger().warning(
                f"use_sim_time is true and /clock has not started ({after:g} s): the simulator "
                "starts it once every node is up; its log says whom it waits for")
    timer = node.create_timer(after, check, clock=STEADY_CLOCK)
    return timer


class WaitingReport:
    """Says what a node waits for, at most once every `every` wall seconds, beginning
    `every` seconds after it was made: a wait that ends sooner stays silent. `missing` is the
    list of what is missing, or a function giving it, called only when a line is due (the
    gates ask every few milliseconds)."""

    def __init__(self, node: Node, what: str, every: float = WAITING_REPORT):
        self.node, self.what, self.every = node, what, every
        self.last = time.monotonic()

    def __call__(self, missing: list[str] | Callable[[], list[str]], hint: str = "") -> None:
        now = time.monotonic()
        if now - self.last < self.every:
            return
        missing = missing() if callable(missing) else missing
        if missing:
            self.last = now
            self.node.get_logger().info(f"{self.what}: " + "; ".join(missing) + hint)


def missing_readers(publishers, expected: int) -> list[str]:
    """'<topic> has k of N readers' for each publisher short of `expected` (topics named
    after remapping)."""
    return [f"{p.topic_name} has {p.get_subscription_count()} of {expected} readers"
            for p in publishers if p.get_subscription_count() < expected]


# the executor a node process spins with (angle-coverage-launch --executor sets it for its
# nodes): rclpy's SingleThreadedExecutor, or its experimental EventsExecutor, whose wait and
# dispatch run in C++ and cost far less per message (measured: 10 drones in one process,
# lock-step, 1.3 -> 2.0 x real time)
EXECUTOR_VARIABLE = "ANGLE_COVERAGE_EXECUTOR"
EXECUTORS = ("single_threaded", "events")


DELIVERY_WAIT = 2.0     # wall seconds a stopping node waits, at most, for its readers' acks


def delivered(nodes, wait: float = DELIVERY_WAIT) -> None:
    """Before a node exits: wait until every reliable reader has acknowledged what its
    publishers sent (a reader on another host may not have it yet), `wait` s at most in all."""
    import time

    from rclpy.duration import Duration
    deadline = time.monotonic() + wait
    for n in nodes:
        for pub in list(n.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                return
            try:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:       # the context may be shut down already: nothing to wait for
                return


def params_file_problem(argv: list[str]) -> str | None:
    """What is wrong with a --params-file of the ROS arguments (missing, unreadable, not YAML),
    or None: rcl would refuse it at init with a traceback instead of one line."""
    import yaml
    for k, arg in enumerate(argv[:-1]):
        if arg != "--params-file":
            continue
        path = argv[k + 1]
        try:
            with open(path, encoding="utf-8") as f:
                doc = yaml.safe_load(f)
        except OSError as e:
            return f"--params-file {path}: cannot be read: {e.strerror}"
        except (yaml.YAMLError, UnicodeDecodeError) as e:
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            return f"--params-file {path}: is not a YAML parameter file: {first}"
        where = _not_sections(doc)
        if where is not None:
            return (f"--params-file {path}: is not a ROS 2 parameter file: {where} (each "
                    "top-level key names a node or namespace, down to ros__parameters)")
    return None


def _kind(value) -> str:
    return {"list": "a list", "int": "a number", "float": "a number", "str": "a string",
            "bool": "a boolean", "NoneType": "nothing"}.get(type(value).__name__,
                                                        type(value).__name__)


def _not_sections(doc, path: tuple = ()) -> str | None:
    """Where a parsed parameter file leaves rcl's layout (node or namespace keys, each down
    to a ros__parameters mapping), or None."""
    if doc is None and not path:
        return None                     # an empty file: rcl takes it
    if not isinstance(doc, dict):
        where = "'" + ": ".join(map(str, path)) + "'" if path else "the file"
        return f"{where} holds {_kind(doc)}, not node sections"
    for key, value in doc.items():
        if key == "ros__parameters":
            if not isinstance(value, dict):
                return (f"'{': '.join(map(str, (*path, key)))}' holds {_kind(value)}, not "
                        "parameters")
            continue
        inner = _not_sections(value, (*path, key))
        if inner is not None:
            return inner
    return None


def rcl_message(e: Exception) -> str:
    """rcl's error without the C source locations it appends (", at /project/src/...")."""
    text = " ".join(str(e).split())
    text = text.split(", at /")[0]
    return text.removeprefix("failed to initialize rcl: ")


def parameter_type_message(e: Exception) -> str:
    """rclpy's refusal of a parameter's type (use_sim_time:=maybe) as this package says it."""
    import re
    m = re.match(r"Trying to set parameter '(.+?)' to '(.*?)' of type '(\w+)', expecting type "
                 r"'(?:Type\.)?(\w+)'", str(e.args[0] if e.args else e))
    if m is None:
        return str(e)
    key, value, given, wanted = m.groups()
    return f"parameter '{key}' = {value!r}: must be a {wanted.lower()}, not a {given.lower()}"


def run_node(factory: Callable[[], Node | list[Node]], name: str, args=None) -> int:
    """rclpy.init, build the node (or several, spun by one executor), spin until shutdown; a
    bad parameter exits with 2.

    SIGINT at any moment (even while the node starts) ends it with 0; further ones are
    ignored, so that the node's last work (last_work(): the importance node's shutdown
    checkpoint) runs to the end. Then the process says its result and tears the middleware
    down (stop_nodes)."""
    import faulthandler
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    interrupted = []
    # SIGUSR1 writes every thread's stack to the log: the launcher sends it to a node that
    # does not stop in time, before it kills it, so the log says where it was stuck
    faulthandler.register(signal.SIGUSR1, all_threads=True)

    def on_sigint(signum, frame):
        if not interrupted:
            interrupted.append(signum)
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)     # from here on: KeyboardInterrupt, once
    nodes: list = []
    executor = None

    def serve() -> int:
        nonlocal executor
        bad = params_file_problem(sys.argv if args is None else args)
        if bad:
            print(f"{name}: {bad}", file=sys.stderr, flush=True)
            return 2
        from rclpy._rclpy_pybind11 import RCLError
        from rclpy.exceptions import InvalidParameterTypeException
        try:
            rclpy.init(args=args)
        except RCLError as e:       # ROS arguments rcl refuses (a params file it cannot parse)
            print(f"{name}: the ROS arguments: {rcl_message(e)}", file=sys.stderr, flush=True)
            return 2
        try:
            made = factory()
        except ParameterError as e:
            print(f"{name}: {e}", file=sys.stderr, flush=True)
            return 2
        except InvalidParameterTypeException as e:      # use_sim_time:=maybe, rclpy's own
            print(f"{name}: {parameter_type_message(e)}", file=sys.stderr, flush=True)
            return 2
        nodes.extend(made if isinstance(made, list) else [made])
        if os.environ.get(EXECUTOR_VARIABLE, EXECUTORS[0]) == "events":
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        node = nodes[0]
        profile_dir = os.environ.get("ANGLE_COVERAGE_PROFILE_DIR")
        profiler = None
        if profile_dir:  # where a node's time goes, for the launcher benchmark
            import cProfile
            profiler = cProfile.Profile()
            profiler.enable()
        try:
            # a bounded wait: SIGINT may be delivered to any thread (DDS's, numba's), and
            # Python runs its handler only when the main thread comes back from rcl_wait
            while rclpy.ok() and not interrupted:
                executor.spin_once(timeout_sec=0.2)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RuntimeError:
            # SIGINT raised inside rclpy's message conversion reaches here as pybind11's
            # "Unable to convert call argument", or rclpy fails to take a message while the
            # context shuts down: the end of the run, not an error of the node
            if rclpy.ok() and not interrupted:
                raise
        finally:
            if profiler is not None:
                profiler.disable()
                qualified = (node.get_namespace().strip("/") + "_" + node.get_name()).strip("_")
                profiler.dump_stats(os.path.join(profile_dir, qualified + ".prof"))
        return max(getattr(n, "exit_code", 0) for n in nodes)

    code = 1                        # an exception from serve() is raised after the teardown
    try:
        code = serve()
    except KeyboardInterrupt:
        code = 0
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        code = stop_nodes(nodes, executor, name, code)
    return code


# wall seconds the middleware's teardown (destroy_node, rclpy.shutdown) may take. Rarely it
# does not return: blocked in Fast DDS's C++ teardown while holding the GIL, where no Python
# thread can act. faulthandler's watchdog, a C thread, then writes every stack and ends the
# process with exit code 1; the result line written before says what the node's work ended
# with, and the launcher counts that (launcher/supervisor.py)
TEARDOWN_LIMIT = 5.0
STOPPED = "stopped with exit code"


def stop_nodes(nodes, executor, name: str, code: int) -> int:
    """The nodes' last work (last_work()), their readers' acks, the result line
    "<name>: stopped with exit code K", then the middleware's teardown, bounded by
    TEARDOWN_LIMIT. Returns K. Every node's last_work() runs even when an earlier one
    raises (one node's failure must not lose another's results); a failure makes K 1 and
    the first is raised after the teardown."""
    import faulthandler

    import rclpy
    failure = None
    try:
        for n in nodes:
            try:
                getattr(n, "last_work", lambda: None)()
            except Exception as e:
                failure = failure or e
                code = 1
    finally:
        delivered(nodes)
        if nodes:
            print(f"{name}: {STOPPED} {code}; shutting down the middleware", flush=True)
            sys.stderr.flush()
            faulthandler.dump_traceback_later(TEARDOWN_LIMIT, exit=True)
        if executor is not None:
            # spin_once keeps its wait generator, which holds every entity it waits on; shut
            # down here it lets go of them while they live (left to the garbage collector
            # after destroy_node, it hung on a destroyed event handler)
            executor.shutdown(timeout_sec=0)
        for n in nodes:
            n.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        faulthandler.cancel_dump_traceback_later()
    if failure is not None:
        raise failure
    return code


def announced_result(log_text: str) -> int | None:
    """The exit code of the last result line in a node process's log, or None."""
    mark = f": {STOPPED} "
    at = log_text.rfind(mark)
    if at < 0:
        return None
    word = log_text[at + len(mark):].split(";", 1)[0].strip()
    return int(word) if word.lstrip("-").isdigit() else None


def counted_result(code: int, said: int | None) -> int:
    """A node process's result as the launcher counts it: the exit code its work announced
    (said, from its result line), where it announced one, since the middleware's teardown
    after that line may fail or be killed; else its exit code."""
    return code if said is None else said

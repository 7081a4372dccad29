"""The launcher's processes: one per node, started as `ros2 run` would, and what happens when
one dies (--on-node-death stop | restart | continue)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.launcher.graph import mission_graph, ros_arguments
from angle_coverage_ros.launcher.run_parameters import write_run_parameters
from angle_coverage_ros.launcher.hosts import (DISCOVERY_SERVER_NAME, EXECUTABLE_PART, NODE_PARTS,
                                               discovery_server_command)
from angle_coverage_ros.ros.runtime import announced_result, counted_result
from angle_coverage_ros.ros.settings import RosSettings
from angle_coverage_ros.paths import network_profile, udp_only_profile

NODE_DEATH_POLICIES = ("stop", "restart", "continue")
REJOIN = "rejoin:=true"     # a restarted controller's parameter (ros/settings.py)
NODE_MODULES = {"importance_node": "angle_coverage_ros.ros.importance_node",
                "controller_node": "angle_coverage_ros.ros.controller_node",
                "controller_group": "angle_coverage_ros.ros.controller_group",
                "simulator_node": "angle_coverage_ros.ros.simulator_node"}


def interrupt_when_parent_dies() -> None:
    """In a node's process before it runs (Linux): SIGINT it when the launcher dies, even by
    SIGKILL, so that no node outlives its run; it then stops as on Ctrl-C, the importance node
    with its final checkpoint. Elsewhere, nothing."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGINT, 0, 0, 0)        # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def is_stopped(pid: int) -> bool:
    """The process is stopped (SIGSTOP, Ctrl-Z: state T in /proc/PID/stat): it cannot act on
    SIGINT, nor write its stacks, until someone continues it."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2:].startswith("T")


def native_stacks(pid: int, log: Path, timeout: float = 30.0) -> None:
    """Append every native thread's stack of process `pid` to `log`, when gdb is on PATH:
    a hang inside the middleware's C++ shows there, not in Python's stacks."""
    import shutil
    gdb = shutil.which("gdb")
    if gdb is None:
        return
    try:
        with open(log, "ab") as f:
            f.write(b"\nnative stacks (gdb):\n")
            f.flush()
            subprocess.run([gdb, "-p", str(pid), "-batch", "-nx",
                            "-iex", "set auto-load python-scripts off",
                            "-iex", "set print thread-events off", "-ex", "thread apply all bt"],
                           stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                           timeout=timeout)
    except (OSError, subprocess.SubprocessError):
        pass


@dataclass
class Child:
    name: str
    argv: list[str]
    log: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    restartable: bool = True
    abandoned: bool = False     # died and left dead (--on-node-death continue)
    drones: tuple[int, ...] = ()    # whose controllers it runs (1..n)
    env: dict | None = None         # added to the run's environment
    stacks_at: int | None = None    # where the launcher wrote a hung node's stacks into its log

    def start(self, env: dict) -> None:
        self.stacks_at = None
        self._log = open(self.log, "ab" if self.proc is not None else "wb")
        self._log_start = self._log.tell()      # where this start's lines begin
        self.proc = subprocess.Popen(self.argv, env={**env, **(self.env or {})},
                                     stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True,
                                     preexec_fn=interrupt_when_parent_dies)

    def kill_with_stacks(self, python: bool = True) -> int:
        """Where it is stuck into its log (python: Python's stacks, ros/runtime.py, which a
        stopped process cannot write; native threads where gdb is installed), then SIGKILL;
        its exit code."""
        try:
            self.stacks_at = self.log.stat().st_size
        except OSError:
            pass
        if python:
            os.kill(self.proc.pid, signal.SIGUSR1)
            time.sleep(0.5)
        native_stacks(self.proc.pid, self.log)
        os.killpg(self.proc.pid, signal.SIGKILL)
        return self.proc.wait()

    def announced(self) -> int | None:
        """The exit code the running process's result line gave before its middleware
        teardown (ros/runtime.stop_nodes), or None."""
        try:
            with open(self.log, "rb") as f:
                f.seek(self._log_start)
                return announced_result(f.read().decode(errors="replace"))
        except (OSError, AttributeError):
            return None

    def tail(self, lines: int = 6) -> str:
        """The log's last lines, before the stacks of a hung node."""
        try:
            data = self.log.read_bytes()
        except OSError:
            return ""
        text = data[:self.stacks_at].decode(errors="replace").strip().splitlines()
        return "\n".join("    " + t for t in text[-lines:])


def node_commands(params: MissionParameters, ros: RosSettings, config: Path,
                  overrides: list[str], recorders: int = 1,
                  per_process: int = 1) -> list[tuple[str, list[str]]]:
    """(name, argv) of every node process of the simulated graph (graph.py), as `ros2 run`
    would start them."""
    return [(spec.name, [sys.executable, "-m", NODE_MODULES[spec.executable],
                         *ros_arguments(spec, config, overrides)])
            for spec in mission_graph(params, ros, recorders=recorders,
                                      per_process=per_process)]


def discovery_environment(profile: str) -> dict[str, str]:
    """Localhost-only discovery. With the UDP-only profile it is the profile's own
    (SYSTEM_DEFAULT): ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST makes rmw_fastrtps replace the
    profile's transports by shared memory and UDP, and shared memory is what must not be."""
    if Path(profile).resolve() == udp_only_profile().resolve():
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT", "ROS_STATIC_PEERS": ""}
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


# what a node's discovery depends on: the launcher's own node takes them over too
DISCOVERY_VARIABLES = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_STATIC_PEERS",
                       "FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_DISCOVERY_SERVER")


def run_environment(domain_id: int, discovery: str | None = None) -> dict:
    """The nodes' environment: a run on its own domain with localhost-only discovery, or
    (discovery: ROS_DISCOVERY_SERVER's value) on every interface through the discovery
    server(s), for a graph on several hosts."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_LOCALHOST_ONLY", None)       # deprecated in Jazzy, warns
    env["PYTHONUNBUFFERED"] = "1"
    # UDP only: a node killed while it holds a Fast DDS shared-memory port can stall the
    # other readers of its topics for good (eProsima/Fast-DDS#5469)
    if discovery:
        profile = env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "")
        if not profile or Path(profile).resolve() == udp_only_profile().resolve():
            env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(network_profile())
        env.update({"ROS_DISCOVERY_SERVER": discovery, "ROS_STATIC_PEERS": "",
                    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"})
        return env
    env.pop("ROS_DISCOVERY_SERVER", None)
    profile = env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(udp_only_profile()))
    env.update(discovery_environment(profile))
    return env


def adopt_environment(env: dict) -> None:
    """Give this process (the launcher's own nodes) the run's discovery settings."""
    for k in DISCOVERY_VARIABLES:
        if k in env:
            os.environ[k] = env[k]
        else:
            os.environ.pop(k, None)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)


RUN_PARAMETERS = "parameters.yaml"      # in the output folder: the file every node reads


def phase(what: str) -> str:
    """'during the mission' or 'while <what>' (waiting for every node to publish, ...)."""
    return "during the mission" if what == "mission" else f"while {what}"


class Supervisor:
    """Starts every node, notices one that exited and applies the policy to it, stops them all."""

    def __init__(self, params: MissionParameters, ros: RosSettings, config: Path,
                 overrides: list[str], out: Path,
                 checkpoint: Path, on_node_death: str, max_restarts: int,
                 say: Callable[..., None], clock_ns: Callable[[], int], per_process: int = 1,
                 parts: frozenset[str] = frozenset(NODE_PARTS),
                 serve_discovery: tuple[str, int] | None = None):
        self.params, self.ros, self.config = params, ros, config
        self.per_process = per_process
        self.parts, self.serve_discovery = parts, serve_discovery
        self.overrides, self.out = overrides, out
        self.checkpoint = checkpoint
        self.on_node_death, self.max_restarts = on_node_death, max_restarts
        self.say, self.clock_ns = say, clock_ns
        self.children: list[Child] = []
        self.lost: list[str] = []

    def start_children(self, env: dict) -> None:
        logs = self.out / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        if self.checkpoint.exists():      # from an earlier run: this one starts afresh
            self.say(f"[launch] removing the earlier run's checkpoint {self.checkpoint}")
            self.checkpoint.unlink()
        if self.serve_discovery is not None:       # first: every node's discovery goes through it
            argv, extra = discovery_server_command(*self.serve_discovery)
            child = Child(DISCOVERY_SERVER_NAME, argv, logs / f"{DISCOVERY_SERVER_NAME}.log",
                          env=extra)
            child.start(env)
            self.children.append(child)
        specs = {spec.name: spec for spec in mission_graph(
            self.params, self.ros, recorders=1, per_process=self.per_process)}
        run_file = write_run_parameters(self.config, self.overrides, self.out / RUN_PARAMETERS)
        for name, argv in node_commands(self.params, self.ros, run_file, [],
                                        per_process=self.per_process):
            if EXECUTABLE_PART[specs[name].executable] not in self.parts:
                continue                        # run on another host
            child = Child(name, argv, logs / (name.replace("/", "_") + ".log"))
            child.drones = specs[name].drones
            # the simulator is the drones themselves: restarting it would teleport them
            child.restartable = name != "simulator_node"
            child.start(env)
            self.children.append(child)

    def resident_bytes(self) -> int:
        """The resident memory of every node process now (Linux /proc; 0 elsewhere)."""
        total = 0
        for c in self.children:
            try:
                with open(f"/proc/{c.proc.pid}/statm") as f:
                    total += int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
            except (OSError, AttributeError, ValueError, IndexError):
                pass
        return total

    def dead_child(self) -> Child | None:
        for c in self.children:
            if c.proc is not None and not c.abandoned and c.proc.poll() is not None:
                return c
        return None

    def handle_death(self, child: Child, env: dict, what: str) -> bool:
        """Apply --on-node-death to a node that exited; False: the run must stop."""
        code = child.proc.returncode
        t = self.clock_ns() * 1e-9
        try:
            killed = f" ({signal.Signals(-code).name})" if code < 0 else ""
        except ValueError:
            killed = ""
        said = f"[launch] {child.name} exited with code {code}{killed} at t = {t:.1f} s {phase(what)}"
        policy = self.on_node_death
        why = ""
        flying = {d for c in self.children if c is not child and not c.abandoned for d in c.drones}
        if policy != "stop":
            why = (" (the simulator is the drones: it is never restarted)" if not child.restartable
                   else " (a bad parameter: starting it again cannot help)" if code == 2
                   else " (the mission cannot go on without psi)"
                   if policy == "continue" and child.name == "importance_node"
                   else " (every node finds the others through it)"
                   if policy == "continue" and child.name == DISCOVERY_SERVER_NAME
                   else " (the mission has not started: the simulator starts it only once "
                        "every controller is up)"
                   if policy == "continue" and child.drones and what != "mission"
                   else " (no controller would be left: every drone would be held)"
                   if policy == "continue" and child.drones and not flying
                   else f" (--max-restarts {self.max_restarts} reached)"
                   if policy == "restart" and child.restarts >= self.max_restarts else "")
        if policy == "stop" or why:
            self.say(f"{said}{why}; its log ({child.log}):\n{child.tail()}", err=True)
            return False
        if policy == "continue":
            held = ", ".join(str(d) for d in child.drones)
            self.say(f"{said}; going on without it (drone{'s' if len(child.drones) > 1 else ''} "
                     f"{held} held still)", err=True)
            child.abandoned = True
            self.lost.append(child.name)
            return True
        child.restarts += 1
        self.say(f"{said}; restarting it ({child.restarts} of at most {self.max_restarts})",
                 err=True)
        if child.drones and REJOIN not in child.argv:
            child.argv = [*child.argv, "-p", REJOIN]     # it flies from the next round on
        child.start(env)
        return True

    def kill_hung(self, child: Child, silent: float, sends: str, limit: str) -> None:
        """Kill a node that is alive and silent (launcher/watchdog.py), its stacks first into
        its log; the death is then handled as any other, by --on-node-death."""
        stopped = is_stopped(child.proc.pid)
        self.say(f"[launch] {child.name} has sent no {sends} for {silent:.1f} s at t = "
                 f"{self.clock_ns() * 1e-9:.1f} s ({limit}) and its process is alive"
                 + (" but stopped (SIGSTOP, state T)" if stopped else "")
                 + f": hung; killing it, its threads' stacks at the end of {child.log}", err=True)
        child.kill_with_stacks(python=not stopped)

    def stop_children(self, grace: float = 10.0) -> list[tuple[str, int]]:
        """SIGINT every node, then SIGKILL what is left after `grace` s: (name, code) of those
        that did not exit with 0 on SIGINT."""
        for c in self.children:
            if c.proc is not None and c.proc.poll() is None:
                c.proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + grace
        bad = []
        for c in self.children:
            if c.proc is None:
                continue
            if c.proc.poll() is None and is_stopped(c.proc.pid):
                os.killpg(c.proc.pid, signal.SIGKILL)      # waiting for it cannot help
                code = c.proc.wait()
                self.say(f"[launch] {c.name} was stopped (SIGSTOP, state T) and could not act "
                         "on SIGINT: killed", err=True)
            else:
                try:
                    code = c.proc.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    code = c.kill_with_stacks()
                    self.say(f"[launch] {c.name} did not stop within {grace:g} s of SIGINT: "
                             f"killed; its threads' stacks are at the end of {c.log}", err=True)
            counted = counted_result(code, c.announced())
            if counted != code:
                self.say(f"[launch] {c.name}: its work ended with exit code {counted}, then the "
                         f"middleware's teardown did not finish (exit code {code}); counted as "
                         f"{counted}, its threads' stacks are in {c.log}", err=True)
                code = counted
            if code != 0 and not c.abandoned:
                bad.append((c.name, code))
        return bad


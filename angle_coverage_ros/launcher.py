"""angle-coverage-launch: the mission as a ROS 2 graph of separate processes.

Spawns the importance node, one controller per drone and the simulator, records every topic
they publish into DIR/mission.mcap, shows progress in mission time, stops every process at
the end (or on Ctrl-C) and writes DIR/summary.json and DIR/timeseries.csv like
angle-coverage-sim. The run is isolated: its own ROS_DOMAIN_ID (unless given) and
localhost-only discovery. A node that dies is named; by default that stops the run with a
non-zero exit; with --on-node-death restart it is started again (the importance node from its
checkpoint, which the launcher always keeps in DIR unless ros.checkpoint_path names one); with
--on-node-death continue a dead controller's drone is held still and the others fly on.
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .core.importance import ImportanceGrid
from .core.parameters import MODELS, TIMING_MODES, MissionParameters, ParameterError, load_parameters
from .paths import default_config, udp_only_profile
from .sim.mission import snapshot_steps

NODE_DEATH_POLICIES = ("stop", "restart", "continue")
FINAL_DRAIN = 0.5   # wall seconds of listening once the record is complete
LOST_GRACE = 10.0   # wall seconds to wait, after the end, for what a restarted node may have lost
NODE_MODULES = {"importance_node": "angle_coverage_ros.nodes.importance_node",
                "controller_node": "angle_coverage_ros.nodes.controller_node",
                "simulator_node": "angle_coverage_ros.nodes.simulator_node"}


def discovery_environment(profile: str) -> dict[str, str]:
    """Localhost-only discovery. With the UDP-only profile it is the profile's own
    (SYSTEM_DEFAULT): ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST makes rmw_fastrtps replace the
    profile's transports by shared memory and UDP, and shared memory is what must not be."""
    if Path(profile).resolve() == udp_only_profile().resolve():
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT", "ROS_STATIC_PEERS": ""}
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


@dataclass
class Child:
    name: str
    argv: list[str]
    log: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    restartable: bool = True
    abandoned: bool = False     # died and left dead (--on-node-death continue)

    def start(self, env: dict) -> None:
        self._log = open(self.log, "ab" if self.proc is not None else "wb")
        self.proc = subprocess.Popen(self.argv, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)

    def tail(self, lines: int = 6) -> str:
        try:
            text = self.log.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return "\n".join("    " + t for t in text[-lines:])


@dataclass
class Collected:
    """What the recorder decoded for the summary and the time series."""

    J: list[float] = field(default_factory=list)
    poses: dict[int, dict[int, np.ndarray]] = field(default_factory=dict)      # drone -> t_ns -> p
    commands: dict[int, list[np.ndarray]] = field(default_factory=dict)        # drone -> in order
    j_near: dict[int, float] = field(default_factory=dict)                     # t_ns -> J_near
    psi_waiting: dict[int, np.ndarray] = field(default_factory=dict)
    round_wall: dict[int, float] = field(default_factory=dict)                 # t_ns -> wall time
    snapshots: dict[int, np.ndarray] = field(default_factory=dict)             # t_ns -> psi
    J_at: dict[int, float] = field(default_factory=dict)                       # t_ns -> J(psi)
    clock_ns: int = 0


def node_commands(params: MissionParameters, config: Path, overrides: list[str],
                  recorders: int = 1) -> list[tuple[str, list[str]]]:
    """(name, argv) of every node process, as `ros2 run` would start them."""
    def argv(node, *extra):
        cmd = [sys.executable, "-m", NODE_MODULES[node], "--ros-args", "--params-file", str(config)]
        for o in overrides:
            cmd += ["-p", o]
        return cmd + list(extra)

    out = [("importance_node", argv("importance_node", "-p", "use_sim_time:=true",
                                    "-p", f"expected_readers:={params.n + recorders}"))]
    for i in range(1, params.n + 1):
        ns = params.namespace(i)
        out.append((f"{ns.strip('/')}/controller_node",
                    argv("controller_node", "-r", f"__ns:={ns}", "-p", f"drone_id:={i}",
                         "-p", "use_sim_time:=true", "-p", f"expected_readers:={1 + recorders}")))
    out.append(("simulator_node", argv("simulator_node", "-p",
                                       f"expected_readers:={params.n + 1 + recorders}")))
    return out


class MissionLauncher:
    def __init__(self, params: MissionParameters, config: Path, out: Path, overrides: list[str],
                 domain_id: int, record: bool = True, timeout: float = 600.0, quiet: bool = False,
                 compare: bool = False, on_node_death: str = "stop", max_restarts: int = 3):
        self.params, self.config, self.out = params, config, out
        self.overrides, self.domain_id = list(overrides), domain_id
        self.on_node_death, self.max_restarts = on_node_death, max_restarts
        self.lost: list[str] = []
        self.checkpoint = Path(params.checkpoint_path or out / "importance_checkpoint.npz")
        if not params.checkpoint_path:
            self.overrides.append(f"ros.checkpoint_path:={self.checkpoint.resolve()}")
        self.recording_enabled, self.timeout, self.quiet = record, timeout, quiet
        self.compare = compare
        self.children: list[Child] = []
        self.data = Collected()
        self.recorder = None
        self.raw: dict[str, list[tuple[bytes, float]]] = {}
        self._classes: dict[str, type] = {}
        self.stop_requested = False
        self.grid_view = None
        self._stamps: dict[str, list] = {}
        self._complete_at: float | None = None
        self._final_at: float | None = None

    # -- environment and processes --------------------------------------------------------
    def environment(self) -> dict:
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.pop("ROS_LOCALHOST_ONLY", None)       # deprecated in Jazzy, warns
        env["PYTHONUNBUFFERED"] = "1"
        # UDP only: a node killed while it holds a Fast DDS shared-memory port can stall the
        # other readers of its topics for good (eProsima/Fast-DDS#5469)
        profile = env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(udp_only_profile()))
        env.update(discovery_environment(profile))
        return env

    def start_children(self, env: dict) -> None:
        logs = self.out / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        if self.checkpoint.exists():      # from an earlier run: this one starts afresh
            self.say(f"[launch] removing the earlier run's checkpoint {self.checkpoint}")
            self.checkpoint.unlink()
        for name, argv in node_commands(self.params, self.config, self.overrides):
            child = Child(name, argv, logs / (name.replace("/", "_") + ".log"))
            # the simulator is the drones themselves: restarting it would teleport them
            child.restartable = name != "simulator_node"
            child.start(env)
            self.children.append(child)

    def dead_child(self) -> Child | None:
        for c in self.children:
            if c.proc is not None and not c.abandoned and c.proc.poll() is not None:
                return c
        return None

    def handle_death(self, child: Child, env: dict, what: str) -> bool:
        """Apply --on-node-death to a node that exited; False: the run must stop."""
        code = child.proc.returncode
        t = self.clock_ns() * 1e-9
        said = f"[launch] {child.name} exited with code {code} at t = {t:.1f} s while {what}"
        policy = self.on_node_death
        why = ""
        if policy != "stop":
            why = (" (the simulator is the drones: it is never restarted)" if not child.restartable
                   else " (a bad parameter: starting it again cannot help)" if code == 2
                   else " (the mission cannot go on without psi)"
                   if policy == "continue" and child.name == "importance_node"
                   else f" (restarted {child.restarts} times already, --max-restarts)"
                   if policy == "restart" and child.restarts >= self.max_restarts else "")
        if policy == "stop" or why:
            self.say(f"{said}{why}; its log ({child.log}):\n{child.tail()}", err=True)
            return False
        if policy == "continue":
            self.say(f"{said}; going on without it (its drone is held still)", err=True)
            child.abandoned = True
            self.lost.append(child.name)
            return True
        child.restarts += 1
        self.say(f"{said}; restarting it ({child.restarts} of at most {self.max_restarts})",
                 err=True)
        child.start(env)
        return True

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
            try:
                code = c.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(c.proc.pid, signal.SIGKILL)
                code = c.proc.wait()
            if code != 0 and not c.abandoned:
                bad.append((c.name, code))
        return bad

    # -- recording ------------------------------------------------------------------------
    def topics(self):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64, Float64MultiArray
        from visualization_msgs.msg import MarkerArray

        from diagnostic_msgs.msg import DiagnosticArray

        from .nodes.common import (DIAGNOSTICS_TOPIC, MAP_TOPIC, MARKERS_TOPIC, OBJECTIVE_TOPIC,
                                   TEAM_STATUS_TOPIC, cmd_topic, command_class, importance_topic,
                                   pose_topic)
        p = self.params
        first = [("/clock", Clock), (importance_topic(p), Float64MultiArray),
                 (OBJECTIVE_TOPIC, Float64), (MAP_TOPIC, OccupancyGrid),
                 (MARKERS_TOPIC, MarkerArray), (TEAM_STATUS_TOPIC, DiagnosticArray),
                 (DIAGNOSTICS_TOPIC, DiagnosticArray)]
        first += [(cmd_topic(p, i + 1), command_class(p)) for i in range(p.n)]
        poses = [(pose_topic(p, i + 1), PoseStamped) for i in range(p.n)]
        return first, poses

    def on_message(self, topic: str, data: bytes, info: dict) -> None:
        """Record and keep the raw bytes; decoding waits for the end of the run, so that the
        recorder never falls behind a lock-step mission."""
        now = time.time_ns()
        if self.recorder is not None:
            self.recorder.write(topic, data, info.get("received_timestamp", now) or now,
                                info.get("source_timestamp", 0))
        self.raw.setdefault(topic, []).append((bytes(data), time.perf_counter()))

    def decode(self) -> None:
        """Fill self.data from every message received, in order."""
        from rclpy.serialization import deserialize_message

        from .nodes.common import (COVERAGE_SUMS_TOPIC, IMPORTANCE_TOPIC, OBJECTIVE_TOPIC,
                                   read_command, read_coverage_sums, read_importance, read_pose,
                                   sums_width, time_to_ns)
        d = self.data = Collected()
        for topic, cls in self._classes.items():
            for data, wall in self.raw.get(topic, []):
                msg = deserialize_message(data, cls)
                if topic == OBJECTIVE_TOPIC:
                    d.J.append(msg.data)
                elif topic == "/clock":
                    d.clock_ns = time_to_ns(msg.clock)
                    d.round_wall.setdefault(d.clock_ns, wall)
                elif topic == IMPORTANCE_TOPIC:
                    psi, t = read_importance(msg, self.grid_view.grid)
                    t_ns = round(t * 1e9)
                    d.psi_waiting[t_ns] = psi.copy()
                    # by stamp: a restarted importance node publishes some times again
                    self.grid_view.psi = d.psi_waiting[t_ns]
                    d.J_at[t_ns] = self.grid_view.objective()
                    if t_ns in self._snapshot_ns:
                        d.snapshots[t_ns] = d.psi_waiting[t_ns]
                elif topic == COVERAGE_SUMS_TOPIC:     # exact model: J and J_near come along
                    _, t, J, near = read_coverage_sums(msg, self.params.n, sums_width(self.params))
                    t_ns = round(t * 1e9)
                    d.J_at[t_ns], d.j_near[t_ns] = J, near
                elif topic.endswith("/pose"):
                    pos, t_ns = read_pose(msg)
                    d.poses.setdefault(self._drone_of(topic), {})[t_ns] = pos
                elif topic.endswith("/cmd_vel"):
                    i = self._drone_of(topic)
                    # one command per drone and round, in order (stamped or not)
                    d.commands.setdefault(i, []).append(read_command(msg)[0])
        for t_ns in list(d.psi_waiting):
            self._near(t_ns)

    def _drone_of(self, topic: str) -> int:
        return self._drone_index[topic.rsplit("/", 1)[0]]

    def _near(self, t_ns: int) -> None:
        d = self.data
        p1 = d.poses.get(0, {}).get(t_ns)
        psi = d.psi_waiting.get(t_ns)
        if p1 is None or psi is None:
            return
        self.grid_view.psi = psi
        d.j_near[t_ns] = self.grid_view.objective_near(p1, 2.0 * self.params.sigma)
        del d.psi_waiting[t_ns]

    def count(self, topic: str) -> int:
        return len(self.raw.get(topic, []))

    def latest(self, topic: str):
        from rclpy.serialization import deserialize_message
        if not self.raw.get(topic):
            return None
        return deserialize_message(self.raw[topic][-1][0], self._classes[topic])

    def clock_ns(self) -> int:
        from .nodes.common import time_to_ns
        msg = self.latest("/clock")
        return 0 if msg is None else time_to_ns(msg.clock)

    def team_status(self) -> dict[str, dict[str, str]]:
        """The simulator's latest /team_status: drone -> {held_steps, mission_complete}."""
        from .nodes.common import TEAM_STATUS_TOPIC, status_values
        msg = self.latest(TEAM_STATUS_TOPIC)
        return {} if msg is None else status_values(msg)

    def held_steps(self) -> list[int]:
        status = self.team_status()
        return [int(status.get(self.params.namespace(i + 1).strip("/"), {}).get("held_steps", 0))
                for i in range(self.params.n)]

    def final_status(self) -> dict[str, dict[str, str]] | None:
        """The simulator's last /team_status once it says the mission is complete, else None."""
        status = self.team_status()
        if not status or next(iter(status.values())).get("mission_complete") != "true":
            return None
        return status

    def stamps(self, topic: str) -> set[int]:
        """The stamps [ns] of every message received on topic (decoded once each)."""
        from rclpy.serialization import deserialize_message

        from .nodes.common import time_to_ns
        seen = self._stamps.setdefault(topic, [0, set()])
        raw = self.raw.get(topic, [])
        for data, _ in raw[seen[0]:]:
            msg = deserialize_message(data, self._classes[topic])
            if hasattr(msg, "header"):
                seen[1].add(time_to_ns(msg.header.stamp))
            elif hasattr(msg, "markers"):
                seen[1].update(time_to_ns(m.header.stamp) for m in msg.markers[:1])
            else:            # psi or the coverage sums: the stamp [s] comes first
                seen[1].add(round(msg.data[0] * 1e9))
        seen[0] = len(raw)
        return seen[1]

    def finished(self) -> bool:
        """Lock-step: the simulator's final status is in, and with it all this launcher needs
        for its record: every pose of every round and every round's psi, each drone's commands
        as many as the simulator flew, and the importance node's view of the last round (the
        last message it publishes). A node that was killed can take to its grave what it had
        sent but not yet delivered to the recorder (the simulator may have flown a command that
        the recorder never gets); what only such a node could have sent is not waited for:
        the record then uses the flown velocities, and says which rounds have no psi."""
        from .nodes.common import MAP_TOPIC, MARKERS_TOPIC, cmd_topic, importance_topic, pose_topic
        p = self.params
        if p.timing == "free_running":
            return self.clock_ns() >= round(p.duration * 1e9)
        status = self.final_status()
        if status is None:
            return False
        if self._final_at is None:
            self._final_at = time.monotonic()
        steps = int(round(p.duration / p.dt))
        dt_ns = round(p.dt * 1e9)
        rounds = {k * dt_ns for k in range(steps + 1)}
        # the simulator never restarts: every pose it published arrives
        if not all(rounds <= self.stamps(pose_topic(p, i + 1)) for i in range(p.n)):
            return False
        died = {c.name for c in self.children if c.restarts or c.abandoned}
        for i in range(p.n):
            name = p.namespace(i + 1)
            if f"{name.strip('/')}/controller_node" in died:
                continue
            accepted = int(status.get(name.strip("/"), {}).get("commands_accepted", 0))
            if self.count(cmd_topic(p, i + 1)) < accepted:
                return False
        last = {max(rounds)}
        if not (rounds <= self.stamps(importance_topic(p))
                and last <= self.stamps(MAP_TOPIC) and last <= self.stamps(MARKERS_TOPIC)):
            # a restarted importance node publishes the last round too, but a round the killed
            # one had sent may be lost
            if "importance_node" not in died or time.monotonic() - self._final_at < LOST_GRACE:
                return False
        # a moment for what was sent before the last message of each node (J among them)
        if self._complete_at is None:
            self._complete_at = time.monotonic()
        return time.monotonic() - self._complete_at >= FINAL_DRAIN

    # -- the run --------------------------------------------------------------------------
    def run(self) -> int:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.out.mkdir(parents=True, exist_ok=True)
        env = self.environment()
        os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                                "ROS_STATIC_PEERS", "FASTRTPS_DEFAULT_PROFILES_FILE")
                           if k in env})
        os.environ.pop("ROS_LOCALHOST_ONLY", None)
        self.grid_view, self.info = ImportanceGrid.from_parameters(self.params)
        self._drone_index = {self.params.namespace(i + 1): i for i in range(self.params.n)}
        dt_ns = round(self.params.dt * 1e9)
        self._snapshot_ns = {k * dt_ns for k in snapshot_steps(self.params.duration, self.params.dt)}
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("mission_recorder", context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        if self.recording_enabled:
            from .recording import McapRecorder
            self.recorder = McapRecorder(self.out / "mission.mcap")
        code = 1
        started = time.perf_counter()
        try:
            first, poses = self.topics()
            subs = [self._subscribe(node, t, c) for t, c in first]
            self.start_children(env)
            self.say(f"[launch] domain {self.domain_id}: {len(self.children)} nodes, logs in "
                     f"{self.out / 'logs'}")
            # Pose topics last: the simulator starts once they have every subscriber, and by
            # then the recorder hears every other topic, so it misses nothing.
            code = self._wait(executor, lambda: all(s.get_publisher_count() >= 1 for s in subs),
                              "waiting for every node to publish")
            if code == 0:
                for t, c in poses:
                    self._subscribe(node, t, c)
                code = self._wait(executor, self.finished, "mission", progress=True)
            mission_wall = time.perf_counter() - self._mission_start if code == 0 else None
        finally:
            bad = self.stop_children()
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=ctx)
            if self.recorder is not None:
                self.recorder.close()
            for s, h in previous.items():
                signal.signal(s, h)
        if code != 0:
            return code
        if bad:
            for name, c in bad:
                self.say(f"[launch] {name} did not exit cleanly (exit code {c})", err=True)
            return 1
        self.write_results(time.perf_counter() - started, mission_wall)
        return 0

    def _subscribe(self, node, topic, cls):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        # keep-all: a reader's own keep-last history would overwrite what it has not taken yet
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        if self.recorder is not None:
            self.recorder.add_topic(topic, cls)
        self._classes[topic] = cls
        return node.create_subscription(cls, topic, lambda data, info, t=topic:
                                        self.on_message(t, data, info), qos, raw=True)

    def _wait(self, executor, done, what: str, progress: bool = False) -> int:
        env = self.environment()
        deadline = time.monotonic() + self.timeout
        last = 0.0
        self._mission_start = time.perf_counter()
        while not done():
            if self.stop_requested:
                self.say("[launch] interrupted: stopping every node", err=True)
                return 130
            dead = self.dead_child()
            if dead is not None and not self.handle_death(dead, env, what):
                return 1
            if time.monotonic() > deadline:
                got = ", ".join(f"{t} {len(v)}" for t, v in sorted(self.raw.items()))
                self.say(f"[launch] timed out after {self.timeout:g} s while {what} (received: "
                         f"{got or 'nothing'})", err=True)
                return 1
            executor.spin_once(timeout_sec=0.05)
            if progress and time.monotonic() - last >= 1.0:
                last = time.monotonic()
                self._progress()
        if progress:
            self._progress()
        return 0

    def _progress(self) -> None:
        from .nodes.common import OBJECTIVE_TOPIC
        last = self.latest(OBJECTIVE_TOPIC)
        j = f"  J/J0 = {last.data / self.info['J0']:.4f}" if last is not None else ""
        self.say(f"[launch] t = {self.clock_ns() * 1e-9:6.1f} / {self.params.duration:g} s{j}  "
                 f"wall {time.perf_counter() - self._mission_start:5.1f} s")

    def _on_signal(self, signum, frame) -> None:
        self.stop_requested = True

    def say(self, text: str, err: bool = False) -> None:
        if not self.quiet or err:
            print(text, file=sys.stderr if err else sys.stdout, flush=True)

    # -- results --------------------------------------------------------------------------
    def mission_record(self):
        """The run as the offline simulator's MissionRecord (lock-step rows t = k dt).

        Rows are keyed by stamp. When a drone was held or a controller restarted, its
        recorded commands no longer fall one per round; the velocities actually flown,
        (p(t + dt) - p(t)) / dt, stand in for them."""
        from .sim.mission import MissionRecord
        p, d = self.params, self.data
        steps = int(round(p.duration / p.dt))
        dt_ns = round(p.dt * 1e9)
        stamps = [k * dt_ns for k in range(steps + 1)]
        positions = np.array([[d.poses[i][s] for i in range(p.n)] for s in stamps])
        if all(len(d.commands.get(i, [])) == steps + 1 for i in range(p.n)):
            commands = np.array([[d.commands[i][k] for i in range(p.n)] for k in range(steps + 1)])
        else:
            flown = np.diff(positions, axis=0) / p.dt
            commands = np.concatenate([flown, np.zeros((1, p.n, 2))])
        walls = [d.round_wall.get(s) for s in stamps]
        step_s = np.array([(b - a) if a is not None and b is not None else np.nan
                           for a, b in zip(walls[:-1], walls[1:])] + [np.nan])
        missing = [s for s in stamps if s not in d.J_at]
        if missing:   # not received (e.g. lost while a node restarted): NaN rows, and said so
            self.say(f"[launch] psi of {len(missing)} rounds never arrived (first t = "
                     f"{missing[0] * 1e-9:.1f} s): J is NaN there", err=True)
        self.rounds_without_psi = len(missing)
        return MissionRecord(np.array(stamps) * 1e-9,
                             np.array([d.J_at.get(s, np.nan) for s in stamps]),
                             np.array([d.j_near.get(s, np.nan) for s in stamps]), positions,
                             commands, step_s,
                             psi_snapshots={s * 1e-9: psi for s, psi in sorted(d.snapshots.items())})

    def qp_fallbacks(self) -> int:
        """Sum over every controller of its /diagnostics count; a restarted controller counts
        from 0 again, so each run of it adds its own last count."""
        from rclpy.serialization import deserialize_message
        from diagnostic_msgs.msg import DiagnosticArray

        from .nodes.common import DIAGNOSTICS_TOPIC, status_values
        done: dict[str, int] = {}
        last: dict[str, int] = {}
        for data, _ in self.raw.get(DIAGNOSTICS_TOPIC, []):
            for name, values in status_values(deserialize_message(data, DiagnosticArray)).items():
                if "qp_fallbacks" not in values:
                    continue
                v = int(values["qp_fallbacks"])
                if v < last.get(name, 0):
                    done[name] = done.get(name, 0) + last[name]
                last[name] = v
        return sum(done.values()) + sum(last.values())

    def write_results(self, total_wall: float, mission_wall: float | None) -> None:
        from .core.angle_coverage import trajectory_summary
        from .report import write_report
        from .sim.mission import summarise, write_outputs
        p = self.params
        if p.timing != "lock_step":
            self.say("[launch] free-running run: no time series is written (rows would not "
                     "fall on t = k dt)")
            return
        self.decode()
        rec = self.mission_record()
        summary = summarise(rec, self.info, p, p.duration, p.dt, p.solver)
        self.say(f"[launch] the exact phi of all {self.info['m']} cells along the flown trajectory "
                 "(C(t), J_phi(t))")
        summary.update(trajectory_summary(p, rec, self.info["J0"]))
        summary["mean_step_ms"] = float(np.nanmean(rec.step_seconds) * 1e3)
        summary["qp_fallbacks"] = self.qp_fallbacks()   # from each controller's /diagnostics
        summary.pop("qp_fallback_examples", None)
        summary["restarts"] = sum(c.restarts for c in self.children)
        summary["restarts_by_node"] = {c.name: c.restarts for c in self.children if c.restarts}
        summary["held_steps"] = self.held_steps()
        summary["nodes_lost"] = self.lost
        summary["rounds_without_psi"] = self.rounds_without_psi
        summary.update({"driver": "ros2", "timing": p.timing, "domain_id": self.domain_id,
                        "wall_seconds": total_wall, "mission_wall_seconds": mission_wall,
                        "realtime_factor": p.duration / mission_wall if mission_wall else None})
        if self.recorder is not None:
            summary["recording"] = "mission.mcap"
            summary["recorded_messages"] = dict(self.recorder.counts)
        write_outputs(self.out, rec, summary)
        if self.compare:
            self.say("[launch] flying every baseline offline for report.md (about a minute)")
        write_report(self.out, rec, summary, p, self.grid_view.grid, baselines=self.compare)
        self.say(f"[launch] J({p.duration:g}) / J0 = {summary['J_final_over_J0']:.4f}, min pair "
                 f"distance {summary['min_pair_distance']:.4f} m, {mission_wall:.2f} s of wall time "
                 f"for {p.duration:g} s ({summary['realtime_factor']:.1f} x real time); wrote "
                 f"{self.out}/")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="angle-coverage-launch", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", type=Path, default=default_config(),
                    help="ROS 2 parameter file (default: the paper's case, %(default)s)")
    ap.add_argument("--duration", type=float, help="mission length [s] (default: control.duration)")
    ap.add_argument("--out", type=Path, default=Path("results/ros"), help="output folder")
    ap.add_argument("--timing", choices=TIMING_MODES, help="default: ros.timing")
    ap.add_argument("--model", choices=MODELS, help="default: coverage.model")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: a random one in 100-199)")
    ap.add_argument("--no-record", action="store_true", help="no MCAP recording")
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="wall seconds before the run is given up (default %(default)s)")
    ap.add_argument("--compare", action="store_true",
                    help="also fly every baseline offline and add the comparison to report.md")
    ap.add_argument("--on-node-death", choices=NODE_DEATH_POLICIES, default="stop",
                    help="a node that dies: stop the run with exit 1 (default); restart it (not "
                         "the simulator; the importance node resumes from its checkpoint); or "
                         "continue without it (controllers only: its drone is held still)")
    ap.add_argument("--max-restarts", type=int, default=3,
                    help="with --on-node-death restart: restarts per node before the run stops "
                         "(default %(default)s)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    overrides = []
    try:
        params = load_parameters(args.config)
        if args.duration is not None:
            params = params.replace(duration=args.duration)
            overrides.append(f"control.duration:={args.duration!r}")
        if args.timing is not None:
            params = params.replace(timing=args.timing)
            overrides.append(f"ros.timing:={args.timing}")
        if args.model is not None:
            params = params.replace(model=args.model)
            overrides.append(f"coverage.model:={args.model}")
        if params.importance_map:       # absolute: the nodes need not know the file's folder
            overrides.append(f"target.importance_map:={params.importance_map}")
    except ParameterError as e:
        print(f"angle-coverage-launch: {args.config}: {e}", file=sys.stderr)
        return 2
    domain = args.domain_id if args.domain_id is not None else random.randint(100, 199)
    if not 0 <= domain <= 232:
        print(f"angle-coverage-launch: --domain-id {domain}: must be in 0..232", file=sys.stderr)
        return 2
    if args.max_restarts < 0:
        print(f"angle-coverage-launch: --max-restarts {args.max_restarts}: must be >= 0",
              file=sys.stderr)
        return 2
    launcher = MissionLauncher(params, args.config.resolve(), args.out, overrides, domain,
                               record=not args.no_record, timeout=args.timeout, quiet=args.quiet,
                               compare=args.compare, on_node_death=args.on_node_death,
                               max_restarts=args.max_restarts)
    return launcher.run()


if __name__ == "__main__":
    sys.exit(main())

"""The mission as a ROS 2 graph of separate processes (angle-coverage-launch, launcher/cli.py)."""
from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from angle_coverage_ros.analysis.record import Interrupted, signals_interrupt
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters, setup_note
from angle_coverage_ros.launcher.completion import LockstepCompletion
from angle_coverage_ros.launcher.decode import RunDecoder
from angle_coverage_ros.launcher.heard import Heard
from angle_coverage_ros.launcher.hosts import NODE_PARTS, part_of
from angle_coverage_ros.launcher.results import RunResults
from angle_coverage_ros.launcher.supervisor import (Child, Supervisor, adopt_environment, phase,
                                                  run_environment)
from angle_coverage_ros.launcher.watchdog import DEFAULT_HANG_TIMEOUT, RESTART_ALLOWANCE, Watchdog
from angle_coverage_ros.ros.interface import volatile_topics
from angle_coverage_ros.ros.settings import RosSettings


class MissionLauncher:
    """One mission as a ROS 2 graph: the nodes (Supervisor), a recorder node that hears every
    topic (Heard), completion, and then the results (RunResults).

    On several hosts (parts: the graph parts run here, discovery: ROS_DISCOVERY_SERVER's
    value), the launcher with the simulator records and writes the results; one without it
    runs its nodes until the simulator's host has finished the mission."""

    def __init__(self, params: MissionParameters, ros: RosSettings, config: Path, out: Path,
                 overrides: list[str], domain_id: int, record: bool = True, timeout: float = 600.0,
                 quiet: bool = False, compare: bool = False, evaluation: str = "auto",
                 on_node_death: str = "stop", max_restarts: int = 3, per_process: int = 1,
                 live_port: int | None = None, report: bool = True,
                 parts: frozenset[str] = frozenset(NODE_PARTS),
                 discovery: str | None = None, serve_discovery: tuple[str, int] | None = None,
                 hang_timeout: float = DEFAULT_HANG_TIMEOUT):
        self.params, self.ros, self.config, self.out = params, ros, config, out
        overrides, self.domain_id = list(overrides), domain_id
        self.parts, self.discovery = parts, discovery
        checkpoint = Path(ros.checkpoint_path or out / "importance_checkpoint.npz")
        if not ros.checkpoint_path:
            overrides.append(f"ros.checkpoint_path:={checkpoint.resolve()}")
        self.heard = Heard(params, ros)     # what the recorder node has received
        self.supervisor = Supervisor(params, ros, config, overrides, out, checkpoint, on_node_death,
                                     max_restarts, self.say, self.heard.clock_ns, per_process,
                                     parts, serve_discovery)
        self.children = self.supervisor.children
        self.recording_enabled, self.timeout, self.quiet = record, timeout, quiet
        self.compare, self.evaluation, self.report = compare, evaluation, report
        self.recorder = None
        self.live_port, self.live = live_port, None
        self.stop_requested = 0      # the signal that asked the run to stop
        self.ended_early = ""        # why the mission stopped before its end, signals aside
        self._elsewhere_seen: set[str] = set()    # other hosts' nodes heard in the graph
        self._elsewhere_gone: set[str] = set()    # ... and said to have left
        self.peak_rss = 0            # the graph's resident memory, at most, sampled each second
        self.grid_view = None
        self.decoder: RunDecoder | None = None
        self.results: RunResults | None = None
        self.completion = LockstepCompletion(params, ros)
        # in lock-step every node may wait a round's timeout for a silent controller, and a
        # paced round lasts dt / pace
        self.watchdog = Watchdog(hang_timeout, ros.lockstep_timeout + (
            params.dt / ros.pace if ros.pace > 0 else 0.0) if ros.timing == "lock_step" else 0.0)
        self.volatile = volatile_topics(ros, params.n)    # read volatile (writers keep no past)

    # -- recording ------------------------------------------------------------------------
    def topics(self):
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import OccupancyGrid
        from rosgraph_msgs.msg import Clock
        from std_msgs.msg import Float64, Float64MultiArray
        from visualization_msgs.msg import MarkerArray

        from diagnostic_msgs.msg import DiagnosticArray

        from angle_coverage_ros.ros.interface import (CLOCK_TOPIC, DIAGNOSTICS_TOPIC, MAP_TOPIC,
                                                      MARKERS_TOPIC,
                                                      OBJECTIVE_TOPIC, TEAM_POSES_TOPIC,
                                                      TEAM_COMMANDS_TOPIC, TEAM_STATUS_TOPIC,
                                                      cmd_topic, command_class, importance_topic,
                                                      pose_topic, team_commands, team_poses)
        p, ros = self.params, self.ros
        first = [(CLOCK_TOPIC, Clock), (importance_topic(p, ros), Float64MultiArray),
                 (OBJECTIVE_TOPIC, Float64), (MAP_TOPIC, OccupancyGrid),
                 (MARKERS_TOPIC, MarkerArray), (TEAM_STATUS_TOPIC, DiagnosticArray),
                 (DIAGNOSTICS_TOPIC, DiagnosticArray)]
        if team_commands(ros):
            first.append((TEAM_COMMANDS_TOPIC, Float64MultiArray))
        else:
            first += [(cmd_topic(ros, i + 1), command_class(ros)) for i in range(p.n)]
        if ros.timing == "free_running":      # the emulated drones' true positions
            from geometry_msgs.msg import PoseArray

            from angle_coverage_ros.ros.interface import TRUE_POSES_TOPIC
            first.append((TRUE_POSES_TOPIC, PoseArray))
        if team_poses(ros):
            from geometry_msgs.msg import PoseArray
            return first, [(TEAM_POSES_TOPIC, PoseArray)]
        poses = [(pose_topic(ros, i + 1), PoseStamped) for i in range(p.n)]
        return first, poses

    def on_message(self, topic: str, data: bytes, info: dict) -> None:
        """Record and keep the raw bytes; decoding waits for the end of the run, so that the
        recorder never falls behind a lock-step mission."""
        now = time.time_ns()
        if self.recorder is not None:
            self.recorder.write(topic, data, info.get("received_timestamp", now) or now,
                                info.get("source_timestamp", 0))
        if self.live is not None:
            self.live.write(topic, data, info.get("received_timestamp", now) or now)
        self.heard.add(topic, data)

    def finished(self) -> bool:
        """Lock-step: LockstepCompletion over what the recorder has heard; free-running: the
        mission's time has passed and every tick's true poses are in."""
        p, ros = self.params, self.ros
        if ros.timing == "free_running":
            from angle_coverage_ros.ros.interface import TRUE_POSES_TOPIC
            return (self.heard.clock_ns() >= round(p.duration * 1e9)
                    and self.heard.count(TRUE_POSES_TOPIC) >= self.free_running_ticks())
        return self.completion.done(
            self.heard.final_status(), self.heard.stamps, self.heard.commands_received,
            died_drones={d for c in self.children if c.restarts or c.abandoned for d in c.drones},
            importance_died=any(c.name == "importance_node" and (c.restarts or c.abandoned)
                                for c in self.children),
            now=time.monotonic(), held_at_end=self.heard.held_now())

    # -- the run --------------------------------------------------------------------------
    def run(self) -> int:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.out.mkdir(parents=True, exist_ok=True)
        env = run_environment(self.domain_id, self.discovery)
        adopt_environment(env)
        note = setup_note(self.params)      # here for the record's view, then in every node
        if note:
            self.say(f"[launch] {note}")
        self.grid_view, self.info = ImportanceGrid.from_parameters(self.params)
        self.decoder = RunDecoder(self.params, self.ros, self.grid_view, self.say)
        self.results = RunResults(self.params, self.ros, self.out, self.info, self.grid_view,
                                  self.say, self.evaluation, self.report, self.compare)
        previous = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = self._node = rclpy.create_node("mission_recorder", context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        if "simulator" not in self.parts:
            try:
                code = self.run_without_simulator(executor, env)
            finally:
                bad = self.supervisor.stop_children()
                executor.shutdown()
                node.destroy_node()
                rclpy.shutdown(context=ctx)
                for s, h in previous.items():
                    signal.signal(s, h)
            for name, c in bad if code == 0 else ():
                self.say(f"[launch] {name} did not exit cleanly (exit code {c})", err=True)
            return 1 if code == 0 and bad else code
        if self.recording_enabled:
            from angle_coverage_ros.launcher.recorder import McapRecorder
            self.recorder = McapRecorder(self.out / "mission.mcap", lambda topic: [
                e.qos_profile for e in node.get_publishers_info_by_topic(topic)])
        first, poses = self.topics()
        if self.live_port is not None:
            from angle_coverage_ros.launcher.live_view import LiveView
            self.live = LiveView(first + poses, self.live_port)
            self.say(f"[launch] live view for Foxglove: open a Foxglove WebSocket connection to "
                     f"{self.live.url} (layout: rviz/foxglove_layout.json)")
        code = 1
        started = time.perf_counter()
        try:
            subs = [self._subscribe(node, t, c) for t, c in first]
            self.supervisor.start_children(env)
            self.say_started()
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
            bad = self.supervisor.stop_children()
            executor.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=ctx)
            if self.recorder is not None:
                self.recorder.close()
            if self.live is not None:
                self.live.close()
            for s, h in previous.items():
                signal.signal(s, h)
        if code != 0:
            why = "interrupted" if self.stop_requested else self.ended_early
            if why and self.results is not None:
                # the run is over: a second Ctrl-C must not cut what it flew short of written
                for s in previous:
                    signal.signal(s, signal.SIG_IGN)
                self.results.flown_so_far(self.heard, self.decoder,
                                          self.driver(time.perf_counter() - started), why)
            return code
        driver = {**self.driver(time.perf_counter() - started), **self.supervision(mission_wall)}
        if bad:      # the mission flew to its end: its results are kept, the run still fails
            driver["unclean_exits"] = [{"node": name, "exit_code": c} for name, c in bad]
        with signals_interrupt():           # results.py keeps what it can, then stops
            try:
                if self.ros.timing == "lock_step":
                    self.results.lock_step(self.heard, self.decoder, driver, self.peak_rss)
                else:
                    self.results.free_running(self.heard, self.free_running_ticks(), driver)
            except Interrupted as e:
                if not self.results.said_interrupted:
                    self.say("[launch] interrupted before summary.json and timeseries.csv were "
                             f"written: {self.out}/ holds the recording and the logs", err=True)
                return e.exit_code
        for name, c in bad:
            self.say(f"[launch] {name} did not exit cleanly (exit code {c}); the mission's "
                     f"results are written", err=True)
        return 1 if bad else 0

    def driver(self, total_wall: float) -> dict:
        """What summary.json says of every ROS run."""
        return {"driver": "ros2", "timing": self.ros.timing, "domain_id": self.domain_id,
                "wall_seconds": total_wall}

    def losses(self) -> list[dict]:
        """The drones of the controllers left dead (--on-node-death continue), as the offline
        --lose-drone records them: drone and the mission time of the first step it stood
        still for good. The simulator announces a hold with the state after that step: one
        control step later in lock-step, one emulator tick later free-running."""
        from angle_coverage_ros.sim.free_running import emulator_tick
        step = self.params.dt if self.ros.timing == "lock_step" else emulator_tick(self.params.dt)[0]
        since = self.heard.held_since()
        lost = sorted(d for c in self.children if c.abandoned for d in c.drones)
        return [{"drone": d, "t": round(max(0.0, since[d - 1] * 1e-9 - step), 12)}
                for d in lost if since[d - 1] is not None]

    def supervision(self, mission_wall: float | None) -> dict:
        """What summary.json says of a run flown to its end: the processes' fates, the
        hosts, the recording."""
        out = {"restarts": sum(c.restarts for c in self.children),
               "restarts_by_node": {c.name: c.restarts for c in self.children if c.restarts},
               "nodes_lost": self.supervisor.lost, "mission_wall_seconds": mission_wall,
               "losses": self.losses()}
        if self.parts != frozenset(NODE_PARTS):
            out["nodes_on_other_hosts"] = [p for p in NODE_PARTS if p not in self.parts]
        if self.discovery:
            out["discovery_server"] = self.discovery
        if self.recorder is not None:
            out["recording"] = "mission.mcap"
            out["recorded_messages"] = dict(self.recorder.counts)
        return out

    def free_running_ticks(self) -> int:
        from angle_coverage_ros.sim.free_running import emulator_tick
        return int(round(self.params.duration / self.params.dt)) * emulator_tick(self.params.dt)[1] + 1

    def say_started(self) -> None:
        elsewhere = [part for part in NODE_PARTS if part not in self.parts]
        self.say(f"[launch] domain {self.domain_id}: {len(self.children)} processes, logs in "
                 f"{self.out / 'logs'}; to look in: ROS_DOMAIN_ID={self.domain_id} ros2 "
                 "topic list" + (f" (with ROS_DISCOVERY_SERVER={self.discovery} "
                                 "ROS_SUPER_CLIENT=true)" if self.discovery else ""))
        if elsewhere:
            self.say(f"[launch] {' and '.join(elsewhere)} on other hosts: waiting for them")

    def run_without_simulator(self, executor, env: dict) -> int:
        """This host's nodes, until the simulator says the mission is complete (what they
        sent is then delivered before they exit: run_node waits for every reader's
        acknowledgement), or until the simulator leaves before that (exit 1)."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rosgraph_msgs.msg import Clock

        from angle_coverage_ros.ros.interface import CLOCK_TOPIC, TEAM_STATUS_TOPIC
        self._subscribe(self._node, CLOCK_TOPIC, Clock)
        self._subscribe(self._node, TEAM_STATUS_TOPIC, DiagnosticArray)
        self.supervisor.start_children(env)
        self.say_started()
        seen = [False]

        def over() -> bool:
            if self.heard.final_status() is not None:
                return True
            here = self._node.count_publishers(CLOCK_TOPIC) > 0
            seen[0] = seen[0] or here
            return seen[0] and not here

        code = self._wait(executor, over, "the mission flies", progress=True)
        if code != 0:
            return code
        if self.heard.final_status() is None:
            self.say("[launch] the simulator left the graph before the mission was complete",
                     err=True)
            return 1
        self.say(f"[launch] the mission is complete; stopping this host's "
                 f"{len(self.children)} processes (the results are on the simulator's host)")
        return 0

    def _subscribe(self, node, topic, cls):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        # keep-all: a reader's own keep-last history would overwrite what it has not taken yet;
        # transient local where the writers keep history (a transient-local reader would not
        # match a volatile writer)
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE if topic in self.volatile
                         else DurabilityPolicy.TRANSIENT_LOCAL)
        if self.recorder is not None:
            self.recorder.add_topic(topic, cls)
        self.heard.classes[topic] = cls
        return node.create_subscription(cls, topic, lambda data, info, t=topic:
                                        self.on_message(t, data, info), qos, raw=True)

    def _wait(self, executor, done, what: str, progress: bool = False) -> int:
        from angle_coverage_ros.ros.interface import CLOCK_TOPIC
        env = run_environment(self.domain_id, self.discovery)
        deadline = time.monotonic() + self.timeout
        last = 0.0
        self._mission_start = time.perf_counter()
        while not done():
            if self.stop_requested:
                self.say(f"[launch] {signal.Signals(self.stop_requested).name}: stopping every "
                         "node", err=True)
                return 128 + self.stop_requested     # the shell's code for death by it
            # what was flown before a death that stops the run or a timeout is kept
            flying = what == "mission"
            dead = self.supervisor.dead_child()
            # the simulator starts the mission (its first /clock) only once every node is up
            when = ("waiting for the simulator to start" if dead is not None and flying
                    and "simulator" in self.parts and self.heard.count(CLOCK_TOPIC) == 0
                    else what)
            if dead is not None and not self.supervisor.handle_death(dead, env, when):
                self.ended_early = "stopped" if flying else ""
                return 1
            if time.monotonic() > deadline:
                got = ", ".join(f"{t} {len(v)}" for t, v in sorted(self.heard.raw.items()))
                self.say(f"[launch] timed out after {self.timeout:g} s {phase(what)} (received: "
                         f"{got or 'nothing'})", err=True)
                self.ended_early = "timed out" if flying else ""
                return 1
            executor.spin_once(timeout_sec=0.05)
            if progress and time.monotonic() - last >= 1.0:
                last = time.monotonic()
                self._progress()
                if flying and self._other_hosts_left():
                    self.ended_early = "stopped"
                    return 1
                if flying and self._kill_hung():
                    continue            # the next pass applies --on-node-death to it
                clocks = self._node.count_publishers(CLOCK_TOPIC)
                if clocks > 1:          # the simulator never restarts: another mission's
                    self.say(f"[launch] {clocks} nodes publish /clock on domain "
                             f"{self.domain_id}: another mission shares the domain and mixes "
                             "with this one; stopping (give each run its own --domain-id)",
                             err=True)
                    return 1
        if progress:
            self._progress()
        return 0

    def _kill_hung(self) -> bool:
        """Once the mission flies and until its end, a live node silent beyond the watchdog's
        limit is killed (its death is then handled as any other); True when one was."""
        from angle_coverage_ros.ros.interface import CLOCK_TOPIC
        if self.heard.count(CLOCK_TOPIC) == 0 or self.heard.final_status() is not None:
            return False
        hung = self.watchdog.hung(self.children, self._sent, self._fed, time.monotonic())
        if hung is None:
            return False
        child, silent, starting = hung
        wait = self.watchdog.limit - self.watchdog.hang_timeout
        limit = (f"since its restart; a restarted node has "
                 f"{max(self.watchdog.limit, RESTART_ALLOWANCE):g} s to send its first" if starting
                 else f"--hang-timeout {self.watchdog.hang_timeout:g} s" + (
                     f" beyond the {wait:g} s a lock-step round may take" if wait else ""))
        self.supervisor.kill_hung(child, silent, self._sends(child), limit)
        self.watchdog.restart()
        return True

    def _sends(self, child: Child) -> str:
        from angle_coverage_ros.ros.interface import CLOCK_TOPIC, importance_topic
        return (CLOCK_TOPIC if child.name == "simulator_node" else
                importance_topic(self.params, self.ros) if child.name == "importance_node" else
                "command" if len(child.drones) == 1 else "commands of its drones")

    def _sent(self, child: Child) -> int:
        """How many messages of what the child answers each round it has sent."""
        from angle_coverage_ros.ros.interface import CLOCK_TOPIC, importance_topic
        if child.drones:
            return sum(self.heard.commands_received(d - 1) for d in child.drones)
        return self.heard.count(CLOCK_TOPIC if child.name == "simulator_node"
                                else importance_topic(self.params, self.ros))

    def _fed(self, child: Child) -> int | None:
        """How many messages of what the child answers it has been sent: the poses for the
        importance node, psi (or the sums) for a controller; None for the simulator."""
        from angle_coverage_ros.ros.interface import (TEAM_POSES_TOPIC, importance_topic,
                                                      pose_topic, team_poses)
        if child.drones:
            return self.heard.count(importance_topic(self.params, self.ros))
        if child.name == "importance_node":
            return (self.heard.count(TEAM_POSES_TOPIC) if team_poses(self.ros) else
                    sum(self.heard.count(pose_topic(self.ros, i + 1))
                        for i in range(self.params.n)))
        return None

    def _other_hosts_left(self) -> bool:
        """On the simulator's host, the nodes of other hosts' parts that were in the graph and
        are gone (their launcher stopped or was killed) are said once; True when the policy
        is stop, which then stops the run as a death here would (the other policies fly on:
        a controller's drone is held still, a restarted node rejoins)."""
        if ("simulator" not in self.parts or self.parts == frozenset(NODE_PARTS)
                or self.heard.final_status() is not None):    # the end: they go, as they should
            return False
        now = {f"{ns.rstrip('/')}/{name}" for name, ns in
               self._node.get_node_names_and_namespaces()
               if part_of(name) not in (None, *self.parts)}
        gone = self._elsewhere_seen - now - self._elsewhere_gone
        self._elsewhere_seen |= now
        self._elsewhere_gone = (self._elsewhere_gone | gone) - now
        if not gone:
            return False
        stop = self.supervisor.on_node_death == "stop"
        self.say(f"[launch] {', '.join(sorted(gone))} (on another host) left the graph at t = "
                 f"{self.heard.clock_ns() * 1e-9:.1f} s"
                 + ("; stopping (--on-node-death stop)" if stop else "; flying on"), err=True)
        return stop

    def _progress(self) -> None:
        self.peak_rss = max(self.peak_rss, self.supervisor.resident_bytes())
        from angle_coverage_ros.ros.interface import OBJECTIVE_TOPIC
        last = self.heard.latest(OBJECTIVE_TOPIC)
        j = f"  J/J0 = {last.data / self.info['J0']:.4f}" if last is not None else ""
        held = sorted(self.heard.held_now())
        if held:     # no command from their controllers: hung, dead or starved of psi
            j += f"  held still: drone{'s' if len(held) > 1 else ''} {', '.join(map(str, held))}"
        # the duration is the simulator's: a host without it shows the clock only
        of = f" / {self.params.duration:g}" if "simulator" in self.parts else ""
        self.say(f"[launch] t = {self.heard.clock_ns() * 1e-9:6.1f}{of} s{j}  "
                 f"wall {time.perf_counter() - self._mission_start:5.1f} s")

    def _on_signal(self, signum, frame) -> None:
        self.stop_requested = signum

    def say(self, text: str, err: bool = False) -> None:
        if not self.quiet or err:
            print(text, file=sys.stderr if err else sys.stdout, flush=True)

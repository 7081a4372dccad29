"""The graph's contract in one place: topic names, QoS, message layouts and the conversions
between messages and arrays that every node and the launcher use."""
from __future__ import annotations

import array
import copy
import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose, PoseArray, PoseStamped, Twist, TwistStamped
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile,
                       ReliabilityPolicy)
from rclpy.qos_overriding_options import QoSOverridingOptions
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from angle_coverage_ros.core.field import SquareGrid
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.ros.settings import RosSettings


# psi: a late subscriber must get the latest grid at once (transient local); more are kept so
# that a slow reader such as a recorder misses none of a lock-step run, not even the burst of
# rounds a restarted importance node catches up on (as many as the poses it is replayed).
# Depth 1000 for psi and the state topics: once a writer's history is full, Fast DDS holds each
# new sample until every matched reader has acknowledged the oldest, and a SIGKILLed reader
# never does (measured: from the 101st round with depth 100, every lock-step round then waited
# out ros.lockstep_timeout); 1000 rounds outlast the dead reader's discovery lease.
IMPORTANCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)


# poses, commands and J: every message of a lock-step round must arrive, also at a reader
# whose match the writer completes a moment after the reader's (discovery is not symmetric).
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


# J and /clock: read by recorders and people, never needed from the past by a node (rclpy's
# time source reads /clock best-effort, volatile), so volatile: `ros2 topic echo --once`
# shows the current value. A recorder still hears every one: the importance node's first J
# and the simulator's first /clock wait until their readers are matched.
VOLATILE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)

CLOCK_TOPIC = "/clock"
VOLATILE_TOPICS = ("/objective", CLOCK_TOPIC)


# Poses from outside the graph (mocap, PX4 through MAVROS, Crazyswarm2) are published
# best-effort and often volatile; a best-effort, volatile reader matches every writer, reliable
# or not, volatile or transient-local. Free-running reads poses so (the latest one is all it
# uses); lock-step keeps STATE_QOS, since every round's pose must arrive.
SENSOR_POSE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)


def pose_qos(r: RosSettings) -> QoSProfile:
    """The QoS a node reads drone poses with."""
    return STATE_QOS if r.timing == "lock_step" else SENSOR_POSE_QOS


# Free-running streams (cmd_vel, /diagnostics, the emulated poses): each message is only good
# until the next, and nothing waits for rounds, so a late joiner must not get the past: a
# drone driver that reads cmd_vel transient-local would otherwise be handed up to 1000 old
# velocity commands, and `ros2 topic echo --once` shows the current value.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def stream_qos(r: RosSettings) -> QoSProfile:
    """The QoS of commands, health and the simulator's poses: every lock-step round's message
    must arrive (STATE_QOS); free-running, only what comes next matters."""
    return STATE_QOS if r.timing == "lock_step" else STREAM_QOS


def volatile_topics(r: RosSettings, n: int) -> frozenset[str]:
    """The topics of a mission graph whose writers are volatile: J and /clock, and in
    free-running the streams (each drone's pose and cmd_vel, /diagnostics)."""
    if r.timing == "lock_step":
        return frozenset(VOLATILE_TOPICS)
    return frozenset((*VOLATILE_TOPICS, DIAGNOSTICS_TOPIC,
                      *(pose_topic(r, i + 1) for i in range(n)),
                      *(cmd_topic(r, i + 1) for i in range(n))))


# Every publisher and subscription takes qos_overrides.<topic>.<publisher|subscription>.<policy>
# parameters (reliability, durability, history, depth) at start-up, the topic named after
# remapping, as rclcpp's nodes do (rclpy's default set leaves durability out).
OVERRIDDEN_POLICIES = ("reliability", "durability", "history", "depth")
OVERRIDABLE = QoSOverridingOptions(policy_kinds=(
    QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY, QoSPolicyKind.HISTORY,
    QoSPolicyKind.DEPTH))


def next_messages_only(qos: QoSProfile) -> QoSProfile:
    """A reader's copy of a transient-local profile for a node that joins a running mission:
    volatile, so that the writer sends it what comes next, not its history (which a round's
    state makes useless: each psi and pose is whole)."""
    qos = own(qos)
    qos.durability = DurabilityPolicy.VOLATILE
    return qos


def own(qos: QoSProfile) -> QoSProfile:
    """A copy of a shared profile for one endpoint that takes qos_overrides: rclpy writes the
    overrides into the profile it is handed, and on a shared one they would reach every later
    endpoint of the process (a group's other controllers, a test's probe)."""
    return copy.copy(qos)


IMPORTANCE_TOPIC = "/importance"


OBJECTIVE_TOPIC = "/objective"


MAP_TOPIC = "/importance_map"


MARKERS_TOPIC = "/drone_markers"


# which drones are flown by a live controller (simulator) and each controller's QP health
TEAM_STATUS_TOPIC = "/team_status"


DIAGNOSTICS_TOPIC = "/diagnostics"


# free-running simulator: where the emulated drones really are, every tick (their published
# poses are late and noisy); read by the launcher to measure what the drones did
TRUE_POSES_TOPIC = "/true_poses"
# lock-step with ros.pose_topics team: every drone's pose at t in one message a round
TEAM_POSES_TOPIC = "/team_poses"


def team_poses(ros) -> bool:
    return ros.pose_topics == "team"


# lock-step with ros.command_topics team: the commands of a controller process's drones at t
# in one std_msgs/Float64MultiArray a round: data = [t (s), then drone number 1..n, u_x, u_y
# per drone]
TEAM_COMMANDS_TOPIC = "/team_commands"
COMMANDS_META = 1


def team_commands(ros) -> bool:
    return ros.command_topics == "team"


def team_commands_message(drones, commands: np.ndarray, t_ns: int) -> Float64MultiArray:
    """drones: 0-based indices; commands (k, 2) in the same order."""
    msg = Float64MultiArray()
    k = len(drones)
    msg.layout.dim = [MultiArrayDimension(label="drone", size=k, stride=3 * k),
                      MultiArrayDimension(label="number_ux_uy", size=3, stride=3)]
    msg.layout.data_offset = COMMANDS_META
    rows = np.column_stack([np.asarray(drones, dtype=float) + 1.0,
                            np.asarray(commands, dtype=float).reshape(k, 2)])
    buf = array.array("d")
    buf.frombytes(np.concatenate(([t_ns * 1e-9], rows.ravel())).tobytes())
    msg.data = buf
    return msg


def read_team_commands(msg: Float64MultiArray, n: int) -> tuple[list[int], np.ndarray, int]:
    """(0-based drones, commands (k, 2), stamp [ns]) of a /team_commands message; a
    ValueError naming what is wrong."""
    dims = msg.layout.dim
    if len(dims) != 2 or (dims[0].label, dims[1].label) != ("drone", "number_ux_uy") \
            or int(dims[1].size) != 3:
        raise ValueError("layout must have two dims labelled drone and number_ux_uy (3)")
    k = int(dims[0].size)
    if msg.layout.data_offset != COMMANDS_META or len(msg.data) != COMMANDS_META + 3 * k:
        raise ValueError(f"data must hold {COMMANDS_META} header value and 3 per drone")
    data = np.frombuffer(msg.data, dtype=float) if isinstance(msg.data, array.array) \
        else np.asarray(msg.data, dtype=float)
    if not np.isfinite(data).all():
        raise ValueError("stamp and commands must be finite")
    rows = data[COMMANDS_META:].reshape(k, 3)
    numbers = rows[:, 0]
    if not (np.all(numbers == np.round(numbers)) and np.all((numbers >= 1) & (numbers <= n))):
        raise ValueError(f"drone numbers must be integers in 1..{n}")
    drones = [int(v) - 1 for v in numbers]
    if len(set(drones)) != k:
        raise ValueError("each drone once")
    return drones, rows[:, 1:].copy(), round(float(data[0]) * 1e9)


# coverage.model exact: phi (1.5e7 cells) stays in the importance node, which publishes
# each drone's sums of (5) instead
COVERAGE_SUMS_TOPIC = "/coverage_sums"


# Layout of the importance message: data[:META] is a header (the multi-array's padding,
# data_offset = META): stamp [s], x0, y0, cell [m]; then psi row-major over (x, y).
META = 4


# Layout of the coverage sums: header stamp [s], J, J_near (of drone 1); then per drone
# (sum h phi, sum dx h phi, sum dy h phi, sum h^2 phi) over its cell V_i.
SUMS_META = 3


SUM_LABELS = ("h_phi", "dx_h_phi", "dy_h_phi", "h2_phi")


def view_due(t_ns: int, next_view_ns: int, last_round_ns: int | None) -> bool:
    """Whether the importance node publishes an RViz view (map and markers) at round t_ns:
    at t = 0, then at the first round at least ros.visualization_period after the previous
    view (next_view_ns), and at the last round."""
    return t_ns >= next_view_ns or (last_round_ns is not None and t_ns >= last_round_ns)


def view_count(p: MissionParameters, r: RosSettings) -> int:
    """How many views a lock-step run publishes (view_due at every round)."""
    dt_ns, period = round(p.dt * 1e9), round(r.visualization_period * 1e9)
    count, next_ns = 0, 0
    steps = int(round(p.duration / p.dt))
    for k in range(steps + 1):
        if view_due(k * dt_ns, next_ns, steps * dt_ns):
            count, next_ns = count + 1, k * dt_ns + period
    return count


def stamp_problem(stamp_ns: int, last_ns: int | None, now_ns: int,
                  ahead_ns: int | None = None) -> str | None:
    """Why a stamped input must be dropped, or None: its stamp goes back, or (free-running,
    ahead_ns given) it lies more than ahead_ns in this node's future (now_ns). A future stamp taken would
    freeze the input (every later, true one looks older) and keep it from ever going stale."""
    if last_ns is not None and stamp_ns < last_ns:
        return f"stamp {stamp_ns * 1e-9:.9f} s is older than the last one"
    if ahead_ns is not None and stamp_ns - now_ns > ahead_ns:
        return (f"stamp {stamp_ns * 1e-9:.9f} s is {(stamp_ns - now_ns) * 1e-9:.3f} s ahead of "
                "this node's clock (more than ros.input_timeout): are the clocks in sync?")
    return None


def outside_field(pos: np.ndarray, p: MissionParameters) -> str | None:
    """A warning for a pose outside the drone field P (kept: the drone is there, and its
    geofence row brings it back), or None."""
    (x0, x1), (y0, y1) = p.field_x_range, p.field_y_range
    if x0 <= pos[0] <= x1 and y0 <= pos[1] <= y1:
        return None
    return (f"position ({pos[0]:.6g}, {pos[1]:.6g}) is outside the drone field "
            f"[{x0:g}, {x1:g}] x [{y0:g}, {y1:g}]")


def ns_to_time(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def time_to_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def sends_sums(p: MissionParameters, r: RosSettings) -> bool:
    """Whether the importance node sends each drone its sums (exact model always; compressed
    with ros.controller_input sums) rather than psi."""
    return p.model == "exact" or r.controller_input == "sums"


def importance_topic(p: MissionParameters, r: RosSettings) -> str:
    """What the importance node sends the controllers each round: psi, or their sums."""
    return COVERAGE_SUMS_TOPIC if sends_sums(p, r) else IMPORTANCE_TOPIC


def pose_topic(r: RosSettings, drone: int) -> str:
    return r.namespace(drone) + "/pose"


def cmd_topic(r: RosSettings, drone: int) -> str:
    return r.namespace(drone) + "/cmd_vel"


def drone_names(r: RosSettings, n: int) -> list[str]:
    """Drone 1..n's name in /team_status: its namespace without the leading slash."""
    return [r.namespace(i + 1).strip("/") for i in range(n)]


def command_class(r: RosSettings):
    """Lock-step commands are always stamped: after a fault (a held drone, a restarted
    controller) only the stamp tells the simulator which round a command answers, and a
    command applied one round late breaks the collision barrier's discrete-time proof."""
    if r.command_type == "twist_stamped" or r.timing == "lock_step":
        return TwistStamped
    return Twist


# -- importance grid <-> Float64MultiArray ------------------------------------------------

def importance_message(psi: np.ndarray, grid: SquareGrid, t_ns: int) -> Float64MultiArray:
    msg = Float64MultiArray()
    nx, ny = psi.shape
    msg.layout.dim = [MultiArrayDimension(label="x", size=nx, stride=nx * ny),
                      MultiArrayDimension(label="y", size=ny, stride=ny)]
    msg.layout.data_offset = META
    data = np.empty(META + nx * ny)
    data[:META] = (t_ns * 1e-9, grid.x0, grid.y0, grid.cell)
    data[META:] = psi.ravel()
    buf = array.array("d")
    buf.frombytes(data.tobytes())   # a numpy array would be converted element by element
    msg.data = buf
    return msg


def read_importance(msg: Float64MultiArray, grid: SquareGrid) -> tuple[np.ndarray, float]:
    """(psi, stamp [s]) from an importance message; ValueError naming what is wrong."""
    dims = msg.layout.dim
    if len(dims) != 2 or (dims[0].label, dims[1].label) != ("x", "y"):
        raise ValueError("layout must have two dims labelled x and y")
    nx, ny = int(dims[0].size), int(dims[1].size)
    if (nx, ny) != grid.shape:
        raise ValueError(f"grid is {nx} x {ny}, expected {grid.nx} x {grid.ny}")
    if msg.layout.data_offset != META or len(msg.data) != META + nx * ny:
        raise ValueError(f"data must hold {META} header values and {nx * ny} squares")
    data = np.frombuffer(msg.data, dtype=float) if isinstance(msg.data, array.array) \
        else np.asarray(msg.data, dtype=float)
    t, x0, y0, cell = data[:META]
    if not (math.isclose(x0, grid.x0, abs_tol=1e-9) and math.isclose(y0, grid.y0, abs_tol=1e-9)
            and math.isclose(cell, grid.cell, rel_tol=1e-9)):
        raise ValueError(f"grid geometry ({x0:g}, {y0:g}, {cell:g}) differs from the "
                         f"parameters ({grid.x0:g}, {grid.y0:g}, {grid.cell:g})")
    psi = data[META:].reshape(nx, ny)
    if not (np.isfinite(psi).all() and (psi >= 0).all()):
        raise ValueError("psi must be finite and >= 0")
    return psi, float(t)


def sums_width(p: MissionParameters) -> int:
    """Values per drone on /coverage_sums: the four sums of (5), and with a nominal input
    the drone's three nominal moments (mass, mass x, mass y; control/angle_aware.py)."""
    return 4 if p.nominal == "none" else 7


def coverage_sums_message(sums: np.ndarray, t_ns: int, J: float, J_near: float) -> Float64MultiArray:
    msg = Float64MultiArray()
    sums = np.asarray(sums, dtype=float)
    n, width = sums.shape
    msg.layout.dim = [MultiArrayDimension(label="drone", size=n, stride=width * n),
                      MultiArrayDimension(label="sum", size=width, stride=width)]
    msg.layout.data_offset = SUMS_META
    data = np.concatenate(([t_ns * 1e-9, J, J_near], sums.ravel()))
    buf = array.array("d")
    buf.frombytes(data.tobytes())
    msg.data = buf
    return msg


def read_coverage_sums(msg: Float64MultiArray, n: int,
                       width: int = 4) -> tuple[np.ndarray, float, float, float]:
    """(sums (n, width), stamp [s], J, J_near) from a coverage-sums message; ValueError
    naming what is wrong."""
    dims = msg.layout.dim
    if len(dims) != 2 or (dims[0].label, dims[1].label) != ("drone", "sum"):
        raise ValueError("layout must have two dims labelled drone and sum")
    if (int(dims[0].size), int(dims[1].size)) != (n, width):
        raise ValueError(f"sums are {dims[0].size} x {dims[1].size}, expected {n} drones x {width}")
    if msg.layout.data_offset != SUMS_META or len(msg.data) != SUMS_META + width * n:
        raise ValueError(f"data must hold {SUMS_META} header values and {width * n} sums")
    data = np.frombuffer(msg.data, dtype=float) if isinstance(msg.data, array.array) \
        else np.asarray(msg.data, dtype=float)
    if not np.isfinite(data).all():
        raise ValueError("sums, stamp and J must be finite")
    sums = data[SUMS_META:].reshape(n, width)
    if (sums[:, 0] < 0).any() or (sums[:, 3] < 0).any() or data[1] < 0 or data[2] < 0 \
            or (width > 4 and (sums[:, 4] < 0).any()):
        raise ValueError("sum h phi, sum h^2 phi, the nominal mass, J and J_near must be >= 0")
    return sums.copy(), float(data[0]), float(data[1]), float(data[2])


def pose_message(p: np.ndarray, altitude: float, t_ns: int, frame: str = "world") -> PoseStamped:
    msg = PoseStamped()
    msg.header.stamp = ns_to_time(t_ns)
    msg.header.frame_id = frame
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(p[0]), float(p[1]), altitude
    msg.pose.orientation.w = 1.0
    return msg


def true_poses_message(positions: np.ndarray, altitude: float, t_ns: int) -> PoseArray:
    msg = PoseArray()
    msg.header.stamp = ns_to_time(t_ns)
    msg.header.frame_id = "world"
    for x, y in positions:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = float(x), float(y), altitude
        pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def read_team_poses(msg: PoseArray, n: int) -> tuple[np.ndarray, int]:
    """/team_poses (ros.pose_topics team): the n drones' positions and their stamp; a
    ValueError if there are not n or one is not finite."""
    if len(msg.poses) != n:
        raise ValueError(f"holds {len(msg.poses)} poses, the team {n}")
    positions, stamp = read_true_poses(msg)
    if not np.isfinite(positions).all():
        raise ValueError("a position is not finite")
    return positions, stamp


def read_true_poses(msg: PoseArray) -> tuple[np.ndarray, int]:
    return (np.array([[q.position.x, q.position.y] for q in msg.poses]).reshape(-1, 2),
            time_to_ns(msg.header.stamp))


def read_pose(msg: PoseStamped) -> tuple[np.ndarray, int]:
    x, y = msg.pose.position.x, msg.pose.position.y
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError("position is not finite")
    return np.array([x, y]), time_to_ns(msg.header.stamp)


def command_message(u: np.ndarray, cls, t_ns: int):
    if cls is TwistStamped:
        msg = TwistStamped()
        msg.header.stamp = ns_to_time(t_ns)
        msg.header.frame_id = "world"
        tw = msg.twist
    else:
        msg = tw = Twist()
    tw.linear.x, tw.linear.y = float(u[0]), float(u[1])
    return msg


def read_command(msg) -> tuple[np.ndarray, int | None]:
    tw = msg.twist if isinstance(msg, TwistStamped) else msg
    u = np.array([tw.linear.x, tw.linear.y])
    if not np.isfinite(u).all():
        raise ValueError("velocity is not finite")
    stamp = time_to_ns(msg.header.stamp) if isinstance(msg, TwistStamped) else None
    return u, stamp


# -- team status and controller health <-> diagnostic_msgs/DiagnosticArray ---------------

def team_status_message(names: list[str], held: np.ndarray, held_steps: np.ndarray,
                        t_ns: int, complete: bool = False, accepted: np.ndarray | None = None,
                        rounds: int | None = None) -> DiagnosticArray:
    """One status per drone, named after its namespace: OK while its controller answers,
    STALE while the simulator holds it still for want of commands. held_steps: rounds it was
    held so far; complete: the last status of a finished mission. The final status also
    says how many rounds were flown (rounds) and, per drone, how many commands the simulator
    flew (commands_accepted): all a recorder needs to know that the mission is over."""
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_time(t_ns)
    for i, name in enumerate(names):
        st = DiagnosticStatus(name=name, hardware_id="simulator_node")
        st.level = DiagnosticStatus.STALE if held[i] else DiagnosticStatus.OK
        st.message = "held still: no command from its controller" if held[i] else "flying"
        st.values = [KeyValue(key="held_steps", value=str(int(held_steps[i]))),
                     KeyValue(key="mission_complete", value=str(complete).lower())]
        if accepted is not None:
            st.values.append(KeyValue(key="commands_accepted", value=str(int(accepted[i]))))
        if rounds is not None:
            st.values.append(KeyValue(key="rounds", value=str(int(rounds))))
        msg.status.append(st)
    return msg


def status_values(msg: DiagnosticArray) -> dict[str, dict[str, str]]:
    """name -> {key: value} of every status in a DiagnosticArray."""
    return {st.name: {kv.key: kv.value for kv in st.values} for st in msg.status}


def read_team_status(msg: DiagnosticArray, names: list[str]) -> np.ndarray:
    """Which drones (of drone_names) are covering (not held); ValueError naming an unknown
    drone."""
    index = {name: i for i, name in enumerate(names)}
    covering = np.ones(len(names), dtype=bool)
    for st in msg.status:
        if st.name not in index:
            raise ValueError(f"unknown drone {st.name!r} (this team: {', '.join(index)})")
        covering[index[st.name]] = st.level != DiagnosticStatus.STALE
    return covering


def controller_health_message(name: str, fallbacks: int, reason: str, t_ns: int) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = ns_to_time(t_ns)
    st = DiagnosticStatus(name=name, hardware_id="controller_node")
    st.level = DiagnosticStatus.WARN if fallbacks else DiagnosticStatus.OK
    st.message = f"QP fallback (braking): {reason}" if fallbacks else "QP solved every step"
    st.values = [KeyValue(key="qp_fallbacks", value=str(int(fallbacks))),
                 KeyValue(key="reason", value=reason if fallbacks else "")]
    msg.status.append(st)
    return msg

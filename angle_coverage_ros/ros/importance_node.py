"""importance_node: holds psi, integrates its decay from the drones' poses, publishes it.

Lock-step: once the poses of every drone stamped t have arrived, psi is decayed from the
previous stamp to t with the previous poses held (the core's exact step) and psi(t) and J(t)
are published. Free-running: a timer at 1 / dt decays psi with the latest fresh poses.

coverage.model exact: phi of every cell (120 MB for the paper's case) never leaves this
node. Each round it publishes, on /coverage_sums, every drone's four sums of (5) over its
cell (a few hundred bytes), computed and followed by the decay over dt in one pass; phi then
belongs to t + dt. The partition leaves out drones the simulator holds (/team_status).
"""
from __future__ import annotations

if __name__ == "__main__":  # before the slow imports
    from angle_coverage_ros.ros import exit_cleanly_on_sigint_while_starting
    exit_cleanly_on_sigint_while_starting()

import array
import math
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from std_msgs.msg import ColorRGBA, Float64, Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from diagnostic_msgs.msg import DiagnosticArray

from angle_coverage_ros.analysis.metrics import near_radius
from angle_coverage_ros.ros.checkpoint import (BackgroundCheckpoints, CheckpointError,
                                               load_checkpoint, save_checkpoint)
from angle_coverage_ros.control.angle_aware import NominalInput
from angle_coverage_ros.core.model import importance_model
from angle_coverage_ros.core.kernels import warm_up
from angle_coverage_ros.core.parameters import ParameterError
from angle_coverage_ros.ros.interface import (IMPORTANCE_QOS, MAP_TOPIC, MARKERS_TOPIC,
                                              OBJECTIVE_TOPIC, STATE_QOS, TEAM_STATUS_TOPIC,
                                              coverage_sums_message, importance_message,
                                              importance_topic, ns_to_time, pose_topic, read_pose,
                                              read_team_status, drone_names)
from angle_coverage_ros.ros.parameters import declare_parameters, expected_readers
from angle_coverage_ros.ros.runtime import STEADY_CLOCK, readers_matched
from angle_coverage_ros.ros.warnings import RateLimitedWarnings


class ImportanceNode(Node):
    def __init__(self, **kwargs):
        super().__init__("importance_node", **kwargs)
        self.params, self.ros = p, ros = declare_parameters(self)
        self.names = drone_names(ros, p.n)
        self.expected_readers = expected_readers(self, p.n)   # of psi: the controllers
        # complete pose sets held back until every reader of psi is matched (lock-step)
        self.deferred: list[tuple[int, np.ndarray]] = []
        self.gate_passed = ros.timing != "lock_step"
        self.exact = p.model == "exact"
        self.importance, self.info = importance_model(p)
        warm_up(exact=self.exact)
        self.dt_ns = round(p.dt * 1e9)
        self.t_ns: int | None = None          # time psi belongs to (None: no poses yet)
        self.served_ns = -1                   # exact: the last round whose sums went out
        self.covering = np.ones(p.n, dtype=bool)
        self.nominal = NominalInput.from_parameters(p)   # exact: each drone's moments go out too
        self.writer = (BackgroundCheckpoints(ros.checkpoint_path, p)
                       if self.exact and ros.checkpoint_path else None)
        self.positions: np.ndarray | None = None   # poses at t_ns, held until the next set
        self.pending: dict[int, dict[int, np.ndarray]] = {}
        self.latest: dict[int, tuple[np.ndarray, int]] = {}
        self.next_view_ns = 0
        # lock-step: the last round always has its view, which tells a recorder that this
        # node has published everything of the mission
        self.last_round_ns = round(p.duration * 1e9) if ros.timing == "lock_step" else None
        self.last_checkpoint_ns: int | None = None
        if ros.checkpoint_path and Path(ros.checkpoint_path).exists():
            self.restore(ros.checkpoint_path)
        self.warn = RateLimitedWarnings(self.get_logger())
        # what the controllers read: psi, or in the exact model their sums
        self.pub_psi = self.create_publisher(Float64MultiArray, importance_topic(p), IMPORTANCE_QOS)
        self.pub_j = self.create_publisher(Float64, OBJECTIVE_TOPIC, STATE_QOS)
        self.pub_map = self.create_publisher(OccupancyGrid, MAP_TOPIC, IMPORTANCE_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, MARKERS_TOPIC, IMPORTANCE_QOS)
        self.subs = [self.create_subscription(PoseStamped, pose_topic(ros, i + 1),
                                              lambda msg, i=i: self.on_pose(i, msg), STATE_QOS)
                     for i in range(p.n)]
        if self.exact:
            self.create_subscription(DiagnosticArray, TEAM_STATUS_TOPIC, self.on_team_status,
                                     STATE_QOS)
        if ros.timing == "free_running":
            self.timer = self.create_timer(p.dt, self.on_timer)
        else:
            # steady clock: sim time stands still until the first round completes
            self.gate_timer = self.create_timer(0.005, self.on_gate_timer, clock=STEADY_CLOCK)
        what = (f"exact phi over all m = {self.info['m']} cells" if self.exact else
                f"psi over {self.importance.grid.nx} x {self.importance.grid.ny} squares from "
                f"m = {self.info['m']} cells ({self.info['cells_outside']} outside P)")
        self.get_logger().info(f"{what}, J0 = {self.info['J0']:.6g}; {ros.timing}, {p.n} drones")

    # -- checkpoints ----------------------------------------------------------------------
    def restore(self, path: str) -> None:
        """psi and its time from the checkpoint; poses of rounds up to that time are then
        ignored, and the first round after it is published without decay for the gap (the
        drones' poses in between are unknown, so psi is never made lower than it was)."""
        shape = self.importance.shape if self.exact else self.importance.grid.shape
        try:
            psi, t_ns = load_checkpoint(path, self.params, shape)
        except CheckpointError as e:
            raise ParameterError("ros.checkpoint_path", path, str(e)) from None
        if self.exact:
            self.importance.phi = psi
            self.importance.recount()
            self.served_ns = t_ns - 1       # rounds before phi's time were served
        else:
            self.importance.psi = psi
        self.t_ns = self.last_checkpoint_ns = t_ns
        self.get_logger().info(f"restored psi of t = {t_ns * 1e-9:.3f} s from {path} "
                               f"(J = {self.importance.objective():.6g})")

    def checkpoint(self, final: bool = False) -> None:
        if not self.ros.checkpoint_path or self.t_ns is None:
            return
        if self.writer is None:
            save_checkpoint(self.ros.checkpoint_path, self.importance.psi, self.t_ns, self.params)
        elif final:
            self.writer.wait()
            save_checkpoint(self.ros.checkpoint_path, self.importance.phi, self.t_ns, self.params)
        elif not self.writer.submit(self.importance.phi, self.t_ns):
            return                     # the last write is still running: next round
        self.last_checkpoint_ns = self.t_ns

    def destroy_node(self):
        try:
            self.checkpoint(final=True)   # on shutdown, so a clean restart loses nothing
        finally:
            super().destroy_node()

    # -- inputs -------------------------------------------------------------------------
    def on_pose(self, i: int, msg: PoseStamped) -> list:
        """Returns the messages this pose caused to be published."""
        topic = pose_topic(self.ros, i + 1)
        try:
            pos, stamp = read_pose(msg)
        except ValueError as e:
            self.warn(topic, str(e))
            return []
        last = self.latest.get(i)
        if last is not None and stamp < last[1]:
            self.warn(topic, f"stamp {stamp * 1e-9:.9f} s is older than the last one")
            return []
        self.latest[i] = (pos, stamp)
        if self.ros.timing != "lock_step":
            return []
        served = self.served_ns if self.exact else (-1 if self.t_ns is None else self.t_ns)
        if stamp <= served:
            return []       # a set for this time was already complete
        self.pending.setdefault(stamp, {})[i] = pos
        if len(self.pending[stamp]) < self.params.n:
            return []
        positions = np.array([self.pending[stamp][k] for k in range(self.params.n)])
        for s in [s for s in self.pending if s <= stamp]:
            del self.pending[s]
        if not self.gate_passed:
            # this process's first publication waits for every reader, also after a restart
            # (a reader that matched before the writer matched it would miss what comes first)
            self.deferred.append((stamp, positions))
            return self.on_gate_timer()
        return self.advance(stamp, positions)

    def on_team_status(self, msg: DiagnosticArray) -> None:
        try:
            self.covering = read_team_status(msg, self.names)
        except ValueError as e:
            self.warn(TEAM_STATUS_TOPIC, str(e))

    def gate_open(self) -> bool:
        """psi is read by the controllers and any recorder; J and the RViz view by recorders."""
        recorders = max(0, self.expected_readers - self.params.n)
        return (readers_matched([self.pub_psi], self.expected_readers)
                and readers_matched([self.pub_j, self.pub_map, self.pub_markers], recorders))

    def on_gate_timer(self) -> list:
        if self.gate_passed or not self.deferred or not self.gate_open():
            return []
        self.gate_passed = True
        self.gate_timer.cancel()
        out = []
        for stamp, positions in self.deferred:   # in order: every round gets its psi
            out += self.advance(stamp, positions)
        self.deferred = []
        return out

    def on_timer(self) -> list:
        now = self.get_clock().now().nanoseconds
        limit = round(self.ros.input_timeout * 1e9)
        if self.exact:     # a row per drone; a stale drone takes no part (NaN)
            positions = np.full((self.params.n, 2), np.nan)
            for i, (p, s) in self.latest.items():
                if now - s <= limit:
                    positions[i] = p
            return self.advance(now, positions, hold=False)
        fresh = [p for p, s in self.latest.values() if now - s <= limit]
        return self.advance(now, np.array(fresh).reshape(-1, 2), hold=False)

    # -- the step -----------------------------------------------------------------------
    def advance(self, t_ns: int, positions: np.ndarray, hold: bool = True) -> list:
        """Decay psi from t_ns' predecessor to t_ns and publish psi(t_ns) and J(t_ns).

        hold: decay with the poses of the previous set (lock-step, the offline simulator's
        order); otherwise with these poses (free-running, latest inputs)."""
        if self.exact:
            return self.advance_exact(t_ns, positions)
        if self.t_ns is not None and t_ns > self.t_ns:
            elapsed = t_ns - self.t_ns
            dt = self.params.dt if elapsed == self.dt_ns else elapsed * 1e-9
            used = self.positions if hold else positions
            if used is not None and len(used):
                self.importance.decay(used, dt)
        elif self.t_ns is not None:
            return []
        self.t_ns, self.positions = t_ns, positions
        out = [importance_message(self.importance.psi, self.importance.grid, t_ns),
               Float64(data=self.importance.objective())]
        return self.publish_round(t_ns, positions, out)

    def advance_exact(self, t_ns: int, positions: np.ndarray) -> list:
        """The sums of round t_ns, then phi decayed to t_ns + dt with these poses held (the
        next round's hold step, done in the same pass). A gap beyond t + dt (after a restart)
        is decayed with the poses held before it when they are known, else not at all."""
        if t_ns <= self.served_ns:
            return []
        if self.ros.timing == "lock_step" and self.t_ns is not None and t_ns < self.t_ns:
            return []
        if self.t_ns is not None and t_ns > self.t_ns and self.positions is not None:
            self.importance.decay(self.positions, (t_ns - self.t_ns) * 1e-9)
        J = self.importance.objective()
        near = (self.importance.objective_near(positions[0], near_radius(self.params.sigma))
                if len(positions) and np.isfinite(positions[0]).all() else 0.0)
        covering = self.covering if len(positions) == self.params.n else None
        if self.nominal.active:     # from phi before this round's decay, as offline
            known = np.isfinite(positions).all(axis=1)
            team = known if covering is None else known & covering
            moments = self.nominal.moments(self.importance, np.where(known[:, None], positions, 0.0),
                                           team)
        sums = self.importance.covering_sums(positions, covering, self.params.dt)
        if self.nominal.active:
            sums = np.hstack([sums, moments])
        self.served_ns, self.t_ns, self.positions = t_ns, t_ns + self.dt_ns, positions
        out = [coverage_sums_message(np.nan_to_num(sums), t_ns, J, near), Float64(data=J)]
        return self.publish_round(t_ns, positions, out)

    def publish_round(self, t_ns: int, positions: np.ndarray, out: list) -> list:
        self.pub_psi.publish(out[0])
        self.pub_j.publish(out[1])
        if self.ros.checkpoint_path and (self.last_checkpoint_ns is None or t_ns
                                            - self.last_checkpoint_ns >= round(self.ros.checkpoint_period * 1e9)):
            self.checkpoint()
        if t_ns >= self.next_view_ns or (self.last_round_ns is not None
                                         and t_ns >= self.last_round_ns):
            self.next_view_ns = t_ns + round(self.ros.visualization_period * 1e9)
            view = [self.map_message(t_ns), self.markers_message(t_ns, positions)]
            self.pub_map.publish(view[0])
            self.pub_markers.publish(view[1])
            out += view
        return out

    # -- RViz -----------------------------------------------------------------------------
    def map_message(self, t_ns: int) -> OccupancyGrid:
        """psi as an occupancy grid, 0..100 relative to the initial maximum (exact model:
        phi summed over the viewing angles of each target point)."""
        if self.exact:
            f = self.importance.field
            psi, cell = self.importance.target_map(), self.params.target_cell_xy
            x0, y0 = f.xs[0] - cell / 2, f.ys[0] - cell / 2
        else:
            g = self.importance.grid
            psi, cell, x0, y0 = self.importance.psi, g.cell, g.x0, g.y0
        msg = OccupancyGrid()
        msg.header.stamp = ns_to_time(t_ns)
        msg.header.frame_id = "world"
        msg.info.resolution = float(cell)
        msg.info.width, msg.info.height = psi.shape
        msg.info.origin.position.x, msg.info.origin.position.y = float(x0), float(y0)
        msg.info.origin.orientation.w = 1.0
        top = getattr(self, "_psi_top", None) or float(psi.max()) or 1.0
        self._psi_top = top
        # OccupancyGrid is row-major in y (rows) then x (columns)
        cells = np.clip(np.rint(100.0 * psi.T / top), 0, 100).astype(np.int8)
        buf = array.array("b")
        buf.frombytes(cells.tobytes())
        msg.data = buf
        return msg

    def markers_message(self, t_ns: int, positions: np.ndarray) -> MarkerArray:
        """Each drone as a sphere and its 2-sigma view circle on the drone plane."""
        arr = MarkerArray()
        z = self.params.altitude
        r = near_radius(self.params.sigma)
        for i, p in enumerate(positions):
            for kind in (Marker.SPHERE, Marker.LINE_STRIP):
                m = Marker()
                m.header.stamp = ns_to_time(t_ns)
                m.header.frame_id = "world"
                m.ns = "drones" if kind == Marker.SPHERE else "view"
                m.id = i
                m.type = kind
                m.action = Marker.ADD
                m.pose.orientation.w = 1.0
                m.color = ColorRGBA(r=1.0, g=0.1, b=0.1, a=1.0)
                if kind == Marker.SPHERE:
                    m.pose.position.x, m.pose.position.y, m.pose.position.z = float(p[0]), float(p[1]), z
                    m.scale.x = m.scale.y = m.scale.z = 0.08
                else:
                    m.scale.x = 0.01
                    m.points = [Point(x=float(p[0] + r * math.cos(a)), y=float(p[1] + r * math.sin(a)), z=z)
                                for a in np.linspace(0, 2 * math.pi, 33)]
                arr.markers.append(m)
        return arr


def main(args=None) -> int:
    from angle_coverage_ros.ros.runtime import run_node
    return run_node(lambda: ImportanceNode(), "importance_node", args)


if __name__ == "__main__":
    import sys
    sys.exit(main())

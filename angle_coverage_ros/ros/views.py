"""What RViz shows of a mission: psi as an OccupancyGrid and the drones as markers (their
2-sigma view circles and trails). Plain message builders, no node."""
from __future__ import annotations

import array
import math

import numpy as np
from geometry_msgs.msg import Point
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from angle_coverage_ros.analysis.metrics import near_radius
from angle_coverage_ros.ros.interface import ns_to_time

RED, WHITE = ColorRGBA(r=1.0, g=0.1, b=0.1, a=1.0), ColorRGBA(r=1.0, g=1.0, b=1.0, a=0.8)


class RvizViews:
    """The map and the markers of successive views; it remembers each drone's trail and the
    colour scale's top (psi's maximum at the first view)."""

    def __init__(self, sigma: float, altitude: float):
        self.altitude = altitude
        self.trails: dict[int, list[Point]] = {}   # each drone's positions at every view
        r = near_radius(sigma)          # every view circle: offsets from its marker's pose
        self.circle = [Point(x=float(r * math.cos(a)), y=float(r * math.sin(a)), z=0.0)
                       for a in np.linspace(0, 2 * math.pi, 33)]
        self.top: float | None = None

    def map_message(self, t_ns: int, psi: np.ndarray, cell: float, x0: float,
                    y0: float) -> OccupancyGrid:
        """psi on squares of side cell from (x0, y0) as an occupancy grid, 0..100 relative to
        the first view's maximum."""
        msg = OccupancyGrid()
        msg.header.stamp = ns_to_time(t_ns)
        msg.header.frame_id = "world"
        msg.info.resolution = float(cell)
        msg.info.width, msg.info.height = psi.shape
        msg.info.origin.position.x, msg.info.origin.position.y = float(x0), float(y0)
        msg.info.origin.orientation.w = 1.0
        self.top = self.top or float(psi.max()) or 1.0
        # OccupancyGrid is row-major in y (rows) then x (columns)
        cells = np.clip(np.rint(100.0 * psi.T / self.top), 0, 100).astype(np.int8)
        buf = array.array("b")
        buf.frombytes(cells.tobytes())
        msg.data = buf
        return msg

    def markers_message(self, t_ns: int, positions: np.ndarray) -> MarkerArray:
        """Each drone as a sphere, its 2-sigma view circle on the drone plane and its trail
        (its positions at every view so far); a drone of unknown position is left out. The
        sphere and the circle are placed by their pose (the circle's points are offsets from
        it, the same for every drone and view), the trail in world coordinates."""
        arr = MarkerArray()
        z = self.altitude
        stamp = ns_to_time(t_ns)
        for i, p in enumerate(positions):
            if not np.isfinite(p).all():
                continue
            x, y = float(p[0]), float(p[1])
            trail = self.trails.setdefault(i, [])
            trail.append(Point(x=x, y=y, z=z))
            # a trail is drawn from its second point on (a line strip needs two)
            for ns in ("drones", "view", "trails")[:3 if len(trail) > 1 else 2]:
                m = Marker()
                m.header.stamp = stamp
                m.header.frame_id = "world"
                m.ns, m.id, m.action = ns, i, Marker.ADD
                m.pose.orientation.w = 1.0
                m.color = RED
                if ns == "drones":
                    m.type = Marker.SPHERE
                    m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
                    m.scale.x = m.scale.y = m.scale.z = 0.08
                elif ns == "view":
                    m.type, m.scale.x = Marker.LINE_STRIP, 0.01
                    m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, z
                    m.points = self.circle
                else:
                    m.type, m.scale.x = Marker.LINE_STRIP, 0.006
                    m.color = WHITE
                    m.points = list(trail)    # this view's, not the ones after it
                arr.markers.append(m)
        return arr

"""The free-running graph without ROS: emulated drones (sim/emulator.py) whose poses reach the
nodes late, noisy or not at all, and nodes that act every dt on the latest poses they hold,
as importance_node and controller_node do in ros.timing free_running.

What it models of the graph, per tick of at most EMULATOR_TICK: the drones fly their latest
command (first-order lag), every ros.emulator.pose_period their poses are sampled and queued,
and the poses due are delivered (a stamp older than the last one taken, or more than
ros.input_timeout in the future, is dropped, as the nodes drop it). Every dt: the importance
decays over the elapsed time with the fresh poses (older than ros.input_timeout take no
part), and every drone's command comes from that psi and the latest poses; a drone whose own
pose is stale gets zero. What it leaves out: the nodes' scheduling (all act at the same
instant) and transport delays of psi and commands.

Measured on the truth: J of psi decayed along the true positions (what the cameras
photographed), the closest any two drones came and the furthest any left P, over every tick.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.analysis.metrics import near_radius, pair_distances, wall_distances
from angle_coverage_ros.analysis.record import MissionRecord, snapshot_steps
from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.model import importance_model
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.sim.emulator import DroneEmulator, EmulatorSettings

EMULATOR_TICK = 0.01    # s, at most: the emulated drones' physics, clock and pose deliveries
DISTANCE_TOLERANCE = 1e-9   # m: a pair held on the barrier sits at d_ca up to rounding


def emulator_tick(dt: float) -> tuple[float, int]:
    """(tick, ticks per control step): the largest tick <= EMULATOR_TICK that divides dt."""
    m = max(1, math.ceil(dt / EMULATOR_TICK - 1e-9))
    return dt / m, m


def pose_every(pose_period: float, tick: float) -> int:
    """Ticks between two pose samples (at least one)."""
    return max(1, round(pose_period / tick))


@dataclass
class FreeRunningRecord:
    truth: MissionRecord          # rows t = k dt of the true positions, J of psi along them
    J_seen: np.ndarray            # J of the psi the controllers were given, at k dt
    tick_positions: np.ndarray    # true, at every tick (steps m + 1, n, 2)
    zero_commands: int            # commands zeroed: the drone's own pose was stale
    poses_sent: int
    poses_dropped: int


def record_along(params: MissionParameters, positions: np.ndarray,
                    fallbacks: int = 0) -> tuple[MissionRecord, dict]:
    """The offline simulator's record of a flight known by its true positions at t = k dt:
    the importance of coverage.model (psi, or phi on every cell) decayed along them as offline
    (held over each step), J and J_near of it, the flown velocities (p(t + dt) - p(t)) / dt as
    commands; and the field's facts."""
    importance, info = importance_model(params)
    steps = len(positions) - 1
    rec = MissionRecord(np.arange(steps + 1) * params.dt, np.zeros(steps + 1),
                        np.zeros(steps + 1), np.array(positions, dtype=float),
                        np.concatenate([np.diff(positions, axis=0) / params.dt,
                                        np.zeros((1, params.n, 2))]),
                        np.full(steps + 1, np.nan), fallbacks)
    near = near_radius(params.sigma)
    snaps = snapshot_steps(params.duration, params.dt)
    for k in range(steps + 1):
        rec.J[k] = importance.objective()
        rec.J_near[k] = importance.objective_near(rec.positions[k, 0], near)
        if k in snaps:
            rec.psi_snapshots[float(rec.t[k])] = importance.per_square()
        if k < steps:
            importance.decay(rec.positions[k], params.dt)
    return rec, info


def fly_free_running(params: MissionParameters, emulator: EmulatorSettings,
                     pose_period: float, input_timeout: float) -> tuple[FreeRunningRecord, dict]:
    """Fly params' mission (compressed model) through the emulated drones; the record and
    the field's facts."""
    tick, m = emulator_tick(params.dt)
    every = pose_every(pose_period, tick)
    steps = int(round(params.duration / params.dt))
    n = params.n
    drones = DroneEmulator(params.initial_positions_array(), emulator)
    seen = ImportanceGrid.from_parameters(params)[0]
    controller = DroneController.from_parameters(params)
    latest: dict[int, tuple[np.ndarray, float]] = {}
    u = np.zeros((n, 2))
    J_seen = np.zeros(steps + 1)
    ticks = np.zeros((steps * m + 1, n, 2))
    fallbacks = zeros = 0
    last_decay: float | None = None
    for j in range(steps * m + 1):
        now = j * tick
        if j:
            drones.step(u, tick)
        ticks[j] = drones.positions
        if j % every == 0:
            drones.sample(now)
        for r in drones.due(now):
            last = latest.get(r.drone)
            if (last is None or r.stamp >= last[1]) and r.stamp - now <= input_timeout:
                latest[r.drone] = (r.position, r.stamp)
        if j % m:
            continue
        fresh = np.array([p for p, s in latest.values() if now - s <= input_timeout]).reshape(-1, 2)
        if last_decay is not None and len(fresh):
            seen.decay(fresh, now - last_decay)
        last_decay = now
        J_seen[j // m] = seen.objective()
        own = [latest.get(i) for i in range(n)]
        u = np.zeros((n, 2))
        for i in range(n):
            if own[i] is None or now - own[i][1] > input_timeout:
                zeros += 1
                continue
            # a drone never heard of stands where this one is, as controller_node has it
            belief = np.array([own[k][0] if own[k] is not None else own[i][0] for k in range(n)])
            result, _ = controller.command(seen, belief, i)
            fallbacks += result.fallback
            u[i] = result.u
    truth, info = record_along(params, ticks[::m], fallbacks)
    return FreeRunningRecord(truth, J_seen, ticks, zeros, drones.sent, drones.dropped), info


def closeness_warning(safety: dict, params: MissionParameters) -> str | None:
    """What to tell the user of a free-running run whose true drones came closer than d_ca
    (safety: safety_summary's dict); None when they did not."""
    if not safety["closer_than_collision_distance"]:
        return None
    return (f"two drones came {safety['min_pair_distance']:.4f} m apart, closer than "
            f"safety.collision_distance = {params.collision_distance:g} m: the poses arrived "
            "too late for the barrier (raise safety.collision_margin or lower "
            "safety.barrier_gain; docs/design.md section 4)")


def safety_summary(tick_positions: np.ndarray, params: MissionParameters) -> dict:
    """The closest two true drones came and how far any was outside P (0: never), over every
    row of (rows, n, 2): every tick, so also between control steps."""
    closest = float(pair_distances(tick_positions).min())
    outside = float(max(0.0, -wall_distances(tick_positions, params).min()))
    return {"min_pair_distance": closest if math.isfinite(closest) else None,
            "collision_distance": params.collision_distance,
            "closer_than_collision_distance": bool(closest < params.collision_distance
                                                   - DISTANCE_TOLERANCE),
            "max_outside_drone_field": outside}


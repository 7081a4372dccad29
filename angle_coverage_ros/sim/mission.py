"""The mission without ROS: the same core, stepped in one process."""
from __future__ import annotations

import math
import signal
import sys
import time
from typing import Callable, Sequence

import numpy as np

from angle_coverage_ros.analysis.metrics import near_radius
from angle_coverage_ros.analysis.record import (FALLBACK_EXAMPLES, MissionInterrupted, MissionRecord,
                                                first_rows, snapshot_steps)
from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.control.angle_unaware import AngleUnawareController
from angle_coverage_ros.control.scripted import (LawnmowerController, MapSweepController,
                                                 RandomWalkController)
from angle_coverage_ros.core.model import importance_model
from angle_coverage_ros.core.kernels import warm_up
from angle_coverage_ros.core.parameters import MissionParameters


CONTROLLERS = ("proposed", "angle_unaware", "lawnmower", "map_sweep", "random")


def run_mission(params: MissionParameters, duration: float | None = None, dt: float | None = None,
                solver: str | None = None,
                progress: Callable[[float, float, float], None] | None = None,
                controller: str = "proposed", seed: int = 0,
                lawnmower: tuple[float | None, float | None] | None = None,
                map_sweep: tuple[float, float | None] | None = None,
                losses: Sequence[tuple[int, float]] = ()) -> tuple[MissionRecord, dict]:
    """Fly the mission and record it; returns the record and facts about the field.

    controller: "proposed" (the angle-aware controller; coverage.nominal chooses the paper's
    or one with a nominal input), "angle_unaware" (the paper's [16]: the same QP on
    ground-plane importance, control/angle_unaware.py), "lawnmower" or "random" (seeded by `seed`);
    lawnmower = (spacing [m], speed [m/s]) sets the survey's track spacing and speed cap
    (None for either: 2 sigma, the box's top speed); "map_sweep" (control/scripted.py) with
    map_sweep = (track direction [deg], spacing [m] or None). Whatever flies, the angle-aware psi is
    integrated along and J, J_near are its, so every controller is measured by the same
    objective.

    losses: (drone 1..n, mission time T) pairs: from T on (the first control step at or
    after T, the time info["losses"] records) that drone stays where it is (an
    obstacle that still photographs what is under it, as a held drone in the ROS graph);
    the angle-aware controllers leave it out of the partition, the scripted ones lose its
    track."""
    loss_times = lost_drone_times(losses, params.n)
    duration = params.duration if duration is None else duration
    dt = params.dt if dt is None else dt
    if dt != params.dt or duration != params.duration or (solver and solver != params.solver):
        params = params.replace(dt=dt, duration=duration, **({"solver": solver} if solver else {}))
    importance, info = importance_model(params)
    if controller == "proposed":
        controller = DroneController.from_parameters(params)
    elif controller == "angle_unaware":
        controller = AngleUnawareController(params)
        info = {**info, "controller": "angle_unaware"}
    elif controller == "lawnmower":
        spacing, speed = lawnmower or (None, None)
        controller = LawnmowerController(params, spacing, speed)
        info = {**info, "controller": "lawnmower",
                **({"lawnmower": [spacing, speed]} if lawnmower else {})}
    elif controller == "map_sweep":
        angle, spacing = map_sweep or (90.0, None)
        controller = MapSweepController(params, angle, spacing)
        info = {**info, "controller": "map_sweep", "map_sweep": [angle, spacing]}
    elif controller == "random":
        controller = RandomWalkController(params, seed)
        info = {**info, "controller": "random", "seed": seed}
    else:
        raise ValueError(f"controller {controller!r}: must be one of {', '.join(CONTROLLERS)}")
    steps = int(round(duration / dt))
    # a loss takes hold at the first control step at or after its time (found once, here);
    # info records that step's time
    loss_steps = np.array([math.ceil(t / dt - 1e-9) if math.isfinite(t) else math.inf
                           for t in loss_times])
    info["losses"] = [{"drone": int(i) + 1,
                       "t": float(round(loss_steps[i] * dt, 12) if loss_steps[i] <= steps
                                  else loss_times[i])}
                      for i in np.flatnonzero(np.isfinite(loss_times))]
    n = params.n
    pos = params.initial_positions_array()
    rec = MissionRecord(np.arange(steps + 1) * dt, np.zeros(steps + 1), np.zeros(steps + 1),
                        np.zeros((steps + 1, n, 2)), np.zeros((steps + 1, n, 2)), np.zeros(steps + 1))
    warm_up(exact=params.model == "exact")   # load (or compile) the kernels before the clock runs
    rows = [0]                          # rows of rec complete so far
    try:
        _fly(params, controller, importance, info, rec, pos, loss_steps, progress, rows)
    except KeyboardInterrupt as e:      # keep the rows complete, if a step was flown
        raise MissionInterrupted(getattr(e, "signum", signal.SIGINT),
                                 first_rows(rec, rows[0]) if rows[0] > 1 else None, info) from None
    return rec, info


def _fly(params, controller, importance, info, rec, pos, loss_steps, progress, rows) -> None:
    dt, steps = params.dt, len(rec.t) - 1
    near = near_radius(params.sigma)
    snaps = snapshot_steps(steps * dt, dt)
    for k in range(steps + 1):
        rec.J[k] = importance.objective()
        rec.J_near[k] = importance.objective_near(pos[0], near)
        rec.positions[k] = pos
        if k in snaps:
            rec.psi_snapshots[float(rec.t[k])] = importance.per_square()
        t0 = time.perf_counter()
        step = dt if k < steps else 0.0
        lost = loss_steps <= k
        covering = ~lost if lost.any() else None
        results = controller.step(importance, pos, step, covering)
        u = np.array([r.u for r in results])
        u[lost] = 0.0
        rec.step_seconds[k] = time.perf_counter() - t0
        rec.commands[k] = u
        for i, r in enumerate(results):
            if r.fallback:
                rec.fallbacks += 1
                if len(rec.fallback_reasons) < FALLBACK_EXAMPLES:
                    rec.fallback_reasons.append(f"t={rec.t[k]:.3f} drone {i + 1}: {r.reason}")
        if progress is not None:
            progress(rec.t[k], steps * dt, rec.J[k] / info["J0"] if info["J0"] else 0.0)
        pos = pos + dt * u
        rows[0] = k + 1


def lost_drone_times(losses: Sequence[tuple[int, float]], n: int) -> np.ndarray:
    """Mission time each drone is lost at (inf: never), from (drone 1..n, T) pairs."""
    times = np.full(n, np.inf)
    for drone, t in losses:
        if isinstance(drone, bool) or not isinstance(drone, (int, np.integer)) or not 1 <= drone <= n:
            raise ValueError(f"lost drone {drone!r}: must be an integer in 1..{n}")
        if not (isinstance(t, (int, float)) and math.isfinite(t) and t >= 0):
            raise ValueError(f"loss time {t!r} of drone {drone}: must be a finite time >= 0 s")
        times[drone - 1] = min(times[drone - 1], float(t))
    return times


class ProgressLine:
    """A progress line on stderr, at most every `every` seconds of wall time and at the end."""

    def __init__(self, label: str, every: float = 1.0, stream=sys.stderr, quantity: str = "J/J0"):
        self.label, self.every, self.stream, self.quantity = label, every, stream, quantity
        self._last = -math.inf
        self._start = time.perf_counter()

    def __call__(self, t: float, duration: float, value: float) -> None:
        self.write_if_due(t, duration, value, lambda text: (self.stream.write(text + "\n"),
                                                            self.stream.flush()))

    def write_if_due(self, t: float, duration: float, value: float, say) -> None:
        """say(line) if `every` s have passed since the last one, or at the end."""
        now = time.perf_counter()
        done = t >= duration - 1e-9
        if not done and now - self._last < self.every:
            return
        self._last = now
        say(f"[{self.label}] t = {t:6.1f} / {duration:g} s  {self.quantity} = {value:.4f}  "
            f"wall {now - self._start:5.1f} s")

"""The mission without ROS: the same core, stepped in one process."""
from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..core.baselines import LawnmowerController, RandomWalkController, angle_unaware_controller
from ..core.controller import DroneController
from ..core.importance import importance_model
from ..core.kernels import warm_up
from ..core.parameters import MissionParameters


@dataclass
class MissionRecord:
    """One row per control step k (t = k dt), the command being the one applied over [t, t+dt)."""

    t: np.ndarray
    J: np.ndarray
    J_near: np.ndarray
    positions: np.ndarray      # (steps, n, 2)
    commands: np.ndarray       # (steps, n, 2)
    step_seconds: np.ndarray   # wall time of controller + importance update per step
    fallbacks: int = 0
    fallback_reasons: list[str] = field(default_factory=list)
    psi_snapshots: dict[float, np.ndarray] = field(default_factory=dict)   # t -> psi(t)
    J_phi: np.ndarray | None = None   # the exact objective along the same positions


def snapshot_steps(duration: float, dt: float, count: int = 5) -> set[int]:
    """The steps of Fig. 2's snapshots: t = 0, duration / 4, ..., duration."""
    steps = int(round(duration / dt))
    return {int(round(k * steps / (count - 1))) for k in range(count)}


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """Minimum distance between any two drones at each row of (steps, n, 2); inf if n < 2."""
    n = positions.shape[1]
    if n < 2:
        return np.full(len(positions), np.inf)
    iu = np.triu_indices(n, 1)
    d = positions[:, :, None, :] - positions[:, None, :, :]
    return np.sqrt((d ** 2).sum(-1))[:, iu[0], iu[1]].min(axis=1)


CONTROLLERS = ("proposed", "angle_unaware", "lawnmower", "random")


def wall_distances(positions: np.ndarray, params: MissionParameters) -> np.ndarray:
    """Each drone's distance to the nearest wall of P at each row; negative outside P."""
    (x0, x1), (y0, y1) = params.field_x_range, params.field_y_range
    x, y = positions[..., 0], positions[..., 1]
    return np.minimum.reduce([x - x0, x1 - x, y - y0, y1 - y])


def run_mission(params: MissionParameters, duration: float | None = None, dt: float | None = None,
                solver: str | None = None,
                progress: Callable[[float, float, float], None] | None = None,
                controller: str = "proposed", seed: int = 0,
                lawnmower: tuple[float | None, float | None] | None = None,
                losses: Sequence[tuple[int, float]] = ()) -> tuple[MissionRecord, dict]:
    """Fly the mission and record it; returns the record and facts about the field.

    controller: "proposed" (the angle-aware controller; coverage.nominal chooses the paper's
    or one with a nominal input), "angle_unaware" (the paper's [16]: the same QP on
    ground-plane importance, core/baselines.py), "lawnmower" or "random" (seeded by `seed`);
    lawnmower = (spacing [m], speed [m/s]) sets the survey's track spacing and speed cap
    (None for either: 2 sigma, the box's top speed). Whatever flies, the angle-aware psi is
    integrated along and J, J_near are its, so every controller is measured by the same
    objective.

    losses: (drone 1..n, mission time T) pairs: from T on that drone stays where it is (an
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
        controls_on, controller = angle_unaware_controller(params)
        info = {**info, "controller": "angle_unaware"}
    elif controller == "lawnmower":
        spacing, speed = lawnmower or (None, None)
        controller = LawnmowerController(params, spacing, speed)
        info = {**info, "controller": "lawnmower",
                **({"lawnmower": [spacing, speed]} if lawnmower else {})}
    elif controller == "random":
        controller = RandomWalkController(params, seed)
        info = {**info, "controller": "random", "seed": seed}
    else:
        raise ValueError(f"controller {controller!r}: must be one of {', '.join(CONTROLLERS)}")
    if info.get("controller") != "angle_unaware":
        controls_on = importance          # the importance the controller reads
    info["losses"] = [{"drone": int(i) + 1, "t": float(loss_times[i])}
                      for i in np.flatnonzero(np.isfinite(loss_times))]
    steps = int(round(duration / dt))
    n = params.n
    pos = params.initial_positions_array()
    rec = MissionRecord(np.arange(steps + 1) * dt, np.zeros(steps + 1), np.zeros(steps + 1),
                        np.zeros((steps + 1, n, 2)), np.zeros((steps + 1, n, 2)), np.zeros(steps + 1))
    near = 2.0 * params.sigma
    snaps = snapshot_steps(duration, dt)
    warm_up(exact=params.model == "exact")   # load (or compile) the kernels before the clock runs
    for k in range(steps + 1):
        rec.J[k] = importance.objective()
        rec.J_near[k] = importance.objective_near(pos[0], near)
        rec.positions[k] = pos
        if k in snaps:
            rec.psi_snapshots[float(rec.t[k])] = importance.per_square()
        t0 = time.perf_counter()
        step = dt if k < steps else 0.0
        lost = loss_times <= rec.t[k] + 1e-9 * dt
        covering = ~lost if lost.any() else None
        if controls_on is importance and isinstance(controller, DroneController):
            results = controller.team_commands(importance, pos, step, covering)   # decays it too
        else:
            if isinstance(controller, DroneController):
                results = controller.team_commands(controls_on, pos, 0.0, covering)
            else:
                results = controller.team_commands(controls_on, pos)
            if step:
                importance.decay(pos, dt)
                if controls_on is not importance:
                    controls_on.decay(pos, dt)
        u = np.array([r.u for r in results])
        u[lost] = 0.0
        rec.step_seconds[k] = time.perf_counter() - t0
        rec.commands[k] = u
        for i, r in enumerate(results):
            if r.fallback:
                rec.fallbacks += 1
                if len(rec.fallback_reasons) < 20:
                    rec.fallback_reasons.append(f"t={rec.t[k]:.3f} drone {i + 1}: {r.reason}")
        if progress is not None:
            progress(rec.t[k], duration, rec.J[k] / info["J0"] if info["J0"] else 0.0)
        pos = pos + dt * u
    return rec, info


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


def summarise(rec: MissionRecord, info: dict, params: MissionParameters, duration: float, dt: float,
              solver: str) -> dict:
    speed1 = np.linalg.norm(rec.commands[:, 0], axis=1)
    corr = _pearson(speed1, rec.J_near)
    steps = rec.step_seconds[:-1] if len(rec.step_seconds) > 1 else rec.step_seconds
    return {
        "m": info["m"], "l": info["l"], "A": info["A"], "J0": info["J0"],
        "cells_outside": info["cells_outside"],
        "J_final": float(rec.J[-1]), "J_final_over_J0": float(rec.J[-1] / info["J0"]) if info["J0"] else None,
        "duration": duration, "dt": dt, "n": params.n, "steps": len(rec.t) - 1,
        "min_pair_distance": _finite_or_none(pair_distances(rec.positions).min()),
        "min_wall_distance": float(wall_distances(rec.positions, params).min()),
        "corr_u1_Jnear": corr,
        "mean_step_ms": float(steps.mean() * 1e3),
        "solver": solver, "collision_mode": params.collision_mode, "model": params.model,
        "controller": info.get("controller", "proposed"),
        "nominal": params.nominal if info.get("controller", "proposed") == "proposed" else None,
        **({"seed": info["seed"]} if "seed" in info else {}),
        "t_J_0.1": first_time(rec.t, rec.J <= 0.1 * info["J0"]),
        "t_J_0.05": first_time(rec.t, rec.J <= 0.05 * info["J0"]),
        "distance_flown": np.linalg.norm(np.diff(rec.positions, axis=0), axis=-1).sum(0).tolist(),
        "qp_fallbacks": rec.fallbacks,
        "losses": info.get("losses", []),
        "restarts": 0,                      # offline: no process can die
        "qp_fallback_examples": rec.fallback_reasons,
    }


def first_time(t: np.ndarray, reached: np.ndarray):
    """The first t where `reached` holds, or None."""
    idx = np.flatnonzero(reached)
    return float(t[idx[0]]) if len(idx) else None


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


def _pearson(a: np.ndarray, b: np.ndarray):
    if len(a) < 2 or np.std(a) == 0 or np.std(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def write_outputs(out: Path, rec: MissionRecord, summary: dict) -> None:
    """DIR/summary.json and DIR/timeseries.csv (t, J, J_near, u1_norm, [J_phi,] x1, y1, ux1,
    uy1, ...)."""
    out.mkdir(parents=True, exist_ok=True)
    n = rec.positions.shape[1]
    header = ["t", "J", "J_near", "u1_norm"] + ([] if rec.J_phi is None else ["J_phi"])
    for i in range(1, n + 1):
        header += [f"x{i}", f"y{i}", f"ux{i}", f"uy{i}"]
    cols = [rec.t, rec.J, rec.J_near, np.linalg.norm(rec.commands[:, 0], axis=1)]
    cols += [] if rec.J_phi is None else [rec.J_phi]
    for i in range(n):
        cols += [rec.positions[:, i, 0], rec.positions[:, i, 1], rec.commands[:, i, 0],
                 rec.commands[:, i, 1]]
    table = np.column_stack(cols)
    tmp = out / "timeseries.csv.tmp"
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([repr(float(v)) for v in row] for row in table)
    tmp.replace(out / "timeseries.csv")
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(out / "summary.json")


class ProgressLine:
    """A progress line on stderr, at most every `every` seconds of wall time and at the end."""

    def __init__(self, label: str, every: float = 1.0, stream=sys.stderr):
        self.label, self.every, self.stream = label, every, stream
        self._last = -math.inf
        self._start = time.perf_counter()

    def __call__(self, t: float, duration: float, j_rel: float) -> None:
        now = time.perf_counter()
        done = t >= duration - 1e-9
        if not done and now - self._last < self.every:
            return
        self._last = now
        self.stream.write(f"[{self.label}] t = {t:6.1f} / {duration:g} s  J/J0 = {j_rel:.4f}  "
                          f"wall {now - self._start:5.1f} s\n")
        self.stream.flush()

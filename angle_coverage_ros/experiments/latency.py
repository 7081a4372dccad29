"""What the collision guarantee needs when poses are late and noisy: the closest two true
drones come, against pose latency and noise, flown offline through the emulated drones of the
free-running graph (sim/free_running.py), with the paper's barrier and with the barrier
settings of docs/design.md section 4 (core/qp.py: delayed_barrier_gain, noise_margins).
"""
from __future__ import annotations

import dataclasses
import statistics
from typing import Callable

from angle_coverage_ros.analysis.metrics import pair_distances
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.core.qp import delayed_barrier_gain, noise_margins
from angle_coverage_ros.sim.emulator import EmulatorSettings, pose_age
from angle_coverage_ros.sim.free_running import fly_free_running, safety_summary
from angle_coverage_ros.sim.mission import run_mission

# what real drones do (docs/design.md section 4): the goal's 50 ms, 5 mm and 5 % drops, with
# a 0.1 s velocity lag and 50 Hz motion capture
REALISTIC = EmulatorSettings(time_constant=0.1, latency=0.05, noise=0.005, drop=0.05)
REALISTIC_POSE_PERIOD = 0.02
INPUT_TIMEOUT = 0.5

LATENCIES = (0.0, 0.025, 0.05, 0.1, 0.15, 0.2)
NOISES = (0.0, 0.005, 0.02)

# ten drones in the paper's 3 m field, 0.6 m apart in two rows (d_ca = 0.5 m)
CROWDED_POSITIONS = [x for i in range(5) for x in ((i - 2) * 0.6, -0.3)] + \
                    [x for i in range(5) for x in ((i - 2) * 0.6, 0.3)]


def crowded(params: MissionParameters) -> MissionParameters:
    return params.replace(initial_positions=CROWDED_POSITIONS)


def derived_barrier(params: MissionParameters, s: EmulatorSettings,
                    pose_period: float) -> MissionParameters:
    """params with the barrier of docs/design.md section 4 for these drones: barrier_gain no
    higher than the delay allows (nor than params'), the noise margins on d_ca and the walls."""
    gain = min(params.barrier_gain, delayed_barrier_gain(params.dt, pose_age(s, pose_period)))
    collision, fence = noise_margins(s.noise)
    return params.replace(barrier_gain=gain, collision_margin=collision,
                          geofence_margin=max(params.geofence_margin, fence))


def paper_barrier(params: MissionParameters) -> MissionParameters:
    return params.replace(barrier_gain=MissionParameters().barrier_gain, collision_margin=0.0)


def sweep_points() -> list[tuple[float, float]]:
    """(latency, noise): every latency at 5 mm, every noise at 50 ms."""
    points = [(lat, REALISTIC.noise) for lat in LATENCIES]
    return points + [(REALISTIC.latency, nz) for nz in NOISES if nz != REALISTIC.noise]


def sweep(cases: dict[str, MissionParameters], seeds: int = 3,
          progress: Callable[[str], None] | None = None) -> list[dict]:
    """One row per case, (latency, noise) and barrier ("paper" or "derived"): over `seeds`
    emulator seeds, the smallest true pair distance, the largest excursion out of P, the
    median of the mean J / J0, fallbacks and stale-pose zero commands; plus a "lock_step" row
    per case (no emulator: the offline simulator, which equals lock-step ROS)."""
    rows = []
    for name, base in cases.items():
        rec, info = run_mission(base)
        rows.append({"case": name, "barrier": "lock_step", "latency": 0.0, "noise": 0.0,
                     "barrier_gain": base.barrier_gain, "collision_margin": base.collision_margin,
                     "min_pair_distance": float(pair_distances(rec.positions).min()),
                     "max_outside_drone_field": 0.0,
                     "J_mean_over_J0": float(rec.J.mean() / info["J0"]), "fallbacks": rec.fallbacks,
                     "zero_commands": 0, "collision_distance": base.collision_distance})
        for latency, noise in sweep_points():
            s0 = dataclasses.replace(REALISTIC, latency=latency, noise=noise)
            for label in ("paper", "derived"):
                p = (paper_barrier(base) if label == "paper"
                     else derived_barrier(base, s0, REALISTIC_POSE_PERIOD))
                runs = []
                for seed in range(seeds):
                    fr, info = fly_free_running(p, dataclasses.replace(s0, seed=seed),
                                                REALISTIC_POSE_PERIOD, INPUT_TIMEOUT)
                    runs.append((safety_summary(fr.tick_positions, p),
                                 float(fr.truth.J.mean() / info["J0"]), fr.truth.fallbacks,
                                 fr.zero_commands))
                rows.append({"case": name, "barrier": label, "latency": latency, "noise": noise,
                             "barrier_gain": p.barrier_gain,
                             "collision_margin": p.collision_margin,
                             "collision_distance": p.collision_distance,
                             "min_pair_distance": min(r[0]["min_pair_distance"] for r in runs),
                             "max_outside_drone_field": max(r[0]["max_outside_drone_field"]
                                                            for r in runs),
                             "J_mean_over_J0": statistics.median(r[1] for r in runs),
                             "fallbacks": sum(r[2] for r in runs),
                             "zero_commands": sum(r[3] for r in runs)})
                if progress:
                    r = rows[-1]
                    progress(f"{name:8s} latency {latency * 1e3:5.0f} ms noise {noise * 1e3:4.1f} mm "
                             f"{label:8s} min distance {r['min_pair_distance']:.4f} m  mean J/J0 "
                             f"{r['J_mean_over_J0']:.3f}")
    return rows


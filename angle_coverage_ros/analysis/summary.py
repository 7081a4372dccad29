"""summary.json: one schema, built by one function for every driver."""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.analysis.metrics import (distance_flown, finite_or_none, pair_distances,
                                                 pearson, speed, time_to_fraction,
                                                 wall_distances)
from angle_coverage_ros.analysis.evaluation import trajectory_summary
from angle_coverage_ros.analysis.record import MissionRecord, write_outputs
from angle_coverage_ros.core.parameters import MissionParameters


def build_summary(rec: MissionRecord, info: dict, params: MissionParameters, *,
                  evaluation: str | None = "auto", driver: dict | None = None,
                  progress=None) -> dict:
    """The facts of one flown mission. info: the importance model's facts (m, l, A, J0,
    cells_outside, controller, seed, losses); evaluation: also C(t) and J_phi(t) along
    rec.positions (kept as rec.J_phi), from every cell or a sample (analysis/evaluation.py:
    auto, exact, sampled; None: neither); driver: what only the
    driver knows (the ROS graph: restarts, held rounds, wall time), added last; progress:
    passed to the exact pass of the evaluation."""
    J0 = info["J0"]
    steps = rec.step_seconds[:-1] if len(rec.step_seconds) > 1 else rec.step_seconds
    controller = info.get("controller", "proposed")
    out = {
        "m": info["m"], "l": info["l"], "A": info["A"], "J0": J0,
        "cells_outside": info["cells_outside"],
        "J_final": float(rec.J[-1]), "J_final_over_J0": float(rec.J[-1] / J0) if J0 else None,
        # the whole run's worth, steadier than J at the end of a chaotic one
        "J_mean_over_J0": float(np.mean(rec.J) / J0) if J0 else None,
        "duration": params.duration, "dt": params.dt, "n": params.n, "steps": len(rec.t) - 1,
        "min_pair_distance": finite_or_none(pair_distances(rec.positions).min()),
        "min_wall_distance": float(wall_distances(rec.positions, params).min()),
        "corr_u1_Jnear": pearson(speed(rec.commands[:, 0]), rec.J_near),
        # a ROS round whose wall time is unknown (its /clock never arrived) is NaN
        "mean_step_ms": (float(np.nanmean(steps) * 1e3) if np.isfinite(steps).any()
                         else None),
        "solver": params.solver, "collision_mode": params.collision_mode, "model": params.model,
        "controller": controller,
        "nominal": params.nominal if controller == "proposed" else None,
        **({"seed": info["seed"]} if "seed" in info else {}),
        "t_J_0.1": time_to_fraction(rec.t, rec.J, J0, 0.1),
        "t_J_0.05": time_to_fraction(rec.t, rec.J, J0, 0.05),
        "t_J_0.02": time_to_fraction(rec.t, rec.J, J0, 0.02),
        "distance_flown": distance_flown(rec.positions).tolist(),
        "qp_fallbacks": rec.fallbacks,
        "qp_fallback_examples": rec.fallback_reasons,
        "losses": info.get("losses", []),
        "restarts": 0,
    }
    if evaluation is not None:
        out.update(trajectory_summary(params, rec, J0, evaluation, progress))
    out.update(driver or {})
    return out


def write_without_evaluation(out, rec: MissionRecord, info: dict, params: MissionParameters,
                             driver: dict) -> None:
    """summary.json and timeseries.csv of a record without C and J_phi (an interrupted run's:
    driver says when)."""
    rec.J_phi = None
    write_outputs(out, rec, build_summary(rec, info, params, evaluation=None, driver=driver))

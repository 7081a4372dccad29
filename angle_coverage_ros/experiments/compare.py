"""Every controller on the same case, offline: the comparison behind the table of
docs/benchmarks.md and report.md's baseline table."""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.analysis.angle_maps import angle_maps, fig4_points
from angle_coverage_ros.analysis.sampled import bound_summary, exposure_bound
from angle_coverage_ros.analysis.summary import build_summary
from angle_coverage_ros.analysis.frames import psi_frames
from angle_coverage_ros.core.parameters import SPECS, MissionParameters, load_parameters
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.report import comparison_table, write_report
from angle_coverage_ros.sim.mission import run_mission

def columns(params: MissionParameters) -> tuple[str, ...]:
    """The comparison's columns: phi over the angle cells of each of the case's Fig. 4 points
    (analysis/angle_maps.fig4_points) among them."""
    return ("J/J0", "t_J0.1", "t_J.05", "C_end", "t_C.9", "t_C.95",
            *(phi_column(p) for p in fig4_points(params)), "flown [m]", "d_min [m]")


def phi_column(point) -> str:
    return f"phi({point[0]:g},{point[1]:g},{point[2]:g})"


# the short table every report carries: no angle maps, C of the runs beside from a sample
BESIDE_COLUMNS = ("J/J0", "t_J.05", "C_end", "t_C.95", "flown [m]", "d_min [m]")


def controller_row(params: MissionParameters, controller: str, seed: int = 0, rec=None,
                   summary: dict | None = None, losses=(), evaluation: str = "auto",
                   angles: bool = True) -> dict:
    """One row of the comparison: a mission flown here (losing the drones of `losses`,
    run_mission's; C by `evaluation`, analysis/evaluation.py's), or `rec` with its
    summary.json; angles: also phi over each Fig. 4 point's angle cells (else NaN)."""
    if rec is None:
        rec, info = run_mission(params, controller=controller, seed=seed, losses=losses)
        summary = build_summary(rec, info, params, evaluation=evaluation)
    if angles:
        maps = angle_maps({"x": rec}, params)
        points, phi = maps.points, maps.mean["x"]
    else:
        points = fig4_points(params)
        phi = [np.nan] * len(points)
    return {"J/J0": summary["J_final_over_J0"],
            "t_J0.1": summary["t_J_0.1"], "t_J.05": summary["t_J_0.05"],
            "C_end": summary["C_final"], "t_C.9": summary["t_C_0.9"],
            "t_C.95": summary["t_C_0.95"],
            **{phi_column(p): v for p, v in zip(points, phi)},
            "flown [m]": float(np.mean(summary["distance_flown"])),
            "d_min [m]": summary["min_pair_distance"]}


def _mean(rows: list[dict]) -> dict:
    out = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        if key == "d_min [m]":          # None: one drone
            out[key] = min((v for v in vals if v is not None), default=None)
        else:
            out[key] = None if any(v is None for v in vals) else float(np.mean(vals))
    return out


def controller_diff(base: MissionParameters, other: MissionParameters) -> dict:
    """{attribute: other's value} for the controller's parameters (coverage.* and
    control.solver) where other differs."""
    return {s.attr: getattr(other, s.attr) for s in SPECS
            if (s.key.startswith("coverage.") or s.key == "control.solver")
            and getattr(other, s.attr) != getattr(base, s.attr)}


def fast_variant(params: MissionParameters) -> MissionParameters:
    """params flown by the fast controller: the controller's values in which the shipped
    config/fast.yaml differs from config/paper.yaml (the same case otherwise)."""
    paper = default_config()
    return params.replace(**controller_diff(load_parameters(paper),
                                          load_parameters(paper.parent / "fast.yaml")))


def paper_variant(params: MissionParameters) -> MissionParameters:
    """params flown by the paper's controller: config/paper.yaml's controller values (nominal
    none, the paper's epsilon and solver, ...) on the same case, in the same model."""
    diff = controller_diff(params, load_parameters(default_config()))
    diff.pop("model", None)
    return params.replace(**diff)


def proposed_label(params: MissionParameters) -> str:
    return "paper's (7)/(8)" if params.nominal == "none" else f"fast (nominal {params.nominal})"


def compare(params: MissionParameters, seeds: int = 5, proposed=None,
            summary: dict | None = None, losses=()) -> dict[str, dict]:
    """{controller: row}; `proposed` may be the record of a run already flown (the ROS run,
    or the simulator's) with its summary.json; every controller loses the drones of `losses`
    (run_mission's) as that run did.
    Beside this run's angle-aware controller flies the other one: the fast controller
    beside the paper's, or the paper's beside a nominal input."""
    this = proposed_label(params)
    rows = {f"{this}: this run": controller_row(params, "proposed", rec=proposed,
                                                summary=summary)}
    other = fast_variant(params) if params.nominal == "none" else paper_variant(params)
    rows[proposed_label(other)] = controller_row(other, "proposed", losses=losses)
    # the angle-unaware controller is the paper's QP on ground-plane importance: paper's values
    rows["angle_unaware"] = controller_row(paper_variant(params), "angle_unaware", losses=losses)
    rows["lawnmower"] = controller_row(params, "lawnmower", losses=losses)
    seeds_said = f"{seeds} seed" + ("s" if seeds > 1 else "")
    rows[f"random (mean of {seeds_said})"] = _mean([controller_row(params, "random", s,
                                                                    losses=losses)
                                                     for s in range(seeds)])
    return rows


def beside(params: MissionParameters, rec, summary: dict, losses=()) -> dict[str, dict]:
    """{controller: row} of a run and, flown offline from its start, the other angle-aware
    controller and the lawnmower (C from a sample of cells: a second or two each)."""
    this = proposed_label(params)
    other = fast_variant(params) if params.nominal == "none" else paper_variant(params)
    return {f"{this}: this run": controller_row(params, "proposed", rec=rec, summary=summary,
                                                angles=False),
            proposed_label(other): controller_row(other, "proposed", losses=losses,
                                                  evaluation="sampled", angles=False),
            "lawnmower": controller_row(params, "lawnmower", losses=losses,
                                        evaluation="sampled", angles=False)}


def mission_report(out, rec, summary: dict, params: MissionParameters, grid,
                   angle_unaware: bool = True, baselines: bool = False) -> None:
    """report.md and the figures of a flown mission (report.write_report), with what they set
    it beside: Fig. 4 against the angle-unaware controller flown offline on the same case
    (well under a second), the exposure bound, the other angle-aware controller and the
    lawnmower from the same start (a few seconds; angle_unaware False: a scripted run, set
    beside nothing), and with `baselines` every other controller flown offline (about a
    minute on two cores) instead. The drones the run lost (summary.json's losses) are lost
    by every controller set beside it, at the same times."""
    losses = [(int(d["drone"]), float(d["t"])) for d in summary.get("losses", [])]
    maps, table, short = None, None, None
    if angle_unaware:
        other, _ = run_mission(paper_variant(params), controller="angle_unaware", losses=losses)
        maps = angle_maps({"proposed": rec, "angle-unaware": other}, params)
    if baselines:
        table = comparison_table(compare(params, proposed=rec, summary=summary, losses=losses),
                                 columns(params))
    elif angle_unaware:
        short = comparison_table(beside(params, rec, summary, losses), BESIDE_COLUMNS)
    write_report(out, rec, summary, params, grid, maps, table, bound_summary(exposure_bound(params), summary),
                 psi_frames(rec, params), beside=short)

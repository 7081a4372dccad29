"""Every controller on the same case, offline: the comparison behind the table of
docs/benchmarks.md and report.md's baseline table."""
from __future__ import annotations

import numpy as np

from ..core.angle_coverage import trajectory_summary
from ..core.parameters import MissionParameters
from .mission import pair_distances, run_mission, summarise

COLUMNS = ("J/J0", "t_J0.1", "t_J.05", "C_end", "t_C.9", "t_C.95", "phi(-0.5,-0.2,0)",
           "phi(0,0,0)", "phi(0.7,0.7,0)", "flown [m]", "d_min [m]")


def controller_row(params: MissionParameters, controller: str, seed: int = 0, rec=None) -> dict:
    from ..report import angle_maps
    if rec is None:
        rec, info = run_mission(params, controller=controller, seed=seed)
    else:
        info = {"J0": rec.J[0]}
    s = {"J_final_over_J0": rec.J[-1] / info["J0"]}
    s.update(trajectory_summary(params, rec, info["J0"]))
    t01 = np.flatnonzero(rec.J <= 0.1 * info["J0"])
    t005 = np.flatnonzero(rec.J <= 0.05 * info["J0"])
    phi = [float(m.mean()) for m in angle_maps({"x": rec}, params)["x"]]
    flown = np.linalg.norm(np.diff(rec.positions, axis=0), axis=-1).sum(0)
    return {"J/J0": s["J_final_over_J0"],
            "t_J0.1": float(rec.t[t01[0]]) if len(t01) else None,
            "t_J.05": float(rec.t[t005[0]]) if len(t005) else None,
            "C_end": s["C_final"], "t_C.9": s["t_C_0.9"], "t_C.95": s["t_C_0.95"],
            "phi(-0.5,-0.2,0)": phi[0], "phi(0,0,0)": phi[1], "phi(0.7,0.7,0)": phi[2],
            "flown [m]": float(flown.mean()), "d_min [m]": float(pair_distances(rec.positions).min())}


def _mean(rows: list[dict]) -> dict:
    out = {}
    for key in COLUMNS:
        vals = [r[key] for r in rows]
        if key == "d_min [m]":
            out[key] = min(vals)
        else:
            out[key] = None if any(v is None for v in vals) else float(np.mean(vals))
    return out


def coverage_diff(base: MissionParameters, other: MissionParameters) -> dict:
    """{attribute: other's value} for the coverage.* parameters where other differs."""
    from ..core.parameters import SPECS
    return {s.attr: getattr(other, s.attr) for s in SPECS
            if s.key.startswith("coverage.") and getattr(other, s.attr) != getattr(base, s.attr)}


def fast_variant(params: MissionParameters) -> MissionParameters:
    """params flown by the fast controller: the coverage.* values in which the shipped
    config/fast.yaml differs from config/paper.yaml (the same case otherwise)."""
    from ..core.parameters import load_parameters
    from ..paths import default_config
    paper = default_config()
    return params.replace(**coverage_diff(load_parameters(paper),
                                          load_parameters(paper.parent / "fast.yaml")))


def proposed_label(params: MissionParameters) -> str:
    return "paper's (7)/(8)" if params.nominal == "none" else f"fast (nominal {params.nominal})"


def compare(params: MissionParameters, seeds: int = 5, proposed=None) -> dict[str, dict]:
    """{controller: row}; `proposed` may be the record of a run already flown (the ROS run).
    Beside this run's angle-aware controller flies the other one: the fast controller
    beside the paper's, or the paper's beside a nominal input."""
    this = proposed_label(params)
    rows = {f"{this}: this run": controller_row(params, "proposed", rec=proposed)}
    other = fast_variant(params) if params.nominal == "none" else params.replace(nominal="none")
    rows[proposed_label(other)] = controller_row(other, "proposed")
    for name in ("angle_unaware", "lawnmower"):
        rows[name] = controller_row(params, name)
    rows[f"random (mean of {seeds} seeds)"] = _mean([controller_row(params, "random", s)
                                                     for s in range(seeds)])
    return rows


def _cell(v, key) -> str:
    if v is None:
        return "-"
    return f"{v:.1f}" if key.startswith("t_") or key.startswith("flown") else f"{v:.4f}"


def markdown_table(rows: dict[str, dict]) -> str:
    head = "| controller | " + " | ".join(COLUMNS) + " |"
    sep = "|---" * (len(COLUMNS) + 1) + "|"
    body = ["| " + name + " | " + " | ".join(_cell(r[k], k) for k in COLUMNS) + " |"
            for name, r in rows.items()]
    return "\n".join([head, sep, *body])

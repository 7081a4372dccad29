"""After a mission: C(t) and J_phi(t) along the flown trajectory, from every cell when that is
cheap (analysis/photographed.py) and from a seeded sample with a 95 % interval when it is
not (analysis/sampled.py), so that evaluation stays bounded in time and memory whatever the
field's size.

auto takes every cell when phi fits in EXACT_MEMORY and the pass is at most
EXACT_CELL_STEPS cell-steps (m (steps + 1)); the paper's 40 s mission, 6.0e9, stays exact.
"""
from __future__ import annotations

import numpy as np

from angle_coverage_ros.analysis.photographed import coverage_summary, exact_along
from angle_coverage_ros.analysis.sampled import sampled_exact_along
from angle_coverage_ros.core.field import VirtualField
from angle_coverage_ros.core.parameters import MissionParameters, load_importance_map

EVALUATIONS = ("auto", "exact", "sampled")
EXACT_CELL_STEPS = 6.1e9       # about 45 s on this 2-core machine
EXACT_MEMORY = 1 << 30         # bytes of phi (8 per cell)
SAMPLE_SIZE = 100_000          # cells: C to within about +-0.002 (95 %)
SAMPLE_SEED = 0


def evaluation_for(params: MissionParameters, rows: int, requested: str = "auto") -> str:
    """'exact' or 'sampled' for `rows` rows of positions."""
    if requested not in EVALUATIONS:
        raise ValueError(f"evaluation {requested!r}: must be one of {', '.join(EVALUATIONS)}")
    if requested != "auto":
        return requested
    m = VirtualField.from_parameters(params).m
    return "exact" if 8 * m <= EXACT_MEMORY and m * rows <= EXACT_CELL_STEPS else "sampled"


def evaluation_said(params: MissionParameters, rows: int, requested: str, m: int) -> str:
    """What the command lines say before the pass after a mission."""
    if evaluation_for(params, rows, requested) == "exact":
        return f"C(t) and J_phi(t) along the flown trajectory, on all {m} cells"
    return (f"C(t) and J_phi(t) along the flown trajectory, from {SAMPLE_SIZE} of the {m} cells "
            "(95 % intervals in summary.json)")


def compression_error(rec, J0: float = 1.0) -> np.ndarray:
    """(J(t) - J_phi(t)) / J0: what the record's own objective (psi's, for the compressed
    model) misses of the exact one along the same trajectory (rec.J_phi)."""
    return (np.asarray(rec.J) - rec.J_phi) / J0


def trajectory_summary(params: MissionParameters, rec, J0: float,
                       evaluation: str = "auto", progress=None) -> dict:
    """C(t) and J_phi(t) along rec.positions (kept as rec.J_phi) and what they say: C_final,
    t_C_0.9, t_C_0.95, J_phi_final and max_abs_J_error = max |J(t) - J_phi(t)|, J being the
    record's own (psi's, for the compressed model), also over J0; `evaluation` and, sampled,
    the sample and the 95 % half-widths of C_final and J_phi_final. progress(t, end, C):
    called along the exact pass (tens of seconds for the paper's field)."""
    how = evaluation_for(params, len(rec.positions), evaluation)
    extra: dict = {"evaluation": how}
    if how == "exact":
        J_phi, C = exact_along(params, rec.positions, progress)
    else:
        s = sampled_exact_along(params, rec.positions, SAMPLE_SIZE, SAMPLE_SEED,
                                load_importance_map(params))
        J_phi, C = s.J_phi, s.C
        extra.update({"evaluation_sample_size": s.sample_size, "evaluation_seed": s.seed,
                      "C_final_half_width": float(s.C_half_width[-1]),
                      "J_phi_final_half_width": float(s.J_phi_half_width[-1])})
    rec.J_phi = J_phi
    err = np.abs(compression_error(rec))
    worst = float(np.nanmax(err)) if np.isfinite(err).any() else None
    return {**coverage_summary(rec.t, C), "J_phi_final": float(J_phi[-1]),
            "max_abs_J_error": worst,
            "max_abs_J_error_over_J0": worst / J0 if worst is not None and J0 else None,
            **extra}

"""One control step of the paper's case: the product against a straightforward implementation,
and the fast controller's step (config/fast.yaml, the nominal input) beside the paper's.

    python benchmarks/bench_step.py          (or: make bench)

A step is the partition + xi + QP for every drone plus the importance update. The
straightforward step is numpy over the whole grid with CVXOPT through qpsolvers, as the
paper describes its implementation (analysis/reference.py). Both are measured in this run on
the same psi and positions, taken from the paper's mission at t = 10 s. Also timed: each QP
back end on the same problems, and the compression (6) of the paper's 1.5e7 cells.
"""
from __future__ import annotations

import dataclasses
import statistics
import time

import numpy as np

from angle_coverage_ros.experiments.arguments import OneLineParser, seconds, summary_of
from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.coverage import coverage_terms
from angle_coverage_ros.core.field import SquareGrid, VirtualField, compress_importance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import SOLVERS
from angle_coverage_ros.analysis.reference import reference_step
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import run_mission


def paired(fns, reps: int, rounds: int = 15) -> list[float]:
    """For each of fns, the median over rounds of the mean seconds per call, their rounds
    interleaved, so that a change in the machine's speed during the run reaches all of them
    alike (this machine's varies minute to minute)."""
    for fn in fns:
        fn()
    out = [[] for _ in fns]
    for _ in range(rounds):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            for _ in range(reps):
                fn()
            out[k].append((time.perf_counter() - t0) / reps)
    return [statistics.median(o) for o in out]


def per_call(fn, reps: int, rounds: int = 5) -> float:
    """paired() of one function."""
    return paired([fn], reps, rounds)[0]


def main() -> None:
    ap = OneLineParser(prog="bench_step.py", description=summary_of(__doc__))
    ap.add_argument("--config", default=str(default_config()))
    ap.add_argument("--at", type=seconds, default=10.0, help="mission time of the benchmarked state")
    args = ap.parse_args()
    p = ap.case("--config", args.config)
    ap.flown_for("--at", p, args.at)         # the flight to the state, before any work
    rec, _ = run_mission(p, duration=args.at)
    pos = rec.positions[-1]
    state, _ = ImportanceGrid.from_parameters(p)
    # replay the decay to reach psi(t = at)
    for k in range(len(rec.t) - 1):
        state.decay(rec.positions[k], p.dt)
    controller = DroneController.from_parameters(p)

    work = state.copy()

    def restore():  # every repetition starts from psi(t = at), not from a psi decayed 1e4 times
        np.copyto(work.psi, state.psi)

    def product_step():
        restore()
        controller.team_commands(work, pos)
        work.decay(pos, p.dt)

    centres, A = state.grid.centres(), state.cell_volume
    ref_psi = state.psi.copy()

    def reference():
        reference_step(ref_psi, centres, pos, p, A)

    from angle_coverage_ros.experiments.compare import fast_variant
    fast_params = fast_variant(p)
    fast_controller = DroneController.from_parameters(fast_params)

    def fast_step():
        restore()
        fast_controller.team_commands(work, pos)
        work.decay(pos, p.dt)

    # the same controller with its QPs in DAQP, drone by drone: what the compiled QP saves
    daqp_controller = DroneController.from_parameters(fast_params, "daqp")

    def fast_daqp_step():
        restore()
        daqp_controller.team_commands(work, pos)
        work.decay(pos, p.dt)

    t_restore, t_prod, t_fast, t_fast_daqp = paired(
        [restore, product_step, fast_step, fast_daqp_step], 300)
    t_prod, t_fast, t_fast_daqp = t_prod - t_restore, t_fast - t_restore, t_fast_daqp - t_restore
    t_ref = per_call(reference, 40)
    full, _ = run_mission(p)
    print(f"paper's case, n = {p.n}, l = {state.grid.l}, state at t = {args.at:g} s")
    print(f"  product step        {t_prod * 1e3:9.4f} ms")
    print(f"  straightforward     {t_ref * 1e3:9.4f} ms   (numpy over the grid, CVXOPT via qpsolvers)")
    print(f"  ratio               {t_ref / t_prod:9.1f} x faster")
    print(f"  paper (i7-8650U)    {57.9:9.4f} ms   ({57.9e-3 / t_prod:.0f} x the product's step)")
    print(f"  mean over the {p.duration:g} s mission: {full.step_seconds[:-1].mean() * 1e3:.4f} ms per "
          f"step, {full.step_seconds.sum():.3f} s in all")
    fast_run, _ = run_mission(fast_params)
    print(f"  fast controller step {t_fast * 1e3:8.4f} ms   (nominal {fast_params.nominal}, "
          f"solver {fast_params.solver}, same state; {t_fast / t_prod:.2f} x the paper "
          f"controller's; goal <= 0.3 ms)")
    print(f"  the same with daqp  {t_fast_daqp * 1e3:9.4f} ms   ({t_fast_daqp / t_prod:.2f} x the "
          f"paper controller's)")
    print(f"  fast mission mean   {fast_run.step_seconds[:-1].mean() * 1e3:9.4f} ms per step over "
          f"{fast_params.duration:g} s")

    print("QP back ends on this step's problems (solver always called, no closed-form shortcut):")
    terms = [coverage_terms(state, pos, i, p.gamma, p.a) for i in range(p.n)]
    base = None
    for name in sorted(SOLVERS, key=lambda s: s != "quadprog"):     # quadprog first: the baseline
        qp = dataclasses.replace(controller.qp, solver=name, closed_form_first=False)
        us = np.array([qp.solve(t.xi1, t.xi2, pos, i).u for i, t in enumerate(terms)])
        base = us if base is None else base
        sec = per_call(lambda: [qp.solve(t.xi1, t.xi2, pos, i) for i, t in enumerate(terms)],
                       200 if name in ("quadprog", "daqp", "active_set") else 20)
        print(f"  {name:9s} {sec / p.n * 1e6:9.1f} us per QP   max |u - u_quadprog| = "
              f"{np.abs(us - base).max():.1e}")

    field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
    t_c = per_call(lambda: compress_importance(field, grid, p.initial_importance), 5, 3)
    phi = np.full(field.shape, p.initial_importance)
    t_g = per_call(lambda: compress_importance(field, grid, phi), 1, 3)
    print(f"compression of m = {field.m:.3g} cells: {t_c * 1e3:.1f} ms (uniform phi0), "
          f"{t_g * 1e3:.0f} ms (arbitrary phi0 array of {phi.nbytes / 1e6:.0f} MB)")


if __name__ == "__main__":
    main()

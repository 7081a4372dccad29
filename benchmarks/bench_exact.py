"""The exact 5-D model on the paper's case: step time, memory, build time, and what the
compression costs in accuracy.

    python benchmarks/bench_exact.py          (or: make bench-exact)

A step is the importance update + xi for every drone + the QP, from the state of the exact
model's own mission at t = 10 s. Measured in this run beside it: the compressed model's step
on the same positions, and a straightforward exact step (numpy over all m cells, in blocks of
offsets so it fits in memory). Peak resident memory is that of a fresh process that builds
the exact model and flies 20 steps. Fidelity: for drone_field.cell 0.06, 0.03 (the paper's)
and 0.015 m, a 40 s compressed run and the exact J_phi along its trajectory.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time

import numpy as np

from angle_coverage_ros.experiments.arguments import OneLineParser, seconds, summary_of
from angle_coverage_ros.analysis.photographed import exact_along
from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import run_mission

RSS_PROBE = """
import json, resource, sys, time
from angle_coverage_ros.control.angle_aware import DroneController
from angle_coverage_ros.core.kernels import warm_up
from angle_coverage_ros.core.parameters import load_parameters
from angle_coverage_ros.core.model import importance_model
p = load_parameters(sys.argv[1]).replace(model=sys.argv[2])
warm_up()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
model, _ = importance_model(p)
built = time.perf_counter() - t0
ctl = DroneController.from_parameters(p)
pos = p.initial_positions_array()
for _ in range(20):
    u = [r.u for r in ctl.team_commands(model, pos, p.dt)]
    pos = pos + p.dt * __import__("numpy").array(u)
print(json.dumps({"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "before_mb": base / 1024, "build_s": built}))
"""


def timed(fn, reps: int) -> list[float]:
    out = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def numpy_exact_step(params, zeta_x, zeta_y, phi, pos, block: int = 60):
    """Every cell, every drone, numpy: nearest drone, the sums of (5), the decay (2)."""
    inv = 1.0 / (2.0 * params.sigma ** 2)
    sums = np.zeros((len(pos), 4))
    for o in range(0, phi.shape[0], block):
        zx, zy, ph = zeta_x[o:o + block], zeta_y[o:o + block], phi[o:o + block]
        dx = zx[None] - pos[:, 0, None, None, None]
        dy = zy[None] - pos[:, 1, None, None, None]
        d2 = dx * dx + dy * dy
        owner = d2.argmin(axis=0)
        h = np.exp(-inv * np.take_along_axis(d2, owner[None], 0)[0])
        w = h * ph
        for i in range(len(pos)):
            mine = owner == i
            sums[i] += (w[mine].sum(), (dx[i][mine] * w[mine]).sum(),
                        (dy[i][mine] * w[mine]).sum(), (h[mine] * w[mine]).sum())
        ph *= np.exp(-params.delta * params.dt * h)
    return sums


def main() -> None:
    ap = OneLineParser(prog="bench_exact.py", description=summary_of(__doc__))
    ap.add_argument("--config", default=str(default_config()))
    ap.add_argument("--at", type=seconds, default=10.0, help="mission time of the benchmarked state")
    ap.add_argument("--no-fidelity", action="store_true", help="skip the three 40 s fidelity runs")
    args = ap.parse_args()
    p = ap.case("--config", args.config)
    pe = p.replace(model="exact")
    ap.flown_for("--at", pe, args.at)        # the flight to the state, before any work
    probe = {m: json.loads(subprocess.run([sys.executable, "-c", RSS_PROBE, args.config, m],
                                          capture_output=True, text=True, check=True).stdout)
             for m in ("exact", "compressed")}

    rec, info = run_mission(pe, duration=args.at)
    state = ExactImportance(pe)
    for k in range(len(rec.t) - 1):
        state.decay(rec.positions[k], pe.dt)
    pos = rec.positions[-1]
    ctl = DroneController.from_parameters(pe)
    work = state.copy()
    compressed, _ = ImportanceGrid.from_parameters(p)
    for k in range(len(rec.t) - 1):
        compressed.decay(rec.positions[k], p.dt)
    cwork = compressed.copy()

    def exact_step():
        ctl.team_commands(work, pos, pe.dt)

    def compressed_step():
        ctl.team_commands(cwork, pos, p.dt)

    exact_step()
    t_exact, t_comp = [], []
    for _ in range(30):        # each from the t = at state, not from one decayed 30 times
        np.copyto(work.phi, state.phi)
        t_exact += timed(exact_step, 1)
        np.copyto(cwork.psi, compressed.psi)
        t_comp += timed(compressed_step, 1)

    off = state.offsets
    zeta_x = np.ascontiguousarray(state.field.xs[None, :, None] - off[:, 0, None, None]
                                  + 0 * state.field.ys[None, None, :])
    zeta_y = np.ascontiguousarray(state.field.ys[None, None, :] - off[:, 1, None, None]
                                  + 0 * state.field.xs[None, :, None])
    ref_phi = state.phi.copy()
    t_ref = timed(lambda: numpy_exact_step(pe, zeta_x, zeta_y, ref_phi, pos), 3)
    med_e, med_c, med_r = (statistics.median(v) for v in (t_exact, t_comp, t_ref))
    print(f"paper's case, n = {p.n}, m = {state.field.m} cells, state at t = {args.at:g} s "
          f"(importance update + xi of every drone + QP)")
    print(f"  exact step             {med_e * 1e3:8.2f} ms median, {max(t_exact) * 1e3:.2f} ms "
          f"worst of {len(t_exact)} (goal <= 30 ms)")
    print(f"  compressed step        {med_c * 1e3:8.3f} ms   (exact / compressed = {med_e / med_c:.0f} x)")
    print(f"  numpy over every cell  {med_r * 1e3:8.0f} ms   ({med_r / med_e:.0f} x the exact step)")
    e, c = probe["exact"], probe["compressed"]
    print(f"  peak resident memory   {e['peak_mb']:8.0f} MB exact, {c['peak_mb']:.0f} MB compressed "
          f"(goal <= 600 MB; {e['before_mb']:.0f} MB before the model is built)")
    print(f"  build the field        {e['build_s']:8.3f} s exact, {c['build_s']:.3f} s compressed")
    full, _ = run_mission(pe)
    print(f"  exact mission 40 s     {full.step_seconds[:-1].mean() * 1e3:8.2f} ms per step mean, "
          f"{np.percentile(full.step_seconds[:-1], 99) * 1e3:.2f} ms p99; J(40)/J0 = "
          f"{full.J[-1] / full.J[0]:.4f}")
    if args.no_fidelity:
        return
    print("  fidelity of the compression along its own 40 s trajectory:")
    print("    squares [m]     l   step [ms]   max|J_psi - J_phi|/J0   J_psi(40)/J0   J_phi(40)/J0")
    for cell in (0.06, 0.03, 0.015):
        pc = p.replace(field_cell=cell)
        r, inf = run_mission(pc)
        J_phi, _ = exact_along(pc, r.positions)
        err = np.abs(r.J - J_phi).max() / inf["J0"]
        print(f"    {cell:11.3f} {inf['l']:6d} {r.step_seconds[:-1].mean() * 1e3:10.3f}   "
              f"{err:21.2e}   {r.J[-1] / inf['J0']:12.4f}   {J_phi[-1] / inf['J0']:12.4f}")


if __name__ == "__main__":
    main()

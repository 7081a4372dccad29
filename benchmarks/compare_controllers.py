"""Every controller on the same case, offline: the comparison table of the README.

    python benchmarks/compare_controllers.py [--config config/paper.yaml] [--seeds 5]
    (or: make compare)

For each controller: J(end)/J0 and the times to J <= 0.1 J0 and 0.05 J0 (J of the compressed
psi, or for the angle-unaware controller of its own ground-plane importance), the mean phi left
over the viewing-angle cells of the paper's three Fig. 4 points (exact, along the trajectory),
the angle coverage C (fraction of the m cells with exact phi <= 0.1) at the end and the times
to C >= 0.9 and 0.95, the distance flown per drone and the minimum distance between drones.
The random walk is averaged over several seeds.
"""
from __future__ import annotations

import argparse

import numpy as np

from angle_coverage_ros.core.angle_coverage import angle_coverage, coverage_summary
from angle_coverage_ros.core.parameters import load_parameters
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.report import FIG4_POINTS, angle_maps
from angle_coverage_ros.sim.mission import pair_distances, run_mission, summarise


def row(params, controller, seed=0):
    rec, info = run_mission(params, controller=controller, seed=seed)
    s = summarise(rec, info, params, params.duration, params.dt, params.solver)
    s.update(coverage_summary(rec.t, angle_coverage(params, rec.positions)))
    phi = [m.mean() for m in angle_maps({"x": rec}, params)["x"]]
    return {"J": s["J_final_over_J0"], "t01": s["t_J_0.1"], "t005": s["t_J_0.05"], "phi": phi,
            "C": s["C_final"], "tC9": s["t_C_0.9"], "tC95": s["t_C_0.95"],
            "flown": float(np.mean(s["distance_flown"])),
            "dmin": float(pair_distances(rec.positions).min())}


def fmt(t):
    return "   -  " if t is None else f"{t:6.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(default_config()))
    ap.add_argument("--seeds", type=int, default=5, help="random-walk seeds to average")
    args = ap.parse_args()
    p = load_parameters(args.config)
    rows = {name: row(p, name) for name in ("proposed", "angle_unaware", "lawnmower")}
    walks = [row(p, "random", seed) for seed in range(args.seeds)]
    rows[f"random (mean of {args.seeds})"] = {
        "J": float(np.mean([w["J"] for w in walks])),
        "t01": None if any(w["t01"] is None for w in walks) else float(np.mean([w["t01"] for w in walks])),
        "t005": None if any(w["t005"] is None for w in walks) else float(np.mean([w["t005"] for w in walks])),
        "phi": list(np.mean([w["phi"] for w in walks], axis=0)),
        "C": float(np.mean([w["C"] for w in walks])),
        "tC9": None if any(w["tC9"] is None for w in walks) else float(np.mean([w["tC9"] for w in walks])),
        "tC95": None if any(w["tC95"] is None for w in walks) else float(np.mean([w["tC95"] for w in walks])),
        "flown": float(np.mean([w["flown"] for w in walks])),
        "dmin": float(np.min([w["dmin"] for w in walks]))}
    pts = "  ".join(f"phi{tuple(q)[:2]}" for q in FIG4_POINTS)
    print(f"{p.n} drones, {p.duration:g} s, dt = {p.dt:g} s")
    print(f"{'controller':22s} {'J/J0':>7s} {'t_J0.1':>7s} {'t_J.05':>7s} {'C_end':>6s} "
          f"{'t_C.9':>6s} {'t_C.95':>6s}  {pts}  {'flown':>6s} {'d_min':>6s}")
    for name, r in rows.items():
        phis = "  ".join(f"{v:14.4f}" for v in r["phi"])
        print(f"{name:22s} {r['J']:7.4f} {fmt(r['t01'])} {fmt(r['t005'])} {r['C']:6.3f} "
              f"{fmt(r['tC9'])} {fmt(r['tC95'])}  {phis}  {r['flown']:5.1f}m {r['dmin']:5.3f}m")


if __name__ == "__main__":
    main()

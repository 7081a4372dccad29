"""Late and noisy poses: what the collision guarantee needs, and the goal through the ROS graph.

    python benchmarks/latency.py [--seeds 3] [--ros-runs 3] [--out results/latency]
    (or: make bench-latency; about twelve minutes)

1. Offline sweep (experiments/latency.py): the paper's case and a crowded ten-drone case flown
   free-running through emulated drones (0.1 s velocity lag, 50 Hz poses, 5 % lost), pose
   latency 0-200 ms at 5 mm of noise and noise 0-20 mm at 50 ms; with the paper's barrier and
   with the barrier docs/design.md section 4 derives. Per point the worst of the seeds.
2. The goal, through the ROS graph (real processes, free-running, wall clock): config/
   realistic.yaml (50 ms latency, 5 mm noise, 5 % drops) over the 40 s mission, once per
   emulator seed: no true pair closer than d_ca, no drone outside P, and the mean of J/J0
   over the mission within 10 % of the lock-step run's (the offline simulator's, which equals
   lock-step ROS bit for bit), measured on the median of the runs. Then one run with the
   paper's barrier on the same drones, beside what the offline sweep found for it.

Writes OUT/latency.md, OUT/latency.json and OUT/fig_latency.png.
"""
from __future__ import annotations

import json
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from angle_coverage_ros.experiments.arguments import OneLineParser, summary_of, whole
from angle_coverage_ros.core.parameters import load_parameters
from angle_coverage_ros.experiments.latency import REALISTIC as SWEPT_AROUND, crowded, sweep
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.report import fig_latency, latency_markdown
from angle_coverage_ros.sim.mission import run_mission

REPO = Path(__file__).resolve().parent.parent
REALISTIC = REPO / "config" / "realistic.yaml"


def ros_run(seed: int, folder: Path, paper_barrier: bool = False) -> dict:
    """config/realistic.yaml (emulator seed `seed`; optionally with the paper's barrier)
    through angle-coverage-launch; its summary.json."""
    text, count = re.subn(r"(\n\s+seed: )0", rf"\g<1>{seed}", REALISTIC.read_text())
    assert count == 1
    if paper_barrier:
        for key, value in (("barrier_gain", "5.0"), ("collision_margin", "0.0"),
                           ("geofence_margin", "0.0")):
            text, count = re.subn(rf"({key}: )[0-9.]+", rf"\g<1>{value}", text)
            assert count == 1
    cfg = Path(tempfile.mkdtemp()) / "realistic.yaml"
    cfg.write_text(text)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.launcher", "--config",
                           str(cfg), "--out", str(folder), "--no-record", "--quiet"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"the ROS run with seed {seed} failed (exit {proc.returncode}):\n"
                         + proc.stderr[-2000:])
    s = json.loads((folder / "summary.json").read_text())
    print(f"  ROS seed {seed}{', paper barrier' if paper_barrier else ''}: closest true pair "
          f"{s['min_pair_distance']:.4f} m, furthest outside P "
          f"{s['max_outside_drone_field']:.4f} m, mean J/J0 {s['J_mean_over_J0']:.4f}, "
          f"J(40)/J0 {s['J_final_over_J0']:.4f}, {s['qp_fallbacks']} fallbacks "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    return s


def ros_goal(runs: int, out: Path) -> dict:
    """config/realistic.yaml through angle-coverage-launch, once per emulator seed; then once
    with the paper's barrier on the same drones, to set beside the offline sweep."""
    paper = load_parameters(default_config())
    rec, info = run_mission(paper)
    lock_step = float(rec.J.mean() / info["J0"])
    results = [ros_run(seed, out / f"ros_seed{seed}") for seed in range(runs)]
    bare = ros_run(0, out / "ros_seed0_paper_barrier", paper_barrier=True)
    p = load_parameters(REALISTIC)
    closest = min(s["min_pair_distance"] for s in results)
    outside = max(s["max_outside_drone_field"] for s in results)
    mean_J = statistics.median(s["J_mean_over_J0"] for s in results)
    ratio = mean_J / lock_step
    return {"runs": runs, "lock_step_J_mean_over_J0": lock_step,
            "median_J_mean_over_J0": mean_J, "ratio_to_lock_step": ratio,
            "closest_true_pair": closest, "collision_distance": p.collision_distance,
            "furthest_outside_drone_field": outside,
            "per_run": [{k: s[k] for k in ("min_pair_distance", "max_outside_drone_field",
                                           "J_mean_over_J0", "J_final_over_J0", "qp_fallbacks")}
                        for s in results],
            "paper_barrier_run": {k: bare[k] for k in ("min_pair_distance",
                                                       "max_outside_drone_field",
                                                       "J_mean_over_J0", "qp_fallbacks")},
            "goal_met": bool(not any(s["closer_than_collision_distance"] for s in results)
                             and outside == 0.0
                             and abs(ratio - 1.0) <= 0.10)}


def main() -> None:
    ap = OneLineParser(prog="latency.py", description=summary_of(__doc__))
    ap.add_argument("--seeds", type=whole(1), default=3, help="emulator seeds per sweep point")
    ap.add_argument("--ros-runs", type=whole(0), default=3, help="ROS runs for the goal (0: none)")
    ap.add_argument("--out", default="results/latency")
    args = ap.parse_args()
    out = ap.folder("--out", args.out)
    paper = load_parameters(default_config())
    t0 = time.perf_counter()
    print("1. offline sweep: closest true pair against pose latency and noise", flush=True)
    rows = sweep({"paper": paper, "crowded": crowded(paper)}, args.seeds,
                 progress=lambda line: print("  " + line, flush=True))
    print(f"   ({time.perf_counter() - t0:.0f} s)")
    table = latency_markdown(rows)
    print(table)
    # the sweep varies latency at the realistic noise and noise at the realistic latency
    fig_latency(out / "fig_latency.png", rows, SWEPT_AROUND.noise, SWEPT_AROUND.latency)
    goal = None
    if args.ros_runs:
        print(f"2. the goal through the ROS graph: {REALISTIC.name}, {args.ros_runs} runs of 40 s",
              flush=True)
        goal = ros_goal(args.ros_runs, out)
        print(f"   closest true pair {goal['closest_true_pair']:.4f} m (d_ca "
              f"{goal['collision_distance']:g} m), furthest outside P "
              f"{goal['furthest_outside_drone_field']:.4f} m, median mean J/J0 "
              f"{goal['median_J_mean_over_J0']:.4f} against lock-step "
              f"{goal['lock_step_J_mean_over_J0']:.4f}: ratio {goal['ratio_to_lock_step']:.3f}"
              f" -> goal {'met' if goal['goal_met'] else 'NOT met'}")
    (out / "latency.md").write_text(table)
    (out / "latency.json").write_text(json.dumps({"sweep": rows, "ros_goal": goal}, indent=1))
    print(f"wrote {out}/latency.md, latency.json, fig_latency.png")


if __name__ == "__main__":
    main()

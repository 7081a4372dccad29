"""The paper's mission through the ROS 2 graph in lock-step, against the offline simulator.

    python benchmarks/bench_launch.py [--duration 40]      (or: make bench-ros)

Runs angle-coverage-launch (separate processes, real topics, MCAP recording) with every node
profiled, and the offline simulator in this process, and prints both real-time factors (mission
seconds per wall second), their ratio, and where the graph's time goes: start-up (process
start, imports, discovery), the lock-step rounds, and per node the share of its time spent
waiting for messages, publishing (serialisation and DDS), taking messages (deserialisation)
and in the node's own Python (callbacks, core).
"""
from __future__ import annotations

import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from angle_coverage_ros.core.model import check_mission
from angle_coverage_ros.experiments.arguments import OneLineParser, seconds, summary_of
from angle_coverage_ros.launcher.heard import recorded_bytes_per_step
from angle_coverage_ros.ros.settings import load_settings
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import run_mission


def profile_breakdown(path: Path) -> dict:
    stats = pstats.Stats(str(path)).stats
    total = sum(v[2] for v in stats.values())     # every function's own time adds to the whole
    def own(pred):
        return sum(v[2] for k, v in stats.items() if pred(k))
    wait = own(lambda k: k[2].endswith("_rclpy_pybind11.wait>"))
    publish = own(lambda k: k[2].endswith("_rclpy_pybind11.publish>"))
    take = own(lambda k: "take_message" in k[2] or "deserialize" in k[2])
    executor = own(lambda k: "/rclpy/" in k[0] or "contextlib" in k[0] or "threading" in k[0])
    return {"total": total, "wait": wait, "publish": publish, "take": take, "executor": executor,
            "ours": total - wait - publish - take - executor}


def launch(args, out: Path, env_extra: dict) -> tuple[dict, float]:
    env = {**os.environ, **env_extra}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.launcher", "--config",
                           args.config, "--duration", str(args.duration), "--out", str(out),
                           "--quiet"], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.exit(f"launcher failed ({proc.returncode}):\n{proc.stderr}")
    return json.loads((out / "summary.json").read_text()), wall


def main() -> None:
    ap = OneLineParser(prog="bench_launch.py", description=summary_of(__doc__))
    ap.add_argument("--config", default=str(default_config()))
    ap.add_argument("--duration", type=seconds, default=40.0)
    args = ap.parse_args()
    p = ap.case("--config", args.config)
    if load_settings(args.config).timing != "lock_step":
        ap.refuse("--config", args.config, "ros.timing must be lock_step: the benchmark times "
                  "the graph's lock-step rounds against the offline simulator")
    try:
        p = p.replace(duration=args.duration)
        check_mission(p, per_step=recorded_bytes_per_step(p, load_settings(args.config)))
    except ValueError as e:
        ap.refuse("--duration", f"{args.duration:g}", str(e))

    # the kernels loaded (compiled on a first run) before timing, as every node loads them
    # before its first round
    run_mission(p.replace(duration=p.dt))
    t0 = time.perf_counter()
    rec, _ = run_mission(p)
    offline_wall = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        # first as a user runs it, for the times; then profiled, for where the time goes
        s, launch_wall = launch(args, Path(tmp) / "run", {})
        prof = Path(tmp) / "prof"
        prof.mkdir()
        profiled, _ = launch(args, Path(tmp) / "profiled", {"ANGLE_COVERAGE_PROFILE_DIR": str(prof)})
        nodes = {f.stem: profile_breakdown(f) for f in sorted(prof.glob("*.prof"))}

    mission = s["rounds_wall_seconds"]
    steps = s["steps"]
    print(f"paper's mission, {args.duration:g} s, n = {p.n}, dt = {p.dt:g} s ({steps} lock-step rounds)")
    print(f"  offline simulator    {offline_wall:7.3f} s wall   {args.duration / offline_wall:8.1f} x real time")
    print(f"  ROS 2 graph, rounds  {mission:7.3f} s wall   {s['realtime_factor']:8.1f} x real time "
          f"({1e3 * mission / steps:.2f} ms per round)")
    print(f"  ROS 2 graph, whole   {launch_wall:7.3f} s wall   {args.duration / launch_wall:8.1f} x real time "
          f"(start-up, shutdown, figures {launch_wall - mission:.2f} s)")
    print(f"  offline / ROS rounds {s['realtime_factor'] and (args.duration / offline_wall) / s['realtime_factor']:7.1f} x")
    print(f"  J(end) ROS {s['J_final']:.12g}, offline {rec.J[-1]:.12g}")
    print(f"where each node's time goes while it spins (profiled run: {profiled['rounds_wall_seconds']:.2f} s "
          "of rounds; the profiler slows Python, not waiting):")
    print(f"  {'node':24s} {'total':>7s} {'waiting':>8s} {'publish':>8s} {'take':>7s} "
          f"{'executor':>9s} {'own code':>9s}")
    for name, b in nodes.items():
        print(f"  {name:24s} {b['total']:6.2f}s {b['wait']:7.2f}s {b['publish']:7.2f}s "
              f"{b['take']:6.2f}s {b['executor']:8.2f}s {b['ours']:8.2f}s")
    print("  (waiting: blocked in rcl wait for the next message; publish: serialisation and the DDS\n"
          "   write; take: deserialisation; executor: rclpy's Python around each wake-up; own code:\n"
          "   the node's callbacks, message conversion and the core)")


if __name__ == "__main__":
    main()

"""Scaling out: the paper's case and 10, 20 and 50 drones on fields that grow with them.

    python benchmarks/bench_scale.py [--cases paper,n10,n20,n50] [--per-drone-max 20]
    (or: make bench-scale; about eight minutes)

For each case (config/paper.yaml, 40 s; config/scale/n10.yaml, n20.yaml, n50.yaml, 10 s):

- offline: the median control step of all drones and its real-time factor (dt / step), the
  fastest of three flights (each flight's median printed too: the machine's speed varies from
  minute to minute, and the fastest is the one least slowed by others), and the
  whole `angle-coverage-sim` command (mission, evaluation, figures, report): wall time and
  peak resident memory;
- through the ROS 2 graph in lock-step, every controller in one process (controller_group,
  rclpy's EventsExecutor, sums to the controllers; the scale configs with one pose and one
  command message a round, ros.pose_topics and ros.command_topics team; the paper's case as
  its file has it, a topic per drone, and again with both team): the real-time factor of the
  rounds, the graph's peak resident memory and the bytes a round carries from the importance node to the
  controllers (its message times its readers), beside what psi to every controller would
  carry; and the same graph with one process per drone (up to --per-drone-max drones).

The goals (issue "Scale out"): n = 50 through ROS at >= 1 x real time within 4 GB, n = 20 at
>= 3, offline n = 50 at >= 20, the paper's case >= 10 through the graph; each printed beside
what was measured.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from angle_coverage_ros.experiments.arguments import OneLineParser, summary_of, whole
from angle_coverage_ros.core.field import SquareGrid
from angle_coverage_ros.core.parameters import load_parameters
from angle_coverage_ros.ros.interface import importance_message
from angle_coverage_ros.sim.mission import run_mission

REPO = Path(__file__).resolve().parent.parent
CASES = {"paper": REPO / "config" / "paper.yaml", "n10": REPO / "config" / "scale" / "n10.yaml",
         "n20": REPO / "config" / "scale" / "n20.yaml", "n50": REPO / "config" / "scale" / "n50.yaml"}
DURATION = {"paper": 40.0}
OFFLINE_FLIGHTS = 3
GOALS = {"paper": ("ros_grouped_rtf", 10.0), "n20": ("ros_grouped_rtf", 3.0),
         "n50": ("ros_grouped_rtf", 1.0)}


def measured(argv: list[str]) -> tuple[int, float, int]:
    """(exit code, wall seconds, peak resident bytes) of a command."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, time.perf_counter() - t0, usage.ru_maxrss * 1024


def ros_run(config: Path, duration: float, per_process: int, out: Path) -> dict:
    argv = [sys.executable, "-m", "angle_coverage_ros.launcher", "--config", str(config),
            "--duration", str(duration), "--out", str(out), "--no-record", "--quiet",
            "--evaluation", "sampled", "--timeout", "300", "--drones-per-process",
            str(per_process), "--executor", "events"]
    proc = subprocess.run(argv, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{config.name}, {per_process} drones per process: exit "
                         f"{proc.returncode}\n{proc.stderr[-2000:]}")
    return json.loads((out / "summary.json").read_text())


def psi_bytes(params) -> int:
    """One psi message (serialized) of the case's grid."""
    grid = SquareGrid.from_parameters(params)
    return len(serialize_message(importance_message(np.zeros(grid.shape), grid, 0)))


def _shown(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_shown(x) for x in v) + "]"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def main() -> None:
    ap = OneLineParser(prog="bench_scale.py", description=summary_of(__doc__))
    ap.add_argument("--cases", default=",".join(CASES), help="of " + ", ".join(CASES))
    ap.add_argument("--per-drone-max", type=whole(1), default=20,
                    help="one process per drone only up to this many drones")
    args = ap.parse_args()
    unknown = [c for c in args.cases.split(",") if c not in CASES]
    if unknown:
        ap.refuse("--cases", args.cases, f"no case {unknown[0]!r}; the cases: " + ", ".join(CASES))
    work = Path(tempfile.mkdtemp(prefix="bench_scale_"))
    rows = {}
    for name in args.cases.split(","):
        config = CASES[name]
        p = load_parameters(config)
        duration = DURATION.get(name, p.duration)
        p = p.replace(duration=duration)
        print(f"{name}: n = {p.n}, {duration:g} s ...", flush=True)
        steps = []
        for _ in range(OFFLINE_FLIGHTS):
            rec, info = run_mission(p)
            steps.append(float(np.median(rec.step_seconds[:-1])))
        step = min(steps)
        code, wall, rss = measured([sys.executable, "-m", "angle_coverage_ros.sim.cli",
                                    "--config", str(config), "--duration", str(duration),
                                    "--out", str(work / f"{name}_sim"), "--quiet"])
        assert code == 0, f"angle-coverage-sim {name}: exit {code}"
        row = {"n": p.n, "m": info["m"], "l": info["l"], "offline_step_ms": step * 1e3,
               "offline_rtf": p.dt / step, "offline_rtf_each_flight": [p.dt / v for v in steps],
               "sim_command_s": wall, "sim_command_rss": rss}
        # every case sends sums (the paper's file sends psi: a copy that sends sums)
        sums_config = work / f"{name}.yaml"
        sums_config.write_text(config.read_text().replace("controller_input: psi ",
                                                          "controller_input: sums"))
        grouped = ros_run(sums_config, duration, p.n, work / f"{name}_grouped")
        # what reaches the controllers a round with one reader per drone: the message
        # (measured as received) times n; psi whole to each, for comparison (serialized)
        row.update({"ros_grouped_rtf": grouped["realtime_factor"],
                    "ros_grouped_rss": grouped["graph_peak_resident_bytes"],
                    "sums_bytes_per_round": grouped["bytes_per_round"]["/coverage_sums"] * p.n,
                    "psi_bytes_per_round": psi_bytes(p) * p.n,
                    "J_equal_offline": grouped["J_final"] == float(rec.J[-1])})
        if "pose_topics: per_drone" in config.read_text():
            # the same mission with one pose message and one command message a round
            team_config = work / f"{name}_team.yaml"
            team_config.write_text(sums_config.read_text().replace(
                "pose_topics: per_drone", "pose_topics: team     ").replace(
                "command_topics: per_drone", "command_topics: team     "))
            team = ros_run(team_config, duration, p.n, work / f"{name}_team")
            row.update({"ros_team_topics_rtf": team["realtime_factor"],
                        "J_equal_offline": row["J_equal_offline"]
                        and team["J_final"] == float(rec.J[-1])})
        if p.n <= args.per_drone_max:
            single = ros_run(sums_config, duration, 1, work / f"{name}_per_drone")
            row.update({"ros_per_drone_rtf": single["realtime_factor"],
                        "ros_per_drone_rss": single["graph_peak_resident_bytes"]})
        rows[name] = row
        print("  " + ", ".join(f"{k} {_shown(v)}" for k, v in row.items()), flush=True)
    print()
    print("| case | n | m cells | l squares | offline step | offline x real time | "
          "`angle-coverage-sim` | its peak memory | ROS, one process for all controllers | "
          "its graph's memory | ROS, a process per drone | its memory | importance node to "
          "the controllers per round, a reader per drone: sums (psi) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        per = (f"{r['ros_per_drone_rtf']:.2f} x | {r['ros_per_drone_rss'] / 1e9:.2f} GB"
               if "ros_per_drone_rtf" in r else "not run | ")
        print(f"| {name} | {r['n']} | {r['m']:.3g} | {r['l']:.3g} | {r['offline_step_ms']:.2f} ms "
              f"| {r['offline_rtf']:.1f} x | {r['sim_command_s']:.1f} s | "
              f"{r['sim_command_rss'] / 1e9:.2f} GB | {r['ros_grouped_rtf']:.2f} x | "
              f"{r['ros_grouped_rss'] / 1e9:.2f} GB | {per} | "
              f"{r['sums_bytes_per_round'] / 1e3:.1f} kB ({r['psi_bytes_per_round'] / 1e6:.2f} MB) |")
    print()
    for name, (key, goal) in GOALS.items():
        if name in rows:
            got = rows[name][key]
            print(f"goal {name}: ROS lock-step >= {goal:g} x real time: {got:.2f} x -> "
                  f"{'met' if got >= goal else 'NOT met'}")
            if "ros_team_topics_rtf" in rows[name]:
                got = rows[name]["ros_team_topics_rtf"]
                print(f"goal {name}, with ros.pose_topics and ros.command_topics team: "
                      f"{got:.2f} x -> {'met' if got >= goal else 'NOT met'}")
    if "n50" in rows:
        r = rows["n50"]
        each = ", ".join(f"{v:.1f}" for v in r["offline_rtf_each_flight"])
        print(f"goal n50: graph <= 4 GB: {r['ros_grouped_rss'] / 1e9:.2f} GB; offline >= 20 x: "
              f"{r['offline_rtf']:.1f} x (flights {each} x); whole command <= 30 s and 2 GB: "
              f"{r['sim_command_s']:.1f} s, {r['sim_command_rss'] / 1e9:.2f} GB")
    print("lock-step J(end) equal to offline, bit for bit: "
          + ", ".join(f"{k} {v['J_equal_offline']}" for k, v in rows.items()))
    (work / "bench_scale.json").write_text(json.dumps(rows, indent=1))
    print(f"({work}/bench_scale.json)")


if __name__ == "__main__":
    main()

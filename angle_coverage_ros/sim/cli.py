"""angle-coverage-sim: the mission offline, writing DIR/summary.json and DIR/timeseries.csv."""
from __future__ import annotations

import math
import re
import sys
from pathlib import Path

from angle_coverage_ros.analysis.record import (Interrupted, OutputFolderError, claim_output_folder,
                                               remove_earlier_results, signals_interrupt,
                                               write_outputs)
from angle_coverage_ros.analysis.evaluation import EVALUATIONS, evaluation_said
from angle_coverage_ros.analysis.summary import build_summary, write_without_evaluation
from angle_coverage_ros.core.field import SquareGrid
from angle_coverage_ros.core.model import check_mission
from angle_coverage_ros.core.parameters import (MODELS, SOLVERS, ParameterError,
                                                load_parameters, setup_note)
from angle_coverage_ros.ros.settings import check_node_sections, load_settings
from angle_coverage_ros.experiments.arguments import OneLineParser, folder_path, options_text, whole
from angle_coverage_ros.experiments.compare import mission_report
from angle_coverage_ros.report import RUN_FILES, distance_text
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.sim.mission import CONTROLLERS, ProgressLine, run_mission


def main(argv: list[str] | None = None) -> int:
    ap = OneLineParser(prog="angle-coverage-sim", description=__doc__)
    ap.add_argument("--config", type=Path, default=default_config(),
                    help="ROS 2 parameter file (default: the paper's case, %(default)s); "
                         "config/fast.yaml flies the fast controller (coverage.nominal*), "
                         "config/sites/ non-uniform sites (target.importance_map); every key "
                         "is described in the file and in docs/running.md")
    ap.add_argument("--duration", type=float, help="mission length [s] (default: control.duration)")
    ap.add_argument("--dt", type=float, help="control period [s] (default: control.dt)")
    ap.add_argument("--solver", choices=SOLVERS, help="QP solver (default: control.solver)")
    ap.add_argument("--model", choices=MODELS, help="compressed or exact (default: coverage.model)")
    ap.add_argument("--controller", choices=CONTROLLERS, default="proposed",
                    help="proposed (angle-aware), angle_unaware (the paper's [16]), lawnmower, "
                         "map_sweep (a central plan over the map's densest squares, tracks "
                         "along y) or random")
    ap.add_argument("--seed", type=whole(0), default=0, help="seed of the random controller")
    ap.add_argument("--compare", action="store_true",
                    help="also fly every baseline and add the comparison table to report.md")
    ap.add_argument("--evaluation", choices=EVALUATIONS, default="auto",
                    help="C(t) and J_phi(t) after the mission: from every cell (exact), from a seeded sample of "
                         "cells with a 95 %% interval (sampled), or auto: exact while that is cheap "
                         "(default %(default)s)")
    ap.add_argument("--lose-drone", action="append", default=[], metavar="I@T",
                    help="drone I (1..n) stops at mission time T [s], 0 <= T <= duration - dt "
                         "(from the first control step at or after T), and stays where it is, still "
                         "an obstacle (repeatable, one per drone, not every drone); the "
                         "angle-aware controllers drop it from the partition, the scripted "
                         "ones lose its track, and report.md's other controllers lose it too")
    ap.add_argument("--out", type=folder_path, default=Path("results/sim"), help="output folder")
    ap.add_argument("--no-report", action="store_true",
                    help="write summary.json and timeseries.csv only: no report.md, figures or "
                         "animation (seconds sooner; for sweeps and scripts)")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    args = ap.parse_args(argv)
    if args.no_report and args.compare:
        print("angle-coverage-sim: --compare writes its table into report.md: not with "
              "--no-report", file=sys.stderr)
        return 2
    overrides = {k: v for k, v in (("duration", args.duration), ("dt", args.dt),
                                   ("solver", args.solver), ("model", args.model)) if v is not None}
    source = str(args.config)
    try:
        params = load_parameters(args.config)
        load_settings(args.config)      # the file's ros.* keys too: one file, one verdict
        check_node_sections(args.config)        # and each node's own section
        if overrides:                   # a problem from here on comes with the options
            source += " with " + options_text(overrides)
        params = params.replace(**overrides)
        check_mission(params)
    except ParameterError as e:
        print(f"angle-coverage-sim: {source}: {e}", file=sys.stderr)
        return 2
    try:
        losses = parse_losses(args.lose_drone, params.n, params.duration, params.dt)
    except ValueError as e:
        print(f"angle-coverage-sim: --lose-drone {e}", file=sys.stderr)
        return 2
    try:
        used = claim_output_folder(args.out)
    except OutputFolderError as e:
        print(f"angle-coverage-sim: --out {args.out}: {e}", file=sys.stderr)
        return 2
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr,
                                                                     flush=True))
    earlier = remove_earlier_results(args.out, RUN_FILES) if used else []
    if earlier:
        say(f"[sim] removed the earlier run's {', '.join(earlier)} from {args.out}/")
    with signals_interrupt():
        try:
            return _fly_and_write(args, params, losses, say)
        except Interrupted as e:            # while summary.json and timeseries.csv were written
            print(f"angle-coverage-sim: interrupted while writing summary.json and "
                  f"timeseries.csv to {args.out}/: they may be missing", file=sys.stderr)
            return e.exit_code


def _fly_and_write(args, params, losses, say) -> int:
    """Fly, evaluate, write and report; a signal while flying or evaluating writes the steps
    flown (without C) and returns 128 + its number."""
    note = setup_note(params)
    if note:
        say(f"[sim] {note}")
    try:
        rec, info = run_mission(params, progress=None if args.quiet else ProgressLine("sim"),
                                controller=args.controller, seed=args.seed, losses=losses)
    except Interrupted as e:            # flying (MissionInterrupted) or setting up
        flown = getattr(e, "record", None)
        if flown is None:
            print("angle-coverage-sim: interrupted before the first step was flown: nothing "
                  "written", file=sys.stderr)
            return e.exit_code
        t = round((len(flown.t) - 1) * params.dt, 12)
        write_without_evaluation(args.out, flown, e.info, params.replace(duration=t),
                                 {"interrupted": "while flying",
                                  "planned_duration": params.duration})
        print(f"angle-coverage-sim: interrupted at t = {t:g} s: wrote summary.json and "
              f"timeseries.csv of what was flown (no C) to {args.out}/", file=sys.stderr)
        return e.exit_code
    say("[sim] " + evaluation_said(params, len(rec.positions), args.evaluation, info["m"]))
    try:
        summary = build_summary(rec, info, params, evaluation=args.evaluation,
                                progress=None if args.quiet else ProgressLine("sim", every=5.0,
                                                                               quantity="C"))
    except Interrupted as e:
        write_without_evaluation(args.out, rec, info, params,
                                 {"interrupted": "while evaluating C"})
        print(f"angle-coverage-sim: interrupted while evaluating C: wrote summary.json and "
              f"timeseries.csv of the whole mission (no C) to {args.out}/", file=sys.stderr)
        return e.exit_code
    write_outputs(args.out, rec, summary)
    if not args.no_report:
        say("[sim] the figures and report.md" + (
            ", flying every baseline beside this run" if args.compare and args.controller == "proposed"
            else ", flying the angle-unaware controller for Fig. 4, the other angle-aware "
            "controller and the lawnmower beside this run"
            if args.controller == "proposed" else ""))
        try:
            mission_report(args.out, rec, summary, params, SquareGrid.from_parameters(params),
                           angle_unaware=args.controller == "proposed",
                           baselines=args.compare and args.controller == "proposed")
        except Interrupted as e:            # the rest is written
            print(f"angle-coverage-sim: interrupted while making report.md: summary.json and "
                  f"timeseries.csv are in {args.out}/, report.md (and some figures) not",
                  file=sys.stderr)
            return e.exit_code
    print(f"m = {summary['m']} cells ({summary['cells_outside']} seen only from outside P, "
          f"dropped), l = {summary['l']} squares, A = {summary['A']:.6g}")
    print(f"J(0) = {summary['J0']:.6g}, J({params.duration:g}) = {summary['J_final']:.6g} "
          f"({100 * summary['J_final_over_J0']:.2f} % of J0), min pair distance "
          f"{distance_text(summary['min_pair_distance'])}, corr(|u1|, J_near) = "
          f"{_number(summary['corr_u1_Jnear'])}, "
          f"{summary['mean_step_ms']:.3f} ms per step; C({params.duration:g}) = "
          f"{summary['C_final']:.4f} of the cells photographed; wrote {args.out}/")
    return 0


def _number(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4f}"


_LOSS = re.compile(r"([0-9]+)@([-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?)")


def parse_loss(text: str, n: int, duration: float, dt: float) -> tuple[int, float]:
    """(drone, T) from "I@T"; ValueError naming what is wrong. A loss takes hold at the first
    control step at or after T, so T must leave one: T <= duration - dt."""
    match = _LOSS.fullmatch(text)
    if match is None:
        raise ValueError(f"{text!r}: must be I@T, a drone 1..{n} and a mission time in s, "
                         "e.g. 2@10")
    i, when = int(match[1]), float(match[2])
    if not 1 <= i <= n:
        raise ValueError(f"{text!r}: drone {i} does not exist (team.initial_positions holds "
                         f"drones 1..{n})")
    last = round(duration - dt, 12)           # the last step whose command flies
    if not (math.isfinite(when) and 0 <= when <= last + 1e-9 * dt):
        raise ValueError(f"{text!r}: time {match[2]} s must lie within the mission, 0 <= T <= "
                         f"{last:g} s (the last control step whose command is flown)")
    return i, when


def parse_losses(texts: list[str], n: int, duration: float,
                 dt: float) -> list[tuple[int, float]]:
    """parse_loss of each; ValueError for a drone lost twice or every drone lost."""
    losses = [parse_loss(text, n, duration, dt) for text in texts]
    drones = [i for i, _ in losses]
    for i in set(drones):
        if drones.count(i) > 1:
            raise ValueError(f"drone {i} is lost more than once: give each drone one I@T")
    if len(set(drones)) == n:
        raise ValueError(f"loses every drone (1..{n}): at least one must fly on")
    return losses


if __name__ == "__main__":
    sys.exit(main())

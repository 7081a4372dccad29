"""angle-coverage-launch: the mission as a ROS 2 graph of separate processes.

Spawns the importance node, one controller per drone and the simulator, records every topic
they publish into DIR/mission.mcap, shows progress in mission time, stops every process at
the end (or on Ctrl-C) and writes DIR/summary.json and DIR/timeseries.csv like
angle-coverage-sim. The run is on the exported ROS_DOMAIN_ID (or --domain-id), else isolated
on a random domain of its own, with localhost-only discovery; --pace 1 runs it at real time.
A node that dies is named; by default that stops the run with a non-zero exit; with
--on-node-death restart it is started again (the importance node from its checkpoint, which
the launcher always keeps in DIR unless ros.checkpoint_path names one); with --on-node-death
continue a dead controller's drone is held still and the others fly on.

On several hosts, each runs a launcher with --nodes (its part of the graph), the same
--domain-id and --discovery-server; the one with the simulator records and writes the
results (docs/launcher.md, "Several hosts").
"""
from __future__ import annotations

import math
import os
import sys
from pathlib import Path

from angle_coverage_ros.analysis.evaluation import EVALUATIONS
from angle_coverage_ros.analysis.record import (Interrupted, OutputFolderError,
                                               claim_output_folder, remove_earlier_results,
                                               signals_interrupt)
from angle_coverage_ros.core.model import check_mission
from angle_coverage_ros.core.parameters import MODELS, ParameterError, load_parameters
from angle_coverage_ros.experiments.arguments import OneLineParser, folder_path, options_text
from angle_coverage_ros.launcher.heard import recorded_bytes_per_step
from angle_coverage_ros.launcher.domain import free_domain, mission_nodes_on
from angle_coverage_ros.launcher.hosts import (NODE_PARTS, HostsError, bind_problem,
                                               discovery_server_command, discovery_variable,
                                               parse_discovery_servers, parse_node_parts, part_of)
from angle_coverage_ros.launcher.live_view import DEFAULT_PORT
from angle_coverage_ros.launcher.live_view import available as live_view_available
from angle_coverage_ros.launcher.mission import MissionLauncher
from angle_coverage_ros.launcher.supervisor import NODE_DEATH_POLICIES
from angle_coverage_ros.launcher.watchdog import DEFAULT_HANG_TIMEOUT
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.report import RUN_FILES
from angle_coverage_ros.ros.runtime import EXECUTOR_VARIABLE, EXECUTORS
from angle_coverage_ros.ros.settings import TIMING_MODES, check_node_sections, load_settings


DEFAULT_MAX_RESTARTS = 3     # --max-restarts: only with --on-node-death restart, hence no argparse default


def main(argv: list[str] | None = None) -> int:
    """The command; Ctrl-C before the nodes start (the domain checks, the model's set-up)
    ends it with one line and 130, as later (MissionLauncher.run handles signals from then
    on)."""
    try:
        with signals_interrupt():
            return _main(argv)
    except Interrupted as e:
        print("angle-coverage-launch: interrupted before any node started: nothing written",
              file=sys.stderr)
        return e.exit_code


def _main(argv: list[str] | None) -> int:
    ap = OneLineParser(prog="angle-coverage-launch", description=__doc__.split("\n\n")[0],
                       epilog="exit codes: 0 the mission flew and its results are "
                       "written; 1 it failed (a node died or hung, a timeout); 2 a bad "
                       "argument or parameter, found before any node starts; 130 / 143 "
                       "interrupted (SIGINT / SIGTERM), with what was flown so far")
    ap.add_argument("--config", type=Path, default=default_config(),
                    help="ROS 2 parameter file (default: the paper's case, %(default)s)")
    ap.add_argument("--duration", type=float, help="mission length [s] (default: control.duration)")
    ap.add_argument("--out", type=folder_path, default=Path("results/ros"),
                    help="output folder (default: %(default)s, below the current folder)")
    ap.add_argument("--timing", choices=TIMING_MODES, help="default: ros.timing")
    ap.add_argument("--model", choices=MODELS, help="default: coverage.model")
    ap.add_argument("--pace", type=float, help="lock_step: run at this real-time factor, e.g. 1 "
                    "to watch it live (default: ros.pace; 0: as fast as the nodes answer)")
    ap.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (default: the exported "
                    "ROS_DOMAIN_ID, else a random one in 100-199, isolating the run)")
    ap.add_argument("--no-record", action="store_true", help="no MCAP recording")
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="wall seconds before the run is given up (default %(default)s)")
    ap.add_argument("--hang-timeout", type=float, default=DEFAULT_HANG_TIMEOUT, metavar="S",
                    help="a node alive but silent for S wall seconds during the mission (beyond "
                         "what a lock-step round may wait for a silent controller) is hung: its "
                         "stacks go to its log, it is killed and --on-node-death applies "
                         "(default %(default)g)")
    ap.add_argument("--compare", action="store_true",
                    help="also fly every baseline offline and add the comparison to report.md")
    ap.add_argument("--evaluation", choices=EVALUATIONS, default="auto",
                    help="C(t) and J_phi(t) after the mission: from every cell (exact), from a seeded sample of "
                         "cells with a 95 %% interval (sampled), or auto: exact while that is cheap "
                         "(default %(default)s)")
    ap.add_argument("--drones-per-process", type=int, default=1, metavar="K",
                    help="run the controllers of K drones in one process (controller_group: "
                         "each still its own node, namespace and parameters); default 1")
    ap.add_argument("--executor", choices=EXECUTORS, default=EXECUTORS[0],
                    help="the nodes' rclpy executor: single_threaded (default) or events "
                         "(rclpy's experimental EventsExecutor: far less overhead per message, "
                         "for large teams)")
    ap.add_argument("--on-node-death", choices=NODE_DEATH_POLICIES, default="stop",
                    help="a node that dies: stop the run with exit 1 (default); restart it (not "
                         "the simulator; the importance node resumes from its checkpoint); or "
                         "continue without it (controllers only: its drone is held still)")
    ap.add_argument("--max-restarts", type=int,
                    help="with --on-node-death restart: restarts per node before the run stops "
                         f"(default {DEFAULT_MAX_RESTARTS})")
    ap.add_argument("--foxglove", type=int, nargs="?", const=DEFAULT_PORT, metavar="PORT",
                    help="serve the run live to Foxglove over a WebSocket on PORT (default "
                         f"{DEFAULT_PORT}; 0: any free port); needs the foxglove-sdk wheel "
                         "(pip install '.[live]'); with --pace 1 to watch it")
    ap.add_argument("--nodes", default="all", metavar="PARTS",
                    help="the parts of the graph this launcher runs: all (default) or a "
                         "comma-separated list of " + ", ".join(NODE_PARTS) + "; the others run "
                         "on other hosts, on the same domain (--domain-id or ROS_DOMAIN_ID); the "
                         "host with the simulator records and writes the results")
    ap.add_argument("--discovery-server", metavar="ADDRESS[:PORT]",
                    help="find the nodes of every host through this Fast DDS discovery server "
                         "(several separated by ';'; port 11811 by default); default: an "
                         "exported ROS_DISCOVERY_SERVER, else discovery on this host only")
    ap.add_argument("--serve-discovery", action="store_true",
                    help="also run the discovery server, on the first --discovery-server "
                         "address (one of this host's), for as long as the run")
    ap.add_argument("--no-report", action="store_true",
                    help="write summary.json and timeseries.csv only: no report.md, figures or "
                         "animation (seconds sooner; for sweeps and scripts)")
    ap.add_argument("--quiet", action="store_true",
                    help="no progress line (the warnings and the result lines still print)")
    args = ap.parse_args(argv)
    overrides = []
    given = options_text({name: value for name, value in (
        ("duration", args.duration), ("timing", args.timing), ("pace", args.pace),
        ("model", args.model)) if value is not None})
    source = str(args.config)
    try:
        params, ros = load_parameters(args.config), load_settings(args.config)
        check_node_sections(args.config)       # what a node would refuse, before it starts
        if given:                       # a problem from here on comes with the options
            source += " with " + given
        if args.duration is not None:
            params = params.replace(duration=args.duration)
            overrides.append(f"control.duration:={args.duration!r}")
        if args.timing is not None:
            ros = ros.replace(timing=args.timing)
            overrides.append(f"ros.timing:={args.timing}")
        if args.pace is not None:
            if ros.timing != "lock_step":
                print(f"angle-coverage-launch: --pace: only with lock_step timing (this run is "
                      f"{ros.timing}: the drones keep their own time)", file=sys.stderr)
                return 2
            ros = ros.replace(pace=args.pace)
            overrides.append(f"ros.pace:={args.pace!r}")
        if args.model is not None:
            params = params.replace(model=args.model)
            overrides.append(f"coverage.model:={args.model}")
        check_mission(params, per_step=recorded_bytes_per_step(params, ros))   # the recorder's too
        if params.importance_map:       # absolute: the nodes need not know the file's folder
            overrides.append(f"target.importance_map:={params.importance_map}")
    except ParameterError as e:
        print(f"angle-coverage-launch: {source}: {e}", file=sys.stderr)
        return 2
    try:
        parts = parse_node_parts(args.nodes)
    except HostsError as e:
        print(f"angle-coverage-launch: --nodes {e}", file=sys.stderr)
        return 2
    if "importance" in parts:           # the one node that writes the checkpoint runs here
        try:
            ros.check_checkpoint_path()
        except ParameterError as e:
            print(f"angle-coverage-launch: {source}: {e}", file=sys.stderr)
            return 2
    discovery, source = args.discovery_server, "--discovery-server"
    if discovery is None and os.environ.get("ROS_DISCOVERY_SERVER", "").strip():
        discovery, source = os.environ["ROS_DISCOVERY_SERVER"].strip(), "ROS_DISCOVERY_SERVER"
    servers = None
    if discovery is not None:
        try:
            servers = parse_discovery_servers(discovery)
        except HostsError as e:
            print(f"angle-coverage-launch: {source} {e}", file=sys.stderr)
            return 2
        discovery = discovery_variable(servers)
    if args.serve_discovery and servers is None:
        print("angle-coverage-launch: --serve-discovery needs --discovery-server ADDRESS[:PORT] "
              "(the address it listens on, one of this host's)", file=sys.stderr)
        return 2
    if args.no_report and args.compare:
        print("angle-coverage-launch: --compare writes its table into report.md: not with "
              "--no-report", file=sys.stderr)
        return 2
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        print(f"angle-coverage-launch: --timeout {args.timeout:g}: must be a finite number of "
              "wall seconds > 0", file=sys.stderr)
        return 2
    if not (math.isfinite(args.hang_timeout) and args.hang_timeout > 0):
        print(f"angle-coverage-launch: --hang-timeout {args.hang_timeout:g}: must be a finite "
              "number of wall seconds > 0", file=sys.stderr)
        return 2
    if args.serve_discovery:
        try:
            discovery_server_command(*servers[0])
        except HostsError as e:
            print(f"angle-coverage-launch: --serve-discovery: {e}", file=sys.stderr)
            return 2
        why = bind_problem(*servers[0], udp=True)
        if why:
            print(f"angle-coverage-launch: --serve-discovery: cannot listen on "
                  f"{servers[0][0]}:{servers[0][1]} ({why}): give one of this host's addresses "
                  "and a free port", file=sys.stderr)
            return 2
    if "simulator" not in parts:
        for flag, given in (("--foxglove", args.foxglove is not None), ("--compare", args.compare)):
            if given:
                print(f"angle-coverage-launch: {flag}: only on the host that runs the simulator "
                      f"(--nodes {args.nodes} has none)", file=sys.stderr)
                return 2
    exported = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if args.domain_id is not None:
        domain, source = args.domain_id, "--domain-id"
    elif exported:
        if not exported.isdigit():
            print(f"angle-coverage-launch: ROS_DOMAIN_ID={exported!r}: must be an integer in "
                  "0..232", file=sys.stderr)
            return 2
        domain, source = int(exported), "ROS_DOMAIN_ID"
    else:
        domain, source = None, "--domain-id"
        if parts != frozenset(NODE_PARTS):
            print(f"angle-coverage-launch: --nodes {args.nodes}: the other parts run on other "
                  "hosts, which must share the domain: give --domain-id (or export "
                  "ROS_DOMAIN_ID)", file=sys.stderr)
            return 2
    if domain is not None and not 0 <= domain <= 232:
        print(f"angle-coverage-launch: {source} {domain}: must be in 0..232", file=sys.stderr)
        return 2
    if args.foxglove is not None:
        if not 0 <= args.foxglove <= 65535:
            print(f"angle-coverage-launch: --foxglove {args.foxglove}: must be a port in "
                  "0..65535", file=sys.stderr)
            return 2
        if not live_view_available():
            print("angle-coverage-launch: --foxglove needs the foxglove-sdk wheel: pip install "
                  "foxglove-sdk (or the package's 'live' extra)", file=sys.stderr)
            return 2
        why = args.foxglove and bind_problem("127.0.0.1", args.foxglove, udp=False)
        if why:
            print(f"angle-coverage-launch: --foxglove {args.foxglove}: cannot listen there "
                  f"({why}): give a free port, or 0 for any", file=sys.stderr)
            return 2
    if args.drones_per_process < 1:
        print(f"angle-coverage-launch: --drones-per-process {args.drones_per_process}: must be "
              ">= 1", file=sys.stderr)
        return 2
    if args.max_restarts is not None and args.on_node_death != "restart":
        print(f"angle-coverage-launch: --max-restarts: only with --on-node-death restart (not "
              f"{args.on_node_death})", file=sys.stderr)
        return 2
    if args.max_restarts is None:
        args.max_restarts = DEFAULT_MAX_RESTARTS
    if args.max_restarts < 0:
        print(f"angle-coverage-launch: --max-restarts {args.max_restarts}: must be >= 0",
              file=sys.stderr)
        return 2
    try:
        used = claim_output_folder(args.out)
    except OutputFolderError as e:
        print(f"angle-coverage-launch: --out {args.out}: {e}", file=sys.stderr)
        return 2
    if domain is None:                  # isolated: a random domain that no mission uses
        domain = free_domain(discovery=discovery)
        if domain is None:
            print("angle-coverage-launch: every domain tried in 100-199 already has a mission "
                  "graph: give --domain-id", file=sys.stderr)
            return 2
    else:
        # another host's parts of this mission may be up already: only this host's clash
        taken = [name for name in mission_nodes_on(domain, discovery=discovery)
                 if part_of(name) in parts]
        if taken:
            print(f"angle-coverage-launch: {source} {domain}: the domain already has a mission "
                  f"graph ({', '.join(taken)}): another run? Give another domain",
                  file=sys.stderr)
            return 2
    # the host with the simulator writes the results: there an earlier run's go, once the
    # run can start
    earlier = (remove_earlier_results(args.out, RUN_FILES + ("mission.mcap",))
               if used and "simulator" in parts else [])
    if earlier and not args.quiet:
        print(f"[launch] removed the earlier run's {', '.join(earlier)} from {args.out}/",
              file=sys.stderr)
    os.environ[EXECUTOR_VARIABLE] = args.executor     # the nodes' processes inherit it
    launcher = MissionLauncher(params, ros, args.config.resolve(), args.out, overrides, domain,
                               record=not args.no_record, timeout=args.timeout, quiet=args.quiet,
                               compare=args.compare, evaluation=args.evaluation,
                               on_node_death=args.on_node_death,
                               max_restarts=args.max_restarts, live_port=args.foxglove,
                               per_process=args.drones_per_process, parts=parts,
                               report=not args.no_report,
                               discovery=discovery,
                               serve_discovery=servers[0] if args.serve_discovery else None,
                               hang_timeout=args.hang_timeout)
    return launcher.run()


if __name__ == "__main__":
    sys.exit(main())

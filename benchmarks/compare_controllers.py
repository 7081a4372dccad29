"""Every controller on the same case, offline: the comparison table of docs/benchmarks.md.

    python benchmarks/compare_controllers.py [--config config/paper.yaml] [--seeds 5]
    (or: make compare)

For each controller (the proposed one, the angle-unaware one of the paper's [16], a lawnmower
survey and a seeded random walk averaged over several seeds): J(end)/J0 and the times to
J <= 0.1 J0 and 0.05 J0, the angle coverage C (fraction of the m cells with exact phi <= 0.1)
at the end and the times to C >= 0.9 and 0.95, the mean phi left over the viewing-angle cells
of the paper's three Fig. 4 points, the distance flown per drone and the minimum distance
between drones.
"""
from __future__ import annotations


from angle_coverage_ros.experiments.arguments import OneLineParser, summary_of, whole
from angle_coverage_ros.paths import default_config
from angle_coverage_ros.experiments.compare import columns, compare
from angle_coverage_ros.report import comparison_table


def main() -> None:
    ap = OneLineParser(prog="compare_controllers.py", description=summary_of(__doc__))
    ap.add_argument("--config", default=str(default_config()))
    ap.add_argument("--seeds", type=whole(1), default=5, help="random-walk seeds to average")
    args = ap.parse_args()
    p = ap.case("--config", args.config)
    print(f"{p.n} drones, {p.duration:g} s, dt = {p.dt:g} s")
    print(comparison_table(compare(p, args.seeds), columns(p)))


if __name__ == "__main__":
    main()

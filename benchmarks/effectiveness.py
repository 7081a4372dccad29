"""Does a new controller beat the best-tuned survey? Every controller over an ensemble of
starts, per case, against the exposure bound.

    python benchmarks/effectiveness.py [--configs config/paper.yaml config/sites/*.yaml]
        [--fast-config config/fast.yaml] [--starts 10] [--duration S] [--sample-size 20000]
        [--out results/effectiveness] [--quick]
    (or: make effectiveness)

For each case (default: config/paper.yaml and every config/sites/*.yaml) and each of the
configured start and --starts seeded random ones: the paper's controller, the fast one
(config/paper.yaml's case with the coverage.* values of --fast-config), the angle-unaware one, and a lawnmower swept over track spacing
and speed (best setting per metric by its median). Metrics: times to J <= 0.05 J0,
J <= 0.02 J0 and C >= 0.95, J/J0 and C at the horizon (C sampled, with its 95 % interval),
minimum pair and wall distances, QP fallbacks, step time; median and worst over the starts,
times also as multiples of the exposure bound. Then the paper's case with drone 1 lost at
10 s, when run_mission supports losses. Writes OUT/effectiveness.md, OUT/summary.json and
OUT/fig_J_<case>.png; two worker processes. A bad option, case file or output folder is
refused before any work, with exit code 2 and one line naming it.
"""
import sys

from angle_coverage_ros.experiments.effectiveness import main

if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:        # between the runs (the runs themselves keep theirs)
        sys.exit("effectiveness.py: interrupted while making the tables: nothing more written")

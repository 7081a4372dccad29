"""What several test files share: the repository, a QP without its closed form, and the
check of a run's report."""
import dataclasses
from pathlib import Path

from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.core.qp import CoverageQP

REPO = Path(__file__).resolve().parents[1]
# How far below d_ca a pair may come: each barrier row holds to the solvers' FEASIBILITY_TOL
# (1e-7), which leaves b_ij at most about 2 tol / barrier_gain below 0 in steady state, some
# 4e-8 m at the shipped barrier_gain 5 (docs/design.md section 4).
DISTANCE_SLACK = 1e-6


def qp_for(solver="quadprog", **kw):
    p = MissionParameters(**kw)
    return dataclasses.replace(CoverageQP.from_parameters(p, solver), closed_form_first=False)


def assert_report(out, summary):
    """The figures exist and are not blank; report.md's numbers are summary.json's."""
    import matplotlib.image as mpimg
    from angle_coverage_ros.report import FIG4, FIG_EXACT, FIGURES
    for name in FIGURES + (FIG4, FIG_EXACT):
        img = mpimg.imread(out / name)
        assert img.shape[0] > 300 and img.shape[1] > 500, name
        assert img[..., :3].std() > 0.05, name          # not a blank canvas
    from PIL import Image
    from angle_coverage_ros.report import MOVIE
    movie = Image.open(out / MOVIE)      # a frame per 0.5 s of mission time, t = 0 included
    assert movie.n_frames == int(round(summary["duration"] / 0.5)) + 1
    text = (out / "report.md").read_text()
    assert f"]({MOVIE})" in text
    assert f"{summary['max_abs_J_error'] / summary['J0']:.2e} J0" in text
    for name in FIGURES + (FIG4, FIG_EXACT):
        assert f"]({name})" in text
    assert f"{summary['corr_u1_Jnear']:.4f}" in text
    assert f"{summary['min_pair_distance']:.6f} m" in text
    assert f"{summary['mean_step_ms']:.3f} ms" in text
    # the J table ends with the mission's end
    assert f"| {summary['duration']:g} | {summary['J_final']:.6g} | {summary['J_final'] / summary['J0']:.4f} |" in text
    # the paper's case's exposure bound (docs/design.md): 19.6 s and 12.1 s
    assert "t(J <= 0.05 J0) >= 19.6 s" in text and "t(C >= 0.95) >= 12.1 s" in text


def node_result(code: int, log_text: str) -> int:
    """A node process's result as the launcher counts it (launcher/supervisor.py): the code
    its result line announced, where it wrote one, else its exit code."""
    from angle_coverage_ros.ros.runtime import announced_result, counted_result
    return counted_result(code, announced_result(log_text))


def until_mission_time(proc, t: float, wall: float = 120.0, with_j: bool = False) -> None:
    """Read the launcher's progress lines on proc.stdout until one says mission time >= t
    (with_j: and J/J0 already heard, so rounds are flown and recorded), at most `wall` s."""
    import re
    import time
    deadline = time.monotonic() + wall
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        flown = re.match(r"\[launch\] t =\s*([0-9.]+) /", line)
        if flown and float(flown.group(1)) >= t and (not with_j or "J/J0" in line):
            return
        assert line or proc.poll() is None, "the launcher exited before mission time " + str(t)


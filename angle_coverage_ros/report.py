"""Figures of a mission in the paper's layout (Figs. 2, 3a, 3b) and a report.md embedding them.

Renders only: both drivers compute what is shown (experiments/compare.py:mission_report) and
call write_report() after writing summary.json, so the figures and the report's numbers come
from the same record. Also the experiments' figures and tables (experiments/compare.py and
experiments/effectiveness.py compute them).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from angle_coverage_ros.analysis.angle_maps import FIG4_POINTS, AngleMaps, point_label
from angle_coverage_ros.analysis.evaluation import SAMPLE_SIZE, compression_error
from angle_coverage_ros.analysis.metrics import near_radius, speed
from angle_coverage_ros.core.field import SquareGrid
from angle_coverage_ros.core.parameters import MissionParameters

PAPER_STEP_MS = 57.9   # the paper's compressed algorithm per time step (i7-8650U)
FIGURES = ("fig2_psi.png", "fig3a_objective.png", "fig3b_speed_vs_jnear.png")
FIG4 = "fig4_angles.png"
FIG_EXACT = "fig_compression_error.png"
MOVIE = "mission.gif"
# every file a run writes into its folder (the launcher adds its recording)
RUN_FILES = ("summary.json", "timeseries.csv", "report.md", MOVIE, FIG4, FIG_EXACT, *FIGURES)


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def fig2_psi(path: Path, rec, params: MissionParameters, grid: SquareGrid) -> None:
    """psi over P at the snapshot times, with the drones, their trails and 2-sigma circles."""
    plt = _pyplot()
    times = sorted(rec.psi_snapshots)
    fig, axes = plt.subplots(1, len(times), figsize=(3.3 * len(times) + 1.2, 3.6),
                             constrained_layout=True, squeeze=False)
    top = max(float(psi.max()) for psi in rec.psi_snapshots.values()) or 1.0
    extent = (grid.x0, grid.x1, grid.y0, grid.y1)
    for ax, t in zip(axes[0], times):
        im = ax.imshow(rec.psi_snapshots[t].T, origin="lower", extent=extent, cmap="jet",
                       vmin=0.0, vmax=top, interpolation="nearest")
        k = int(np.argmin(np.abs(rec.t - t)))
        drawn = []
        for i in range(rec.positions.shape[1]):
            trail = rec.positions[:k + 1, i]
            drawn += ax.plot(trail[:, 0], trail[:, 1], color="white", lw=0.8, alpha=0.9)
            drawn += ax.plot(*rec.positions[k, i], "o", color="white", mec="black", ms=5)
            drawn.append(ax.add_patch(plt.Circle(rec.positions[k, i], near_radius(params.sigma),
                                                 fill=False, color="red", lw=1.4)))
        for artist in drawn:    # clipped to the axes: the layout need not measure each one
            artist.set_in_layout(False)
        ax.set_title(f"t = {t:g} s")
        ax.set_xlabel("x [m]")
        ax.set_xlim(grid.x0, grid.x1)
        ax.set_ylim(grid.y0, grid.y1)
        ax.set_aspect("equal")
    axes[0][0].set_ylabel("y [m]")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.85, label="psi (cells' importance per square)")
    fig.suptitle("Importance psi over the drone field; drones, trails and 2-sigma view circles (red)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig3a_objective(path: Path, rec, J0: float) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), constrained_layout=True)
    ax.plot(rec.t, rec.J, color="tab:blue")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("J [m^3 rad^2]")
    ax.set_xlim(rec.t[0], rec.t[-1])
    ax.set_ylim(0, 1.05 * J0)
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.set_ylim(0, 1.05)
    right.set_ylabel("J / J0")
    ax.set_title(f"Objective J(t): J({rec.t[-1]:g} s) / J0 = {rec.J[-1] / J0:.3f}")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_compression_error(path: Path, rec, J0: float, model: str, worst: float) -> None:
    """J(t) of the run's model beside the exact J_phi(t) along the same trajectory, and the
    difference over J0."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True,
                                      constrained_layout=True, height_ratios=(2, 1))
    top.plot(rec.t, rec.J / J0, color="tab:blue", label=f"J_psi ({model} model)")
    top.plot(rec.t, rec.J_phi / J0, color="tab:orange", ls="--", label="J_phi (exact, same trajectory)")
    top.set_ylabel("J / J0")
    top.set_ylim(0, 1.05)
    top.grid(alpha=0.3)
    top.legend()
    bottom.plot(rec.t, compression_error(rec, J0) * 100, color="tab:red")
    bottom.axhline(0, color="0.5", lw=0.8)
    bottom.set_ylabel("(J_psi - J_phi) / J0 [%]")
    bottom.set_xlabel("t [s]")
    bottom.set_xlim(rec.t[0], rec.t[-1])
    bottom.grid(alpha=0.3)
    top.set_title("What the compression costs: max |J_psi - J_phi| / J0 = "
                  + ("n/a" if worst is None else f"{worst:.2e}"))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig3b_speed_vs_jnear(path: Path, rec, corr) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 3.8), constrained_layout=True)
    ax.plot(rec.t, speed(rec.commands[:, 0]), color="tab:blue", label="|u1|")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|u1| [m/s]", color="tab:blue")
    ax.set_xlim(rec.t[0], rec.t[-1])
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.plot(rec.t, rec.J_near, color="tab:orange", label="J_near")
    right.set_ylabel("J_near [m^3 rad^2]", color="tab:orange")
    c = "n/a" if corr is None else f"{corr:.2f}"
    ax.set_title(f"Drone 1: speed against importance within 2 sigma (Pearson r = {c})")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig4_angles(path: Path, maps: AngleMaps, params: MissionParameters, t_end: float) -> None:
    """phi over (th_h, th_v) at the three points, one row per controller."""
    plt = _pyplot()
    extent = maps.extent_deg
    rows = list(maps.phi)
    fig, axes = plt.subplots(len(rows), len(maps.points), figsize=(13, 2.3 * len(rows) + 0.9),
                             constrained_layout=True, squeeze=False)
    # phi over its own phi(t0): on a weighted site the points start apart
    uniform = len(set(maps.phi0)) == 1
    for r, label in enumerate(rows):
        for c, point in enumerate(maps.points):
            ax = axes[r][c]
            phi = maps.phi[label][c] / (1.0 if uniform else maps.phi0[c])
            im = ax.imshow(phi.T, origin="lower", extent=extent, aspect="auto", cmap="jet",
                           vmin=0.0, vmax=maps.phi0[0] if uniform else 1.0,
                           interpolation="nearest")
            ax.set_title(f"{label}: {point_label(point)}, mean phi {maps.mean[label][c]:.3f}",
                         fontsize=9)
            ax.set_xlabel("theta_h [deg]")
            ax.set_ylabel("theta_v [deg]")
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.9,
                 label="phi" if uniform else "phi / phi(t0)")
    fig.suptitle(f"Importance phi of every viewing angle of three target points at t = {t_end:g} s")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_ensemble_J(path: Path, case: str, dt: float, curves: dict, starts: int,
                   t_bound: float, floor: np.ndarray) -> None:
    """J/J0 over time of an ensemble of starts: per controller (curves: {legend: (median,
    min, max)}, each over the steps) the median and the min-max band, and the exposure
    bound's floor (the least J/J0 any team can reach by t, over the same steps) with the
    region below it shaded."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, (median, low, high) in curves.items():
        t = np.arange(len(median)) * dt
        line, = ax.plot(t, median, label=name)
        ax.fill_between(t, low, high, color=line.get_color(), alpha=0.2)
    t = np.arange(len(floor)) * dt
    ax.plot(t, floor, color="k", ls="--", lw=1,
            label=f"exposure bound: no team below (t(J<=0.05 J0) >= {t_bound:.1f} s)")
    ax.fill_between(t, 1e-9, floor, color="k", alpha=0.08, lw=0)
    ax.axhline(0.05, color="grey", ls=":", lw=1)
    ax.set_yscale("log")
    lowest = min([float(np.min(low)) for _, low, _ in curves.values()] + [float(floor[-1])])
    ax.set_ylim(max(0.5 * lowest, 1e-6), 1.2)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("J / J0")
    ax.set_title(f"{case}: median and min-max over {starts} starts")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def fig_exposure(path: Path, case: str, t: float, panels: list, extent: tuple) -> None:
    """Where the exposure went by time t, one panel per run: (title, exposure / E per square,
    NaN where psi(t0) = 0, and the drones' trails (steps, n, 2)). Red is still to photograph,
    yellow just photographed, green exposure spent past photographing (E = ln(10) / delta)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.3 * len(panels), 4.9), squeeze=False)
    for ax, (title, ratio, trails) in zip(axes[0], panels):
        im = ax.imshow(np.minimum(ratio, 2.0).T, origin="lower", extent=extent, cmap="RdYlGn",
                       vmin=0.0, vmax=2.0)
        for d in range(trails.shape[1]):
            ax.plot(trails[:, d, 0], trails[:, d, 1], color="k", lw=0.6)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("x [m]")
    axes[0][0].set_ylabel("y [m]")
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.85, label="exposure / E (>= 1: photographed)")
    fig.suptitle(f"{case}: each square's exposure at t = {t:.1f} s, from the configured start")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def fig_latency(path: Path, rows: list[dict], noise0: float, latency0: float) -> None:
    """The closest two true drones came against pose latency (noise fixed at noise0) and
    against noise (latency fixed at latency0), per case, with the paper's barrier and the
    derived one; d_ca marked. rows: experiments/latency.py's sweep."""
    plt = _pyplot()
    cases = list(dict.fromkeys(r["case"] for r in rows))
    fig, axes = plt.subplots(len(cases), 2, figsize=(10, 3.4 * len(cases)), squeeze=False)
    sweeps = [r for r in rows if r["barrier"] != "lock_step"]
    for row, case in zip(axes, cases):
        mine = [r for r in sweeps if r["case"] == case]
        for ax, (key, fixed, other, unit) in zip(row, (("latency", noise0, "noise", "ms"),
                                                      ("noise", latency0, "latency", "mm"))):
            for label, style in (("paper", "o-"), ("derived", "s-")):
                pts = sorted((r[key], r["min_pair_distance"]) for r in mine
                             if r["barrier"] == label and r[other] == fixed)
                if pts:
                    x, y = zip(*pts)
                    ax.plot(np.array(x) * 1e3, y, style, label=f"{label} barrier")
            ax.axhline(mine[0]["collision_distance"], color="k", ls="--", lw=1, label="d_ca")
            fixed_text = f"{fixed * 1e3:g} {'mm' if other == 'noise' else 'ms'}"
            ax.set_xlabel(f"pose {key} [{unit}]")
            ax.set_ylabel("closest true pair [m]")
            ax.set_title(f"{case}: {other} {fixed_text}", fontsize=10)
            ax.legend(fontsize=8)
    fig.suptitle("Free-running, emulated drones (0.1 s lag, 50 Hz poses, 5 % lost): worst of "
                 "the seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def latency_markdown(rows: list[dict]) -> str:
    """experiments/latency.py's sweep as a table."""
    out = ["| case | barrier | latency [ms] | noise [mm] | barrier_gain | collision_margin [m] "
           "| closest true pair [m] | furthest outside P [m] | mean J/J0 (median) | "
           "QP fallbacks |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['case']} | {r['barrier']} | {r['latency'] * 1e3:g} | "
                   f"{r['noise'] * 1e3:g} | {r['barrier_gain']:.3g} | "
                   f"{r['collision_margin']:.3g} | {r['min_pair_distance']:.4f} | "
                   f"{r['max_outside_drone_field']:.4f} | {r['J_mean_over_J0']:.3f} | "
                   f"{r['fallbacks']} |")
    return "\n".join(out) + "\n"


def _at(rec, t: float) -> int | None:
    k = int(np.argmin(np.abs(rec.t - t)))
    return k if abs(rec.t[k] - t) < 1e-9 else None


def _fidelity_lines(rec, summary: dict) -> list[str]:
    if getattr(rec, "J_phi", None) is None or summary.get("max_abs_J_error") is None:
        return []
    J0 = summary["J0"]
    model = summary.get("model", "compressed")
    what = ("the compressed psi against the exact phi of all m cells along the same "
            "trajectory" if model == "compressed" else "the exact model against a second, "
            "independent exact pass along its trajectory (0 up to rounding)")
    if summary.get("evaluation") == "sampled":
        return [f"![compression error]({FIG_EXACT})", "",
                f"C and J_phi estimated from {summary['evaluation_sample_size']} cells drawn "
                f"uniformly (seed {summary['evaluation_seed']}) of the m = {summary['m']} "
                "(the sampled evaluation): J_phi("
                f"{rec.t[-1]:g} s) = {summary['J_phi_final']:.6g} +- "
                f"{summary['J_phi_final_half_width']:.2g} ({summary['J_phi_final'] / J0:.4f} "
                f"J0), C = {summary['C_final']:.4f} +- {summary['C_final_half_width']:.4f} "
                "(95 %); max |J - J_phi| = "
                f"{summary['max_abs_J_error'] / J0:.2e} J0 (J_phi's own 95 % half-width: "
                f"{summary['J_phi_final_half_width'] / J0:.2e} J0).", ""]
    return [f"![compression error]({FIG_EXACT})", "",
            f"Fidelity ({what}): J_phi({rec.t[-1]:g} s) = {summary['J_phi_final']:.6g} "
            f"({summary['J_phi_final'] / J0:.4f} J0), max |J - J_phi| = "
            f"{summary['max_abs_J_error']:.3g} = {summary['max_abs_J_error'] / J0:.2e} J0.", ""]


def _bound_lines(bound: dict | None) -> list[str]:
    """The exposure bound (docs/design.md): this run's times against the physical limit."""
    if bound is None:
        return []
    (tj5, _, _), (tj2, _, _), (tc, _, _) = (bound[k] for k in ("t_J_0.05", "t_J_0.02", "t_C_0.95"))
    out = ("Exposure bound (the physical limit: every drone's whole footprint always on "
           f"importance, at most S_max = {bound['S_max']:.4g} squares' or H_max = "
           f"{bound['H_max']:.4g} cells' worth of exposure a second, and each square exposed "
           f"in the cheapest way): t(J <= 0.05 J0) >= {tj5:.1f} s, "
           f"t(J <= 0.02 J0) >= {tj2:.1f} s, t(C >= 0.95) >= {tc:.1f} s.")
    for key, what in (("t_J_0.05", "J <= 0.05 J0"), ("t_J_0.02", "J <= 0.02 J0")):
        _, t, times = bound[key]
        if t is not None:
            out += f" This run: {what} at {t:.1f} s ({times:.2f} x the bound)."
    _, t, times = bound["t_C_0.95"]
    if t is not None:
        out += f" C >= 0.95 at {t:.1f} s ({times:.2f} x)."
    return [out, ""]


def _loss_lines(losses: list[dict]) -> list[str]:
    lost = ", ".join(f"drone {d['drone']} at {d['t']:g} s" for d in losses)
    return [f"Lost: {lost}. Each stays where it was from then on (still an obstacle); every "
            "controller set beside this run in the report loses the same drones at the same "
            "times.", ""]


def _emulated_lines(summary: dict) -> list[str]:
    e = summary["emulator"]
    return [f"Free-running through emulated drones (lag {e['time_constant']:g} s; a pose every "
            f"{e['pose_period']:g} s, {e['latency'] * 1e3:g} ms late, noise {e['noise'] * 1e3:g} "
            f"mm, {e['drop']:.0%} lost): everything below is measured on their true positions. "
            f"Closest true pair over every tick {summary['min_pair_distance']:.4f} m (d_ca "
            f"{summary['collision_distance']:g} m), furthest outside P "
            f"{summary['max_outside_drone_field']:.4f} m, mean J / J0 "
            f"{summary['J_mean_over_J0']:.4f}.", ""]


def distance_text(d: float | None) -> str:
    """The closest pair's distance as the command lines print it."""
    return "n/a (one drone)" if d is None else f"{d:.4f} m"


def step_text(summary: dict) -> str:
    """report.md's compute per step: beside the paper's, unless free-running or paced."""
    step = summary["mean_step_ms"]
    if step is None:
        return "n/a (free-running: each node on its own timer)"
    if summary.get("pace"):
        return (f"{step:.3f} ms, paced at {summary['pace']:g} x real time: a round waits for "
                "its time, so this is not computation (--pace 0 times it)")
    return f"{step:.3f} ms (the paper: {PAPER_STEP_MS} ms)"


def table_times(duration: float) -> list[float]:
    """The times of report.md's J table: the paper's 10, 20, 30, 40 s, every 10 s of a mission
    up to 80 s, its quarters beyond, and its end."""
    times = ([10.0 * k for k in range(1, int(duration // 10.0) + 1)] if duration <= 80.0
             else [duration * k / 4 for k in range(1, 4)])
    return times + ([] if times and abs(times[-1] - duration) < 1e-9 else [duration])


def report_text(rec, summary: dict, maps: AngleMaps | None = None, baselines: str | None = None,
                bound=None, movie: bool = False, beside: str | None = None) -> str:
    J0 = summary["J0"]
    rows = []
    for t in table_times(summary["duration"]):
        k = _at(rec, t)
        if k is not None:
            rows.append(f"| {t:g} | {rec.J[k]:.6g} | {rec.J[k] / J0:.4f} |")
    corr = summary["corr_u1_Jnear"]
    dist = summary["min_pair_distance"]
    driver = summary.get("driver", "offline")
    step_what = ("wall time of one lock-step round of the whole ROS 2 graph" if driver == "ros2"
                 else "controller and importance update, all drones")
    lines = [
        "# Mission report",
        "",
        f"{summary['n']} drones, {summary['duration']:g} s, dt = {summary['dt']:g} s, solver "
        f"{summary['solver']}, {driver} driver. Virtual field: m = {summary['m']} cells of "
        f"A = {summary['A']:.6g}, "
        + ("the exact model (phi on every cell)" if summary.get("model") == "exact"
           else f"compressed onto l = {summary['l']} squares") + f"; J0 = m A = {J0:.6g}.",
        "",
        *(_loss_lines(summary["losses"]) if summary.get("losses") else []),
        *(_emulated_lines(summary) if "emulator" in summary else []),
        *([f"![the mission: psi and the drones]({MOVIE})", ""] if movie else []),
        *(["![psi snapshots](fig2_psi.png)", ""] if rec.psi_snapshots else
          ["(No psi snapshots: an exact-model run through ROS 2 publishes no psi.)", ""]),
        "| t [s] | J | J / J0 |",
        "|---|---|---|",
        *rows,
        "",
        "![J(t)](fig3a_objective.png)",
        "",
        "![speed and J_near](fig3b_speed_vs_jnear.png)",
        "",
        *_fidelity_lines(rec, summary),
        *_bound_lines(bound),
        "| quantity | value |",
        "|---|---|",
        f"| Pearson correlation of \\|u1\\| and J_near | {'n/a' if corr is None else f'{corr:.4f}'} |",
        f"| minimum distance between two drones | {'n/a' if dist is None else f'{dist:.6f} m'} |",
        f"| compute per step ({step_what}) | {step_text(summary)} |",
        "",
    ]
    if maps:
        moved = [f"{point_label(a)} to {point_label(b)}" for a, b in zip(FIG4_POINTS, maps.points)
                 if a != b]
        lines += [f"![viewing angles]({FIG4})", "",
                  "Mean phi over the viewing-angle cells of each point at the end (lower is "
                  "better photographed)" + (
                      f"; the paper's points without importance on this site moved to the "
                      f"nearest target cell with some ({', '.join(moved)}); phi(t0) there: "
                      + ", ".join(f"{v:.4g}" for v in maps.phi0) if moved else "") + ":", "",
                  "| controller | " + " | ".join(point_label(p) for p in maps.points)
                  + " |", "|---" * (len(maps.points) + 1) + "|"]
        for label, per_point in maps.mean.items():
            lines.append(f"| {label} | " + " | ".join(f"{m:.4f}" for m in per_point) + " |")
        lines.append("")
    if beside:
        lines += ["## Beside the other controllers (offline, same start)", "",
                  "This run beside the other angle-aware controller (the fast one beside the "
                  "paper's, the paper's beside the fast one) and the lawnmower, flown offline "
                  "from the same start. C: weighted fraction of the cells with phi <= 0.1 "
                  "phi(t0), for the runs beside this one from a sample of "
                  f"{SAMPLE_SIZE} cells (about +-0.002); t_: first time J <= 0.05 J0 and "
                  "C >= 0.95. One start only: `--compare` adds every baseline, and "
                  "`make effectiveness` compares the controllers over ensembles of starts.", "",
                  beside, ""]
    if baselines:
        lines += ["## Against the baselines (offline, same case)", "",
                  "C: weighted fraction of the cells with exact phi <= 0.1 phi(t0); t_: first "
                  "time J <= 0.1 J0, "
                  "0.05 J0, C >= 0.9, 0.95; phi: mean over each Fig. 4 point's angle cells. "
                  "One start only: the closed loop is chaotic, so compare controllers over "
                  "an ensemble of starts with `make effectiveness`.", "", baselines, ""]
    return "\n".join(lines)


def gif_mission(path: Path, rec, params: MissionParameters, grid: SquareGrid, J0: float, steps,
                frames: list, scale: int | None = None) -> None:
    """An animation of psi over P (jet, 0 to its initial maximum) with the drones, their
    trails and 2-sigma circles, t and J/J0 above: one frame per given step, ten a second.
    Drawn with Pillow on the colour-mapped grid, `scale` pixels a square: a few milliseconds a
    frame, where a matplotlib figure per frame costs a good part of a second. By default 3
    pixels a square, fewer on large fields (about 600 pixels across at most): writing a GIF
    costs in proportion to its pixels."""
    from matplotlib import colormaps
    from PIL import Image, ImageDraw
    cmap = colormaps["jet"]
    top = float(frames[0].max()) or 1.0
    nx, ny = frames[0].shape
    if scale is None:
        scale = max(1, min(3, 600 // max(nx, ny)))
    width, height, bar = nx * scale, ny * scale, 16
    r = near_radius(params.sigma) / grid.cell * scale
    def pixel(x, y):
        return ((x - grid.x0) / grid.cell * scale, bar + height - (y - grid.y0) / grid.cell * scale)

    images = []
    for k, psi in zip(steps, frames):
        k = int(k)
        rgb = (cmap(np.clip(psi.T[::-1] / top, 0.0, 1.0))[..., :3] * 255).astype(np.uint8)
        field = Image.fromarray(rgb).resize((width, height), Image.NEAREST)
        img = Image.new("RGB", (width, height + bar), "white")
        img.paste(field, (0, bar))
        d = ImageDraw.Draw(img)
        for i in range(rec.positions.shape[1]):
            trail = [pixel(*q) for q in rec.positions[:k + 1, i]]
            if len(trail) > 1:
                d.line(trail, fill="white", width=1)
            cx, cy = pixel(*rec.positions[k, i])
            d.ellipse((cx - r, cy - r, cx + r, cy + r), outline="white")
            d.ellipse((cx - 3, cy - 3, cx + 3, cy + 3), fill="white", outline="black")
        d.text((4, 2), f"t = {rec.t[k]:4.1f} s   J/J0 = {rec.J[k] / J0:.3f}", fill="black")
        images.append(img)
    images[0].save(path, save_all=True, append_images=images[1:], duration=100, loop=0)


def write_report(out: Path, rec, summary: dict, params: MissionParameters, grid: SquareGrid,
                 maps: AngleMaps | None = None, baselines: str | None = None, bound=None,
                 frames: tuple | None = None, beside: str | None = None) -> None:
    """DIR/fig2_psi.png, fig3a_objective.png, fig3b_speed_vs_jnear.png, fig4_angles.png (given
    maps: phi over each Fig. 4 point's angles per controller), fig_compression_error.png (when
    rec.J_phi is known) and report.md, with the baseline table (or the short one, beside),
    and the exposure bound when given, and mission.gif (given frames: (steps, psi at each)).
    Renders only: what it shows is computed by the caller."""
    out = Path(out)
    if frames is not None:
        gif_mission(out / MOVIE, rec, params, grid, summary["J0"] or 1.0, *frames)
    if rec.psi_snapshots:
        fig2_psi(out / FIGURES[0], rec, params, grid)
    fig3a_objective(out / FIGURES[1], rec, summary["J0"])
    fig3b_speed_vs_jnear(out / FIGURES[2], rec, summary["corr_u1_Jnear"])
    if getattr(rec, "J_phi", None) is not None:
        fig_compression_error(out / FIG_EXACT, rec, summary["J0"],
                              summary.get("model", "compressed"),
                              summary.get("max_abs_J_error_over_J0"))
    if maps:
        fig4_angles(out / FIG4, maps, params, float(rec.t[-1]))
    (out / "report.md").write_text(report_text(rec, summary, maps, baselines, bound,
                                               movie=frames is not None, beside=beside))


# -- the experiments' tables ---------------------------------------------------------------

def _comparison_cell(v, key) -> str:
    if v is None:
        return "-"
    return f"{v:.1f}" if key.startswith("t_") or key.startswith("flown") else f"{v:.4f}"


def comparison_table(rows: dict[str, dict], columns: tuple[str, ...]) -> str:
    """experiments/compare.py's rows (controller -> {column: value}) as a markdown table."""
    head = "| controller | " + " | ".join(columns) + " |"
    sep = "|---" * (len(columns) + 1) + "|"
    body = ["| " + name + " | " + " | ".join(_comparison_cell(r[k], k) for k in columns) + " |"
            for name, r in rows.items()]
    return "\n".join([head, sep, *body])


# metric key of experiments/effectiveness.py -> its column heading
EFFECTIVENESS_COLUMNS = {
    "t_J_0.05": "t(J<=0.05 J0) [s]", "t_J_0.02": "t(J<=0.02 J0) [s]",
    "t_C_0.95": "t(C>=0.95) [s]", "J_end": "J/J0 end", "C_end": "C end",
    "min_pair": "d_min [m]", "min_wall": "wall_min [m]", "fallbacks": "QP fallbacks",
    "step_ms": "step [ms]",
}


def effectiveness_markdown(summary: dict) -> str:
    """effectiveness.md from experiments/effectiveness.py's summary."""
    st = summary["settings"]
    md = ["# Effectiveness: every controller over an ensemble of starts", "",
          f"Each case flown from its configured start and {st['starts'] - 1} seeded random starts "
          f"(seed {st['seed']}). Cells: median / worst over the starts; times also as a multiple "
          f"of the exposure bound (the physical limit). '-': not reached within the horizon "
          f"(counted as +inf for medians and worst cases). C and J_phi from N = "
          f"{st['sample_size']} sampled cells (one sample for every run).", ""]
    md += [f"Note: {n}" for n in summary["notes"]] + ([""] if summary["notes"] else [])
    for name, cs in summary["cases"].items():
        md += _case_markdown(name, cs)
    md += _loss_markdown(summary["drone_loss"])
    md += ["", f"Wall time {summary['elapsed_seconds']:.0f} s with {st['workers']} worker "
           "processes."]
    return "\n".join(md) + "\n"


def _effectiveness_cell(v, key, bound=None) -> str:
    if v is None or (isinstance(v, float) and math.isinf(v)):
        return "-"
    if key.startswith("t_"):
        return f"{v:.1f}" + (f" ({v / bound:.1f}x)" if bound else "")
    if key == "fallbacks":
        return f"{v:g}"
    if key == "step_ms":
        return f"{v:.2f}"
    return f"{v:.4f}" if key in ("J_end", "C_end") else f"{v:.3f}"


def setting_label(setting) -> str:
    """A lawnmower setting (track spacing, speed) in words."""
    spacing, speed = setting
    return f"spacing {spacing:.2f} m, speed {'box max' if speed is None else f'{speed:g} m/s'}"


def sweep_label(setting) -> str:
    """A map sweep setting (track direction, spacing) in words."""
    angle, spacing = setting
    return (f"tracks at {angle:g} deg, spacing "
            + ("the photographing one" if spacing is None else f"{spacing:.2f} m"))


def _case_markdown(name: str, cs: dict) -> list[str]:
    bound = cs["exposure_bound"]
    keys = list(EFFECTIVENESS_COLUMNS)
    head = "| controller | " + " | ".join(EFFECTIVENESS_COLUMNS[k] for k in keys) + " |"
    lines = [f"## {name} ({len(cs['starts'])} starts, {cs['duration']:g} s)", "",
             f"Exposure bound: S_max = {bound['S_max']:.4g} squares, H_max = "
             f"{bound['H_max']:.4g} cells at ({bound['at'][0]:.3f}, "
             f"{bound['at'][1]:.3f}); t(J<=0.05 J0) >= {bound['t_J_0.05']:.1f} s, "
             f"t(J<=0.02 J0) >= {bound['t_J_0.02']:.1f} s, t(C>=0.95) >= {bound['t_C_0.95']:.1f} s. "
             f"Holding J at that floor photographs C>=0.95 only at "
             f"{bound['t_C_0.95_on_floor']:.1f} s: C sooner needs the densest squares "
             "photographed before J is brought down.", *_teleporting_lines(bound.get("teleporting")),
             "", head, "|---" * (len(keys) + 1) + "|"]

    def row(name, per_key):
        cells = []
        for k in keys:
            s = per_key.get(k)
            if s is None:
                cells.append("")
                continue
            bd = bound.get(k)
            cells.append(f"{_effectiveness_cell(s['median'], k, bd)} / {_effectiveness_cell(s['worst'], k, bd)}")
        return f"| {name} | " + " | ".join(cells) + " |"

    ctl = cs["controllers"]
    for label in ("paper", "fast", "angle_unaware"):
        if label in ctl:
            lines.append(row(label, ctl[label]))
    notes = []
    for survey, title, label, tuned_for in (
            ("best_lawnmower", "lawnmower (best per metric)", setting_label, "t_J_0.05"),
            ("best_map_sweep", "map sweep (best per metric; central plan, no collision rows)",
             sweep_label, "t_C_0.95")):
        best = cs.get(survey)
        if not best:
            continue
        # safety and cost columns: the setting tuned for `tuned_for`
        first = ctl[best[tuned_for]["label"]]
        lines.append(row(title, {k: best.get(k, first[k]) for k in keys}))
        notes += ["", f"Best {title.split(' (')[0]} settings (by median): " + "; ".join(
            f"{EFFECTIVENESS_COLUMNS[k]}: " + (label(v["setting"]) if math.isfinite(v["median"])
                                             else "none reached it")
            for k, v in best.items())
            + f". Other columns: the setting best for {EFFECTIVENESS_COLUMNS[tuned_for]}."]
    lines += notes
    widths = cs.get("lawnmower_C_end_half_width")
    lines += ["", "C's 95 % half-width at the horizon (median over starts): " + ", ".join(
        f"{lab} {ctl[lab]['C_end_half_width']:.4f}" for lab in ctl
        if not lab.startswith(("lawnmower ", "map_sweep "))
    ) + (f", lawnmower settings {widths[0]:.4f}-{widths[1]:.4f}" if widths else "") + "."]
    if cs["fast_over_best_lawnmower"]:
        spans = cs.get("fast_over_best_lawnmower_interval", {})

        def span(k):
            iv = spans.get(k)
            return "" if iv is None else f" ({iv[0]:.2f}-{iv[1]:.2f})"
        lines += ["", "fast median / best lawnmower median, with its 95 % bootstrap interval over "
                  "the starts (the best setting picked again in each resample): " + ", ".join(
                      f"{EFFECTIVENESS_COLUMNS[k]} {'-' if v is None else f'{v:.2f}'}{span(k)}"
                      for k, v in cs["fast_over_best_lawnmower"].items()) + "."]
    lines += ["", f"![J/J0 over time, {name}](fig_J_{name}.png)", ""]
    fig = cs.get("exposure_figure")
    if fig:
        when = ("the fast controller's t(C>=0.95) from the configured start" if fig["reached"]
                else "the horizon: the fast controller did not reach C>=0.95 from the configured start")
        lines += [f"Where the exposure went by t = {fig['t']:.1f} s ({when}): " + "; ".join(
                      f"{r['name']}: {r['photographed']:.1%} of psi(t0) on squares exposed to E, "
                      f"{r['spent']:.0%} of the exposure past E or off the site"
                      for r in fig["runs"]) + ".", "",
                  f"![exposure at t = {fig['t']:.1f} s, {name}]({fig['file']})", ""]
    return lines


def _teleporting_lines(runs: dict | None) -> list[str]:
    """The teleporting greedy reference (analysis/sampled.py), aimed at J and at C."""
    if not runs:
        return []

    def at(t):
        return "not reached" if t is None else f"{t:.1f} s"
    j, c = runs["J"], runs["C"]
    return ["", "Teleporting greedy (a reference: the drones placed anew every dt, d_ca apart, "
            f"no path between places): aimed at J, t(J<=0.05 J0) {at(j['t_J_0.05'])} and "
            f"t(C>=0.95) {at(j['t_C_0.95'])}; aimed at the squares not yet photographed, "
            f"t(C>=0.95) {at(c['t_C_0.95'])} and t(J<=0.05 J0) {at(c['t_J_0.05'])}. What a "
            "flown controller loses beyond these is the path between places."]


def _loss_markdown(loss: dict) -> list[str]:
    if "skipped" in loss:
        return ["", f"Drone loss: skipped ({loss['skipped']})."]
    shorter = (f" (half-way: the {loss['duration']:g} s horizon ends before 10 s)"
               if loss["loss"][1] < 10.0 else "")
    lines = ["", f"## paper, drone {loss['loss'][0]} lost at {loss['loss'][1]:g} s{shorter}", "",
             f"| controller | C({loss['duration']:g}) median / worst |", "|---|---|"]
    for label, s in loss["controllers"].items():
        name = {"lawnmower": lambda: "lawnmower (" + setting_label(loss["lawnmower_setting"]) + ")",
                "map_sweep": lambda: "map sweep (" + sweep_label(loss["map_sweep_setting"]) + ")",
                }.get(label, lambda: label)()
        lines.append(f"| {name} | {s['median']:.4f} / {s['worst']:.4f} |")
    return lines

"""Does a controller beat the best-tuned survey? An ensemble of starts per case, every
controller flown from each, medians and worst cases, each time also as a multiple of the
exposure bound (analysis/sampled.py), which no controller can beat.

The closed loop is chaotic in its start (docs/design.md section 7), so one run per controller is
no comparison: each case is flown from its configured start and from seeded random starts.
The lawnmower is tuned by a sweep of track spacing and speed, its best setting picked per
metric by the median over the ensemble. The map sweep (control/scripted.py: a central plan
over the map's densest squares, without collision rows) is flown along three track
directions, picked likewise: what planning with the map could reach, a reference, not a
goal. C and J_phi come from the sampled estimator, the same cell sample (seed 0) for every
run, so differences between controllers are not sampling noise of different samples.
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from angle_coverage_ros.core.model import check_mission
from angle_coverage_ros.core.parameters import MissionParameters, ParameterError
from angle_coverage_ros.analysis.record import Interrupted, signals_interrupt
from angle_coverage_ros.analysis.sampled import (exposure_bound, photographing_exposure,
                                                 sampled_exact_along, square_exposure,
                                                 teleporting_greedy)
from angle_coverage_ros.core.field import SquareGrid
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import load_importance_map
from angle_coverage_ros.experiments.arguments import OneLineParser, seconds, summary_of, whole
from angle_coverage_ros.experiments.compare import controller_diff, paper_variant
from angle_coverage_ros.report import (effectiveness_markdown, fig_ensemble_J, fig_exposure,
                                       setting_label, sweep_label)
from angle_coverage_ros.analysis.metrics import (first_time, pair_distances, time_to_fraction,
                                                 wall_distances)
from angle_coverage_ros.sim.mission import run_mission

# Track spacings [m] up to where no setting photographs 95 % any more (the planner spreads
# ceil(strip / spacing) tracks evenly over each drone's strip); the widest that still does
# is the best survey for C on two of the three shipped cases, so the sweep must reach past it.
SPACINGS = (0.10, 0.16, 0.22, 0.26, 0.30, 0.34)
SPEEDS = (None, 0.4, 0.3)           # m/s; None: the input box's top speed (0.5 for the paper)
QUICK_LAWNMOWER = ((0.2, None),)     # tracks 2 sigma apart at top speed
MAP_SWEEP_ANGLES = ((0.0, None), (45.0, None), (90.0, None))   # track directions [deg]
QUICK_MAP_SWEEP = ((90.0, None),)
LOSS = (1, 10.0)                     # drone 1 lost at 10 s
START_CLEARANCE = 0.1                # random starts at least d_ca + this apart [m]

# metric key -> which is better ("min" or "max"); headings: report.EFFECTIVENESS_COLUMNS
METRICS = {"t_J_0.05": "min", "t_J_0.02": "min", "t_C_0.95": "min", "J_end": "min",
           "C_end": "max", "min_pair": "max", "min_wall": "max", "fallbacks": "min",
           "step_ms": "min"}
TIMES = ("t_J_0.05", "t_J_0.02", "t_C_0.95")
TUNED = ("t_J_0.05", "t_J_0.02", "t_C_0.95", "J_end", "C_end")   # surveys picked per metric
SURVEYS = ("lawnmower", "map_sweep")    # run_mission's keyword for a setting is the name


@dataclass(frozen=True)
class Case:
    name: str
    params: MissionParameters
    fast: MissionParameters | None      # the case with the fast controller's coverage values


@dataclass(frozen=True)
class ControllerEntry:
    label: str
    make_params: Callable[[Case], MissionParameters | None]    # None: skip this entry
    controller: str                                          # run_mission's controller name


CONTROLLER_TABLE = (
    ControllerEntry("paper", lambda c: c.params, "proposed"),
    ControllerEntry("fast", lambda c: c.fast, "proposed"),
    ControllerEntry("angle_unaware", lambda c: c.params, "angle_unaware"),
    ControllerEntry("lawnmower", lambda c: c.params, "lawnmower"),   # swept over settings
    ControllerEntry("map_sweep", lambda c: c.params, "map_sweep"),   # swept over directions
)


def random_starts(params: MissionParameters, count: int, seed: int = 0,
                  clearance: float = START_CLEARANCE, tries: int = 10000) -> np.ndarray:
    """(count, n, 2) starts, uniform inside the geofence (P shrunk by its margin), drones
    pairwise >= d_ca + clearance apart: rejection sampling, drone by drone, from
    default_rng(seed)."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = params.geofence()
    need = params.barrier_distance() + clearance
    out = np.zeros((count, params.n, 2))
    for c in range(count):
        for _ in range(tries):
            pts: list[np.ndarray] = []
            for _ in range(tries):
                p = rng.uniform((x0, y0), (x1, y1))
                if all(np.hypot(*(p - q)) >= need for q in pts):
                    pts.append(p)
                    if len(pts) == params.n:
                        break
            if len(pts) == params.n:
                out[c] = pts
                break
        else:
            raise ValueError(f"no {params.n} starts {need:g} m apart fit in the geofence")
    return out


def fly(task: dict) -> dict:
    """One run and its metrics (a worker process's unit of work)."""
    p: MissionParameters = task["params"]
    kwargs = dict(task.get("kwargs", {}))
    rec, info = run_mission(p, duration=task["duration"], controller=task["controller"], **kwargs)
    J0 = info["J0"]
    s = sampled_exact_along(p.replace(duration=task["duration"]), rec.positions,
                            sample_size=task["sample_size"], seed=0, weights=load_importance_map(p))
    d = pair_distances(rec.positions).min()
    steps = rec.step_seconds[:-1] if len(rec.step_seconds) > 1 else rec.step_seconds
    return {
        "key": task["key"],
        "t_J_0.05": time_to_fraction(rec.t, rec.J, J0, 0.05),
        "t_J_0.02": time_to_fraction(rec.t, rec.J, J0, 0.02),
        "t_C_0.95": first_time(rec.t, s.C >= 0.95),
        "J_end": float(rec.J[-1] / J0),
        "C_end": float(s.C[-1]), "C_end_half_width": float(s.C_half_width[-1]),
        "J_phi_end": float(s.J_phi[-1] / J0), "J_phi_end_half_width": float(s.J_phi_half_width[-1] / J0),
        "min_pair": float(d) if math.isfinite(d) else None,
        "min_wall": float(wall_distances(rec.positions, p).min()),
        "fallbacks": int(rec.fallbacks),
        "step_ms": float(steps.mean() * 1e3),
        "J_over_J0": (rec.J / J0).tolist(),
        **({"positions": rec.positions} if task.get("keep_positions") else {}),
    }


def _value(v):
    """A metric as a number for ordering: an unreached time (None) is +inf."""
    return math.inf if v is None else float(v)


def stats(values: list, better: str) -> dict:
    """Median and worst over the ensemble; None (unreached) counts as +inf."""
    x = np.array([_value(v) for v in values])
    worst = x.max() if better == "min" else x.min()
    med = float(np.median(x))
    return {"median": med, "worst": float(worst), "values": list(values)}


def _json_num(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def main(argv: list[str] | None = None) -> dict:
    from angle_coverage_ros.paths import share_dir
    root = share_dir()
    ap = OneLineParser(prog="effectiveness.py", description=summary_of(__doc__))
    ap.add_argument("--configs", nargs="+", default=None,
                    help="case parameter files (default: config/paper.yaml and config/sites/*.yaml)")
    ap.add_argument("--fast-config", default=str(root / "config" / "fast.yaml"),
                    help="the fast controller's companion of config/paper.yaml")
    ap.add_argument("--starts", type=whole(0), default=None,
                    help="seeded random starts besides the configured one (10)")
    ap.add_argument("--seed", type=whole(0), default=0, help="seed of the random starts")
    ap.add_argument("--duration", type=seconds, default=None,
                    help="mission length (default: each case's)")
    ap.add_argument("--sample-size", type=whole(1), default=20000,
                    help="cells sampled for C and J_phi")
    ap.add_argument("--out", default="results/effectiveness")
    ap.add_argument("--workers", type=whole(1), default=2)
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 2 starts, one lawnmower setting, 10 s")
    args = ap.parse_args(argv)
    starts = args.starts if args.starts is not None else (2 if args.quick else 10)
    duration = args.duration if args.duration is not None else (10.0 if args.quick else None)
    settings = {"lawnmower": QUICK_LAWNMOWER if args.quick else
                tuple((a, b) for a in SPACINGS for b in SPEEDS),
                "map_sweep": QUICK_MAP_SWEEP if args.quick else MAP_SWEEP_ANGLES}
    paper_path = root / "config" / "paper.yaml"
    configs = [Path(c) for c in args.configs] if args.configs else (
        [paper_path] + sorted((root / "config" / "sites").glob("*.yaml")))
    fits = duration is None            # else checked below at --duration
    loaded = {path: ap.case("--configs", path, fits) for path in configs}   # before any work
    paper = ap.case("the paper's case", paper_path, fits)
    fast = ap.case("--fast-config", args.fast_config, fits)
    if not controller_diff(paper, fast):    # its "fast" rows would be the paper's controller's
        ap.refuse("--fast-config", args.fast_config, "its controller is the paper's (no "
                  "coverage.* value nor control.solver differs from config/paper.yaml's): give "
                  "one that differs, as config/fast.yaml")
    if duration is not None:           # --duration against every case
        for path, p in loaded.items():
            if duration < p.dt:
                ap.refuse("--duration", f"{duration:g}", f"must be at least one control step "
                          f"(control.dt = {p.dt:g} s of {path})")
            try:                        # each worker flies one run at a time
                check_mission(p.replace(duration=duration))
            except ParameterError as e:
                ap.refuse("--duration", f"{duration:g}", f"{e} ({path})")
    out = ap.folder("--out", args.out)
    (out / "interrupted_runs.json").unlink(missing_ok=True)      # an earlier run's
    notes: list[str] = []

    def note(msg):
        notes.append(msg)
        print("note:", msg, flush=True)

    diff = controller_diff(paper, fast)
    print(f"fast: config/paper.yaml with {diff} (from {args.fast_config})")

    cases = []
    for path in configs:
        p = paper_variant(loaded[path])   # the paper's controller there
        name = "paper" if Path(path).resolve() == paper_path.resolve() else Path(path).stem
        cases.append(Case(name, p, p.replace(**diff)))

    tasks, meta = [], {}
    for case in cases:
        d = case.params.duration if duration is None else duration
        rs = random_starts(case.params, starts, args.seed)
        start_sets = [case.params.initial_positions_array()] + list(rs)
        model, info = ImportanceGrid.from_parameters(case.params)     # psi(t0), once a case
        meta[case.name] = {"duration": d, "starts": [s.tolist() for s in start_sets],
                           "psi0": model.psi,
                           "bound": exposure_bound(case.params, model.psi, info["J0"] / info["A"])}
        for k, s in enumerate(start_sets):
            for entry in CONTROLLER_TABLE:
                p = entry.make_params(case)
                if p is None:
                    continue
                p = p.replace(initial_positions=tuple(s.reshape(-1)))
                runs = ([(entry.label, {})] if entry.controller not in SURVEYS else
                        [(f"{entry.label} {i}", {entry.controller: st})
                         for i, st in enumerate(settings[entry.controller])])
                for label, kw in runs:
                    tasks.append({"key": (case.name, label, k), "params": p, "duration": d,
                                  "controller": entry.controller, "kwargs": kw,
                                  "sample_size": args.sample_size, "keep_positions": k == 0})
    t_start = time.perf_counter()
    results = _run_all(tasks, args.workers, t_start, starts + 1, out)
    by_key = {r["key"]: r for r in results}

    summary = {"settings": {"starts": starts + 1, "seed": args.seed, "sample_size": args.sample_size,
                            "workers": args.workers,
                            "lawnmower_settings": [list(s) for s in settings["lawnmower"]],
                            "map_sweep_settings": [list(s) for s in settings["map_sweep"]],
                            "fast_controller_diff": diff, "unreached": "null in values, +inf in median/worst"},
               "notes": notes, "cases": {}}
    for case in cases:
        cs = _case_summary(case, meta[case.name], by_key, settings)
        summary["cases"][case.name] = cs
        curves = _curves(case, cs, meta[case.name], by_key)
        steps = len(next(iter(curves.values()))[0])
        fig_ensemble_J(out / f"fig_J_{case.name}.png", case.name, case.params.dt, curves,
                       len(meta[case.name]["starts"]), cs["exposure_bound"]["t_J_0.05"],
                       meta[case.name]["bound"].J_floor(np.arange(steps) * case.params.dt))
        cs["exposure_figure"] = _exposure_figure(out, case, cs, by_key, meta[case.name],
                                                 Path(args.fast_config).name)

    def write_tables():
        summary["elapsed_seconds"] = time.perf_counter() - t_start
        text = effectiveness_markdown(summary)
        (out / "effectiveness.md").write_text(text)
        (out / "summary.json").write_text(json.dumps(_jsonable(summary), indent=2) + "\n")
        return text

    summary["drone_loss"] = {"skipped": "not flown yet"}
    write_tables()                      # kept if the drone-loss runs are interrupted
    summary["drone_loss"] = _loss_case(cases, meta, summary, settings, args, t_start)
    print(write_tables())
    return summary


def _run_all(tasks: list[dict], workers: int, t_start: float, per_case: int,
             folder: Path) -> list[dict]:
    """fly() every task, on `workers` processes. SIGINT or SIGTERM stops the workers, writes
    the runs finished so far to folder/interrupted_runs.json and exits 128 + its number."""
    total = len(tasks)
    out = []
    pool = None
    with signals_interrupt():
        try:
            if workers <= 1:
                it = map(fly, tasks)
            else:            # Ctrl-C reaches the whole process group: the workers leave it here
                pool = mp.get_context("spawn").Pool(workers, initializer=signal.signal,
                                                    initargs=(signal.SIGINT, signal.SIG_IGN))
                it = pool.imap_unordered(fly, tasks)
            for i, r in enumerate(it, 1):
                out.append(r)
                case, label, k = r["key"]
                print(f"[{time.perf_counter() - t_start:6.1f} s] {i}/{total}  {case}  start "
                      f"{k + 1}/{per_case}  {label}", flush=True)
        except Interrupted as e:
            if pool is not None:
                pool.terminate()
                pool.join()
            kept = folder / "interrupted_runs.json"
            metrics = [{k: v for k, v in r.items() if k != "positions"} for r in out]
            kept.write_text(json.dumps(_jsonable(metrics), indent=2) + "\n")
            print(f"effectiveness.py: interrupted after {len(out)} of the {total} runs of this "
                  f"stage: their metrics are in {kept} (a stage's tables need all of its runs)",
                  file=sys.stderr)
            raise SystemExit(e.exit_code) from None
        if pool is not None:
            pool.close()
            pool.join()
    return out


def _labels(case_name: str, by_key: dict) -> list[str]:
    seen = []
    for (c, label, _) in by_key:
        if c == case_name and label not in seen:
            seen.append(label)
    return seen


def _case_summary(case: Case, meta: dict, by_key: dict, settings) -> dict:
    b = meta["bound"]
    n_starts = len(meta["starts"])
    bound = {"H_max": b.H_max, "at": list(b.at), "S_max": b.S_max, "t_J_0.05": b.t_J(0.05),
             "t_J_0.02": b.t_J(0.02), "t_C_0.95": b.t_C(0.95),
             "t_C_0.95_on_floor": b.t_C_on_floor(0.95),
             "teleporting": {aim: teleporting_greedy(case.params, aim, meta["psi0"],
                                                     horizon=meta["duration"])
                             for aim in ("J", "C")}}
    ctl = {}
    for label in _labels(case.name, by_key):
        runs = [by_key[(case.name, label, k)] for k in range(n_starts)]
        ctl[label] = {key: stats([r[key] for r in runs], METRICS[key]) for key in METRICS}
        ctl[label]["C_end_half_width"] = float(np.median([r["C_end_half_width"] for r in runs]))
    best = {name: _best_setting(ctl, name, settings[name]) for name in SURVEYS}
    lawn = [lab for lab in ctl if lab.startswith("lawnmower ")]
    ratio, interval = {}, {}
    if "fast" in ctl and best["lawnmower"]:
        for key in TIMES:
            f, lm = ctl["fast"][key]["median"], best["lawnmower"][key]["median"]
            ratio[key] = f / lm if math.isfinite(f) and math.isfinite(lm) else None
            interval[key] = ratio_interval(ctl["fast"][key]["values"],
                                           [ctl[lab][key]["values"] for lab in lawn])
    widths = [ctl[lab]["C_end_half_width"] for lab in lawn]
    return {"duration": meta["duration"], "starts": meta["starts"], "exposure_bound": bound,
            "controllers": ctl, "best_lawnmower": best["lawnmower"],
            "best_map_sweep": best["map_sweep"], "fast_over_best_lawnmower": ratio,
            "fast_over_best_lawnmower_interval": interval,
            "lawnmower_C_end_half_width": [min(widths), max(widths)] if widths else None}


def ratio_interval(fast: list, surveys: list[list], resamples: int = 2000,
                   seed: int = 0) -> tuple[float, float] | None:
    """95 % bootstrap interval of median(fast) / min over the survey settings of their
    median: the starts resampled with replacement (each start's runs kept together, so the
    comparison stays paired) and the best setting picked again in each resample, since the
    pick is part of what is measured. None when a resample leaves a median unreached."""
    f = np.array([_value(v) for v in fast])
    lm = np.array([[_value(v) for v in values] for values in surveys])
    draws = np.random.default_rng(seed).integers(0, len(f), size=(resamples, len(f)))
    num = np.median(f[draws], axis=1)
    den = np.median(lm[:, draws], axis=2).min(axis=0)
    if not (np.isfinite(num).all() and np.isfinite(den).all()):
        return None
    low, high = np.percentile(num / den, [2.5, 97.5])
    return float(low), float(high)


def _best_setting(ctl: dict, name: str, settings) -> dict:
    """Per tuned metric, the setting of survey `name` with the best median, and its stats."""
    runs = [lab for lab in ctl if lab.startswith(name + " ")]
    best = {}
    for key in TUNED if runs else ():
        sign = 1 if METRICS[key] == "min" else -1
        pick = min(runs, key=lambda lab: sign * ctl[lab][key]["median"])
        best[key] = {"label": pick, "setting": list(settings[int(pick.split()[1])]),
                     **ctl[pick][key]}
    return best


def _curves(case: Case, cs: dict, meta: dict, by_key: dict) -> dict:
    """{legend: (median, min, max) of J/J0 over the starts, each (steps + 1,)} for the figure:
    the angle-aware controllers, the angle-unaware one and the lawnmower setting best for
    t(J <= 0.05 J0)."""
    n_starts = len(meta["starts"])
    show = {lab: lab for lab in ("paper", "fast", "angle_unaware") if lab in cs["controllers"]}
    if cs["best_lawnmower"]:
        best = cs["best_lawnmower"]["t_J_0.05"]
        show[best["label"]] = "lawnmower (" + setting_label(best["setting"]) + ")"
    if cs["best_map_sweep"]:
        best = cs["best_map_sweep"]["t_C_0.95"]
        show[best["label"]] = "map sweep (" + sweep_label(best["setting"]) + ")"
    out = {}
    for label, name in show.items():
        J = np.array([by_key[(case.name, label, k)]["J_over_J0"] for k in range(n_starts)])
        out[name] = (np.median(J, axis=0), J.min(axis=0), J.max(axis=0))
    return out


def _exposure_figure(out: Path, case: Case, cs: dict, by_key: dict, meta: dict,
                     fast_name: str) -> dict | None:
    """fig_exposure_<case>.png from the configured start at the fast controller's t(C >= 0.95)
    there (the horizon if unreached): the fast controller, the lawnmower and the map sweep
    settings best for t(C >= 0.95); and per run the share of psi(t0) photographed and of the
    exposure spent past E or on squares without importance."""
    if "fast" not in cs["controllers"]:
        return None
    p = case.params
    reached = by_key[(case.name, "fast", 0)]["t_C_0.95"]
    t = meta["duration"] if reached is None else reached
    steps = int(round(t / p.dt))
    runs = [("fast", "fast", fast_name)]
    for survey, title, label in (("best_lawnmower", "lawnmower", setting_label),
                                 ("best_map_sweep", "map sweep", sweep_label)):
        if cs[survey]:
            best = cs[survey]["t_C_0.95"]
            runs.append((best["label"], title, label(best["setting"])))
    psi0 = meta["psi0"]
    site, E = psi0 > 0, photographing_exposure(p.delta)
    panels, rows = [], []
    for key, name, setting in runs:
        positions = by_key[(case.name, key, 0)]["positions"]
        e = square_exposure(p, positions, steps)
        spent = (np.maximum(e - E, 0.0)[site].sum() + e[~site].sum()) / max(e.sum(), 1e-300)
        rows.append({"name": f"{name} ({setting})", "photographed":
                     float(psi0[e >= E].sum() / psi0.sum()), "spent": float(spent)})
        panels.append((f"{name}\n{setting}\n{rows[-1]['photographed']:.1%} photographed, "
                       f"{spent:.0%} spent past E", np.where(site, e / E, np.nan),
                       positions[:steps + 1]))
    grid = SquareGrid.from_parameters(p)
    extent = (grid.x0, grid.x0 + grid.nx * grid.cell, grid.y0, grid.y0 + grid.ny * grid.cell)
    name = f"fig_exposure_{case.name}.png"
    fig_exposure(out / name, case.name, t, panels, extent)
    return {"t": t, "reached": reached is not None, "file": name, "runs": rows}


def _loss_case(cases, meta, summary, settings, args, t_start) -> dict:
    """The paper's case with drone LOSS[0] lost at LOSS[1] s (or half-way through a shorter
    horizon): C at the horizon of paper, fast
    and the setting of each survey best for C at the horizon, over the same starts."""
    case = next((c for c in cases if c.name == "paper"), None)
    if case is None:
        return {"skipped": "no paper case"}
    cs = summary["cases"]["paper"]
    m = meta["paper"]
    entries = [("paper", case.params, "proposed", {})]
    if case.fast is not None:
        entries.append(("fast", case.fast, "proposed", {}))
    for name in SURVEYS:
        if cs[f"best_{name}"]:
            st = tuple(cs[f"best_{name}"]["C_end"]["setting"])
            entries.append((name, case.params, name, {name: st}))
    # a horizon that ends first (--quick, --duration) loses the drone half-way instead
    dt = case.params.dt
    loss = LOSS if LOSS[1] < m["duration"] else (LOSS[0], round(m["duration"] / 2 / dt) * dt)
    tasks = []
    for k, s in enumerate(m["starts"]):
        for label, p, ctl, kw in entries:
            tasks.append({"key": ("paper, drone lost", label, k),
                          "params": p.replace(initial_positions=tuple(np.ravel(s))),
                          "duration": m["duration"], "controller": ctl,
                          "kwargs": {**kw, "losses": [loss]}, "sample_size": args.sample_size})
    res = {r["key"]: r for r in _run_all(tasks, args.workers, t_start, len(m["starts"]),
                                         Path(args.out))}
    out = {"loss": list(loss), "duration": m["duration"], "controllers": {}}
    for label, *_ in entries:
        vals = [res[("paper, drone lost", label, k)]["C_end"] for k in range(len(m["starts"]))]
        out["controllers"][label] = stats(vals, "max")
    for name in SURVEYS:
        if cs[f"best_{name}"]:
            out[f"{name}_setting"] = cs[f"best_{name}"]["C_end"]["setting"]
    return out


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return _json_num(float(x))
    if isinstance(x, np.integer):
        return int(x)
    return x


if __name__ == "__main__":
    main(sys.argv[1:])

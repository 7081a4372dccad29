"""What a ROS run leaves behind: summary.json, timeseries.csv, the figures and report.md, from
what the launcher's recorder heard (launcher/heard.py) decoded into a MissionRecord."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

from angle_coverage_ros.analysis.record import Interrupted, write_outputs
from angle_coverage_ros.analysis.summary import build_summary, write_without_evaluation
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.experiments.compare import mission_report
from angle_coverage_ros.report import distance_text
from angle_coverage_ros.launcher.decode import RunDecoder, qp_fallbacks, traffic, true_positions
from angle_coverage_ros.launcher.heard import Heard
from angle_coverage_ros.ros.settings import RosSettings


class RunResults:
    """Writes one run's results into `out`. driver: what the launcher knows of the run
    (restarts, nodes lost, domain, wall times, recording), merged into summary.json."""

    def __init__(self, params: MissionParameters, ros: RosSettings, out: Path, info: dict,
                 grid_view, say: Callable[..., None], evaluation: str = "auto",
                 report: bool = True, compare: bool = False):
        self.params, self.ros, self.out, self.info = params, ros, out, info
        self.grid_view, self.say = grid_view, say
        self.evaluation, self.report, self.compare = evaluation, report, compare
        self.said_interrupted = False   # an interrupted write said what it kept

    def flown_so_far(self, heard: Heard, decoder: RunDecoder, driver: dict, why: str) -> None:
        """The mission ended before its end (why: "interrupted" by a signal, "timed out", or
        "stopped" by a node's death): summary.json and timeseries.csv of the rounds flown
        (lock-step; free-running: the control steps the true poses cover), marked with why
        under its own key; no figures and no after-mission pass, so the stop stays quick."""
        if self.ros.timing == "lock_step":
            decoder.decode(heard.raw, heard.classes)
            steps = decoder.rounds_complete() - 1
        else:
            from angle_coverage_ros.sim.free_running import emulator_tick
            tick, per_step = emulator_tick(self.params.dt)
            positions = true_positions(heard.raw, None, round(tick * 1e9))
            steps = (len(positions) - 1) // per_step
        if steps < 1:
            self.say(f"[launch] {why} before the first step was flown: no summary written",
                     err=True)
            return
        p = self.params.replace(duration=round(steps * self.params.dt, 12))
        if self.ros.timing == "lock_step":
            rec = decoder.mission_record(steps)
        else:
            from angle_coverage_ros.sim.free_running import record_along
            rec, _ = record_along(p, positions[:steps * per_step + 1:per_step],
                                  qp_fallbacks(heard.raw)[0])
        driver = {**driver, why.replace(" ", "_"): "while flying", "rounds_flown": steps + 1,
                  "planned_duration": self.params.duration}
        write_without_evaluation(self.out, rec, self.info, p, driver)
        self.say(f"[launch] {why} at t = {steps * p.dt:g} s: wrote summary.json and "
                 f"timeseries.csv of the {steps + 1} rounds flown to {self.out}/", err=True)

    def free_running(self, heard: Heard, ticks: int, driver: dict) -> None:
        """The emulated drones' truth (/true_poses, every tick) as a mission record: J of psi
        along the true positions at t = k dt, the closest approach and any excursion out of
        P over every tick; then summary.json, timeseries.csv and the figures, as lock-step."""
        from angle_coverage_ros.ros.interface import pose_topic
        from angle_coverage_ros.sim.free_running import (closeness_warning, emulator_tick,
                                                         record_along, safety_summary)
        p, ros = self.params, self.ros
        positions = true_positions(heard.raw, ticks)
        fallbacks, examples = qp_fallbacks(heard.raw)
        rec, _ = record_along(p, positions[::emulator_tick(p.dt)[1]], fallbacks)
        rec.fallback_reasons = examples
        driver = {**safety_summary(positions, p), "positions": "true (/true_poses)",
                  "emulator": {k.split(".")[-1]: v for k, v in ros.to_dict().items()
                               if k.startswith("ros.emulator.")},
                  "poses_published": [heard.count(pose_topic(ros, i + 1)) for i in range(p.n)],
                  **driver}
        summary = self.write(rec, driver)
        self.say(f"[launch] free-running, true positions: J({p.duration:g}) / J0 = "
                 f"{summary['J_final_over_J0']:.4f}, mean J / J0 = "
                 f"{summary['J_mean_over_J0']:.4f}, min pair distance "
                 f"{distance_text(summary['min_pair_distance'])}, "
                 f"furthest outside P {summary['max_outside_drone_field']:.4f} m; wrote "
                 f"{self.out}/")
        warning = closeness_warning(summary, p)
        if warning:
            self.say(f"[launch] warning: {warning}", err=True)

    def lock_step(self, heard: Heard, decoder: RunDecoder, driver: dict, peak_rss: int) -> None:
        from angle_coverage_ros.analysis.evaluation import evaluation_said
        from angle_coverage_ros.ros.interface import CLOCK_TOPIC, TEAM_STATUS_TOPIC
        p = self.params
        decoder.decode(heard.raw, heard.classes)
        rec = decoder.mission_record()
        # from each controller's /diagnostics
        rec.fallbacks, rec.fallback_reasons = qp_fallbacks(heard.raw)
        if not rec.psi_snapshots and p.model == "compressed" and self.report:
            # ros.controller_input sums: psi never travelled; decayed along the flown
            # positions as the importance node did, for the figures
            from angle_coverage_ros.sim.free_running import record_along
            rec.psi_snapshots = record_along(p, rec.positions)[0].psi_snapshots
        self.say("[launch] " + evaluation_said(p, len(rec.positions), self.evaluation,
                                               self.info["m"]))
        # the graph's rounds: from the simulator's first /clock to its final status, as the
        # recorder received them (mission_wall_seconds adds the launcher's own bookkeeping)
        rounds = heard.raw[TEAM_STATUS_TOPIC][-1][1] - heard.raw[CLOCK_TOPIC][0][1]
        driver = {**driver, "held_steps": heard.held_steps(),
                  "rounds_without_psi": decoder.rounds_without_psi,
                  "rounds_wall_seconds": rounds,
                  "realtime_factor": p.duration / rounds if rounds else None,
                  "pace": self.ros.pace,
                  **traffic(heard.raw, int(round(p.duration / p.dt)) + 1, peak_rss)}
        summary = self.write(rec, driver)
        self.say(f"[launch] J({p.duration:g}) / J0 = {summary['J_final_over_J0']:.4f}, min pair "
                 f"distance {distance_text(summary['min_pair_distance'])}, {rounds:.2f} s of rounds "
                 f"for {p.duration:g} s ({summary['realtime_factor']:.1f} x real time); wrote "
                 f"{self.out}/")

    def write(self, rec, driver: dict) -> dict:
        """summary.json, timeseries.csv, the figures and report.md of a record; the summary."""
        try:
            summary = build_summary(rec, self.info, self.params, evaluation=self.evaluation,
                                    driver=driver, progress=self.evaluation_progress())
        except Interrupted:                 # keep the flight, without C
            write_without_evaluation(self.out, rec, self.info, self.params,
                                     {**driver, "interrupted": "while evaluating C"})
            self.say("[launch] interrupted while evaluating C: wrote summary.json and "
                     f"timeseries.csv of the whole mission (no C) to {self.out}/", err=True)
            self.said_interrupted = True
            raise
        write_outputs(self.out, rec, summary)
        if not self.report:
            return summary
        if self.compare:
            self.say("[launch] flying every baseline offline for report.md (about a minute)")
        else:
            self.say("[launch] the figures and report.md, flying the angle-unaware controller "
                     "for Fig. 4, the other angle-aware controller and the lawnmower offline "
                     "beside this run")
        try:
            mission_report(self.out, rec, summary, self.params, self.grid_view.grid,
                           baselines=self.compare)
        except Interrupted:
            self.say("[launch] interrupted while making report.md: summary.json and "
                     f"timeseries.csv are in {self.out}/, report.md (and some figures) not",
                     err=True)
            self.said_interrupted = True
            raise
        return summary


    def evaluation_progress(self):
        """A line every 5 wall seconds of the exact pass along the trajectory."""
        from angle_coverage_ros.sim.mission import ProgressLine
        line = ProgressLine("launch", every=5.0, quantity="C")
        return lambda t, end, C: line.write_if_due(t, end, C, self.say)


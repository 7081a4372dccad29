"""What both command lines refuse before any work: an output folder that cannot be written or
that another run is writing, and a duration that is not a whole number of steps. Each exits 2
with one line naming the argument or key."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from angle_coverage_ros.analysis.record import claim_output_folder

COMMANDS = {"sim": "angle_coverage_ros.sim.cli", "launch": "angle_coverage_ros.launcher"}


def run(which, *args):
    return subprocess.run([sys.executable, "-m", COMMANDS[which], "--duration", "1", *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("which", list(COMMANDS))
def test_an_output_folder_below_a_file_is_refused_at_once(tmp_path, which):
    (tmp_path / "file").write_text("x")
    proc = run(which, "--out", str(tmp_path / "file" / "out"))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--out" in lines[0] and "cannot write there" in lines[0]
    assert "Traceback" not in proc.stderr and "[launch] t =" not in proc.stdout


@pytest.mark.parametrize("which", list(COMMANDS))
def test_an_output_folder_in_use_is_refused(tmp_path, which):
    out = tmp_path / "out"
    claim_output_folder(out)                    # this process is "the other run"
    proc = run(which, "--out", str(out))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"in use by another run (pid {os.getpid()})" in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == [".lock"]     # nothing of the second run


def test_a_duration_off_the_step_grid_is_refused(tmp_path):
    proc = run("sim", "--dt", "0.07", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "'control.duration'" in proc.stderr and "whole number of control.dt" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_mission_too_big_for_the_memory_is_refused_before_it_flies(tmp_path):
    """0.1 mm target cells: 6e11 cells, terabytes for phi; refused at load, naming the key and
    the figure, instead of dying in the after-mission pass."""
    from angle_coverage_ros.paths import default_config
    cfg = tmp_path / "huge.yaml"
    cfg.write_text(default_config().read_text().replace("cell_xy: 0.02", "cell_xy: 0.0001"))
    assert "cell_xy: 0.0001" in cfg.read_text()
    for which in COMMANDS:
        proc = run(which, "--config", str(cfg), "--out", str(tmp_path / which))
        assert proc.returncode == 2, proc.stdout + proc.stderr
        line = proc.stderr.strip()
        assert "'target.cell_xy'" in line and "GiB" in line and "m = 6e+11 cells" in line
        assert not (tmp_path / which).exists()


def test_memory_is_checked_against_what_is_available(paper):
    from angle_coverage_ros.core.parameters import ParameterError, check_memory, memory_needed
    need, key = memory_needed(paper)
    assert key == "target.cell_xy" and need > 8 * 15_000_000     # phi of the m cells at least
    check_memory(paper, available=need)
    with pytest.raises(ParameterError, match="'target.cell_xy'.*more than the"):
        check_memory(paper, available=need - 1)
    wide = paper.replace(field_x_range=(-1000.0, 1000.0), field_y_range=(-1000.0, 1000.0),
                         field_cell=0.025)                      # 6.4e9 squares of P
    with pytest.raises(ParameterError, match="'drone_field.cell'"):
        check_memory(wide, available=2 ** 36)


def test_a_long_set_up_is_said_and_a_short_one_is_not(paper):
    """Squares of 0.3 mm over the paper's 3 m x 3 m P: l = (3 / 0.0003)^2 = 1e8 squares of 16
    bytes (1.49 GiB) beside phi's 1.5e7 floats (0.11 GiB): the set-up is said, with its size,
    before the first step; the paper's own 1e4 squares are not."""
    from angle_coverage_ros.core.parameters import setup_note
    assert setup_note(paper) is None and setup_note(paper.replace(model="exact")) is None
    note = setup_note(paper.replace(field_cell=0.0003))
    assert "m = 1.5e+07 cells, l = 1e+08 squares" in note
    gib = (16e8 + 8 * 1.5e7 + 400 * 2 ** 20) / 2 ** 30
    assert f"about {gib:.3g} GiB" in note


@pytest.mark.parametrize("command", ["angle-coverage-sim", "angle-coverage-launch"])
@pytest.mark.parametrize("after", [0.1, 0.4, 1.2])
def test_ctrl_c_while_a_command_starts_is_one_line(tmp_path, command, after):
    """SIGINT while the installed command loads its modules, reads its file or checks its
    domain: exit 130 and one line, no traceback (it was a KeyboardInterrupt's)."""
    import signal
    import time
    exe = Path(sys.executable).parent / command
    proc = subprocess.Popen([str(exe), "--out", str(tmp_path / "o"), "--duration", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(after)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, out + err
    assert "Traceback" not in err and "interrupted" in err.strip().splitlines()[-1], err


@pytest.mark.parametrize("which", list(COMMANDS))
def test_a_mission_whose_record_cannot_fit_is_refused_before_it_flies(tmp_path, which):
    """1e10 steps of the paper's 3 drones: 144 bytes each in the record alone (t, J, J_near,
    J_phi, C, the step's time, 3 x 2 positions and commands) is 1.3 TiB."""
    proc = subprocess.run([sys.executable, "-m", COMMANDS[which], "--duration", "1e9",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and "parameter 'control.duration' = 1000000000.0" in line
    assert "1e+10 steps" in line and "GiB available" in line
    assert not (tmp_path / "o").exists()


def test_the_record_s_bytes_are_those_of_a_flown_record(paper):
    """What 10 s more of a mission adds to the estimate is what 10 s of a flown record holds:
    its arrays (t, J, J_near, positions, commands, step times), J_phi and C of the pass after
    it, row for row."""
    from angle_coverage_ros.analysis.evaluation import trajectory_summary
    from angle_coverage_ros.core.parameters import memory_needed
    from angle_coverage_ros.sim.mission import run_mission
    rec, info = run_mission(paper, duration=10.0)
    trajectory_summary(paper.replace(duration=10.0), rec, info["J0"], "sampled")
    rows = (rec.t.nbytes + rec.J.nbytes + rec.J_near.nbytes + rec.positions.nbytes
            + rec.commands.nbytes + rec.step_seconds.nbytes + rec.J_phi.nbytes
            + rec.t.nbytes)                                   # C: one float a row, as t
    base, _ = memory_needed(paper)
    longer, _ = memory_needed(paper.replace(duration=paper.duration + 10.0))
    assert longer - base == rows // len(rec.t) * 100          # 100 rows more
    recorded, _ = memory_needed(paper, per_step=1000)
    assert recorded - base == (round(paper.duration / paper.dt) + 1) * 1000


@pytest.mark.parametrize("which", list(COMMANDS))
def test_a_malformed_option_is_one_line_too(tmp_path, which):
    proc = subprocess.run([sys.executable, "-m", COMMANDS[which], "--duration", "abc",
                           "--out", str(tmp_path / "o")], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr == (f"angle-coverage-{which}: argument --duration: invalid float "
                           "value: 'abc'\n")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("which", list(COMMANDS))
def test_compare_without_a_report_is_refused(tmp_path, which):
    proc = run(which, "--compare", "--no-report", "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"angle-coverage-{which}: --compare writes its table into "
                                   "report.md: not with --no-report")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, says", [
    (["1@0.2", "1@0.6"], "drone 1 is lost more than once"),
    (["1@0", "2@0", "3@0"], "loses every drone (1..3): at least one must fly on"),
    (["1@1"], "time 1 s must lie within the mission, 0 <= T <= 0.9 s"),   # T = duration: no effect
    (["1@0.95"], "time 0.95 s must lie"),     # its step, at 1 s, flies no command
    (["1@1.0000000001"], "time 1.0000000001 s must lie"),
    (["1_0@0.5"], "must be I@T"), (["\uff11@0.5"], "must be I@T"), (["+1@0.5"], "must be I@T"),
])
def test_lost_drones_that_cannot_be_flown_are_refused(tmp_path, capsys, args, says):
    from angle_coverage_ros.sim.cli import main
    argv = ["--duration", "1", "--out", str(tmp_path / "o"), "--quiet"]
    for a in args:
        argv += ["--lose-drone", a]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--lose-drone" in err and says in err, err
    assert not (tmp_path / "o").exists()


def test_a_loss_between_steps_takes_hold_at_the_next_step_and_the_report_says_so(tmp_path):
    """dt = 0.1 s: a loss at 0.25 s freezes drone 2 from the step at 0.3 s; summary.json records
    0.3 s, and report.md names the loss. (The fast controller: every drone moves from t = 0.)"""
    import json
    from angle_coverage_ros.paths import default_config
    from angle_coverage_ros.sim.cli import main
    out = tmp_path / "o"
    assert main(["--config", str(default_config().parent / "fast.yaml"), "--duration", "1",
                 "--out", str(out), "--quiet", "--lose-drone", "2@0.25"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["losses"] == [{"drone": 2, "t": pytest.approx(0.3, abs=1e-12)}]
    rows = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    moving = (np.diff(rows["x2"]) != 0) | (np.diff(rows["y2"]) != 0)
    assert moving[:3].all() and not moving[3:].any()      # steps 0-0.1, 0.1-0.2, 0.2-0.3 move
    assert "Lost: drone 2 at 0.3 s" in (out / "report.md").read_text()


@pytest.mark.parametrize("option", ["--timeout", "--hang-timeout"])
@pytest.mark.parametrize("value", ["-5", "0", "nan", "inf"])
def test_a_launcher_timeout_that_is_not_a_positive_time_is_refused(tmp_path, option, value):
    proc = run("launch", option, value, "--out", str(tmp_path / "o"))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert proc.stderr.strip() == (f"angle-coverage-launch: {option} {float(value):g}: must be "
                                   "a finite number of wall seconds > 0")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, says", [
    (["--timing", "free_running", "--pace", "1"], "--pace: only with lock_step timing"),
    (["--max-restarts", "2"], "--max-restarts: only with --on-node-death restart (not stop)"),
])
def test_a_launcher_option_that_would_be_ignored_is_refused(tmp_path, args, says):
    proc = run("launch", *args, "--out", str(tmp_path / "o"))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert says in proc.stderr and proc.stderr.count("\n") == 1
    assert not (tmp_path / "o").exists()


def _signalled_once(args, line_marks, signum, timeout=120, repeat=1):
    """Run the simulator, send signum (`repeat` times, 5 ms apart: an impatient user) once
    stderr shows a line line_marks accepts, and return (exit code, stderr)."""
    import time
    proc = subprocess.Popen([sys.executable, "-m", COMMANDS["sim"], *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err, deadline = [], time.monotonic() + timeout
    try:
        for line in proc.stderr:
            err.append(line)
            if line_marks(line):
                for _ in range(repeat):
                    proc.send_signal(signum)
                    time.sleep(0.005)
                break
            assert time.monotonic() < deadline, "".join(err)
        rest = proc.communicate(timeout=timeout)[1]
    finally:
        proc.kill()
    return proc.returncode, "".join(err) + rest


@pytest.mark.parametrize("repeat", [1, 3])
def test_a_signal_while_flying_keeps_the_steps_flown(tmp_path, paper, repeat):
    """SIGINT (once, or three times in quick succession) in the middle of an exact-model
    flight: exit 130, summary.json and timeseries.csv of the steps flown (marked interrupted,
    no C), equal to a flight that long."""
    import json
    import re
    import signal
    from angle_coverage_ros.sim.mission import run_mission
    out = tmp_path / "o"
    code, err = _signalled_once(
        ["--model", "exact", "--duration", "40", "--out", str(out), "--no-report"],
        lambda line: (m := re.search(r"t = +([0-9.]+) / 40 s", line)) and float(m[1]) >= 1.0,
        signal.SIGINT, repeat=repeat)
    assert code == 130, err
    assert "Traceback" not in err and "interrupted at t = " in err, err
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] == "while flying" and s["planned_duration"] == 40.0
    assert "C_final" not in s and s["steps"] >= 10
    assert s["duration"] == pytest.approx(s["steps"] * 0.1, abs=1e-12)
    rows = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    assert len(rows) == s["steps"] + 1
    flown, _ = run_mission(paper.replace(model="exact", duration=s["duration"]))
    np.testing.assert_array_equal(rows["x2"], flown.positions[:, 1, 0])
    np.testing.assert_array_equal(rows["J"], flown.J)


def test_a_signal_while_evaluating_keeps_the_whole_flight(tmp_path, paper):
    """SIGTERM during the exact pass over every cell: exit 143, the whole mission written
    without C."""
    import json
    import signal
    from angle_coverage_ros.sim.mission import run_mission
    out = tmp_path / "o"
    code, err = _signalled_once(["--duration", "40", "--out", str(out), "--no-report"],
                                lambda line: "C = " in line, signal.SIGTERM)
    assert code == 143, err
    assert "Traceback" not in err and "interrupted while evaluating C" in err, err
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] == "while evaluating C" and s["steps"] == 400 and "C_final" not in s
    flown, _ = run_mission(paper)
    assert s["J_final"] == flown.J[-1]


@pytest.mark.parametrize("which", list(COMMANDS))
def test_an_empty_output_folder_is_refused(tmp_path, which):
    proc = subprocess.run([sys.executable, "-m", COMMANDS[which], "--out", ""], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"angle-coverage-{which}: argument --out: '': must name a "
                                   "folder (. for this one)")
    assert list(tmp_path.iterdir()) == []


def test_a_negative_seed_is_refused_with_one_line():
    proc = run("sim", "--controller", "random", "--seed", "-5")
    assert proc.returncode == 2
    assert proc.stderr.strip() == "angle-coverage-sim: argument --seed: '-5': must be >= 0"


def test_a_run_into_a_used_folder_leaves_no_earlier_report_beside_its_own(tmp_path):
    """A --no-report run where a run wrote before (its .lock is there): the earlier report.md,
    figures and animation are removed (and said), files of other names are kept. In a folder
    no run used, a report.md of the user's own is left alone."""
    from angle_coverage_ros.report import FIGURES, MOVIE
    used, own = tmp_path / "used", tmp_path / "own"
    for out in (used, own):
        out.mkdir()
        for name in ("report.md", MOVIE, *FIGURES, "notes.txt"):
            (out / name).write_text("earlier")
    (used / ".lock").write_text("")
    proc = run("sim", "--duration", "0.3", "--no-report", "--out", str(used))
    assert proc.returncode == 0, proc.stderr
    assert "[sim] removed the earlier run's report.md, mission.gif, fig2_psi.png" in proc.stderr
    assert sorted(p.name for p in used.iterdir()) == [".lock", "notes.txt", "summary.json",
                                                      "timeseries.csv"]
    proc = run("sim", "--duration", "0.3", "--no-report", "--out", str(own))
    assert proc.returncode == 0 and "removed" not in proc.stderr, proc.stderr
    assert (own / "report.md").read_text() == "earlier"


def test_servers_that_cannot_listen_are_refused_before_any_node(tmp_path):
    """--serve-discovery on an address of another host, --foxglove on a port in use: one line,
    exit 2, nothing started."""
    import socket
    proc = run("launch", "--discovery-server", "192.0.2.1", "--serve-discovery",
               "--domain-id", "121", "--out", str(tmp_path / "a"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "--serve-discovery: cannot listen on 192.0.2.1:11811 (Cannot assign requested " \
           "address)" in proc.stderr
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = run("launch", "--foxglove", str(port), "--out", str(tmp_path / "b"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert f"--foxglove {port}: cannot listen there (Address already in use)" in proc.stderr


@pytest.mark.parametrize("which, args, says", [
    ("sim", ["--dt", "0.07"], "config/paper.yaml with --duration 1 --dt 0.07: parameter "
     "'control.duration' = 1.0: must be a whole number of control.dt = 0.07 s steps"),
    ("launch", ["--duration", "0.05"], "config/paper.yaml with --duration 0.05: parameter "
     "'control.duration' = 0.05: must be a whole number of control.dt = 0.1 s steps"),
])
def test_a_value_broken_by_an_option_names_the_option(tmp_path, which, args, says):
    proc = run(which, *args, "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert says in proc.stderr, proc.stderr

"""The benchmarks' command lines refuse a bad option, case file or output folder before any
work: exit code 2 and one line naming it, no traceback."""
import subprocess
import sys

import pytest

from angle_coverage_ros.paths import share_dir

BENCHMARKS = share_dir() / "benchmarks"


@pytest.mark.parametrize("script, args, says", [
    ("effectiveness.py", ["--starts", "-1"], "argument --starts: '-1': must be >= 0"),
    ("effectiveness.py", ["--seed", "x"], "argument --seed: 'x': must be a whole number >= 0"),
    ("effectiveness.py", ["--duration", "nan"], "argument --duration: 'nan': must be a finite time > 0 s"),
    ("effectiveness.py", ["--duration", "0.05"], "--duration 0.05: must be at least one control step"),
    ("effectiveness.py", ["--sample-size", "0"], "argument --sample-size: '0': must be >= 1"),
    ("effectiveness.py", ["--workers", "0"], "argument --workers: '0': must be >= 1"),
    ("effectiveness.py", ["--configs", "/nonexistent.yaml"],
     "--configs /nonexistent.yaml: cannot be read: No such file or directory"),
    ("effectiveness.py", ["--fast-config", "/nonexistent.yaml"],
     "--fast-config /nonexistent.yaml: cannot be read: No such file or directory"),
    ("effectiveness.py", ["--fast-config", str(share_dir() / "config" / "paper.yaml")],
     "paper.yaml: its controller is the paper's (no coverage.* value nor control.solver differs"),
    ("effectiveness.py", ["--out", "/proc/none"], "--out /proc/none: cannot write there"),
    ("effectiveness.py", ["--out", "/proc/self"], "--out /proc/self: cannot write there"),
    ("latency.py", ["--out", "/sys/kernel"], "--out /sys/kernel: cannot write there"),
    ("effectiveness.py", ["--configs"], "argument --configs: expected at least one argument"),
    ("bench_step.py", ["--at", "-1"], "argument --at: '-1': must be a finite time > 0 s"),
    ("bench_step.py", ["--at", "0.05"], "--at 0.05: must be a whole number of control.dt"),
    ("bench_step.py", ["--at", "1e9"], "--at 1e+09: the mission needs about"),
    ("bench_exact.py", ["--at", "1e300"], "--at 1e+300: "),
    ("bench_exact.py", ["--config", "/nonexistent.yaml"], "--config /nonexistent.yaml: cannot be read"),
    ("compare_controllers.py", ["--seeds", "0"], "argument --seeds: '0': must be >= 1"),
    ("latency.py", ["--ros-runs", "-2"], "argument --ros-runs: '-2': must be >= 0"),
    ("bench_scale.py", ["--cases", "paper,n7"], "--cases paper,n7: no case 'n7'; the cases: paper"),
    ("bench_launch.py", ["--duration", "1e9"], "parameter 'control.duration' = 1000000000.0"),
])
def test_a_bad_option_is_refused_with_one_line(script, args, says):
    proc = subprocess.run([sys.executable, str(BENCHMARKS / script), *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    line = proc.stderr.strip()
    assert "\n" not in line and line.startswith(f"{script}: ") and says in line, line
    assert proc.stdout == ""


def test_a_case_file_too_long_to_fly_is_checked_at_the_duration_flown(tmp_path):
    """A file whose own duration cannot fit in memory is refused naming control.duration, yet
    read when --duration says what is flown (here refused next for that duration alone)."""
    from angle_coverage_ros.paths import default_config
    config = tmp_path / "long.yaml"
    config.write_text(default_config().read_text().replace("duration: 40.0", "duration: 1.0e+9"))
    assert "duration: 1.0e+9" in config.read_text()
    lines = []
    for extra in ([], ["--duration", "0.05"]):
        proc = subprocess.run([sys.executable, str(BENCHMARKS / "effectiveness.py"),
                               "--configs", str(config), *extra],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stdout == "", proc.stdout + proc.stderr
        lines.append(proc.stderr.strip())
    assert "parameter 'control.duration' = 1000000000.0" in lines[0], lines[0]
    assert lines[1].startswith("effectiveness.py: --duration 0.05: must be at least one control "
                               "step (control.dt = 0.1 s of"), lines[1]

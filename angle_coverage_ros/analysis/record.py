"""A flown mission as data, whichever driver flew it (offline simulator or ROS graph), and
its files: DIR/summary.json and DIR/timeseries.csv."""
from __future__ import annotations

import csv
import dataclasses
import json
import signal
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


FALLBACK_EXAMPLES = 20     # QP fallbacks a record lists (time, drone, reason); all are counted


@dataclass
class MissionRecord:
    """One row per control step k (t = k dt), the command being the one applied over [t, t+dt)."""

    t: np.ndarray
    J: np.ndarray
    J_near: np.ndarray
    positions: np.ndarray      # (steps, n, 2)
    commands: np.ndarray       # (steps, n, 2)
    step_seconds: np.ndarray   # wall time of controller + importance update per step
    fallbacks: int = 0
    fallback_reasons: list[str] = field(default_factory=list)   # the first FALLBACK_EXAMPLES
    psi_snapshots: dict[float, np.ndarray] = field(default_factory=dict)   # t -> psi(t)
    J_phi: np.ndarray | None = None   # the exact objective along the same positions


def first_rows(rec: MissionRecord, rows: int) -> MissionRecord:
    """The record of its first `rows` steps (an interrupted mission's)."""
    cut = {f.name: getattr(rec, f.name)[:rows] for f in dataclasses.fields(rec)
           if isinstance(getattr(rec, f.name), np.ndarray)}
    snaps = {t: psi for t, psi in rec.psi_snapshots.items() if t <= rec.t[rows - 1]}
    return dataclasses.replace(rec, **cut, psi_snapshots=snaps)


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM (signals_interrupt) while a command works: it keeps what it has and
    exits with 128 + the signal's number."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signum)
        self.signum, self.exit_code = signum, 128 + signum


class MissionInterrupted(Interrupted):
    """A mission stopped by a signal, with the record of the steps it flew (None: not one)
    and its field's facts."""

    def __init__(self, signum: int, record: MissionRecord | None, info: dict):
        super().__init__(signum)
        self.record, self.info = record, info


@contextmanager
def signals_interrupt():
    """Within it SIGINT and SIGTERM raise Interrupted in the main thread (SIGTERM would end
    the process at once, losing what it computed). The first one does; later ones are ignored
    from then on, so that what it keeps is written whole (a second Ctrl-C) and the command
    exits with the first one's code. A signal the process was started ignoring (a background
    job) stays ignored."""
    def interrupt(signum, frame):
        for s in watched:
            signal.signal(s, signal.SIG_IGN)
        fired.append(signum)
        raise Interrupted(signum)

    watched = [s for s in (signal.SIGINT, signal.SIGTERM)
               if signal.getsignal(s) is not signal.SIG_IGN]
    fired: list[int] = []
    previous = {s: signal.signal(s, interrupt) for s in watched}
    try:
        yield
    finally:
        if not fired:          # once stopped, the command only exits: a late repeat stays ignored
            for s, handler in previous.items():
                # ignored since by what it ran (a stop handled there): ignored to the exit
                if signal.getsignal(s) is not signal.SIG_IGN:
                    signal.signal(s, handler)


def snapshot_steps(duration: float, dt: float, count: int = 5) -> set[int]:
    """The steps of Fig. 2's snapshots: t = 0, duration / 4, ..., duration."""
    steps = int(round(duration / dt))
    return {int(round(k * steps / (count - 1))) for k in range(count)}


class OutputFolderError(OSError):
    """An output folder that cannot be written, or that another run is writing."""


_LOCKS: dict[str, object] = {}      # folder -> its open lock file, held until the process ends


def claim_output_folder(out: Path) -> bool:
    """Make `out`, check that files can be written there and lock it for this process (an
    advisory lock on DIR/.lock that the operating system drops when the process ends, however
    it ends), before any work is done; OutputFolderError saying why otherwise. Whether a run
    had used the folder before (its .lock was there)."""
    import fcntl
    import os
    out = Path(out)
    used = (out / ".lock").is_file()
    try:
        out.mkdir(parents=True, exist_ok=True)
        lock = open(out / ".lock", "a+")
    except OSError as e:
        raise OutputFolderError(f"cannot write there: {e.strerror or e}") from None
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.seek(0)
        holder = lock.read().strip() or "another process"
        lock.close()
        raise OutputFolderError(f"is in use by another run (pid {holder}); give another "
                                "folder or wait for it") from None
    lock.seek(0)
    lock.truncate()
    lock.write(str(os.getpid()))
    lock.flush()
    _LOCKS[str(out.resolve())] = lock
    return used


def remove_earlier_results(out: Path, names: tuple[str, ...]) -> list[str]:
    """Remove the files of these names an earlier run left in `out` (a run that writes fewer,
    --no-report, would otherwise sit beside another run's report); their names. Only for a
    folder claim_output_folder found used by a run."""
    earlier = [name for name in names if (Path(out) / name).is_file()]
    for name in earlier:
        (Path(out) / name).unlink()
    return earlier


def write_outputs(out: Path, rec: MissionRecord, summary: dict) -> None:
    """DIR/summary.json and DIR/timeseries.csv (t, J, J_near, u1_norm, [J_phi,] x1, y1, ux1,
    uy1, ...), each written to a temporary file first so that a fault leaves no half file."""
    out.mkdir(parents=True, exist_ok=True)
    n = rec.positions.shape[1]
    header = ["t", "J", "J_near", "u1_norm"] + ([] if rec.J_phi is None else ["J_phi"])
    for i in range(1, n + 1):
        header += [f"x{i}", f"y{i}", f"ux{i}", f"uy{i}"]
    cols = [rec.t, rec.J, rec.J_near, np.linalg.norm(rec.commands[:, 0], axis=1)]
    cols += [] if rec.J_phi is None else [rec.J_phi]
    for i in range(n):
        cols += [rec.positions[:, i, 0], rec.positions[:, i, 1], rec.commands[:, i, 0],
                 rec.commands[:, i, 1]]
    table = np.column_stack(cols)
    tmp = out / "timeseries.csv.tmp"
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows([repr(float(v)) for v in row] for row in table)
    tmp.replace(out / "timeseries.csv")
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(out / "summary.json")

"""Checkpoints of the importance index: psi and the time it belongs to, written atomically.

A checkpoint is refused, with a message saying why, when it cannot be read, when its checksum
does not match its contents, or when it belongs to another mission (other field, grid or decay
parameters): loading a wrong psi silently would be worse than starting afresh.
"""
from __future__ import annotations

import hashlib
import json
import os
import threading
import zipfile
from pathlib import Path

import numpy as np

from angle_coverage_ros.core.parameters import MissionParameters, load_importance_map

FORMAT = "angle_coverage_ros.checkpoint.v1"
# what psi depends on: a checkpoint from a run that differs in any of these is another mission's
FIELD_KEYS = ("team.altitude", "drone_field.x_range", "drone_field.y_range", "drone_field.cell",
              "target.x_range", "target.y_range", "target.z_range", "target.cell_xy",
              "target.cell_z", "target.theta_h_range_deg", "target.theta_v_range_deg",
              "target.cell_theta_h_deg", "target.cell_theta_v_deg", "target.initial_importance",
              "coverage.sigma", "coverage.delta")


class CheckpointError(ValueError):
    pass


def fingerprint(p: MissionParameters) -> str:
    values = p.to_dict()
    keyed = {k: values[k] for k in FIELD_KEYS}
    if p.importance_map:    # the map's contents, not its path; a uniform site keeps its print
        keyed["target.importance_map"] = _checksum(load_importance_map(p))
    return hashlib.sha256(json.dumps(keyed, sort_keys=True).encode()).hexdigest()


def _checksum(a: np.ndarray) -> str:
    return hashlib.sha256(memoryview(np.ascontiguousarray(a)).cast("B")).hexdigest()


def save_checkpoint(path: str | Path, psi: np.ndarray, t_ns: int, p: MissionParameters) -> None:
    """Write to a temporary file in the same folder, flush it to disk, then rename it over
    the old checkpoint: a crash at any moment leaves either the old or the new one."""
    path = Path(path)
    psi = np.ascontiguousarray(psi, dtype=float)
    meta = {"format": FORMAT, "t_ns": int(t_ns), "fingerprint": fingerprint(p),
            "shape": list(psi.shape), "sha256": _checksum(psi)}
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez(f, psi=psi, meta=np.array(json.dumps(meta)))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class BackgroundCheckpoints:
    """save_checkpoint in a worker thread, for arrays too large to write inside a control
    step (the exact model's 120 MB phi). submit() copies the array into a buffer of its own
    (the only work in the caller's thread) and returns at once; while a write is still
    running submit() refuses (returns False, counted in `skipped`) and the caller tries again
    later, so the checkpoint on disk is never older than one period plus one write."""

    def __init__(self, path: str | Path, p: MissionParameters):
        self.path, self.params = Path(path), p
        self.skipped = 0
        self._buf: np.ndarray | None = None
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def busy(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def submit(self, a: np.ndarray, t_ns: int) -> bool:
        self._raise_pending()
        if self.busy():
            self.skipped += 1
            return False
        if self._buf is None or self._buf.shape != a.shape:
            self._buf = np.empty_like(a, dtype=float)
        np.copyto(self._buf, a)
        self._thread = threading.Thread(target=self._write, args=(int(t_ns),), daemon=True,
                                        name="checkpoint-writer")
        self._thread.start()
        return True

    def _write(self, t_ns: int) -> None:
        try:
            save_checkpoint(self.path, self._buf, t_ns, self.params)
        except BaseException as e:      # reported in the caller's thread by the next call
            self._error = e

    def wait(self) -> None:
        """Block until the write in progress (if any) is on disk; re-raise its error."""
        if self._thread is not None:
            self._thread.join()
        self._raise_pending()

    def _raise_pending(self) -> None:
        if self._error is not None:
            e, self._error = self._error, None
            raise e


def checkpoint_path_problem(path: str) -> str | None:
    """Why ros.checkpoint_path cannot name this mission's checkpoint, or None ('' names none).
    A file already there must be a checkpoint this package wrote: the launcher removes an
    earlier run's and the importance node overwrites it, so any other file would be lost."""
    if not path:
        return None
    target = Path(path)
    folder = target.parent
    if target.is_dir():
        return "is a folder: it must name the checkpoint file"
    if not folder.is_dir():
        return f"its folder {folder} {'is not a folder' if folder.exists() else 'does not exist'}"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"its folder {folder} is not writable"
    if target.exists() and not target.is_file():
        return "is not a regular file: it must name the checkpoint file"
    if target.exists() and not _is_checkpoint(target):
        return ("is a file that is not a checkpoint this package wrote: name a new file (it "
                "would be overwritten)")
    return None


def _is_checkpoint(path: Path) -> bool:
    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["meta"])).get("format") == FORMAT
    except (OSError, ValueError, KeyError, EOFError, AttributeError, TypeError,
            zipfile.BadZipFile):
        return False           # unreadable as one (a .npy is no archive): not one


def load_checkpoint(path: str | Path, p: MissionParameters,
                    shape: tuple[int, int]) -> tuple[np.ndarray, int]:
    """(psi, t_ns) from a checkpoint of this mission; CheckpointError saying why not."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            if f.read(4) != b"PK\x03\x04":        # an .npz is a zip archive
                raise CheckpointError(f"checkpoint {path} is not a checkpoint (an .npz archive "
                                      "this package wrote); delete it to start afresh")
        with np.load(path, allow_pickle=False) as data:
            psi = np.array(data["psi"], dtype=float)
            meta = json.loads(str(data["meta"]))
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise CheckpointError(f"checkpoint {path} cannot be read ({type(e).__name__}: {e}); "
                              "delete it to start afresh") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} has format {meta.get('format')!r}, "
                              f"expected {FORMAT!r}")
    if hashlib.sha256(np.ascontiguousarray(psi).tobytes()).hexdigest() != meta.get("sha256"):
        raise CheckpointError(f"checkpoint {path} is corrupted: its psi does not match its checksum")
    if meta.get("fingerprint") != fingerprint(p):
        raise CheckpointError(f"checkpoint {path} belongs to another mission (its field, grid or "
                              f"decay parameters differ from these: {', '.join(FIELD_KEYS)})")
    if tuple(psi.shape) != tuple(shape):
        raise CheckpointError(f"checkpoint {path} holds a {psi.shape} grid, expected {shape}")
    if not (np.isfinite(psi).all() and (psi >= 0).all()):
        raise CheckpointError(f"checkpoint {path} holds non-finite or negative importance")
    return psi, int(meta["t_ns"])

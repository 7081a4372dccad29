import numpy as np
import pytest

from angle_coverage_ros.ros.checkpoint import CheckpointError, load_checkpoint, save_checkpoint


def test_round_trip_and_atomic_replace(tmp_path, paper, paper_importance):
    path = tmp_path / "psi.npz"
    save_checkpoint(path, paper_importance.psi, 12_300_000_000, paper)
    save_checkpoint(path, paper_importance.psi * 0.5, 12_400_000_000, paper)   # replaces it
    psi, t_ns = load_checkpoint(path, paper, paper_importance.grid.shape)
    np.testing.assert_array_equal(psi, paper_importance.psi * 0.5)
    assert t_ns == 12_400_000_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["psi.npz"]          # no temporary left


def test_corrupted_and_mismatched_checkpoints_are_refused(tmp_path, paper, paper_importance):
    path = tmp_path / "psi.npz"
    save_checkpoint(path, paper_importance.psi, 0, paper)
    shape = paper_importance.grid.shape
    with pytest.raises(CheckpointError, match="another mission"):
        load_checkpoint(path, paper.replace(sigma=0.2), shape)
    with pytest.raises(CheckpointError, match="grid"):
        load_checkpoint(path, paper, (50, 200))
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF                                                  # flip a byte of psi
    path.write_bytes(bytes(raw))
    with pytest.raises(CheckpointError, match="corrupted|cannot be read"):
        load_checkpoint(path, paper, shape)
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match=r"is not a checkpoint \(an \.npz archive"):
        load_checkpoint(path, paper, shape)
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_checkpoint(tmp_path / "missing.npz", paper, shape)


def test_background_checkpoints_write_a_copy_and_refuse_while_busy(tmp_path, paper, monkeypatch):
    """The write is held until the caller has changed its array and submitted again: the
    second submit is refused (counted), and the file holds the array as first submitted."""
    import threading
    from angle_coverage_ros.ros import checkpoint
    release, real = threading.Event(), checkpoint.save_checkpoint

    def held(*args):
        assert release.wait(timeout=60)
        real(*args)

    monkeypatch.setattr(checkpoint, "save_checkpoint", held)
    path = tmp_path / "phi.npz"
    writer = checkpoint.BackgroundCheckpoints(path, paper)
    phi = np.random.default_rng(4).uniform(0, 1, (30, 100, 100))
    first = phi.copy()
    assert writer.submit(phi, 1_000_000_000)
    phi *= 0.5                     # the caller goes on; the writer holds its own copy
    assert writer.busy() and writer.submit(phi, 1_100_000_000) is False and writer.skipped == 1
    release.set()
    writer.wait()
    assert not writer.busy()
    got, t_ns = load_checkpoint(path, paper, phi.shape)
    np.testing.assert_array_equal(got, first)
    assert t_ns == 1_000_000_000
    assert writer.submit(phi, 1_200_000_000)
    writer.wait()
    np.testing.assert_array_equal(load_checkpoint(path, paper, phi.shape)[0], phi)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["phi.npz"]


def test_a_failed_background_write_is_reported_to_the_caller(tmp_path, paper):
    from angle_coverage_ros.ros.checkpoint import BackgroundCheckpoints
    writer = BackgroundCheckpoints(tmp_path / "missing" / "phi.npz", paper)   # no such folder
    assert writer.submit(np.ones((4, 4)), 0)
    with pytest.raises(OSError):
        writer.wait()
    writer.wait()                  # reported once

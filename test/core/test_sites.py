"""Sites that are not a uniform box: target.importance_map (core/sites.py) through the
compression, the exact model, the angle coverage C, the lawnmower and the shipped sites."""
import re
from pathlib import Path

import numpy as np
import pytest

from angle_coverage_ros.analysis.photographed import exact_along
from angle_coverage_ros.control.angle_unaware import ground_plane_importance
from angle_coverage_ros.control.scripted import monitoring_box
from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.field import SquareGrid, VirtualField, monitoring_position
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.parameters import MissionParameters, ParameterError, load_parameters
from angle_coverage_ros.core.parameters import load_importance_map
from angle_coverage_ros.paths import default_config
from support import REPO

SITES = sorted((REPO / "config" / "sites").glob("*.yaml"))


def small_case(**kw):
    """8 x 6 target points, 2 x 3 x 4 = 24 view offsets; theta_v down to 30 deg sends some
    monitoring positions outside P."""
    base = dict(target_x_range=(-0.4, 0.4), target_y_range=(-0.3, 0.3), target_cell_xy=0.1,
                target_cell_z=0.25, cell_theta_h_deg=120.0, cell_theta_v_deg=15.0,
                field_x_range=(-0.6, 0.6), field_y_range=(-0.6, 0.6), field_cell=0.05,
                theta_v_range_deg=(30.0, 90.0), initial_positions=(0.0, 0.0))
    base.update(kw)
    return MissionParameters(**base)


def save_map(tmp_path, w, name="w.npy"):
    path = tmp_path / name
    np.save(path, np.asarray(w, dtype=float))
    return str(path)


def square_of(v, lo, hi, cell):
    """Index of the square of side `cell` on [lo, hi] holding v, from the geometry alone: the
    far edge belongs to the last square, -1 outside."""
    n = round((hi - lo) / cell)
    k = np.where(v == hi, n - 1, np.floor((np.asarray(v) - lo) / cell)).astype(int)
    return np.where((k >= 0) & (k < n), k, -1)


def every_cell(field):
    """(m, 5) indices and the monitoring positions of every cell, brute force."""
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in field.shape], indexing="ij"), -1).reshape(-1, 5)
    return idx, monitoring_position(field.cells(idx), field.altitude)


def test_one_weighted_point_carries_its_cells_mass(tmp_path, paper):
    # a P that the edge cell's oblique views overshoot: x in [-1.2, 1.2]
    p = paper.replace(field_x_range=(-1.2, 1.2), initial_importance=2.5)
    ix, iy, v = 0, 37, 0.7
    w = np.zeros((100, 100))
    w[ix, iy] = v
    p = p.replace(importance_map=save_map(tmp_path, w))
    field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
    views = len(field.zs) * len(field.ths_h) * len(field.ths_v)
    assert views == 1500
    imp, info = ImportanceGrid.from_parameters(p)
    assert info["J0"] == pytest.approx(v * 2.5 * field.cell_volume * 1500, rel=1e-15, abs=0)

    z, h, vv = np.meshgrid(field.zs, field.ths_h, field.ths_v, indexing="ij")
    q = np.stack([np.full(z.size, field.xs[ix]), np.full(z.size, field.ys[iy]),
                  z.ravel(), h.ravel(), vv.ravel()], -1)
    zeta = monitoring_position(q, p.altitude)
    a = square_of(zeta[:, 0], -1.2, 1.2, 0.03)
    b = square_of(zeta[:, 1], -1.5, 1.5, 0.03)
    inside = (a >= 0) & (b >= 0)
    assert 0 < (~inside).sum() < 1500
    assert info["cells_outside"] == int((~inside).sum())
    assert imp.psi.sum() == pytest.approx(v * 2.5 * inside.sum(), rel=1e-12)
    expected = np.zeros(grid.shape)
    np.add.at(expected, (a[inside], b[inside]), v * 2.5)
    np.testing.assert_allclose(imp.psi, expected, rtol=1e-12, atol=0)
    assert set(zip(*np.nonzero(imp.psi))) == set(zip(a[inside], b[inside]))


def test_compressed_psi_of_a_random_map_is_the_binning_of_every_cell(tmp_path):
    p = small_case(initial_importance=1.5)
    w = np.random.default_rng(4).uniform(0, 2, (8, 6))
    w[2, :] = 0.0                 # zero-weight cells: nothing to drop
    p = p.replace(importance_map=save_map(tmp_path, w))
    field, grid = VirtualField.from_parameters(p), SquareGrid.from_parameters(p)
    idx, zeta = every_cell(field)
    phi0 = 1.5 * w[idx[:, 0], idx[:, 1]]
    a, b = square_of(zeta[:, 0], -0.6, 0.6, 0.05), square_of(zeta[:, 1], -0.6, 0.6, 0.05)
    ok = (a >= 0) & (b >= 0)
    expected = np.zeros(grid.shape)
    np.add.at(expected, (a[ok], b[ok]), phi0[ok])
    imp, info = ImportanceGrid.from_parameters(p)
    np.testing.assert_allclose(imp.psi, expected, rtol=1e-12, atol=0)
    assert info["cells_outside"] == int((~ok & (phi0 > 0)).sum()) > 0
    assert info["J0"] == pytest.approx(phi0.sum() * field.cell_volume, rel=1e-12)
    # the exact model starts from the same phi(t0), cell for cell
    exact, einfo = ExactImportance.from_parameters(p)
    o = np.ravel_multi_index(tuple(idx[:, 2:].T), field.shape[2:])
    np.testing.assert_array_equal(exact.phi[o, idx[:, 0], idx[:, 1]], phi0)
    assert einfo["J0"] == pytest.approx(info["J0"], rel=1e-12)
    # and the angle-unaware ground plane carries the same mass
    ground, _ = ground_plane_importance(p)
    assert ground.objective() == pytest.approx(info["J0"], rel=1e-12)


def test_png_north_up_lands_at_smallest_x_largest_y(tmp_path):
    import matplotlib.image as mpimg
    p = small_case()               # nx = 8, ny = 6
    img = np.zeros((6, 8))
    img[0, 0] = 1.0                # top-left pixel
    mpimg.imsave(tmp_path / "one.png", img, cmap="gray", vmin=0.0, vmax=1.0)
    w = load_importance_map(p.replace(importance_map=str(tmp_path / "one.png")))
    assert w.shape == (8, 6)
    assert w[0, 5] == 1.0 and w.sum() == 1.0
    # twice the resolution: each cell takes the pixel containing its centre
    big = np.zeros((12, 16))
    big[0:2, 0:2] = 1.0
    big[10:12, 14:16] = 0.6        # bottom-right corner: smallest y, largest x
    mpimg.imsave(tmp_path / "big.png", big, cmap="gray", vmin=0.0, vmax=1.0)
    w = load_importance_map(p.replace(importance_map=str(tmp_path / "big.png")))
    assert w[0, 5] == 1.0 and w[7, 0] == pytest.approx(0.6, abs=1 / 255)
    assert np.count_nonzero(w) == 2


def test_every_png_mode_of_a_gray_map_reads_as_value_over_255(tmp_path):
    """The same gray levels saved as L, LA (opaque), P (a gray palette), RGB and 1-bit."""
    from PIL import Image
    levels = np.array([[0, 51, 102, 153, 204, 255, 255, 0]] * 6, dtype=np.uint8)   # 6 rows x 8
    gray = Image.fromarray(levels, "L")
    expected = (levels[::-1].T / 255.0)           # [ix, iy]: column ix, row 0 the largest y
    p = small_case()
    for mode in ("L", "LA", "P", "RGB", "RGBA"):
        gray.convert(mode).save(tmp_path / f"{mode}.png")
        w = load_importance_map(p.replace(importance_map=str(tmp_path / f"{mode}.png")))
        np.testing.assert_allclose(w, expected, rtol=0, atol=1e-15, err_msg=mode)
    gray.point(lambda v: 255 if v > 127 else 0).convert("1").save(tmp_path / "1.png")
    w = load_importance_map(p.replace(importance_map=str(tmp_path / "1.png")))
    np.testing.assert_array_equal(w, expected > 0.5)


def test_transparent_png_is_refused_and_a_changed_map_is_read_again(tmp_path):
    from PIL import Image
    rgba = np.full((6, 8, 4), 200, dtype=np.uint8)
    rgba[2, 3, 3] = 0                  # one transparent pixel
    Image.fromarray(rgba, "RGBA").save(tmp_path / "t.png")
    with pytest.raises(ParameterError, match="transparent pixels"):
        small_case(importance_map=str(tmp_path / "t.png"))
    import os
    path = save_map(tmp_path, np.ones((8, 6)))
    assert load_importance_map(small_case(importance_map=path)).sum() == 48
    w = np.ones((8, 6))
    w[0, 0] = 3.0
    np.save(path, w)                   # at once: the same size, perhaps the same mtime tick
    assert load_importance_map(small_case(importance_map=path)).sum() == 50
    os.utime(path, ns=(10 ** 18, 10 ** 18))         # an old file: read once, then cached
    assert load_importance_map(small_case(importance_map=path)).sum() == 50
    w[0, 0] = 5.0
    np.save(path, w)
    os.utime(path, ns=(10 ** 18 + 1, 10 ** 18 + 1))  # changed 1 ns later: read again
    assert load_importance_map(small_case(importance_map=path)).sum() == 52


def test_colour_png_is_refused(tmp_path):
    import matplotlib.image as mpimg
    mpimg.imsave(tmp_path / "c.png", np.random.default_rng(1).uniform(0, 1, (6, 8, 3)))
    with pytest.raises(ParameterError, match="'target.importance_map'.*colour"):
        small_case(importance_map=str(tmp_path / "c.png"))


@pytest.mark.parametrize("make, why", [
    (lambda d: str(d / "missing.npy"), "cannot be read"),
    (lambda d: save_map(d, np.ones((6, 8))), r"shape \(6, 8\).*need \(8, 6\)"),
    (lambda d: save_map(d, np.full((8, 6), -0.5)), "negative"),
    (lambda d: save_map(d, np.where(np.eye(8, 6) > 0, np.nan, 1.0)), "non-finite"),
    (lambda d: save_map(d, np.zeros((8, 6))), "zero everywhere"),
    (lambda d: (d / "w.txt").write_text("1") and str(d / "w.txt"), "unknown map format"),
    (lambda d: (d / "w.npy").write_text("not numpy") and str(d / "w.npy"), "lacks the .npy header"),
    (lambda d: np.save(d / "c.npy", np.ones((8, 6), complex)) or str(d / "c.npy"), "complex128"),
    (lambda d: np.save(d / "t.npy", np.ones((8, 6), "m8[s]")) or str(d / "t.npy"), "timedelta"),
    (lambda d: str((np.savez(d / "z.npz", w=np.ones((8, 6))), (d / "z.npz").rename(d / "z.npy"))[1]),
     "a .npz archive"),
])
def test_each_bad_map_is_refused_naming_the_parameter(tmp_path, make, why):
    with pytest.raises(ParameterError, match=r"'target\.importance_map'.*" + why):
        small_case(importance_map=make(tmp_path))


@pytest.mark.parametrize("w, total", [(1e300, "1.15e+303"), (1e98, "1.15e+101")])
def test_finite_weights_whose_importance_overflows_are_refused(tmp_path, w, total):
    """8 x 6 points x 24 view offsets = 1152 cells of phi(t0) = w each: at 1e300 J would be
    inf; at 1e98 the squares of the sums in the sampled intervals would be."""
    with pytest.raises(ParameterError, match=r"'target\.initial_importance' = 1\.0: phi\(t0\) "
                       rf"summed over the 1152 cells .* is {re.escape(total)}: must be <= 1e\+100"):
        small_case(importance_map=save_map(tmp_path, np.full((8, 6), w)))


def test_a_map_just_under_the_limit_writes_finite_numbers(tmp_path):
    """config/fast.yaml with every weight 6.6e92 (phi(t0) summed over the 1.5e7 cells: 9.9e99,
    under the 1e100 limit): summary.json is strict JSON (no NaN, no Infinity), nothing
    overflows, and the correlation of |u1| and J_near is a correlation (at 1e190 it read -0.0
    where the uniform map gives -0.45)."""
    import json
    import subprocess
    import sys
    np.save(tmp_path / "m.npy", np.full((100, 100), 6.6e92))
    config = tmp_path / "big.yaml"
    config.write_text((REPO / "config" / "fast.yaml").read_text().replace(
        'importance_map: ""', 'importance_map: m.npy'))
    assert "importance_map: m.npy" in config.read_text()
    proc = subprocess.run([sys.executable, "-m", "angle_coverage_ros.sim.cli", "--config", str(config),
                           "--duration", "1", "--no-report", "--evaluation", "sampled", "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and "Warning" not in proc.stderr, proc.stderr

    def refuse(name):
        raise AssertionError(f"{name} in summary.json")
    s = json.loads((tmp_path / "out" / "summary.json").read_text(), parse_constant=refuse)
    assert s["J0"] == pytest.approx(6.6e92 * 15e6 * 4.38649e-07, rel=1e-5)
    assert 0 < s["C_final_half_width"] < 0.01 and s["J_phi_final_half_width"] > 0
    assert -1 < s["corr_u1_Jnear"] < -0.1


def test_a_header_claiming_a_huge_array_is_refused_before_reading_it(tmp_path):
    """The shape comes from the header alone: this one claims 8 TB of float64."""
    path = tmp_path / "huge.npy"
    with open(path, "wb") as f:
        np.lib.format.write_array_header_1_0(f, {"descr": "<f8", "fortran_order": False,
                                                 "shape": (10 ** 6, 10 ** 6)})
    with pytest.raises(ParameterError, match=r"shape \(1000000, 1000000\).*need \(8, 6\)"):
        small_case(importance_map=str(path))


def png_16bit(path, width, height, colour_type, channels):
    """A PNG of 16-bit samples written by hand (Pillow writes none with colour or alpha)."""
    import struct
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    row = b"\x00" + b"\x80\x01" * (width * channels)          # filter 0, every sample 0x8001
    path.write_bytes(b"\x89PNG\r\n\x1a\n"
                     + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 16, colour_type, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(row * height)) + chunk(b"IEND", b""))
    return str(path)


def test_16_bit_png_with_colour_or_alpha_is_refused_and_16_bit_gray_keeps_its_bits(tmp_path):
    for colour_type, channels in ((2, 3), (4, 2), (6, 4)):     # RGB, gray + alpha, RGBA
        with pytest.raises(ParameterError, match="16-bit PNG with colour or alpha"):
            small_case(importance_map=png_16bit(tmp_path / f"c{colour_type}.png", 8, 6,
                                                colour_type, channels))
    p = small_case(importance_map=png_16bit(tmp_path / "g.png", 8, 6, 0, 1))
    np.testing.assert_array_equal(load_importance_map(p), np.full((8, 6), 0x8001 / 65535))


def test_a_decompression_bomb_png_and_jpeg_data_are_refused(tmp_path):
    from PIL import Image
    Image.new("L", (8, 6), 128).save(tmp_path / "j.png", format="JPEG")
    with pytest.raises(ParameterError, match="holds JPEG data, not PNG"):
        small_case(importance_map=str(tmp_path / "j.png"))
    Image.new("L", (8, 6), 128).save(tmp_path / "big.png")
    limit = Image.MAX_IMAGE_PIXELS
    try:            # an 8 x 6 image is a bomb when the limit is 20 pixels (2 x 20 < 48)
        Image.MAX_IMAGE_PIXELS = 20
        with pytest.raises(ParameterError, match="is too large to read"):
            small_case(importance_map=str(tmp_path / "big.png"))
    finally:
        Image.MAX_IMAGE_PIXELS = limit


def test_map_path_is_relative_to_the_parameter_file(tmp_path, monkeypatch):
    site = tmp_path / "site"
    site.mkdir()
    np.save(site / "w.npy", np.ones((100, 100)))
    text = default_config().read_text().replace('importance_map: ""', "importance_map: w.npy")
    (site / "case.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)    # not the file's folder
    p = load_parameters("site/case.yaml")
    assert p.importance_map == str(site / "w.npy")
    monkeypatch.chdir(site)        # in code: the current folder
    assert MissionParameters(importance_map="w.npy").importance_map == str(site / "w.npy")


def test_a_map_path_from_the_home_folder_is_expanded(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home" / "maps").mkdir(parents=True)
    np.save(tmp_path / "home" / "maps" / "w.npy", np.ones((100, 100)))
    text = default_config().read_text().replace('importance_map: ""',
                                                "importance_map: ~/maps/w.npy")
    (tmp_path / "case.yaml").write_text(text)
    assert load_parameters(tmp_path / "case.yaml").importance_map == str(
        tmp_path / "home" / "maps" / "w.npy")


def bad_map_config(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(default_config().read_text().replace('importance_map: ""',
                                                        "importance_map: nowhere.npy"))
    return bad


def test_cli_and_launcher_exit_2_with_one_line(tmp_path, capsys):
    from angle_coverage_ros.launcher.cli import main as launch
    from angle_coverage_ros.sim.cli import main as sim
    bad = bad_map_config(tmp_path)
    for main, extra in ((sim, ["--out", str(tmp_path / "o")]), (launch, ["--out", str(tmp_path / "r")])):
        assert main(["--config", str(bad)] + extra) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1
        assert "'target.importance_map'" in err and str(tmp_path / "nowhere.npy") in err
    assert not (tmp_path / "o").exists() and not (tmp_path / "r").exists()


def hover_trajectory(steps=31):
    return np.tile(np.array([[[0.2, 0.05]]]), (steps, 1, 1))


def test_weighted_C_counts_only_weighted_cells(tmp_path):
    p = small_case(initial_importance=2.0)
    field = VirtualField.from_parameters(p)
    w = np.zeros((8, 6))
    w[field.xs > 0] = np.random.default_rng(5).uniform(0.5, 2.0, ((field.xs > 0).sum(), 6))
    p = p.replace(importance_map=save_map(tmp_path, w))
    traj = hover_trajectory()
    _, C = exact_along(p, traj)

    idx, zeta = every_cell(field)
    E = np.zeros(len(zeta))
    for pos in traj[:-1]:
        d2 = ((zeta[None] - pos[:, None]) ** 2).sum(-1)
        E += p.dt * np.exp(-d2.min(0) / (2 * p.sigma ** 2))
    weight = w[idx[:, 0], idx[:, 1]]
    photographed = np.exp(-p.delta * E) <= 0.1
    expected = weight[photographed].sum() / weight.sum()
    assert 0.1 < expected < 0.9
    assert abs(C[-1] - expected) <= 2 * weight.max() / weight.sum()   # a borderline cell or two
    # the unweighted fraction would also count photographed cells of weight 0
    assert abs(photographed.mean() - expected) > 0.05
    assert C[0] == 0.0 and np.all(np.diff(C) >= 0)


def test_uniform_site_is_unchanged(tmp_path, paper):
    # J0 and psi as test_field pins them for the paper's case
    imp, info = ImportanceGrid.from_parameters(paper)
    assert info["J0"] == pytest.approx(6.57974, rel=1e-5) and info["cells_outside"] == 0
    ones = paper.replace(importance_map=save_map(tmp_path, np.ones((100, 100))))
    imp1, info1 = ImportanceGrid.from_parameters(ones)
    np.testing.assert_array_equal(imp1.psi, imp.psi)
    assert info1["cells_outside"] == 0 and info1["J0"] == pytest.approx(info["J0"], rel=1e-15)
    # C along a trajectory: a map of ones counts what the uniform site counts
    p = small_case()
    traj = hover_trajectory()
    J_u, C_u = exact_along(p, traj)
    J_1, C_1 = exact_along(p.replace(importance_map=save_map(tmp_path, np.ones((8, 6)), "o.npy")), traj)
    np.testing.assert_array_equal(C_1, C_u)
    np.testing.assert_allclose(J_1, J_u, rtol=1e-12)


def test_lawnmower_box_bounds_the_weighted_cells_views(tmp_path):
    from angle_coverage_ros.control.scripted import lawnmower_tracks
    p = small_case(field_x_range=(-1.0, 1.0), field_y_range=(-1.0, 1.0), cell_theta_v_deg=5.0,
                   theta_v_range_deg=(60.0, 90.0))
    w = np.zeros((8, 6))
    w[1:7, 5] = 1.0               # a facade along the north edge
    p = p.replace(importance_map=save_map(tmp_path, w))
    field = VirtualField.from_parameters(p)
    idx, zeta = every_cell(field)
    z = zeta[w[idx[:, 0], idx[:, 1]] > 0]
    expected = (max(-1.0, z[:, 0].min()), min(1.0, z[:, 0].max()),
                max(-1.0, z[:, 1].min()), min(1.0, z[:, 1].max()))
    np.testing.assert_allclose(monitoring_box(p), expected, rtol=0, atol=1e-12)
    uniform = monitoring_box(p.replace(importance_map=""))
    assert uniform[2] < expected[2] - 0.3          # the strip's box is much shallower
    for route in lawnmower_tracks(p):
        assert np.all(route[:, 1] >= expected[2] - 1e-12) and np.all(route[:, 1] <= expected[3] + 1e-12)


@pytest.mark.parametrize("config", SITES, ids=lambda c: c.stem)
def test_each_shipped_site_flies(config):
    from angle_coverage_ros.sim.mission import run_mission
    p = load_parameters(config)
    assert Path(p.importance_map).is_file() and Path(p.importance_map).parent == config.parent
    assert VirtualField.from_parameters(p).m == 15_000_000
    w = load_importance_map(p)
    assert w.shape == (100, 100) and w.max() == 1.0 and (w == 0).any()
    rec, info = run_mission(p, duration=1.0)
    field = VirtualField.from_parameters(p)
    assert info["J0"] == pytest.approx(field.cell_volume * 1500 * w.sum(), rel=1e-12)
    J = np.asarray(rec.J)
    assert np.all(np.isfinite(rec.positions)) and J[-1] < 0.99 * J[0]


def test_shipped_sites_are_the_fast_case_but_for_the_map_and_the_start():
    fast = load_parameters(default_config().parent / "fast.yaml")
    for config in SITES:
        p = load_parameters(config)
        assert p.replace(importance_map="", initial_positions=MissionParameters().initial_positions) \
            == fast
        xy = p.initial_positions_array()
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)[np.triu_indices(p.n, 1)]
        assert p.n == 3 and d.min() >= 0.6
    assert {c.stem for c in SITES} >= {"building_pair", "long_facade"}
    assert {Path(load_parameters(c).importance_map).suffix for c in SITES} == {".png", ".npy"}


def test_a_node_reads_a_relative_map_against_its_params_file():
    from angle_coverage_ros.ros.parameters import params_file_folder
    argv = ["importance_node", "--ros-args", "--params-file", "config/paper.yaml",
            "--params-file", "config/sites/long_facade.yaml", "-p", "use_sim_time:=true"]
    assert params_file_folder(argv) == str(Path("config/sites").absolute())
    assert params_file_folder(["importance_node", "--ros-args"]) is None


def test_checkpoint_fingerprint_follows_the_map_contents(tmp_path):
    from angle_coverage_ros.ros.checkpoint import fingerprint
    p = small_case()
    a = p.replace(importance_map=save_map(tmp_path, np.ones((8, 6)), "a.npy"))
    same = p.replace(importance_map=save_map(tmp_path, np.ones((8, 6)), "b.npy"))
    other = p.replace(importance_map=save_map(tmp_path, np.eye(8, 6), "c.npy"))
    assert fingerprint(a) == fingerprint(same)
    assert len({fingerprint(p), fingerprint(a), fingerprint(other)}) == 3


def test_fig4_points_are_the_papers_where_they_have_importance(tmp_path):
    """The paper's case keeps the paper's three points; on a target that does not reach
    (0.7, 0.7) that point moves to the nearest cell centre, (0.35, 0.25), while (0, 0) stays;
    with one weighted cell every point moves onto it."""
    from angle_coverage_ros.analysis.angle_maps import FIG4_POINTS, fig4_points
    assert fig4_points(load_parameters(default_config())) == FIG4_POINTS
    points = fig4_points(small_case())
    assert points[1] == (0.0, 0.0, 0.0) and points[2] == (0.35, 0.25, 0.0)
    w = np.zeros((8, 6))
    w[1, 4] = 2.0                       # x = -0.25, y = 0.15
    one = small_case(importance_map=save_map(tmp_path, w))
    assert fig4_points(one) == ((-0.25, 0.15, 0.0),) * 3

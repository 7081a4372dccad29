import math

import pytest
import yaml

from angle_coverage_ros.core.parameters import (SPECS, MissionParameters, ParameterError,
                                                load_parameters)
from angle_coverage_ros.paths import default_config
from support import REPO


# The paper's case, Section VI, written once. Angles in radians as the paper gives them.
PAPER = dict(
    initial_positions=[(1.0, 0.2), (-1.0, -0.2), (0.0, 0.5)],   # p1, p2, p3 [m]
    U=((-0.5, 0.5), (-0.5, 0.5)),                               # [m/s] x [m/s]
    z_c=1.0,                                                    # altitude [m]
    theta_h=(-math.pi, math.pi), theta_v=(math.pi / 3, math.pi / 2),
    B=((-1.0, 1.0), (-1.0, 1.0), (0.0, 0.5)),                   # target field [m]
    P_side=3.0,                                                 # P is 3.0 m x 3.0 m
    m=1.5e7, cell=(0.02, 0.02, 0.1, math.pi / 30, math.pi / 30),
    A=4 * math.pi ** 2 / 9 * 1e-7,                              # [m^3 rad^2]
    l=1.0e4, square=0.03,                                       # polygons of P [m]
    phi0=1.0, sigma=0.1, epsilon=0.0001, d_ca=0.5, gamma=0.1, delta=5.0, a=5.0,
    duration=40.0,                                              # Fig. 4 is "at t = 40 s"
)


def test_paper_file_is_the_paper_case():
    """config/paper.yaml, through the loader, holds the paper's Section VI numbers."""
    path = REPO / "config" / "paper.yaml"
    assert default_config().resolve() == path
    p = load_parameters(path)
    P = PAPER
    assert p.n == 3
    assert p.initial_positions_array().tolist() == [list(x) for x in P["initial_positions"]]
    assert (p.velocity_min, p.velocity_max) == tuple(zip(*P["U"]))
    assert p.altitude == P["z_c"]
    assert (p.sigma, p.delta, p.gamma, p.a, p.epsilon) == (
        P["sigma"], P["delta"], P["gamma"], P["a"], P["epsilon"])
    assert p.collision_distance == P["d_ca"]
    assert p.initial_importance == P["phi0"] and p.importance_map == ""
    # target field B x Theta_h x Theta_v and its cells
    assert (p.target_x_range, p.target_y_range, p.target_z_range) == P["B"]
    rad = math.radians
    assert rad(p.theta_h_range_deg[0]) == pytest.approx(P["theta_h"][0], rel=1e-15)
    assert rad(p.theta_h_range_deg[1]) == pytest.approx(P["theta_h"][1], rel=1e-15)
    assert rad(p.theta_v_range_deg[0]) == pytest.approx(P["theta_v"][0], rel=1e-15)
    assert rad(p.theta_v_range_deg[1]) == pytest.approx(P["theta_v"][1], rel=1e-15)
    cells = (p.target_cell_xy, p.target_cell_xy, p.target_cell_z, rad(p.cell_theta_h_deg),
             rad(p.cell_theta_v_deg))
    assert cells == pytest.approx(P["cell"], rel=1e-15)
    # the counts and the volume the paper derives from them
    spans = [hi - lo for lo, hi in P["B"]] + [P["theta_h"][1] - P["theta_h"][0],
                                               P["theta_v"][1] - P["theta_v"][0]]
    assert math.prod(round(s / c) for s, c in zip(spans, cells)) == P["m"]
    assert math.prod(cells) == pytest.approx(P["A"], rel=1e-12)
    # the drone field P: 3.0 m x 3.0 m in squares of 0.03 m, l of them. The paper gives
    # only its size; docs/design.md section 3 centres it on B: [-1.5, 1.5]^2.
    for lo, hi in (p.field_x_range, p.field_y_range):
        assert hi - lo == pytest.approx(P["P_side"], rel=1e-15) and lo == -hi
    assert p.field_cell == P["square"]
    assert round((P["P_side"] / p.field_cell) ** 2) == P["l"]
    assert p.duration == P["duration"]
    # The paper gives no control period: 0.1 s is the project's own choice, pinned here so
    # that changing it is deliberate.
    assert p.dt == 0.1


def write(tmp_path, values, section="/**"):
    nested: dict = {}
    for key, v in values.items():
        d = nested
        *head, last = key.split(".")
        for h in head:
            d = d.setdefault(h, {})
        d[last] = v
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump({section: {"ros__parameters": nested}}))
    return path


BAD = [
    ("coverage.sigma", 0.0), ("coverage.sigma", -0.1), ("coverage.delta", 0.0),
    ("coverage.epsilon", -1e-4), ("coverage.gamma", 0.0), ("coverage.a", -5.0),
    ("coverage.sigma", "wide"), ("coverage.sigma", float("nan")), ("coverage.sigma", True),
    ("drone_field.x_range", [1.5, -1.5]), ("drone_field.x_range", [0.0, 0.0]),
    ("drone_field.x_range", [0.0]), ("target.z_range", [0.5, 0.0]),
    ("drone_field.cell", 0.07), ("drone_field.cell", 0.0), ("target.cell_xy", 0.03),
    ("target.cell_z", 0.3), ("target.cell_theta_h_deg", 7.0),
    ("target.theta_v_range_deg", [0.0, 90.0]), ("target.theta_v_range_deg", [60.0, 95.0]),
    ("target.theta_h_range_deg", [-200.0, 180.0]),
    ("team.initial_positions", []), ("team.initial_positions", [1.0, 0.2, 3.0]),
    ("team.initial_positions", [2.0, 0.0]), ("team.initial_positions", [0.0, 0.0, 0.3, 0.0]),
    ("team.altitude", 0.4), ("team.velocity_min", [0.1, -0.5]), ("team.velocity_max", [0.5]),
    ("safety.collision_distance", -1.0), ("safety.barrier_gain", 0.0),
    ("safety.barrier_gain", 20.0), ("safety.collision_mode", "sometimes"),
    ("safety.sensing_radius", 0.55), ("control.dt", 0.0), ("control.duration", -1.0),
    ("control.solver", "gurobi"), ("control.duration", 1.0 / 3),
    ("target.initial_importance", -1.0), ("target.initial_importance", 0.0),
    ("target.initial_importance", 1e300), ("coverage.model", "5d"),
    ("coverage.nominal_speed", 1e160), ("coverage.nominal_gain", 2e4),
    ("coverage.nominal_horizon", 1e20),
    ("coverage.sigma", 100.0), ("coverage.sigma", 1e-200), ("coverage.sigma", 0.0029),
]


def test_sigma_spans_a_tenth_of_a_square_to_the_fields_diagonal(tmp_path):
    """The paper's P: 3 m x 3 m in squares of 0.03 m, so sigma in [0.003, sqrt(18)] m."""
    for sigma in (0.003, 18 ** 0.5):
        values = MissionParameters().to_dict()
        values["coverage.sigma"] = sigma
        assert load_parameters(write(tmp_path, values)).sigma == sigma
    values["coverage.sigma"] = 18 ** 0.5 * (1 + 1e-9)
    with pytest.raises(ParameterError, match=r"must be in \[0.003, 4.24264\] m"):
        load_parameters(write(tmp_path, values))


@pytest.mark.parametrize("key,value", BAD, ids=[f"{k}={v!r}" for k, v in BAD])
def test_each_bad_parameter_is_refused_with_its_name(tmp_path, key, value):
    values = MissionParameters().to_dict()
    values[key] = value
    with pytest.raises(ParameterError) as err:
        load_parameters(write(tmp_path, values))
    assert err.value.name == key
    assert f"'{key}'" in str(err.value)
    assert str(err.value).split(": ", 1)[1]  # says what is allowed


def test_exponents_without_a_point_or_sign_are_numbers_as_rcl_reads_them(tmp_path):
    """YAML 1.1 reads 1e3 and 1.0e1 as strings; rcl's parameter parser as doubles (a
    controller node flies such a file): the file must mean the same to every reader."""
    text = (REPO / "config" / "fast.yaml").read_text()
    for old, new in (("nominal_gain: 10.0 ", "nominal_gain: 1e1 "),
                     ("nominal_horizon: 1.0 ", "nominal_horizon: 1.0e0 "),
                     ("nominal_speed: 0.7 ", "nominal_speed: 7E-1 ")):
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "f.yaml").write_text(text)
    p = load_parameters(tmp_path / "f.yaml")
    assert (p.nominal_gain, p.nominal_horizon, p.nominal_speed) == (10.0, 1.0, 0.7)
    assert load_parameters(REPO / "config" / "fast.yaml") == p
    quoted = text.replace("nominal_gain: 1e1 ", "nominal_gain: '1e1' ")
    (tmp_path / "q.yaml").write_text(quoted)
    with pytest.raises(ParameterError, match=r"'coverage\.nominal_gain' = '1e1': must be a number"):
        load_parameters(tmp_path / "q.yaml")


def test_missing_and_unknown_keys_are_named(tmp_path):
    values = MissionParameters().to_dict()
    del values["coverage.sigma"]
    with pytest.raises(ParameterError, match="'coverage.sigma'.*missing"):
        load_parameters(write(tmp_path, values))
    values = MissionParameters().to_dict()
    values["coverage.sigmaa"] = 0.1
    with pytest.raises(ParameterError, match=r"'coverage.sigmaa' = 0.1: unknown parameter; "
                       r"did you mean coverage\.sigma, .*\(every key: docs/running\.md"):
        load_parameters(write(tmp_path, values))


def test_node_section_overrides_wildcard(tmp_path):
    path = write(tmp_path, MissionParameters().to_dict())
    doc = yaml.safe_load(path.read_text())
    doc["/**/controller_node"] = {"ros__parameters": {"control": {"solver": "cvxopt"}}}
    path.write_text(yaml.safe_dump(doc))
    assert load_parameters(path).solver == "daqp"
    assert load_parameters(path, node_name="controller_node").solver == "cvxopt"


def test_unreadable_file_is_a_clear_error(tmp_path):
    with pytest.raises(ParameterError, match="cannot be read"):
        load_parameters(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_parameters(bad)


def test_every_parameter_is_in_the_paper_file():
    text = default_config().read_text()
    for s in SPECS:
        assert s.key.rsplit(".", 1)[1] + ":" in text, s.key


def test_replace_validates():
    with pytest.raises(ParameterError, match="'coverage.sigma'"):
        MissionParameters().replace(sigma=-1.0)
    assert math.isclose(MissionParameters().replace(dt=0.05).dt, 0.05)


def test_a_list_mixing_integers_and_decimals_is_refused_before_ros_chokes_on_it(tmp_path):
    """rcl's parameter-file parser refuses [1, 0.5] ("Sequence should be of same type") and
    the node dies with a traceback; the loader says so first, naming the key."""
    import re

    import pytest

    from angle_coverage_ros.core.parameters import ParameterError, load_parameters
    from angle_coverage_ros.paths import default_config
    cfg = tmp_path / "mixed.yaml"
    cfg.write_text(re.sub(r"initial_positions: \[[^\]]*\]", "initial_positions: [1, 0.2, -1.0, -0.2, 0.0, 0.5]",
                          default_config().read_text()))
    with pytest.raises(ParameterError, match="team.initial_positions.*mixes integers and decimals"):
        load_parameters(cfg)


@pytest.mark.parametrize("edit, says", [
    (lambda t: t.replace("      sigma: 0.1 ", "      sigma: 0.1\n      sigma: 0.2 ", 1),
     "is not valid YAML: the key 'sigma' is given twice in one mapping at line"),
    (lambda t: t + "    coverage:\n      sigma: 0.3\n",
     "is not valid YAML: the key 'coverage' is given twice in one mapping at line"),
    (lambda t: t.replace("  ros__parameters:\n", "  ros__parameters:\n    coverage.sigma: 0.5\n", 1),
     "parameter 'coverage.sigma' = 0.1: is given twice in one section (dotted and nested)"),
    (lambda t: t.replace("      sigma: 0.1 ", "      sigma: [0.1 ", 1),
     "is not valid YAML: while parsing a flow sequence: expected ',' or ']', but got"),
    (lambda t: t.replace("      sigma:", "\tsigma:", 1), "is not valid YAML: "),
], ids=["key twice", "section twice", "dotted and nested", "unclosed list", "tab"])
def test_a_file_that_would_lose_a_value_or_cannot_be_parsed_is_refused_on_one_line(
        tmp_path, edit, says):
    path = tmp_path / "case.yaml"
    text = (REPO / "config" / "paper.yaml").read_text()
    path.write_text(edit(text))
    assert path.read_text() != text
    with pytest.raises(ParameterError) as err:
        load_parameters(path)
    assert says in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_file_not_utf8_or_not_regular_is_refused_naming_why(tmp_path):
    import os
    latin = tmp_path / "latin.yaml"
    latin.write_bytes((REPO / "config" / "paper.yaml").read_bytes().replace(b"# width",
                                                                            b"# H\xf6he", 1))
    with pytest.raises(ParameterError, match=r"is not UTF-8 text \(byte 0xf6 at offset \d+\)"):
        load_parameters(latin)
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)                    # reading it would block until a writer came
    with pytest.raises(ParameterError, match="cannot be read: not a regular file"):
        load_parameters(fifo)


def test_a_target_seen_from_P_by_a_single_view_is_accepted(tmp_path):
    """The count is exact. The paper's views (z centres 0.05..0.45 m, theta_v 63..87 deg,
    theta_h -177..177 deg, altitude 1 m) shift a cell's monitoring position by (1 - z)
    tan(90 deg - theta_v) (cos theta_h, sin theta_h), at most 0.95 tan(27 deg) cos(3 deg) =
    0.4834 m towards -x: a one-cell target centred just inside 1.5 m + that is seen, one just
    beyond it is not."""
    import math
    from angle_coverage_ros.core.field import check_target_seen
    reach = 0.95 * math.tan(math.radians(27.0)) * math.cos(math.radians(3.0))
    values = MissionParameters().to_dict()
    values["target.y_range"], values["target.cell_xy"] = [-0.01, 0.01], 0.02
    for centre, seen in ((1.5 + reach - 1e-4, True), (1.5 + reach + 1e-4, False)):
        values["target.x_range"] = [centre - 0.01, centre + 0.01]
        p = load_parameters(write(tmp_path, values))
        if seen:
            check_target_seen(p)
        else:
            with pytest.raises(ParameterError, match="'target.x_range' = .*: no cell of the "
                               "target is seen"):
                check_target_seen(p)
    values["target.x_range"] = [5.0, 7.0]             # every monitoring position outside P
    with pytest.raises(ParameterError, match="no cell of the target is seen"):
        check_target_seen(load_parameters(write(tmp_path, values)))


def test_merged_mappings_are_not_keys_given_twice(tmp_path):
    """YAML merges (<<) add keys a mapping may override; even when the merged mapping is itself
    merged elsewhere first (PyYAML flattens it in place)."""
    import yaml
    from angle_coverage_ros.core.parameters import ParameterFileLoader
    text = "base: &b {a: 1}\ntop: {child: &m {<<: *b, a: 2}}\nother: {<<: *m}\n"
    assert yaml.load(text, Loader=ParameterFileLoader) == {
        "base": {"a": 1}, "top": {"child": {"a": 2}}, "other": {"a": 2}}
    with pytest.raises(yaml.YAMLError, match="the key 'a' is given twice"):
        yaml.load("m: {<<: {a: 1}, a: 3, a: 4}\n", Loader=ParameterFileLoader)

"""Mission parameters: one typed, validated object for the whole case.

The same names (dotted, as ROS 2 flattens nested YAML) are used by the parameter file,
the offline simulator and the ROS nodes, so one error message serves all of them. Keys under
ros. belong to the ROS graph (ros/settings.py), which reads them from the same file with the
same machinery (SpecParameters).
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np
import yaml

from angle_coverage_ros.core.sites import MapError, read_importance_map

SOLVERS = ("daqp", "quadprog", "cvxopt", "osqp", "active_set")
COLLISION_MODES = ("all_within_radius", "nearest")
MODELS = ("compressed", "exact")
NOMINALS = ("none", "centroid", "rich", "ahead")

# Terms with h below this are dropped (see importance.py for why this is exact for psi).
H_CUTOFF = 1e-18
MAX_DELTA_DT = 50.0  # keeps delta * dt * H_CUTOFF below half an ulp of 1.0
# phi(t0) of all cells together: far above any site, and low enough that squares of sums
# (the sample's variances, the correlations of J) stay far below overflow
MAX_IMPORTANCE = 1e100


class ParameterError(ValueError):
    """A parameter that is missing, of the wrong type, unknown or out of range."""

    def __init__(self, name: str, value: Any, allowed: str):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"parameter '{name}' = {value!r}: {allowed}")


POSITIVE = (0.0, math.inf)      # bounds of a float that must be >= 0 (validate() may say > 0)


@dataclass(frozen=True)
class Spec:
    key: str          # dotted name in the parameter file
    attr: str         # attribute of MissionParameters
    kind: str         # "float", "int", "str" or "floats" (a list of floats)
    description: str
    length: int | None = None   # required list length (None: any)
    bounds: tuple[float, float] | None = None   # a float's range, shown in ROS descriptors
    choices: tuple[str, ...] | None = None      # a string's allowed values
    live: bool = False          # may change in flight (the controllers apply it at once)


SPECS: tuple[Spec, ...] = (
    Spec("team.initial_positions", "initial_positions", "floats",
         "initial drone positions x1, y1, x2, y2, ... [m]; n = len / 2"),
    Spec("team.altitude", "altitude", "float", "common flight altitude z_c [m]", bounds=POSITIVE),
    Spec("team.velocity_min", "velocity_min", "floats", "lower corner of the input box U [m/s]",
         2, live=True),
    Spec("team.velocity_max", "velocity_max", "floats", "upper corner of the input box U [m/s]",
         2, live=True),
    Spec("drone_field.x_range", "field_x_range", "floats", "x extent of the drone field P [m]", 2),
    Spec("drone_field.y_range", "field_y_range", "floats", "y extent of the drone field P [m]", 2),
    Spec("drone_field.cell", "field_cell", "float", "side of the compression squares A_k [m]",
         bounds=POSITIVE),
    Spec("target.x_range", "target_x_range", "floats", "x extent of the target box B [m]", 2),
    Spec("target.y_range", "target_y_range", "floats", "y extent of the target box B [m]", 2),
    Spec("target.z_range", "target_z_range", "floats", "z extent of the target box B [m]", 2),
    Spec("target.cell_xy", "target_cell_xy", "float", "x and y size of a virtual-field cell [m]",
         bounds=POSITIVE),
    Spec("target.cell_z", "target_cell_z", "float", "z size of a virtual-field cell [m]",
         bounds=POSITIVE),
    Spec("target.theta_h_range_deg", "theta_h_range_deg", "floats",
         "horizontal viewing angles Theta_h [deg]", 2),
    Spec("target.theta_v_range_deg", "theta_v_range_deg", "floats",
         "vertical viewing angles Theta_v [deg]", 2),
    Spec("target.cell_theta_h_deg", "cell_theta_h_deg", "float", "theta_h size of a cell [deg]",
         bounds=POSITIVE),
    Spec("target.cell_theta_v_deg", "cell_theta_v_deg", "float", "theta_v size of a cell [deg]",
         bounds=POSITIVE),
    Spec("target.initial_importance", "initial_importance", "float", "phi_j(t0) of every cell",
         bounds=POSITIVE),
    Spec("target.importance_map", "importance_map", "str",
         "weights w(x, y) >= 0 of the target's x-y cells, phi_j(t0) = initial_importance w: "
         "a .npy array (nx, ny) or a grayscale PNG (north up), relative to the parameter "
         "file's folder ('' for uniform)"),
    Spec("coverage.sigma", "sigma", "float", "width of the performance function h [m]",
         bounds=POSITIVE),
    Spec("coverage.delta", "delta", "float", "importance decay rate delta [1/s]", bounds=POSITIVE),
    Spec("coverage.gamma", "gamma", "float", "target value gamma of I_i", bounds=POSITIVE,
         live=True),
    Spec("coverage.a", "a", "float", "gain a of alpha(b) = a b [1/s]", bounds=POSITIVE),
    Spec("coverage.epsilon", "epsilon", "float", "input penalty epsilon of the QP",
         bounds=POSITIVE),
    Spec("coverage.model", "model", "str",
         "compressed (psi on the squares of P, the paper's V-A) or exact (phi on every 5-D cell)",
         choices=MODELS),
    Spec("coverage.nominal", "nominal", "str",
         "nominal input u_nom of the QP objective eps |u - u_nom|^2 + w^2: none (the paper's "
         "u_nom = 0), centroid (toward the importance-weighted centroid of the drone's whole "
         "cell), rich (toward where its cell's importance is richest, nearest first) or ahead "
         "(along the heading whose path ahead in its cell passes the most importance)",
         choices=NOMINALS),
    Spec("coverage.nominal_gain", "nominal_gain", "float",
         "u_nom = nominal_gain * (target - p_i) before the speed cap [1/s]",
         bounds=(0.0, 1e4)),
    Spec("coverage.nominal_speed", "nominal_speed", "float",
         "cap on |u_nom| [m/s]; the input box still bounds u", bounds=(0.0, 100.0)),
    Spec("coverage.nominal_horizon", "nominal_horizon", "float",
         "rich, ahead: importance at distance d counts exp(-d / (nominal_speed * horizon)); "
         "ahead looks that far [s]",
         bounds=(0.0, 1e4)),
    Spec("safety.collision_distance", "collision_distance", "float",
         "minimum distance d_ca between drones [m]", bounds=POSITIVE),
    Spec("safety.collision_margin", "collision_margin", "float",
         "the barrier keeps collision_distance + this apart, for poses that arrive late or "
         "noisy (free-running; docs/design.md section 4) [m]", bounds=POSITIVE),
    Spec("safety.barrier_gain", "barrier_gain", "float",
         "gain of beta(b) = barrier_gain * b for collision avoidance [1/s]", bounds=POSITIVE),
    Spec("safety.collision_mode", "collision_mode", "str",
         "all_within_radius (every neighbour within sensing_radius) or nearest (the paper's)",
         choices=COLLISION_MODES),
    Spec("safety.sensing_radius", "sensing_radius", "float",
         "drones closer than this get a collision row [m]", bounds=POSITIVE),
    Spec("safety.geofence_margin", "geofence_margin", "float",
         "drones keep at least this far inside every wall of the drone field P [m]",
         bounds=POSITIVE),
    Spec("control.dt", "dt", "float", "control and integration period [s]", bounds=POSITIVE),
    Spec("control.duration", "duration", "float", "mission length [s]", bounds=POSITIVE),
    Spec("control.solver", "solver", "str", "QP solver: " + ", ".join(SOLVERS), choices=SOLVERS),
)
SPEC_BY_KEY = {s.key: s for s in SPECS}
SPEC_BY_ATTR = {s.attr: s for s in SPECS}

# ROS parameters every node may carry; they are nobody's mission parameters.
ROS_STANDARD_KEYS = frozenset({"use_sim_time", "start_type_description_service"})


class SpecParameters:
    """A frozen dataclass whose fields are described by SPECS, one Spec per field, and whose
    keys in a parameter file are those for which owns(key) holds."""

    SPECS: ClassVar[tuple[Spec, ...]] = ()
    DEFAULTS: ClassVar[str] = "the default"     # what the dataclass defaults are

    @classmethod
    def owns(cls, key: str) -> bool:
        raise NotImplementedError

    def replace(self, **changes):
        """A copy with some attributes changed (validated again)."""
        by_attr = {s.attr: s for s in self.SPECS}
        return dataclasses.replace(self, **{k: coerce(by_attr[k], v) for k, v in changes.items()})

    def to_dict(self) -> dict[str, Any]:
        """Dotted key -> value, as in the parameter file."""
        return {s.key: (list(v) if isinstance(v := getattr(self, s.attr), tuple) else v)
                for s in self.SPECS}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], *, allow_missing: bool = False,
                     extra_keys: frozenset[str] = frozenset()):
        """Build from the dotted-key values this class owns; an owned key that is unknown
        (and not in extra_keys) or (unless allowed) missing is a ParameterError."""
        known = {s.key for s in cls.SPECS}
        for key in values:
            if cls.owns(key) and key not in known and key not in extra_keys \
                    and key not in ROS_STANDARD_KEYS:
                import difflib
                near = difflib.get_close_matches(key, sorted(known), n=3, cutoff=0.6)
                raise ParameterError(key, values[key], "unknown parameter"
                                     + (f"; did you mean {', '.join(near)}?" if near else "")
                                     + " (every key: docs/running.md, or config/paper.yaml)")
        kwargs = {}
        defaults = cls()
        for s in cls.SPECS:
            if s.key in values:
                kwargs[s.attr] = coerce(s, values[s.key])
            elif not allow_missing:
                raise ParameterError(s.key, None, f"missing from the parameter file ({cls.DEFAULTS} "
                                     f"is {getattr(defaults, s.attr)!r})")
        return cls(**kwargs)

    @classmethod
    def load(cls, path: str | Path, node_name: str | None = None,
             overrides: Mapping[str, Any] | None = None,
             extra_keys: frozenset[str] = frozenset()):
        """From a ROS 2 parameter file ('/**' and node_name sections), validated."""
        values = read_parameter_file(path, node_name)
        values.update(overrides or {})
        return cls.from_mapping(values, extra_keys=extra_keys)


@dataclass(frozen=True)
class MissionParameters(SpecParameters):
    """Every quantity of a mission; defaults are the paper's case (docs/design.md section 3)."""

    SPECS: ClassVar[tuple[Spec, ...]] = SPECS
    DEFAULTS: ClassVar[str] = "the paper's value"

    initial_positions: tuple[float, ...] = (1.0, 0.2, -1.0, -0.2, 0.0, 0.5)
    altitude: float = 1.0
    velocity_min: tuple[float, ...] = (-0.5, -0.5)
    velocity_max: tuple[float, ...] = (0.5, 0.5)
    field_x_range: tuple[float, ...] = (-1.5, 1.5)
    field_y_range: tuple[float, ...] = (-1.5, 1.5)
    field_cell: float = 0.03
    target_x_range: tuple[float, ...] = (-1.0, 1.0)
    target_y_range: tuple[float, ...] = (-1.0, 1.0)
    target_z_range: tuple[float, ...] = (0.0, 0.5)
    target_cell_xy: float = 0.02
    target_cell_z: float = 0.1
    theta_h_range_deg: tuple[float, ...] = (-180.0, 180.0)
    theta_v_range_deg: tuple[float, ...] = (60.0, 90.0)
    cell_theta_h_deg: float = 6.0
    cell_theta_v_deg: float = 6.0
    initial_importance: float = 1.0
    importance_map: str = ""
    sigma: float = 0.1
    delta: float = 5.0
    gamma: float = 0.1
    a: float = 5.0
    epsilon: float = 1e-4
    model: str = "compressed"
    nominal: str = "none"
    nominal_gain: float = 5.0
    nominal_speed: float = 0.7
    nominal_horizon: float = 1.0
    collision_distance: float = 0.5
    collision_margin: float = 0.0
    barrier_gain: float = 5.0
    collision_mode: str = "all_within_radius"
    sensing_radius: float = 1.0
    geofence_margin: float = 0.0
    dt: float = 0.1
    duration: float = 40.0
    solver: str = "daqp"

    def __post_init__(self):
        # a relative map path means the current folder (load_parameters has already made a
        # file's path absolute against the file's folder), so that every reader of these
        # parameters, whatever its working directory, opens the same file
        if isinstance(self.importance_map, str) and self.importance_map \
                and not os.path.isabs(self.importance_map):
            object.__setattr__(self, "importance_map", os.path.abspath(self.importance_map))
        validate(self)

    # -- derived quantities -------------------------------------------------
    @property
    def n(self) -> int:
        return len(self.initial_positions) // 2

    def barrier_distance(self) -> float:
        """What the collision barrier keeps between drones: d_ca plus the latency margin."""
        return self.collision_distance + self.collision_margin

    def geofence(self) -> tuple[float, float, float, float]:
        """x_lo, x_hi, y_lo, y_hi: the drone field P shrunk by safety.geofence_margin."""
        m = self.geofence_margin
        (x0, x1), (y0, y1) = self.field_x_range, self.field_y_range
        return x0 + m, x1 - m, y0 + m, y1 - m

    def initial_positions_array(self):
        import numpy as np
        return np.asarray(self.initial_positions, dtype=float).reshape(-1, 2)

    @classmethod
    def owns(cls, key: str) -> bool:
        return not key.startswith("ros.")


def cell_count(lo: float, hi: float, cell: float) -> int | None:
    """Number of cells of size `cell` tiling [lo, hi], or None if they do not tile it."""
    k = (hi - lo) / cell
    r = round(k)
    return r if r >= 1 and abs(k - r) <= 1e-9 * max(1.0, k) else None


def map_shape(p: MissionParameters) -> tuple[int, int]:
    """(nx, ny): the target's x-y cells, the shape an importance map must have."""
    return (cell_count(*p.target_x_range, p.target_cell_xy),
            cell_count(*p.target_y_range, p.target_cell_xy))


def cells(p: MissionParameters) -> tuple[int, int]:
    """(m, l): the cells of the virtual field and the squares of the drone field P."""
    m = math.prod(cell_count(lo, hi, c) for (lo, hi), c in (
        (p.target_x_range, p.target_cell_xy), (p.target_y_range, p.target_cell_xy),
        (p.target_z_range, p.target_cell_z), (p.theta_h_range_deg, p.cell_theta_h_deg),
        (p.theta_v_range_deg, p.cell_theta_v_deg)))
    l = cell_count(*p.field_x_range, p.field_cell) * cell_count(*p.field_y_range, p.field_cell)
    return m, l


MEMORY_OVERHEAD = 400 * 2 ** 20    # the interpreter, numba, matplotlib and rclpy [bytes]


def steps_of(p: MissionParameters) -> int:
    """Control steps of the mission (validation makes duration a whole number of dt)."""
    return int(round(p.duration / p.dt))


def memory_needed(p: MissionParameters, per_step: int = 0) -> tuple[int, str]:
    """Bytes a mission needs at most, and the key that sets most of them. The squares of P
    carry psi and its per-step maximum of h (16 bytes each); phi, one float64 per cell, lives
    once in the after-mission pass that every run makes (C and J_phi along the trajectory) and
    once more in the exact model (whose checkpoints copy it, so twice there); the record
    keeps, every step, t, J, J_near, J_phi, C, the step's time and each drone's position and
    command, plus `per_step` bytes of the driver's own (the ROS recorder's messages)."""
    m, l = cells(p)
    phi = 8 * m * (3 if p.model == "exact" else 1)
    squares = 16 * l
    record = (steps_of(p) + 1) * (8 * (6 + 4 * p.n) + per_step)
    key = max((phi, "target.cell_xy"), (squares, "drone_field.cell"),
              (record, "control.duration"))[1]
    return MEMORY_OVERHEAD + phi + squares + record, key


def setup_note(p: MissionParameters) -> str | None:
    """A line saying what is being set up when the model is large enough that its set-up
    (the compression (6), the exact model's phi) takes many seconds of silence; None
    otherwise (every shipped configuration)."""
    need, _ = memory_needed(p)
    if need - MEMORY_OVERHEAD < 2 ** 30:
        return None
    m, l = cells(p)
    return (f"setting up the {p.model} model: m = {m:.4g} cells, l = {l:.4g} squares, about "
            f"{need / 2 ** 30:.3g} GiB (seconds to minutes before the first step)")


def memory_available() -> int | None:
    """MemAvailable of /proc/meminfo [bytes] (None where there is none)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def check_memory(p: MissionParameters, available: int | None = None, per_step: int = 0) -> None:
    """ParameterError naming the key that sets most of the memory when the mission cannot fit
    in what this machine has available: found before any work, not in the after-mission pass."""
    need, key = memory_needed(p, per_step)
    have = memory_available() if available is None else available
    if have is not None and need > have:
        m, l = cells(p)
        value = {"target.cell_xy": p.target_cell_xy, "drone_field.cell": p.field_cell,
                 "control.duration": p.duration}[key]
        raise ParameterError(key, value, f"the mission needs about {need / 2 ** 30:.3g} GiB "
                             f"(m = {m:.4g} cells, l = {l:.4g} squares, {steps_of(p):.4g} steps, "
                             f"{p.model} model), more than the {have / 2 ** 30:.3g} GiB available")


def load_importance_map(p: MissionParameters) -> np.ndarray | None:
    """The weights w of target.importance_map (core/sites.py), float (nx, ny), read-only;
    None for a uniform site (no map). A map that cannot be used is a ParameterError naming
    the key."""
    if not p.importance_map:
        return None
    try:
        return read_importance_map(p.importance_map, map_shape(p))
    except MapError as e:
        raise ParameterError("target.importance_map", e.path, e.why) from None


def coerce(spec: Spec, value: Any) -> Any:
    """Type check and convert a raw value; refuses bools, NaN and infinities."""
    def number(v):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(spec.key, value, f"must be a number ({spec.description})")
        if not math.isfinite(v):
            raise ParameterError(spec.key, value, "must be finite")
        return float(v)

    if spec.kind == "float":
        return number(value)
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(spec.key, value, f"must be an integer ({spec.description})")
        if not -2 ** 63 <= value < 2 ** 63:      # rcl reads a longer one as a double
            raise ParameterError(spec.key, value, "must be a 64-bit integer, in [-2^63, 2^63)")
        return value
    if spec.kind == "str":
        if not isinstance(value, str):
            raise ParameterError(spec.key, value, f"must be a string ({spec.description})")
        return value
    if not isinstance(value, (list, tuple)):
        raise ParameterError(spec.key, value, f"must be a list of numbers ({spec.description})")
    kinds = {type(v) for v in value if not isinstance(v, bool)}
    if int in kinds and float in kinds:     # ROS's parameter-file parser cannot read them
        raise ParameterError(spec.key, value, "mixes integers and decimals: write every "
                             "element with a decimal point (0.0, not 0)")
    out = tuple(number(v) for v in value)
    if spec.length is not None and len(out) != spec.length:
        raise ParameterError(spec.key, value, f"must have exactly {spec.length} elements")
    return out


def _fail(attr: str, value: Any, allowed: str):
    raise ParameterError(SPEC_BY_ATTR[attr].key, value, allowed)


def _check_range(p: MissionParameters, attr: str, lo_min: float = -math.inf,
                 hi_max: float = math.inf, lo_open: bool = False):
    lo, hi = getattr(p, attr)
    if not lo < hi:
        _fail(attr, [lo, hi], "must be a non-empty range [lo, hi] with lo < hi")
    if lo < lo_min or (lo_open and lo <= lo_min) or hi > hi_max:
        left = "(" if lo_open else "["
        _fail(attr, [lo, hi], f"must lie within {left}{lo_min:g}, {hi_max:g}]")


def _check_tiles(p: MissionParameters, range_attr: str, cell_attr: str):
    cell = getattr(p, cell_attr)
    lo, hi = getattr(p, range_attr)
    if not cell > 0:
        _fail(cell_attr, cell, "must be > 0")
    if cell_count(lo, hi, cell) is None:
        _fail(cell_attr, cell, f"must tile {SPEC_BY_ATTR[range_attr].key} = [{lo:g}, {hi:g}] "
              f"a whole number of times (its length / cell = {(hi - lo) / cell:.6g})")


def validate(p: MissionParameters) -> None:
    """Refuse every value outside its allowed range, naming the parameter."""
    for s in SPECS:  # types first, so that the checks below can compare numbers
        coerce(s, getattr(p, s.attr))
    pos = p.initial_positions
    if len(pos) == 0:
        _fail("initial_positions", list(pos), "must hold at least one drone (n >= 1)")
    if len(pos) % 2:
        _fail("initial_positions", list(pos), "must hold x, y pairs (an even number of values)")
    for attr in ("field_x_range", "field_y_range", "target_x_range", "target_y_range",
                 "target_z_range"):
        _check_range(p, attr)
    _check_range(p, "theta_h_range_deg", -180.0, 180.0)
    _check_range(p, "theta_v_range_deg", 0.0, 90.0, lo_open=True)
    for rng, cell in (("field_x_range", "field_cell"), ("field_y_range", "field_cell"),
                      ("target_x_range", "target_cell_xy"), ("target_y_range", "target_cell_xy"),
                      ("target_z_range", "target_cell_z"),
                      ("theta_h_range_deg", "cell_theta_h_deg"),
                      ("theta_v_range_deg", "cell_theta_v_deg")):
        _check_tiles(p, rng, cell)
    if not p.altitude > p.target_z_range[1]:
        _fail("altitude", p.altitude, f"must be above the target box (> target.z_range[1] = "
              f"{p.target_z_range[1]:g})")
    for k in range(2):
        if not p.velocity_min[k] < p.velocity_max[k]:
            _fail("velocity_max", list(p.velocity_max), "must exceed team.velocity_min component-wise")
        if not p.velocity_min[k] <= 0.0:
            _fail("velocity_min", list(p.velocity_min), "must be <= 0 (hovering must be allowed)")
        if not p.velocity_max[k] >= 0.0:
            _fail("velocity_max", list(p.velocity_max), "must be >= 0 (hovering must be allowed)")
    for attr in ("sigma", "delta", "gamma", "a", "epsilon", "barrier_gain", "dt", "duration",
                 "nominal_gain", "nominal_speed", "nominal_horizon"):
        if not getattr(p, attr) > 0:
            _fail(attr, getattr(p, attr), "must be > 0")
    for s in SPECS:  # the finite upper ends of the ranges the ROS descriptors carry
        if s.bounds is not None and math.isfinite(s.bounds[1]) and getattr(p, s.attr) > s.bounds[1]:
            _fail(s.attr, getattr(p, s.attr), f"must be <= {s.bounds[1]:g}")
    widest = math.hypot(p.field_x_range[1] - p.field_x_range[0],
                        p.field_y_range[1] - p.field_y_range[0])     # P's diagonal
    narrowest = p.field_cell / 10
    if p.sigma > 0 and not narrowest <= p.sigma <= widest:
        _fail("sigma", p.sigma, f"must be in [{narrowest:g}, {widest:g}] m: at least a tenth of "
              "drone_field.cell (narrower, h falls between the squares' centres) and at most the "
              "drone field's diagonal (wider, every drone sees the whole field alike)")
    if not p.initial_importance > 0:
        _fail("initial_importance", p.initial_importance, "must be > 0 (there is nothing to "
              "photograph otherwise; target.importance_map sets weights of 0)")
    if not p.collision_distance >= 0:
        _fail("collision_distance", p.collision_distance, "must be >= 0")
    if not p.collision_margin >= 0:
        _fail("collision_margin", p.collision_margin, "must be >= 0")
    if p.delta * p.dt > MAX_DELTA_DT:
        _fail("delta", p.delta, f"delta * dt must be <= {MAX_DELTA_DT:g} (dt = {p.dt:g})")
    if p.barrier_gain * p.dt > 1.0:
        _fail("barrier_gain", p.barrier_gain, f"must be <= 1 / dt = {1 / p.dt:g} so that the "
              "collision barrier also holds between control steps")
    if p.solver not in SOLVERS:
        _fail("solver", p.solver, "must be one of " + ", ".join(SOLVERS))
    if p.model not in MODELS:
        _fail("model", p.model, "must be one of " + ", ".join(MODELS))
    if p.nominal not in NOMINALS:
        _fail("nominal", p.nominal, "must be one of " + ", ".join(NOMINALS))
    if p.collision_mode not in COLLISION_MODES:
        _fail("collision_mode", p.collision_mode, "must be one of " + ", ".join(COLLISION_MODES))
    if round(p.dt * 1e9) < 1:
        _fail("dt", p.dt, "must be at least 1 ns")
    if cell_count(0.0, p.duration, p.dt) is None:
        _fail("duration", p.duration, f"must be a whole number of control.dt = {p.dt:g} s steps "
              f"(duration / dt = {p.duration / p.dt:.6g})")
    if p.collision_mode == "all_within_radius":
        reach = p.barrier_distance() + 2 * p.dt * math.hypot(*(max(abs(a), abs(b)) for a, b in
                                                               zip(p.velocity_min, p.velocity_max)))
        if not p.sensing_radius >= reach:
            _fail("sensing_radius", p.sensing_radius, f"must be >= collision_distance + collision_margin + 2 dt |u|max "
                  f"= {reach:.6g}, or a drone could close in unseen within one step")
    m = p.geofence_margin
    half = 0.5 * min(p.field_x_range[1] - p.field_x_range[0], p.field_y_range[1] - p.field_y_range[0])
    if not 0.0 <= m < half:
        _fail("geofence_margin", m, f"must be in [0, {half:g}) (half the drone field's shorter side)")
    x0, x1, y0, y1 = p.geofence()
    xy = [(pos[2 * i], pos[2 * i + 1]) for i in range(len(pos) // 2)]
    for i, (x, y) in enumerate(xy):
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            _fail("initial_positions", list(pos), f"drone {i + 1} at ({x:g}, {y:g}) is outside the "
                  f"geofence [{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] (the drone field shrunk by "
                  f"safety.geofence_margin = {m:g})")
    for i in range(len(xy)):
        for j in range(i + 1, len(xy)):
            d = math.dist(xy[i], xy[j])
            if d < p.barrier_distance():
                _fail("initial_positions", list(pos), f"drones {i + 1} and {j + 1} start {d:.6g} m "
                      f"apart, closer than safety.collision_distance + collision_margin = "
                      f"{p.barrier_distance():g}")
    w = load_importance_map(p) if p.importance_map else None
    m = cells(p)[0]
    with np.errstate(over="ignore"):
        mass = p.initial_importance * m * (float(w.mean()) if w is not None else 1.0)
    if not mass <= MAX_IMPORTANCE:  # J, the sums of (7) and the report stay finite
        _fail("initial_importance", p.initial_importance,
              f"phi(t0) summed over the {m:g} cells (initial_importance x the weights of "
              f"target.importance_map) is {mass:.3g}: must be <= {MAX_IMPORTANCE:g}")


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        for name, value in (_flatten(v, key + ".") if isinstance(v, Mapping) else {key: v}).items():
            if name in out:          # coverage.sigma beside coverage: {sigma: ...}
                raise ParameterError(name, value, "is given twice in one section (dotted and "
                                     "nested): give it once")
            out[name] = value
    return out


def _sections_for(doc: Mapping[str, Any], node_name: str | None) -> list[Mapping[str, Any]]:
    """The ros__parameters blocks that apply to node_name: '/**' first, then the node's own."""
    blocks = []
    names = {"/**"}
    if node_name:
        names |= {node_name, "/" + node_name.lstrip("/"), "/**/" + node_name.rsplit("/", 1)[-1]}
    for name, body in doc.items():
        if name in names and isinstance(body, Mapping) and "ros__parameters" in body:
            blocks.append((name != "/**", body["ros__parameters"] or {}))
    return [b for _, b in sorted(blocks, key=lambda t: t[0])]


def parameters_from_mapping(values: Mapping[str, Any], *, allow_missing: bool = False,
                            extra_keys: frozenset[str] = frozenset()) -> MissionParameters:
    """MissionParameters from dotted-key values (keys under ros. are left to the ROS layer)."""
    return MissionParameters.from_mapping(values, allow_missing=allow_missing,
                                          extra_keys=extra_keys)


def resolve_map_path(values: Mapping[str, Any], folder: Path) -> dict[str, Any]:
    """target.importance_map made absolute against the parameter file's folder ('~/': the
    home folder): {key: path}, or {} when there is nothing to change."""
    v = values.get("target.importance_map")
    if isinstance(v, str) and v.startswith("~"):
        v = os.path.expanduser(v)
        if os.path.isabs(v):
            return {"target.importance_map": os.path.normpath(v)}
    if isinstance(v, str) and v and not os.path.isabs(v):
        return {"target.importance_map": os.path.normpath(os.path.join(folder.absolute(), v))}
    return {}


class ParameterFileLoader(yaml.SafeLoader):
    """YAML as rcl reads a parameter file: YAML 1.1 takes 1e3 and 1.0e1 (an exponent without
    a decimal point or a sign) for strings, rcl for doubles; read here as rcl does, so that
    the nodes, the launcher and the simulator give one file one verdict. A key given twice in
    one mapping is an error (YAML would keep the last one without a word)."""

    def flatten_mapping(self, node):
        # each mapping's own keys, once and before a merge (<<) adds its keys in place
        checked = self.__dict__.setdefault("_checked_mappings", set())
        if id(node) not in checked:
            checked.add(id(node))
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:        # an unhashable key: the constructor says so later
                    break
                if duplicate:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"the key {key!r} is given twice in one mapping",
                        key_node.start_mark)
        super().flatten_mapping(node)


ParameterFileLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def read_yaml(path: Path, key: str) -> Any:
    """A YAML file's document (ParameterFileLoader); one that cannot be read or parsed is a
    ParameterError naming `key` (the command-line argument or parameter that gave the path)."""
    if path.exists() and not (path.is_file() or path.is_dir()):    # a FIFO would block
        raise ParameterError(key, str(path), "cannot be read: not a regular file")
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=ParameterFileLoader)
    except OSError as e:
        raise ParameterError(key, str(path), f"cannot be read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise ParameterError(key, str(path), f"is not UTF-8 text (byte {e.object[e.start]:#04x} "
                             f"at offset {e.start})") from None
    except yaml.YAMLError as e:
        raise ParameterError(key, str(path), f"is not valid YAML: {yaml_problem(e)}") from None


def yaml_problem(e: yaml.YAMLError) -> str:
    """A YAML error on one line: what is wrong and where (line and column from 1)."""
    if isinstance(e, yaml.MarkedYAMLError) and e.problem:
        mark = e.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        return f"{e.context + ': ' if e.context else ''}{e.problem}{where}"
    return " ".join(str(e).split())


def read_parameter_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """The dotted-key values of a ROS 2 parameter file that apply to node_name ('/**' first,
    then the node's own section), target.importance_map made absolute."""
    path = Path(path)
    doc = read_yaml(path, "config")
    if not isinstance(doc, Mapping):
        raise ParameterError("config", str(path), "must map node names to 'ros__parameters'")
    for name, body in doc.items():      # rcl refuses the whole file for one such value
        if isinstance(body, Mapping) and "ros__parameters" in body:
            beside = [k for k, v in body.items()
                      if k != "ros__parameters" and not isinstance(v, Mapping)]
            if beside:
                raise ParameterError("config", str(path), f"section {name!r} holds "
                                     f"{beside[0]!r} beside ros__parameters: put it inside")
    values: dict[str, Any] = {}
    blocks = _sections_for(doc, node_name)
    if not blocks:
        raise ParameterError("config", str(path), "has no '/**: ros__parameters:' section")
    for block in blocks:
        if not isinstance(block, Mapping):
            raise ParameterError("ros__parameters", block, "must be a mapping of parameters")
        values.update(_flatten(block))
    values.update(resolve_map_path(values, path.parent))
    return values


def node_sections(path: str | Path) -> list[str]:
    """The names of a parameter file's sections other than '/**' that hold ros__parameters
    (a node's own values, read on top of '/**' by that node)."""
    doc = read_yaml(Path(path), "config")
    return [str(name) for name, body in (doc.items() if isinstance(doc, Mapping) else ())
            if name != "/**" and isinstance(body, Mapping) and "ros__parameters" in body]


def load_parameters(path: str | Path, node_name: str | None = None,
                    overrides: Mapping[str, Any] | None = None,
                    extra_keys: frozenset[str] = frozenset()) -> MissionParameters:
    """Load the mission parameters of a ROS 2 parameter file and validate them."""
    return MissionParameters.load(path, node_name, overrides, extra_keys)

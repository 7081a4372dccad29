"""What the importance node sends the controllers each round, for each importance model; the
one place where the two models travel differently.

- compressed (the paper's V-A): psi goes out, and each controller sums its own cell (5) from
  it (PsiFeed, PsiInput);
- exact: phi of every cell (120 MB for the paper's case) never leaves the importance node; it
  sends every drone its four sums of (5) over its cell (a few hundred bytes), computed together
  with the decay over dt in one pass, so that phi then belongs to t + dt (SumsFeed, SumsInput);
- compressed with ros.controller_input sums: the same for psi (GridSumsFeed, SumsInput), so
  the bytes per round grow with the drones, not with the field.

A feed holds the importance node's clock (t_ns: the time its importance belongs to) and turns
one round's poses into the messages of that round; an input is the controller's side.
"""
from __future__ import annotations

import numpy as np
from std_msgs.msg import Float64, Float64MultiArray

from angle_coverage_ros.analysis.metrics import near_radius
from angle_coverage_ros.control.angle_aware import DroneController, NominalInput
from angle_coverage_ros.core.coverage import CoverageScale
from angle_coverage_ros.core.exact import ExactImportance
from angle_coverage_ros.core.importance import ImportanceGrid
from angle_coverage_ros.core.kernels import warm_up
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.ros.interface import (coverage_sums_message, importance_message,
                                              read_coverage_sums, read_importance, sends_sums,
                                              sums_width)


def fresh_drones(latest: dict[int, tuple[np.ndarray, int]], now_ns: int,
                 limit_ns: int) -> list[int]:
    """Free-running: the drones whose latest pose (position, stamp [ns]) is at most limit_ns
    old, in the order they were first heard."""
    return [i for i, (_, stamp) in latest.items() if now_ns - stamp <= limit_ns]


class PsiState:
    """A feed whose state is psi (compressed model): what it checkpoints and shows."""

    @property
    def state_shape(self) -> tuple[int, ...]:
        return self.importance.grid.shape

    def state(self) -> np.ndarray:
        return self.importance.psi

    def restore(self, state: np.ndarray, t_ns: int) -> None:
        self.importance.psi = state
        self.t_ns = t_ns

    def view(self) -> tuple[np.ndarray, float, float, float]:
        """(map, cell, x0, y0): psi on the squares of P, for the RViz occupancy grid."""
        g = self.importance.grid
        return self.importance.psi, g.cell, g.x0, g.y0


class PsiFeed(PsiState):
    """Compressed model: psi(t) and J(t) each round, decayed from the previous round."""

    background_checkpoints = False      # psi is small: written in the node's own thread
    takes_team_status = False           # each controller partitions for itself

    def __init__(self, params: MissionParameters, importance: ImportanceGrid):
        self.params, self.importance = params, importance
        warm_up(exact=False)
        self.dt_ns = round(params.dt * 1e9)
        self.t_ns: int | None = None          # the time psi belongs to (None: no poses yet)
        self.positions: np.ndarray | None = None   # the poses of t_ns, held until the next set

    @property
    def served_ns(self) -> int:
        """The last round whose message went out (-1: none)."""
        return -1 if self.t_ns is None else self.t_ns

    def describe(self, info: dict) -> str:
        g = self.importance.grid
        return (f"psi over {g.nx} x {g.ny} squares from m = {info['m']} cells "
                f"({info['cells_outside']} outside P)")

    # -- rounds
    def fresh_positions(self, latest: dict[int, tuple[np.ndarray, int]], now_ns: int,
                        limit_ns: int) -> np.ndarray:
        """Free-running: the drones whose poses are fresh, (k, 2); the stale ones take no part."""
        fresh = fresh_drones(latest, now_ns, limit_ns)
        return np.array([latest[i][0] for i in fresh]).reshape(-1, 2)

    def advance(self, t_ns: int, positions: np.ndarray, hold: bool,
                covering: np.ndarray) -> list | None:
        """psi decayed from the previous round to t_ns, then [psi(t_ns), J(t_ns)]; None for a
        round that is not newer. hold: decay with the previous round's poses (lock-step, the
        offline simulator's order); otherwise with these (free-running, latest inputs)."""
        if self.t_ns is not None and t_ns > self.t_ns:
            elapsed = t_ns - self.t_ns
            dt = self.params.dt if elapsed == self.dt_ns else elapsed * 1e-9
            used = self.positions if hold else positions
            if used is not None and len(used):
                self.importance.decay(used, dt)
        elif self.t_ns is not None:
            return None
        self.t_ns, self.positions = t_ns, positions
        return [importance_message(self.importance.psi, self.importance.grid, t_ns),
                Float64(data=self.importance.objective())]


class SumsFeed:
    """Exact model: each round, every drone's sums over its cell (and its nominal moments),
    J and J_near; phi is then decayed to t + dt with these poses held."""

    background_checkpoints = True       # phi is large: written by a background thread
    takes_team_status = True            # the partition leaves out the drones the simulator holds

    def __init__(self, params: MissionParameters, importance: ExactImportance, lock_step: bool):
        self.params, self.importance, self.lock_step = params, importance, lock_step
        warm_up(exact=isinstance(importance, ExactImportance))
        self.dt_ns = round(params.dt * 1e9)
        self.nominal = NominalInput.from_parameters(params)   # each drone's moments go out too
        self.t_ns: int | None = None          # the time phi belongs to: the last round + dt
        self.positions: np.ndarray | None = None
        self.served_ns = -1                   # the last round whose sums went out

    def describe(self, info: dict) -> str:
        return f"exact phi over all m = {info['m']} cells"

    @property
    def state_shape(self) -> tuple[int, ...]:
        return self.importance.shape

    def state(self) -> np.ndarray:
        return self.importance.phi

    def restore(self, state: np.ndarray, t_ns: int) -> None:
        self.importance.phi = state
        self.importance.recount()
        self.t_ns = t_ns
        self.served_ns = t_ns - 1       # rounds before phi's time were served

    def fresh_positions(self, latest: dict[int, tuple[np.ndarray, int]], now_ns: int,
                        limit_ns: int) -> np.ndarray:
        """Free-running: a row per drone (each gets its sums); a stale drone's is NaN, and it
        takes no part."""
        positions = np.full((self.params.n, 2), np.nan)
        for i in fresh_drones(latest, now_ns, limit_ns):
            positions[i] = latest[i][0]
        return positions

    def advance(self, t_ns: int, positions: np.ndarray, hold: bool,
                covering: np.ndarray) -> list | None:
        """The sums of round t_ns, then phi decayed to t_ns + dt with these poses held (the
        next round's hold step, done in the same pass). A gap beyond t + dt (after a restart)
        is decayed with the poses held before it when they are known, else not at all."""
        if t_ns <= self.served_ns:
            return None
        if self.lock_step and self.t_ns is not None and t_ns < self.t_ns:
            return None
        if self.t_ns is not None and t_ns > self.t_ns and self.positions is not None:
            self.importance.decay(self.positions, (t_ns - self.t_ns) * 1e-9)
        J = self.importance.objective()
        near = (self.importance.objective_near(positions[0], near_radius(self.params.sigma))
                if len(positions) and np.isfinite(positions[0]).all() else 0.0)
        team_covering = covering if len(positions) == self.params.n else None
        if self.nominal.active:     # from phi before this round's decay, as offline
            known = np.isfinite(positions).all(axis=1)
            team = known if team_covering is None else known & team_covering
            moments = self.nominal.moments(self.importance,
                                           np.where(known[:, None], positions, 0.0), team)
        sums = self.importance.covering_sums(positions, team_covering, self.params.dt)
        if self.nominal.active:
            sums = np.hstack([sums, moments])
        self.served_ns, self.t_ns, self.positions = t_ns, t_ns + self.dt_ns, positions
        return [coverage_sums_message(np.nan_to_num(sums), t_ns, J, near), Float64(data=J)]

    def view(self) -> tuple[np.ndarray, float, float, float]:
        """(map, cell, x0, y0): phi summed over the viewing angles of each target point."""
        f, cell = self.importance.field, self.params.target_cell_xy
        return self.importance.target_map(), cell, f.xs[0] - cell / 2, f.ys[0] - cell / 2


class GridSumsFeed(PsiState, SumsFeed):
    """Compressed model, ros.controller_input sums: SumsFeed over psi. The sums are the same
    numbers each controller would compute from psi (ImportanceGrid.covering_sums), so
    lock-step still equals the offline simulator bit for bit; psi never travels."""

    background_checkpoints = False      # psi is small: written in the node's own thread

    def describe(self, info: dict) -> str:
        g = self.importance.grid
        return (f"psi over {g.nx} x {g.ny} squares from m = {info['m']} cells; each drone "
                "gets its sums")

    def restore(self, state: np.ndarray, t_ns: int) -> None:
        PsiState.restore(self, state, t_ns)
        self.served_ns = t_ns - 1       # rounds before psi's time were served


def importance_feed(params: MissionParameters, ros, importance, lock_step: bool):
    """What the importance node sends (ros/interface.py sends_sums) for its model."""
    if params.model == "exact":
        return SumsFeed(params, importance, lock_step)
    if sends_sums(params, ros):
        return GridSumsFeed(params, importance, lock_step)
    return PsiFeed(params, importance)


class PsiInput:
    """Compressed model: the controller's own copy of psi; it sums its cell itself."""

    def __init__(self, params: MissionParameters, drone: int):
        self.importance, _ = ImportanceGrid.from_parameters(params)
        self.i = drone
        warm_up(exact=False)

    def read(self, msg: Float64MultiArray) -> tuple[float, np.ndarray]:
        """(stamp [s], psi); ValueError for a message that is not this grid's psi."""
        psi, t = read_importance(msg, self.importance.grid)
        return t, psi

    def take(self, psi: np.ndarray) -> None:
        self.importance.psi = np.array(psi)   # own copy: the message buffer is read-only

    def command(self, controller: DroneController, positions: np.ndarray, covering: np.ndarray):
        return controller.command(self.importance, positions, self.i, covering)


class SumsInput:
    """Exact model: the sums the importance node computed for this drone (no field here)."""

    def __init__(self, params: MissionParameters, drone: int):
        self.scale, self.sums = CoverageScale.from_parameters(params), None
        self.n, self.width, self.i = params.n, sums_width(params), drone

    def read(self, msg: Float64MultiArray) -> tuple[float, np.ndarray]:
        """(stamp [s], this drone's row); ValueError for a malformed message."""
        sums, t, _, _ = read_coverage_sums(msg, self.n, self.width)
        return t, sums[self.i]

    def take(self, sums: np.ndarray) -> None:
        self.sums = sums

    def command(self, controller: DroneController, positions: np.ndarray, covering: np.ndarray):
        # the partition (covering) was the importance node's, when it computed the sums
        return controller.command_from_sums(self.sums[:4], self.scale, positions, self.i,
                                            self.sums[4:])


def controller_input(params: MissionParameters, ros, drone: int):
    """What controller `drone` (0-based) reads each round: its sums or psi."""
    return SumsInput(params, drone) if sends_sums(params, ros) else PsiInput(params, drone)

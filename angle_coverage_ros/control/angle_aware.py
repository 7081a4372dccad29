"""One control step of the whole team: the terms of (7) and the QP (8) for every drone."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from angle_coverage_ros.core.coverage import CoverageTerms, coverage_terms, team_xi, terms_from_sums
from angle_coverage_ros.core.blocks import covering_mask
from angle_coverage_ros.core.kernels import ahead_targets, rich_targets
from angle_coverage_ros.core.parameters import MissionParameters
from angle_coverage_ros.core.qp import CoverageQP, QPResult


AHEAD_HEADINGS = 16      # nominal "ahead": headings tried, 22.5 degrees apart


@dataclass(frozen=True)
class NominalInput:
    """u_nom of the objective eps |u - u_nom|^2 + w^2 (docs/design.md, "A nominal input").

    mode "none" is the paper's controller (u_nom = 0). Otherwise u_nom = gain (c_i - p_i),
    capped at `speed`, toward a point c_i of the drone's own cell of the partition:
    "centroid": the importance-weighted centroid of the whole cell; "rich": the place
    where the drone's decay rate would be highest soonest, the block of the cell that
    maximises the blurred importance R(c) times exp(-|c - p_i| / (speed horizon)), so a
    depleted neighbourhood sends the drone to the nearest rich region. "ahead"
    (config/fast.yaml): c_i = p_i + speed horizon h, h the heading whose next speed x horizon
    metres in the drone's own cell pass the most blurred importance (R, nearer counting
    more), so u_nom is `speed` along h when gain horizon >= 1; where no heading finds any,
    the rich target. It values what the drone photographs on the way, not only where it
    arrives, and turns it away from the strips it has just flown. The coverage row still
    decides when the drone must stay: u_nom only says where to go when the row leaves it
    free."""

    mode: str = "none"
    gain: float = 5.0
    speed: float = 0.7
    horizon: float = 1.0

    @classmethod
    def from_parameters(cls, p: MissionParameters) -> "NominalInput":
        return cls(p.nominal, p.nominal_gain, p.nominal_speed, p.nominal_horizon)

    @property
    def active(self) -> bool:
        return self.mode != "none"

    def moments(self, importance, positions: np.ndarray, covering=None) -> np.ndarray:
        """Each drone's (mass, mass c_x, mass c_y) for velocity(), (n, 3), from the
        importance (compressed or exact) and the partition among the covering drones."""
        positions = np.ascontiguousarray(positions, dtype=float).reshape(-1, 2)
        if self.mode == "centroid":
            return importance.cell_moments(positions, covering)
        blocks, mass = importance.block_mass()
        args = (mass, blocks.cx, blocks.cy, blocks.cell, importance.sigma, positions,
                covering_mask(covering, len(positions)), self.speed * self.horizon)
        if self.mode == "ahead":
            return ahead_targets(*args, AHEAD_HEADINGS, np.zeros((len(positions), 3)))
        return rich_targets(*args, np.zeros((len(positions), 3)))

    def velocity(self, moments, p) -> tuple[float, float]:
        """u_nom from the drone's cell moments (mass, mass x, mass y) and its position."""
        mass, mx, my = (float(v) for v in moments)
        return self._toward(mass, mx, my, float(p[0]), float(p[1]))

    def velocities(self, moments: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """velocity() of every drone, (n, 2)."""
        return np.array([self._toward(*m, *q) for m, q in zip(np.asarray(moments).tolist(),
                                                              np.asarray(positions).tolist())])

    def _toward(self, mass: float, mx: float, my: float, px: float, py: float) -> tuple[float, float]:
        if not (mass > 0.0 and math.isfinite(mx) and math.isfinite(my)):
            return 0.0, 0.0             # nothing left in the cell: no preferred direction
        ux = self.gain * (mx / mass - px)
        uy = self.gain * (my / mass - py)
        norm = math.hypot(ux, uy)
        if norm > self.speed:
            ux, uy = ux * self.speed / norm, uy * self.speed / norm
        return ux, uy


@dataclass(frozen=True)
class DroneController:
    """What one drone's controller needs: the QP, the coverage gains and the nominal input."""

    qp: CoverageQP
    gamma: float
    a: float
    nominal: NominalInput = NominalInput()

    @classmethod
    def from_parameters(cls, p: MissionParameters, solver: str | None = None) -> "DroneController":
        return cls(CoverageQP.from_parameters(p, solver), p.gamma, p.a,
                   NominalInput.from_parameters(p))

    def _solve(self, terms: CoverageTerms, positions: np.ndarray, i: int, moments) -> QPResult:
        u_nom = None if moments is None else self.nominal.velocity(moments, positions[i])
        return self.qp.solve(terms.xi1, terms.xi2, positions, i, u_nom)

    def command(self, importance, positions: np.ndarray, i: int,
                covering: np.ndarray | None = None) -> tuple[QPResult, CoverageTerms]:
        """u_i from psi and every drone's position; never raises.

        covering: which drones take part in the partition (default all). A drone that is
        held (its controller is gone) still gets collision rows, but its squares go to the
        drones still covering; drone i itself always covers."""
        positions = np.asarray(positions, dtype=float)
        if not np.isfinite(positions).all():
            return self.qp.solve(np.zeros(2), 0.0, positions, i), CoverageTerms(np.zeros(2), 0.0, 0.0)
        team, own = positions, i
        keep = None
        if covering is not None and not np.all(covering):
            keep = np.asarray(covering, dtype=bool).copy()
            keep[i] = True
            team, own = positions[keep], int(np.count_nonzero(keep[:i]))
        terms = coverage_terms(importance, team, own, self.gamma, self.a)
        moments = self.nominal.moments(importance, positions, keep)[i] if self.nominal.active else None
        return self._solve(terms, positions, i, moments), terms

    def command_from_sums(self, sums: np.ndarray, scale, positions: np.ndarray,
                          i: int, moments: np.ndarray | None = None) -> tuple[QPResult, CoverageTerms]:
        """u_i from drone i's sums over its cell computed elsewhere (coverage.model exact:
        the importance node), scale being a CoverageScale, and with a nominal input its cell
        moments (mass, mass x, mass y); never raises."""
        positions = np.asarray(positions, dtype=float)
        sums = np.asarray(sums, dtype=float)
        if not (np.isfinite(positions).all() and np.isfinite(sums).all()):
            return self.qp.solve(np.zeros(2), 0.0, positions, i), CoverageTerms(np.zeros(2), 0.0, 0.0)
        terms = terms_from_sums(sums, scale, self.gamma, self.a)
        if not self.nominal.active:
            moments = None
        elif moments is None:
            moments = (0.0, 0.0, 0.0)
        return self._solve(terms, positions, i, moments), terms

    def team_commands(self, importance, positions: np.ndarray, dt: float = 0.0,
                      covering: np.ndarray | None = None) -> list[QPResult]:
        """Every drone's command for the same importance and positions (one lock-step
        round); with dt > 0 the importance is then decayed over dt with every drone held
        (covering or not), in the same pass over its cells where the model allows.

        covering: which drones take part in the partition (default all); the others (lost
        drones) get a command too, from the partition among the covering drones and
        themselves, as DroneController.command computes it."""
        positions = np.asarray(positions, dtype=float)
        n = len(positions)
        partial = covering is not None and not np.all(covering)
        if partial or not np.isfinite(positions).all():
            out = [self.command(importance, positions, i, covering if partial else None)[0]
                   for i in range(n)]
            if dt > 0:
                importance.decay(positions, dt)
            return out
        u_nom = None
        if self.nominal.active:
            moments = self.nominal.moments(importance, positions)
            u_nom = self.nominal.velocities(moments, positions)
        xi1, xi2 = team_xi(importance.team_sums(positions, dt), importance, self.gamma, self.a)
        return self.qp.solve_team(xi1, xi2, positions, u_nom)

    def step(self, importance, positions: np.ndarray, dt: float,
             covering: np.ndarray | None = None) -> list[QPResult]:
        """TeamController: team_commands on the mission's own importance, decayed in the same
        pass."""
        return self.team_commands(importance, positions, dt, covering)

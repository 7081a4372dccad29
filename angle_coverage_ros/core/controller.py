"""One control step of the whole team: the terms of (7) and the QP (8) for every drone."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .coverage import CoverageTerms, coverage_terms, terms_from_sums
from .parameters import MissionParameters
from .qp import CoverageQP, QPResult


@dataclass(frozen=True)
class DroneController:
    """What one drone's controller needs: the QP and the coverage gains."""

    qp: CoverageQP
    gamma: float
    a: float

    @classmethod
    def from_parameters(cls, p: MissionParameters, solver: str | None = None) -> "DroneController":
        return cls(CoverageQP.from_parameters(p, solver), p.gamma, p.a)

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
        if covering is not None and not np.all(covering):
            keep = np.asarray(covering, dtype=bool).copy()
            keep[i] = True
            team, own = positions[keep], int(np.count_nonzero(keep[:i]))
        terms = coverage_terms(importance, team, own, self.gamma, self.a)
        return self.qp.solve(terms.xi1, terms.xi2, positions, i), terms

    def command_from_sums(self, sums: np.ndarray, scale, positions: np.ndarray,
                          i: int) -> tuple[QPResult, CoverageTerms]:
        """u_i from drone i's sums over its cell computed elsewhere (coverage.model exact:
        the importance node), scale being a CoverageScale; never raises."""
        positions = np.asarray(positions, dtype=float)
        sums = np.asarray(sums, dtype=float)
        if not (np.isfinite(positions).all() and np.isfinite(sums).all()):
            return self.qp.solve(np.zeros(2), 0.0, positions, i), CoverageTerms(np.zeros(2), 0.0, 0.0)
        terms = terms_from_sums(sums, scale, self.gamma, self.a)
        return self.qp.solve(terms.xi1, terms.xi2, positions, i), terms

    def team_commands(self, importance, positions: np.ndarray, dt: float = 0.0) -> list[QPResult]:
        """Every drone's command for the same importance and positions (one lock-step
        round); with dt > 0 the importance is then decayed over dt with the drones held,
        in the same pass over its cells where the model allows."""
        positions = np.asarray(positions, dtype=float)
        if not np.isfinite(positions).all():
            out = [self.command(importance, positions, i)[0] for i in range(len(positions))]
            if dt > 0:
                importance.decay(positions, dt)
            return out
        sums = importance.team_sums(positions, dt)
        return [self.qp.solve(t.xi1, t.xi2, positions, i)
                for i, t in enumerate(terms_from_sums(s, importance, self.gamma, self.a) for s in sums)]

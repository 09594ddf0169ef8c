"""What a parameter study found (`continuation.study.parameter_study`): per seed and grid point
the result code, the gait and its gibbon judgement; per point the best outcome."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..hybrid.results import RESULT_NAMES

NOT_REACHED = -1
"""The per-point result code where no converged point gave a start (`result_name`:
"not_reached")."""

OUTCOMES = ("gibbon-like", "gait, not gibbon-like", "no gait found")
"""`ParameterStudy.outcome` values: 0, 1, 2 (the best gait over the seeds at each point)."""


@dataclasses.dataclass(frozen=True)
class ParameterStudy:
    """The gaits found over a 2-D grid of two named parameters and their gibbon judgement.

    Arrays are indexed `[seed, row, column]` (row: the second axis' value, column: the
    first's); the per-point summary ones `[row, column]`.

    Attributes:
        model: the model's name.
        names: the two parameters (first axis: columns, second axis: rows).
        values: their grid values, (len(xs),) and (len(ys),).
        base: the model's own values of the two parameters (where the seeds are).
        seeds: one dict per followed gait: `label`, `gait`, `crossing`, `release_deg`,
            `rates` (at `base`).
        result: (S, ny, nx) result codes: `RESULTS` values (0 successful) or `NOT_REACHED`.
        found: (S, ny, nx) a converged gait at that point.
        rates: (S, ny, nx, n) the gait's mid-swing rates (1/s; NaN where not found).
        period: (S, ny, nx) stride period (s; NaN where not found).
        stride_length: (S, ny, nx) stride length (m; NaN where not found).
        gibbon_like: (S, ny, nx) judged gibbon-like (`judge_stride`).
        score: (S, ny, nx) the gibbon score (0 where not found).
        because: nested lists `[seed][row][column]` of the failed criteria (None: not found).
        reason: (S, ny, nx) the failed criterion with the largest deviation ("" where
            gibbon-like or not found).
        violations: nested lists of the verification checks (docs/physics.md) the gait fails on
            its simulated stride (`judge.verify.violations`; None: not found).
        duplicate_of: (S, ny, nx) an earlier seed whose gait at that point is the same
            (rates within 1e-6 1/s, the same gait; -1: none): a seed that jumped onto
            another's family, or two seeds of one family.
        outcome: (ny, nx) index into `OUTCOMES` of the best seed's gait at each point.
        best: (ny, nx) the seed whose gait is reported there (highest score; -1: none).
        seconds: wall time of the study (s), and its parts (`solve`, `judge`).
        row_calls: how many times the row program ran.
    """

    model: str
    names: tuple[str, str]
    values: tuple[np.ndarray, np.ndarray]
    base: tuple[float, float]
    seeds: list
    result: np.ndarray
    found: np.ndarray
    rates: np.ndarray
    period: np.ndarray
    stride_length: np.ndarray
    gibbon_like: np.ndarray
    score: np.ndarray
    because: list
    reason: np.ndarray
    violations: list
    duplicate_of: np.ndarray
    outcome: np.ndarray
    best: np.ndarray
    seconds: dict
    row_calls: int

    def result_name(self, s: int, i: int, j: int) -> str:
        """The name of seed s's result code at row i, column j ("successful", ...)."""
        c = int(self.result[s, i, j])
        return "not_reached" if c == NOT_REACHED else RESULT_NAMES[c]

    def to_dict(self) -> dict:
        """JSON-ready: the grid, the seeds, per point the outcome and per seed its result,
        rates, period, stride length, score and failed criteria (None where not found)."""

        def num(x):
            return None if not math.isfinite(float(x)) else float(x)

        def entry(s, i, j):
            ok = bool(self.found[s, i, j])
            return {
                "row": i,
                "column": j,
                "result": self.result_name(s, i, j),
                "rates": [num(v) for v in self.rates[s, i, j]] if ok else None,
                "period": num(self.period[s, i, j]),
                "stride_length": num(self.stride_length[s, i, j]),
                "gibbon_like": bool(self.gibbon_like[s, i, j]),
                "gibbon_score": float(self.score[s, i, j]),
                "because": self.because[s][i][j],
                "reason": str(self.reason[s, i, j]),
                "violations": self.violations[s][i][j],
                "duplicate_of": int(self.duplicate_of[s, i, j]),
            }

        ny, nx = self.outcome.shape
        return {
            "model": self.model,
            "axes": [
                {"name": n, "values": [float(v) for v in vals]}
                for n, vals in zip(self.names, self.values)
            ],
            "base": dict(zip(self.names, self.base)),
            "outcomes": list(OUTCOMES),
            "outcome": self.outcome.tolist(),
            "best": self.best.tolist(),
            "seeds": [
                {**seed, "points": [entry(s, i, j) for i in range(ny) for j in range(nx)]}
                for s, seed in enumerate(self.seeds)
            ],
            "seconds": self.seconds,
            "row_calls": self.row_calls,
        }

    def __repr__(self) -> str:
        ny, nx = self.outcome.shape
        counts = ", ".join(f"{np.sum(self.outcome == k)} {o}" for k, o in enumerate(OUTCOMES))
        return (
            f"ParameterStudy({self.model}: {self.names[0]} x {self.names[1]}, {nx} x {ny} "
            f"points, {len(self.seeds)} seeds: {counts}; {self.seconds['total']:.1f} s)"
        )

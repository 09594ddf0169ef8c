"""Deduplication of roots: the same gait within a tolerance, mirror images merged."""

from __future__ import annotations

import numpy as np

DEDUP_BLOCK = 4096  # rows compared at a time: bounds the (block x reps x P) distance array


def canonical(rates: np.ndarray, mirror: bool = True) -> np.ndarray:
    """Mirror image (all rates negated) counts as the same gait: make rate 1 >= 0.

    This is only the merge key: the search reports each mirror class by its forward-
    travelling member (stride length > 0; `run._entry`, `classify.has_mirror`).  With
    `mirror` False (a ricochet released at a fixed angle, whose mirror image is no root of
    the same problem: `classify.has_mirror`) the rows are kept as they are."""
    rates = np.atleast_2d(rates)
    if not mirror:
        return rates
    sign = np.where(rates[:, :1] < 0, -1.0, 1.0)
    return rates * sign


def relative_distance(x: np.ndarray, reps: np.ndarray) -> np.ndarray:
    """(len(x), len(reps)) distances: max over entries of |r - x| / (1 + |x|)."""
    diff = np.abs(reps[None, :, :] - x[:, None, :]) / (1.0 + np.abs(x[:, None, :]))
    return np.max(diff, axis=-1)


class Deduplicator:
    """Groups solutions as they arrive: the same gait within a tolerance of a representative
    (by default a relative tolerance on the rates, mirror images, all rates negated, merged).

    `add(rows)` returns each row's label (index into `reps`): the nearest representative
    within `tol`, or a new one; rows close to a known representative are assigned in one
    vectorised step, only new gaits loop.

    Arguments:
        tol: the largest distance of one gait.
        mirror: merge mirror images (`canonical`; with the default `key` only).
        distance: `distance(x, reps)` -> (len(x), len(reps)) distances of rows to the
            representatives (default `relative_distance`); a formulation with other
            symmetries passes its own (the asymmetric search: the smallest distance over a
            root's reflections, angles mod 2 pi).
        key: the row each solution is compared and stored as (default: `canonical`).
    """

    def __init__(self, tol: float = 1e-6, mirror: bool = True, distance=None, key=None):
        self.tol = tol
        self.mirror = mirror  # merge mirror images (`canonical`)
        self.distance = relative_distance if distance is None else distance
        self.key = (lambda rows: canonical(rows, self.mirror)) if key is None else key
        self.reps: np.ndarray | None = None

    def _nearest(self, x: np.ndarray):
        d = self.distance(x, self.reps)
        j = np.argmin(d, axis=1)
        return j, d[np.arange(len(x)), j]

    def add(self, rows) -> np.ndarray:
        x = self.key(np.asarray(rows, float))
        labels = np.full(len(x), -1)
        if len(x) == 0:
            return labels
        if self.reps is None:
            self.reps = np.empty((0, x.shape[1]))
        for start in range(0, len(x), DEDUP_BLOCK):  # bounded (block x reps) distances
            blk = slice(start, start + DEDUP_BLOCK)
            if len(self.reps):
                j, d = self._nearest(x[blk])
                labels[blk] = np.where(d <= self.tol, j, -1)
            for i in start + np.flatnonzero(labels[blk] < 0):
                if len(self.reps):
                    j, d = self._nearest(x[i : i + 1])
                    if d[0] <= self.tol:
                        labels[i] = j[0]
                        continue
                self.reps = np.concatenate([self.reps, x[i : i + 1]])
                labels[i] = len(self.reps) - 1
        return labels

    def __len__(self) -> int:
        return 0 if self.reps is None else len(self.reps)


def deduplicate(params: np.ndarray, tol: float = 1e-6, mirror: bool = True):
    """Group equal solutions (relative tolerance on the rates, mirror images merged).

    Arguments:
        params: (N, P) the solutions' rates (or parameters).
        tol: the relative tolerance, max over entries of |a - b| / (1 + |b|).
        mirror: merge mirror images (all rates negated); False where the mirror image of a
            root is not a root of the same problem (`classify.has_mirror`): then every
            representative is one of the rows.

    Returns:
        (representatives (K, P) (with rate 1 >= 0 where mirror images are merged:
        `canonical`), labels (N,) in 0..K-1, counts (K,)).
    """
    params = np.asarray(params)
    if len(params) == 0:
        return params, np.zeros(0, int), np.zeros(0, int)
    dd = Deduplicator(tol, mirror)
    labels = dd.add(params)
    return dd.reps, labels, np.bincount(labels, minlength=len(dd))

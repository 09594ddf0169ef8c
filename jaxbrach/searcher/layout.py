"""A batched search's inputs checked, and its guesses and results laid out in chunks."""

from __future__ import annotations

import math

import jax
import numpy as np

from ..gait.gaits import Gait
from ..model.chain import Chain
from ..solver.solve import check_unknowns


def search_params(model: Chain, gait: Gait, guesses, release_deg, free):
    """Check the guesses and unknowns; return (params (N, P), P, free)."""
    guesses = np.asarray(guesses, dtype=float)
    if guesses.ndim != 2 or guesses.shape[1] != model.n:
        raise ValueError(f"guesses must be (N, {model.n}) for {model.name}, got {guesses.shape}")
    n_p = gait.n_params(model)
    if free is None:
        free = (True,) * model.n + ((False,) if gait.ricochet else ())
    check_unknowns(model, gait, free)
    if gait.ricochet:
        if release_deg is None or not 0 < release_deg < 180:
            raise ValueError("ricochet search needs a release angle in (0, 180) degrees")
        extra = np.full((len(guesses), 1), math.radians(release_deg))
        params = np.concatenate([guesses, extra], axis=1)
    else:
        params = guesses
    return params, n_p, free


def search_devices(devices) -> list:
    """The devices to search on (default: all local ones), checked distinct and alike."""
    devices = list(jax.local_devices()) if devices is None else list(devices)
    if not devices or len({d.platform for d in devices}) > 1 or len(set(devices)) < len(devices):
        raise ValueError(
            f"devices must be distinct JAX devices of one platform, got {devices}; "
            "pick them with jax.local_devices(backend='cpu') or ...(backend='gpu')"
        )
    return devices


def device_interleave(n_dev: int, chunk: int):
    """(perm, unperm): the sharded layout of a call's rows, and its inverse."""
    # Device d of a call gets the call's rows d, d + n, d + 2n, ... (n devices): neighbouring
    # guesses cost alike (a grid row is one energy) and a call lasts as long as its slowest
    # device, so interleaving balances the devices (measured, two-link N = 2e4 on 2 host
    # devices: 0.40 vs 0.43-0.45 ms/guess).  `perm` maps the sharded layout to the rows.
    perm = (np.arange(n_dev)[:, None] + n_dev * np.arange(chunk)[None, :]).ravel()
    unperm = np.argsort(perm)
    return perm, unperm


def padded_chunk(rows: np.ndarray, start: int, size: int, fill: float | None = np.nan):
    """Rows start .. start + size of `rows` as one block of exactly `size` rows, so that every
    chunk is one compiled shape, and how many of them are real.  The rows past the end are
    `fill` (NaN: the Newton core codes them not finite at once) or, with `fill` None,
    copies of the last real row."""
    block = rows[start : start + size]
    real = len(block)
    if real == size:
        return np.array(block), real
    pad = np.repeat(block[-1:], size - real, axis=0) if fill is None else fill
    out = np.empty((size,) + rows.shape[1:], dtype=rows.dtype)
    out[:real], out[real:] = block, pad
    return out, real


def empty_outputs(N: int, n_p: int, model: Chain, gait: Gait) -> tuple:
    """Uninitialised per-guess result arrays (params, r, steps, code, t_rel, t_sec, y_sec)."""
    out_p = np.empty((N, n_p))
    out_r, out_k, out_c = np.empty(N), np.empty(N, int), np.empty(N, int)
    out_tr, out_ts = np.empty(N), np.empty(N)
    out_y = np.empty((N, 2 * (model.n + 2) if gait.ricochet else 2 * model.n))
    return out_p, out_r, out_k, out_c, out_tr, out_ts, out_y

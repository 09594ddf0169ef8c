"""What kind of gait a root is: progress, turns, over-the-top swings, flips in flight."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..gait.shooting import Gait
from ..model.chain import Chain

# metres: a gait is "forward" when its stride length (from one handhold to the next, along
# the ceiling) exceeds 1 mm; a shorter or backward stride is no progress
FORWARD_MIN_STRIDE = 1e-3
FLIP_SLACK = 1e-9  # rad: round-off allowed when counting whole flips (rotation / 2 pi)


def classify(model: Chain, gait: Gait, params, t_release, y_section, stride_length) -> dict:
    """Forward progress, turns of the support link, over-the-top swings, flips in flight."""
    from ..analysis.stride import VERIFY, VERIFY_SAMPLES, _segment

    n = model.n
    p = np.asarray(params)
    y0 = jnp.concatenate([jnp.zeros(n), jnp.asarray(p[:n])])
    # the same program as the verification's pinned phase (no extra compile)
    _, ys, _, _, _ = _segment(model, False, y0, 0.0, float(t_release), VERIFY, VERIFY_SAMPLES)
    ys = np.asarray(ys)
    rate1 = ys[:, n]
    turns = int(np.sum(np.sign(rate1[1:]) != np.sign(rate1[:-1])))
    if not gait.ricochet:
        turns = max(turns, gait.crossing)
    over = bool(np.max(np.abs(ys[:, 0])) > np.pi)
    flips = 0
    if gait.ricochet:
        ref = model.torso_index() if model.has_torso else 0
        ysec = np.asarray(y_section)
        rot = 2 * abs(float(ysec[2 + ref]) - float(ys[-1, ref]))
        flips = int(np.floor((rot + FLIP_SLACK) / (2 * np.pi)))
    forward = bool(stride_length is not None and stride_length > FORWARD_MIN_STRIDE)
    return {
        "forward": forward,
        "turns": turns,
        "over_the_top": over,
        "flips": flips,
        "gibbon_like": forward and not over and flips == 0 and turns <= 1,
    }

"""What kind of gait a root is: its descriptors, its mirror class's forward member, and
whether it is gibbon-like (`judge.descriptors`, `judge.gibbon`)."""

from __future__ import annotations

import numpy as np

from ..gait.gaits import Gait
from ..judge.descriptors import FORWARD_MIN_STRIDE, motion
from ..judge.gibbon import judge_stride
from ..model.chain import Chain
from ..stride.reconstruct import StrideRecord

__all__ = ["FORWARD_MIN_STRIDE", "classify_root", "has_mirror", "mirror", "motion"]


def has_mirror(gait: Gait) -> bool:
    """Whether the mirror image of a root (all rates negated: the same gait travelling the
    other way) is a root of the same shooting problem.  It is for continuous contact and
    for ricochet released by rate (both sections follow the sign of the support rate); a
    ricochet released at theta_1 = theta_rel has its mirror at -theta_rel, released on a
    down-crossing, which that problem does not describe."""
    return not gait.ricochet or gait.release_on == "rate"


def mirror(model: Chain, params) -> np.ndarray:
    """The mirror image's parameters: the rates negated (a release by rate kept)."""
    p = np.array(params, float)
    p[: model.n] = -p[: model.n]
    return p


def classify_root(model: Chain, gait: Gait, rec: StrideRecord) -> dict:
    """The class data of a verified root from its simulated stride: progress and direction
    (separate facts), the legacy tags (turns, over the top, flips), the descriptors and
    the gibbon-likeness judgement.

    Returns:
        A dict: `progress` (|stride| > FORWARD_MIN_STRIDE m), `direction` ("forward",
        "backward", "none"), `forward` (direction == "forward"), `turns` (the support rate's
        sign changes before release or the section, at least the crossing), `over_the_top`,
        `flips`, `gibbon_like`, `because` (the failed criteria), `gibbon_score`,
        `gibbon_criteria` (name -> value, limit, deviation, passed) and `descriptors`.
    """
    judged = judge_stride(model, gait, rec)
    d = judged["descriptors"]
    return {
        "progress": d["progress"],
        "direction": d["direction"],
        "forward": d["direction"] == "forward",
        "turns": d["support_reversals"],
        "over_the_top": d["over_the_top"],
        "flips": d["flips"],
        **judged,
    }

"""Is a gait gibbon-like?  Named criteria on the gait descriptors, and a score for ranking.

`gibbon_likeness(descriptors)` judges the output of `judge.descriptors.gait_descriptors`.
Every criterion turns one descriptor into a *deviation* b >= 0: 0 for a typical gibbon (or
for none of the quantity), 1 exactly at the threshold, larger beyond it.  A gait is
gibbon-like when every applicable criterion has b <= 1; `because` lists the others.  The
score is 1 / (1 + b_max^2) with b_max the largest deviation: continuous in the gait, in
(0, 1], >= 0.5 exactly for the gibbon-like gaits, and ranking them by how comfortably they
pass (the non-gibbon-like ones by how far they miss).

Thresholds and where they come from (numbers for the published body, arm reach l0 = 0.61 m,
g0 = 9.81 m/s^2; for other bodies lengths scale with l, times with sqrt(l/g), rates with
sqrt(g/l), speeds with sqrt(g l), specific energies with g l: dynamic similarity, the
Froude scaling of Alexander & Jayes 1983):

- `progress` (|stride| > 1 mm): a gait that does not move on is no locomotion.  b = 1 mm /
  |stride|.  The direction is not judged: a gait and its mirror image are the same gait.
- `stride_length`, 0.3 .. 3 m, typical 1.2 m: Usherwood & Bertram (2003, J. Exp. Biol. 206,
  1631, their Fig. 4) recorded a white-handed gibbon's continuous-contact brachiation at a
  handhold spacing D = 1.2 m.  The bounds are not measured: 0.3 m is half an arm's reach
  (less is swinging in place), 3 m is 2.5 x the measured spacing, about five arm's reaches,
  for ricochetal strides (no published distribution of ricochetal stride lengths was found).
  The publication's gibbon-like gaits (Figs. 6, 7, 14; measured here) stride 0.67-1.5 m.
  Log scale on either side of 1.2 m.
- `period`, 0.3 .. 1.5 s, typical 0.9 s: Bertram et al. (1999, J. Exp. Biol. 202, 2609)
  quote measured periods of 0.83-0.95 s for slow continuous-contact brachiation in gibbons of
  this size (and Preuschoft & Demes' 1984 pendulum prediction of 0.98 s).  1.5 s is ~1.6 x
  the slowest measured period; 0.3 s is below the shortest of the publication's gibbon-like
  gaits (Fig. 14, 0.43 s; Figs. 6 and 7: 0.81-0.88 s), ricochetal periods not being given
  in that source.  Log scale around 0.9 s.
- `speed` (|stride| / period) <= 8.3 m/s and `energy` (kinetic energy per kg at mid-swing)
  <= 35.4 J/kg: Channon et al. (2011, Biol. Lett., "The extraordinary athletic performance
  of leaping gibbons") measured gibbon *leaps* with more mass-specific work than reported
  for any other species, 35.4 J/kg, reaching 8.3 m/s at take-off: the most energetic
  movement recorded for gibbons, so an upper bound for brachiation too (35.4 J/kg is
  (8.4 m/s)^2 / 2).  b = value / limit.  (The publication's gibbon-like gaits: 0.8-3.5 m/s,
  1.5-8.1 J/kg; the 287 J gait of issue 17's search: 9.5 m/s, 54 J/kg.)
- `peak_rate` (largest |link rate|) <= 20 rad/s: calibrated, not measured (no published
  link angular velocities of brachiating gibbons were found): the publication's gibbon-like
  gaits peak at 10.2-13.7 rad/s (Figs. 6, 7 and 14, measured here), and 20 rad/s is about
  1.5 x the largest; the other eight gaits of issue 17's five-link search peak at 21-54
  rad/s.  b = value / limit.
- `elbow_bend` (five-link: largest |bend| of either elbow) <= 150 deg: the elbow's flexion
  range (about 150 deg in the clinical range-of-motion norms for humans; no measurement in
  brachiating gibbons was found).  In the plane either sign counts as flexion: a symmetric
  gait bends each elbow both ways (the bend at -t is minus that at t), which a real arm does
  by rotating about its long axis.
- `shoulder_angle` (largest |angle| between the arms, 0 in one line) <= 180 deg: beyond it
  the swing arm sweeps through the support arm (the arms cross over the head).
- `torso_swing` (largest |torso angle| from hanging) <= 90 deg: above the horizontal the
  trunk is upside down; gibbons brachiate with the trunk hanging (orthograde).
- `link_sweep` (largest turn of a link's direction over a stride) < 360 deg: hand over hand,
  each arm link turns 180 deg a stride (around the shoulder, the whole cycle of two strides is
  one turn); 360 deg or more is a windmilling link.  b = value / 360 deg.
- `com_backward` (the centre of mass's backward travel, of the stride) <= 0.2: Usherwood &
  Bertram (2003, Fig. 4C) show a small backward movement of a gibbon's centre of mass at the
  top of the swing; a body that swings back most of a stride (the publication's Fig. 8 gait:
  98 %) is not brachiating.  The bound is not measured.
- `hand_path` (the swing hand's excursion beyond the hold it catches, or behind the support
  hand after mid-swing, of the stride) <= 0.25: the hand goes to the next hold; calibrated on
  the publication's Fig. 6 gait, whose swing hand reaches 0.18 stride beyond the hold and
  returns (Fig. 8's swing hand goes 0.91 stride behind the support hand).
- `below_ceiling` (the smallest distance below the ceiling of any body point) >= 0 and
  `hands_below_ceiling` (the highest any hand rises) <= 1 um: the ceiling is solid and a
  hand that touches it grabs (docs/physics.md, "The setting"), so a body or hand above it is
  not a motion of the model's world.  b = 1 - clearance / (l / 2) (0 with the body half an
  arm's reach or more below the ceiling) and b = height / 1 um (the gaits' own hands peak at
  the ceiling, +-1e-12 m), beyond 1 um growing by 1 per tenth of an arm's reach.
"""

from __future__ import annotations

import dataclasses
import math

L0 = 0.61  # m: the published body's arm reach, for which the thresholds are given
G0 = 9.81  # m/s^2


@dataclasses.dataclass(frozen=True)
class Criterion:
    """One gibbon criterion (`CRITERIA`).

    Attributes:
        key: the descriptor it judges (`gait_descriptors`; "hand_excursion_fraction" is
            max(hand_overshoot, hand_behind) / |stride|).
        kind: how the deviation b is computed: "log" (limits = (lo, typical, hi); b on a
            log scale either side of typical), "max" (b = value / limit), "progress"
            (b = limit / |value|), "clearance" (b = 1 - value / (l / 2), >= 0), "touch"
            (b = value / limit up to the limit, then 1 + the excess / (l / 10)).
        limits: the limit(s) for the published body (arm reach 0.61 m, g = 9.81 m/s^2).
        unit: their unit, which sets how they scale with the body.
        what: a few words on what it means.
        scaled: False for limits that do not scale with the body.
    """

    key: str
    kind: str
    limits: float | tuple[float, float, float] | None
    unit: str
    what: str
    scaled: bool = True


CRITERIA: dict[str, Criterion] = {
    "progress": Criterion("stride_length", "progress", 1e-3, "m", "moves on", scaled=False),
    "stride_length": Criterion("stride_length", "log", (0.3, 1.2, 3.0), "m", "handhold spacing"),
    "period": Criterion("period", "log", (0.3, 0.9, 1.5), "s", "stride period"),
    "speed": Criterion("speed", "max", 8.3, "m/s", "mean forward speed"),
    "energy": Criterion("specific_kinetic_energy", "max", 35.4, "J/kg", "mid-swing kinetic energy"),
    "peak_rate": Criterion("peak_rate", "max", 20.0, "rad/s", "fastest link rate"),
    "elbow_bend": Criterion("elbow_bend_max_deg", "max", 150.0, "deg", "elbow bend"),
    "shoulder_angle": Criterion("shoulder_angle_max_deg", "max", 180.0, "deg", "between arms"),
    "torso_swing": Criterion("torso_swing_max_deg", "max", 90.0, "deg", "torso from hanging"),
    "link_sweep": Criterion("link_sweep_max_deg", "max", 360.0, "deg", "a link's turn a stride"),
    "com_backward": Criterion("com_backward_fraction", "max", 0.2, "stride", "body swings back"),
    "hand_path": Criterion("hand_excursion_fraction", "max", 0.25, "stride", "hand off its way"),
    "below_ceiling": Criterion("body_clearance", "clearance", None, "m", "body under ceiling"),
    "hands_below_ceiling": Criterion(
        "max_hand_height", "touch", 1e-6, "m", "no hand above the ceiling", scaled=False
    ),
}
"""The gibbon criteria by name (`Criterion`: the descriptor judged, how, its limits for the
published body); the module docstring gives each threshold's source."""

# how a limit in each unit scales with the body: exponents of (l / l0) and (g / g0)
_SCALING = {
    "m": (1.0, 0.0),
    "s": (0.5, -0.5),
    "m/s": (0.5, 0.5),
    "J/kg": (1.0, 1.0),
    "rad/s": (-0.5, 0.5),
}


def _scale(c: Criterion, reach: float, g: float) -> float:
    if not c.scaled:
        return 1.0
    a, b = _SCALING.get(c.unit, (0.0, 0.0))
    return (reach / L0) ** a * (g / G0) ** b


def _derived(d: dict) -> dict:
    """The one descriptor combination a criterion judges: the swing hand's excursion."""
    dist = max(abs(d["stride_length"]), 1e-300)
    exc = None
    if d.get("hand_overshoot") is not None:
        exc = max(d["hand_overshoot"], d["hand_behind"]) / dist
    return {**d, "hand_excursion_fraction": exc}


def _deviation(c: Criterion, value: float, scale: float, reach: float) -> float:
    """b: 0 typical, 1 at the threshold."""
    if c.kind == "progress":
        return math.inf if value == 0 else c.limits * scale / abs(value)
    if c.kind == "max":
        return max(value, 0.0) / (c.limits * scale)
    if c.kind == "clearance":
        return max(1.0 - value / (0.5 * reach), 0.0)
    if c.kind == "touch":  # 1 um is the threshold, then 1 per tenth of an arm's reach
        h = max(value, 0.0)
        return h / c.limits if h <= c.limits else 1.0 + (h - c.limits) / (0.1 * reach)
    lo, mid, hi = (x * scale for x in c.limits)  # "log"
    v = abs(value)
    if v <= 0:
        return math.inf
    if v >= mid:
        return math.log(v / mid) / math.log(hi / mid)
    return math.log(mid / v) / math.log(mid / lo)


def _limits_text(c: Criterion, scale: float) -> str:
    if c.kind == "log":
        lo, _, hi = (x * scale for x in c.limits)
        return f"{lo:.3g}..{hi:.3g} {c.unit}"
    if c.kind == "progress":
        return f"|value| > {c.limits * scale:.3g} {c.unit}"
    if c.kind == "clearance":
        return ">= 0 m"
    if c.kind == "touch":
        return f"<= {c.limits:.3g} {c.unit}"
    return f"<= {c.limits * scale:.4g} {c.unit}"


def gibbon_likeness(descriptors: dict) -> dict:
    """Judge a gait's descriptors against the gibbon criteria (module docstring).

    Arguments:
        descriptors: `gait_descriptors(...)` of the gait (it needs `arm_reach` and `g`
            for the body's scale; without them the published body's are used).

    Returns:
        {"gibbon_like": bool, "because": [names of the failed criteria], "score": float in
        (0, 1] (>= 0.5 exactly when gibbon-like), "criteria": {name: {"value", "limit"
        (text, units included), "deviation" (b), "passed", "applies"}}}.  A criterion that
        does not apply to the model (no elbows, no torso, no swing hand) has value None and
        passes.
    """
    d = _derived(descriptors)
    reach = float(d.get("arm_reach", L0))
    g = float(d.get("g", G0))
    criteria, worst = {}, 0.0
    for name, c in CRITERIA.items():
        value = d.get(c.key)
        scale = _scale(c, reach, g)
        entry = {"value": value, "limit": _limits_text(c, scale), "what": c.what}
        if value is None:  # not a part of this model
            entry.update(deviation=None, passed=True, applies=False)
        else:
            b = float(_deviation(c, float(value), scale, reach))
            b = math.inf if math.isnan(b) else b  # an unmeasurable gait fails
            entry.update(deviation=b, passed=bool(b <= 1.0), applies=True)
            worst = max(worst, b)
        criteria[name] = entry
    because = [nm for nm, c in criteria.items() if not c["passed"]]
    score = 0.0 if math.isinf(worst) else 1.0 / (1.0 + worst * worst)
    return {"gibbon_like": not because, "because": because, "score": score, "criteria": criteria}


def judge_stride(model, gait, rec) -> dict:
    """The descriptors of a simulated stride and their gibbon judgement, as report keys.

    Arguments:
        model: the model (`Chain`) the record was simulated with.
        gait: its `Gait`.
        rec: the `StrideRecord` (`simulate_strides`; the first stride is judged).

    Returns:
        {"gibbon_like": bool, "because": [failed criteria], "gibbon_score": float,
        "gibbon_criteria": {name: {...}}, "descriptors": {...}} (`gibbon_likeness`,
        `gait_descriptors`).
    """
    from .descriptors import gait_descriptors

    d = gait_descriptors(model, gait, rec)
    judged = gibbon_likeness(d)
    return {
        "gibbon_like": judged["gibbon_like"],
        "because": judged["because"],
        "gibbon_score": judged["score"],
        "gibbon_criteria": judged["criteria"],
        "descriptors": d,
    }

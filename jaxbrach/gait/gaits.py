"""The gaits: continuous contact or ricochet, the section's crossing and the release rule."""

from __future__ import annotations

import equinox as eqx

from ..model.chain import Chain

GAITS = ("continuous", "ricochet")


class Gait(eqx.Module):
    """A symmetric gait: `continuous` contact or `ricochet` (with flight).

    Arguments:
        kind: "continuous" or "ricochet".
        crossing: continuous contact: the section is the `crossing`-th zero of the section
            scalar (theta_1 rate for one-link support arms, else the shoulder's vertical
            velocity) after t = 0.  Ricochet released by rate: the release comes before the
            `crossing`-th zero of theta_1 rate.
        release_on: ricochet only: "angle" (release at theta_1 = theta_rel, the published
            rule) or "rate" (release when |theta_1 rate| falls to epsilon, the point's last
            entry, in 1/s: the regular parameter of a ricochet family near its zero-flight
            end, where a continuous-contact gait is the member with epsilon = 0;
            docs/physics.md, "Continuous contact as the end of a ricochet family").
    """

    kind: str = eqx.field(static=True)
    crossing: int = eqx.field(static=True, default=1)
    release_on: str = eqx.field(static=True, default="angle")

    def __check_init__(self):
        if self.kind not in GAITS:
            raise ValueError(f"unknown gait {self.kind!r}; known gaits: {', '.join(GAITS)}")
        if not isinstance(self.crossing, int) or self.crossing < 1:
            raise ValueError(f"crossing must be an integer >= 1, got {self.crossing!r}")
        if self.release_on not in ("angle", "rate"):
            raise ValueError(f"release_on must be 'angle' or 'rate', got {self.release_on!r}")

    @property
    def ricochet(self) -> bool:
        return self.kind == "ricochet"

    def n_params(self, model: Chain) -> int:
        """Rates plus (ricochet) the release angle."""
        return model.n + (1 if self.ricochet else 0)

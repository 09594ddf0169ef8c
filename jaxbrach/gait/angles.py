"""Release angles as users give them: degrees at the edge (`release_deg=`, `--release`),
radians inside a point.  A value that looks like the other unit is said so, in the words of
the slot it came through."""

from __future__ import annotations

import math

RADIANS_LIKE_DEG = 2.0  # a release in degrees below this looks like radians: a warning


class ReleaseUnitWarning(UserWarning):
    """A release angle that looks like the other unit (its own category, so that the
    command line, which says it in its flags' words, can silence the library's)."""


def radians_in_degrees_slot(deg: float, name: str) -> str | None:
    """The warning for the release angle `deg`, given in degrees through `name`
    (`release_deg=`, `--release`), where it looks like radians; None where it does not."""
    if deg >= RADIANS_LIKE_DEG:
        return None
    return (
        f"{name} {deg:g} is below {RADIANS_LIKE_DEG:g} degrees: is it in radians? "
        f"({deg:g} rad = {math.degrees(deg):.4g} degrees; {name} takes degrees)"
    )

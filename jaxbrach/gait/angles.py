"""Release angles as users give them: degrees at the edge (`release_deg=`, `--release`),
radians inside a point.  A value that looks like the other unit is said so, in the words of
the slot it came through."""

from __future__ import annotations

import math
import warnings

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


def warn_radians_in_degrees_slot(deg: float, name: str, stacklevel: int = 3) -> None:
    """`ReleaseUnitWarning` where the release `deg`, given in degrees through `name`,
    looks like radians (`radians_in_degrees_slot`)."""
    hint = radians_in_degrees_slot(deg, name)
    if hint is not None:
        warnings.warn(hint, ReleaseUnitWarning, stacklevel=stacklevel)


def release_in_radians(value, name: str) -> float:
    """A point's release angle (radians, in (0, pi)); else a `ValueError` in the words of
    the slot `name`, saying so where the value looks like degrees (pi <= value < 180)."""
    v = float(value)
    if math.isfinite(v) and 0.0 < v < math.pi:
        return v
    hint = ""
    if math.isfinite(v) and math.pi <= v < 180.0:
        hint = f"; {v:g} looks like degrees: math.radians({v:g}) = {math.radians(v):.6g} rad"
    raise ValueError(f"{name} = {v:g}: the release angle here is in radians, in (0, pi){hint}")


def check_point_release(point, n: int, gait, name: str = "point") -> None:
    """For a point of a ricochet `gait` released at an angle (rates, then the angle), its
    release in radians (`release_in_radians`, named `name[n]`); nothing for other gaits
    (continuous contact; a ricochet released by rate, whose last entry is a rate)."""
    if gait.ricochet and gait.release_on == "angle" and len(point) > n:
        release_in_radians(point[n], f"{name}[{n}]")

"""Body segments and the rules that combine them into links.

Everything here is plain Python floats: these are the *inputs* from which the
model parameters are derived, as docs/physics.md, "The models" describes (cylinders of
density 1000 kg/m^3, straight glued segments, collapsed point masses, the
parallel-axis theorem).  Nothing is typed in twice: the published derived
values are reproduced by computation.
"""

from __future__ import annotations

import dataclasses
import math

DENSITY = 1000.0  # kg/m^3


@dataclasses.dataclass(frozen=True)
class Link:
    """A rigid link: a straight bar with its mass distributed along its axis.

    Arguments:
        name: a label ("forearm", "torso", ...).
        length: hinge-to-end length (m).
        mass: total mass (kg); 0 for a massless (distance-constraint) link.
        com: distance of the centre of mass from the link's *proximal* end (m),
            the end nearer the shoulder (the shoulder for arms, upper arms and
            the torso, the elbow for forearms).
        inertia: moment of inertia about the link's own centre of mass (kg m^2).
    """

    name: str
    length: float
    mass: float
    com: float
    inertia: float

    def __post_init__(self):
        if not (self.length >= 0 and math.isfinite(self.length)):
            raise ValueError(f"link {self.name!r}: length must be >= 0, got {self.length}")
        if not (self.mass >= 0 and math.isfinite(self.mass)):
            raise ValueError(f"link {self.name!r}: mass must be >= 0, got {self.mass}")
        if not (self.inertia >= 0 and math.isfinite(self.inertia)):
            raise ValueError(f"link {self.name!r}: inertia must be >= 0, got {self.inertia}")
        if self.mass > 0 and not (-1e-12 <= self.com <= self.length + 1e-12):
            raise ValueError(
                f"link {self.name!r}: com must lie on the link (0..{self.length}), got {self.com}"
            )

    @property
    def massless(self) -> bool:
        return self.mass == 0.0 and self.inertia == 0.0


def cylinder(name: str, length: float, radius: float, density: float = DENSITY) -> Link:
    """A solid cylinder, as a link from one end face to the other.

    m = rho pi r^2 L, COM at mid-length, I_cm = m (3 r^2 + L^2) / 12.

    Arguments:
        name: the link's label.
        length: L (m).
        radius: r (m).
        density: rho (kg/m^3; default 1000, docs/physics.md, "The models").

    Returns:
        The `Link`.
    """
    mass = density * math.pi * radius**2 * length
    return Link(name, length, mass, length / 2, mass * (3 * radius**2 + length**2) / 12)


def cylinder_of_mass(name: str, length: float, radius: float, mass: float) -> Link:
    """A cylinder of a given mass (the rigid-body model's body)."""
    return Link(name, length, mass, length / 2, mass * (3 * radius**2 + length**2) / 12)


def point_mass(name: str, mass: float) -> Link:
    """A point mass, as a zero-length link (inertia 0).

    Arguments:
        name: the link's label.
        mass: its mass (kg).

    Returns:
        The `Link`: place it on another with `glue(name, link, (point, offset))`.
    """
    return Link(name, 0.0, mass, 0.0, 0.0)


def massless(name: str, length: float) -> Link:
    """A massless link of a given length: a rigid distance constraint.

    Arguments:
        name: the link's label.
        length: its length (m).

    Returns:
        The `Link` (mass and inertia 0): an arm of such links is placed for free at the
        catch and is not a degree of freedom (the rigid-body and point-mass models).
    """
    return Link(name, length, 0.0, 0.0, 0.0)


def glue(name: str, *parts: Link | tuple[Link, float]) -> Link:
    """Combine parts rigidly along one axis into a single link.

    Each part is either a `Link`, placed end to end after the previous parts, or
    a pair `(link, offset)`, placed with its proximal end at `offset` from the
    new link's proximal end without lengthening it (a point mass collapsed onto
    the axis, say).  Masses add, the COM is the mass-weighted mean and the
    inertia about the new COM follows from the parallel-axis theorem.

    Arguments:
        name: the new link's label.
        parts: `Link`s end to end, or `(link, offset)` pairs placed at `offset` (m).

    Returns:
        The combined `Link` (massless if every part is).
    """
    placed = []
    end = 0.0
    for part in parts:
        if isinstance(part, tuple):
            link, offset = part
            placed.append((link, offset))
            end = max(end, offset + link.length)
        else:
            placed.append((part, end))
            end += part.length
    mass = sum(link.mass for link, _ in placed)
    if mass == 0.0:
        return massless(name, end)
    com = sum(link.mass * (offset + link.com) for link, offset in placed) / mass
    inertia = sum(
        link.inertia + link.mass * (offset + link.com - com) ** 2 for link, offset in placed
    )
    return Link(name, end, mass, com, inertia)


# --- The body-segment table of docs/physics.md (lengths and radii in m) --------

SEGMENTS: dict[str, tuple[float, float]] = {
    "hand": (0.11, 0.01),
    "forearm": (0.26, 0.02),
    "upper arm": (0.24, 0.025),
    "torso": (0.27, 0.065),
    "thigh": (0.20, 0.02),
    "shank": (0.17, 0.0175),
    "foot": (0.14, 0.01),
}
"""The body-segment table of docs/physics.md: name -> (length, radius) in m, cylinders of density
1000 kg/m^3 (`segment(name)` is one as a `Link`)."""


def segment(name: str) -> Link:
    """The cylinder of one row of the body-segment table.

    Arguments:
        name: a row of `SEGMENTS` ("hand", "forearm", "upper arm", "torso", "thigh",
            "shank", "foot").

    Returns:
        The segment's cylinder `Link` (density 1000 kg/m^3).
    """
    length, radius = SEGMENTS[name]
    return cylinder(name, length, radius)


def legs_mass() -> float:
    """Both thighs, shanks and feet."""
    return 2 * sum(segment(s).mass for s in ("thigh", "shank", "foot"))

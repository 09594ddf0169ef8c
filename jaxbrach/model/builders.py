"""The embedded models of MODELS.md, built from the body-segment table."""

from __future__ import annotations

from collections.abc import Callable

from .chain import Chain
from .segments import (
    Link,
    cylinder_of_mass,
    glue,
    legs_mass,
    massless,
    point_mass,
    segment,
)


def arm_link() -> Link:
    """Upper arm + forearm + hand in a straight line from the shoulder (0.61 m)."""
    return glue("arm", segment("upper arm"), segment("forearm"), segment("hand"))


def torso_link() -> Link:
    """The torso cylinder from the shoulder, legs collapsed into a point mass at its end."""
    torso = segment("torso")
    return glue("torso", torso, (point_mass("legs", legs_mass()), torso.length))


def forearm_link() -> Link:
    """Forearm + hand from the elbow (0.37 m)."""
    return glue("forearm", segment("forearm"), segment("hand"))


def upper_arm_link() -> Link:
    """The upper-arm cylinder alone, from the shoulder (0.24 m)."""
    return glue("upper arm", segment("upper arm"))


def two_link() -> Chain:
    """Two arms; each carries half the torso link's mass as a point mass at the shoulder.

    Parameters: `arm.*` are the bare (three-link) arm's, `shoulder.mass` the whole torso
    link's mass; the links are the combined published two-link arm (MODELS.md)."""
    return Chain.build(
        "two-link",
        [arm_link()],
        shoulder_mass=torso_link().mass,
        shoulder_in_arms=True,
        part_names=("arm",),
    )


def three_link() -> Chain:
    """Two straight arms (upper arm + forearm + hand) and the torso, legs at its end."""
    return Chain.build("three-link", [arm_link()], torso=torso_link(), part_names=("arm",))


def five_link(compliance: float = 1.0) -> Chain:
    """Forearms, upper arms and torso.  `compliance` is the elbows' (`elbow.compliance`):
    1 = free pin joints (the five-link model), 0 = locked (the three-link arm exactly)."""
    return Chain.build(
        "five-link",
        [upper_arm_link(), forearm_link()],
        torso=torso_link(),
        joint_names=("elbow", "hand"),
        part_names=("upper", "forearm"),
        compliant_joint=0,
        compliance=compliance,
    )


def rigid_body(
    arm_length: float = 0.55, mass: float = 5.07, length: float = 0.60, radius: float = 0.125
) -> Chain:
    """A rigid body (a cylinder hinged at its top face) on massless arms."""
    body = cylinder_of_mass("body", length, radius, mass)
    return Chain.build("rigid-body", [massless("arm", arm_length)], torso=body, torso_part="body")


def point_mass_model(arm_length: float | None = None, mass: float | None = None) -> Chain:
    """A point mass at the shoulder on massless arms (Bertram et al. 1999).

    Defaults: the arm length (0.61 m) and total body mass of the segment models.
    """
    if arm_length is None:
        arm_length = arm_link().length
    if mass is None:
        mass = 2 * arm_link().mass + torso_link().mass
    return Chain.build(
        "point-mass", [massless("arm", arm_length)], shoulder_mass=mass, shoulder_param="mass.mass"
    )


def custom_chain(
    name: str,
    arm: list[Link],
    torso: Link | None = None,
    shoulder_mass: float = 0.0,
    joint_names: list[str] | None = None,
) -> Chain:
    """Your own chain: one arm from the shoulder outward (copied for both hands),
    an optional torso, an optional shoulder point mass.

    Example (a seven-link model with wrists):
        custom_chain("seven-link",
                     [upper_arm_link(), glue("forearm", segment("forearm")),
                      glue("hand", segment("hand"))],
                     torso=torso_link(), joint_names=["elbow", "wrist", "hand"])
    """
    return Chain.build(name, arm, torso=torso, shoulder_mass=shoulder_mass, joint_names=joint_names)


MODELS: dict[str, Callable[[], Chain]] = {
    "point-mass": point_mass_model,
    "rigid-body": rigid_body,
    "two-link": two_link,
    "three-link": three_link,
    "five-link": five_link,
}


def get_model(name: str, parameters: dict | None = None) -> Chain:
    """The embedded model of that name, with some named parameters replaced.

    Raises:
        ValueError: for an unknown name (listing the known ones), an unknown parameter name
            (listing the model's) or an invalid value (with its range).
    """
    try:
        model = MODELS[name]()
    except KeyError:
        raise ValueError(f"unknown model {name!r}; known models: {', '.join(MODELS)}") from None
    return model.replace(parameters) if parameters else model

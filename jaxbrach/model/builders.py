"""The embedded models (docs/physics.md, "The models"), built from the body-segment table."""

from __future__ import annotations

import contextvars
from collections.abc import Callable
from typing import TYPE_CHECKING

from .segments import (
    Link,
    cylinder_of_mass,
    glue,
    legs_mass,
    massless,
    point_mass,
    segment,
)

if TYPE_CHECKING:
    from .chain import Chain

_RECORD: contextvars.ContextVar[bool] = contextvars.ContextVar("jaxbrach_record", default=False)


def _build(name: str, arm, **kwargs) -> Chain:
    """`Chain.build`, or while `build_arguments` records, its arguments (no jax needed)."""
    if _RECORD.get():
        return (name, arm, kwargs)  # type: ignore[return-value]
    from .chain import Chain

    return Chain.build(name, arm, **kwargs)


def build_arguments(name: str) -> tuple[str, list, dict]:
    """(name, arm links, keyword arguments) that the embedded model `name`'s builder passes
    to `Chain.build`, without building it (`model.table`: `jaxbrach params` without jax).

    Raises:
        ValueError: an unknown name (listing the known ones).
    """
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; known models: {', '.join(MODELS)}")
    token = _RECORD.set(True)
    try:
        return MODELS[name]()  # type: ignore[return-value]
    finally:
        _RECORD.reset(token)


def arm_link() -> Link:
    """Upper arm + forearm + hand in a straight line from the shoulder (0.61 m).

    Returns:
        The three-link arm `Link` (docs/physics.md, "The models"), COM from the shoulder.
    """
    return glue("arm", segment("upper arm"), segment("forearm"), segment("hand"))


def torso_link() -> Link:
    """The torso cylinder from the shoulder, legs collapsed into a point mass at its end.

    Returns:
        The torso `Link` of the three- and five-link models (0.27 m).
    """
    torso = segment("torso")
    return glue("torso", torso, (point_mass("legs", legs_mass()), torso.length))


def forearm_link() -> Link:
    """Forearm + hand from the elbow (0.37 m).

    Returns:
        The five-link forearm `Link`, COM from the elbow.
    """
    return glue("forearm", segment("forearm"), segment("hand"))


def upper_arm_link() -> Link:
    """The upper-arm cylinder alone, from the shoulder (0.24 m).

    Returns:
        The five-link upper-arm `Link`.
    """
    return glue("upper arm", segment("upper arm"))


def two_link() -> Chain:
    """Two arms; each carries half the torso link's mass as a point mass at the shoulder.

    Parameters: `arm.*` are the bare (three-link) arm's, `shoulder.mass` the whole torso
    link's mass; the links are the combined published two-link arm
    (docs/published-gaits.md, "Derived link parameters").

    Returns:
        The "two-link" `Chain` (state: support arm, swing arm).
    """
    return _build(
        "two-link",
        [arm_link()],
        shoulder_mass=torso_link().mass,
        shoulder_in_arms=True,
        part_names=("arm",),
    )


def three_link() -> Chain:
    """Two straight arms (upper arm + forearm + hand) and the torso, legs at its end.

    Returns:
        The "three-link" `Chain` (state: support arm, swing arm, torso).
    """
    return _build("three-link", [arm_link()], torso=torso_link(), part_names=("arm",))


def five_link(compliance: float = 1.0) -> Chain:
    """Forearms, upper arms and torso.

    Arguments:
        compliance: the elbows' `elbow.compliance` in [0, 1]: 1 = free pin joints (the
            five-link model), 0 = locked (the three-link arm exactly; docs/physics.md,
            "Homotopies between models").

    Returns:
        The "five-link" `Chain` (state: support forearm, support upper arm, swing upper
        arm, swing forearm, torso).
    """
    return _build(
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
    """A rigid body (a cylinder hinged at its top face) on massless arms.

    Arguments:
        arm_length: the massless arm's length (m).
        mass: the body's mass (kg).
        length: the body cylinder's length (m); its COM is at mid-length.
        radius: the body cylinder's radius (m), for its inertia.

    Returns:
        The "rigid-body" `Chain` (state: arm, body; the swing arm is placed for free).
    """
    body = cylinder_of_mass("body", length, radius, mass)
    return _build("rigid-body", [massless("arm", arm_length)], torso=body, torso_part="body")


def point_mass_model(arm_length: float | None = None, mass: float | None = None) -> Chain:
    """A point mass at the shoulder on massless arms (Bertram et al. 1999).

    Arguments:
        arm_length: the arm's length (m); default that of the segment models (0.61 m).
        mass: the point mass (kg); default the total body mass of the segment models.

    Returns:
        The "point-mass" `Chain` (state: the arm's angle).
    """
    if arm_length is None:
        arm_length = arm_link().length
    if mass is None:
        mass = 2 * arm_link().mass + torso_link().mass
    return _build(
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

    Arguments:
        name: the model's name (static: programs are compiled per name).
        arm: the arm's links from the shoulder outward (`Link`, `glue`, `segment`, ...).
        torso: a link hinged at the shoulder, hanging from it; None for no torso.
        shoulder_mass: a point mass at the shoulder (kg), parameter `shoulder.mass`.
        joint_names: names of the arm's joints from the shoulder outward, the hand last
            (default "joint 1", ..., "hand").

    Returns:
        A `Chain`; every name of `chain.parameters()` can be replaced, traced and
        differentiated like the embedded models'.

    Example:
        A seven-link model with wrists:

        ```python
        custom_chain("seven-link",
                     [upper_arm_link(), glue("forearm", segment("forearm")),
                      glue("hand", segment("hand"))],
                     torso=torso_link(), joint_names=["elbow", "wrist", "hand"])
        ```
    """
    return _build(name, arm, torso=torso, shoulder_mass=shoulder_mass, joint_names=joint_names)


MODELS: dict[str, Callable[[], Chain]] = {
    "point-mass": point_mass_model,
    "rigid-body": rigid_body,
    "two-link": two_link,
    "three-link": three_link,
    "five-link": five_link,
}
"""The embedded models (docs/physics.md, "The models"): CLI name -> builder (no arguments)."""


def get_model(name: str, parameters: dict | None = None) -> Chain:
    """The embedded model of that name, with some named parameters replaced.

    Arguments:
        name: one of `MODELS` ("point-mass", "rigid-body", "two-link", "three-link",
            "five-link").
        parameters: {NAME: value} to replace (`jaxbrach params MODEL` lists the names).

    Returns:
        The `Chain`.

    Raises:
        ValueError: for an unknown name (listing the known ones), an unknown parameter name
            (listing the model's) or an invalid value (with its range).
    """
    try:
        model = MODELS[name]()
    except KeyError:
        raise ValueError(f"unknown model {name!r}; known models: {', '.join(MODELS)}") from None
    return model.replace(parameters) if parameters else model

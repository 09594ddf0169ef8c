"""Physical parameters by name: a static structure plus one parameter per physical part.

A model is a `Structure` (static: which parts exist, which are massless, where the torso
and the shoulder point mass are, which arm joint has a relative-rotation inertia) and a
flat parameter pytree `{NAME: 0-d array}` with names `PART.FIELD` (docs/json.md, "params"):

- an arm part (`arm`; `upper` and `forearm` for the five-link model) is *one* part used by
  both arms, so the hand-swap symmetry holds by construction: `PART.length`, and where it
  has mass `PART.mass`, `PART.com` (from its shoulder-side end) and `PART.inertia` (about
  its own COM);
- the torso (`torso`; `body` for the rigid-body model), hinged at the shoulder: `.length`,
  `.mass`, `.com` (distance of its COM from the hinge; 0 = hinged at its COM, its rotation
  decoupled: docs/physics.md, "Homotopies between models"), `.inertia`;
- `shoulder.mass` (`mass.mass` for the point-mass model): a point mass at the shoulder;
- `elbow.compliance` (five-link): c in [0, 1] sets the elbows' relative-rotation inertia
  J = J_ref (1 - c) / c: c = 0 locks the elbows (the three-link arm), c = 1 frees them;
- `g`.

Which links exist and which are degrees of freedom is decided by the structure, never by
parameter values, so any parameter can be traced (`jax.jacfwd` with respect to it works).
Values are checked at the API edge (`validate`) when they are concrete.  This module
does not import jax (`jaxbrach params` builds a model's table without it: `model.table`).
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np

FIELDS = ("length", "mass", "com", "inertia")
G = 9.81  # m/s^2, the default of every model
COM_TOL = 1e-12  # an arm part's COM may sit this far (m) outside the part (rounding)


@dataclasses.dataclass(frozen=True)
class Structure:
    """What a chain is made of (static; hashable).

    Attributes:
        arm_parts: parameter names of the arm parts, from the shoulder outward.
        arm_labels: their display names ("upper arm", "forearm", ...).
        massless: per arm part, whether it is massless (only a length: a distance
            constraint).
        torso_part: the torso's parameter name (None: no torso).
        torso_label: the torso's display name.
        shoulder_param: the name of the shoulder point-mass parameter (None: no such mass).
        shoulder_in_arms: the two-link convention: each arm's shoulder-side link carries
            half the shoulder mass (so the links are the published combined two-link arm).
        compliant_joint: index a of the arm joint (between arm parts a and a + 1) with a
            relative-rotation inertia set by `compliance_param` (None: rigid pin joints).
        compliance_param: the name of that joint's compliance parameter
            ("elbow.compliance"; None without a compliant joint).
    """

    arm_parts: tuple[str, ...]
    arm_labels: tuple[str, ...]
    massless: tuple[bool, ...]
    torso_part: str | None = None
    torso_label: str | None = None
    shoulder_param: str | None = None
    shoulder_in_arms: bool = False
    compliant_joint: int | None = None
    compliance_param: str | None = None

    @property
    def has_swing_arm(self) -> bool:
        return not all(self.massless)

    def names(self) -> tuple[str, ...]:
        """Every parameter name, in a fixed display order."""
        out = []
        for part, massless in zip(self.arm_parts, self.massless):
            out += [f"{part}.length"] if massless else [f"{part}.{f}" for f in FIELDS]
        if self.torso_part is not None:
            out += [f"{self.torso_part}.{f}" for f in FIELDS]
        if self.shoulder_param is not None:
            out.append(self.shoulder_param)
        if self.compliance_param is not None:
            out.append(self.compliance_param)
        out.append("g")
        return tuple(out)

    def link_names(self) -> tuple[str, ...]:
        """The state links' display names: support arm from the hand, swing arm, torso."""
        labels = self.arm_labels
        return tuple(
            [f"support {lab}" for lab in labels[::-1]]
            + ([f"swing {lab}" for lab in labels] if self.has_swing_arm else [])
            + ([self.torso_label] if self.torso_part is not None else [])
        )

    def flight_dof(self) -> tuple[bool, ...]:
        """Per state link, whether it is a degree of freedom in free flight: a support link
        moves mass in flight (base at the shoulder) only if it or a link between it and the
        hand has mass; swing links and the torso always do."""
        k = len(self.arm_parts)
        support = [not all(self.massless[k - 1 - j] for j in range(i + 1)) for i in range(k)]
        swing = [True] * k if self.has_swing_arm else []
        return tuple(support + swing + ([True] if self.torso_part is not None else []))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> Structure:
        tuples = {"arm_parts", "arm_labels", "massless"}
        return cls(**{k: tuple(v) if k in tuples else v for k, v in d.items()})


def part_values(structure: Structure, params: dict, a: int):
    """(length, mass, com, inertia) of arm part a as arrays (zeros where massless)."""
    p = structure.arm_parts[a]
    if structure.massless[a]:
        z = np.zeros(())
        return params[f"{p}.length"], z, z, z
    return tuple(params[f"{p}.{f}"] for f in FIELDS)


def shoulder_mass(structure: Structure, params: dict):
    if structure.shoulder_param is None:
        return np.zeros(())
    return params[structure.shoulder_param]


def arm_links(structure: Structure, params: dict):
    """The arm's links from the shoulder outward, as (length, mass, com, inertia) arrays,
    with the two-link convention applied (half the shoulder mass on each arm's first link:
    a point mass at offset 0, parallel-axis theorem)."""
    links = [part_values(structure, params, a) for a in range(len(structure.arm_parts))]
    if structure.shoulder_in_arms:
        length, m, c, inertia = links[0]
        half = shoulder_mass(structure, params) / 2
        m2 = m + half
        c2 = m * c / m2
        links[0] = (length, m2, c2, inertia + m * (c - c2) ** 2 + half * c2**2)
    return links


def state_links(structure: Structure, params: dict):
    """Per state link (support arm from the hand, swing arm, torso): (length, mass, com,
    inertia), and the shoulder point mass that the dynamics sees (arrays or floats, as
    `params`' values are)."""
    arm = arm_links(structure, params)
    links = arm[::-1] + (arm if structure.has_swing_arm else [])
    if structure.torso_part is not None:
        t = structure.torso_part
        links = links + [tuple(params[f"{t}.{f}"] for f in FIELDS)]
    ms = np.zeros(()) if structure.shoulder_in_arms else shoulder_mass(structure, params)
    return links, ms


def state_arrays(structure: Structure, params: dict):
    """`state_links` as arrays: lengths, masses, coms, inertias, shoulder mass."""
    from ..infra.arrays import host_array, host_stack  # (NumPy where concrete)

    links, ms = state_links(structure, params)
    cols = [host_stack([link[i] for link in links]) for i in range(4)]
    return (*cols, host_array(ms))


def compliance_reference(structure: Structure, params: dict):
    """J_ref of the compliant joint: the outer part's inertia about that joint (kg m^2)."""
    _, m, c, inertia = part_values(structure, params, structure.compliant_joint + 1)
    return inertia + m * c**2


def valid_range(structure: Structure, name: str) -> str:
    """The valid range of a parameter, in words."""
    part, _, field = name.rpartition(".")
    if name == structure.compliance_param:
        return "in [0, 1] (0 = locked, 1 = free)"
    if name == "g":
        return "> 0 (m/s^2)"
    if name == structure.shoulder_param:
        return ">= 0 (kg)" if structure.torso_part is not None else "> 0 (kg)"
    if part == structure.torso_part and field == "com":
        return f"at most {part}.length in magnitude (m; negative: the COM above the hinge)"
    if field == "com":
        return f"in [0, {part}.length] (m, on the part)"
    return {"length": "> 0 (m)", "mass": "> 0 (kg)", "inertia": "> 0 (kg m^2)"}[field]


def validate(structure: Structure, params: dict) -> None:
    """Check concrete parameter values; traced ones are left alone.

    Raises:
        ValueError: naming the parameter and its valid range.
    """

    jax = sys.modules.get("jax")  # not imported: no value can be traced

    def val(name):
        if name not in params or (jax is not None and isinstance(params[name], jax.core.Tracer)):
            return None  # missing (reported elsewhere) or traced (jit/grad/vmap): not checked
        return float(np.asarray(params[name]))

    for name in structure.names():
        v = val(name)
        if v is None:
            continue
        part, _, field = name.rpartition(".")
        length = val(f"{part}.length") if field == "com" else None
        ok = math.isfinite(v) and {
            "length": v > 0,
            "mass": v > 0,
            "inertia": v > 0,
        }.get(field, True)
        if name == "g":
            ok = math.isfinite(v) and v > 0
        elif name == structure.shoulder_param:
            ok = math.isfinite(v) and v >= 0 and (v > 0 or structure.torso_part is not None)
        elif name == structure.compliance_param:
            ok = 0.0 <= v <= 1.0
        elif field == "com" and length is not None:
            if part == structure.torso_part:
                ok = math.isfinite(v) and abs(v) <= length + COM_TOL
            else:
                ok = math.isfinite(v) and -COM_TOL <= v <= length + COM_TOL
        if not ok:
            raise ValueError(f"parameter {name} must be {valid_range(structure, name)}, got {v}")


def in_range(structure: Structure, params: dict, name: str):
    """Whether a (possibly traced) parameter value is valid (`validate`'s ranges) as a bool
    array: for Newton iterates with parameter unknowns."""
    v = params[name]
    part, _, field = name.rpartition(".")
    if name == structure.compliance_param:
        return (v >= 0) & (v <= 1)
    if name == structure.shoulder_param:
        return v > 0 if structure.torso_part is None else v >= 0
    if field == "com":
        length = params[f"{part}.length"]
        if part == structure.torso_part:
            return abs(v) <= length
        return (v >= 0) & (v <= length)
    return v > 0  # g, lengths, masses, inertias


def check_names(structure: Structure, names, model_name: str) -> None:
    """Raise ValueError for names the model does not have, listing the valid ones."""
    known = structure.names()
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(
            f"{model_name} has no parameter {', '.join(repr(b) for b in bad)}; "
            f"its parameters: {', '.join(known)}"
        )


def part_name(label: str) -> str:
    return label.strip().lower().replace(" ", "_")


def check_moves_mass(structure: Structure, shoulder_mass: float) -> None:
    """Structural checks: the chain has mass, and every state link moves some."""
    if not structure.has_swing_arm and structure.torso_part is None and not shoulder_mass > 0:
        raise ValueError("the chain has no mass: give a link or the shoulder some mass")
    if structure.has_swing_arm and structure.massless[-1]:
        raise ValueError(
            f"link(s) ['swing {structure.arm_labels[-1]}'] move no mass in the pinned swing: "
            "give them mass or something beyond them"
        )


def structure_from_links(
    arm,
    torso=None,
    shoulder_mass: float = 0.0,
    joint_names=None,
    g: float = G,
    *,
    part_names=None,
    torso_part=None,
    shoulder_param: str = "shoulder.mass",
    shoulder_in_arms: bool = False,
    compliant_joint=None,
    compliance: float = 1.0,
):
    """(structure, parameter values, joint names) of a chain built from `Link`s (see
    `Chain.build`)."""
    arm = tuple(arm)
    if not arm:
        raise ValueError("a chain needs at least one arm link")
    if joint_names is None:
        joint_names = tuple(f"joint {i + 1}" for i in range(len(arm) - 1)) + ("hand",)
    joint_names = tuple(joint_names)
    if len(joint_names) != len(arm):
        raise ValueError(
            f"joint_names needs one name per arm link ({len(arm)}), got {len(joint_names)}"
        )
    parts = tuple(part_names or (part_name(link.name) for link in arm))
    if len(set(parts)) != len(parts) or len(parts) != len(arm):
        raise ValueError(f"arm parts need distinct names, one per link: got {parts}")
    if torso is not None:
        torso_part = torso_part or part_name(torso.name)
    structure = Structure(
        arm_parts=parts,
        arm_labels=tuple(link.name for link in arm),
        massless=tuple(link.massless for link in arm),
        torso_part=torso_part if torso is not None else None,
        torso_label=torso.name if torso is not None else None,
        shoulder_param=shoulder_param if shoulder_mass > 0 else None,
        shoulder_in_arms=shoulder_in_arms and shoulder_mass > 0,
        compliant_joint=compliant_joint,
        compliance_param=None
        if compliant_joint is None
        else f"{joint_names[compliant_joint]}.compliance",
    )
    values: dict[str, float] = {"g": g}
    for part, link in zip(parts, arm):
        values[f"{part}.length"] = link.length
        if not link.massless:
            values.update({f"{part}.{f}": getattr(link, f) for f in FIELDS[1:]})
    if torso is not None:
        values.update({f"{torso_part}.{f}": getattr(torso, f) for f in FIELDS})
    if structure.shoulder_param is not None:
        values[structure.shoulder_param] = shoulder_mass
    if structure.compliance_param is not None:
        values[structure.compliance_param] = compliance
    check_moves_mass(structure, shoulder_mass)
    return structure, values, joint_names

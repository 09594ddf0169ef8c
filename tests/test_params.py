"""Derived parameters equal the published values of docs/published-gaits.md (computed, not
typed in)."""

import math

import numpy as np
import pytest

import jaxbrach as jb

# docs/published-gaits.md, "Derived link parameters": (length, mass, COM from the
# shoulder-side end, I_cm)
PUBLISHED = {
    "two-link arm": (0.61, 3.083276839957533, 6.376870661657008e-2, 5.386568898408416e-2),
    "three-link arm": (0.61, 8.325220532012952e-1, 2.361698113207547e-1, 1.996877403975391e-2),
    "torso": (0.27, 4.501509573512475, 1.625228997644596e-1, 3.887260478522196e-2),
    "forearm": (0.37, 3.612831551628263e-1, 1.476956521739130e-1, 2.978536710015953e-3),
    "upper arm": (0.24, 4.712388980384690e-1, 0.12, 2.335577788403162e-3),
}

EXPECTED_LINKS = {
    "two-link": ["two-link arm", "two-link arm"],
    "three-link": ["three-link arm", "three-link arm", "torso"],
    "five-link": ["forearm", "upper arm", "upper arm", "forearm", "torso"],
}


@pytest.mark.parametrize("name", list(EXPECTED_LINKS))
def test_every_link_matches_published(name):
    model = jb.get_model(name)
    assert model.n == len(EXPECTED_LINKS[name])
    for i, key in enumerate(EXPECTED_LINKS[name]):
        want = np.array(PUBLISHED[key])
        got = np.array(
            [
                float(model.lengths[i]),
                float(model.masses[i]),
                float(model.coms[i]),
                float(model.inertias[i]),
            ]
        )
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=0, err_msg=f"{name} link {i}")


def test_rigid_body_inertia_from_cylinder():
    model = jb.rigid_body()
    m, r, L = 5.07, 0.125, 0.60
    assert float(model.inertias[1]) == pytest.approx(m * (3 * r**2 + L**2) / 12, rel=1e-15)
    assert float(model.inertias[1]) == pytest.approx(0.172, abs=5e-4)
    assert float(model.masses[0]) == 0.0 and float(model.lengths[0]) == 0.55
    assert model.flight_dof == (False, True)  # the massless arm is not a DOF in flight


def test_segment_masses_and_foot_volume():
    # the foot mass uses rho pi r^2 L, 0.04398 kg (docs/published-gaits.md, "Derived link
    # parameters")
    assert jb.segment("foot").mass == pytest.approx(0.04398, abs=1e-5)
    assert jb.segment("foot").mass == pytest.approx(1000 * math.pi * 0.01**2 * 0.14, rel=1e-15)


def test_point_mass_model():
    model = jb.point_mass_model()
    assert model.n == 1 and model.flight_dof == (False,)
    assert float(model.total_mass) == pytest.approx(float(jb.two_link().total_mass), rel=1e-15)


def test_user_chain_seven_links():
    arm = [
        jb.upper_arm_link(),
        jb.glue("forearm", jb.segment("forearm")),
        jb.glue("hand", jb.segment("hand")),
    ]
    model = jb.custom_chain(
        "seven-link", arm, torso=jb.torso_link(), joint_names=["elbow", "wrist", "hand"]
    )
    assert model.n == 7
    assert "support wrist" in model.point_levers() and "swing wrist" in model.point_levers()
    # the straight arm of the three-link model, split in three: same total mass and COM
    arm3 = jb.arm_link()
    assert float(np.sum(model.masses[:3])) == pytest.approx(arm3.mass, rel=1e-14)


def test_bad_builds():
    with pytest.raises(ValueError, match="unknown model"):
        jb.get_model("six-link")
    with pytest.raises(ValueError, match="length must be"):
        jb.Link("x", -1.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="no mass"):
        jb.custom_chain("empty", [jb.massless("arm", 0.5)])

"""The local dimension of a gait's solution family (the publication's counting argument,
computed): all free variables (every rate and, for ricochet, the release angle) minus the
rank of the conditions' Jacobian with respect to them."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ..gait.angles import check_point_release
from ..gait.gaits import Gait
from ..gait.inputs import as_gait, as_model
from ..gait.shooting import residual
from ..hybrid.phases import Integrator
from ..infra.jit import jit
from ..model.chain import Chain

RANK_RTOL = 1e-7  # a singular value counts when above this times the largest


@jit(store="family-jacobian")
def point_jacobian(model: Chain, gait: Gait, point, integ: Integrator = Integrator()):
    """d(conditions)/d(rates..., release) at the point, by forward-mode autodiff."""
    return jax.jacfwd(lambda p: residual(model, gait, p, integ)[0])(jnp.asarray(point, float))


def preload_family_dimension(model: Chain, gait: Gait, integ: Integrator = Integrator()):
    """Have `family_dimension`'s program loaded on a background thread (nothing runs)."""
    from ..infra.stored import preload

    anon = model.anonymous().with_known_compliance()
    preload(point_jacobian, anon, gait, np.zeros(gait.n_params(model)), integ)


def family_dimension(
    model: Chain, gait: Gait, point, integ: Integrator = Integrator()
) -> tuple[int, list[float]]:
    """The local dimension of the family through a gait: the number of all its free
    variables minus the rank of the conditions' Jacobian with respect to them (singular
    values above RANK_RTOL times the largest count).

    Arguments:
        model: the model.
        gait: the gait.
        point: the gait (rates..., theta_rel in rad for ricochet).
        integ: the integration settings.

    Returns:
        (dimension, singular values): 0 for an isolated gait, 1 for a one-parameter
        family, ...; the Jacobian's singular values, largest first.
    """
    model, gait = as_model(model), as_gait(gait)
    check_point_release(np.asarray(point, float), model.n, gait)
    n_vars = gait.n_params(model)
    anon = model.anonymous().with_known_compliance()  # one elbow form compiled
    J = np.asarray(point_jacobian(anon, gait, jnp.asarray(point, float), integ))
    if J.size == 0:
        return n_vars, []
    sv = np.linalg.svd(J, compute_uv=False)
    rank = int(np.sum(sv > RANK_RTOL * sv[0])) if sv[0] > 0 else 0
    return n_vars - rank, [float(s) for s in sv]

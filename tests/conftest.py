import jax
import pytest

import jaxbrach  # noqa: F401  (switches on float64)

jax.config.update("jax_numpy_rank_promotion", "raise")

MODEL_NAMES = ("point-mass", "rigid-body", "two-link", "three-link", "five-link")


@pytest.fixture(scope="session")
def reproduced():
    """Every published gait solved once (shared by the tests that check them)."""
    from jaxbrach.reproduce.run import PUBLISHED, reproduce_one

    out = {}
    for pub in PUBLISHED:
        row, (model, gait, report) = reproduce_one(pub)
        out[(pub.model, pub.gait)] = (pub, row, model, gait, report)
    return out

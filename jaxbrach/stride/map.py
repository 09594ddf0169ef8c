"""The compiled stride map: `stride.machine`'s one stride as a program, one per model
structure (every gait of a model, every stride, every setting), for one state
(`stride_map`, stored on disk and preloaded for the verification of every solve) or a
batch of them (`stride_map_batch`).  The state machine, its events, catches, settings and
result are described in `stride.machine`."""

from __future__ import annotations

import jax
import numpy as np

from ..hybrid.phases import Integrator
from ..infra.arrays import host_array
from ..infra.jit import jit
from ..model.chain import Chain
from .machine import STATUS_NAMES, STATUS_OK, StrideResult, StrideSettings, stride

__all__ = [  # the stride map's vocabulary, with the programs (callers import it from here)
    "STATUS_NAMES",
    "STATUS_OK",
    "StrideResult",
    "StrideSettings",
    "preload_stride_map",
    "stride",
    "stride_map",
    "stride_map_batch",
]


@jit(store="stride-map")  # a warm process loads it (the verification of every solve)
def _stride_jit(model, y, hold, ricochet, release, settings, integ):
    return stride(model, y, hold, ricochet, release, settings, integ)


def stride_map(
    model: Chain,
    y,
    hold=0.0,
    *,
    ricochet=False,
    release=0.0,
    settings: StrideSettings | None = None,
    integ: Integrator | None = None,
) -> StrideResult:
    """The compiled stride map (one program per model structure: every gait of a model,
    every stride, every setting).  `y`: pinned state (2n) on the hold at x = `hold`;
    `ricochet`: the gait releases at sign * theta_1 = `release` (rad)."""
    return _stride_jit(*_stride_args(model, y, hold, ricochet, release, settings, integ))


def preload_stride_map(
    model: Chain, settings: StrideSettings | None = None, integ: Integrator | None = None
) -> None:
    """Have `stride_map`'s program for `model` loaded on a background thread
    (`infra.stored.preload`): `jaxbrach solve` loads its verification's while it solves."""
    from ..infra.stored import preload

    y = np.zeros(2 * model.n)
    preload(_stride_jit, *_stride_args(model, y, 0.0, False, 0.0, settings, integ))


def _stride_args(model, y, hold, ricochet, release, settings, integ) -> tuple:
    return (
        model.anonymous().with_known_compliance(),  # one elbow form compiled
        host_array(y),
        host_array(hold),
        host_array(ricochet, bool),
        host_array(release),
        settings if settings is not None else StrideSettings(),
        integ if integ is not None else Integrator(),
    )


@jit(store="stride-map-batch")  # a warm `simulate --grid` process loads it
def _stride_batch_jit(model, ys, holds, ricochet, release, settings, integ):
    def one(y, hold):
        return stride(model, y, hold, ricochet, release, settings, integ)

    return jax.vmap(one)(ys, holds)


def stride_map_batch(
    model: Chain,
    ys,
    holds,
    *,
    ricochet=False,
    release=0.0,
    settings: StrideSettings | None = None,
    integ: Integrator | None = None,
) -> StrideResult:
    """`stride_map` over a batch: `ys` (B, 2n) pinned states on the holds `holds` (B,), one
    gait (`ricochet`, `release`) for all; fields with a leading batch axis.  One compiled
    program per model structure and batch size (`jax.vmap` of `stride`: the batch runs to
    its slowest member; a member that fails or falls is flagged by its own codes and
    never spoils the others)."""
    return _stride_batch_jit(
        model.anonymous().with_known_compliance(),
        host_array(ys),
        host_array(holds),
        host_array(ricochet, bool),
        host_array(release),
        settings if settings is not None else StrideSettings(),
        integ if integ is not None else Integrator(),
    )

"""How a search runs (`SearchSettings`): its Newton and integrator, the strategy over a
batch (`lax.map` or `vmap`), the chunk and batch sizes, the worker threads, and the polish of
every distinct root."""

from __future__ import annotations

import dataclasses
import math

import diffrax
import equinox as eqx
import jax

from ..gait.gaits import Gait
from ..hybrid.phases import Integrator
from ..infra.pool import cpu_cores
from ..solver.newton import Newton

POLISH_TOL, POLISH_RESIDUAL_TOL = 1e-12, 1e-10  # the polish of every distinct root


class SearchSettings(eqx.Module):
    """Settings of a batched search.

    Arguments:
        newton: tolerances, step cap (default 25) and the box on |rates| (default 60 1/s).
            The batch accepts a root at max |residual| <= 1e-6; every distinct root is then
            polished at tight tolerances (`SearchSettings.polishing`).
        integrator: per-phase integration: Tsit5 at 1e-7 (the batch only has to land within
            the polish's reach: 1e-7 found the same distinct roots as 1e-8 and 1e-9 on the
            two-link grid and a five-link box, 1.2x faster than 1e-8 and 1.6-2.5x faster
            than 1e-9), the unrolled mass-matrix solve (no LAPACK call per stage) and a
            short t_max so guesses that never reach their event stop.
        loose_tol: inexact Newton: the loosest integration tolerance, used while a guess
            is far from a root; step k integrates at min(previous, 1e-3 |residual_(k-1)|)
            clipped to [integrator.rtol, loose_tol], and a root is accepted only from a
            step at integrator.rtol.  Measured on the 2-core CI machine, interleaved runs:
            two-link grid 0.51 vs 0.83 ms/guess, five-link ricochet box 23 vs 43 ms/guess,
            the same distinct roots, converged fraction within 1.5 %.  Set it to
            integrator.rtol for plain Newton.
        strategy: "map" (each member stops on its own; CPU default), "vmap" (whole chunk in
            lock-step; GPU default) or "auto" (by the platform of the devices searched on).
        batch_size: members vmapped together inside `lax.map` (strategy "map"), None for
            a plain loop over members (nothing vmapped), or "auto" (default): None for
            continuous-contact gaits, 1 for ricochet.  Measured (fresh processes, 2-core
            machine): two-link continuous without the vmap traces in 1.4-1.7 s instead of
            2.2-2.8 s and runs 0.37-0.41 instead of 0.55-0.57 ms/guess; but ricochet
            programs without it take twice the XLA compile (five-link 12.5-14.2 s vs
            6.6-6.9 s, two-link 6.6 vs 3.7 s).
        chunk: guesses per device per compiled call (a call takes chunk x devices).
        workers: calls run at once, each by its own thread.  Default: on CPU, the cores
            per device searched on (a CPU "device" runs a program on one core, but several
            calls of it at once, so a laptop uses every core without any XLA flag); on
            accelerators 1.  Every call waits for its slowest device.
    """

    newton: Newton = Newton(
        max_steps=25,
        rate_bound=60.0,
        residual_tol=1e-6,
        rtol=math.inf,
        atol=math.inf,
        method="newton",
    )
    integrator: Integrator = Integrator(
        solver=diffrax.Tsit5(),
        rtol=1e-7,
        atol=1e-7,
        t_max=2.5,
        max_steps=2048,
        mass_solve="unrolled",
    )
    strategy: str = eqx.field(static=True, default="auto")
    batch_size: int | None | str = eqx.field(static=True, default="auto")
    chunk: int = eqx.field(static=True, default=256)
    loose_tol: float = 1e-4
    workers: int | None = eqx.field(static=True, default=None)

    def resolved_strategy(self, platform: str | None = None) -> str:
        """The strategy for devices of `platform` (default: JAX's default backend)."""
        if self.strategy == "auto":
            return "map" if (platform or jax.default_backend()) == "cpu" else "vmap"
        if self.strategy not in ("map", "vmap"):
            raise ValueError(f"strategy must be 'auto', 'map' or 'vmap', got {self.strategy!r}")
        return self.strategy

    def resolved_batch_size(self, gait: Gait) -> int | None:
        if self.batch_size == "auto":
            return 1 if gait.ricochet else None
        if self.batch_size is not None and (
            isinstance(self.batch_size, str) or self.batch_size < 1
        ):
            raise ValueError(
                f"batch_size must be 'auto', None or an integer >= 1, got {self.batch_size!r}"
            )
        return self.batch_size

    def polishing(self) -> SearchSettings:
        """These settings at polish tolerances: the same compiled program (tolerances are
        traced), Tsit5 at 1e-12 and max |residual| <= 1e-10."""
        return dataclasses.replace(
            self,
            newton=dataclasses.replace(self.newton, residual_tol=POLISH_RESIDUAL_TOL),
            integrator=dataclasses.replace(self.integrator, rtol=POLISH_TOL, atol=POLISH_TOL),
            loose_tol=POLISH_TOL,
        )

    def resolved_workers(self, devices) -> int:
        if self.workers is not None:
            if self.workers < 1:
                raise ValueError(f"workers must be >= 1, got {self.workers}")
            return self.workers
        if all(d.platform == "cpu" for d in devices):
            return max(1, cpu_cores() // len(devices))
        return 1

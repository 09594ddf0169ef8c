"""The plain scipy way, for the benchmarks: the closed-form equations of motion (docs/physics.md,
"Equations of motion") in numpy, `scipy.integrate.solve_ivp` (DOP853) with terminal events and
`scipy.optimize.root` (hybr) on the same shooting residual as jaxbrach's (bench_solve.py's
docstring says what is compared).  Split out of bench_solve.py; bench_solve re-exports it."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

RTOL = ATOL = 1e-12  # integrator tolerances, the same as jaxbrach's defaults
XTOL = 1e-12  # scipy.optimize.root(method="hybr") step tolerance
T_MAX = 4.0  # longest phase before its event (s), as jaxbrach's Integrator.t_max
FAIL = 1e3  # residual returned by the scipy shooting when an event is missed


@dataclasses.dataclass(frozen=True)
class NumpyChain:
    """The generic planar chain (docs/physics.md, "Equations of motion") in plain numpy.

    Fields: pinned levers `A` (bodies x links, from the support hand), body masses `m`,
    the shoulder's lever `shoulder`, link inertias, total mass and gravity.
    """

    A: np.ndarray
    m: np.ndarray
    shoulder: np.ndarray
    inertias: np.ndarray
    total_mass: float
    g: float

    @classmethod
    def from_model(cls, model) -> NumpyChain:
        """Copy the parameters of a jaxbrach `Chain`."""
        A, m = model.body_levers()
        return cls(
            A=np.asarray(A, dtype=float),
            m=np.asarray(m, dtype=float),
            shoulder=np.asarray(model.shoulder_lever(), dtype=float),
            inertias=np.asarray(model.inertias, dtype=float),
            total_mass=float(model.total_mass),
            g=float(model.g),
        )

    @classmethod
    def from_dict(cls, d: dict) -> NumpyChain:
        arrays = {k: np.asarray(d[k], dtype=float) for k in ("A", "m", "shoulder", "inertias")}
        return cls(**arrays, total_mass=float(d["total_mass"]), g=float(d["g"]))

    def to_dict(self) -> dict:
        return {
            "A": self.A.tolist(),
            "m": self.m.tolist(),
            "shoulder": self.shoulder.tolist(),
            "inertias": self.inertias.tolist(),
            "total_mass": self.total_mass,
            "g": self.g,
        }

    @property
    def n(self) -> int:
        return self.A.shape[1]

    def frame(self, free: bool) -> tuple[np.ndarray, np.ndarray]:
        """K = L^T diag(m) L and b = L^T m, L the levers from the hand (pinned) or
        from the shoulder (free flight)."""
        L = self.A - self.shoulder[None, :] if free else self.A
        return L.T @ (self.m[:, None] * L), L.T @ self.m

    def pinned_field(self):
        """f(t, y) of the pinned swing, y = (theta, theta_dot)."""
        K, b = self.frame(free=False)
        n, inertia, g = self.n, np.diag(self.inertias), self.g

        def f(t, y):
            th, thd = y[:n], y[n:]
            d = th[:, None] - th[None, :]
            M = K * np.cos(d) + inertia
            rhs = -(K * np.sin(d)) @ thd**2 - g * b * np.sin(th)
            return np.concatenate([thd, np.linalg.solve(M, rhs)])

        return f

    def free_field(self):
        """f(t, y) of the free flight, y = (x, y, theta, x_dot, y_dot, theta_dot),
        (x, y) the shoulder."""
        K, b = self.frame(free=True)
        n, inertia, g, mt = self.n, np.diag(self.inertias), self.g, self.total_mass
        M = np.zeros((n + 2, n + 2))
        M[0, 0] = M[1, 1] = mt

        def f(t, y):
            th, qd, thd = y[2 : n + 2], y[n + 2 :], y[n + 4 :]
            s, c = np.sin(th), np.cos(th)
            d = th[:, None] - th[None, :]
            M[0, 2:] = M[2:, 0] = b * c
            M[1, 2:] = M[2:, 1] = b * s
            M[2:, 2:] = K * np.cos(d) + inertia
            rhs = np.empty(n + 2)
            rhs[0] = np.sum(b * s * thd**2)
            rhs[1] = -np.sum(b * c * thd**2) - mt * g
            rhs[2:] = -(K * np.sin(d)) @ thd**2 - g * b * s
            return np.concatenate([qd, np.linalg.solve(M, rhs)])

        return f

    def release(self, y: np.ndarray) -> np.ndarray:
        """Pinned -> free state: the shoulder becomes the base, angles and rates carry over."""
        n = self.n
        th, thd = y[:n], y[n:]
        pos = [self.shoulder @ np.sin(th), -(self.shoulder @ np.cos(th))]
        vel = [self.shoulder @ (np.cos(th) * thd), self.shoulder @ (np.sin(th) * thd)]
        return np.concatenate([pos, th, vel, thd])


def wrap(angle):
    """Angle to (-pi, pi]: the angle conditions hold modulo 2 pi."""
    return angle - 2 * np.pi * np.round(angle / (2 * np.pi))


def terminal_event(fn, direction: float):
    """A terminal solve_ivp event of the given crossing direction."""

    def event(t, y):
        return fn(y)

    event.terminal = True
    event.direction = direction
    return event


def integrate_to_event(field, y0, t0: float, event):
    """Integrate until `event` fires; (t, y) at the event, or None if it does not."""
    sol = solve_ivp(
        field,
        (t0, t0 + T_MAX),
        y0,
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        events=event,
    )
    if sol.status != 1 or sol.t_events[0].size == 0:
        return None
    return sol.t_events[0][0], sol.y_events[0][0]


def continuous_residual(chain: NumpyChain, rates: np.ndarray):
    """Two-link continuous contact: [theta1 + theta2 - pi, theta2_dot] at the first
    downward zero of theta1_dot; also returns the section time."""
    n = chain.n
    y0 = np.concatenate([np.zeros(n), rates])
    hit = integrate_to_event(chain.pinned_field(), y0, 0.0, terminal_event(lambda y: y[n], -1))
    if hit is None:
        return np.full(2, FAIL), math.nan
    t, y = hit
    return np.array([wrap(y[0] + y[1] - np.pi), y[n + 1]]), t


def ricochet_residual(chain: NumpyChain, rates: np.ndarray, theta_rel: float):
    """Five-link ricochet: pinned swing to theta1 = theta_rel (upward), release, flight
    to the apex (shoulder y_dot downward through zero); then
    [th1 + th4 - pi, th2 + th3 - pi, thd1 - thd4, thd2 - thd3, th5] and the section time."""
    n = chain.n
    y0 = np.concatenate([np.zeros(n), rates])
    rel = integrate_to_event(
        chain.pinned_field(), y0, 0.0, terminal_event(lambda y: y[0] - theta_rel, +1)
    )
    if rel is None:
        return np.full(5, FAIL), math.nan
    apex = integrate_to_event(
        chain.free_field(), chain.release(rel[1]), rel[0], terminal_event(lambda y: y[n + 3], -1)
    )
    if apex is None:
        return np.full(5, FAIL), math.nan
    t, y = apex
    th, thd = y[2 : n + 2], y[n + 4 :]
    res = np.array(
        [
            wrap(th[0] + th[3] - np.pi),
            wrap(th[1] + th[2] - np.pi),
            thd[0] - thd[3],
            thd[1] - thd[2],
            wrap(th[4]),
        ]
    )
    return res, t


def scipy_residual(chain: NumpyChain, case, rates):
    """The shooting residual of `case` and its section time."""
    rates = np.asarray(rates, dtype=float)
    if case.gait == "continuous":
        return continuous_residual(chain, rates)
    return ricochet_residual(chain, rates, math.radians(case.release_deg))


def scipy_solve(chain: NumpyChain, case) -> dict:
    """scipy.optimize.root(hybr) on the numpy shooting residual, timed."""
    t0 = time.perf_counter()
    sol = root(
        lambda x: scipy_residual(chain, case, x)[0],
        np.asarray(case.guess, dtype=float),
        method="hybr",
        options={"xtol": XTOL},
    )
    elapsed = time.perf_counter() - t0
    res, t_section = scipy_residual(chain, case, sol.x)
    return {
        "seconds": elapsed,
        "rates": sol.x.tolist(),
        "success": bool(sol.success),
        "message": str(sol.message),
        "nfev": int(sol.nfev),
        "residual_max": float(np.max(np.abs(res))),
        "section_time": float(t_section),
    }

"""Periodic orbits found directly: shooting on the lobe-passage section and their Floquet multipliers.

The model is an autonomous flow in (x, x_dot, theta, phi_dot, psi), theta = phi_mr - phi,
psi = n_b phi mod 2 pi (MODEL-NOTES §6), and psi = 0 crossed with phi_dot > 0 is a Poincaré
section. A point of it is u = (x, x_dot, theta, phi_dot) [m, m/s, rad, rad/s]. The kernel's
:func:`drillsweep._kernel.return_map` integrates from u to the p-th lobe passage and returns
P^p(u), the time T it took, and DP^p(u) from the fundamental matrix of the variational equations,
projected onto the section (the crossing-time perturbation removed).

:func:`shoot` solves F(u) = P^p(u) - u = 0 by Newton's method with (DP^p - I) solves, damped by
backtracking on the residual in the scaled norm of :func:`_kernel.tangent_scales` (x / s_0,
x_dot / (s_0 omega_a), theta / 1 rad, phi_dot / omega_t). It has converged when that scaled
residual is below rtol and the Newton correction it gives, the estimated distance to the fixed
point, below ``TOL_FACTOR * rtol`` (:func:`tolerance`): the return map is only as accurate as
the integration (its noise floor, measured, is 0.005-0.2 rtol in this norm), so asking for less
than about rtol is asking for noise.

The Floquet multipliers are the four eigenvalues of DP^p in u. The section is four-dimensional
(the fifth direction of the flow, along the orbit, has the trivial multiplier 1 and is removed by
the section), so all four are nontrivial: the orbit is stable when all four lie inside the unit
circle. For a periodic orbit of this lightly damped model they lie close to it (|mu| ~ exp(-c_t T
/ 2 I_t), 0.98-0.999 per lobe passage).

Shooting fails, and says why (:attr:`PeriodicOrbit.reason`), where there is no isolated periodic
orbit to find or the return map is not smooth enough for Newton: a chaotic point has none, a torus
(quasi-periodic motion) has none isolated, and an orbit through stick phases is stiff: the
friction slope gives a contraction of about exp(-2e5 t_stick), so DP^p is nearly singular in the
sticking directions and the map has kinks where the stick set appears (docs/MODEL.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import _kernel as K
from .errors import InputError
from .params import Coefficients, Params, derive
from .simulate import METHODS, Settings, Status, kernel_params

SECTION_NAMES = ("x", "x_dot", "theta", "phi_dot")
SECTION_UNITS = ("m", "m/s", "rad", "rad/s")

#: Converged when the scaled residual |P^p(u) - u| (norm of tangent_scales) is below rtol and the
#: distance to the fixed point it implies, the scaled Newton correction |(DP - I)^-1 (P(u) - u)|,
#: below TOL_FACTOR * rtol. The second test matters: the multipliers lie near the unit circle
#: (1 - |mu| ~ 0.002-0.02), so a small residual alone can leave u far from the orbit.
TOL_FACTOR = 100.0
#: Newton iterations before giving up.
MAX_ITERATIONS = 20
#: Step halvings of the damped Newton step before giving up.
MAX_HALVINGS = 10
#: t_max of one return: this many times the time of the p lobe passages at the table's speed.
RETURN_TIME_FACTOR = 20.0
#: shoot_from_result: periods tried (when the window has none) are 1..P_MAX, best return first ...
P_MAX = 16
#: ... and at most this many of them.
MAX_CANDIDATES = 3
#: minimal_period: a divisor q of p is tried when |P^q(u) - u| < REDUCE_FACTOR x tolerance.
REDUCE_FACTOR = 1e4


@dataclass(frozen=True)
class ReturnMap:
    """One evaluation of P^p at u: the point reached, the time, DP^p (or None) and the observers
    of the kernel over [0, T] (float64[N_OBS])."""

    point: np.ndarray
    time: float
    jacobian: np.ndarray | None
    status: int
    obs: np.ndarray

    @property
    def ok(self) -> bool:
        return self.status == K.STATUS_OK


class Problem:
    """A parameter set and settings prepared for the kernel's return map (SI)."""

    def __init__(self, params: Params, settings: Settings):
        self.params = params
        self.settings = settings.resolved(params)
        self.coefficients: Coefficients = derive(params)
        self.p = kernel_params(self.coefficients, 0.0, self.settings.transition)
        self.scales = np.empty(4)
        K.tangent_scales(self.p, self.scales)
        c = self.coefficients
        self.lobe_time = 2.0 * math.pi / (c.n_b * c.omega_mr)   # [s] one lobe at table speed

    @property
    def tolerance(self) -> float:
        return tolerance(self.settings.rtol)

    def evaluate(self, u: np.ndarray, crossings: int, jacobian: bool = True) -> ReturnMap:
        """P^p(u), its time and (with ``jacobian``) DP^p(u)."""
        s = self.settings
        u_out = np.empty(4)
        jac = np.empty((4, 4))
        obs = np.empty(K.N_OBS)
        t_max = RETURN_TIME_FACTOR * crossings * self.lobe_time
        code = K.return_map(METHODS[s.method], self.p, np.ascontiguousarray(u, dtype=np.float64),
                            int(crossings), float(t_max), float(s.rtol), float(s.atol),
                            float(s.max_step), int(s.max_steps), float(s.stick_threshold),
                            bool(jacobian), u_out, jac, obs)
        return ReturnMap(point=u_out, time=float(obs[K.O_T_FINAL]),
                         jacobian=jac if jacobian else None, status=int(code), obs=obs)

    def scaled_norm(self, v: np.ndarray) -> float:
        return float(np.linalg.norm(np.asarray(v) / self.scales))


def tolerance(rtol: float) -> float:
    """The scaled Newton correction below which :func:`shoot` has converged: TOL_FACTOR x rtol
    (the residual must be below rtol as well)."""
    return TOL_FACTOR * rtol


@dataclass(frozen=True)
class PeriodicOrbit:
    """The outcome of :func:`shoot`: a periodic orbit of the section map, or why there is none.

    ``period`` [s] is the time of the ``crossings`` lobe passages; ``section_point`` is
    (x [m], x_dot [m/s], theta [rad], phi_dot [rad/s]) at psi = 0; ``multipliers`` the four
    eigenvalues of DP^p (all nontrivial, see the module docstring); ``residual`` the scaled
    |P^p(u) - u| at the last iterate. The observables are over exactly one period of the orbit,
    from the kernel's observers on the dense output (as :func:`drillsweep.simulate` takes them).
    """

    converged: bool
    crossings: int
    period: float
    section_point: np.ndarray
    multipliers: np.ndarray
    residual: float
    iterations: int
    reason: str
    tolerance: float
    x_max: float = math.nan
    x_min: float = math.nan
    phidot_max: float = math.nan
    phidot_min: float = math.nan
    twist_mean: float = math.nan
    twist_amplitude: float = math.nan
    gap_min: float = math.nan
    stick_slip: bool = False
    bit_bounce: bool = False
    wall_time: float = 0.0
    rhs_evals: int = 0
    seed: np.ndarray = field(default_factory=lambda: np.full(4, np.nan), repr=False)

    @property
    def multipliers_abs(self) -> np.ndarray:
        return np.abs(self.multipliers)

    @property
    def stable(self) -> bool:
        """All four multipliers inside the unit circle (False when not converged)."""
        return bool(self.converged and self.multipliers.size
                    and np.all(self.multipliers_abs < 1.0))

    @property
    def max_multiplier(self) -> float:
        return float(np.max(self.multipliers_abs)) if self.multipliers.size else math.nan

    def to_dict(self) -> dict[str, object]:
        """The JSON form (``simulate --shoot --json``'s ``periodic_orbit`` object)."""
        return {
            "converged": self.converged, "crossings": self.crossings, "period": self.period,
            "section_point": [float(v) for v in self.section_point],
            "multipliers_abs": [float(v) for v in self.multipliers_abs],
            "stable": self.stable, "residual": self.residual,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "iterations": self.iterations, "reason": self.reason, "tolerance": self.tolerance,
            "x_max": self.x_max, "x_min": self.x_min, "phidot_max": self.phidot_max,
            "phidot_min": self.phidot_min, "twist_mean": self.twist_mean,
            "twist_amplitude": self.twist_amplitude, "gap_min": self.gap_min,
            "stick_slip": self.stick_slip, "bit_bounce": self.bit_bounce,
            "seed": [float(v) for v in self.seed], "wall_time": self.wall_time,
            "rhs_evals": self.rhs_evals,
        }

    def describe(self) -> str:
        """One line for the human summary."""
        if not self.converged:
            return f"no periodic orbit: {self.reason}"
        return (f"periodic orbit: exact, {self.crossings} crossings, period {self.period:.6g} s, "
                f"|mu|max = {self.max_multiplier:.6f}, {'stable' if self.stable else 'unstable'}")


def _failure(reason: str, crossings: int, u: np.ndarray, residual: float, iterations: int,
             tol: float, seed: np.ndarray, wall: float = 0.0, rhs: int = 0) -> PeriodicOrbit:
    return PeriodicOrbit(converged=False, crossings=crossings, period=math.nan,
                         section_point=np.asarray(u, dtype=float).copy(),
                         multipliers=np.empty(0, dtype=complex), residual=residual,
                         iterations=iterations, reason=reason, tolerance=tol, wall_time=wall,
                         rhs_evals=rhs, seed=np.asarray(seed, dtype=float).copy())


def _orbit(rm: ReturnMap, u: np.ndarray, crossings: int, residual: float, iterations: int,
           tol: float, seed: np.ndarray, wall: float, rhs: int) -> PeriodicOrbit:
    """The converged orbit with its multipliers and its observables over one period."""
    o = rm.obs
    window = o[K.O_WINDOW]
    return PeriodicOrbit(
        converged=True, crossings=crossings, period=rm.time, section_point=u.copy(),
        multipliers=np.linalg.eigvals(rm.jacobian), residual=residual, iterations=iterations,
        reason="", tolerance=tol, x_max=float(o[K.O_X_MAX]), x_min=float(o[K.O_X_MIN]),
        phidot_max=float(o[K.O_PD_MAX]), phidot_min=float(o[K.O_PD_MIN]),
        twist_mean=float(o[K.O_TW_INT] / window),
        twist_amplitude=float(0.5 * (o[K.O_TW_MAX] - o[K.O_TW_MIN])),
        gap_min=float(o[K.O_G_MIN]), stick_slip=bool(o[K.O_STICK_FLAG]),
        bit_bounce=bool(o[K.O_BOUNCE_FLAG]), wall_time=wall, rhs_evals=rhs,
        seed=np.asarray(seed, dtype=float).copy())


def _map_failure(rm: ReturnMap, crossings: int) -> str:
    if rm.status == K.STATUS_NO_RETURN:
        return (f"no return: no {crossings}-th lobe passage within {rm.time:.4g} s (the bit "
                "sticks or turns back)")
    return f"integration failed: {Status(rm.status).message}"


def _newton_step(prob: Problem, rm: ReturnMap, u: np.ndarray) -> np.ndarray | None:
    """The Newton correction delta of (DP - I) delta = -(P(u) - u), solved in scaled variables;
    None when DP - I is singular (a multiplier at +1)."""
    sc = prob.scales
    a = (rm.jacobian - np.eye(4)) * sc[None, :] / sc[:, None]
    b = -(rm.point - u) / sc
    try:
        d = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(d)) or np.linalg.cond(a) > 1e14:
        return None
    return d * sc


def shoot(params: Params, settings: Settings, seed_u, crossings: int) -> PeriodicOrbit:
    """Newton on F(u) = P^p(u) - u from ``seed_u`` = (x, x_dot, theta, phi_dot) at psi = 0.

    Args:
        params: the model (SI); settings: the integration settings (rtol, atol, max_step, method,
            stick threshold, transition) used for every return.
        seed_u: the starting section point (SI).
        crossings: p, the period in lobe passages.

    Returns:
        a :class:`PeriodicOrbit`; one that did not converge says why in ``reason``.
    """
    if isinstance(crossings, bool) or not isinstance(crossings, (int, np.integer)) or crossings < 1:
        raise InputError(f"crossings must be a positive integer, got {crossings!r}")
    seed = np.asarray(seed_u, dtype=np.float64)
    if seed.shape != (4,) or not np.all(np.isfinite(seed)):
        raise InputError(f"seed must be four finite numbers (x, x_dot, theta, phi_dot), got "
                         f"{seed_u!r}")
    if not seed[3] > 0.0:
        raise InputError(f"seed phi_dot must be positive (a lobe passage), got {seed[3]!r} rad/s")
    return _shoot(Problem(params, settings), seed, int(crossings))


def _shoot(prob: Problem, seed: np.ndarray, p: int) -> PeriodicOrbit:
    start = time.perf_counter()
    tol = prob.tolerance
    u = seed.copy()
    rhs = 0
    rm = prob.evaluate(u, p)
    rhs += int(rm.obs[K.O_N_RHS])
    if not rm.ok:
        return _failure(_map_failure(rm, p), p, u, math.nan, 0, tol, seed,
                        time.perf_counter() - start, rhs)
    r = prob.scaled_norm(rm.point - u)
    sticks = bool(rm.obs[K.O_STICK_FLAG])
    for it in range(MAX_ITERATIONS + 1):
        d = _newton_step(prob, rm, u)
        if d is None:
            return _failure("DP - I is singular: a multiplier at +1 (a fold)", p, u, r, it, tol,
                            seed, time.perf_counter() - start, rhs)
        if r < prob.settings.rtol and prob.scaled_norm(d) < tol:
            return _orbit(rm, u, p, r, it, tol, seed, time.perf_counter() - start, rhs)
        if it == MAX_ITERATIONS:
            break
        lam = 1.0
        for _ in range(MAX_HALVINGS + 1):
            trial = u + lam * d
            rm_t = prob.evaluate(trial, p) if trial[3] > 0.0 else None
            if rm_t is not None:
                rhs += int(rm_t.obs[K.O_N_RHS])
                if rm_t.ok:
                    r_t = prob.scaled_norm(rm_t.point - trial)
                    if r_t < r:
                        break
            lam *= 0.5
        else:
            why = ("orbit sticks: stiff" if sticks else
                   "damped Newton could not reduce the residual (a torus or chaos near the seed?)")
            return _failure(f"{why}; residual {r:.3g} after {it} iterations", p, u, r, it, tol,
                            seed, time.perf_counter() - start, rhs)
        u, rm, r = trial, rm_t, r_t
        sticks = sticks or bool(rm.obs[K.O_STICK_FLAG])
    why = "orbit sticks: stiff; " if sticks else ""
    return _failure(f"{why}no convergence in {MAX_ITERATIONS} iterations (residual {r:.3g}, "
                    f"tolerance {tol:.3g})", p, u, r, MAX_ITERATIONS, tol, seed,
                    time.perf_counter() - start, rhs)


def shoot_from_result(result, p_max: int = P_MAX) -> PeriodicOrbit:
    """Shoot from the last section point of a ``simulate(..., classify=True)`` Result.

    A chaotic window is refused (reason "chaotic seed"). The period tried is the one the window
    repeats with (``result.attractor.period``); without one, the p in 1..p_max with the smallest
    return distance |s[-1] - s[-1-p]| (scaled by :func:`drillsweep.classify.section_scales`)
    first, then the next best, at most MAX_CANDIDATES of them; the first that converges is
    returned, else the failure of the best candidate.
    """
    if not result.settings.classify:
        raise InputError("shooting needs the section points: simulate with classify=True")
    att = result.attractor
    prob = Problem(result.params, result.settings)
    tol = prob.tolerance
    sec = np.asarray(result.sections, dtype=np.float64)
    seed = sec[-1, 1:] if sec.shape[0] else np.full(4, np.nan)
    if att.kind == "chaotic":
        return _failure(f"chaotic seed (largest exponent {att.lyapunov:+.3g} 1/s)", 0, seed,
                        math.nan, 0, tol, seed)
    if sec.shape[0] < 2:
        return _failure(f"too few lobe passages in the window to seed ({sec.shape[0]})", 0, seed,
                        math.nan, 0, tol, seed)
    candidates = [att.period] if att.period else _candidate_periods(sec[:, 1:], result, p_max)
    first = None
    for p in candidates:
        orbit = _shoot(prob, seed, int(p))
        if orbit.converged:
            return minimal_period(prob, orbit)
        first = first or orbit
    return first


def minimal_period(prob: Problem, orbit: PeriodicOrbit) -> PeriodicOrbit:
    """The orbit with its least period: a fixed point of P^p is one of P^q for every multiple p
    of its true period q (its multipliers then the q-th's to the power p/q). For each divisor q
    of p, smallest first, where |P^q(u) - u| is within REDUCE_FACTOR x the tolerance, Newton is
    restarted with q from u and its orbit returned if it converges."""
    p = orbit.crossings
    for q in range(1, p):
        if p % q:
            continue
        rm = prob.evaluate(orbit.section_point, q, jacobian=False)
        gap = prob.scaled_norm(rm.point - orbit.section_point) if rm.ok else math.inf
        if gap < REDUCE_FACTOR * orbit.tolerance:
            shorter = _shoot(prob, orbit.section_point, q)
            if shorter.converged:
                return replace(shorter, seed=orbit.seed)
    return orbit


def _candidate_periods(points: np.ndarray, result, p_max: int) -> list[int]:
    """The periods 1..p_max ordered by the scaled return distance of the last point."""
    from .classify import section_scales

    c = result.coefficients
    scales = section_scales(c.s_0, c.n_b, c.omega_mr)
    n = points.shape[0]
    dist = {p: float(np.max(np.abs(points[-1] - points[-1 - p]) / scales))
            for p in range(1, min(p_max, n - 1) + 1)}
    return sorted(dist, key=dist.get)[:MAX_CANDIDATES]

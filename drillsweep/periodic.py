"""Periodic orbits found directly: shooting on the lobe-passage section and their Floquet multipliers.

The model is an autonomous flow in (x, x_dot, theta, phi_dot, psi), theta = phi_mr - phi,
psi = n_b phi mod 2 pi (MODEL-NOTES §6), and psi = 0 crossed with phi_dot > 0 is a Poincaré
section. A point of it is u = (x, x_dot, theta, phi_dot) [m, m/s, rad, rad/s]. The kernel's
:func:`drillsweep.kernel.returnmap.return_map` integrates from u to the p-th lobe passage and
returns P^p(u), the time T it took, and DP^p(u) from the fundamental matrix of the variational
equations, projected onto the section (the crossing-time perturbation removed).

:func:`shoot` solves F(u) = P^p(u) - u = 0 by Newton's method with (DP^p - I) solves, damped by
backtracking on the residual in the scaled norm of :func:`kernel.tangent.tangent_scales` (x / s_0,
x_dot / (s_0 omega_a), theta / 1 rad, phi_dot / omega_t). It has converged when that scaled
residual is below rtol and the Newton correction it gives, the estimated distance to the fixed
point, below ``TOL_FACTOR * rtol`` (:func:`tolerance`): the return map is only as accurate as
the integration (its noise floor, measured, is 0.005-0.2 rtol in this norm), so asking for less
than about rtol is asking for noise. Through stick phases the floor is higher (2-10 rtol on the
50 RPM stick-slip orbit): where the damped Newton can no longer reduce the residual and both the
residual and the correction are below the tolerance, that is the orbit too.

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

from . import kernel as K
from .errors import InputError
from .params import Coefficients, Params, derive
from .settings import METHODS, Settings, Status, kernel_params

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

    def evaluate(self, u: np.ndarray, crossings: int, jacobian: bool = True,
                 phase_in: float = 0.0, phase_out: float = 0.0) -> ReturnMap:
        """P^p(u), its time and (with ``jacobian``) DP^p(u). With ``phase_in`` / ``phase_out``
        [rad of phi, in [0, 2 pi / n_b)]: u = (x, x_dot, theta, phi_dot) at phi = phase_in, to
        the p-th passage of phi = m 2 pi / n_b + phase_out (multishoot's nodes inside a lobe
        passage; theta = phi_mr - phi at both ends)."""
        s = self.settings
        u_out = np.empty(4)
        jac = np.empty((4, 4))
        obs = np.empty(K.N_OBS)
        t_max = RETURN_TIME_FACTOR * crossings * self.lobe_time
        return_map = K.return_mapper(METHODS[s.method])
        with K.compile_note(return_map):
            code = return_map(METHODS[s.method], self.p, np.ascontiguousarray(u, dtype=np.float64),
                              int(crossings), float(t_max), float(s.rtol), float(s.atol),
                              float(s.max_step), int(s.max_steps), float(s.stick_threshold),
                              bool(jacobian), u_out, jac, obs, float(phase_in), float(phase_out))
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
    def outcome(self) -> str:
        """The kind of outcome, one of :data:`OUTCOMES` (what sweep files store per point)."""
        if self.converged:
            return "exact"
        for prefix, name in _OUTCOME_PREFIXES:
            if self.reason.startswith(prefix):
                return name
        return "orbit_sticks" if "orbit sticks" in self.reason else "not_converged"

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
                f"|μ|max = {self.max_multiplier:.6f}, {'stable' if self.stable else 'unstable'}")


#: What shooting can end in: a periodic orbit (``exact``), or why there is none.
OUTCOMES = ("exact", "chaotic_seed", "too_few_passages", "no_return", "singular",
            "orbit_sticks", "not_converged", "failed_run")
_OUTCOME_PREFIXES = (("chaotic seed", "chaotic_seed"), ("too few lobe passages", "too_few_passages"),
                     ("no return", "no_return"), ("integration failed", "no_return"),
                     ("DP - I is singular", "singular"), ("the simulation failed", "failed_run"))


def _failure(reason: str, crossings: int, u: np.ndarray, residual: float, iterations: int,
             tol: float, seed: np.ndarray, wall: float = 0.0, rhs: int = 0) -> PeriodicOrbit:
    return PeriodicOrbit(converged=False, crossings=crossings, period=math.nan,
                         section_point=np.asarray(u, dtype=float).copy(),
                         multipliers=np.empty(0, dtype=complex), residual=residual,
                         iterations=iterations, reason=reason, tolerance=tol, wall_time=wall,
                         rhs_evals=rhs, seed=np.asarray(seed, dtype=float).copy())


def _orbit(rm: ReturnMap, u: np.ndarray, crossings: int, residual: float, iterations: int,
           tol: float, seed: np.ndarray, wall: float, rhs: int, prob: Problem,
           multipliers: np.ndarray | None = None) -> PeriodicOrbit:
    """The converged orbit with its multipliers and its observables over one period.
    ``multipliers``: given by the caller (drillsweep.multishoot, from its segment factors, with
    ``rm`` a P^p evaluation without Jacobian), else those of ``rm`` (:func:`_multipliers`)."""
    o = rm.obs
    window = o[K.O_WINDOW]
    if multipliers is None:
        multipliers = _multipliers(prob, rm, u, crossings)
    return PeriodicOrbit(
        converged=True, crossings=crossings, period=rm.time, section_point=u.copy(),
        multipliers=multipliers, residual=residual, iterations=iterations,
        reason="", tolerance=tol, x_max=float(o[K.O_X_MAX]), x_min=float(o[K.O_X_MIN]),
        phidot_max=float(o[K.O_PD_MAX]), phidot_min=float(o[K.O_PD_MIN]),
        twist_mean=float(o[K.O_TW_INT] / window),
        twist_amplitude=float(0.5 * (o[K.O_TW_MAX] - o[K.O_TW_MIN])),
        gap_min=float(o[K.O_G_MIN]), stick_slip=bool(o[K.O_STICK_FLAG]),
        bit_bounce=bool(o[K.O_BOUNCE_FLAG]), wall_time=wall, rhs_evals=rhs,
        seed=np.asarray(seed, dtype=float).copy())


def _multipliers(prob: Problem, rm: ReturnMap, u: np.ndarray, crossings: int) -> np.ndarray:
    """The Floquet multipliers: the eigenvalues of DP^p, or, for an orbit through stick phases
    over several passages, of the product of its p one-passage factors by the periodic QR of
    :mod:`drillsweep.floquet` (a stick phase's contraction, ~exp(-2e5 t_stick), then cannot
    spoil the others; measured on the 50 RPM stick-slip orbit, the two agree to 2e-6). A factor
    whose return fails falls back on DP^p."""
    if crossings > 1 and bool(rm.obs[K.O_STICK_FLAG]):
        from .floquet import product_eigenvalues, segment_factors

        try:
            return product_eigenvalues(segment_factors(prob, u, crossings))
        except InputError:
            pass
    return np.linalg.eigvals(rm.jacobian)


def _map_failure(rm: ReturnMap, crossings: int) -> str:
    if rm.status == K.STATUS_NO_RETURN:
        return (f"no return: no {crossings}-th lobe passage within {rm.time:.4g} s (the bit "
                "sticks or turns back)")
    return f"integration failed: {Status(rm.status).message}"


def _newton_step(prob: Problem, rm: ReturnMap, u: np.ndarray) -> np.ndarray | None:
    """The Newton correction delta of (DP - I) delta = -(P(u) - u), solved in scaled variables;
    None when DP - I is singular (a multiplier at +1)."""
    sc = prob.scales
    d = newton_solve((rm.jacobian - np.eye(4)) * sc[None, :] / sc[:, None], -(rm.point - u) / sc)
    return None if d is None else d * sc


def newton_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The solution of a d = b (a Newton system in scaled variables), or None where a is
    singular or too ill-conditioned (condition number above 1e14) to trust d."""
    try:
        d = np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(d)) or np.linalg.cond(a) > 1e14:
        return None
    return d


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


@dataclass
class NewtonOutcome:
    """How :func:`damped_newton` ended: ``kind`` one of "converged" (including a stall within
    the tolerance: the return map's noise), "singular" (no Newton step), "stalled", "iterations"
    (the limit), "no_map" (the seed's return failed); the last iterate ``x``, its evaluation
    ``state``, scaled residual, iterations and right-hand sides used."""

    kind: str
    x: np.ndarray
    state: object
    residual: float
    iterations: int
    rhs: int


def damped_newton(system, x0: np.ndarray, rtol: float, tol: float,
                  max_iterations: int = MAX_ITERATIONS) -> NewtonOutcome:
    """The damped Newton of single and multiple shooting (:func:`_shoot`,
    drillsweep.multishoot): from ``x0``, steps halved until the scaled residual decreases;
    converged when it is below ``rtol`` and the scaled correction below ``tol``, or, where no
    halving reduces it, when both are within ``tol``. ``system`` gives ``evaluate(x, jacobian)``
    (a state with ``ok``), ``rhs(state)``, ``residual(state, x)`` (scaled norm), ``step(state,
    x)`` (the correction, None when singular), ``norm(d)`` (scaled) and ``valid(x)`` (a
    lobe passage: phi_dot > 0). The full step is evaluated with the Jacobian (near the orbit
    it is taken), the halved ones without: the point is the same bit for bit with and without
    it, which only the taken step needs (measured on the decided map: 3 in 4 trials are
    halvings of failing Newtons, and DP doubles a return's cost)."""
    state = system.evaluate(x0, True)
    rhs = system.rhs(state)
    if not state.ok:
        return NewtonOutcome("no_map", x0, state, math.nan, 0, rhs)
    x, r = x0, system.residual(state, x0)
    for it in range(max_iterations + 1):
        d = system.step(state, x)
        if d is None:
            return NewtonOutcome("singular", x, state, r, it, rhs)
        if r < rtol and system.norm(d) < tol:
            return NewtonOutcome("converged", x, state, r, it, rhs)
        if it == max_iterations:
            break
        lam = 1.0
        for k in range(MAX_HALVINGS + 1):
            trial = x + lam * d
            trial_state = system.evaluate(trial, k == 0) if system.valid(trial) else None
            if trial_state is not None:
                rhs += system.rhs(trial_state)
                if trial_state.ok:
                    r_t = system.residual(trial_state, trial)
                    if r_t < r:
                        if k > 0:
                            trial_state = system.evaluate(trial, True)
                            rhs += system.rhs(trial_state)
                        break
            lam *= 0.5
        else:
            kind = "converged" if r < tol and system.norm(d) < tol else "stalled"
            return NewtonOutcome(kind, x, state, r, it, rhs)
        x, state, r = trial, trial_state, r_t
    return NewtonOutcome("iterations", x, state, r, max_iterations, rhs)


def newton_failure(out: NewtonOutcome, sticks: bool, tol: float) -> str:
    """Why a damped Newton found no orbit (``sticks``: its last iterate's orbit sticks)."""
    if out.kind == "singular":
        return "DP - I is singular: a multiplier at +1 (a fold)"
    if out.kind == "stalled":
        why = ("orbit sticks: stiff" if sticks else
               "damped Newton could not reduce the residual (a torus or chaos near the seed?)")
        return f"{why}; residual {out.residual:.3g} after {out.iterations} iterations"
    why = "orbit sticks: stiff; " if sticks else ""
    return (f"{why}no convergence in {out.iterations} iterations (residual {out.residual:.3g}, "
            f"tolerance {tol:.3g})")


class _Single:
    """P^p(u) - u for :func:`damped_newton`."""

    def __init__(self, prob: Problem, p: int):
        self.prob, self.p = prob, p

    def evaluate(self, u: np.ndarray, jacobian: bool) -> ReturnMap:
        return self.prob.evaluate(u, self.p, jacobian=jacobian)

    @staticmethod
    def rhs(rm: ReturnMap) -> int:
        return int(rm.obs[K.O_N_RHS])

    def residual(self, rm: ReturnMap, u: np.ndarray) -> float:
        return self.prob.scaled_norm(rm.point - u)

    def step(self, rm: ReturnMap, u: np.ndarray) -> np.ndarray | None:
        return _newton_step(self.prob, rm, u)

    def norm(self, d: np.ndarray) -> float:
        return self.prob.scaled_norm(d)

    @staticmethod
    def valid(u: np.ndarray) -> bool:
        return bool(u[3] > 0.0)


def _shoot(prob: Problem, seed: np.ndarray, p: int) -> PeriodicOrbit:
    start = time.perf_counter()
    tol = prob.tolerance
    out = damped_newton(_Single(prob, p), seed.copy(), prob.settings.rtol, tol)
    wall = time.perf_counter() - start
    if out.kind == "no_map":
        return _failure(_map_failure(out.state, p), p, out.x, math.nan, 0, tol, seed, wall,
                        out.rhs)
    if out.kind == "converged":
        return _orbit(out.state, out.x, p, out.residual, out.iterations, tol, seed, wall,
                      out.rhs, prob)
    sticks = bool(out.state.obs[K.O_STICK_FLAG])     # the last iterate's orbit, not any before
    return _failure(newton_failure(out, sticks, tol), p, out.x, out.residual, out.iterations,
                    tol, seed, wall, out.rhs)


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
    if not result.ok:
        nan = np.full(4, np.nan)
        return _failure(f"the simulation failed: {result.status.message}", 0, nan, math.nan, 0,
                        tolerance(result.settings.rtol), nan)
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


def minimal_period(prob: Problem, orbit: PeriodicOrbit, shoot=None) -> PeriodicOrbit:
    """The orbit with its least period: a fixed point of P^p is one of P^q for every multiple p
    of its true period q (its multipliers then the q-th's to the power p/q). For each divisor q
    of p, smallest first, where |P^q(u) - u| is within REDUCE_FACTOR x the tolerance, Newton is
    restarted with q from u and its orbit returned if it converges. ``shoot(prob, u, q)``: the
    Newton to use (default :func:`_shoot`; drillsweep.decide accepts a residual at the return
    map's noise)."""
    shoot = _shoot if shoot is None else shoot
    p = orbit.crossings
    for q in range(1, p):
        if p % q:
            continue
        rm = prob.evaluate(orbit.section_point, q, jacobian=False)
        gap = prob.scaled_norm(rm.point - orbit.section_point) if rm.ok else math.inf
        if gap < REDUCE_FACTOR * orbit.tolerance:
            shorter = shoot(prob, orbit.section_point, q)
            if shorter.converged:
                return replace(shorter, seed=orbit.seed)
    return orbit


def orbit_points(prob: Problem, orbit: PeriodicOrbit) -> np.ndarray:
    """The orbit's p section points (p, 4), from its section point by single lobe passages."""
    pts = [np.asarray(orbit.section_point, dtype=np.float64)]
    for _ in range(orbit.crossings - 1):
        rm = prob.evaluate(pts[-1], 1, jacobian=False)
        if not rm.ok:
            break
        pts.append(rm.point.copy())
    return np.array(pts)


def _candidate_periods(points: np.ndarray, result, p_max: int) -> list[int]:
    """The periods 1..p_max ordered by the scaled return distance of the last point."""
    from .classify import section_scales

    c = result.coefficients
    scales = section_scales(c.s_0, c.n_b, c.omega_mr)
    n = points.shape[0]
    dist = {p: float(np.max(np.abs(points[-1] - points[-1 - p]) / scales))
            for p in range(1, min(p_max, n - 1) + 1)}
    return sorted(dist, key=dist.get)[:MAX_CANDIDATES]


# --- pseudo-arclength continuation of a periodic orbit in one parameter --------------------------
#: The parameters a branch can follow (Params fields, SI).
CONTINUATION_PARAMS = ("l_dp", "omega_mr", "F_b")
#: Corrector: Newton iterations per point, and the relative step of dF/dlambda's central difference.
CORRECTOR_ITERATIONS = 8
#: ... and it fails when an iterate lies further than this many steps ds from the predictor.
CORRECTOR_REACH = 2.0
DLAMBDA_REL = 1e-6
#: Step control: grow ds by DS_GROW after an easy point (<= 3 iterations), shrink by DS_SHRINK on a
#: failed corrector; stop below DS_MIN_FACTOR x the first step.
DS_GROW = 1.5
DS_SHRINK = 0.5
DS_MIN_FACTOR = 1e-3
#: ... and shrink it when the tangent turns by more than MAX_TURN_DEG in one step (a sharp fold
#: taken too fast, or a corrector that landed on a neighbouring branch, as on the thin isola of a
#: locked stick-slip orbit).
MAX_TURN_DEG = 20.0
MIN_TURN_COS = math.cos(math.radians(MAX_TURN_DEG))
#: A branch has closed (an isola) when a step's chord passes within this fraction of its length
#: of the first point (a chord of a 20-degree turn strays 0.044 of its length from the curve).
CLOSE_FRACTION = 0.1
#: A multiplier counts as complex when |Im mu| > COMPLEX_TOL |mu|.
COMPLEX_TOL = 1e-8
#: A special point is located on the arc between the two points that bracket it by regula falsi
#: (Illinois) on its test function, to an arclength bracket below the corrector's tolerance, in
#: at most this many corrections.
LOCATE_ITERATIONS = 30


@dataclass
class Branch:
    """A continued branch: one row per point (SI; lambda in the parameter's SI unit)."""

    param: str
    crossings: int
    values: list = field(default_factory=list)         # lambda [SI]
    orbits: list = field(default_factory=list)         # PeriodicOrbit per point
    special: list = field(default_factory=list)        # "" or a settings.SPECIAL_KINDS key
    located: list = field(default_factory=list)        # 1: the point is the special point itself
    jumps: list = field(default_factory=list)          # 1: a G / SO point where stability jumps
    tangent_dlambda: list = field(default_factory=list)
    stop_reason: str = ""
    reached: bool = False
    closed: bool = False     # it returned to its first point: a closed branch (an isola)

    def arrays(self) -> dict[str, np.ndarray]:
        """The branch as arrays over points (the HDF5 layout)."""
        o = self.orbits
        mult = np.array([orb.multipliers for orb in o]).reshape(len(o), 4)
        return {
            "parameter": np.array(self.values, dtype=float),
            "section_point": np.array([orb.section_point for orb in o]).reshape(len(o), 4),
            "period": np.array([orb.period for orb in o]),
            "multipliers_real": mult.real.copy(), "multipliers_imag": mult.imag.copy(),
            "multipliers_abs": np.abs(mult),
            "stable": np.array([orb.stable for orb in o], dtype=np.int8),
            "residual": np.array([orb.residual for orb in o]),
            "x_max": np.array([orb.x_max for orb in o]), "x_min": np.array([orb.x_min for orb in o]),
            "phidot_max": np.array([orb.phidot_max for orb in o]),
            "phidot_min": np.array([orb.phidot_min for orb in o]),
            "gap_min": np.array([orb.gap_min for orb in o]),
            "stick_slip": np.array([orb.stick_slip for orb in o], dtype=np.int8),
            "bit_bounce": np.array([orb.bit_bounce for orb in o], dtype=np.int8),
            "special": np.array(self.special, dtype="S2"),
            "located": np.array(self.located, dtype=np.int8),
            "stability_jump": np.array(self.jumps, dtype=np.int8),
            "tangent_dlambda": np.array(self.tangent_dlambda, dtype=float),
        }


def _special(prev: np.ndarray, cur: np.ndarray, dl_prev: float, dl_cur: float) -> str:
    """The special point between two consecutive points, from their multipliers: a fold (a real
    multiplier through +1: det(DP - I) changes sign, or the parameter's tangent turns), a period
    doubling (a real one through -1: det(DP + I) changes sign), or a Neimark-Sacker point (the
    complex multipliers outside the unit circle change in number)."""
    if np.prod(prev - 1.0).real * np.prod(cur - 1.0).real < 0.0 or dl_prev * dl_cur < 0.0:
        return "F"
    if np.prod(prev + 1.0).real * np.prod(cur + 1.0).real < 0.0:
        return "PD"
    if _complex_outside(prev) != _complex_outside(cur):
        return "NS"
    return ""


def _complex_outside(m: np.ndarray) -> int:
    return int(np.sum((np.abs(m.imag) > COMPLEX_TOL * np.abs(m)) & (np.abs(m) > 1.0)))


def _specials(prev: PeriodicOrbit, cur: PeriodicOrbit, dl_prev: float, dl_cur: float) -> list[str]:
    """The kinds of special point between two consecutive points: the multipliers' (:func:`_special`),
    grazing of the contact band (the orbit starts or stops leaving it, g < -eta) and stick onset
    (it starts or stops sticking, |phi_dot| below the stick threshold)."""
    kinds = [_special(prev.multipliers, cur.multipliers, dl_prev, dl_cur)]
    kinds.append("G" if prev.bit_bounce != cur.bit_bounce else "")
    kinds.append("SO" if prev.stick_slip != cur.stick_slip else "")
    return [k for k in kinds if k]


def _test_function(kind: str, prev: PeriodicOrbit, dl_prev: float, cur: PeriodicOrbit,
                   dl_cur: float, eta: float, threshold: float):
    """f(orbit, dl): a function along the branch whose sign changes at the special point ``kind``
    found between ``prev`` and ``cur`` (dl the tangent's parameter component): F that component
    where it turns between them, else det(DP - I) (a real multiplier through +1 without a turn: a
    branch point); PD det(DP + I); NS the product of |mu|^2 - 1 over the complex pairs where both
    ends have as many pairs, else +-1 by the count outside the circle (a pair born or dying
    between them: bisection); G min g + eta over the period; SO min phi_dot minus the stick
    threshold."""
    if kind == "F":
        if dl_prev * dl_cur < 0.0:
            return lambda orbit, dl: dl
        return lambda orbit, dl: float(np.prod(orbit.multipliers - 1.0).real)
    if kind == "PD":
        return lambda orbit, dl: float(np.prod(orbit.multipliers + 1.0).real)
    if kind == "NS":
        if _pairs(prev.multipliers).size == _pairs(cur.multipliers).size > 0:
            return lambda orbit, dl: float(np.prod(np.abs(_pairs(orbit.multipliers)) ** 2 - 1.0))
        before = _complex_outside(prev.multipliers)
        return lambda orbit, dl: 1.0 if _complex_outside(orbit.multipliers) == before else -1.0
    if kind == "G":
        return lambda orbit, dl: orbit.gap_min + eta
    return lambda orbit, dl: orbit.phidot_min - threshold


def _pairs(m: np.ndarray) -> np.ndarray:
    """The multipliers of the complex pairs, one of each pair (Im > 0)."""
    return m[m.imag > COMPLEX_TOL * np.abs(m)]


class _Continuation:
    """Pseudo-arclength continuation in z = (u / scales, lambda / lambda_scale)."""

    def __init__(self, params: Params, settings: Settings, param: str, crossings: int):
        if param not in CONTINUATION_PARAMS:
            raise InputError(f"cannot continue in {param!r} (known: "
                             f"{', '.join(CONTINUATION_PARAMS)})")
        self.params, self.settings, self.param, self.p = params, settings, param, crossings
        self.base = Problem(params, settings)
        self.scales = self.base.scales.copy()       # fixed along the branch
        self.lam_scale = abs(getattr(params, param))
        self._cache: dict[float, Problem] = {}

    def problem(self, lam: float) -> Problem:
        """The Problem at parameter lam (an InputError if lam is outside the preset's validity)."""
        if lam not in self._cache:
            self._cache.clear()
            self._cache[lam] = Problem(self.params.replace(**{self.param: float(lam)}),
                                       self.settings)
        return self._cache[lam]

    def residual(self, u: np.ndarray, lam: float, jacobian: bool):
        """(F scaled, ReturnMap) at (u, lam)."""
        rm = self.problem(lam).evaluate(u, self.p, jacobian)
        return (rm.point - u) / self.scales, rm

    def jacobian(self, u: np.ndarray, lam: float, rm: ReturnMap) -> np.ndarray | None:
        """The 4 x 5 Jacobian of F in z: (DP - I) scaled, and dF/dlambda by central differences."""
        d = DLAMBDA_REL * self.lam_scale
        plus = self.problem(lam + d).evaluate(u, self.p, False)
        minus = self.problem(lam - d).evaluate(u, self.p, False)
        if not (plus.ok and minus.ok):
            return None
        a = np.empty((4, 5))
        a[:, :4] = (rm.jacobian - np.eye(4)) * self.scales[None, :] / self.scales[:, None]
        a[:, 4] = (plus.point - minus.point) / (2.0 * d) / self.scales * self.lam_scale
        return a

    def tangent(self, a: np.ndarray, previous: np.ndarray) -> np.ndarray:
        return null_tangent(a, previous)

    def orbit(self, rm: ReturnMap, z: np.ndarray, iterations: int) -> PeriodicOrbit:
        """The branch point at z (scaled) with its return map rm: multipliers and observables."""
        u, lam = z[:4] * self.scales, z[4] * self.lam_scale
        prob = self.problem(lam)
        r = prob.scaled_norm(rm.point - u)
        return _orbit(rm, np.asarray(u, dtype=float), self.p, r, iterations, prob.tolerance, u,
                      0.0, int(rm.obs[K.O_N_RHS]), prob)

    def locate(self, kind: str, z: np.ndarray, tan: np.ndarray, step: float,
               prev: PeriodicOrbit, cur: PeriodicOrbit, dl_cur: float):
        """The special point ``kind`` on the arc from z (orbit prev, tangent tan) to the point the
        corrector reached from z + step tan (orbit cur): regula falsi (Illinois) in sigma on the
        kind's test function (:func:`_test_function`) of the point corrected from z + sigma tan,
        until the sigma bracket, or the change of the iterate, is below the corrector's
        tolerance (near the root the test function is only as smooth as the return map); a
        correction that fails is tried again at the bracket's middle and quarters. (z, orbit, tangent) there, or
        None when a correction fails or the bracket does not close in LOCATE_ITERATIONS."""
        test = _test_function(kind, prev, float(tan[4]), cur, dl_cur, self.params.eta,
                              self.base.settings.stick_threshold)
        lo, hi = 0.0, step
        f_lo, f_hi = test(prev, float(tan[4])), test(cur, dl_cur)
        if not f_lo * f_hi < 0.0:
            return None
        best, kept, last = None, 0, math.nan
        for _ in range(LOCATE_ITERATIONS):
            sigma = hi - f_hi * (hi - lo) / (f_hi - f_lo)
            if not lo < sigma < hi:
                sigma = 0.5 * (lo + hi)
            if abs(sigma - last) < self.base.tolerance:    # the iterates have converged
                return best
            last = sigma
            got = self.correct(z + sigma * tan, tan, step)
            for retry in (0.5, 0.25, 0.75):   # a correction that fails: elsewhere in the bracket
                if got is not None:
                    break
                sigma = lo + retry * (hi - lo)
                got = self.correct(z + sigma * tan, tan, step)
            if got is None:
                return None
            z_s, rm, a, its = got
            tan_s = self.tangent(a, tan)
            orbit = self.orbit(rm, z_s, its)
            f = test(orbit, float(tan_s[4]))
            best = (z_s, orbit, tan_s)
            if f == 0.0:
                return best
            if f * f_lo > 0.0:
                lo, f_lo = sigma, f
                f_hi, kept = (0.5 * f_hi, kept) if kept == 1 else (f_hi, 1)
            else:
                hi, f_hi = sigma, f
                f_lo, kept = (0.5 * f_lo, kept) if kept == -1 else (f_lo, -1)
            if hi - lo < self.base.tolerance:
                return best
        return None

    def correct(self, z_pred: np.ndarray, tan: np.ndarray, ds: float):
        """Newton on (F(z), tan . (z - z_pred)) = 0 (:func:`arclength_newton`): (z, ReturnMap,
        a, iterations), or None when it fails or wanders further than CORRECTOR_REACH x ds from
        the predictor."""
        return arclength_newton(z_pred, tan, CORRECTOR_REACH * ds, self.base.tolerance,
                                self.system)

    def system(self, z: np.ndarray):
        """(F scaled, ReturnMap, dF/dz) at z, or None where a return or the parameter fails."""
        u, lam = z[:4] * self.scales, z[4] * self.lam_scale
        try:                        # an iterate outside the preset's validity
            f, rm = self.residual(u, lam, True)
            if not rm.ok:
                return None
            a = self.jacobian(u, lam, rm)
        except InputError:
            return None
        return None if a is None else (f, rm, a)


def null_tangent(a: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """The unit null vector of a (n x n+1), oriented along ``previous``."""
    t = np.linalg.svd(a)[2][-1]
    return t if float(t @ previous) >= 0.0 else -t


def arclength_newton(z_pred: np.ndarray, tan: np.ndarray, reach: float, tol: float, system):
    """Newton on (G(z), tan . (z - z_pred)) = 0 from the predictor z_pred, where G's first four
    components are the section map's residual (scaled) and ``system(z)`` gives (G, ReturnMap,
    dG/dz) or None. Converged when those four and the correction are below ``tol``; the system
    is then evaluated once more at the result. Returns (z, ReturnMap, dG/dz, iterations), or None
    when an evaluation or the solve fails, an iterate has phi_dot <= 0 or lies further than
    ``reach`` from z_pred, or CORRECTOR_ITERATIONS do not converge. Shared by branches
    (:meth:`_Continuation.correct`) and boundary curves (:mod:`drillsweep.boundary`)."""
    z = z_pred.copy()
    for it in range(1, CORRECTOR_ITERATIONS + 1):
        if not z[3] > 0.0 or np.linalg.norm(z - z_pred) > reach:
            return None
        got = system(z)
        if got is None:
            return None
        g, _, a = got
        m = np.vstack([a, tan[None, :]])
        try:
            dz = np.linalg.solve(m, -np.concatenate([g, [float(tan @ (z - z_pred))]]))
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        if np.linalg.norm(g[:4]) < tol and np.linalg.norm(dz) < tol:
            got = system(z)
            return None if got is None else (z, got[1], got[2], it)
    return None


def continue_orbit(orbit: PeriodicOrbit, params: Params, settings: Settings, param: str,
                   to: float, ds: float | None = None, max_points: int = 200,
                   progress=None) -> Branch:
    """Follow ``orbit`` (converged at ``params``) in ``param`` towards ``to`` (SI).

    Pseudo-arclength continuation in z = (u / scales, lambda / |lambda_0|): a tangent predictor
    (the null vector of dF/dz = [DP - I, dF/dlambda], dF/dlambda by a central difference of the
    return map), a Newton corrector on (F, tangent . (z - z_pred)) = 0, and ds adapted to the
    corrector's iterations. Orbits through stick phases and through contact loss are followed
    like any other (the return map's Jacobian carries the saltation term at the printed torque
    jump). Special points (:data:`drillsweep.settings.SPECIAL_KINDS`: F, PD, NS from the
    multipliers, G where the orbit starts or stops leaving the contact band, SO where it starts
    or stops sticking) found
    between two points are located on the arc between them (:meth:`_Continuation.locate`) and
    become points of the branch themselves (``located``); a located G or SO point across which the
    orbit's stability changes with no multiplier through the unit circle between is a
    discontinuous bifurcation (``stability_jump``). It stops when lambda passes ``to``
    (the last point then corrected at lambda = to exactly), when the corrector fails at the
    smallest ds, when a parameter leaves the preset's validity, or after ``max_points``;
    ``stop_reason`` says which.
    """
    if not orbit.converged:
        raise InputError(f"cannot continue an orbit that did not converge: {orbit.reason}")
    cont = _Continuation(params, settings, param, orbit.crossings)
    lam0 = float(getattr(params, param))
    if to == lam0:
        raise InputError(f"--to equals the start value {lam0:g} of {param}")
    direction = 1.0 if to > lam0 else -1.0
    ds0 = ds if ds is not None else 0.02
    if not ds0 > 0:
        raise InputError(f"ds must be positive, got {ds!r}")
    ds_max = 10.0 * ds0
    branch = Branch(param=param, crossings=orbit.crossings)
    u = orbit.section_point.copy()
    z = np.concatenate([u / cont.scales, [lam0 / cont.lam_scale]])
    _, rm = cont.residual(u, lam0, True)
    a = cont.jacobian(u, lam0, rm)
    if a is None:
        raise InputError("the return map failed beside the start point")
    tan = cont.tangent(a, np.r_[np.zeros(4), direction])
    _record(branch, cont.orbit(rm, z, orbit.iterations), lam0, tan)
    starts = np.c_[orbit_points(cont.base, orbit) / cont.scales,     # its p section points
                   np.full(orbit.crossings, lam0 / cont.lam_scale)]
    step = ds0
    while len(branch.values) < max_points:
        z_pred = z + step * tan
        lam_pred = z_pred[4] * cont.lam_scale
        if (lam_pred - to) * direction >= 0.0:           # the end: correct at lambda = to
            return _finish(branch, cont, z, z_pred, to)
        try:
            cont.problem(lam_pred)
        except InputError as exc:
            branch.stop_reason = f"parameter outside the preset's validity: {exc}"
            return branch
        got = cont.correct(z_pred, tan, step)
        if got is None:
            step *= DS_SHRINK
            if step < DS_MIN_FACTOR * ds0:
                branch.stop_reason = (f"Newton corrector failed at ds = {step / DS_SHRINK:.3g} "
                                      f"near {param} = {z[4] * cont.lam_scale:.6g}")
                return branch
            continue
        z_new, rm, a, its = got
        tan_new = cont.tangent(a, tan)
        if float(tan_new @ tan) < MIN_TURN_COS:      # a sharp turn, or another branch: shorter
            step *= DS_SHRINK
            if step < DS_MIN_FACTOR * ds0:
                branch.stop_reason = (f"the tangent turns by more than {MAX_TURN_DEG:g} degrees "
                                      f"at the smallest ds near {param} = "
                                      f"{z[4] * cont.lam_scale:.6g}")
                return branch
            continue
        new = cont.orbit(rm, z_new, its)
        prev, unlocated = branch.orbits[-1], []
        kinds = _specials(prev, new, float(tan[4]), float(tan_new[4]))
        # stability changes across a grazing or a stick onset with no multiplier through the
        # circle between: a discontinuous bifurcation (a multiplier jumps across it there)
        jump = prev.stable != new.stable and not set(kinds) & {"F", "PD", "NS"}
        found = []
        for kind in kinds:
            got_s = cont.locate(kind, z, tan, step, prev, new, float(tan_new[4]))
            if got_s is None:
                unlocated.append(kind)
            else:
                found.append((float((got_s[0] - z) @ tan), kind, got_s))
        for _, kind, (z_s, orbit_s, tan_s) in sorted(found, key=lambda f: f[0]):  # in arclength
            _record(branch, orbit_s, z_s[4] * cont.lam_scale, tan_s, kind, located=True,
                    jump=jump and kind in ("G", "SO"))
        _record(branch, new, z_new[4] * cont.lam_scale, tan_new, "".join(unlocated)[:2])
        closed = len(branch.values) > 3 and any(_passes(s, z, z_new) for s in starts)
        tan, z = tan_new, z_new
        if progress:
            progress(branch)
        if closed:
            branch.closed = True
            branch.stop_reason = (f"the branch closes on itself after {len(branch.values)} "
                                  f"points (an isola)")
            return branch
        if its <= 3:
            step = min(step * DS_GROW, ds_max)
    branch.stop_reason = f"stopped after {max_points} points (--max-points)"
    return branch


def _passes(z0: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether the chord from a to b passes through z0 (a start point: the branch has closed; the
    start orbit's p section points are one orbit, and an isola may come back to another), within
    CLOSE_FRACTION of the chord's length (more than a chord of a turn of MAX_TURN_DEG leaves)."""
    seg, w = b - a, z0 - a
    t = float(np.clip(w @ seg / (seg @ seg), 0.0, 1.0))
    return float(np.linalg.norm(w - t * seg)) < CLOSE_FRACTION * float(np.linalg.norm(seg))


def switch_branch(params: Params, settings: Settings, param: str, u, crossings: int, to: float,
                  ds: float | None = None, max_points: int = 200, progress=None) -> Branch:
    """The period-doubled branch born at a PD point: the orbit through section point u with
    ``crossings`` passages at ``params`` (its parameter ``param`` at the PD point, e.g. a located
    PD point of a branch), continued with twice the crossings towards ``to``.

    At a PD point of P^p the orbit is a branch point of P^2p (its multiplier -1 is +1 there), and
    the doubled orbits leave it along the eigenvector v of that multiplier, with no first-order
    change of the parameter. The first point of the new branch is corrected from the branch
    point plus ds along (v, 0), on the hyperplane normal to it, which the period-p branch meets
    only at the branch point (ds halved up to 8 times if that fails or lands on the period-p
    orbit); from there :func:`continue_orbit` follows it. An InputError when no multiplier is
    near -1 or no doubled orbit is found."""
    lam = float(getattr(params, param))
    cont = _Continuation(params, settings, param, 2 * crossings)
    prob = cont.problem(lam)
    u = np.asarray(u, dtype=np.float64)
    rm = prob.evaluate(u, crossings)
    if not rm.ok:
        raise InputError(f"the return map failed at the PD point ({_map_failure(rm, crossings)})")
    mu, vec = np.linalg.eig(rm.jacobian * cont.scales[None, :] / cont.scales[:, None])
    near = int(np.argmin(np.abs(mu + 1.0)))
    if abs(mu[near] + 1.0) > 0.1:
        raise InputError(f"not a period doubling: the multiplier nearest -1 is {mu[near]:.4g}")
    v = np.real(vec[:, near])
    t0 = np.r_[v / np.linalg.norm(v), 0.0]
    z0 = np.r_[u / cont.scales, lam / cont.lam_scale]
    step = ds if ds is not None else 0.02
    for _ in range(8):
        got = cont.correct(z0 + step * t0, t0, step)
        if got is not None:
            z, rm2, _, its = got
            at = cont.problem(z[4] * cont.lam_scale)
            half = at.evaluate(z[:4] * cont.scales, crossings, False)
            if half.ok and at.scaled_norm(half.point - z[:4] * cont.scales) > 100.0 * at.tolerance:
                start = params.replace(**{param: float(z[4] * cont.lam_scale)})
                return continue_orbit(cont.orbit(rm2, z, its), start, settings, param, to, ds=ds,
                                      max_points=max_points, progress=progress)
        step *= DS_SHRINK
    raise InputError(f"branch switching at the PD point ({param} = {lam:.8g}) found no "
                     f"period-{2 * crossings} orbit beside it")


def _finish(branch: Branch, cont: _Continuation, z: np.ndarray, z_pred: np.ndarray,
            to: float) -> Branch:
    """The last point at lambda = to: shoot there from the interpolated predictor."""
    lam = z[4] * cont.lam_scale
    w = (to - lam) / (z_pred[4] * cont.lam_scale - lam)
    u = (z[:4] + w * (z_pred[:4] - z[:4])) * cont.scales
    try:
        prob = cont.problem(to)
    except InputError as exc:
        branch.stop_reason = f"parameter outside the preset's validity: {exc}"
        return branch
    orbit = _shoot(prob, u, cont.p)
    if not orbit.converged:
        branch.stop_reason = f"the last point at {cont.param} = {to:g} did not converge: " \
                             f"{orbit.reason}"
        return branch
    _, rm = cont.residual(orbit.section_point, to, True)
    a = cont.jacobian(orbit.section_point, to, rm)
    tan = cont.tangent(a, np.r_[z_pred - z]) if a is not None else np.r_[np.zeros(4), 1.0]
    last = cont.orbit(rm, np.r_[orbit.section_point / cont.scales, to / cont.lam_scale],
                      orbit.iterations)
    kinds = _specials(branch.orbits[-1], last, branch.tangent_dlambda[-1], float(tan[4]))
    _record(branch, last, to, tan, "".join(kinds)[:2])
    branch.stop_reason = f"reached {cont.param} = {to:g}"
    branch.reached = True
    return branch


def _record(branch: Branch, orbit: PeriodicOrbit, lam: float, tan: np.ndarray, special: str = "",
            located: bool = False, jump: bool = False) -> None:
    branch.special.append(special)
    branch.located.append(int(located))
    branch.jumps.append(int(jump))
    branch.values.append(float(lam))
    branch.orbits.append(orbit)
    branch.tangent_dlambda.append(float(tan[4]))

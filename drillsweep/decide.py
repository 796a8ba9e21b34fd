"""Decided, not snapshotted: run one point until the class of its motion is decided.

A fixed window (the paper's 1500 s, the last 100 s analysed) is a snapshot of a system whose
slowest decay times are 100-500 s: most points are still converging when it ends, so their class
reads ``regular`` and changes with the span and the tolerance. ``Settings.horizon = "decide"``
instead runs a point in pieces of ``w = t_end - transient`` seconds, from t = 0 up to the maximum
span ``t_end``, and judges each piece as it ends (:func:`judge`). The piece records its lobe
passages (the section of :mod:`drillsweep.classify`) but not the tangent, which costs about four
times the step; only the last piece, if the point gets that far, has the exponent.

A piece decides, and the run stops, when

* **orbit**: the piece's lobe passages converge onto a stable periodic orbit found by shooting
  from them (:mod:`drillsweep.periodic`): the orbit exists and all its Floquet multipliers lie
  inside the unit circle; the last passage is within :data:`DISTANCE_NEAR` of the orbit (scaled
  by :func:`drillsweep.classify.section_scales`: 10 %, the linear neighbourhood); and over the piece
  the distance falls at least at :data:`RATE_FRACTION` of the rate sigma = -ln|mu|_max / T of
  the leading multiplier (T the orbit's period), or is already below :data:`DISTANCE_FLOOR`
  (or :data:`NOISE_FLOOR` times the return map's noise at the orbit), where the integration's
  noise hides the rate. Where the return map is not smooth to rtol (through stick phases, across
  the printed torque jump) a Newton that stalls is the orbit when the map's measured noise there
  is below :data:`ORBIT_NOISE`, 1e-3 of DISTANCE_NEAR (:func:`_converge`). The run has then entered the orbit's linear
  basin: it converges, at the leading multiplier's rate, whatever the span. The orbit's distance
  and the predicted time to reach :data:`DISTANCE_TARGET` are stored (``orbit_distance``,
  ``orbit_eta``).
* **repeat**: shooting found no orbit (through stick phases it refuses, issue 17), but the
  passages repeat with some p <= 16 within :data:`REPEAT_TOL` of the scales over
  :data:`REPEAT_PERIODS` periods, and successive repeats shrink at a ratio rho so that the
  implied distance repeat / (1 - rho) is inside :data:`DISTANCE_NEAR`.
* **stuck**: no lobe passage and the bit stuck (|phi_dot| below the stick threshold) for the
  whole piece.
* **steady**: x and phi_dot constant over the piece within :data:`STEADY_TOL` of their scales.

The observables of a decided periodic point are then taken over whole periods of the decided
motion: a last run of k >= w / T periods started on the orbit's (or the repeat's) section point
(x, x_dot, phi = 0, phi_dot) with phi_mr0 = theta, so extrema, flags and fractions are the
orbit's. Its exponent is the leading Floquet exponent ln|mu|_max / T.

A point that no piece decides runs to ``t_end``; its last piece, the final window of
:data:`FINAL_WINDOW` s (at least one piece, at most the span), carries the tangent, is judged
like the others, and is classified by :func:`drillsweep.classify.classify_window` like a fixed window: ``chaotic`` (the
exponent above max(0.05 1/s, 3 standard errors)), ``quasi-periodic``, or, undecided,
``regular`` / ``unclassified``; a window whose passages repeat to classify's tolerance but that
converged onto no orbit is ``regular`` here, not ``periodic``. Chaotic and quasi-periodic points
are decided at the maximum span (reason ``chaotic`` / ``quasi-periodic``); the others say
``max-span``.

No threshold here scales with rtol: they are fractions of the section scales, the multipliers'
own rate, and the exponent's standard error. The shooting tolerance does follow rtol (Newton
cannot converge below the integration's noise), but it decides whether an orbit was found, not
the class.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from .classify import THRESHOLDS, find_period, section_scales
from .errors import InputError
from .params import Params
from .periodic import (
    PeriodicOrbit,
    Problem,
    _candidate_periods,
    _orbit,
    _shoot,
    minimal_period,
    orbit_points,
)
from .settings import FINAL_WINDOW as _FINAL_WINDOW
from .settings import Settings
from .simulate import Result, check_state, resolve, simulate

#: Largest scaled distance of the last lobe passage from the orbit at which it is decided: the
#: orbit's linear neighbourhood (10 % of the section scales), confirmed by the approach at the
#: leading multiplier's rate over the whole piece. (1 % decided the same class and orbit on
#: the 4000 m test grid, 300-500 s later.)
DISTANCE_NEAR = 0.1
#: Below this scaled distance the approach rate is not measured (the integration's noise).
DISTANCE_FLOOR = 1e-6
#: A Newton that stalls is the orbit, for deciding, when its residual and the return map's noise
#: at its last iterate (the largest scaled |P^p(v) - v| over NOISE_ITERATES iterates v of the map
#: from it) are below this: 1e-3 of DISTANCE_NEAR (_converge).
ORBIT_NOISE = 1e-4
NOISE_ITERATES = 3
#: ... and below this many times that noise the approach rate is not measured either.
NOISE_FLOOR = 10.0
#: The predicted time to reach this scaled distance from the orbit is stored (``orbit_eta``).
DISTANCE_TARGET = 1e-6
#: The distance must fall at least at this fraction of the leading multiplier's rate.
RATE_FRACTION = 0.5
#: Shooting is tried when the last passage returns within this scaled distance (best lag).
SHOOT_GATE = 0.1
#: The repeat route: passages repeat within this fraction of the scales ...
REPEAT_TOL = 1e-6
#: ... over this many periods.
REPEAT_PERIODS = 3
#: Constant x and phi_dot: ranges below this fraction of s_0 and omega_mr.
STEADY_TOL = 1e-6
#: Lobe passages a piece needs before its convergence is judged.
MIN_PASSAGES = 8
#: [s] The last window of a point no piece decided, over which it is classified with the
#: exponent (at least one piece; the maximum span is at least this, settings.Settings): long
#: enough that the exponent's standard error is a few 0.01 1/s and that it spans 1/sigma_min,
#: so a torus can be told from a slow approach (classify's quasi-periodic rule); a 100 s piece
#: can do neither.
FINAL_WINDOW = _FINAL_WINDOW
#: Lobe passages per second kept for the final window, per lobe rate n_b omega_mr / 2 pi (the bit
#: turns faster than the table in slip phases).
PASSAGE_MARGIN = 2.0
#: Why a point's class is what it is (stored as ``decision``; the first four stop the run early).
REASONS = ("orbit", "repeat", "stuck", "steady", "chaotic", "quasi-periodic", "max-span", "failed")
EARLY = REASONS[:4]


@dataclass(frozen=True)
class Decision:
    """How a point's class was decided.

    ``kind``: the class (:data:`drillsweep.classify.CLASSES`); ``reason``: one of
    :data:`REASONS`; ``decided_at`` [s]: the end of the piece that decided it (NaN when
    undecided); ``t_simulated`` [s]: the time integrated in all; ``orbit_distance``: the last
    passage's scaled distance from the orbit when decided on one (NaN otherwise);
    ``orbit_eta`` [s]: the predicted time from ``decided_at`` until that distance is
    :data:`DISTANCE_TARGET` (0 when already below); ``period``: lobe passages of the orbit.
    """

    kind: str
    reason: str
    decided_at: float
    t_simulated: float
    pieces: int
    period: int = 0
    orbit_distance: float = math.nan
    orbit_eta: float = math.nan

    @property
    def decided(self) -> bool:
        return self.reason not in ("max-span", "failed")

    @property
    def early(self) -> bool:
        return self.reason in EARLY

    def to_dict(self) -> dict[str, object]:
        return {"class": self.kind, "reason": self.reason, "decided": self.decided,
                "decided_at": self.decided_at, "t_simulated": self.t_simulated,
                "pieces": self.pieces, "period": self.period,
                "orbit_distance": self.orbit_distance, "orbit_eta": self.orbit_eta}

    def describe(self) -> str:
        if not self.decided:
            return (f"undecided after {self.t_simulated:.6g} s ({self.reason}); the class is the "
                    f"last window's")
        what = f"{self.kind} ({self.reason}) at {self.decided_at:.6g} s"
        if self.reason == "orbit":
            what += (f"; distance {self.orbit_distance:.3g} from the orbit, {self.orbit_eta:.4g} s "
                     f"more to {DISTANCE_TARGET:g}")
        return what


@dataclass(frozen=True)
class _Verdict:
    """What a piece decided: reason, period, the section point the final window starts on (and
    the orbit, for ``orbit``), the period's time, distance and eta."""

    reason: str
    period: int = 0
    start: np.ndarray | None = None
    period_time: float = math.nan
    orbit: PeriodicOrbit | None = None
    distance: float = math.nan
    eta: float = math.nan


def distances(points: np.ndarray, orbit: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Scaled L-infinity distance of each section point (n, 4) from the nearest orbit point."""
    gap = np.abs(points[:, None, :] - orbit[None, :, :]) / scales
    return gap.max(axis=2).min(axis=1)


def approach(t: np.ndarray, d: np.ndarray, rate: float, floor: float = DISTANCE_FLOOR
             ) -> tuple[bool, float]:
    """(converging, slope): whether ln d falls over the piece at least at RATE_FRACTION x
    ``rate`` [1/s] (least squares in t), or is at the noise ``floor``."""
    if d[-1] <= floor:
        return True, math.nan
    slope = float(np.polyfit(t, np.log(np.maximum(d, 1e-300)), 1)[0])
    return slope <= -RATE_FRACTION * rate, slope


def eta(d: float, rate: float) -> float:
    """Predicted time [s] for a distance d to fall to DISTANCE_TARGET at ``rate`` [1/s]."""
    return max(0.0, math.log(d / DISTANCE_TARGET) / rate) if d > 0 else 0.0


@dataclass
class Memory:
    """What the pieces of one point learnt: the stable orbit found so far, and the gate (the
    best return distance) at which shooting was last tried. Shooting is tried again only when
    the gate has fallen below :data:`RETRY_FACTOR` of that: a failed Newton (an orbit that
    sticks, a torus) or an orbit already known is not recomputed every piece."""

    known: PeriodicOrbit | None = None
    shot_gate: float = math.inf
    points: np.ndarray | None = None      # the known orbit's section points (orbit_points)
    noise: float = 0.0                    # the return map's noise at it (map_noise)

    def learn(self, prob: Problem, orbit: PeriodicOrbit, noise: float) -> None:
        self.known, self.points, self.noise = orbit, orbit_points(prob, orbit), noise


#: Shooting is tried again when the gate is below this fraction of the last try's.
RETRY_FACTOR = 0.5


def judge(prob: Problem, piece: Result, memory: Memory | None = None) -> _Verdict | None:
    """What one piece decides (None: nothing yet); ``memory`` carries the point's stable orbit
    and last shooting try from piece to piece."""
    memory = Memory() if memory is None else memory
    c = piece.coefficients
    if piece.n_sections == 0:
        return _Verdict("stuck") if piece.stick_fraction >= 1.0 else None
    if (piece.x_max - piece.x_min <= STEADY_TOL * max(c.s_0, 1e-3)
            and piece.phidot_max - piece.phidot_min <= STEADY_TOL * c.omega_mr):
        return _Verdict("steady")
    sec = np.asarray(piece.sections, dtype=np.float64)
    if sec.shape[0] < MIN_PASSAGES:
        return None
    scales = section_scales(c.s_0, c.n_b, c.omega_mr)
    t, pts = sec[:, 0], sec[:, 1:]
    if memory.known is not None:
        verdict = _on_orbit(memory.known, memory.points, t, pts, scales, memory.noise)
        if verdict is not None:
            return verdict
    candidates = _candidate_periods(pts, piece, THRESHOLDS.p_max)
    gate = float(np.max(np.abs(pts[-1] - pts[-1 - candidates[0]]) / scales))
    if gate <= SHOOT_GATE and gate < RETRY_FACTOR * memory.shot_gate:
        memory.shot_gate = gate
        found = _stable_orbit(prob, pts[-1], candidates)
        if found is not None:
            memory.learn(prob, *found)
            verdict = _on_orbit(found[0], memory.points, t, pts, scales, memory.noise)
            if verdict is not None:
                return verdict
    return _repeat(t, pts, scales)


def _stable_orbit(prob: Problem, seed: np.ndarray, candidates: list[int]
                  ) -> tuple[PeriodicOrbit, float] | None:
    """The stable orbit shooting finds from ``seed`` with the first candidate period that
    converges, and the return map's noise at it (:func:`_converge`), or None."""
    for p in candidates:
        orbit, noise = _converge(prob, seed, int(p))
        if orbit.converged:
            least = minimal_period(prob, orbit, shoot=lambda pr, s, q: _converge(pr, s, q)[0])
            if not least.stable:
                return None
            if least.crossings != p or (noise == 0.0 and least.stick_slip):
                # measured once, for the orbit kept (through stick phases, where the map is
                # not smooth to rtol even when Newton converged)
                noise = map_noise(prob, np.asarray(least.section_point), least.crossings)
            return least, noise
    return None


def _converge(prob: Problem, seed: np.ndarray, p: int) -> tuple[PeriodicOrbit, float]:
    """Newton on P^p from ``seed``, and the return map's noise at the orbit where it decided
    the outcome (0 for an orbit that converged to the shooting tolerance: :func:`_stable_orbit`
    measures it for a stable one through stick phases). A Newton that stalled is the orbit
    here when the map's noise there, and its residual, are below :data:`ORBIT_NOISE`: the class
    needs the orbit to well inside DISTANCE_NEAR, not to rtol. Where the return map is not
    smooth to rtol -- across the printed transition's torque jump (g = -eta) and through stick
    phases, where the slip onset's timing carries the error -- Newton stalls at 30-50 rtol
    (bouncing orbits) or 1e3-1e4 rtol (stick-slip, measured: iterates of P^2 from the 20278 lbf,
    20 RPM orbit at 4000 m wander 1e-6-1e-5 at rtol 1e-9), and a class must not hinge on
    that."""
    orbit = _shoot(prob, seed, p)
    if orbit.converged:
        return orbit, 0.0
    return orbit_at_noise(prob, orbit, ORBIT_NOISE)


def orbit_at_noise(prob: Problem, orbit: PeriodicOrbit, limit: float
                   ) -> tuple[PeriodicOrbit, float]:
    """A Newton that did not converge, taken as the orbit to the return map's noise: when its
    last iterate's residual and the map's noise there (:func:`map_noise`) are both within
    ``limit`` (scaled), the orbit through that iterate (multipliers from DP^p there) and the
    noise; else the failure unchanged and the noise (inf where it was not measured)."""
    u, p = np.asarray(orbit.section_point, dtype=np.float64), orbit.crossings
    if not orbit.residual <= limit:
        return orbit, math.inf
    noise = map_noise(prob, u, p)
    if not noise <= limit:
        return orbit, noise
    rm = prob.evaluate(u, p)
    if not rm.ok:
        return orbit, math.inf
    return _orbit(rm, u, p, prob.scaled_norm(rm.point - u), orbit.iterations, prob.tolerance,
                  orbit.seed, orbit.wall_time, orbit.rhs_evals, prob), noise


def map_noise(prob: Problem, u: np.ndarray, p: int) -> float:
    """The return map's noise at a fixed point u: the largest scaled |P^p(v) - v| over
    :data:`NOISE_ITERATES` iterates v of the map from u (inf when a return fails). At a fixed
    point of the exact map the iterates stay at u up to the integration's error, which is what
    this measures."""
    v, worst = np.asarray(u, dtype=np.float64), 0.0
    for _ in range(NOISE_ITERATES):
        rm = prob.evaluate(v, p, jacobian=False)
        if not rm.ok:
            return math.inf
        worst = max(worst, prob.scaled_norm(rm.point - v))
        v = rm.point
    return worst


def _on_orbit(orbit: PeriodicOrbit, points: np.ndarray, t: np.ndarray, pts: np.ndarray,
              scales: np.ndarray, noise: float = 0.0) -> _Verdict | None:
    """The verdict ``orbit`` if the passages ``pts`` approach the orbit (its section points
    ``points``, known to the return map's ``noise``) as the module docstring says, else
    None."""
    d = distances(pts, points, scales)
    if d[-1] > DISTANCE_NEAR:
        return None
    rate = -math.log(orbit.max_multiplier) / orbit.period
    converging, _ = approach(t, d, rate, max(DISTANCE_FLOOR, NOISE_FLOOR * noise))
    if not converging:
        return None
    return _Verdict("orbit", orbit.crossings, np.asarray(orbit.section_point), orbit.period,
                    orbit, float(d[-1]), eta(float(d[-1]), rate))


def _repeat(t: np.ndarray, pts: np.ndarray, scales: np.ndarray) -> _Verdict | None:
    p = find_period(pts, REPEAT_TOL * scales, THRESHOLDS.p_max, REPEAT_PERIODS)
    if p is None:
        return None
    r = np.max(np.abs(pts[p:] - pts[:-p]) / scales, axis=1)[-REPEAT_PERIODS * p:]
    ratio = np.median(r[p:] / np.maximum(r[:-p], 1e-300)) if r.size > p else 1.0
    bound = float(r[-1] / (1.0 - min(float(ratio), 0.999)))
    if bound > DISTANCE_NEAR:
        return None
    return _Verdict("repeat", p, pts[-1].copy(), float(t[-1] - t[-1 - p]), None, bound, math.nan)


def run(model: str | Params, *, settings: Settings | None = None,
        initial_state=(0.0, 0.0, 0.0, 0.0), phi_mr0: float = 0.0,
        sample_dt: float | None = None, sample_from: float = 0.0, **changes: object) -> Result:
    """One point to the end of its question: :func:`drillsweep.simulate.simulate` with the fixed
    span, or, with ``settings.horizon == "decide"``, piece by piece until its class is decided
    (module docstring; ``sample_dt`` / ``sample_from`` sample a fixed run only). The Result's
    observables are over the last window (whole periods of the decided orbit for a periodic
    point), its counters over the whole run, and ``Result.decision`` says what was decided,
    when and why."""
    params, settings = resolve(model, settings, **changes)
    if settings.horizon != "decide":
        result = simulate(params, settings=settings, initial_state=initial_state, phi_mr0=phi_mr0,
                          sample_dt=sample_dt, sample_from=sample_from)
        return replace(result, scenario=model) if isinstance(model, str) else result
    result = _decide(params, settings.resolved(params), initial_state, phi_mr0)
    return replace(result, scenario=model) if isinstance(model, str) else result


def run_pieces(params: Params, plan, initial_state, phi_mr0: float) -> Iterator[Result]:
    """Consecutive runs, each started where the one before ended (:meth:`Result.handover`):
    ``plan`` gives (settings, tangent) per piece (:func:`drillsweep.simulate.simulate`); a
    failed piece is the last one yielded. The pieces of a decided run and of an escape member
    (:mod:`drillsweep.escape`)."""
    state, phi = initial_state, float(phi_mr0)
    for settings, tangent in plan:
        piece = simulate(params, settings=settings, initial_state=state, phi_mr0=phi,
                         tangent=tangent)
        yield piece
        if not piece.ok:
            return
        state, phi = piece.handover()


def _decide(params: Params, settings: Settings, initial_state, phi_mr0: float) -> Result:
    """The run in pieces of the decided horizon (:func:`run`)."""
    y0 = np.array(check_state(initial_state), dtype=np.float64)
    if not math.isfinite(phi_mr0):
        raise InputError(f"phi_mr0 must be finite, got {phi_mr0!r}")
    w = settings.t_end - settings.transient
    final_w = min(max(w, FINAL_WINDOW), settings.t_end)
    n = max(0, math.ceil((settings.t_end - final_w) / w - 1e-9))
    base = settings.replace(horizon="fixed", transient=0.0, shoot=False, classify=True)
    prob = Problem(params, base)
    c = prob.coefficients
    lobes = final_w * PASSAGE_MARGIN * c.n_b * c.omega_mr / (2.0 * math.pi)
    last = base.replace(t_end=final_w, max_sections=max(base.max_sections, math.ceil(lobes)))
    plan, end = [], 0.0
    for k in range(n):      # the pieces end where the final window starts
        plan.append((base.replace(t_end=settings.t_end - final_w - (n - 1 - k) * w - end), False))
        end += plan[-1][0].t_end
    plan.append((last, True))
    t, memory = 0.0, Memory()
    pieces: list[Result] = []
    for piece in run_pieces(params, plan, y0, phi_mr0):
        pieces.append(piece)
        t += piece.settings.t_end
        if not piece.ok:
            return stitch(settings, y0, phi_mr0, pieces, piece, t - piece.settings.t_end,
                          Decision("unclassified", "failed", math.nan, t, len(pieces)))
        verdict = judge(prob, piece, memory)
        if verdict is not None:
            return _decided(settings, params, base, y0, phi_mr0, pieces, verdict, t, w)
    final = stitch(settings, y0, phi_mr0, pieces, pieces[-1], t - final_w, None)
    att = final.attractor
    reason = att.kind if att.kind in ("chaotic", "quasi-periodic") else "max-span"
    # a window that repeats to classify's 1e-5 but converged onto no orbit is not decided
    # periodic: "regular" (not chaotic, not yet periodic), as its repeat changes with the numerics
    kind = "regular" if att.kind == "periodic" else att.kind
    decision = Decision(kind, reason, t if reason != "max-span" else math.nan, t, len(pieces))
    return _shot(replace(final, decision=decision))


def _decided(settings, params, base, y0, phi_mr0, pieces, v: _Verdict, t: float, w: float
             ) -> Result:
    """The decided run: the final window over whole periods from the verdict's section point
    (or the deciding piece itself for stuck / steady)."""
    start = t
    if v.start is not None:
        periods = max(1, math.ceil(w / v.period_time - 1e-9))
        x, x_dot, theta, phi_dot = (float(u) for u in v.start)
        window = simulate(params, settings=base.replace(t_end=periods * v.period_time),
                          initial_state=(x, x_dot, 0.0, phi_dot), phi_mr0=theta, tangent=False)
        pieces = [*pieces, window]
        t += window.t_reached
    else:
        window = pieces[-1]
        start = t - window.t_reached
    kind = {"stuck": "stuck", "steady": "steady"}.get(v.reason, "periodic")
    decision = Decision(kind, v.reason, t if v.start is None else start, t, len(pieces), v.period,
                        v.distance, v.eta)
    out = stitch(settings, y0, phi_mr0, pieces, window, t - window.t_reached, decision)
    if v.orbit is not None:
        lam = math.log(v.orbit.max_multiplier) / v.orbit.period
        out = replace(out, lyapunov=lam, periodic_orbit=v.orbit if settings.shoot else None)
    return _shot(out)


def stitch(settings: Settings, y0, phi_mr0, pieces: list[Result], window: Result,
            window_start: float, decision: Decision | None) -> Result:
    """One Result of a run made of pieces: the window's observables, the run's counters, the
    window's lobe passages in the run's time."""
    sec = np.asarray(window.sections, dtype=np.float64).copy()
    sec[:, 0] += window_start
    return replace(
        window, settings=settings, initial_state=tuple(float(v) for v in y0),
        phi_mr0=float(phi_mr0), t_reached=window_start + window.t_reached,
        window_start=window_start, sections=sec,
        steps=sum(r.steps for r in pieces), rejected_steps=sum(r.rejected_steps for r in pieces),
        rhs_evals=sum(r.rhs_evals for r in pieces),
        rosenbrock_steps=sum(r.rosenbrock_steps for r in pieces),
        switches=sum(r.switches for r in pieces),
        h_min=min(r.h_min for r in pieces), h_max=max(r.h_max for r in pieces),
        wall_time=sum(r.wall_time for r in pieces), decision=decision)


def _shot(result: Result) -> Result:
    """With ``settings.shoot``, the periodic orbit of a point not decided on one (as a fixed
    run gives it)."""
    if not result.settings.shoot or result.periodic_orbit is not None:
        return result
    from .periodic import shoot_from_result

    return replace(result, periodic_orbit=shoot_from_result(result))

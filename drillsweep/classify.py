"""What kind of motion a run is: period detection on lobe-passage sections, Lyapunov estimates.

The model is an autonomous flow in (x, x_dot, theta, phi_dot, psi) with theta = phi_mr - phi and
psi = n_b phi mod 2pi (MODEL-NOTES §6); psi = 0 crossed with phi_dot > 0 (the bit passing a lobe)
is a Poincaré section, and a section point is (x, x_dot, theta, phi_dot) there.

This module holds the rules that turn section points and exponents into a class, so that sweeps,
maps and basins share one definition. Today it has:

* :func:`find_period`: the smallest p for which the section points repeat after p crossings;
* :func:`lyapunov_two_trajectory`: the largest Lyapunov exponent of the forced four-state form
  (x, x_dot, phi, phi_dot), from a reference and a perturbed trajectory renormalised every ``dt``
  seconds (Benettin's two-trajectory method, after ChaosTools' ``lyapunov(ds, T; Ttr, d0, Δt)``).
  It needs no tangent-linear equations, so it is the independent cross-check of the kernel's
  tangent-linear estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .params import Params, derive
from .simulate import Settings, check_state, handover, resolve, simulate

SECTION_NAMES = ("x", "x_dot", "theta", "phi_dot")


def find_period(points: np.ndarray, tol: np.ndarray | float, p_max: int = 32,
                min_repeats: int = 2) -> int | None:
    """The smallest p <= p_max with |s[i + p] - s[i]| <= tol componentwise for every i.

    Args:
        points: section points in time order, shape (n, 4) (see :data:`SECTION_NAMES`), SI.
        tol: the absolute tolerance per component (shape (4,) or a scalar).
        p_max: the longest period looked for [crossings].
        min_repeats: how many full periods the points must span beyond the first (so that a
            repeat is seen at least this many times per point); p with n < (min_repeats + 1) p
            is not tested.

    Returns:
        p, or None when the points do not repeat (not periodic within tol, or too few points).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != len(SECTION_NAMES):
        raise InputError(f"section points must have shape (n, 4), got {pts.shape}")
    if not (isinstance(p_max, int) and p_max >= 1):
        raise InputError(f"p_max must be a positive integer, got {p_max!r}")
    tol_arr = np.broadcast_to(np.asarray(tol, dtype=np.float64), (len(SECTION_NAMES),))
    if not np.all(np.isfinite(tol_arr) & (tol_arr > 0)):
        raise InputError(f"period tolerance must be positive and finite, got {tol!r}")
    n = pts.shape[0]
    for p in range(1, p_max + 1):
        if n < (min_repeats + 1) * p:
            break
        if np.all(np.abs(pts[p:] - pts[:-p]) <= tol_arr):
            return p
    return None


@dataclass(frozen=True)
class LyapunovEstimate:
    """A largest-exponent estimate [1/s] over a window, with how it was made.

    ``stderr`` is the standard error from ``n_blocks`` equal blocks of the window (the spread of
    the block means over sqrt(n_blocks)); ``rates`` are the per-interval log growths over ``dt``.
    """

    value: float
    stderr: float
    window: tuple[float, float]
    dt: float
    d0: float
    scales: tuple[float, float, float, float]
    n_blocks: int
    rates: np.ndarray

    def to_dict(self) -> dict[str, object]:
        return {"value": self.value, "stderr": self.stderr, "window": list(self.window),
                "dt": self.dt, "d0": self.d0, "scales": list(self.scales),
                "n_blocks": self.n_blocks}


def default_scales(params: Params) -> tuple[float, float, float, float]:
    """The norm of a perturbation, per state component (x, x_dot, phi, phi_dot): the surface
    elevation s_0 [m], the lobe velocity s_0 n_b omega_mr [m/s], 1 rad, omega_mr [rad/s]."""
    c = derive(params)
    return (c.s_0, c.s_0 * c.n_b * c.omega_mr, 1.0, c.omega_mr)


def lyapunov_two_trajectory(model: str | Params, settings: Settings | None = None, *,
                            initial_state=(0.0, 0.0, 0.0, 0.0), dt: float = 0.5,
                            d0: float = 1e-8, n_blocks: int = 10,
                            scales: tuple[float, float, float, float] | None = None,
                            **changes: object) -> LyapunovEstimate:
    """The largest Lyapunov exponent over the analysis window [transient, t_end] from two
    trajectories (Benettin), in 1/s.

    The reference runs from ``initial_state`` to ``transient``; then a copy displaced by ``d0``
    (in the norm of ``scales``, along all components equally) runs beside it. Every ``dt``
    seconds the log of the distance growth is recorded and the copy is pulled back to distance
    d0 along the current separation. Both runs share the rotary-table angle, so the estimate is
    the exponent of the forced four-state form (MODEL-NOTES §6).
    """
    params, settings = resolve(model, settings, **changes)
    y = np.array(check_state(initial_state), dtype=np.float64)
    for name, v in (("dt", dt), ("d0", d0)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number, got {v!r}")
    window = settings.t_end - settings.transient
    n = int(math.floor(window / dt + 1e-9))
    if not (isinstance(n_blocks, int) and n_blocks >= 2) or n < n_blocks:
        raise InputError(f"the window of {window:g} s holds {n} intervals of dt={dt:g} s; "
                         f"need at least n_blocks={n_blocks!r} (>= 2)")
    sc = np.asarray(scales if scales is not None else default_scales(params), dtype=np.float64)
    phi_mr = 0.0
    if settings.transient > 0.0:
        r = simulate(params, settings=settings.replace(t_end=settings.transient, transient=0.0),
                     initial_state=y)
        _check_ok(r)
        y, phi_mr = handover(r.final_state, r.phi_mr_end)
    step = settings.replace(t_end=float(dt), transient=0.0)
    u = sc / np.linalg.norm(np.ones(4))           # unit (scaled) displacement, equal components
    z = y + d0 * u
    rates = np.empty(n)
    for k in range(n):
        a = simulate(params, settings=step, initial_state=y, phi_mr0=phi_mr)
        b = simulate(params, settings=step, initial_state=z, phi_mr0=phi_mr)
        _check_ok(a)
        _check_ok(b)
        sep = (b.final_state - a.final_state) / sc
        dist = float(np.linalg.norm(sep))
        if not (math.isfinite(dist) and dist > 0.0):
            raise InputError(f"the two trajectories coincide or diverged at interval {k} "
                             f"(distance {dist!r}); change d0")
        rates[k] = math.log(dist / d0) / dt
        # shift both by the reference's whole turns (handover), so |phi| stays small
        y, phi_mr = handover(a.final_state, a.phi_mr_end)
        z = y + d0 * sep / dist * sc
    blocks = np.array([b.mean() for b in np.array_split(rates, n_blocks)])
    return LyapunovEstimate(value=float(rates.mean()),
                            stderr=float(blocks.std(ddof=1) / math.sqrt(n_blocks)),
                            window=(settings.transient, settings.transient + n * dt), dt=float(dt),
                            d0=float(d0), scales=tuple(float(v) for v in sc), n_blocks=n_blocks,
                            rates=rates)


def _check_ok(r) -> None:
    if not r.ok:
        raise InputError(f"integration failed at t = {r.t_reached:.6g} s: {r.status.message}")

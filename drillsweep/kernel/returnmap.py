"""The return map and monodromy on the lobe-passage section (used by :mod:`drillsweep.periodic`).

The model is autonomous in (x, x_dot, theta, phi_dot, psi) (MODEL-NOTES §6), so a section point
u = (x, x_dot, theta, phi_dot) at phi = 0 is integrated in the forced form from t = 0 with
y = (x, x_dot, 0, phi_dot) and phi_mr0 = theta. Its 4x4 fundamental matrix Phi(t) = dy(t)/dy(0)
gives three columns of dy(T)/du; the fourth, d/dtheta = d/dphi_mr0, is a shift of the start time
(the right-hand side depends on t only through phi_mr0 + omega t): (f(T) - Phi(T) f(0)) / omega.
The crossing time moves by dT = -dphi(T) / phi_dot(T) (the section normal n = e_phi, n.f =
phi_dot), and theta at the crossing, theta + omega T - target, by omega dT.
return_map's arguments: u, u_out float64[4]; jac_out float64[4, 4] (DP, with want_jac);
obs float64[N_OBS], the observers over [0, T] (window from t = 0). t_max bounds the time.

Here: the pieces of the section. The map itself is the one loop, :func:`drillsweep.kernel.loop.
drive` (its entry points :func:`~drillsweep.kernel.loop.return_map` and ``return_map_rkf45``): the
steps of integrate, with no end time and t_max as a stopping rule; the step that reaches the
requested passage (:func:`lobe_passage`) is replaced by one of the method itself that lands on it
(:func:`step_to_level`), and DP is assembled by :func:`section_jacobian`.
"""

from __future__ import annotations

import math

from ._cache import njit
from .control import UNIT_ROUNDOFF
from .dense import hermite
from .layout import P_ETA, P_N_B, P_S_0
from .model import rhs
from .observers import _hermite_root
from .step import attempt

RETURN_NEWTON = 8    # Newton iterations on the length of the step that lands on the section
#: The step that lands on the printed torque jump (g = -eta) stops this far past it [s_0 units],
#: on the side the gap moves to: the return map then steps onto the jump instead of over it,
#: and is as smooth there as the integration (docs/MODEL.md, "Bouncing orbits").
BAND_OVERSHOOT = 1e-9

# the return map's control and results in the loop (float64[N_RMAP], loop.drive's ``rmap``)
R_CROSSINGS = 0      # in: the upward lobe passage to stop on (1, 2, ...)
R_T_MAX = 1          # in: STATUS_NO_RETURN once t passes this before that passage [s]
R_WANT_JAC = 2       # in: 1 to carry the fundamental matrix
R_LANDED = 3         # out: 1 if it landed on the passage
R_TARGET = 4         # out: the lobe angle n * 2 pi / n_b landed on [rad]
R_F0 = 5             # out: 5..8, the slope f at t = 0
R_F_END = 9          # out: 9..12, the slope at the landing
R_PHASE = 13         # in: the lobe phase landed on [rad of phi]: phi = n * 2 pi / n_b + this
N_RMAP = 14


@njit(cache=True, error_model="numpy")
def _step_length(rosenbrock, stiff, t, s0, d0, hc, band, target, j10, j11, j12, j13, j30, j32,
                 j33, ft3, p, lu, piv, w):
    """Newton on the length hc of a step from (t, s0) whose end lies on a level: phi = target,
    or (``band``) g + eta = target, with the slope of that level at the step's end (phi_dot, or
    x_dot - s_0 n_b cos(n_b phi) phi_dot). Returns (hc, rhs calls, ok); not ok when an attempt
    fails, the slope is not usable (phi_dot <= 0, or a zero slope of g) or the band's hc <= 0."""
    s_0, n_b, eta = p[P_S_0], p[P_N_B], p[P_ETA]
    calls = 0
    for _ in range(RETURN_NEWTON):
        ok, n0, n1, n2, n3, _, _, _, _, c = attempt(
            rosenbrock, stiff, t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], hc,
            j10, j11, j12, j13, j30, j32, j33, ft3, p, lu, piv, w)
        if not ok:
            return hc, calls, False
        calls += c
        if band:
            slope = n1 - s_0 * n_b * math.cos(n_b * n2) * n3
            if slope == 0.0:
                return hc, calls, False
            dh = (n0 - s_0 * math.sin(n_b * n2) + eta - target) / slope
        else:
            if not n3 > 0.0:
                return hc, calls, False
            dh = (n2 - target) / n3
        hc -= dh
        if band and not hc > 0.0:
            return hc, calls, False
        if abs(dh) <= 4.0 * UNIT_ROUNDOFF * max(t + hc, 1.0):
            break
    return hc, calls, True


@njit(cache=True, error_model="numpy")
def step_to_level(rosenbrock, stiff, t, s0, d0, hc, target, j10, j11, j12, j13, j30, j32, j33,
                  ft3, p, lu, piv, w, s1, d1):
    """Step from (t, s0) exactly onto phi = target with the current stepper (the Jacobian j..
    at (t, s0) while ``stiff``): Newton on the step length hc (:func:`_step_length`), the
    landing state and slope into s1, d1. Returns (hc, rhs calls, ok)."""
    hc, calls, ok = _step_length(rosenbrock, stiff, t, s0, d0, hc, False, target, j10, j11, j12,
                                 j13, j30, j32, j33, ft3, p, lu, piv, w)
    if not ok:
        return hc, calls, False
    ok, c = _landing(rosenbrock, stiff, t, s0, d0, hc, j10, j11, j12, j13, j30, j32, j33, ft3, p,
                     lu, piv, w, s1)
    d1[0], d1[1], d1[2], d1[3] = rhs(t + hc, s1[0], s1[1], s1[2], s1[3], p)
    return hc, calls + c + 1, ok


@njit(cache=True, error_model="numpy")
def _landing(rosenbrock, stiff, t, s0, d0, hc, j10, j11, j12, j13, j30, j32, j33, ft3, p, lu,
             piv, w, s1):
    """The step of length hc from (t, s0) with the current stepper (the landing of
    :func:`step_to_level` and :func:`step_to_band`), its end state into s1. Returns (ok, rhs
    calls; 0 when the step failed)."""
    ok, n0, n1, n2, n3, _, _, _, _, c = attempt(
        rosenbrock, stiff, t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], hc,
        j10, j11, j12, j13, j30, j32, j33, ft3, p, lu, piv, w)
    s1[0], s1[1], s1[2], s1[3] = n0, n1, n2, n3
    return ok, (c if ok else 0)


@njit(cache=True, error_model="numpy")
def step_to_band(rosenbrock, stiff, t, s0, d0, hc, j10, j11, j12, j13, j30, j32, j33, ft3, p, lu,
                 piv, w, s1, d1):
    """Step from (t, s0) onto the printed torque jump, BAND_OVERSHOOT past g = -eta on the side
    the gap moves to (so the next step's first slope is the new side's): Newton on the step
    length hc (:func:`_step_length`). The landing state and slope into s1, d1; returns (hc, rhs
    calls, ok), not ok also when the step does not end across the jump."""
    s_0, n_b, eta = p[P_S_0], p[P_N_B], p[P_ETA]
    g0 = s0[0] - s_0 * math.sin(n_b * s0[2]) + eta
    target = -BAND_OVERSHOOT * s_0 if g0 > 0.0 else BAND_OVERSHOOT * s_0
    hc, calls, ok = _step_length(rosenbrock, stiff, t, s0, d0, hc, True, target, j10, j11, j12,
                                 j13, j30, j32, j33, ft3, p, lu, piv, w)
    if not ok:
        return hc, calls, False
    ok, c = _landing(rosenbrock, stiff, t, s0, d0, hc, j10, j11, j12, j13, j30, j32, j33, ft3, p,
                     lu, piv, w, s1)
    if not ok:
        return hc, calls, False
    if (s1[0] - s_0 * math.sin(n_b * s1[2]) + eta > 0.0) == (g0 > 0.0):   # not across: no landing
        return hc, calls + c, False
    d1[0], d1[1], d1[2], d1[3] = rhs(t + hc, s1[0], s1[1], s1[2], s1[3], p)
    return hc, calls + c + 1, True


@njit(cache=True, error_model="numpy")
def lobe_passage(s0, d0, s1, d1, h, lobe, found, crossings, phase):
    """(found, theta, target) after the upward passages (phi_dot > 0) of phi = m lobe + phase
    inside the step (phase 0: the lobe passages, as :func:`.observers.section` counts them);
    theta in [0, 1] of the crossings-th one, or -1 if not reached."""
    m0 = math.floor((s0[2] - phase) / lobe)
    m1 = math.floor((s1[2] - phase) / lobe)
    for m in range(int(m0) + 1, int(m1) + 1):
        target = m * lobe + phase
        th = _hermite_root(0.0, 1.0, s0[2] - target, target, h, s0[2], d0[2], s1[2], d1[2])
        if hermite(th, h, s0[3], d0[3], s1[3], d1[3]) <= 0.0:
            continue
        found += 1
        if found == crossings:
            return found, th, target
    return found, -1.0, 0.0


@njit(cache=True, error_model="numpy")
def section_jacobian(fund, f0, f1, omega, out):
    """DP = (I - f n^T / (n.f)) dy(T)/du in u = (x, x_dot, theta, phi_dot), from Phi(T) = fund
    and f0 = f(0), f1 = f(T) (see the module docstring)."""
    for j in range(4):
        if j == 2:     # d/dtheta: a start-time shift, (f(T) - Phi f(0)) / omega
            c0 = (f1[0] - (fund[0, 0] * f0[0] + fund[0, 1] * f0[1] + fund[0, 2] * f0[2]
                           + fund[0, 3] * f0[3])) / omega
            c1 = (f1[1] - (fund[1, 0] * f0[0] + fund[1, 1] * f0[1] + fund[1, 2] * f0[2]
                           + fund[1, 3] * f0[3])) / omega
            c2 = (f1[2] - (fund[2, 0] * f0[0] + fund[2, 1] * f0[1] + fund[2, 2] * f0[2]
                           + fund[2, 3] * f0[3])) / omega
            c3 = (f1[3] - (fund[3, 0] * f0[0] + fund[3, 1] * f0[1] + fund[3, 2] * f0[2]
                           + fund[3, 3] * f0[3])) / omega
        else:          # x, x_dot, phi_dot: columns 0, 1, 3 of Phi
            c0, c1, c2, c3 = fund[0, j], fund[1, j], fund[2, j], fund[3, j]
        dt = -c2 / f1[2]                       # the crossing-time change
        out[0, j] = c0 + f1[0] * dt
        out[1, j] = c1 + f1[1] * dt
        out[2, j] = (1.0 if j == 2 else 0.0) + omega * dt
        out[3, j] = c3 + f1[3] * dt

"""The tangent-linear flow along the dense output: the largest Lyapunov exponent (Benettin, with a
4th-order Magnus step and a 4x4 matrix exponential, :func:`expm4`) and the fundamental matrix of a
step for the return map's monodromy (:func:`fundamental_step`). Compiled only into the entry points
that ask for it (``--classify``, ``--shoot``).

**Saltation.** With the printed transition (Eq 15) the bit torque jumps by k_c (2/3 r_h) eta f
where the gap crosses g = -eta: the vector field is discontinuous across the surface
h(y) = x - s_0 sin(n_b phi) + eta = 0, and a perturbation that crosses it earlier or later
picks up the jump. Both carry it across with the saltation matrix
S = I + (f+ - f-) n^T / (n^T f-), n = grad h = (1, 0, -s_0 n_b cos(n_b phi), 0), at the crossing
located on the step's dense output (:func:`band_crossing`), the Magnus step split there. Only the
phi_ddot component of f jumps, so S changes the fourth row only. With the continuous transition
the field is continuous there (only its Jacobian kinks) and S = I.
"""

from __future__ import annotations

import math

from ._cache import njit
from .layout import (
    O_LYAP_SUM,
    P_CONTINUOUS,
    P_ETA,
    P_EPS,
    P_FRIC_ARM,
    P_INV_I_T,
    P_INV_M_A,
    P_K_A,
    P_K_C,
    P_K_T,
    P_MU_D,
    P_MU_E,
    P_N_B,
    P_S_0,
    P_TAU,
)
from .model import _fill_jacobian, friction
from .dense import hermite

# --- tangent-linear observer: the largest Lyapunov exponent (Benettin) -------------------------
SQRT3_6 = math.sqrt(3.0) / 6.0     # Gauss-Legendre nodes 1/2 -+ sqrt(3)/6
SQRT3_12 = math.sqrt(3.0) / 12.0   # the commutator weight of the 4th-order Magnus expansion
EXPM_NORM = 0.5                    # Taylor series on Omega / 2^s with ||Omega / 2^s||_1 <= this
EXPM_ORDER = 10                    # its degree: remainder below 0.5^11 / 11! ~ 1e-11


@njit(cache=True, error_model="numpy")
def tangent_scales(p, out):
    """The norm of a perturbation (x, x_dot, phi, phi_dot) [m, m/s, rad, rad/s]: divided by
    s_0, s_0 omega_a, 1 rad and omega_t, with the natural frequencies in contact
    omega_a = sqrt((k_a + k_c) / m_a) and omega_t = sqrt(k_t / I_t). Each oscillator's norm then
    stays nearly constant over a cycle (an energy norm), so the exponent converges as the
    damping, not as the oscillation divided by the window."""
    out[0] = p[P_S_0]
    out[1] = p[P_S_0] * math.sqrt((p[P_K_A] + p[P_K_C]) * p[P_INV_M_A])
    out[2] = 1.0
    out[3] = math.sqrt(p[P_K_T] * p[P_INV_I_T])


@njit(cache=True, error_model="numpy")
def _jacobian_at(theta, tau, h, s0, d0, s1, d1, p, out):
    """df/dy (4x4 into out) at the state the Hermite interpolants give at theta, time tau."""
    _fill_jacobian(tau, hermite(theta, h, s0[0], d0[0], s1[0], d1[0]),
                   hermite(theta, h, s0[1], d0[1], s1[1], d1[1]),
                   hermite(theta, h, s0[2], d0[2], s1[2], d1[2]),
                   hermite(theta, h, s0[3], d0[3], s1[3], d1[3]), p, out)


@njit(cache=True, error_model="numpy")
def _matmul(a, b, out):
    for i in range(4):
        for j in range(4):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j] + a[i, 3] * b[3, j]


@njit(cache=True, error_model="numpy")
def expm4(a, out, w1, w2):
    """exp(a) of a 4x4 matrix into out: scaling by 2^s until ||a / 2^s||_1 <= EXPM_NORM, a Taylor
    series of degree EXPM_ORDER (Horner), then s squarings. w1, w2: 4x4 scratch. a is kept."""
    norm = 0.0
    for j in range(4):
        col = abs(a[0, j]) + abs(a[1, j]) + abs(a[2, j]) + abs(a[3, j])
        norm = max(norm, col)
    s = 0
    if norm > EXPM_NORM:
        s = int(math.ceil(math.log2(norm / EXPM_NORM)))
    scale = 0.5 ** s
    # Horner: out = I + A (I + A/2 (I + A/3 (... (I + A/n))))
    for i in range(4):
        for j in range(4):
            out[i, j] = 1.0 if i == j else 0.0
    for k in range(EXPM_ORDER, 0, -1):
        for i in range(4):
            for j in range(4):
                w1[i, j] = a[i, j] * (scale / k)
        _matmul(w1, out, w2)
        for i in range(4):
            for j in range(4):
                out[i, j] = w2[i, j] + (1.0 if i == j else 0.0)
    for _ in range(s):
        _matmul(out, out, w2)
        for i in range(4):
            for j in range(4):
                out[i, j] = w2[i, j]


#: fundamental_step looks for the next band edge this far (in theta) past the last one.
BAND_SKIP = 1e-9


@njit(cache=True, error_model="numpy")
def _edge_gap(theta, h, s0, d0, s1, d1, p, level):
    """g - level on the dense output at theta."""
    x = hermite(theta, h, s0[0], d0[0], s1[0], d1[0])
    phi = hermite(theta, h, s0[2], d0[2], s1[2], d1[2])
    return x - p[P_S_0] * math.sin(p[P_N_B] * phi) - level


@njit(cache=True, error_model="numpy")
def edge_crossing(lo, h, s0, d0, s1, d1, p, level):
    """theta in (lo, 1) where the step's dense output crosses g = level (an edge of the contact
    band, where the field's Jacobian kinks), by bisection to round-off; -1: none."""
    a = _edge_gap(lo, h, s0, d0, s1, d1, p, level)
    b = _edge_gap(1.0, h, s0, d0, s1, d1, p, level)
    if (a > 0.0) == (b > 0.0) or a == 0.0:
        return -1.0
    u, v = lo, 1.0
    for _ in range(60):
        m = 0.5 * (u + v)
        if (_edge_gap(m, h, s0, d0, s1, d1, p, level) > 0.0) == (a > 0.0):
            u = m
        else:
            v = m
    return 0.5 * (u + v)


@njit(cache=True, error_model="numpy")
def band_crossing(lo, h, s0, d0, s1, d1, p):
    """theta in (lo, 1) where the step's dense output crosses the printed torque jump, g = -eta
    (:func:`edge_crossing`; -1: none, one crossing per step assumed — the step cap keeps steps
    far shorter than a bounce; or the continuous transition, whose field does not jump)."""
    if p[P_CONTINUOUS] != 0.0:
        return -1.0
    return edge_crossing(lo, h, s0, d0, s1, d1, p, -p[P_ETA])


@njit(cache=True, error_model="numpy")
def saltation(theta, h, s0, d0, s1, d1, p):
    """(c, n0, n2) of the saltation matrix at the crossing theta: S = I + e_4 (c n0, 0, c n2, 0),
    i.e. a perturbation's phi_dot gains c (n0 dx + n2 dphi); c = (f+ - f-)_4 / (n^T f-)."""
    x_dot = hermite(theta, h, s0[1], d0[1], s1[1], d1[1])
    phi = hermite(theta, h, s0[2], d0[2], s1[2], d1[2])
    phi_dot = hermite(theta, h, s0[3], d0[3], s1[3], d1[3])
    n2 = -p[P_S_0] * p[P_N_B] * math.cos(p[P_N_B] * phi)
    g_dot = x_dot + n2 * phi_dot                   # n^T f (the same on both sides)
    if g_dot == 0.0:
        return 0.0, 1.0, n2
    jump = p[P_K_C] * p[P_FRIC_ARM] * p[P_ETA] * friction(phi_dot, p[P_MU_E], p[P_MU_D],
                                                           p[P_TAU], p[P_EPS])
    # entering the band (g_dot > 0) the torque rises by ``jump``: phi_ddot falls by jump / I_t
    d4 = -jump * p[P_INV_I_T] if g_dot > 0.0 else jump * p[P_INV_I_T]
    return d4 / g_dot, 1.0, n2


@njit(cache=True, error_model="numpy")
def _magnus(ua, ub, ta, dt, h, s0, d0, s1, d1, p, work):
    """exp(Omega) over theta in [ua, ub] of the step, i.e. the times [ta, ta + dt], into work[3]
    (the Magnus step of :func:`tangent`); work[0..2], work[4..5] are scratch. (Times and
    thetas are passed both so that a step without a crossing computes exactly what it did
    before the saltation was added, bit for bit.)"""
    a1, a2, om, ex, w1, w2 = work[0], work[1], work[2], work[3], work[4], work[5]
    _jacobian_at(ua + (ub - ua) * (0.5 - SQRT3_6), ta + (0.5 - SQRT3_6) * dt, h, s0, d0, s1, d1,
                 p, a1)
    _jacobian_at(ua + (ub - ua) * (0.5 + SQRT3_6), ta + (0.5 + SQRT3_6) * dt, h, s0, d0, s1, d1,
                 p, a2)
    _matmul(a2, a1, w1)
    _matmul(a1, a2, w2)
    for i in range(4):
        for j in range(4):
            om[i, j] = 0.5 * dt * (a1[i, j] + a2[i, j]) + SQRT3_12 * dt * dt * (w1[i, j] - w2[i, j])
    expm4(om, ex, w1, w2)


@njit(cache=True, error_model="numpy")
def _apply(ex, v):
    n0 = ex[0, 0] * v[0] + ex[0, 1] * v[1] + ex[0, 2] * v[2] + ex[0, 3] * v[3]
    n1 = ex[1, 0] * v[0] + ex[1, 1] * v[1] + ex[1, 2] * v[2] + ex[1, 3] * v[3]
    n2 = ex[2, 0] * v[0] + ex[2, 1] * v[1] + ex[2, 2] * v[2] + ex[2, 3] * v[3]
    n3 = ex[3, 0] * v[0] + ex[3, 1] * v[1] + ex[3, 2] * v[2] + ex[3, 3] * v[3]
    v[0], v[1], v[2], v[3] = n0, n1, n2, n3


@njit(cache=True, error_model="numpy")
def tangent(t0, h, s0, d0, s1, d1, p, t_transient, t_end, delta, blocks, work, obs):
    """Carry the tangent vector ``delta`` over the window part of the step [t0, t0 + h].

    The tangent-linear equation delta' = J(t, y(t)) delta is advanced by the 4th-order Magnus
    integrator with two Gauss points, delta <- exp(Omega) delta, Omega = dt/2 (A1 + A2) +
    sqrt(3)/12 dt^2 [A2, A1], on the Jacobians at the Hermite interpolant's states: stable
    whatever the stiffness (the matrix exponential), and independent of the stepper. Then delta is
    renormalised (norm of :func:`tangent_scales`) and the log of its growth is added to obs and to
    the block of the window it falls in (``blocks``: equal parts of [t_transient, t_end]).
    ``work``: float64[7, 4, 4] scratch; work[6, 0] holds the scales.
    """
    t1 = t0 + h
    if t1 <= t_transient:
        return
    ta = max(t0, t_transient)
    dt = t1 - ta
    if dt <= 0.0:
        return
    sc = work[6, 0]
    ua = (ta - t0) / h
    uc = band_crossing(ua, h, s0, d0, s1, d1, p)
    if uc < 0.0:
        _magnus(ua, 1.0, ta, dt, h, s0, d0, s1, d1, p, work)
        _apply(work[3], delta)
    else:                      # split at the torque jump, the saltation matrix between
        tc = t0 + uc * h
        _magnus(ua, uc, ta, tc - ta, h, s0, d0, s1, d1, p, work)
        _apply(work[3], delta)
        c, n0, n2 = saltation(uc, h, s0, d0, s1, d1, p)
        delta[3] += c * (n0 * delta[0] + n2 * delta[2])
        _magnus(uc, 1.0, tc, t1 - tc, h, s0, d0, s1, d1, p, work)
        _apply(work[3], delta)
    norm = math.sqrt((delta[0] / sc[0]) ** 2 + (delta[1] / sc[1]) ** 2
                     + (delta[2] / sc[2]) ** 2 + (delta[3] / sc[3]) ** 2)
    growth = math.log(norm)
    delta[0], delta[1], delta[2], delta[3] = (delta[0] / norm, delta[1] / norm,
                                              delta[2] / norm, delta[3] / norm)
    obs[O_LYAP_SUM] += growth
    nb = blocks.shape[0]
    k = int((0.5 * (ta + t1) - t_transient) / (t_end - t_transient) * nb)
    blocks[min(max(k, 0), nb - 1)] += growth


@njit(cache=True, error_model="numpy")
def fundamental_step(t0, h, s0, d0, s1, d1, p, fund, work):
    """fund <- exp(Omega) fund over the accepted step [t0, t0 + h]: the 4th-order Magnus step of
    :func:`tangent` on the whole 4x4 fundamental matrix, without renormalisation, with the
    saltation matrix where the step crosses the printed torque jump (module docstring), and the
    Magnus step split wherever the step crosses an edge of the contact band (g = -eta, +eta),
    where the field's Jacobian kinks (k_c switches on or off): the 4th-order step assumes a smooth
    one. ``work``: float64[7, 4, 4] scratch."""
    prod = work[6]
    u = 0.0
    while True:                # Magnus steps between the band's edges, the saltation at the jump
        lo = u + BAND_SKIP if u > 0.0 else 0.0
        low = edge_crossing(lo, h, s0, d0, s1, d1, p, -p[P_ETA])
        high = edge_crossing(lo, h, s0, d0, s1, d1, p, p[P_ETA])
        nxt = low if high < 0.0 or 0.0 <= low < high else high
        end = 1.0 if nxt < 0.0 else nxt
        _magnus(u, end, t0 + u * h, (end - u) * h, h, s0, d0, s1, d1, p, work)
        _matmul(work[3], fund, prod)
        for i in range(4):
            for j in range(4):
                fund[i, j] = prod[i, j]
        if nxt < 0.0:
            break
        if nxt == low and p[P_CONTINUOUS] == 0.0:     # the printed torque jump
            c, n0, n2 = saltation(low, h, s0, d0, s1, d1, p)
            for j in range(4):
                fund[3, j] += c * (n0 * fund[0, j] + n2 * fund[2, j])
        u = nxt

"""The hot core: every numba-jitted function of drillsweep lives in this one module.

numba's on-disk cache does not notice edits to jitted functions defined in *other* files, so the
right-hand side, the stepper and the driving loop are kept together here. Nothing in this module
raises, allocates inside the loop or reads mutable globals: parameters arrive as a float64 vector
indexed by the ``P_*`` constants, results leave through caller-allocated arrays, and failure is an
integer status (``STATUS_*``) that :mod:`drillsweep.simulate` maps to a message.

Structure (so that a second stepper can reuse everything but the step):

* :func:`friction`, :func:`rhs` — the smoothed model, Eqs. 12-15 (friction sign per MODEL-NOTES §2).
* :func:`rkf45_attempt` — one Runge-Kutta-Fehlberg 4(5) step attempt, unrolled over named
  coefficients; returns the 5th-order solution (local extrapolation) and the embedded error.
* :func:`observe` — the streaming observers over the analysis window (extrema with cubic-Hermite
  refinement, peaks, stick and contact-loss time, the two flags).
* :func:`integrate` — the driving loop: step-size control, status codes, observers, sampling.

How it is compiled (measured in ``benchmarks/bench_kernel.py``: together these took the loop from
1.65x the time per step of the same loop in C, ``benchmarks/rkf45_ref.c``, to 1.0x over 1500 s
with the first 1400 s discarded, and 1.13x when every step is in the window):

* ``error_model="numpy"``: a float division by zero gives inf/NaN (IEEE) instead of raising
  ZeroDivisionError, so no function here can raise, as promised above, and the divisions carry no
  hidden branches. No division by zero is reachable with valid input; a NaN from one would be caught
  by the loop's finiteness checks. This is not fastmath: rounding and inf/NaN behaviour stay IEEE.
* ``inline="always"`` on the step chain (friction, contact, rhs, rkf45_attempt, error_norm):
  numba inlines them into the loop. Called, each passed ``p`` with reference counting (atomic
  operations) and a call per stage; LLVM alone did not inline them.
* Arrays passed to a non-inlined jitted function cost an atomic incref and decref per call
  unless numba can prune the pair, which it does only when the array's last use is in the
  function's first block. So :func:`observe` and :func:`_sample` read their inputs into scalars
  first, and :func:`integrate` calls :func:`observe` only for steps that reach the window.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --- parameter vector layout (float64[N_PARAMS]) ------------------------------------------------
P_INV_M_A = 0    # 1 / m_a, inverse axial mass [1/kg] (Eq 16); reciprocals: division is slow
P_C_A = 1        # axial damping c_a [N·s/m]
P_K_A = 2        # string axial stiffness k_a [N/m] (Eq 19)
P_K_C = 3        # formation stiffness k_c [N/m]
P_F_0 = 4        # constant axial load F_0 = F_b (1 + k_a/k_c) [N] (Eqs 4-5)
P_INV_I_T = 5    # 1 / I_t, inverse torsional inertia [1/(kg·m²)] (Eq 20)
P_C_T = 6        # torsional damping c_t [N·m·s/rad] (Eq 22)
P_K_T = 7        # torsional stiffness k_t [N·m/rad] (Eq 21)
P_OMEGA = 8      # rotary-table speed omega_mr [rad/s]
P_PHI_MR0 = 9    # rotary-table angle at t = 0 [rad]: phi_mr(t) = phi_mr0 + omega_mr t
P_FRIC_ARM = 10  # (2/3) r_h, the friction arm of Eq 9 [m]
P_CUT = 11       # zeta sqrt(r_h delta_c), the cutting arm of Eq 9 [m]
P_S_0 = 12       # surface elevation s_0 [m]
P_N_B = 13       # lobes n_b [1]
P_MU_E = 14      # static friction coefficient
P_MU_D = 15      # dynamic friction coefficient
P_TAU = 16       # friction decay constant tau [s/rad] (Eq 12)
P_EPS = 17       # friction sharpness epsilon [s/rad] (Eq 12)
P_ETA = 18       # half-width of the contact transition band eta [m] (Eqs 13-15)
P_CONTINUOUS = 19  # 0: Eq 15 as printed; 1: continuous transition torque (MODEL-NOTES §3)
N_PARAMS = 20

# --- status codes returned by integrate() -------------------------------------------------------
STATUS_OK = 0
STATUS_MAX_STEPS = 1        # the step budget ran out before t_end
STATUS_STEP_TOO_SMALL = 2   # the controller asked for a step below round-off of t
STATUS_NONFINITE = 3        # the state or its derivative became inf/NaN

# --- methods ------------------------------------------------------------------------------------
METHOD_RKF45 = 0

# --- observer vector layout (float64[N_OBS]) ----------------------------------------------------
O_X_MAX = 0          # max x over the window [m] (local maxima refined)
O_X_MIN = 1          # min x [m]
O_XD_MAX = 2         # max x_dot [m/s]
O_XD_MIN = 3         # min x_dot [m/s]
O_PD_MAX = 4         # max phi_dot [rad/s]
O_PD_MIN = 5         # min phi_dot [rad/s]
O_TW_MAX = 6         # max twist phi_mr - phi [rad]
O_TW_MIN = 7         # min twist [rad]
O_TW_INT = 8         # integral of twist over the window [rad·s]
O_STICK_TIME = 9     # time with |phi_dot| < stick threshold [s]
O_LOSS_TIME = 10     # time with g < -eta (no contact) [s]
O_STICK_FLAG = 11    # 1 if |phi_dot| < threshold at some accepted step of the window
O_BOUNCE_FLAG = 12   # 1 if g < -eta at some accepted step of the window
O_N_ACCEPTED = 13    # accepted steps (whole span)
O_N_REJECTED = 14    # rejected step attempts (whole span)
O_N_PEAKS_X = 15     # local maxima of x found in the window (all, not only the stored ones)
O_N_PEAKS_PD = 16    # local maxima of phi_dot found in the window
O_X_PEAK_MAX = 17    # highest local maximum of x [m] (-inf if none)
O_PD_PEAK_MAX = 18   # highest local maximum of phi_dot [rad/s] (-inf if none)
O_WINDOW = 19        # observed duration [s]
O_T_FINAL = 20       # time reached [s]
O_H_MIN = 21         # smallest accepted step [s]
O_H_MAX = 22         # largest accepted step [s]
O_N_RHS = 23         # right-hand-side evaluations
O_N_SECTION = 24     # lobe-passage section crossings in the window (all, not only the stored ones)
O_LYAP_SUM = 25      # sum of the tangent's log growth over the window [1] (exponent = sum / window)
O_N_CROSSED = 26     # lobe passages since t = 0 (with settle: the buffer they go into)
O_T_WINDOW0 = 27     # start of the analysis window [s]: t_transient, or where the run settled
O_SETTLED = 28       # 1 if the run stopped early on a periodic orbit (settle), else 0
O_PERIOD = 29        # with settle: the period found [lobe passages] (0 none)
N_OBS = 30

# --- settle: stop early on a periodic orbit (float64[N_SETTLE]) --------------------------------
SETTLE_ON = 0        # 1 to look for a settled periodic orbit, 0 not
SETTLE_REPEATS = 1   # periods that must repeat (each crossing equal to the one p before)
SETTLE_P_MAX = 2     # longest period looked for [lobe passages]
SETTLE_TOL = 3       # 3..6: absolute tolerance of x, x_dot, theta, phi_dot at the section
SETTLE_WINDOW = 7    # the window after settling: whole periods covering at least this [s]
N_SETTLE = 8

# --- lobe-passage section layout (float64[K, N_SEC], a ring buffer of the last K crossings) ----
SEC_T = 0            # crossing time [s]
SEC_X = 1            # x [m]
SEC_XD = 2           # x_dot [m/s]
SEC_TW = 3           # twist theta = phi_mr - phi [rad]
SEC_PD = 4           # phi_dot [rad/s]
N_SEC = 5

# --- Runge-Kutta-Fehlberg 4(5) tableau (Fehlberg 1969, Table III) -------------------------------
C2 = 1.0 / 4.0
C3 = 3.0 / 8.0
C4 = 12.0 / 13.0
C5 = 1.0
C6 = 1.0 / 2.0
A21 = 1.0 / 4.0
A31 = 3.0 / 32.0
A32 = 9.0 / 32.0
A41 = 1932.0 / 2197.0
A42 = -7200.0 / 2197.0
A43 = 7296.0 / 2197.0
A51 = 439.0 / 216.0
A52 = -8.0
A53 = 3680.0 / 513.0
A54 = -845.0 / 4104.0
A61 = -8.0 / 27.0
A62 = 2.0
A63 = -3544.0 / 2565.0
A64 = 1859.0 / 4104.0
A65 = -11.0 / 40.0
# 5th-order weights (the solution carried forward: local extrapolation)
B1 = 16.0 / 135.0
B2 = 0.0
B3 = 6656.0 / 12825.0
B4 = 28561.0 / 56430.0
B5 = -9.0 / 50.0
B6 = 2.0 / 55.0
# 4th-order embedded weights
BH1 = 25.0 / 216.0
BH2 = 0.0
BH3 = 1408.0 / 2565.0
BH4 = 2197.0 / 4104.0
BH5 = -1.0 / 5.0
BH6 = 0.0
# error weights E = B - BH (the local error estimate of the 4th-order solution)
E1 = B1 - BH1
E3 = B3 - BH3
E4 = B4 - BH4
E5 = B5 - BH5
E6 = B6 - BH6

# --- step-size control --------------------------------------------------------------------------
SAFETY = 0.9          # fraction of the optimal step actually taken
FAC_MIN = 0.2         # largest decrease of h in one go
FAC_MAX = 5.0         # largest increase of h in one go
ERR_EXPONENT = -0.2   # -1/(q+1) with q = 4, the order of the error estimate's lower solution
TWO_OVER_PI = 2.0 / math.pi
UNIT_ROUNDOFF = 2.220446049250313e-16


@njit(cache=True, error_model="numpy", inline="always")
def friction(phi_dot, mu_e, mu_d, tau, eps):
    """Smoothed dry-friction coefficient f(phi_dot) of Eq 12, opposing rotation (MODEL-NOTES §2)."""
    return TWO_OVER_PI * math.atan(eps * phi_dot) * ((mu_e - mu_d) / (1.0 + tau * abs(phi_dot)) + mu_d)


@njit(cache=True, error_model="numpy", inline="always")
def contact(x, phi, phi_dot, p):
    """Bit-rock axial force [N] and torque on bit [N·m] of Eqs 13-15 (0 without contact)."""
    g = x - p[P_S_0] * math.sin(p[P_N_B] * phi)
    eta = p[P_ETA]
    if g <= -eta:                                   # Eq 14: no contact
        return 0.0, 0.0
    f = friction(phi_dot, p[P_MU_E], p[P_MU_D], p[P_TAU], p[P_EPS])
    k_c = p[P_K_C]
    if g >= eta:                                    # Eq 13: contact, F_b = k_c g (Eq 6)
        force = k_c * g
        return force, force * (p[P_FRIC_ARM] * f + p[P_CUT])
    half_band = 0.5 * (g + eta)                     # Eq 15: linear transition over |g| < eta
    force = k_c * half_band
    if p[P_CONTINUOUS] != 0.0:
        return force, force * (p[P_FRIC_ARM] * f + p[P_CUT])
    return force, k_c * (p[P_FRIC_ARM] * eta * f + p[P_CUT] * half_band)


@njit(cache=True, error_model="numpy", inline="always")
def rhs(t, x, x_dot, phi, phi_dot, p):
    """Time derivative of the state (x, x_dot, phi, phi_dot) at time t (Eqs 7-8 with 13-15)."""
    force, torque = contact(x, phi, phi_dot, p)
    phi_mr = p[P_PHI_MR0] + p[P_OMEGA] * t
    x_ddot = (p[P_F_0] - p[P_C_A] * x_dot - p[P_K_A] * x - force) * p[P_INV_M_A]
    phi_ddot = (-p[P_C_T] * phi_dot - p[P_K_T] * (phi - phi_mr) - torque) * p[P_INV_I_T]
    return x_dot, x_ddot, phi_dot, phi_ddot


@njit(cache=True, error_model="numpy", inline="always")
def friction_slope(phi_dot, mu_e, mu_d, tau, eps):
    """df/dphi_dot of Eq 12's smoothed friction coefficient (continuous: the |phi_dot| factor
    multiplies atan(eps phi_dot), which vanishes at phi_dot = 0; MODEL-NOTES §6)."""
    a = abs(phi_dot)
    den = 1.0 + tau * a
    shape = (mu_e - mu_d) / den + mu_d
    sgn = 1.0 if phi_dot > 0.0 else (-1.0 if phi_dot < 0.0 else 0.0)
    return TWO_OVER_PI * (eps / (1.0 + (eps * phi_dot) ** 2) * shape
                          - math.atan(eps * phi_dot) * (mu_e - mu_d) * tau * sgn / (den * den))


@njit(cache=True, error_model="numpy", inline="always")
def jacobian(t, x, x_dot, phi, phi_dot, p):
    """The nonzero entries of the Jacobian of :func:`rhs`, and its explicit time derivative.

    With y = (x, x_dot, phi, phi_dot) the matrix df/dy is::

        [ 0    1    0    0   ]
        [ j10  j11  j12  j13 ]      j1* = d x_ddot / dy   (Eq 7 with F_c of Eqs 13-15)
        [ 0    0    0    1   ]
        [ j30  0    j32  j33 ]      j3* = d phi_ddot / dy (Eq 8 with T_b of Eqs 13-15)

    and df/dt = (0, 0, 0, ft3) with ft3 = k_t omega_mr / I_t (the table angle phi_mr = omega_mr t).
    Piecewise as :func:`contact`: zero contact derivatives for g <= -eta (Eq 14), the full ones
    for g >= eta (Eq 13), the transition band's for |g| < eta (Eq 15, printed or continuous).
    Returns (j10, j11, j12, j13, j30, j32, j33, ft3).
    """
    inv_m = p[P_INV_M_A]
    inv_i = p[P_INV_I_T]
    eta = p[P_ETA]
    n_b = p[P_N_B]
    g = x - p[P_S_0] * math.sin(n_b * phi)
    dg_dphi = -p[P_S_0] * n_b * math.cos(n_b * phi)
    dfor_dg = 0.0    # dF_c/dg
    dtor_dg = 0.0    # dT_b/dg at fixed phi_dot
    dtor_dpd = 0.0   # dT_b/dphi_dot at fixed g
    if g > -eta:
        k_c = p[P_K_C]
        arm = p[P_FRIC_ARM]
        cut = p[P_CUT]
        f = friction(phi_dot, p[P_MU_E], p[P_MU_D], p[P_TAU], p[P_EPS])
        df = friction_slope(phi_dot, p[P_MU_E], p[P_MU_D], p[P_TAU], p[P_EPS])
        if g >= eta:                                     # Eq 13: F = k_c g, T = F (arm f + cut)
            dfor_dg = k_c
            dtor_dg = k_c * (arm * f + cut)
            dtor_dpd = k_c * g * arm * df
        elif p[P_CONTINUOUS] != 0.0:                     # continuous band: T = F (arm f + cut)
            dfor_dg = 0.5 * k_c
            dtor_dg = 0.5 * k_c * (arm * f + cut)
            dtor_dpd = 0.5 * k_c * (g + eta) * arm * df
        else:                                            # Eq 15 as printed
            dfor_dg = 0.5 * k_c
            dtor_dg = 0.5 * k_c * cut
            dtor_dpd = k_c * arm * eta * df
    j10 = (-p[P_K_A] - dfor_dg) * inv_m
    j11 = -p[P_C_A] * inv_m
    j12 = -dfor_dg * dg_dphi * inv_m
    j13 = 0.0
    j30 = -dtor_dg * inv_i
    j32 = (-p[P_K_T] - dtor_dg * dg_dphi) * inv_i
    j33 = (-p[P_C_T] - dtor_dpd) * inv_i
    ft3 = p[P_K_T] * p[P_OMEGA] * inv_i
    return j10, j11, j12, j13, j30, j32, j33, ft3


@njit(cache=True, error_model="numpy")
def jacobian_matrix(t, y, p, out):
    """df/dy of :func:`rhs` as a full 4x4 matrix into ``out``; returns df/dt's last entry.

    For tests and for external solvers (SciPy's LSODA, Radau, BDF); the steppers use
    :func:`jacobian`'s scalars directly.
    """
    return _fill_jacobian(t, y[0], y[1], y[2], y[3], p, out)


@njit(cache=True, error_model="numpy")
def _fill_jacobian(t, x, x_dot, phi, phi_dot, p, out):
    """df/dy at (t, y) as a full 4x4 matrix into ``out``; returns df/dt's last entry."""
    j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian(t, x, x_dot, phi, phi_dot, p)
    for i in range(4):
        for j in range(4):
            out[i, j] = 0.0
    out[0, 1] = 1.0
    out[1, 0], out[1, 1], out[1, 2], out[1, 3] = j10, j11, j12, j13
    out[2, 3] = 1.0
    out[3, 0], out[3, 2], out[3, 3] = j30, j32, j33
    return ft3


@njit(cache=True, error_model="numpy", inline="always")
def rkf45_attempt(t, y0, y1, y2, y3, k10, k11, k12, k13, h, p):
    """One RKF45 attempt from (t, y) with k1 = f(t, y) already known.

    Returns (y5_0..3, err_0..3): the 5th-order solution and the difference between the 5th- and
    4th-order solutions (an estimate of the 4th-order local error).
    """
    k20, k21, k22, k23 = rhs(t + C2 * h,
                             y0 + h * A21 * k10, y1 + h * A21 * k11,
                             y2 + h * A21 * k12, y3 + h * A21 * k13, p)
    k30, k31, k32, k33 = rhs(t + C3 * h,
                             y0 + h * (A31 * k10 + A32 * k20), y1 + h * (A31 * k11 + A32 * k21),
                             y2 + h * (A31 * k12 + A32 * k22), y3 + h * (A31 * k13 + A32 * k23), p)
    k40, k41, k42, k43 = rhs(t + C4 * h,
                             y0 + h * (A41 * k10 + A42 * k20 + A43 * k30),
                             y1 + h * (A41 * k11 + A42 * k21 + A43 * k31),
                             y2 + h * (A41 * k12 + A42 * k22 + A43 * k32),
                             y3 + h * (A41 * k13 + A42 * k23 + A43 * k33), p)
    k50, k51, k52, k53 = rhs(t + C5 * h,
                             y0 + h * (A51 * k10 + A52 * k20 + A53 * k30 + A54 * k40),
                             y1 + h * (A51 * k11 + A52 * k21 + A53 * k31 + A54 * k41),
                             y2 + h * (A51 * k12 + A52 * k22 + A53 * k32 + A54 * k42),
                             y3 + h * (A51 * k13 + A52 * k23 + A53 * k33 + A54 * k43), p)
    k60, k61, k62, k63 = rhs(t + C6 * h,
                             y0 + h * (A61 * k10 + A62 * k20 + A63 * k30 + A64 * k40 + A65 * k50),
                             y1 + h * (A61 * k11 + A62 * k21 + A63 * k31 + A64 * k41 + A65 * k51),
                             y2 + h * (A61 * k12 + A62 * k22 + A63 * k32 + A64 * k42 + A65 * k52),
                             y3 + h * (A61 * k13 + A62 * k23 + A63 * k33 + A64 * k43 + A65 * k53), p)
    n0 = y0 + h * (B1 * k10 + B3 * k30 + B4 * k40 + B5 * k50 + B6 * k60)
    n1 = y1 + h * (B1 * k11 + B3 * k31 + B4 * k41 + B5 * k51 + B6 * k61)
    n2 = y2 + h * (B1 * k12 + B3 * k32 + B4 * k42 + B5 * k52 + B6 * k62)
    n3 = y3 + h * (B1 * k13 + B3 * k33 + B4 * k43 + B5 * k53 + B6 * k63)
    e0 = h * (E1 * k10 + E3 * k30 + E4 * k40 + E5 * k50 + E6 * k60)
    e1 = h * (E1 * k11 + E3 * k31 + E4 * k41 + E5 * k51 + E6 * k61)
    e2 = h * (E1 * k12 + E3 * k32 + E4 * k42 + E5 * k52 + E6 * k62)
    e3 = h * (E1 * k13 + E3 * k33 + E4 * k43 + E5 * k53 + E6 * k63)
    return n0, n1, n2, n3, e0, e1, e2, e3


@njit(cache=True, error_model="numpy", inline="always")
def _scaled(err, a, b, rtol, atol):
    s = err / (atol + rtol * max(abs(a), abs(b)))
    return s * s


@njit(cache=True, error_model="numpy", inline="always")
def error_norm(e0, e1, e2, e3, y0, y1, y2, y3, n0, n1, n2, n3, rtol, atol):
    """RMS norm of the error scaled by atol + rtol max(|y_old|, |y_new|), componentwise."""
    s = (_scaled(e0, y0, n0, rtol, atol) + _scaled(e1, y1, n1, rtol, atol)
         + _scaled(e2, y2, n2, rtol, atol) + _scaled(e3, y3, n3, rtol, atol))
    return math.sqrt(0.25 * s)


@njit(cache=True, error_model="numpy")
def hermite(theta, h, a, da, b, db):
    """Cubic Hermite interpolant on [0, h] at theta in [0, 1] from values and slopes at both ends."""
    t2 = theta * theta
    t3 = t2 * theta
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * a + (t3 - 2.0 * t2 + theta) * h * da
            + (-2.0 * t3 + 3.0 * t2) * b + (t3 - t2) * h * db)


@njit(cache=True, error_model="numpy")
def hermite_extremum(h, a, da, b, db):
    """(theta, value) of the interior extremum of the cubic Hermite interpolant on [0, h].

    Called when the slope changes sign between the ends, so the quadratic derivative has exactly
    one root in (0, 1); falls back to the better end point if round-off hides it.
    """
    # d/dtheta of the interpolant: qa theta^2 + qb theta + qc
    qa = 6.0 * (a - b) + 3.0 * h * (da + db)
    qb = -6.0 * (a - b) - 4.0 * h * da - 2.0 * h * db
    qc = h * da
    theta = -1.0
    if abs(qa) < 1e-300:
        if qb != 0.0:
            theta = -qc / qb
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            sq = math.sqrt(disc)
            q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)   # stable quadratic roots
            r1 = q / qa
            r2 = qc / q if q != 0.0 else -1.0
            theta = r1 if 0.0 <= r1 <= 1.0 else r2
    if not 0.0 <= theta <= 1.0:
        return (0.0, a) if abs(da) < abs(db) else (1.0, b)
    return theta, hermite(theta, h, a, da, b, db)


@njit(cache=True, error_model="numpy")
def _push_peak(buf, count, value):
    """Store the count-th peak in the ring buffer buf (which keeps the last buf.size peaks)."""
    if buf.shape[0] > 0:
        buf[count % buf.shape[0]] = value


@njit(cache=True, error_model="numpy")
def _extrema(obs, x, x_dot, phi_dot, twist):
    obs[O_X_MAX] = max(obs[O_X_MAX], x)
    obs[O_X_MIN] = min(obs[O_X_MIN], x)
    obs[O_XD_MAX] = max(obs[O_XD_MAX], x_dot)
    obs[O_XD_MIN] = min(obs[O_XD_MIN], x_dot)
    obs[O_PD_MAX] = max(obs[O_PD_MAX], phi_dot)
    obs[O_PD_MIN] = min(obs[O_PD_MIN], phi_dot)
    obs[O_TW_MAX] = max(obs[O_TW_MAX], twist)
    obs[O_TW_MIN] = min(obs[O_TW_MIN], twist)


@njit(cache=True, error_model="numpy")
def _slope_extremum(t0, h, t_transient, a, da, b, db):
    """Interior extremum of one component over the step [t0, t0 + h], if inside the window.

    a, b: the component's values at both ends; da, db: its slopes. A slope sign change means an
    interior extremum, located on the cubic Hermite interpolant. Returns (kind, value): kind 1 for
    a maximum, -1 for a minimum, 0 for none (or one before t_transient).
    """
    if da > 0.0 and db <= 0.0:
        kind = 1
    elif da < 0.0 and db >= 0.0:
        kind = -1
    else:
        return 0, 0.0
    theta, v = hermite_extremum(h, a, da, b, db)
    if t0 + theta * h >= t_transient:
        return kind, v
    return 0, 0.0


@njit(cache=True, error_model="numpy")
def observe(t0, h, s0, d0, s1, d1, p, t_transient, stick_thr, obs, peaks_x, peaks_pd):
    """Fold the accepted step [t0, t0 + h] into the observers (window t >= t_transient).

    s0, s1: states (x, x_dot, phi, phi_dot) at both ends; d0, d1: their time derivatives.
    """
    # inputs first, so that these five arrays cost no reference counting (module docstring)
    x0, xd0, phi0, pd0 = s0[0], s0[1], s0[2], s0[3]
    x1, xd1, phi1, pd1 = s1[0], s1[1], s1[2], s1[3]
    dx0, dxd0, dpd0 = d0[0], d0[1], d0[3]
    dx1, dxd1, dpd1 = d1[0], d1[1], d1[3]
    phi_mr0, omega, s_0, n_b, eta = p[P_PHI_MR0], p[P_OMEGA], p[P_S_0], p[P_N_B], p[P_ETA]
    t1 = t0 + h
    if t1 < t_transient:
        return
    ta = max(t0, t_transient)          # start of the part of the step inside the window
    dt_in = t1 - ta
    first = obs[O_WINDOW] == 0.0 and t0 < t_transient   # step straddling the window start
    tw1 = phi_mr0 + omega * t1 - phi1
    tw0 = phi_mr0 + omega * t0 - phi0
    g0 = x0 - s_0 * math.sin(n_b * phi0)
    g1 = x1 - s_0 * math.sin(n_b * phi1)
    # end-point extrema; the start point counts when the window opens exactly on it
    if obs[O_WINDOW] == 0.0 and t0 >= t_transient:
        _extrema(obs, x0, xd0, pd0, tw0)
    _extrema(obs, x1, xd1, pd1, tw1)
    # interior extrema of x, x_dot and phi_dot; maxima of x and phi_dot are also peaks
    kind, v = _slope_extremum(t0, h, t_transient, x0, dx0, x1, dx1)
    if kind > 0:
        obs[O_X_MAX] = max(obs[O_X_MAX], v)
        _push_peak(peaks_x, int(obs[O_N_PEAKS_X]), v)
        obs[O_N_PEAKS_X] += 1.0
        obs[O_X_PEAK_MAX] = max(obs[O_X_PEAK_MAX], v)
    elif kind < 0:
        obs[O_X_MIN] = min(obs[O_X_MIN], v)
    kind, v = _slope_extremum(t0, h, t_transient, xd0, dxd0, xd1, dxd1)
    if kind > 0:
        obs[O_XD_MAX] = max(obs[O_XD_MAX], v)
    elif kind < 0:
        obs[O_XD_MIN] = min(obs[O_XD_MIN], v)
    kind, v = _slope_extremum(t0, h, t_transient, pd0, dpd0, pd1, dpd1)
    if kind > 0:
        obs[O_PD_MAX] = max(obs[O_PD_MAX], v)
        _push_peak(peaks_pd, int(obs[O_N_PEAKS_PD]), v)
        obs[O_N_PEAKS_PD] += 1.0
        obs[O_PD_PEAK_MAX] = max(obs[O_PD_PEAK_MAX], v)
    elif kind < 0:
        obs[O_PD_MIN] = min(obs[O_PD_MIN], v)
    # time integrals over the part of the step inside the window (trapezoidal indicators)
    stuck1 = 1.0 if abs(pd1) < stick_thr else 0.0
    loose1 = 1.0 if g1 < -eta else 0.0
    if first:
        stuck0, loose0, twa = stuck1, loose1, tw1
    else:
        stuck0 = 1.0 if abs(pd0) < stick_thr else 0.0
        loose0 = 1.0 if g0 < -eta else 0.0
        twa = tw0
    obs[O_TW_INT] += 0.5 * (twa + tw1) * dt_in
    obs[O_STICK_TIME] += 0.5 * (stuck0 + stuck1) * dt_in
    obs[O_LOSS_TIME] += 0.5 * (loose0 + loose1) * dt_in
    if stuck1 > 0.0:
        obs[O_STICK_FLAG] = 1.0
    if loose1 > 0.0:
        obs[O_BOUNCE_FLAG] = 1.0
    obs[O_WINDOW] += dt_in


@njit(cache=True, error_model="numpy")
def hermite_slope(theta, h, a, da, b, db):
    """d/dt of the cubic Hermite interpolant on [0, h] at theta in [0, 1]."""
    t2 = theta * theta
    return ((6.0 * t2 - 6.0 * theta) * (a - b) / h + (3.0 * t2 - 4.0 * theta + 1.0) * da
            + (3.0 * t2 - 2.0 * theta) * db)


@njit(cache=True, error_model="numpy")
def _hermite_root(h, a, da, b, db, target):
    """theta in [0, 1] where the cubic Hermite interpolant equals target, given that it is
    below target at theta = 0 and not below at theta = 1: Newton steps kept inside a shrinking
    bracket, bisection when Newton leaves it; converged to round-off of theta."""
    lo, hi = 0.0, 1.0
    fa = a - target
    fb = b - target
    theta = fa / (fa - fb) if fa != fb else 0.5      # secant start
    for _ in range(60):
        v = hermite(theta, h, a, da, b, db) - target
        if v < 0.0:
            lo = theta
        else:
            hi = theta
        slope = hermite_slope(theta, h, a, da, b, db) * h
        nxt = theta - v / slope if slope != 0.0 else -1.0
        if not lo < nxt < hi:
            nxt = 0.5 * (lo + hi)
        if abs(nxt - theta) <= 4.0 * UNIT_ROUNDOFF or hi - lo <= 4.0 * UNIT_ROUNDOFF:
            return nxt
        theta = nxt
    return theta


@njit(cache=True, error_model="numpy")
def section(t0, h, s0, d0, s1, d1, p, t_transient, sections, obs, i_count):
    """Record the lobe passages inside the accepted step [t0, t0 + h] (MODEL-NOTES §6).

    The section is psi = n_b phi mod 2 pi = 0 crossed with phi_dot > 0: phi rising through
    2 pi m / n_b. Each crossing is located on the cubic Hermite interpolant of phi, and the state
    there is read from the interpolants of x, x_dot and phi_dot (the latter from phi_ddot), with
    the twist theta = phi_mr - phi exact at phi = 2 pi m / n_b. Crossings at t >= t_transient go
    into the ring buffer ``sections`` (the last K of them) and are counted in obs[i_count].
    """
    x0, xd0, phi0, pd0 = s0[0], s0[1], s0[2], s0[3]
    x1, xd1, phi1, pd1 = s1[0], s1[1], s1[2], s1[3]
    dx0, dxd0, dpd0 = d0[0], d0[1], d0[3]
    dx1, dxd1, dpd1 = d1[0], d1[1], d1[3]
    n_b = p[P_N_B]
    lobe = 2.0 * math.pi / n_b
    m0 = math.floor(phi0 / lobe)
    m1 = math.floor(phi1 / lobe)
    cap = sections.shape[0]
    for m in range(int(m0) + 1, int(m1) + 1):       # levels crossed upwards in this step
        target = m * lobe
        theta = _hermite_root(h, phi0, pd0, phi1, pd1, target)
        t = t0 + theta * h
        if t < t_transient:
            continue
        pd = hermite(theta, h, pd0, dpd0, pd1, dpd1)
        if pd <= 0.0:
            continue
        if cap > 0:
            row = int(obs[i_count]) % cap
            sections[row, SEC_T] = t
            sections[row, SEC_X] = hermite(theta, h, x0, dx0, x1, dx1)
            sections[row, SEC_XD] = hermite(theta, h, xd0, dxd0, xd1, dxd1)
            sections[row, SEC_TW] = p[P_PHI_MR0] + p[P_OMEGA] * t - target
            sections[row, SEC_PD] = pd
        obs[i_count] += 1.0


@njit(cache=True, error_model="numpy")
def settled_period(buf, count, settle):
    """(p, period time [s]) if the last (settle[SETTLE_REPEATS] + 1) p crossings in the ring
    buffer ``buf`` (``count`` so far) repeat with some p <= settle[SETTLE_P_MAX]: in each of the
    p residue classes the points spread by at most settle[SETTLE_TOL + c] in every component c
    (a bound on the drift over all those periods, not only from one to the next); else (0, 0.0).
    The smallest such p is returned."""
    cap = buf.shape[0]
    n_rep = int(settle[SETTLE_REPEATS])
    for q in range(1, int(settle[SETTLE_P_MAX]) + 1):
        if count < (n_rep + 1) * q or (n_rep + 1) * q > cap:
            break
        ok = True
        for r in range(q):
            for c in range(4):
                lo = math.inf
                hi = -math.inf
                for j in range(n_rep + 1):
                    v = buf[(count - 1 - r - j * q) % cap, SEC_X + c]
                    lo = min(lo, v)
                    hi = max(hi, v)
                if hi - lo > settle[SETTLE_TOL + c]:
                    ok = False
                    break
            if not ok:
                break
        if ok:
            last = (count - 1) % cap
            return q, buf[last, SEC_T] - buf[(count - 1 - q) % cap, SEC_T]
    return 0, 0.0


@njit(cache=True, error_model="numpy")
def _restart_window(obs, obs_half, peaks_x, peaks_pd, delta, lyap_blocks, work, t_window0):
    """Forget what the window observers saw (the run settled): they start again at t_window0."""
    keep_h_min, keep_h_max, keep_crossed = obs[O_H_MIN], obs[O_H_MAX], obs[O_N_CROSSED]
    _init_obs(obs)
    obs[O_H_MIN], obs[O_H_MAX], obs[O_N_CROSSED] = keep_h_min, keep_h_max, keep_crossed
    obs[O_T_WINDOW0] = t_window0
    if obs_half.shape[0] > 0:
        _init_obs(obs_half)
    for i in range(peaks_x.shape[0]):
        peaks_x[i] = np.nan
    for i in range(peaks_pd.shape[0]):
        peaks_pd[i] = np.nan
    for c in range(4):
        delta[c] = 0.5 * work[6, 0, c]
    for i in range(lyap_blocks.shape[0]):
        lyap_blocks[i] = 0.0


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
    a1, a2, om, ex, w1, w2 = work[0], work[1], work[2], work[3], work[4], work[5]
    sc = work[6, 0]
    ua = (ta - t0) / h
    tau1 = ta + (0.5 - SQRT3_6) * dt
    tau2 = ta + (0.5 + SQRT3_6) * dt
    _jacobian_at(ua + (1.0 - ua) * (0.5 - SQRT3_6), tau1, h, s0, d0, s1, d1, p, a1)
    _jacobian_at(ua + (1.0 - ua) * (0.5 + SQRT3_6), tau2, h, s0, d0, s1, d1, p, a2)
    _matmul(a2, a1, w1)
    _matmul(a1, a2, w2)
    for i in range(4):
        for j in range(4):
            om[i, j] = 0.5 * dt * (a1[i, j] + a2[i, j]) + SQRT3_12 * dt * dt * (w1[i, j] - w2[i, j])
    expm4(om, ex, w1, w2)
    n0 = ex[0, 0] * delta[0] + ex[0, 1] * delta[1] + ex[0, 2] * delta[2] + ex[0, 3] * delta[3]
    n1 = ex[1, 0] * delta[0] + ex[1, 1] * delta[1] + ex[1, 2] * delta[2] + ex[1, 3] * delta[3]
    n2 = ex[2, 0] * delta[0] + ex[2, 1] * delta[1] + ex[2, 2] * delta[2] + ex[2, 3] * delta[3]
    n3 = ex[3, 0] * delta[0] + ex[3, 1] * delta[1] + ex[3, 2] * delta[2] + ex[3, 3] * delta[3]
    norm = math.sqrt((n0 / sc[0]) ** 2 + (n1 / sc[1]) ** 2 + (n2 / sc[2]) ** 2 + (n3 / sc[3]) ** 2)
    growth = math.log(norm)
    delta[0], delta[1], delta[2], delta[3] = n0 / norm, n1 / norm, n2 / norm, n3 / norm
    obs[O_LYAP_SUM] += growth
    nb = blocks.shape[0]
    k = int((0.5 * (ta + t1) - t_transient) / (t_end - t_transient) * nb)
    blocks[min(max(k, 0), nb - 1)] += growth


@njit(cache=True, error_model="numpy")
def _init_obs(obs):
    inf = np.inf
    for i in range(N_OBS):
        obs[i] = 0.0
    for i in (O_X_MAX, O_XD_MAX, O_PD_MAX, O_TW_MAX, O_X_PEAK_MAX, O_PD_PEAK_MAX):
        obs[i] = -inf
    for i in (O_X_MIN, O_XD_MIN, O_PD_MIN, O_TW_MIN, O_H_MIN):
        obs[i] = inf


@njit(cache=True, error_model="numpy")
def _sample(t0, h, s0, d0, s1, d1, last, sample_t0, sample_dt, samples, k):
    """Fill the samples whose times fall in (t0, t0 + h]; returns the next sample index."""
    # inputs first, so that these four arrays cost no reference counting (module docstring)
    a0, a1, a2, a3 = s0[0], s0[1], s0[2], s0[3]
    da0, da1, da2, da3 = d0[0], d0[1], d0[2], d0[3]
    b0, b1, b2, b3 = s1[0], s1[1], s1[2], s1[3]
    db0, db1, db2, db3 = d1[0], d1[1], d1[2], d1[3]
    n = samples.shape[0]
    t1 = t0 + h
    while k < n:
        tk = sample_t0 + k * sample_dt
        if tk > t1 and not last:
            break
        theta = min(max((tk - t0) / h, 0.0), 1.0)
        samples[k, 0] = hermite(theta, h, a0, da0, b0, db0)
        samples[k, 1] = hermite(theta, h, a1, da1, b1, db1)
        samples[k, 2] = hermite(theta, h, a2, da2, b2, db2)
        samples[k, 3] = hermite(theta, h, a3, da3, b3, db3)
        k += 1
    return k


@njit(cache=True, error_model="numpy")
def integrate(method, p, y_init, t_end, t_transient, rtol, atol, h_max, h_init, max_steps,
              stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0, sample_dt, samples,
              sections, lyap_blocks, obs_half, settle, settle_buf):
    """Integrate from t = 0 to t_end; fill obs, the peak ring buffers, y_final and samples.

    method: METHOD_RKF45. h_init <= 0 picks a first step from the initial slope.
    samples: float64[n, 4] filled at t = sample_t0 + k sample_dt (n = 0 for none).
    sections: float64[K, N_SEC], the last K lobe passages of the window (:func:`section`);
    lyap_blocks: float64[nb], the tangent's log growth per nb-th of the window (:func:`tangent`;
    nb = 0: no tangent); obs_half: float64[N_OBS] (or empty), the observers of the second half
    of the window alone. None of them changes the steps: results are the same with or without.
    settle: float64[N_SETTLE]; with settle[SETTLE_ON], every lobe passage goes into the ring
    buffer settle_buf (float64[M, N_SEC]) and, once they repeat (:func:`settled_period`), the
    window restarts at that passage and the run ends whole periods later (at least
    settle[SETTLE_WINDOW] s), possibly before t_transient; obs[O_T_WINDOW0] and O_SETTLED say so.
    The steps up to that point are the same as without settle.
    Returns a STATUS_* code; obs[O_T_FINAL] and y_final hold where it stopped.
    """
    _init_obs(obs)
    obs[O_T_WINDOW0] = t_transient
    want_settle = settle[SETTLE_ON] != 0.0
    want_section = sections.shape[0] > 0
    want_tangent = lyap_blocks.shape[0] > 0
    want_half = obs_half.shape[0] > 0
    t_half = 0.5 * (t_transient + t_end)
    no_peaks = np.empty(0)
    if want_half:
        _init_obs(obs_half)
    work = np.zeros((7, 4, 4))
    delta = np.empty(4)
    tangent_scales(p, work[6, 0])
    for c in range(4):
        delta[c] = 0.5 * work[6, 0, c]          # unit length in the scaled norm
    for c in range(lyap_blocks.shape[0]):
        lyap_blocks[c] = 0.0
    s0 = np.empty(4)
    d0 = np.empty(4)
    s1 = np.empty(4)
    d1 = np.empty(4)
    for c in range(4):
        s0[c] = y_init[c]
    t = 0.0
    d0[0], d0[1], d0[2], d0[3] = rhs(t, s0[0], s0[1], s0[2], s0[3], p)
    n_rhs = 1
    if h_init > 0.0:
        h = h_init
    else:   # first guess: 1 % of the time over which y changes by its own scale (Hairer I, II.4)
        num = 0.0
        den = 0.0
        for c in range(4):
            sc = atol + rtol * abs(s0[c])
            num += (s0[c] / sc) ** 2
            den += (d0[c] / sc) ** 2
        h = 0.01 * math.sqrt(num / den) if num > 1e-10 and den > 1e-10 else 1e-6
    h = min(h, h_max, t_end)
    k_sample = 0
    n_acc = 0
    n_rej = 0
    status = STATUS_OK
    rejected_last = False
    if not (math.isfinite(d0[0]) and math.isfinite(d0[1]) and math.isfinite(d0[2])
            and math.isfinite(d0[3])):
        status = STATUS_NONFINITE
    while status == STATUS_OK and t < t_end:
        if n_acc + n_rej >= max_steps:
            status = STATUS_MAX_STEPS
            break
        last = False
        if t + h >= t_end:
            h = t_end - t
            last = True
        if h < 16.0 * UNIT_ROUNDOFF * max(abs(t), 1.0):
            status = STATUS_STEP_TOO_SMALL
            break
        n0, n1, n2, n3, e0, e1, e2, e3 = rkf45_attempt(
            t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], h, p)
        n_rhs += 5
        err = error_norm(e0, e1, e2, e3, s0[0], s0[1], s0[2], s0[3], n0, n1, n2, n3, rtol, atol)
        if not math.isfinite(err):
            n_rej += 1
            h *= FAC_MIN
            rejected_last = True
            continue
        if err > 1.0:
            n_rej += 1
            h *= max(FAC_MIN, SAFETY * err ** ERR_EXPONENT)
            rejected_last = True
            continue
        # accepted: derivative at the new point (the next step's k1, and the slope for observers)
        t_new = t_end if last else t + h
        s1[0], s1[1], s1[2], s1[3] = n0, n1, n2, n3
        d1[0], d1[1], d1[2], d1[3] = rhs(t_new, n0, n1, n2, n3, p)
        n_rhs += 1
        if not (math.isfinite(d1[0]) and math.isfinite(d1[1]) and math.isfinite(d1[2])
                and math.isfinite(d1[3])):
            status = STATUS_NONFINITE
            break
        n_acc += 1
        obs[O_H_MIN] = min(obs[O_H_MIN], h)
        obs[O_H_MAX] = max(obs[O_H_MAX], h)
        if want_settle and obs[O_SETTLED] == 0.0:
            before = obs[O_N_CROSSED]
            section(t, h, s0, d0, s1, d1, p, 0.0, settle_buf, obs, O_N_CROSSED)
            if obs[O_N_CROSSED] > before:
                q, t_period = settled_period(settle_buf, int(obs[O_N_CROSSED]), settle)
                if q > 0:        # settled: the window restarts at this passage
                    t_c = settle_buf[(int(obs[O_N_CROSSED]) - 1) % settle_buf.shape[0], SEC_T]
                    n_periods = max(1.0, math.ceil(settle[SETTLE_WINDOW] / t_period))
                    t_transient = t_c
                    t_end = min(t_end, max(t_c + n_periods * t_period, t + h))
                    t_half = 0.5 * (t_transient + t_end)
                    _restart_window(obs, obs_half, peaks_x, peaks_pd, delta, lyap_blocks, work,
                                    t_c)
                    obs[O_SETTLED] = 1.0
                    obs[O_PERIOD] = q
        if t + h >= t_transient:   # observe's own first test, here to spare the call
            observe(t, h, s0, d0, s1, d1, p, t_transient, stick_thr, obs, peaks_x, peaks_pd)
            if want_half and t + h >= t_half:
                observe(t, h, s0, d0, s1, d1, p, t_half, stick_thr, obs_half, no_peaks, no_peaks)
            if want_section:
                section(t, h, s0, d0, s1, d1, p, t_transient, sections, obs, O_N_SECTION)
            if want_tangent:
                tangent(t, h, s0, d0, s1, d1, p, t_transient, t_end, delta, lyap_blocks, work,
                        obs)
        if k_sample < samples.shape[0]:
            k_sample = _sample(t, h, s0, d0, s1, d1, last, sample_t0, sample_dt, samples, k_sample)
        t = t_new
        for c in range(4):
            s0[c] = s1[c]
            d0[c] = d1[c]
        # next step size; no growth right after a rejection
        fac = FAC_MAX if err == 0.0 else min(FAC_MAX, max(FAC_MIN, SAFETY * err ** ERR_EXPONENT))
        if rejected_last:
            fac = min(fac, 1.0)
        rejected_last = False
        h = min(h * fac, h_max)
    for c in range(4):
        y_final[c] = s0[c]
    obs[O_T_FINAL] = t
    obs[O_N_ACCEPTED] = n_acc
    obs[O_N_REJECTED] = n_rej
    obs[O_N_RHS] = n_rhs
    return status


@njit(cache=True, error_model="numpy")
def rkf45_fixed(p, y_init, t_end, n_steps, out5, out4):
    """Fixed-step RKF45 from t = 0 (tests of the convergence order): 5th- and 4th-order ends."""
    h = t_end / n_steps
    y0, y1, y2, y3 = y_init[0], y_init[1], y_init[2], y_init[3]
    z0, z1, z2, z3 = y0, y1, y2, y3
    for i in range(n_steps):
        t = i * h
        k10, k11, k12, k13 = rhs(t, y0, y1, y2, y3, p)
        n0, n1, n2, n3, _, _, _, _ = rkf45_attempt(t, y0, y1, y2, y3, k10, k11, k12, k13, h, p)
        y0, y1, y2, y3 = n0, n1, n2, n3
        k10, k11, k12, k13 = rhs(t, z0, z1, z2, z3, p)
        n0, n1, n2, n3, e0, e1, e2, e3 = rkf45_attempt(t, z0, z1, z2, z3, k10, k11, k12, k13, h, p)
        z0, z1, z2, z3 = n0 - e0, n1 - e1, n2 - e2, n3 - e3
    out5[0], out5[1], out5[2], out5[3] = y0, y1, y2, y3
    out4[0], out4[1], out4[2], out4[3] = z0, z1, z2, z3

"""The hot core: every numba-jitted function of drillsweep lives in this one module.

numba's on-disk cache does not notice edits to jitted functions defined in *other* files, so the
right-hand side, the stepper and the driving loop are kept together here. Nothing in this module
raises, allocates inside the loop or reads mutable globals: parameters arrive as a float64 vector
indexed by the ``P_*`` constants, results leave through caller-allocated arrays, and failure is an
integer status (``STATUS_*``) that :mod:`drillsweep.simulate` maps to a message.

Structure (so that a second stepper can reuse everything but the step):

* :func:`friction`, :func:`rhs` — the smoothed model, Eqs. 12-15 (friction sign per MODEL-NOTES §2).
* :func:`jacobian` — the analytic Jacobian of :func:`rhs` and its explicit time derivative.
* :func:`rkf45_attempt` — one Runge-Kutta-Fehlberg 4(5) step attempt, unrolled over named
  coefficients; returns the 5th-order solution (local extrapolation) and the embedded error.
* :func:`rodas5p_attempt` — one Rodas5P attempt (L-stable, stiffly accurate Rosenbrock 5(4),
  Hairer's transformed form), unrolled over named coefficients, with the 4x4 solves of
  :func:`rosenbrock_lu` / :func:`lu_solve4`; same returns as :func:`rkf45_attempt`.
* :func:`step_factor` — the one step-size controller both steppers use.
* :func:`observe` — the streaming observers over the analysis window (extrema with cubic-Hermite
  refinement, peaks, stick and contact-loss time, the two flags).
* :func:`integrate` — the driving loop: method dispatch (rkf45, rodas, auto), step-size control,
  status codes, observers, sampling.

How it is compiled (measured in ``benchmarks/bench_kernel.py``: together these took the loop from
1.65x the time per step of the same loop in C, ``benchmarks/rkf45_ref.c``, to 1.0x over 1500 s
with the first 1400 s discarded, and 1.13x when every step is in the window):

* ``error_model="numpy"``: a float division by zero gives inf/NaN (IEEE) instead of raising
  ZeroDivisionError, so no function here can raise, as promised above, and the divisions carry no
  hidden branches. No division by zero is reachable with valid input; a NaN from one would be caught
  by the loop's finiteness checks. This is not fastmath: rounding and inf/NaN behaviour stay IEEE.
* ``inline="always"`` on the step chain (friction, contact, rhs, jacobian, the attempts, the LU
  solve, error_norm, step_factor):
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
STATUS_SINGULAR = 4         # the Rosenbrock matrix I/(h gamma) - J had a zero pivot

# --- methods ------------------------------------------------------------------------------------
METHOD_RKF45 = 0    # explicit Runge-Kutta-Fehlberg 4(5) throughout
METHOD_RODAS = 1    # linearly implicit Rodas5P throughout
METHOD_AUTO = 2     # RKF45 while not stiff, Rodas5P while stiff (see the AUTO_* thresholds)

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
O_N_ROSENBROCK = 24  # accepted Rosenbrock steps (whole span; all of them for METHOD_RODAS)
O_N_SWITCHES = 25    # switches between the explicit and the Rosenbrock stepper (METHOD_AUTO)
N_OBS = 26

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

# --- Rodas5P, an L-stable, stiffly accurate Rosenbrock method of order 5(4), 8 stages -----------
# (Steinebach 2023, BIT 63:27; coefficients as in OrdinaryDiffEq.jl's Rodas5P tableau.) Hairer's
# transformed form (Hairer-Wanner II, Sec. IV.7, Eq. 7.25): with M = I/(h gamma) - J,
#     M k_i = f(t + a_i h, y + sum_j A_ij k_j) + sum_j (C_ij / h) k_j + h gamma_i df/dt,
#     y_new = y + sum_i M_i k_i,    embedded: y + sum_i MH_i k_i,    error = sum_i E_i k_i.
# Stiffly accurate: the last two rows of A are the sixth plus k6 (and k7), M_i = A_8i, M_8 = 1,
# so y_new is the last stage's argument plus k8 and the error estimate is k8 itself.
RP_GAMMA = 0.21193756319429014   # the diagonal gamma of the method
RP_A21 = 3.0
RP_A31 = 2.849394379747939
RP_A32 = 0.45842242204463923
RP_A41 = -6.954028509809101
RP_A42 = 2.489845061869568
RP_A43 = -10.358996098473584
RP_A51 = 2.8029986275628964
RP_A52 = 0.5072464736228206
RP_A53 = -0.3988312541770524
RP_A54 = -0.04721187230404641
RP_A61 = -7.502846399306121
RP_A62 = 2.561846144803919
RP_A63 = -11.627539656261098
RP_A64 = -0.18268767659942256
RP_A65 = 0.030198172008377946
RP_A71 = RP_A61                  # rows 7 and 8: row 6 plus the later stages with weight 1
RP_A72 = RP_A62
RP_A73 = RP_A63
RP_A74 = RP_A64
RP_A75 = RP_A65
RP_A76 = 1.0
RP_A81 = RP_A61
RP_A82 = RP_A62
RP_A83 = RP_A63
RP_A84 = RP_A64
RP_A85 = RP_A65
RP_A86 = 1.0
RP_A87 = 1.0
RP_C21 = -14.155112264123755
RP_C31 = -17.97296035885952
RP_C32 = -2.859693295451294
RP_C41 = 147.12150275711716
RP_C42 = -1.41221402718213
RP_C43 = 71.68940251302358
RP_C51 = 165.43517024871676
RP_C52 = -0.4592823456491126
RP_C53 = 42.90938336958603
RP_C54 = -5.961986721573306
RP_C61 = 24.854864614690072
RP_C62 = -3.0009227002832186
RP_C63 = 47.4931110020768
RP_C64 = 5.5814197821558125
RP_C65 = -0.6610691825249471
RP_C71 = 30.91273214028599
RP_C72 = -3.1208243349937974
RP_C73 = 77.79954646070892
RP_C74 = 34.28646028294783
RP_C75 = -19.097331116725623
RP_C76 = -28.087943162872662
RP_C81 = 37.80277123390563
RP_C82 = -3.2571969029072276
RP_C83 = 112.26918849496327
RP_C84 = 66.9347231244047
RP_C85 = -40.06618937091002
RP_C86 = -54.66780262877968
RP_C87 = -9.48861652309627
# nodes a_i (stage times t + a_i h; a_1 = 0, a_6 = a_7 = a_8 = 1)
RP_T2 = 0.6358126895828704
RP_T3 = 0.4095798393397535
RP_T4 = 0.9769306725060716
RP_T5 = 0.4288403609558664
RP_T6 = 1.0
RP_T7 = 1.0
RP_T8 = 1.0
# gamma_i = sum_j gamma_ij, the weights of h df/dt (zero from stage 6 on)
RP_G1 = 0.21193756319429014
RP_G2 = -0.42387512638858027
RP_G3 = -0.3384627126235924
RP_G4 = 1.8046452872882734
RP_G5 = 2.325825639765069
RP_G6 = 0.0
RP_G7 = 0.0
RP_G8 = 0.0
# weights of the 5th-order solution (stiffly accurate: the last row of A, then 1)
RP_M1 = RP_A81
RP_M2 = RP_A82
RP_M3 = RP_A83
RP_M4 = RP_A84
RP_M5 = RP_A85
RP_M6 = RP_A86
RP_M7 = RP_A87
RP_M8 = 1.0
# weights of the embedded 4th-order solution: the last stage's argument (the 8th row of A)
RP_MH1 = RP_A81
RP_MH2 = RP_A82
RP_MH3 = RP_A83
RP_MH4 = RP_A84
RP_MH5 = RP_A85
RP_MH6 = RP_A86
RP_MH7 = RP_A87
RP_MH8 = 0.0
# error weights E = M - MH: only the last stage, E_1 .. E_7 = 0 (checked in tests/test_rosenbrock.py)
RP_E8 = RP_M8 - RP_MH8

# --- step-size control --------------------------------------------------------------------------
SAFETY = 0.9          # fraction of the optimal step actually taken
FAC_MIN = 0.2         # largest decrease of h in one go
FAC_MAX = 5.0         # largest increase of h in one go
ERR_EXPONENT = -0.2   # RKF45: -1/(q+1) with q = 4, the order of the error estimate's lower solution
RP_ERR_EXPONENT = -0.2  # Rodas5P: -1/(q+1) with q = 4, the order of its embedded solution
# METHOD_AUTO (see integrate): |lambda| = |J33| = |d phi_ddot / d phi_dot|, the friction slope's
# eigenvalue (about 2e5 1/s while stuck). RKF45 is stable on the real axis for h |lambda| < 3.68.
AUTO_STIFF_ENTER = 2.0  # RKF45 steps with h |lambda| above this are stability-bound ...
AUTO_STIFF_EXIT = 1.0   # ... Rosenbrock steps with h |lambda| below this RKF45 could take stably
AUTO_N_SWITCH = 8       # consecutive accepted steps on the far side of a threshold to switch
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
    j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian(t, y[0], y[1], y[2], y[3], p)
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
def rosenbrock_lu(g, j10, j11, j12, j13, j30, j32, j33, lu, piv):
    """LU factors of M = g I - J (g = 1/(h gamma)) with partial pivoting, in place in lu[4, 4].

    J is :func:`jacobian`'s pattern (rows 0 and 2 are (0 1 0 0) and (0 0 0 1)). Row k of the
    factors holds the multipliers left of the diagonal and U from it on; piv[k] is the row swapped
    into place k. Returns False for a zero (or non-finite) pivot: M is singular.
    """
    lu[0, 0], lu[0, 1], lu[0, 2], lu[0, 3] = g, -1.0, 0.0, 0.0
    lu[1, 0], lu[1, 1], lu[1, 2], lu[1, 3] = -j10, g - j11, -j12, -j13
    lu[2, 0], lu[2, 1], lu[2, 2], lu[2, 3] = 0.0, 0.0, g, -1.0
    lu[3, 0], lu[3, 1], lu[3, 2], lu[3, 3] = -j30, 0.0, -j32, g - j33
    for k in range(4):
        pk = k
        big = abs(lu[k, k])
        for i in range(k + 1, 4):
            if abs(lu[i, k]) > big:
                big = abs(lu[i, k])
                pk = i
        piv[k] = pk
        if not (big > 0.0 and big < math.inf):
            return False
        if pk != k:
            for j in range(4):
                tmp = lu[k, j]
                lu[k, j] = lu[pk, j]
                lu[pk, j] = tmp
        inv = 1.0 / lu[k, k]
        for i in range(k + 1, 4):
            lu[i, k] *= inv
            for j in range(k + 1, 4):
                lu[i, j] -= lu[i, k] * lu[k, j]
    return True


@njit(cache=True, error_model="numpy", inline="always")
def lu_solve4(lu, piv, w, b0, b1, b2, b3):
    """Solve M x = b with the factors of :func:`rosenbrock_lu` (w: float64[4] scratch)."""
    w[0], w[1], w[2], w[3] = b0, b1, b2, b3
    for k in range(4):                  # the row swaps, in the order they were made
        pk = piv[k]
        if pk != k:
            tmp = w[k]
            w[k] = w[pk]
            w[pk] = tmp
    # forward substitution with the unit lower factor, then back substitution with U
    v0 = w[0]
    v1 = w[1] - lu[1, 0] * v0
    v2 = w[2] - lu[2, 0] * v0 - lu[2, 1] * v1
    v3 = w[3] - lu[3, 0] * v0 - lu[3, 1] * v1 - lu[3, 2] * v2
    x3 = v3 / lu[3, 3]
    x2 = (v2 - lu[2, 3] * x3) / lu[2, 2]
    x1 = (v1 - lu[1, 2] * x2 - lu[1, 3] * x3) / lu[1, 1]
    x0 = (v0 - lu[0, 1] * x1 - lu[0, 2] * x2 - lu[0, 3] * x3) / lu[0, 0]
    return x0, x1, x2, x3


@njit(cache=True, error_model="numpy", inline="always")
def rodas5p_attempt(t, y0, y1, y2, y3, f0, f1, f2, f3, ft3, h, lu, piv, w, p):
    """One Rodas5P attempt from (t, y), with f = f(t, y), df/dt = (0, 0, 0, ft3) and lu, piv the
    factors of I/(h gamma) - J(t, y) from :func:`rosenbrock_lu` for this h.

    Returns (y_new_0..3, err_0..3): the 5th-order solution and its difference from the embedded
    4th-order one (k8, the stiffly accurate error estimate). Seven rhs calls.
    """
    ih = 1.0 / h
    # stage 1: at (t, y), where f is known
    k10, k11, k12, k13 = lu_solve4(lu, piv, w, f0, f1, f2, f3 + h * RP_G1 * ft3)
    # stage 2
    u0 = y0 + RP_A21 * k10
    u1 = y1 + RP_A21 * k11
    u2 = y2 + RP_A21 * k12
    u3 = y3 + RP_A21 * k13
    g0, g1, g2, g3 = rhs(t + RP_T2 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C21 * k10)
    r1 = g1 + ih * (RP_C21 * k11)
    r2 = g2 + ih * (RP_C21 * k12)
    r3 = g3 + ih * (RP_C21 * k13) + h * RP_G2 * ft3
    k20, k21, k22, k23 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # stage 3
    u0 = y0 + (RP_A31 * k10 + RP_A32 * k20)
    u1 = y1 + (RP_A31 * k11 + RP_A32 * k21)
    u2 = y2 + (RP_A31 * k12 + RP_A32 * k22)
    u3 = y3 + (RP_A31 * k13 + RP_A32 * k23)
    g0, g1, g2, g3 = rhs(t + RP_T3 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C31 * k10 + RP_C32 * k20)
    r1 = g1 + ih * (RP_C31 * k11 + RP_C32 * k21)
    r2 = g2 + ih * (RP_C31 * k12 + RP_C32 * k22)
    r3 = g3 + ih * (RP_C31 * k13 + RP_C32 * k23) + h * RP_G3 * ft3
    k30, k31, k32, k33 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # stage 4
    u0 = y0 + (RP_A41 * k10 + RP_A42 * k20 + RP_A43 * k30)
    u1 = y1 + (RP_A41 * k11 + RP_A42 * k21 + RP_A43 * k31)
    u2 = y2 + (RP_A41 * k12 + RP_A42 * k22 + RP_A43 * k32)
    u3 = y3 + (RP_A41 * k13 + RP_A42 * k23 + RP_A43 * k33)
    g0, g1, g2, g3 = rhs(t + RP_T4 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C41 * k10 + RP_C42 * k20 + RP_C43 * k30)
    r1 = g1 + ih * (RP_C41 * k11 + RP_C42 * k21 + RP_C43 * k31)
    r2 = g2 + ih * (RP_C41 * k12 + RP_C42 * k22 + RP_C43 * k32)
    r3 = g3 + ih * (RP_C41 * k13 + RP_C42 * k23 + RP_C43 * k33) + h * RP_G4 * ft3
    k40, k41, k42, k43 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # stage 5
    u0 = y0 + (RP_A51 * k10 + RP_A52 * k20 + RP_A53 * k30 + RP_A54 * k40)
    u1 = y1 + (RP_A51 * k11 + RP_A52 * k21 + RP_A53 * k31 + RP_A54 * k41)
    u2 = y2 + (RP_A51 * k12 + RP_A52 * k22 + RP_A53 * k32 + RP_A54 * k42)
    u3 = y3 + (RP_A51 * k13 + RP_A52 * k23 + RP_A53 * k33 + RP_A54 * k43)
    g0, g1, g2, g3 = rhs(t + RP_T5 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C51 * k10 + RP_C52 * k20 + RP_C53 * k30 + RP_C54 * k40)
    r1 = g1 + ih * (RP_C51 * k11 + RP_C52 * k21 + RP_C53 * k31 + RP_C54 * k41)
    r2 = g2 + ih * (RP_C51 * k12 + RP_C52 * k22 + RP_C53 * k32 + RP_C54 * k42)
    r3 = g3 + ih * (RP_C51 * k13 + RP_C52 * k23 + RP_C53 * k33 + RP_C54 * k43) + h * RP_G5 * ft3
    k50, k51, k52, k53 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # stage 6
    u0 = y0 + (RP_A61 * k10 + RP_A62 * k20 + RP_A63 * k30 + RP_A64 * k40 + RP_A65 * k50)
    u1 = y1 + (RP_A61 * k11 + RP_A62 * k21 + RP_A63 * k31 + RP_A64 * k41 + RP_A65 * k51)
    u2 = y2 + (RP_A61 * k12 + RP_A62 * k22 + RP_A63 * k32 + RP_A64 * k42 + RP_A65 * k52)
    u3 = y3 + (RP_A61 * k13 + RP_A62 * k23 + RP_A63 * k33 + RP_A64 * k43 + RP_A65 * k53)
    g0, g1, g2, g3 = rhs(t + RP_T6 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C61 * k10 + RP_C62 * k20 + RP_C63 * k30 + RP_C64 * k40 + RP_C65 * k50)
    r1 = g1 + ih * (RP_C61 * k11 + RP_C62 * k21 + RP_C63 * k31 + RP_C64 * k41 + RP_C65 * k51)
    r2 = g2 + ih * (RP_C61 * k12 + RP_C62 * k22 + RP_C63 * k32 + RP_C64 * k42 + RP_C65 * k52)
    r3 = g3 + ih * (RP_C61 * k13 + RP_C62 * k23 + RP_C63 * k33 + RP_C64 * k43 + RP_C65 * k53)
    k60, k61, k62, k63 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # stage 7
    u0 = y0 + (RP_A71 * k10 + RP_A72 * k20 + RP_A73 * k30 + RP_A74 * k40 + RP_A75 * k50 +
               RP_A76 * k60)
    u1 = y1 + (RP_A71 * k11 + RP_A72 * k21 + RP_A73 * k31 + RP_A74 * k41 + RP_A75 * k51 +
               RP_A76 * k61)
    u2 = y2 + (RP_A71 * k12 + RP_A72 * k22 + RP_A73 * k32 + RP_A74 * k42 + RP_A75 * k52 +
               RP_A76 * k62)
    u3 = y3 + (RP_A71 * k13 + RP_A72 * k23 + RP_A73 * k33 + RP_A74 * k43 + RP_A75 * k53 +
               RP_A76 * k63)
    g0, g1, g2, g3 = rhs(t + RP_T7 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C71 * k10 + RP_C72 * k20 + RP_C73 * k30 + RP_C74 * k40 + RP_C75 * k50 +
                    RP_C76 * k60)
    r1 = g1 + ih * (RP_C71 * k11 + RP_C72 * k21 + RP_C73 * k31 + RP_C74 * k41 + RP_C75 * k51 +
                    RP_C76 * k61)
    r2 = g2 + ih * (RP_C71 * k12 + RP_C72 * k22 + RP_C73 * k32 + RP_C74 * k42 + RP_C75 * k52 +
                    RP_C76 * k62)
    r3 = g3 + ih * (RP_C71 * k13 + RP_C72 * k23 + RP_C73 * k33 + RP_C74 * k43 + RP_C75 * k53 +
                    RP_C76 * k63)
    k70, k71, k72, k73 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # stage 8
    u0 = y0 + (RP_A81 * k10 + RP_A82 * k20 + RP_A83 * k30 + RP_A84 * k40 + RP_A85 * k50 +
               RP_A86 * k60 + RP_A87 * k70)
    u1 = y1 + (RP_A81 * k11 + RP_A82 * k21 + RP_A83 * k31 + RP_A84 * k41 + RP_A85 * k51 +
               RP_A86 * k61 + RP_A87 * k71)
    u2 = y2 + (RP_A81 * k12 + RP_A82 * k22 + RP_A83 * k32 + RP_A84 * k42 + RP_A85 * k52 +
               RP_A86 * k62 + RP_A87 * k72)
    u3 = y3 + (RP_A81 * k13 + RP_A82 * k23 + RP_A83 * k33 + RP_A84 * k43 + RP_A85 * k53 +
               RP_A86 * k63 + RP_A87 * k73)
    g0, g1, g2, g3 = rhs(t + RP_T8 * h, u0, u1, u2, u3, p)
    r0 = g0 + ih * (RP_C81 * k10 + RP_C82 * k20 + RP_C83 * k30 + RP_C84 * k40 + RP_C85 * k50 +
                    RP_C86 * k60 + RP_C87 * k70)
    r1 = g1 + ih * (RP_C81 * k11 + RP_C82 * k21 + RP_C83 * k31 + RP_C84 * k41 + RP_C85 * k51 +
                    RP_C86 * k61 + RP_C87 * k71)
    r2 = g2 + ih * (RP_C81 * k12 + RP_C82 * k22 + RP_C83 * k32 + RP_C84 * k42 + RP_C85 * k52 +
                    RP_C86 * k62 + RP_C87 * k72)
    r3 = g3 + ih * (RP_C81 * k13 + RP_C82 * k23 + RP_C83 * k33 + RP_C84 * k43 + RP_C85 * k53 +
                    RP_C86 * k63 + RP_C87 * k73)
    k80, k81, k82, k83 = lu_solve4(lu, piv, w, r0, r1, r2, r3)
    # y_new = y + sum_i M_i k_i (stiffly accurate: stage 8's argument plus k8); error E8 k8
    n0 = y0 + (RP_M1 * k10 + RP_M2 * k20 + RP_M3 * k30 + RP_M4 * k40 + RP_M5 * k50 + RP_M6 * k60 +
               RP_M7 * k70 + RP_M8 * k80)
    n1 = y1 + (RP_M1 * k11 + RP_M2 * k21 + RP_M3 * k31 + RP_M4 * k41 + RP_M5 * k51 + RP_M6 * k61 +
               RP_M7 * k71 + RP_M8 * k81)
    n2 = y2 + (RP_M1 * k12 + RP_M2 * k22 + RP_M3 * k32 + RP_M4 * k42 + RP_M5 * k52 + RP_M6 * k62 +
               RP_M7 * k72 + RP_M8 * k82)
    n3 = y3 + (RP_M1 * k13 + RP_M2 * k23 + RP_M3 * k33 + RP_M4 * k43 + RP_M5 * k53 + RP_M6 * k63 +
               RP_M7 * k73 + RP_M8 * k83)
    return n0, n1, n2, n3, RP_E8 * k80, RP_E8 * k81, RP_E8 * k82, RP_E8 * k83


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


@njit(cache=True, error_model="numpy", inline="always")
def step_factor(err, exponent):
    """The step-size controller both steppers use: h_new = h * step_factor(err, exponent).

    err: the scaled error norm of the attempt (accepted if <= 1); exponent: -1/(q+1), q the order
    of the method's embedded (lower-order) solution. A non-finite err shrinks h by FAC_MIN.
    """
    if not math.isfinite(err):
        return FAC_MIN
    if err == 0.0:
        return FAC_MAX
    return min(FAC_MAX, max(FAC_MIN, SAFETY * err ** exponent))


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
              stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0, sample_dt, samples):
    """Integrate from t = 0 to t_end; fill obs, the peak ring buffers, y_final and samples.

    method: METHOD_RKF45, METHOD_RODAS or METHOD_AUTO. h_init <= 0 picks a first step from the
    initial slope. samples: float64[n, 4] filled at t = sample_t0 + k sample_dt (n = 0 for none).
    Returns a STATUS_* code; obs[O_T_FINAL] and y_final hold where it stopped.

    METHOD_AUTO starts explicit and, after every accepted step, takes |lambda| = |J33| from the
    Jacobian at the new point (the friction slope's eigenvalue, ~2e5 1/s while stuck; skipped after
    an explicit step at h_max, since Rodas5P is capped there too): it switches
    to Rodas5P once AUTO_N_SWITCH consecutive RKF45 steps had h |lambda| > AUTO_STIFF_ENTER (they are
    stability-bound: RKF45's real stability interval ends at -3.68), and back to RKF45 once as many
    Rodas5P steps had h |lambda| < AUTO_STIFF_EXIT (RKF45 could take them stably). Both steppers
    share the controller (step_factor), the error norm, the observers and the dense output.
    """
    _init_obs(obs)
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
    # Rosenbrock state: LU factors of I/(h gamma) - J, the Jacobian at (t, s0) once per point
    stiff = method == METHOD_RODAS
    exponent = RP_ERR_EXPONENT if stiff else ERR_EXPONENT
    lu = np.empty((4, 4))
    piv = np.zeros(4, dtype=np.int64)
    w = np.empty(4)
    have_jac = False
    j10 = j11 = j12 = j13 = j30 = j32 = j33 = ft3 = 0.0
    n_ros = 0
    n_switch = 0
    streak = 0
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
        if stiff:
            if not have_jac:   # once per point: a rejection retries from the same (t, y)
                j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian(t, s0[0], s0[1], s0[2], s0[3], p)
                have_jac = True
            if not rosenbrock_lu(1.0 / (h * RP_GAMMA), j10, j11, j12, j13, j30, j32, j33, lu, piv):
                status = STATUS_SINGULAR
                break
            n0, n1, n2, n3, e0, e1, e2, e3 = rodas5p_attempt(
                t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], ft3, h, lu, piv, w, p)
            n_rhs += 7
        else:
            n0, n1, n2, n3, e0, e1, e2, e3 = rkf45_attempt(
                t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], h, p)
            n_rhs += 5
        err = error_norm(e0, e1, e2, e3, s0[0], s0[1], s0[2], s0[3], n0, n1, n2, n3, rtol, atol)
        if not err <= 1.0:   # rejected, also when err is inf/NaN (then h shrinks by FAC_MIN)
            n_rej += 1
            h *= step_factor(err, exponent)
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
        if stiff:
            n_ros += 1
        obs[O_H_MIN] = min(obs[O_H_MIN], h)
        obs[O_H_MAX] = max(obs[O_H_MAX], h)
        if t + h >= t_transient:   # observe's own first test, here to spare the call
            observe(t, h, s0, d0, s1, d1, p, t_transient, stick_thr, obs, peaks_x, peaks_pd)
        if k_sample < samples.shape[0]:
            k_sample = _sample(t, h, s0, d0, s1, d1, last, sample_t0, sample_dt, samples, k_sample)
        t = t_new
        for c in range(4):
            s0[c] = s1[c]
            d0[c] = d1[c]
        have_jac = False
        if method == METHOD_AUTO:   # stiffness from the Jacobian at the new point (docstring)
            far = False
            if stiff:   # the next attempt's Jacobian, and |lambda| from it
                j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian(t, s0[0], s0[1], s0[2], s0[3], p)
                have_jac = True
                far = h * abs(j33) < AUTO_STIFF_EXIT
            elif h < h_max:   # (an explicit step at the cap gains nothing from switching)
                # only J33 is kept, so the compiler drops the rest of the Jacobian here
                _, _, _, _, _, _, lam, _ = jacobian(t, s0[0], s0[1], s0[2], s0[3], p)
                far = h * abs(lam) > AUTO_STIFF_ENTER
            streak = streak + 1 if far else 0
            if streak >= AUTO_N_SWITCH:
                stiff = not stiff
                exponent = RP_ERR_EXPONENT if stiff else ERR_EXPONENT
                streak = 0
                n_switch += 1
        # next step size; no growth right after a rejection
        fac = step_factor(err, exponent)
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
    obs[O_N_ROSENBROCK] = n_ros
    obs[O_N_SWITCHES] = n_switch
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


@njit(cache=True, error_model="numpy")
def rodas_fixed(p, y_init, t_end, n_steps, out, out_err):
    """Fixed-step Rodas5P from t = 0 (tests of the step and its order): the end state in out,
    the last step's error estimate (k8) in out_err. Returns STATUS_OK or STATUS_SINGULAR."""
    lu = np.empty((4, 4))
    piv = np.zeros(4, dtype=np.int64)
    w = np.empty(4)
    h = t_end / n_steps
    y0, y1, y2, y3 = y_init[0], y_init[1], y_init[2], y_init[3]
    e0 = e1 = e2 = e3 = 0.0
    for i in range(n_steps):
        t = i * h
        f0, f1, f2, f3 = rhs(t, y0, y1, y2, y3, p)
        j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian(t, y0, y1, y2, y3, p)
        if not rosenbrock_lu(1.0 / (h * RP_GAMMA), j10, j11, j12, j13, j30, j32, j33, lu, piv):
            return STATUS_SINGULAR
        y0, y1, y2, y3, e0, e1, e2, e3 = rodas5p_attempt(
            t, y0, y1, y2, y3, f0, f1, f2, f3, ft3, h, lu, piv, w, p)
    out[0], out[1], out[2], out[3] = y0, y1, y2, y3
    out_err[0], out_err[1], out_err[2], out_err[3] = e0, e1, e2, e3
    return STATUS_OK

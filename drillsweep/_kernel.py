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
* :func:`observe` — the streaming observers over the analysis window, exact on the cubic Hermite
  dense output of each step (extrema of x, x_dot, phi_dot, twist and gap, peaks, stick and
  contact-loss sets: flags, times, episodes); any stepper that gives end values and slopes reuses it.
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
STATUS_NO_RETURN = 5        # (return_map) t_max passed before the requested lobe passage

# --- methods ------------------------------------------------------------------------------------
METHOD_RKF45 = 0    # explicit Runge-Kutta-Fehlberg 4(5) throughout
METHOD_RODAS = 1    # linearly implicit Rodas5P throughout
METHOD_AUTO = 2     # RKF45 while not stiff, Rodas5P while stiff (see the AUTO_* thresholds)

# --- observer vector layout (float64[N_OBS]) ----------------------------------------------------
# Everything over the window is taken on the cubic Hermite dense output of each accepted step
# (from the end values and slopes), not only at the step ends: see observe().
O_X_MAX = 0          # max x over the window [m] (local maxima refined)
O_X_MIN = 1          # min x [m]
O_XD_MAX = 2         # max x_dot [m/s]
O_XD_MIN = 3         # min x_dot [m/s]
O_PD_MAX = 4         # max phi_dot [rad/s]
O_PD_MIN = 5         # min phi_dot [rad/s]
O_TW_MAX = 6         # max twist phi_mr - phi [rad]
O_TW_MIN = 7         # min twist [rad]
O_TW_INT = 8         # integral of twist over the window [rad·s]
O_STICK_TIME = 9     # time with |phi_dot| < stick threshold [s] (measured on the dense output)
O_LOSS_TIME = 10     # time with g < -eta (no contact) [s] (measured on the dense output)
O_STICK_FLAG = 11    # 1 if |phi_dot| < threshold at some time of the window (dense output)
O_BOUNCE_FLAG = 12   # 1 if g < -eta at some time of the window (dense output)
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
O_G_MIN = 26         # min of the gap g = x - s_0 sin(n_b phi) over the window [m]
O_G_MAX = 27         # max of the gap g [m]
O_N_STICK = 28       # stick episodes: maximal stretches of |phi_dot| < threshold meeting the window
O_N_LOSS = 29        # contact-loss episodes: maximal stretches of g < -eta meeting the window
O_N_SECTION = 30     # lobe-passage section crossings in the window (all, not only the stored ones)
O_LYAP_SUM = 31      # sum of the tangent's log growth over the window [1] (exponent = sum / window)
O_N_CROSSED = 32     # lobe passages since t = 0 (with settle: the buffer they go into)
O_T_WINDOW0 = 33     # start of the analysis window [s]: t_transient, or where the run settled
O_SETTLED = 34       # 1 if the run stopped early on a periodic orbit (settle), else 0
O_PERIOD = 35        # with settle: the period found [lobe passages] (0 none)
N_OBS = 36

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


# --- observers on the dense output --------------------------------------------------------------
# Within an accepted step [t0, t0 + h] every component is the cubic Hermite interpolant H(theta),
# theta = (t - t0)/h in [0, 1], from its end values and slopes (the dense output; a Rosenbrock
# stepper that provides the same end data reuses observe() unchanged). The observers are exact on
# it: extrema from the roots of the quadratic H', stick time from the roots of H = +-threshold.
# The gap g(theta) = X(theta) - s_0 sin(n_b PHI(theta)), with X and PHI the interpolants of x and
# phi, is not a polynomial; see _gap_scan for how its extrema and level crossings are found.

ROOT_ITERATIONS = 60   # safeguarded Newton: bisection alone would shrink [0, 1] to 1e-18
ROOT_TOL = 1e-14       # a root in theta is accepted when the Newton update is below this
GAP_PIECE = 0.25 * math.pi   # largest advance of n_b phi on one piece of the gap scan [rad]
GAP_MAX_PIECES = 100_000     # bound on the pieces of one step (only with absurd step sizes)


@njit(cache=True, error_model="numpy", inline="always")
def hermite_slope(theta, h, a, da, b, db):
    """d/dtheta of the cubic Hermite interpolant of :func:`hermite` (h times the time slope)."""
    t2 = theta * theta
    return (6.0 * (t2 - theta) * (a - b) + (3.0 * t2 - 4.0 * theta + 1.0) * h * da
            + (3.0 * t2 - 2.0 * theta) * h * db)


@njit(cache=True, error_model="numpy", inline="always")
def hermite_curvature(theta, h, a, da, b, db):
    """d²/dtheta² of the cubic Hermite interpolant of :func:`hermite`."""
    return ((12.0 * theta - 6.0) * (a - b) + (6.0 * theta - 4.0) * h * da
            + (6.0 * theta - 2.0) * h * db)


@njit(cache=True, error_model="numpy", inline="always")
def hermite_integral(s, h, a, da, b, db):
    """Integral over theta in [s, 1] of the cubic Hermite interpolant of :func:`hermite`."""
    if s == 0.0:
        return 0.5 * (a + b) + h * (da - db) / 12.0
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    # antiderivatives of the four basis polynomials: F(1) - F(s)
    return (a * (0.5 - (0.5 * s4 - s3 + s)) + h * da * (1.0 / 12.0 - (0.25 * s4 - s3 * 2.0 / 3.0
                                                                       + 0.5 * s2))
            + b * (0.5 - (-0.5 * s4 + s3)) + h * db * (-1.0 / 12.0 - (0.25 * s4 - s3 / 3.0)))


@njit(cache=True, error_model="numpy", inline="always")
def hermite_critical(h, a, da, b, db):
    """(n, theta_1, theta_2): the n in {0, 1, 2} interior extrema of the cubic Hermite interpolant.

    theta_1 < theta_2. The first is a maximum if da > 0, else a minimum; a second one is of the
    other kind. One extremum when the end slopes change sign (da > 0 >= db or da < 0 <= db; as in
    :func:`hermite_extremum`); two when they have the same sign and the slope H' (a quadratic)
    dips through zero in between: its vertex lies in (0, 1) with the opposite sign. A slope that
    is exactly 0 at theta = 0 belongs to the previous step.
    """
    if (da > 0.0 and db <= 0.0) or (da < 0.0 and db >= 0.0):
        theta, _ = hermite_extremum(h, a, da, b, db)
        return 1, theta, 2.0
    if da * db > 0.0:
        qa = 6.0 * (a - b) + 3.0 * h * (da + db)
        qb = -6.0 * (a - b) - 4.0 * h * da - 2.0 * h * db
        qc = h * da
        # vertex -qb/(2 qa) in (0, 1), and H' there of the opposite sign to qc (qa qc > 0, disc > 0)
        if qa * qc > 0.0 and -qb * qa > 0.0 and abs(qb) < 2.0 * abs(qa):
            disc = qb * qb - 4.0 * qa * qc
            if disc > 0.0:
                sq = math.sqrt(disc)
                q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)   # stable roots
                r1 = q / qa
                r2 = qc / q
                lo = min(r1, r2)
                hi = max(r1, r2)
                if 0.0 < lo and hi < 1.0:
                    return 2, lo, hi
    return 0, 2.0, 2.0


@njit(cache=True, error_model="numpy", inline="always")
def _interior_extrema(t0, h, t_transient, a, da, b, db):
    """(v_min, v_max): the interior local minimum and maximum of one component's interpolant on
    the step [t0, t0 + h] that lie in the window (a cubic has at most one of each); +inf / -inf
    where there is none."""
    v_min = math.inf
    v_max = -math.inf
    n, th1, th2 = hermite_critical(h, a, da, b, db)
    if n >= 1 and t0 + th1 * h >= t_transient:
        v = hermite(th1, h, a, da, b, db)
        if da > 0.0:
            v_max = v
        else:
            v_min = v
    if n == 2 and t0 + th2 * h >= t_transient:
        v = hermite(th2, h, a, da, b, db)
        if da > 0.0:
            v_min = v
        else:
            v_max = v
    return v_min, v_max


@njit(cache=True, error_model="numpy", inline="always")
def _newton_in_bracket(theta, f, df, lo, hi, neg_lo):
    """One step of the safeguarded Newton iteration of :func:`_hermite_root` and
    :func:`_gap_root`: shrink the bracket [lo, hi] by theta (f = f(theta), neg_lo: the sign of f
    at the bracket's lower end), then Newton, or bisection when Newton leaves the bracket.
    Returns (next theta, lo, hi)."""
    if (f < 0.0) == neg_lo:
        lo = theta
    else:
        hi = theta
    new = theta - f / df
    if not lo < new < hi:
        new = 0.5 * (lo + hi)
    return new, lo, hi


@njit(cache=True, error_model="numpy")
def _hermite_root(lo, hi, f_lo, target, h, a, da, b, db):
    """theta in [lo, hi] where the interpolant crosses target (H - target changes sign on the
    bracket, f_lo = H(lo) - target): safeguarded Newton, a step leaving the bracket bisects."""
    neg_lo = f_lo < 0.0
    theta = 0.5 * (lo + hi)
    for _ in range(ROOT_ITERATIONS):
        f = hermite(theta, h, a, da, b, db) - target
        if f == 0.0:
            return theta
        new, lo, hi = _newton_in_bracket(theta, f, hermite_slope(theta, h, a, da, b, db), lo, hi,
                                         neg_lo)
        if abs(new - theta) <= ROOT_TOL:
            return new
        theta = new
    return theta


@njit(cache=True, error_model="numpy")
def _stick_scan(s, h, a, da, b, db, thr):
    """(measure, entries) of the stuck set {theta in [s, 1]: |H(theta)| < thr} of phi_dot.

    Between its interior extrema the cubic H is monotone, so on each such segment the set is one
    interval whose ends are where H = -thr or H = +thr (:func:`_hermite_root`). entries counts the
    segments where the set starts inside, i.e. entries into it after s.
    """
    n, c1, c2 = hermite_critical(h, a, da, b, db)
    if n >= 1 and not s < c1 < 1.0:      # keep the extrema inside (s, 1), in order
        c1 = c2
        n -= 1
    if n == 2 and not s < c2 < 1.0:
        n = 1
    if n == 1 and not s < c1 < 1.0:
        n = 0
    meas = 0.0
    entries = 0
    l = s
    pl = a if s == 0.0 else hermite(s, h, a, da, b, db)
    for k in range(n + 1):
        if k < n:
            r = c1 if k == 0 else c2
            pr = hermite(r, h, a, da, b, db)
        else:
            r = 1.0
            pr = b
        if pl < pr:                        # increasing: enters at -thr, leaves at +thr
            if pr > -thr and pl < thr:
                lo = l if pl > -thr else _hermite_root(l, r, pl + thr, -thr, h, a, da, b, db)
                hi = r if pr < thr else _hermite_root(l, r, pl - thr, thr, h, a, da, b, db)
            else:
                lo = hi = l
        elif pl > pr:                      # decreasing: enters at +thr, leaves at -thr
            if pl > -thr and pr < thr:
                lo = l if pl < thr else _hermite_root(l, r, pl - thr, thr, h, a, da, b, db)
                hi = r if pr > -thr else _hermite_root(l, r, pl + thr, -thr, h, a, da, b, db)
            else:
                lo = hi = l
        else:
            lo = l
            hi = r if abs(pl) < thr else l
        if hi > lo:
            meas += hi - lo
            if not abs(pl) < thr:
                entries += 1
        l = r
        pl = pr
    return meas, entries


@njit(cache=True, error_model="numpy", inline="always")
def _gap_eval(theta, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b):
    """(g, dg/dtheta, d²g/dtheta²) on the dense output: g = X - s_0 sin(n_b PHI)."""
    x = hermite(theta, h, xa, dxa, xb, dxb)
    x1 = hermite_slope(theta, h, xa, dxa, xb, dxb)
    x2 = hermite_curvature(theta, h, xa, dxa, xb, dxb)
    ph = hermite(theta, h, pa, dpa, pb, dpb)
    ph1 = hermite_slope(theta, h, pa, dpa, pb, dpb)
    ph2 = hermite_curvature(theta, h, pa, dpa, pb, dpb)
    sn = math.sin(n_b * ph)
    cs = math.cos(n_b * ph)
    g1 = x1 - s_0 * n_b * cs * ph1
    g2 = x2 - s_0 * n_b * (cs * ph2 - n_b * sn * ph1 * ph1)
    return x - s_0 * sn, g1, g2


@njit(cache=True, error_model="numpy")
def _gap_root(mode, lo, hi, f_lo, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b, eta):
    """theta in [lo, hi] where f changes sign, f_lo = f(lo): mode 0, f = g + eta (a contact-loss
    boundary); mode 1, f = dg/dtheta (an extremum of g). Safeguarded Newton as _hermite_root."""
    neg_lo = f_lo < 0.0
    theta = 0.5 * (lo + hi)
    for _ in range(ROOT_ITERATIONS):
        g, g1, g2 = _gap_eval(theta, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b)
        if mode == 0:
            f, df = g + eta, g1
        else:
            f, df = g1, g2
        if f == 0.0:
            return theta
        new, lo, hi = _newton_in_bracket(theta, f, df, lo, hi, neg_lo)
        if abs(new - theta) <= ROOT_TOL:
            return new
        theta = new
    return theta


@njit(cache=True, error_model="numpy")
def _gap_scan(s, n_pieces, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b, eta):
    """(g_min, g_max, measure, entries) of the gap on theta in [s, 1]; measure and entries of the
    contact-loss set {g < -eta} (entries: where it starts after s).

    A documented fixed subdivision with refinement: [s, 1] is cut into n_pieces equal pieces
    (the caller takes enough for n_b phi to advance by at most GAP_PIECE = pi/4 on each, so that
    sin(n_b phi) has at most one extremum per piece however long the step). On a piece, g and
    dg/dtheta at both ends give a cubic model of g; an extremum of g is bracketed where dg/dtheta
    changes sign between the ends, or, when the model's slope dips through zero in between (two
    extrema), by the exact slope at the model's inflection point. Each bracketed extremum, and each
    crossing of g = -eta between consecutive extrema (where g is monotone), is then located on the
    exact g by safeguarded Newton iterations (_gap_root), so the results are exact to round-off.
    The model only decides where to look: a pair of extrema it does not see has an excursion
    below the model's error, s_0 (n_b dphi)^4/384 <= 1e-3 s_0 per piece, and far less for the
    usual steps (n_b dphi ~ 0.1 rad: 3e-7 s_0).
    """
    g_min = math.inf
    g_max = -math.inf
    meas = 0.0
    entries = 0
    a = s
    ga, g1a, _ = _gap_eval(a, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b)
    g_min = min(g_min, ga)
    g_max = max(g_max, ga)
    for i in range(1, n_pieces + 1):
        b = 1.0 if i == n_pieces else s + (1.0 - s) * i / n_pieces
        gb, g1b, _ = _gap_eval(b, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b)
        nc = 0
        c1 = b
        c2 = b
        if g1a * g1b < 0.0:
            c1 = _gap_root(1, a, b, g1a, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b, eta)
            nc = 1
        elif g1a * g1b > 0.0:
            w = b - a                      # cubic model of g on the piece, slope qa u² + qb u + qc
            qa = 6.0 * (ga - gb) + 3.0 * w * (g1a + g1b)
            qb = -6.0 * (ga - gb) - 4.0 * w * g1a - 2.0 * w * g1b
            qc = w * g1a
            if (qa * qc > 0.0 and -qb * qa > 0.0 and abs(qb) < 2.0 * abs(qa)
                    and qb * qb - 4.0 * qa * qc > 0.0):
                v = a - 0.5 * qb / qa * w
                _, g1v, _ = _gap_eval(v, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b)
                if g1v * g1a < 0.0:
                    c1 = _gap_root(1, a, v, g1a, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b,
                                   eta)
                    c2 = _gap_root(1, v, b, g1v, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b,
                                   eta)
                    nc = 2
        # monotone segments a -> c1 -> c2 -> b
        l = a
        gl = ga
        for k in range(nc + 1):
            if k < nc:
                r = c1 if k == 0 else c2
                gr, _, _ = _gap_eval(r, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b)
            else:
                r = b
                gr = gb
            g_min = min(g_min, gr)
            g_max = max(g_max, gr)
            in_l = gl < -eta
            in_r = gr < -eta
            if in_l and in_r:
                meas += r - l
            elif in_l or in_r:
                c = _gap_root(0, l, r, gl + eta, h, xa, dxa, xb, dxb, pa, dpa, pb, dpb, s_0, n_b,
                              eta)
                if in_l:
                    meas += c - l
                else:
                    meas += r - c
                    entries += 1
            l = r
            gl = gr
        a = b
        ga = gb
        g1a = g1b
    return g_min, g_max, meas, entries


@njit(cache=True, error_model="numpy")
def observe(t0, h, s0, d0, s1, d1, p, t_transient, stick_thr, obs, peaks_x, peaks_pd):
    """Fold the accepted step [t0, t0 + h] into the observers (window t >= t_transient).

    s0, s1: states (x, x_dot, phi, phi_dot) at both ends; d0, d1: their time derivatives. All
    observers are exact on the step's cubic Hermite dense output over the part of the step in the
    window: extrema of x, x_dot, phi_dot, the twist and the gap g; the stick set |phi_dot| < thr and
    the contact-loss set g < -eta (flags, measures, episodes); the integral of the twist. Cheap
    bounds decide first whether a step can change the gap's extrema or cross a threshold at all;
    only those steps are scanned.
    """
    # inputs first, so that these five arrays cost no reference counting (module docstring)
    x0, xd0, phi0, pd0 = s0[0], s0[1], s0[2], s0[3]
    x1, xd1, phi1, pd1 = s1[0], s1[1], s1[2], s1[3]
    dx0, dxd0, dphi0, dpd0 = d0[0], d0[1], d0[2], d0[3]
    dx1, dxd1, dphi1, dpd1 = d1[0], d1[1], d1[2], d1[3]
    phi_mr0, omega, s_0, n_b, eta = p[P_PHI_MR0], p[P_OMEGA], p[P_S_0], p[P_N_B], p[P_ETA]
    t1 = t0 + h
    if t1 < t_transient:
        return
    opening = obs[O_WINDOW] == 0.0     # the first step that reaches the window
    if t0 < t_transient:               # the window starts inside the step, at theta = s
        s = (t_transient - t0) / h
        dt_in = t1 - t_transient
    else:
        s = 0.0
        dt_in = t1 - t0                # not h: these differences add up to the window exactly
    tw0 = phi_mr0 + omega * t0 - phi0
    tw1 = phi_mr0 + omega * t1 - phi1
    dtw0 = omega - dphi0
    dtw1 = omega - dphi1
    sin0 = math.sin(n_b * phi0)
    sin1 = math.sin(n_b * phi1)
    g1 = x1 - s_0 * sin1
    # values where the window part of the step starts
    if s == 0.0:
        xs, xds, pds, tws, phis, gs = x0, xd0, pd0, tw0, phi0, x0 - s_0 * sin0
    else:
        xs = hermite(s, h, x0, dx0, x1, dx1)
        xds = hermite(s, h, xd0, dxd0, xd1, dxd1)
        pds = hermite(s, h, pd0, dpd0, pd1, dpd1)
        tws = hermite(s, h, tw0, dtw0, tw1, dtw1)
        phis = hermite(s, h, phi0, dphi0, phi1, dphi1)
        gs = xs - s_0 * math.sin(n_b * phis)
    if opening:
        _extrema(obs, xs, xds, pds, tws)
        obs[O_G_MIN] = min(obs[O_G_MIN], gs)
        obs[O_G_MAX] = max(obs[O_G_MAX], gs)
    _extrema(obs, x1, xd1, pd1, tw1)
    obs[O_G_MIN] = min(obs[O_G_MIN], g1)
    obs[O_G_MAX] = max(obs[O_G_MAX], g1)
    if dt_in <= 0.0:                   # the step only touches the window at its end
        return
    # interior extrema of x, x_dot, phi_dot and the twist; maxima of x and phi_dot are also peaks
    x_lo, x_hi = _interior_extrema(t0, h, t_transient, x0, dx0, x1, dx1)
    if x_hi > -math.inf:
        obs[O_X_MAX] = max(obs[O_X_MAX], x_hi)
        _push_peak(peaks_x, int(obs[O_N_PEAKS_X]), x_hi)
        obs[O_N_PEAKS_X] += 1.0
        obs[O_X_PEAK_MAX] = max(obs[O_X_PEAK_MAX], x_hi)
    obs[O_X_MIN] = min(obs[O_X_MIN], x_lo)
    v_lo, v_hi = _interior_extrema(t0, h, t_transient, xd0, dxd0, xd1, dxd1)
    obs[O_XD_MAX] = max(obs[O_XD_MAX], v_hi)
    obs[O_XD_MIN] = min(obs[O_XD_MIN], v_lo)
    pd_lo, pd_hi = _interior_extrema(t0, h, t_transient, pd0, dpd0, pd1, dpd1)
    if pd_hi > -math.inf:
        obs[O_PD_MAX] = max(obs[O_PD_MAX], pd_hi)
        _push_peak(peaks_pd, int(obs[O_N_PEAKS_PD]), pd_hi)
        obs[O_N_PEAKS_PD] += 1.0
        obs[O_PD_PEAK_MAX] = max(obs[O_PD_PEAK_MAX], pd_hi)
    obs[O_PD_MIN] = min(obs[O_PD_MIN], pd_lo)
    v_lo, v_hi = _interior_extrema(t0, h, t_transient, tw0, dtw0, tw1, dtw1)
    obs[O_TW_MAX] = max(obs[O_TW_MAX], v_hi)
    obs[O_TW_MIN] = min(obs[O_TW_MIN], v_lo)
    obs[O_TW_INT] += h * hermite_integral(s, h, tw0, dtw0, tw1, dtw1)
    # stick set |phi_dot| < thr: none, all of the step, or scanned
    p_lo = min(pds, pd1, pd_lo)
    p_hi = max(pds, pd1, pd_hi)
    if p_lo < stick_thr and p_hi > -stick_thr:
        if p_lo > -stick_thr and p_hi < stick_thr:
            obs[O_STICK_TIME] += dt_in
            entries = 0
        else:
            meas, entries = _stick_scan(s, h, pd0, dpd0, pd1, dpd1, stick_thr)
            obs[O_STICK_TIME] += meas * h
        if opening and abs(pds) < stick_thr:
            entries += 1                   # an episode under way when the window opens
        if entries > 0:
            obs[O_N_STICK] += entries
            obs[O_STICK_FLAG] = 1.0
    # gap: a cheap bound [g_lo, g_hi] on [s, 1]: g lies within L² max|g''| / 8 of its chord
    # between the window start and the step end (L = 1 - s), with |g''| bounded from the end
    # values of X'' and PHI'' (linear in theta) and of PHI' (quadratic): no trigonometry
    x2 = max(abs(-6.0 * (x0 - x1) - 4.0 * h * dx0 - 2.0 * h * dx1),
             abs(6.0 * (x0 - x1) + 2.0 * h * dx0 + 4.0 * h * dx1))
    f2 = max(abs(-6.0 * (phi0 - phi1) - 4.0 * h * dphi0 - 2.0 * h * dphi1),
             abs(6.0 * (phi0 - phi1) + 2.0 * h * dphi0 + 4.0 * h * dphi1))
    f1 = (max(abs(h * dphi0), abs(h * dphi1))
          + abs(12.0 * (phi0 - phi1) + 6.0 * h * (dphi0 + dphi1)) * 0.125)
    dev = (1.0 - s) * (1.0 - s) * 0.125 * (x2 + s_0 * n_b * (f2 + n_b * f1 * f1))
    g_lo = min(gs, g1) - dev
    g_hi = max(gs, g1) + dev
    crossing = g_lo < -eta and g_hi >= -eta
    if g_hi < -eta:                        # no contact in all of the step
        obs[O_LOSS_TIME] += dt_in
        if opening:
            obs[O_N_LOSS] += 1.0
            obs[O_BOUNCE_FLAG] = 1.0
    if crossing or g_lo < obs[O_G_MIN] or g_hi > obs[O_G_MAX]:
        # pieces: n_b phi advances by at most GAP_PIECE on each (phi's range, thrice if it turns)
        ph_lo, ph_hi = _interior_extrema(t0, h, t_transient, phi0, dphi0, phi1, dphi1)
        variation = max(phis, phi1, ph_hi) - min(phis, phi1, ph_lo)
        if ph_lo != math.inf or ph_hi != -math.inf:
            variation *= 3.0
        n_pieces = min(1 + int(n_b * variation / GAP_PIECE), GAP_MAX_PIECES)
        gmin, gmax, meas, entries = _gap_scan(s, n_pieces, h, x0, dx0, x1, dx1, phi0, dphi0,
                                              phi1, dphi1, s_0, n_b, eta)
        obs[O_G_MIN] = min(obs[O_G_MIN], gmin)
        obs[O_G_MAX] = max(obs[O_G_MAX], gmax)
        if crossing:
            obs[O_LOSS_TIME] += meas * h
            if opening and gs < -eta:
                entries += 1               # an episode under way when the window opens
            if entries > 0:
                obs[O_N_LOSS] += entries
                obs[O_BOUNCE_FLAG] = 1.0
    obs[O_WINDOW] += dt_in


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
        theta = _hermite_root(0.0, 1.0, phi0 - target, target, h, phi0, pd0, phi1, pd1)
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
def fundamental_step(t0, h, s0, d0, s1, d1, p, fund, work):
    """fund <- exp(Omega) fund over the accepted step [t0, t0 + h]: the 4th-order Magnus step of
    :func:`tangent` on the whole 4x4 fundamental matrix, without renormalisation.
    ``work``: float64[7, 4, 4] scratch."""
    a1, a2, om, ex, w1, w2, prod = work[0], work[1], work[2], work[3], work[4], work[5], work[6]
    _jacobian_at(0.5 - SQRT3_6, t0 + (0.5 - SQRT3_6) * h, h, s0, d0, s1, d1, p, a1)
    _jacobian_at(0.5 + SQRT3_6, t0 + (0.5 + SQRT3_6) * h, h, s0, d0, s1, d1, p, a2)
    _matmul(a2, a1, w1)
    _matmul(a1, a2, w2)
    for i in range(4):
        for j in range(4):
            om[i, j] = 0.5 * h * (a1[i, j] + a2[i, j]) + SQRT3_12 * h * h * (w1[i, j] - w2[i, j])
    expm4(om, ex, w1, w2)
    _matmul(ex, fund, prod)
    for i in range(4):
        for j in range(4):
            fund[i, j] = prod[i, j]


@njit(cache=True, error_model="numpy")
def _init_obs(obs):
    inf = np.inf
    for i in range(N_OBS):
        obs[i] = 0.0
    for i in (O_X_MAX, O_XD_MAX, O_PD_MAX, O_TW_MAX, O_X_PEAK_MAX, O_PD_PEAK_MAX, O_G_MAX):
        obs[i] = -inf
    for i in (O_X_MIN, O_XD_MIN, O_PD_MIN, O_TW_MIN, O_H_MIN, O_G_MIN):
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


@njit(cache=True, error_model="numpy", nogil=True)
def integrate(method, p, y_init, t_end, t_transient, rtol, atol, h_max, h_init, max_steps,
              stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0, sample_dt, samples,
              sections, lyap_blocks, obs_half, settle, settle_buf):
    """Integrate from t = 0 to t_end; fill obs, the peak ring buffers, y_final and samples.

    method: METHOD_RKF45, METHOD_RODAS or METHOD_AUTO. h_init <= 0 picks a first step from the
    initial slope. samples: float64[n, 4] filled at t = sample_t0 + k sample_dt (n = 0 for none).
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

    METHOD_AUTO starts explicit and, after every accepted step, takes |lambda| = |J33| from the
    Jacobian at the new point (the friction slope's eigenvalue, ~2e5 1/s while stuck; skipped after
    an explicit step at h_max, since Rodas5P is capped there too): it switches
    to Rodas5P once AUTO_N_SWITCH consecutive RKF45 steps had h |lambda| > AUTO_STIFF_ENTER (they are
    stability-bound: RKF45's real stability interval ends at -3.68), and back to RKF45 once as many
    Rodas5P steps had h |lambda| < AUTO_STIFF_EXIT (RKF45 could take them stably). Both steppers
    share the controller (step_factor), the error norm, the observers and the dense output.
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


# --- return map and monodromy on the lobe-passage section (used by drillsweep.periodic) ---------
# The model is autonomous in (x, x_dot, theta, phi_dot, psi) (MODEL-NOTES §6), so a section point
# u = (x, x_dot, theta, phi_dot) at phi = 0 is integrated in the forced form from t = 0 with
# y = (x, x_dot, 0, phi_dot) and phi_mr0 = theta. Its 4x4 fundamental matrix Phi(t) = dy(t)/dy(0)
# gives three columns of dy(T)/du; the fourth, d/dtheta = d/dphi_mr0, is a shift of the start time
# (the right-hand side depends on t only through phi_mr0 + omega t): (f(T) - Phi(T) f(0)) / omega.
# The crossing time moves by dT = -dphi(T) / phi_dot(T) (the section normal n = e_phi, n.f =
# phi_dot), and theta at the crossing, theta + omega T - target, by omega dT.
# return_map's arguments: u, u_out float64[4]; jac_out float64[4, 4] (DP, with want_jac);
# obs float64[N_OBS], the observers over [0, T] (window from t = 0). t_max bounds the time.
RETURN_NEWTON = 8    # Newton iterations on the length of the step that lands on the section


@njit(cache=True, error_model="numpy", inline="always")
def _attempt(stiff, t, s0, d0, h, p, lu, piv, w):
    """One attempt of the current stepper from (t, s0) with slope d0 (the Rosenbrock Jacobian
    taken there): (ok, y_new_0..3, err_0..3, rhs calls); ok False for a singular matrix."""
    if stiff:
        j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian(t, s0[0], s0[1], s0[2], s0[3], p)
        if not rosenbrock_lu(1.0 / (h * RP_GAMMA), j10, j11, j12, j13, j30, j32, j33, lu, piv):
            return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
        n0, n1, n2, n3, e0, e1, e2, e3 = rodas5p_attempt(
            t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], ft3, h, lu, piv, w, p)
        return True, n0, n1, n2, n3, e0, e1, e2, e3, 7
    n0, n1, n2, n3, e0, e1, e2, e3 = rkf45_attempt(
        t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], h, p)
    return True, n0, n1, n2, n3, e0, e1, e2, e3, 5


@njit(cache=True, error_model="numpy")
def _step_to_level(stiff, t, s0, d0, hc, target, p, lu, piv, w, s1, d1):
    """Step from (t, s0) exactly onto phi = target: Newton on the step length hc (slope phi_dot
    at the step's end), the landing state and slope into s1, d1. Returns (hc, rhs calls, ok)."""
    calls = 0
    for _ in range(RETURN_NEWTON):
        ok, n0, n1, n2, n3, _, _, _, _, c = _attempt(stiff, t, s0, d0, hc, p, lu, piv, w)
        calls += c
        if not ok or not n3 > 0.0:
            return hc, calls, False
        dh = (n2 - target) / n3
        hc -= dh
        if abs(dh) <= 4.0 * UNIT_ROUNDOFF * max(t + hc, 1.0):
            break
    ok, n0, n1, n2, n3, _, _, _, _, c = _attempt(stiff, t, s0, d0, hc, p, lu, piv, w)
    s1[0], s1[1], s1[2], s1[3] = n0, n1, n2, n3
    d1[0], d1[1], d1[2], d1[3] = rhs(t + hc, n0, n1, n2, n3, p)
    return hc, calls + c + 1, ok


@njit(cache=True, error_model="numpy")
def _lobe_passage(s0, d0, s1, d1, h, lobe, found, crossings):
    """(found, theta, target) after the upward lobe passages (phi_dot > 0) inside the step, as
    :func:`section` counts them; theta in [0, 1] of the crossings-th one, or -1 if not reached."""
    m0 = math.floor(s0[2] / lobe)
    m1 = math.floor(s1[2] / lobe)
    for m in range(int(m0) + 1, int(m1) + 1):
        target = m * lobe
        th = _hermite_root(0.0, 1.0, s0[2] - target, target, h, s0[2], d0[2], s1[2], d1[2])
        if hermite(th, h, s0[3], d0[3], s1[3], d1[3]) <= 0.0:
            continue
        found += 1
        if found == crossings:
            return found, th, target
    return found, -1.0, 0.0


@njit(cache=True, error_model="numpy")
def _section_jacobian(fund, f0, f1, omega, out):
    """DP = (I - f n^T / (n.f)) dy(T)/du in u = (x, x_dot, theta, phi_dot), from Phi(T) = fund
    and f0 = f(0), f1 = f(T) (see the block comment above)."""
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


@njit(cache=True, error_model="numpy", inline="always")
def _auto_stiffness(stiff, streak, h, h_max, t, s0, p):
    """METHOD_AUTO's switch rule of :func:`integrate` after an accepted step: (stiff, streak,
    switched)."""
    far = False
    _, _, _, _, _, _, lam, _ = jacobian(t, s0[0], s0[1], s0[2], s0[3], p)
    if stiff:
        far = h * abs(lam) < AUTO_STIFF_EXIT
    elif h < h_max:
        far = h * abs(lam) > AUTO_STIFF_ENTER
    streak = streak + 1 if far else 0
    if streak >= AUTO_N_SWITCH:
        return not stiff, 0, True
    return stiff, streak, False


@njit(cache=True, error_model="numpy", nogil=True)
def return_map(method, p, u, crossings, t_max, rtol, atol, h_max, max_steps, stick_thr,
               want_jac, u_out, jac_out, obs):
    """u -> P(u), T = obs[O_T_FINAL], DP = (I - f n^T/n.f) dy(T)/du at the p-th lobe passage."""
    _init_obs(obs)
    q = p.copy()
    q[P_PHI_MR0] = u[2]
    omega = q[P_OMEGA]
    lobe = 2.0 * math.pi / q[P_N_B]
    s0 = np.empty(4)
    d0 = np.empty(4)
    s1 = np.empty(4)
    d1 = np.empty(4)
    f0 = np.empty(4)
    fund = np.zeros((4, 4))
    work = np.zeros((7, 4, 4))
    lu = np.empty((4, 4))
    piv = np.zeros(4, dtype=np.int64)
    w = np.empty(4)
    no_peaks = np.empty(0)
    for c in range(4):
        fund[c, c] = 1.0
        u_out[c] = np.nan
        for j in range(4):
            jac_out[c, j] = np.nan
    s0[0], s0[1], s0[2], s0[3] = u[0], u[1], 0.0, u[3]
    t = 0.0
    d0[0], d0[1], d0[2], d0[3] = rhs(t, s0[0], s0[1], s0[2], s0[3], q)
    for c in range(4):
        f0[c] = d0[c]
    num = 0.0
    den = 0.0
    for c in range(4):    # the first step as in integrate (Hairer I, II.4)
        sc = atol + rtol * abs(s0[c])
        num += (s0[c] / sc) ** 2
        den += (d0[c] / sc) ** 2
    h = min(0.01 * math.sqrt(num / den) if num > 1e-10 and den > 1e-10 else 1e-6, h_max)
    stiff = method == METHOD_RODAS
    exponent = RP_ERR_EXPONENT if stiff else ERR_EXPONENT
    status = STATUS_OK
    if not (math.isfinite(d0[0]) and math.isfinite(d0[1]) and math.isfinite(d0[2])
            and math.isfinite(d0[3])):
        status = STATUS_NONFINITE
    n_acc = n_rej = n_ros = n_switch = streak = found = 0
    n_rhs = 1
    rejected_last = False
    landed = False
    target = 0.0
    while status == STATUS_OK and not landed:
        if n_acc + n_rej >= max_steps:
            status = STATUS_MAX_STEPS
            break
        if t >= t_max:
            status = STATUS_NO_RETURN
            break
        if h < 16.0 * UNIT_ROUNDOFF * max(abs(t), 1.0):
            status = STATUS_STEP_TOO_SMALL
            break
        ok, n0, n1, n2, n3, e0, e1, e2, e3, c = _attempt(stiff, t, s0, d0, h, q, lu, piv, w)
        n_rhs += c
        if not ok:
            status = STATUS_SINGULAR
            break
        err = error_norm(e0, e1, e2, e3, s0[0], s0[1], s0[2], s0[3], n0, n1, n2, n3, rtol, atol)
        if not err <= 1.0:
            n_rej += 1
            h *= step_factor(err, exponent)
            rejected_last = True
            continue
        s1[0], s1[1], s1[2], s1[3] = n0, n1, n2, n3
        d1[0], d1[1], d1[2], d1[3] = rhs(t + h, n0, n1, n2, n3, q)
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
        found, th, target = _lobe_passage(s0, d0, s1, d1, h, lobe, found, crossings)
        step = h
        if th >= 0.0:      # the passage asked for: land on it with a step of the method itself
            step, c, ok = _step_to_level(stiff, t, s0, d0, th * h, target, q, lu, piv, w, s1, d1)
            n_rhs += c
            if not ok:
                status = STATUS_SINGULAR if stiff else STATUS_NONFINITE
                break
            landed = True
        observe(t, step, s0, d0, s1, d1, q, 0.0, stick_thr, obs, no_peaks, no_peaks)
        if want_jac:
            fundamental_step(t, step, s0, d0, s1, d1, q, fund, work)
        t += step
        for c in range(4):
            s0[c] = s1[c]
            d0[c] = d1[c]
        if method == METHOD_AUTO:
            stiff, streak, switched = _auto_stiffness(stiff, streak, h, h_max, t, s0, q)
            if switched:
                exponent = RP_ERR_EXPONENT if stiff else ERR_EXPONENT
                n_switch += 1
        fac = step_factor(err, exponent)
        if rejected_last:
            fac = min(fac, 1.0)
        rejected_last = False
        h = min(h * fac, h_max)
    obs[O_T_FINAL] = t
    obs[O_N_ACCEPTED] = n_acc
    obs[O_N_REJECTED] = n_rej
    obs[O_N_RHS] = n_rhs
    obs[O_N_ROSENBROCK] = n_ros
    obs[O_N_SWITCHES] = n_switch
    obs[O_N_SECTION] = found
    if landed:
        u_out[0], u_out[1], u_out[2], u_out[3] = s0[0], s0[1], u[2] + omega * t - target, s0[3]
        if want_jac:
            _section_jacobian(fund, f0, d0, omega, jac_out)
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

"""The one step loop, :func:`drive`, and the entry points compiled from it.

:func:`drive` integrates from t = 0: it attempts a step with the current stepper, rejects it or
accepts it, switches stepper (METHOD_AUTO), picks the next step size, and on every accepted step
does the work of its driver. Two drivers run it, told apart by the literal flag ``ret``:

* **integrate** (``ret`` False): to t_end, with the streaming observers over the analysis window,
  settle, the section, the tangent and samples;
* **the return map** (``ret`` True): to the ``crossings``-th upward lobe passage, which the step
  that reaches it is replaced by a step of the method itself landing on it
  (:mod:`.returnmap`), with the fundamental matrix; t_max is its stopping rule. A step that
  crosses the printed torque jump (g = -eta) is likewise replaced by one landing on it
  (:func:`.returnmap.step_to_band`), so the map is smooth there.

The attempt / accept / reject / switch logic is written once, here: a new stopping rule, an
event-located stop or a jump at an event goes into this one loop for both drivers. The loop keeps
its state (t, h, counters, the Rosenbrock Jacobian) in scalars (see :mod:`.step` for why).

Three literal flags (passed as constants down the inlined :func:`drive`, so numba's dead-branch
pruning drops the other case's code and it is never compiled) give the entry points:

============================  ============  =========  ============================================
entry point                   Rosenbrock    tangent    used by
============================  ============  =========  ============================================
:func:`integrate_rkf45`       no            no         ``simulate``, sweeps without ``--classify``
:func:`integrate_rkf45_lyap`  no            yes        ``--classify``
:func:`integrate_rosenbrock`  yes           no         ``--method rodas|auto``
:func:`integrate`             yes           yes        everything; tests and benchmarks
:func:`return_map_rkf45`      no            --         ``--shoot``, ``continue`` with RKF45
:func:`return_map`            yes           --         the same with ``rodas`` / ``auto``
============================  ============  =========  ============================================

:func:`integrator` and :func:`return_mapper` pick the smallest that can run a request. The
integrate entry points take the same arguments and give the same bits for a request they can run
(one without the Rosenbrock stepper runs METHOD_RKF45 whatever ``method`` says, one without the
tangent ignores ``lyap_blocks``).
"""

from __future__ import annotations

import contextlib
import math
import sys

import numpy as np

from ._cache import is_cached, njit
from .control import (
    AUTO_N_SWITCH, ERR_EXPONENT, RP_ERR_EXPONENT, UNIT_ROUNDOFF, error_norm, step_factor,
)
from .layout import (
    METHOD_AUTO, METHOD_RKF45, METHOD_RODAS, N_SEC, N_SETTLE, O_H_MAX, O_H_MIN, O_N_ACCEPTED,
    O_N_CROSSED, O_N_REJECTED, O_N_RHS, O_N_ROSENBROCK, O_N_SECTION, O_N_SWITCHES, O_PERIOD,
    O_SETTLED, O_T_FINAL, O_T_WINDOW0, P_CONTINUOUS, P_N_B, P_OMEGA, P_PHI_MR0, SEC_T, SETTLE_ON,
    SETTLE_WINDOW,
    STATUS_MAX_STEPS, STATUS_NO_RETURN, STATUS_NONFINITE, STATUS_OK, STATUS_SINGULAR,
    STATUS_STEP_TOO_SMALL,
)
from .model import rhs
from .observers import _init_obs, _restart_window, _sample, observe, section, settled_period
from .returnmap import (
    N_RMAP, R_CROSSINGS, R_F0, R_F_END, R_LANDED, R_PHASE, R_T_MAX, R_TARGET, R_WANT_JAC,
    lobe_passage,
    section_jacobian, step_to_band, step_to_level,
)
from .step import attempt, auto_far, first_step, jacobian_called
from .tangent import band_crossing, fundamental_step, tangent, tangent_scales


@njit(cache=True, error_model="numpy", inline="always")
def drive(rosenbrock, lyapunov, ret, method, p, y_init, t_end, t_transient, rtol, atol, h_max,
          h_init, max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0, sample_dt,
          samples, sections, lyap_blocks, obs_half, settle, settle_buf, fund, rmap):
    """The one loop (module docstring). The integrate arguments are those of :func:`integrate`;
    the return map's are ``fund`` (float64[4, 4], the fundamental matrix, carried from its value
    with rmap[R_WANT_JAC]) and ``rmap`` (float64[N_RMAP], the R_* indices: the passage to stop on,
    t_max (STATUS_NO_RETURN past it), and what it gives back: landed or not, the lobe angle landed
    on, the slopes at t = 0 and at the end). Returns a STATUS_* code.

    (Fewer than 31 arguments: Python 3.11 compiles a call with more into a call with *args, which
    numba cannot inline.)"""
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
    b1 = np.empty(4)         # the return map's landing on the torque jump (step_to_band)
    e1b = np.empty(4)
    for c in range(4):
        s0[c] = y_init[c]
    t = 0.0
    d0[0], d0[1], d0[2], d0[3] = rhs(t, s0[0], s0[1], s0[2], s0[3], p)
    n_rhs = 1
    h = h_init if h_init > 0.0 else first_step(s0, d0, rtol, atol)
    h = min(h, h_max, t_end)
    k_sample = 0
    n_acc = 0
    n_rej = 0
    status = STATUS_OK
    rejected_last = False
    # Rosenbrock state: LU factors of I/(h gamma) - J, the Jacobian at (t, s0) once per point
    stiff = False
    if rosenbrock:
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
    lobe = 2.0 * math.pi / p[P_N_B]
    found = 0
    landed = False
    crossings = rmap[R_CROSSINGS]
    t_max = rmap[R_T_MAX]
    want_jac = rmap[R_WANT_JAC] != 0.0
    if ret:
        for c in range(4):
            rmap[R_F0 + c] = d0[c]
    if not (math.isfinite(d0[0]) and math.isfinite(d0[1]) and math.isfinite(d0[2])
            and math.isfinite(d0[3])):
        status = STATUS_NONFINITE
    while status == STATUS_OK and t < t_end and not landed:
        if n_acc + n_rej >= max_steps:
            status = STATUS_MAX_STEPS
            break
        if ret:
            if t >= t_max:
                status = STATUS_NO_RETURN
                break
        last = False
        if t + h >= t_end:
            h = t_end - t
            last = True
        if h < 16.0 * UNIT_ROUNDOFF * max(abs(t), 1.0):
            status = STATUS_STEP_TOO_SMALL
            break
        if rosenbrock:
            if stiff and not have_jac:   # once per point: a rejection retries from the same (t, y)
                j10, j11, j12, j13, j30, j32, j33, ft3 = jacobian_called(
                    t, s0[0], s0[1], s0[2], s0[3], p)
                have_jac = True
        ok, n0, n1, n2, n3, e0, e1, e2, e3, calls = attempt(
            rosenbrock, stiff, t, s0[0], s0[1], s0[2], s0[3], d0[0], d0[1], d0[2], d0[3], h,
            j10, j11, j12, j13, j30, j32, j33, ft3, p, lu, piv, w)
        if not ok:
            status = STATUS_SINGULAR
            break
        n_rhs += calls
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
        step = h             # the step taken: h, or the one landing on the section
        if ret and p[P_CONTINUOUS] == 0.0:   # the printed torque jump: step onto it, not over
            thb = band_crossing(0.0, h, s0, d0, s1, d1, p)
            if thb >= 0.0:
                hb, calls, ok = step_to_band(
                    rosenbrock, stiff, t, s0, d0, thb * h, j10, j11, j12, j13, j30, j32, j33,
                    ft3, p, lu, piv, w, b1, e1b)
                n_rhs += calls
                if ok and hb < h:
                    step = hb
                    for c in range(4):
                        s1[c] = b1[c]
                        d1[c] = e1b[c]
                    t_new = t + hb
        if ret:
            found, th, target = lobe_passage(s0, d0, s1, d1, step, lobe, found, crossings,
                                             rmap[R_PHASE])
            if th >= 0.0:    # the passage asked for: land on it with a step of the method itself
                step, calls, ok = step_to_level(
                    rosenbrock, stiff, t, s0, d0, th * step, target, j10, j11, j12, j13, j30,
                    j32, j33, ft3, p, lu, piv, w, s1, d1)
                n_rhs += calls
                if not ok:
                    status = STATUS_SINGULAR if stiff else STATUS_NONFINITE
                    break
                landed = True
                rmap[R_LANDED] = 1.0
                rmap[R_TARGET] = target
                t_new = t + step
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
        if t + step >= t_transient:   # observe's own first test, here to spare the call
            observe(t, step, s0, d0, s1, d1, p, t_transient, stick_thr, obs, peaks_x, peaks_pd)
            if want_half and t + h >= t_half:
                observe(t, h, s0, d0, s1, d1, p, t_half, stick_thr, obs_half, no_peaks, no_peaks)
            if want_section:
                section(t, h, s0, d0, s1, d1, p, t_transient, sections, obs, O_N_SECTION)
            if lyapunov:
                if want_tangent:
                    tangent(t, h, s0, d0, s1, d1, p, t_transient, t_end, delta, lyap_blocks, work,
                            obs)
        if ret:
            if want_jac:
                fundamental_step(t, step, s0, d0, s1, d1, p, fund, work)
        if k_sample < samples.shape[0]:
            k_sample = _sample(t, h, s0, d0, s1, d1, last, sample_t0, sample_dt, samples, k_sample)
        t = t_new
        for c in range(4):
            s0[c] = s1[c]
            d0[c] = d1[c]
        have_jac = False
        if rosenbrock:
            if method == METHOD_AUTO:   # stiffness from the Jacobian at the new point (step.auto_far)
                far = False
                if stiff or h < h_max:
                    far, j10, j11, j12, j13, j30, j32, j33, ft3 = auto_far(
                        stiff, h, t, s0[0], s0[1], s0[2], s0[3], p)
                    have_jac = True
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
    if ret:
        obs[O_N_SECTION] = found
        for c in range(4):
            rmap[R_F_END + c] = d0[c]
    return status


_INTEGRATE_DOC = """Integrate from t = 0 to t_end; fill obs, the peak ring buffers, y_final and samples.

    method: METHOD_RKF45, METHOD_RODAS or METHOD_AUTO (the switch rule: :func:`.step.auto_far`).
    h_init <= 0 picks a first step from the initial slope. samples: float64[n, 4] filled at
    t = sample_t0 + k sample_dt (n = 0 for none). sections: float64[K, N_SEC], the last K lobe
    passages of the window (:func:`.observers.section`); lyap_blocks: float64[nb], the tangent's
    log growth per nb-th of the window (:func:`.tangent.tangent`; nb = 0: no tangent); obs_half:
    float64[N_OBS] (or empty), the observers of the second half of the window alone. None of them
    changes the steps: results are the same with or without.
    settle: float64[N_SETTLE]; with settle[SETTLE_ON], every lobe passage goes into the ring
    buffer settle_buf (float64[M, N_SEC]) and, once they repeat (:func:`.observers.
    settled_period`), the window restarts at that passage and the run ends whole periods later
    (at least settle[SETTLE_WINDOW] s), possibly before t_transient; obs[O_T_WINDOW0] and
    O_SETTLED say so. The steps up to that point are the same as without settle.
    Returns a STATUS_* code; obs[O_T_FINAL] and y_final hold where it stopped.
    Both steppers share the controller (step_factor), the error norm, the observers and the dense
    output. {which}
    """


@njit(cache=True, error_model="numpy", nogil=True)
def integrate(method, p, y_init, t_end, t_transient, rtol, atol, h_max, h_init, max_steps,
              stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0, sample_dt, samples,
              sections, lyap_blocks, obs_half, settle, settle_buf):
    return drive(True, True, False, method, p, y_init, t_end, t_transient, rtol, atol, h_max,
                 h_init, max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0,
                 sample_dt, samples, sections, lyap_blocks, obs_half, settle, settle_buf,
                 np.empty((4, 4)), np.zeros(N_RMAP))   # (no return map)


@njit(cache=True, error_model="numpy", nogil=True)
def integrate_rosenbrock(method, p, y_init, t_end, t_transient, rtol, atol, h_max, h_init,
                         max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0,
                         sample_dt, samples, sections, lyap_blocks, obs_half, settle, settle_buf):
    return drive(True, False, False, method, p, y_init, t_end, t_transient, rtol, atol, h_max,
                 h_init, max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0,
                 sample_dt, samples, sections, lyap_blocks, obs_half, settle, settle_buf,
                 np.empty((4, 4)), np.zeros(N_RMAP))   # (no return map)


@njit(cache=True, error_model="numpy", nogil=True)
def integrate_rkf45_lyap(method, p, y_init, t_end, t_transient, rtol, atol, h_max, h_init,
                         max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0,
                         sample_dt, samples, sections, lyap_blocks, obs_half, settle, settle_buf):
    return drive(False, True, False, method, p, y_init, t_end, t_transient, rtol, atol, h_max,
                 h_init, max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0,
                 sample_dt, samples, sections, lyap_blocks, obs_half, settle, settle_buf,
                 np.empty((4, 4)), np.zeros(N_RMAP))   # (no return map)


@njit(cache=True, error_model="numpy", nogil=True)
def integrate_rkf45(method, p, y_init, t_end, t_transient, rtol, atol, h_max, h_init, max_steps,
                    stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0, sample_dt, samples,
                    sections, lyap_blocks, obs_half, settle, settle_buf):
    return drive(False, False, False, method, p, y_init, t_end, t_transient, rtol, atol, h_max,
                 h_init, max_steps, stick_thr, obs, peaks_x, peaks_pd, y_final, sample_t0,
                 sample_dt, samples, sections, lyap_blocks, obs_half, settle, settle_buf,
                 np.empty((4, 4)), np.zeros(N_RMAP))   # (no return map)


integrate.__doc__ = _INTEGRATE_DOC.format(
    which="This entry point compiles everything; :func:`integrator` picks a leaner one.")
integrate_rosenbrock.__doc__ = _INTEGRATE_DOC.format(which="Without the tangent (lyap_blocks is "
                                                     "ignored).")
integrate_rkf45_lyap.__doc__ = _INTEGRATE_DOC.format(which="RKF45 only (method is ignored).")
integrate_rkf45.__doc__ = _INTEGRATE_DOC.format(which="RKF45 only, without the tangent (method "
                                                "and lyap_blocks are ignored).")


@njit(cache=True, error_model="numpy", inline="always")
def _return_map(rosenbrock, method, p, u, crossings, t_max, rtol, atol, h_max, max_steps,
                stick_thr, want_jac, u_out, jac_out, obs, phase_in, phase_out):
    """:func:`drive` as the return map (see :mod:`.returnmap` for the section and DP), from
    u at phi = phase_in to the crossings-th passage of phi = m 2 pi / n_b + phase_out (both 0:
    the lobe-passage section)."""
    q = p.copy()
    q[P_PHI_MR0] = u[2] + phase_in
    y = np.empty(4)
    y[0], y[1], y[2], y[3] = u[0], u[1], phase_in, u[3]
    fund = np.zeros((4, 4))
    for c in range(4):
        fund[c, c] = 1.0                            # the fundamental matrix starts at I
        u_out[c] = np.nan
        for j in range(4):
            jac_out[c, j] = np.nan
    rmap = np.zeros(N_RMAP)
    rmap[R_CROSSINGS] = crossings
    rmap[R_T_MAX] = t_max
    rmap[R_WANT_JAC] = 1.0 if want_jac else 0.0
    rmap[R_PHASE] = phase_out
    status = drive(rosenbrock, False, True, method, q, y, np.inf, 0.0, rtol, atol, h_max, 0.0,
                   max_steps, stick_thr, obs, np.empty(0), np.empty(0), y, 0.0, 1.0,
                   np.empty((0, 4)), np.empty((0, N_SEC)), np.empty(0), np.empty(0),
                   np.zeros(N_SETTLE), np.empty((0, N_SEC)), fund, rmap)
    if rmap[R_LANDED] != 0.0:
        t = obs[O_T_FINAL]
        u_out[0], u_out[1], u_out[3] = y[0], y[1], y[3]
        u_out[2] = q[P_PHI_MR0] + q[P_OMEGA] * t - rmap[R_TARGET]       # theta = phi_mr - phi
        if want_jac:
            section_jacobian(fund, rmap[R_F0:R_F0 + 4], rmap[R_F_END:R_F_END + 4], q[P_OMEGA],
                             jac_out)
    return status


@njit(cache=True, error_model="numpy", nogil=True)
def return_map(method, p, u, crossings, t_max, rtol, atol, h_max, max_steps, stick_thr,
               want_jac, u_out, jac_out, obs, phase_in, phase_out):
    """u -> P(u), T = obs[O_T_FINAL], DP = (I - f n^T/n.f) dy(T)/du at the p-th lobe passage
    (any method; :mod:`.returnmap`); from u at phi = phase_in to the p-th passage of the lobe
    phase phase_out (multiple shooting's nodes between the lobe passages)."""
    return _return_map(True, method, p, u, crossings, t_max, rtol, atol, h_max, max_steps,
                       stick_thr, want_jac, u_out, jac_out, obs, phase_in, phase_out)


@njit(cache=True, error_model="numpy", nogil=True)
def return_map_rkf45(method, p, u, crossings, t_max, rtol, atol, h_max, max_steps, stick_thr,
                     want_jac, u_out, jac_out, obs, phase_in, phase_out):
    """:func:`return_map` with RKF45 only (method is ignored): it does not compile Rodas5P."""
    return _return_map(False, method, p, u, crossings, t_max, rtol, atol, h_max, max_steps,
                       stick_thr, want_jac, u_out, jac_out, obs, phase_in, phase_out)


def integrator(method: int, lyapunov: bool):
    """The leanest entry point that runs ``method`` (METHOD_*), with the tangent if
    ``lyapunov`` (a non-empty lyap_blocks); it compiles (or loads from the cache) only that."""
    if method == METHOD_RKF45:
        return integrate_rkf45_lyap if lyapunov else integrate_rkf45
    return integrate if lyapunov else integrate_rosenbrock


def return_mapper(method: int):
    """The leanest return map entry point that runs ``method`` (METHOD_*)."""
    return return_map_rkf45 if method == METHOD_RKF45 else return_map


#: About how long a cold compile of each entry point takes [s]: integrate_rkf45 from the cold CLI
#: start in benchmarks/RESULTS.md (54 s on a loaded 2-core machine); the others scaled from the
#: CPU times of their compiles measured beside it (29 s, 30 s, 47 s for rkf45, rkf45_lyap,
#: rosenbrock, the observers' 14 s shared)
COMPILE_SECONDS = {"integrate_rkf45": 50, "integrate_rkf45_lyap": 50, "integrate_rosenbrock": 70,
                   "integrate": 90, "return_map_rkf45": 40, "return_map": 60}


_NOTED = []   # a cold compile has been announced in this process


@contextlib.contextmanager
def compile_note(dispatcher, stream=None):
    """Around a first call of ``dispatcher``: if it is not in numba's cache (a cold start), say so
    in one line on stderr, with about how long it takes; nothing when warm, and nothing for a
    second cold entry point in the same process (one line per run)."""
    if _NOTED or is_cached(dispatcher):
        yield
        return
    _NOTED.append(dispatcher)
    about = COMPILE_SECONDS.get(dispatcher.py_func.__name__, 30)
    print(f"drillsweep: compiling the kernel (first run only, about {about} s)...",
          file=stream or sys.stderr, flush=True)
    yield

"""One simulation: validate, allocate, call the kernel, turn its status and observers into a result.

>>> import drillsweep
>>> r = drillsweep.simulate("stick-slip")          # Table 4, 300 s, first 250 s discarded
>>> r.stick_slip, r.bit_bounce
(True, False)
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, fields, replace

import numpy as np

from . import kernel as K
from .errors import InputError
from .params import Coefficients, Params, derive
from .presets import scenario as get_scenario
from .settings import METHODS, TWO_PI, Settings, Status, kernel_params  # noqa: F401 (re-exported)

STATE_NAMES = ("x", "x_dot", "phi", "phi_dot")

#: Blocks of the window over which the tangent's growth is summed (error bar and halves).
LYAP_BLOCKS = 10

@dataclass(frozen=True)
class Trajectory:
    """Uniformly sampled solution (cubic Hermite dense output between accepted steps), SI."""

    t: np.ndarray        # [s]
    x: np.ndarray        # [m]
    x_dot: np.ndarray    # [m/s]
    phi: np.ndarray      # [rad]
    phi_dot: np.ndarray  # [rad/s]
    phi_mr: np.ndarray   # [rad]
    twist: np.ndarray    # phi_mr - phi [rad]
    gap: np.ndarray      # g = x - s_0 sin(n_b phi) [m]; contact for g >= eta, none for g <= -eta

    UNITS = {"t": "s", "x": "m", "x_dot": "m/s", "phi": "rad", "phi_dot": "rad/s",
             "phi_mr": "rad", "twist": "rad", "gap": "m"}
    LONG_NAMES = {"t": "time", "x": "axial bit displacement (downward)",
                  "x_dot": "axial bit velocity", "phi": "bit angle", "phi_dot": "bit angular velocity",
                  "phi_mr": "rotary-table angle", "twist": "twist phi_mr - phi",
                  "gap": "bit-formation penetration x - s_0 sin(n_b phi)"}

    def columns(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(Trajectory)}


@dataclass(frozen=True)
class Result:
    """The outcome of :func:`simulate`: what was run, how it ended, and the observed metrics.

    Metrics are over the analysis window [transient, t_end], SI units, taken on the dense output
    (the cubic Hermite interpolant of each accepted step), not only at the step ends: extrema of
    x, x_dot, phi_dot, the twist and the gap g = x - s_0 sin(n_b phi) (``gap_min``, ``gap_max``
    [m]); ``stick_fraction`` and ``contact_loss_fraction``, the measures of {|phi_dot| < stick
    threshold} and {g < -eta} over the window length; ``stick_slip`` and ``bit_bounce``, whether
    those sets are non-empty, i.e. the condition holds at some time of the window;
    ``n_stick_episodes`` and ``n_contact_losses``, their episodes (maximal time intervals of the
    set that meet the window, one already under way when the window opens included), so a flag
    is set exactly when its count is at least 1.
    """

    params: Params
    coefficients: Coefficients
    settings: Settings
    initial_state: tuple[float, float, float, float]
    phi_mr0: float
    status: Status
    t_reached: float
    x_max: float
    x_min: float
    x_dot_max: float
    x_dot_min: float
    phidot_max: float
    phidot_min: float
    twist_max: float
    twist_min: float
    twist_mean: float
    stick_fraction: float
    contact_loss_fraction: float
    stick_slip: bool
    bit_bounce: bool
    gap_min: float
    gap_max: float
    n_stick_episodes: int
    n_contact_losses: int
    x_peak_max: float
    phidot_peak_max: float
    n_peaks_x: int
    n_peaks_phidot: int
    peaks_x: np.ndarray
    peaks_phidot: np.ndarray
    final_state: np.ndarray
    phi_mr_end: float
    steps: int
    rejected_steps: int
    rhs_evals: int
    rosenbrock_steps: int    # accepted steps taken by Rodas5P (all for "rodas", none for "rkf45")
    switches: int            # explicit <-> Rosenbrock switches ("auto")
    h_min: float
    h_max: float
    wall_time: float
    trajectory: Trajectory | None = field(default=None, repr=False)
    scenario: str = ""   # the preset it started from ("" when given Params)
    # with settings.classify (else empty / NaN):
    sections: np.ndarray = field(default_factory=lambda: np.empty((0, K.N_SEC)), repr=False)
    n_sections: int = 0          # lobe passages in the window (all; ``sections`` keeps the last)
    lyapunov: float = math.nan   # largest exponent of the tangent over the window [1/s]
    lyapunov_blocks: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)
    half_flags: tuple = ()       # ((stick-slip, bit-bounce) of the first half, of the second)
    window_start: float = math.nan  # where the analysis window began [s] (settle may move it)
    settled_early: bool = False     # with settle: the run stopped early on a periodic orbit
    settle_period: int = 0          # ... of this many lobe passages
    periodic_orbit: object = field(default=None, repr=False)  # with settings.shoot: PeriodicOrbit
    decision: object = field(default=None, repr=False)  # horizon "decide": decide.Decision

    @property
    def ok(self) -> bool:
        return self.status == Status.OK

    @property
    def attractor(self):
        """The class of the motion (:class:`drillsweep.classify.Attractor`), with
        ``settings.classify``; else None."""
        if not self.settings.classify:
            return None
        from .classify import attractor

        return attractor(self)

    @property
    def twist_amplitude(self) -> float:
        """Half the range of phi_mr - phi over the window [rad]."""
        return 0.5 * (self.twist_max - self.twist_min)

    def handover(self) -> tuple[np.ndarray, float]:
        """Initial state and table angle for a followed continuation point.

        phi and phi_mr are shifted together by the same multiple of 2π: the equations depend on
        phi only through sin(n_b phi) (n_b integer) and phi - phi_mr, so the motion is unchanged,
        while keeping |phi| small keeps the rtol-scaled error control on phi the same at every
        point of a branch.
        """
        return handover(self.final_state, self.phi_mr_end)

    def metrics(self) -> dict[str, object]:
        """The scalar metrics as plain Python values (JSON-ready)."""
        return {
            "status": self.status.name.lower(), "status_code": int(self.status),
            "message": self.status.message,
            "t_end": self.settings.t_end, "transient": self.settings.transient,
            "t_reached": self.t_reached, "window_start": self.window_start,
            **({"settled_early": self.settled_early, "settle_period": self.settle_period}
               if self.settings.settle else {}),
            "x_max": self.x_max, "x_min": self.x_min,
            "x_dot_max": self.x_dot_max, "x_dot_min": self.x_dot_min,
            "phidot_max": self.phidot_max, "phidot_min": self.phidot_min,
            "twist_mean": self.twist_mean, "twist_amplitude": self.twist_amplitude,
            "twist_max": self.twist_max, "twist_min": self.twist_min,
            "stick_fraction": self.stick_fraction,
            "contact_loss_fraction": self.contact_loss_fraction,
            "stick_slip": self.stick_slip, "bit_bounce": self.bit_bounce,
            "gap_min": self.gap_min, "gap_max": self.gap_max,
            "n_stick_episodes": self.n_stick_episodes, "n_contact_losses": self.n_contact_losses,
            "x_peak_max": self.x_peak_max, "phidot_peak_max": self.phidot_peak_max,
            "n_peaks_x": self.n_peaks_x, "n_peaks_phidot": self.n_peaks_phidot,
            "steps": self.steps, "rejected_steps": self.rejected_steps,
            "rosenbrock_steps": self.rosenbrock_steps, "switches": self.switches,
            "rhs_evals": self.rhs_evals, "h_min": self.h_min, "h_max": self.h_max,
            "wall_time": self.wall_time,
            "initial_state": list(self.initial_state), "phi_mr0": self.phi_mr0,
            "final_state": [float(v) for v in self.final_state], "phi_mr_end": self.phi_mr_end,
            **({"attractor": self.attractor.to_dict()} if self.settings.classify else {}),
        }

    def to_dict(self) -> dict[str, object]:
        """Metrics plus everything needed to rerun: parameters, coefficients, settings."""
        out = self.metrics()
        out["peaks_x"] = [float(v) for v in self.peaks_x]
        out["peaks_phidot"] = [float(v) for v in self.peaks_phidot]
        out["params"] = self.params.to_dict()
        out["coefficients"] = self.coefficients.to_dict()
        out["settings"] = self.settings.to_dict()
        return out


def handover(final_state: np.ndarray, phi_mr_end: float) -> tuple[np.ndarray, float]:
    """(state, phi_mr0) for the next followed point: phi and phi_mr shifted together by whole
    turns so that 0 <= phi < 2π (see :meth:`Result.handover`)."""
    turns = math.floor(final_state[2] / TWO_PI)
    state = np.array(final_state, dtype=np.float64)
    state[2] -= turns * TWO_PI
    return state, phi_mr_end - turns * TWO_PI


def check_state(values: object, what: str = "initial state") -> tuple[float, float, float, float]:
    """Four finite floats (x [m], x_dot [m/s], phi [rad], phi_dot [rad/s]) or an InputError."""
    try:
        out = tuple(float(v) for v in values)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(f"{what} must be four numbers x,x_dot,phi,phi_dot, got {values!r}") from None
    if len(out) != 4 or not all(math.isfinite(v) for v in out):
        raise InputError(f"{what} must be four finite numbers x,x_dot,phi,phi_dot, got {values!r}")
    return out  # type: ignore[return-value]


def resolve(model: str | Params, settings: Settings | None = None, **changes: object
            ) -> tuple[Params, Settings]:
    """Parameters and settings from a scenario name or ``Params``, with optional overrides.

    Keyword changes go to the parameters if they name a parameter field, else to the settings.
    A scenario name brings its own window (t_end, transient) unless ``settings`` is given.
    """
    if isinstance(model, str):
        sc = get_scenario(model)
        params = sc.params
        base = settings or Settings(t_end=sc.t_end, transient=sc.transient)
    elif isinstance(model, Params):
        params = model
        base = settings or Settings()
    else:
        raise InputError(f"expected a scenario name or Params, got {type(model).__name__}")
    param_changes = {k: v for k, v in changes.items() if k in params.to_dict()}
    setting_changes = {k: v for k, v in changes.items() if k not in param_changes}
    if param_changes:
        params = params.replace(**param_changes)
    if setting_changes:
        base = base.replace(**setting_changes)
    return params, base


def simulate(model: str | Params = "normal", *, settings: Settings | None = None,
             initial_state=(0.0, 0.0, 0.0, 0.0), phi_mr0: float = 0.0,
             sample_dt: float | None = None, sample_from: float = 0.0, tangent: bool = True,
             **changes: object) -> Result:
    """Simulate the two-DOF drill-string model and observe it over the analysis window.

    Args:
        model: a scenario name (``normal``, ``stick-slip``, ``bit-bounce``,
            ``stick-slip-bit-bounce``, ``length-sweep``, ``frequency-sweep``) or a :class:`Params`.
        settings: integration settings; default: the scenario's window and :class:`Settings`.
        initial_state: (x [m], x_dot [m/s], phi [rad], phi_dot [rad/s]) at t = 0.
        phi_mr0: rotary-table angle at t = 0 [rad]; phi_mr(t) = phi_mr0 + omega_mr t.
        sample_dt: if given, also return a :class:`Trajectory` sampled every ``sample_dt`` s
            from ``sample_from`` to t_end.
        tangent: with ``settings.classify``, also integrate the tangent for the exponent (off:
            the lobe passages only, about 4x cheaper; ``Result.lyapunov`` is NaN).
        **changes: parameter fields in SI (``l_dp=780.0``, ``materials="steel"``) or settings
            (``t_end=20.0``, ``rtol=1e-10``).

    This is one run over the fixed span, whatever ``settings.horizon`` says; a run until the
    class is decided is :func:`drillsweep.decide.run`, which calls this piece by piece.

    Returns:
        a :class:`Result`; a failed integration has ``status != Status.OK`` and metrics up to
        where it stopped (it does not raise).
    """
    params, settings = resolve(model, settings, **changes)
    settings = settings.resolved(params)
    y0 = np.array(check_state(initial_state), dtype=np.float64)
    if not math.isfinite(phi_mr0):
        raise InputError(f"phi_mr0 must be finite, got {phi_mr0!r}")
    coeffs = derive(params)
    p = kernel_params(coeffs, phi_mr0, settings.transition)
    if sample_dt is not None:
        if not (math.isfinite(sample_dt) and sample_dt > 0):
            raise InputError(f"sample_dt must be a positive number of seconds, got {sample_dt!r}")
        if not 0.0 <= sample_from < settings.t_end:
            raise InputError(f"sample_from={sample_from!r} s must lie in [0, t_end)")
        n_samples = int(math.floor((settings.t_end - sample_from) / sample_dt + 1e-9)) + 1
        samples = np.full((n_samples, 4), np.nan)
    else:
        samples = np.empty((0, 4))
    obs = np.empty(K.N_OBS)
    peaks_x = np.full(settings.max_peaks, np.nan)
    peaks_pd = np.full(settings.max_peaks, np.nan)
    sections = np.full((settings.max_sections if settings.classify else 0, K.N_SEC), np.nan)
    lyap_blocks = np.zeros(LYAP_BLOCKS if settings.classify and tangent else 0)
    obs_half = np.empty(K.N_OBS if settings.classify else 0)
    settle, settle_buf = _settle_arrays(settings, coeffs)
    y_final = np.empty(4)
    integrate = _load_kernel(METHODS[settings.method], lyap_blocks.shape[0] > 0)
    start = time.perf_counter()
    code = integrate(METHODS[settings.method], p, y0, float(settings.t_end), float(settings.transient),
                     float(settings.rtol), float(settings.atol), float(settings.max_step), 0.0,
                     settings.max_steps, float(settings.stick_threshold), obs, peaks_x, peaks_pd,
                     y_final, float(sample_from), float(sample_dt or 0.0), samples, sections,
                     lyap_blocks, obs_half, settle, settle_buf)
    wall = time.perf_counter() - start
    trajectory = _trajectory(samples, sample_from, sample_dt, coeffs, phi_mr0) if sample_dt else None
    result = _result(params, coeffs, settings, y0, phi_mr0, Status(code), obs, peaks_x, peaks_pd,
                     y_final, wall, trajectory)
    if settings.classify:
        result = replace(result, **_motion(obs, sections, lyap_blocks, obs_half, settings))
    if settings.shoot:
        from .periodic import shoot_from_result

        result = replace(result, periodic_orbit=shoot_from_result(result))
    return replace(result, scenario=model) if isinstance(model, str) else result


def _ordered_peaks(buf: np.ndarray, count: int) -> np.ndarray:
    """The ring buffer in time order (oldest kept peak first), NaN-padded at the end."""
    kept = _ordered_rows(buf, count)
    return np.concatenate([kept, np.full(buf.shape[0] - kept.shape[0], np.nan)])


def _finite_or_nan(v: float) -> float:
    return float(v) if math.isfinite(v) else math.nan


def _result(params, coeffs, settings, y0, phi_mr0, status, obs, peaks_x, peaks_pd, y_final,
            wall, trajectory) -> Result:
    window = obs[K.O_WINDOW]
    t_reached = float(obs[K.O_T_FINAL])
    return Result(
        params=params, coefficients=coeffs, settings=settings,
        initial_state=tuple(float(v) for v in y0), phi_mr0=float(phi_mr0), status=status,
        t_reached=t_reached,
        x_max=_finite_or_nan(obs[K.O_X_MAX]), x_min=_finite_or_nan(obs[K.O_X_MIN]),
        x_dot_max=_finite_or_nan(obs[K.O_XD_MAX]), x_dot_min=_finite_or_nan(obs[K.O_XD_MIN]),
        phidot_max=_finite_or_nan(obs[K.O_PD_MAX]), phidot_min=_finite_or_nan(obs[K.O_PD_MIN]),
        twist_max=_finite_or_nan(obs[K.O_TW_MAX]), twist_min=_finite_or_nan(obs[K.O_TW_MIN]),
        twist_mean=float(obs[K.O_TW_INT] / window) if window > 0 else math.nan,
        stick_fraction=float(obs[K.O_STICK_TIME] / window) if window > 0 else math.nan,
        contact_loss_fraction=float(obs[K.O_LOSS_TIME] / window) if window > 0 else math.nan,
        stick_slip=bool(obs[K.O_STICK_FLAG]), bit_bounce=bool(obs[K.O_BOUNCE_FLAG]),
        gap_min=_finite_or_nan(obs[K.O_G_MIN]), gap_max=_finite_or_nan(obs[K.O_G_MAX]),
        n_stick_episodes=int(obs[K.O_N_STICK]), n_contact_losses=int(obs[K.O_N_LOSS]),
        x_peak_max=_finite_or_nan(obs[K.O_X_PEAK_MAX]),
        phidot_peak_max=_finite_or_nan(obs[K.O_PD_PEAK_MAX]),
        n_peaks_x=int(obs[K.O_N_PEAKS_X]), n_peaks_phidot=int(obs[K.O_N_PEAKS_PD]),
        peaks_x=_ordered_peaks(peaks_x, int(obs[K.O_N_PEAKS_X])),
        peaks_phidot=_ordered_peaks(peaks_pd, int(obs[K.O_N_PEAKS_PD])),
        final_state=y_final.copy(), phi_mr_end=float(phi_mr0 + coeffs.omega_mr * t_reached),
        steps=int(obs[K.O_N_ACCEPTED]), rejected_steps=int(obs[K.O_N_REJECTED]),
        rhs_evals=int(obs[K.O_N_RHS]), rosenbrock_steps=int(obs[K.O_N_ROSENBROCK]),
        switches=int(obs[K.O_N_SWITCHES]), h_min=_finite_or_nan(obs[K.O_H_MIN]),
        h_max=_finite_or_nan(obs[K.O_H_MAX]), wall_time=wall, trajectory=trajectory,
        window_start=float(obs[K.O_T_WINDOW0]), settled_early=bool(obs[K.O_SETTLED]),
        settle_period=int(obs[K.O_PERIOD]),
    )


def motion_off() -> tuple[np.ndarray, ...]:
    """The last five arguments of ``kernel.integrate`` for a run without section, tangent,
    half-window observers or settle (for callers of the kernel other than :func:`simulate`)."""
    return (np.empty((0, K.N_SEC)), np.empty(0), np.empty(0), np.zeros(K.N_SETTLE),
            np.empty((0, K.N_SEC)))


def _settle_arrays(settings: Settings, c: Coefficients) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's settle configuration and buffer (off: zeros and an empty buffer)."""
    settle = np.zeros(K.N_SETTLE)
    if not settings.settle:
        return settle, np.empty((0, K.N_SEC))
    from .classify import THRESHOLDS, period_tolerance, section_scales

    settle[K.SETTLE_ON] = 1.0
    settle[K.SETTLE_REPEATS] = settings.settle_repeats
    settle[K.SETTLE_P_MAX] = THRESHOLDS.p_max
    tol = period_tolerance(section_scales(c.s_0, c.n_b, c.omega_mr))
    settle[K.SETTLE_TOL:K.SETTLE_TOL + 4] = tol
    settle[K.SETTLE_WINDOW] = settings.settle_window
    return settle, np.full(((settings.settle_repeats + 1) * THRESHOLDS.p_max, K.N_SEC), np.nan)


def _motion(obs, sections, lyap_blocks, obs_half, settings: Settings) -> dict[str, object]:
    """The section points in time order, the exponents, and the flags of each half window."""
    n = int(obs[K.O_N_SECTION])
    window = obs[K.O_WINDOW]
    block = (obs[K.O_T_FINAL] - obs[K.O_T_WINDOW0]) / max(lyap_blocks.shape[0], 1)
    # the second half is observed alone; the first half's time integrals are the difference
    tiny = 1e-12 * max(window, 1.0)
    stuck_1 = obs[K.O_STICK_TIME] - obs_half[K.O_STICK_TIME] > tiny
    loose_1 = obs[K.O_LOSS_TIME] - obs_half[K.O_LOSS_TIME] > tiny
    return {"sections": _ordered_rows(sections, n), "n_sections": n,
            "lyapunov": (float(obs[K.O_LYAP_SUM] / window) if window > 0 and lyap_blocks.shape[0]
                         else math.nan),
            "lyapunov_blocks": lyap_blocks / block,
            "half_flags": ((bool(stuck_1), bool(loose_1)),
                           (bool(obs_half[K.O_STICK_FLAG]), bool(obs_half[K.O_BOUNCE_FLAG])))}


def _ordered_rows(buf: np.ndarray, count: int) -> np.ndarray:
    """The rows of a ring buffer in time order, only the filled ones."""
    cap = buf.shape[0]
    if count <= cap:
        return buf[:count].copy()
    start = count % cap
    return np.concatenate([buf[start:], buf[:start]])


def _trajectory(samples, sample_from, sample_dt, coeffs: Coefficients, phi_mr0) -> Trajectory:
    t = sample_from + sample_dt * np.arange(samples.shape[0])
    x, x_dot, phi, phi_dot = (samples[:, i].copy() for i in range(4))
    phi_mr = phi_mr0 + coeffs.omega_mr * t
    return Trajectory(t=t, x=x, x_dot=x_dot, phi=phi, phi_dot=phi_dot, phi_mr=phi_mr,
                      twist=phi_mr - phi, gap=x - coeffs.s_0 * np.sin(coeffs.n_b * phi))


_KERNEL_LOADED: set = set()   # the entry points compiled or loaded in this process
_KERNEL_LOCK = threading.Lock()


def _load_kernel(method: int = K.METHOD_RKF45, lyapunov: bool = False):
    """The kernel entry point for ``method`` (with the tangent if ``lyapunov``,
    :func:`drillsweep.kernel.loop.integrator`), compiled or loaded from numba's cache once per
    process, outside the timing of any run (so the first Result.wall_time is the run's own).
    Only that entry point is compiled; a cold compile says so in one line on stderr. Safe from
    several threads: the first loads it, the others wait for it."""
    integrate = K.integrator(method, lyapunov)
    if integrate in _KERNEL_LOADED:
        return integrate
    with _KERNEL_LOCK:
        if integrate in _KERNEL_LOADED:
            return integrate
        p = kernel_params(derive(get_scenario("normal").params))
        with K.compile_note(integrate):
            integrate(K.METHOD_RKF45, p, np.zeros(4), 1e-3, 0.0, 1e-6, 1e-9, 1e-3, 0.0, 1000, 1e-3,
                      np.empty(K.N_OBS), np.full(1, np.nan), np.full(1, np.nan), np.empty(4), 0.0,
                      0.0, np.empty((0, 4)), *motion_off())
        _KERNEL_LOADED.add(integrate)
    return integrate


def warm_up(settings: Settings | None = None) -> float:
    """Compile the kernel or load it from numba's cache; returns the seconds it took.

    Called in the parent process before workers start, so they only read the cache. The kernel
    is compiled per entry point (:func:`drillsweep.kernel.loop.integrator`): without
    ``settings``, the one of a plain RKF45 run; with them, also those their ``method``,
    ``classify`` and ``shoot`` use (the return map), so that workers do not compile them.
    """
    start = time.perf_counter()
    simulate("normal", t_end=0.01, transient=0.0, sample_dt=0.005)
    if settings is not None:
        method = METHODS[settings.method]
        _load_kernel(method, bool(settings.classify))
        if settings.shoot:
            return_map = K.return_mapper(method)
            p = kernel_params(derive(get_scenario("normal").params))
            with K.compile_note(return_map):
                return_map(method, p, np.zeros(4), 1, 1e-3, 1e-6, 1e-9, 1e-3, 10, 1e-3, True,
                           np.empty(4), np.empty((4, 4)), np.empty(K.N_OBS), 0.0, 0.0)
    return time.perf_counter() - start

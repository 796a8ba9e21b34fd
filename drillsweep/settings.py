"""How to integrate: the steppers by name, the integration :class:`Settings`, the kernel's
:class:`Status` codes, and the float64 parameter vector the kernel reads (:func:`kernel_params`).

The layer under every driver (:mod:`drillsweep.simulate`, :mod:`drillsweep.periodic`, sweeps and
grids): it needs the kernel's index constants only (parameter layout, status and method codes),
never jitted code, so validating settings and building a command's job need no numba once those
constants live in the numba-free ``drillsweep/kernel/layout.py``.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .kernel import layout as K
from .errors import InputError
from .params import Coefficients, Params

#: The steppers by name, as ``Settings.method`` and ``--method`` take them, and their kernel codes.
#: rkf45: explicit Runge-Kutta-Fehlberg 4(5); rodas: the linearly implicit, L-stable Rodas5P;
#: auto: RKF45 while the problem is not stiff, Rodas5P while the bit sticks (docs/MODEL.md, Steppers).
METHODS: dict[str, int] = {"rkf45": K.METHOD_RKF45, "rodas": K.METHOD_RODAS, "auto": K.METHOD_AUTO}
TWO_PI = 2.0 * math.pi
#: How long a point runs: the fixed span, or until its class is decided (drillsweep.decide).
HORIZONS = ("fixed", "decide")
#: [s] The last window of a decided point no piece decided, over which it is classified with
#: the exponent (drillsweep.decide.FINAL_WINDOW): the shortest maximum span ``decide`` takes.
FINAL_WINDOW = 500.0
#: [s] The commands' maximum span with ``--horizon decide`` and no ``--t-end``: twice the paper's
#: 1500 s (benchmarks/RESULTS.md, "Decided classes"); decided points stop long before it.
DECIDE_SPAN = 3000.0


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Status(enum.IntEnum):
    """How an integration ended; ``message`` is what the user sees."""

    OK = K.STATUS_OK
    MAX_STEPS = K.STATUS_MAX_STEPS
    STEP_TOO_SMALL = K.STATUS_STEP_TOO_SMALL
    NONFINITE = K.STATUS_NONFINITE
    SINGULAR = K.STATUS_SINGULAR

    @property
    def message(self) -> str:
        return {
            Status.OK: "ok",
            Status.MAX_STEPS: "step budget exhausted before t_end; raise max_steps or loosen rtol/atol",
            Status.STEP_TOO_SMALL: "step size fell below round-off; the problem may be too stiff "
                                   "for these tolerances",
            Status.NONFINITE: "the state became infinite or NaN",
            Status.SINGULAR: "the Rosenbrock matrix I/(h gamma) - J became singular; try "
                             "method='rkf45' or a smaller max_step",
        }[self]


@dataclass(frozen=True)
class Settings:
    """How to integrate and what to observe. Times in s, thresholds in SI.

    Attributes:
        t_end: end of the simulated span [s] (the start is always t = 0).
        transient: start of the analysis window [s]; observers see t >= transient.
        rtol, atol: relative and absolute error tolerances of the step-size controller.
        max_step: largest step [s]. The observers are exact between steps (on the dense output),
            so the cap is not needed to see short events; the default 0.01 s is kept because
            it reproduces the paper's specs, costing only about 5 % in time
            (docs/MODEL.md, "The step cap"). A value >= t_end means no cap.
        max_steps: budget of step attempts (accepted + rejected).
        stick_threshold: |phi_dot| below this counts as stuck [rad/s]; None means 10/eps, ten
            times the friction smoothing width (1e-3 rad/s for Table 1; MODEL-NOTES §4).
        transition: ``"printed"`` (Eq. 15 as printed) or ``"continuous"`` (MODEL-NOTES §3).
        max_peaks: how many of the last peaks of x and phi_dot are kept.
        classify: also record the lobe-passage section and the tangent-linear Lyapunov
            exponent over the window, and classify the motion (:mod:`drillsweep.classify`);
            the steps, and so every other result, are the same either way.
        max_sections: how many of the last section points are kept (with ``classify``).
        settle: stop early once the run has settled on a periodic orbit: when the last
            ``settle_repeats`` periods of lobe passages (p <= 16 passages) each repeat the one
            before within the period tolerance of :mod:`drillsweep.classify`, the analysis
            window restarts at that passage and the run ends whole periods later, covering at
            least ``settle_window`` s (possibly before ``transient``: ``Result.window_start``
            says where the window began). Chaotic, quasi-periodic and slowly converging runs
            never settle and run the full span.
        method: the stepper: ``"rkf45"`` (explicit), ``"rodas"`` (Rodas5P, linearly implicit) or
            ``"auto"`` (RKF45 while not stiff, Rodas5P while the bit sticks); see docs/MODEL.md.
        shoot: after the run, converge the periodic orbit from the window's lobe passages
            (:func:`drillsweep.periodic.shoot_from_result`; needs ``classify``) and give it as
            ``Result.periodic_orbit``; the run itself is unchanged.
        horizon: ``"fixed"``: one run over [0, t_end], observed over [transient, t_end] (the
            paper's windows). ``"decide"``: run until the class is decided
            (:mod:`drillsweep.decide`): pieces of ``t_end - transient`` s, each judged
            (converged onto a stable orbit found by shooting, repeating, stuck, steady), up to a
            maximum span of ``t_end``; a point not decided early is classified over its last
            piece, with the exponent. Needs ``classify``; not with ``settle``.
    """

    t_end: float = 300.0
    transient: float = 250.0
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = 0.01
    max_steps: int = 200_000_000
    stick_threshold: float | None = None
    transition: str = "printed"
    max_peaks: int = 64
    classify: bool = False
    max_sections: int = 256
    settle: bool = False
    settle_repeats: int = 5
    settle_window: float = 10.0
    method: str = "rkf45"
    shoot: bool = False
    horizon: str = "fixed"

    def __post_init__(self) -> None:
        for name in ("t_end", "rtol", "atol", "max_step", "stick_threshold"):
            v = getattr(self, name)
            if name == "stick_threshold" and v is None:
                continue
            if not (_is_number(v) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a positive finite number, got {v!r}")
        if not (_is_number(self.transient) and math.isfinite(self.transient)
                and 0.0 <= self.transient < self.t_end):
            raise InputError(f"transient={self.transient!r} s must satisfy 0 <= transient < "
                             f"t_end={self.t_end!r} s")
        if self.rtol < 1e-13:
            raise InputError(f"rtol={self.rtol!r} is below what double precision can honour (1e-13)")
        for name in ("classify", "settle", "shoot"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not (_is_number(self.settle_window) and math.isfinite(self.settle_window)
                and self.settle_window > 0):
            raise InputError(f"settle_window must be a positive number of seconds, "
                             f"got {self.settle_window!r}")
        for name in ("max_steps", "max_peaks", "max_sections", "settle_repeats"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"{name} must be a positive integer, got {v!r}")
        if self.transition not in ("printed", "continuous"):
            raise InputError(f"transition must be 'printed' or 'continuous', got {self.transition!r}")
        if self.method not in METHODS:
            raise InputError(f"unknown method {self.method!r} (known: {', '.join(METHODS)})")
        if self.shoot and not self.classify:
            raise InputError("shoot needs classify (the lobe passages it starts from)")
        if self.horizon not in HORIZONS:
            raise InputError(f"unknown horizon {self.horizon!r} (known: {', '.join(HORIZONS)})")
        if self.horizon == "decide":
            if not self.classify:
                raise InputError("horizon 'decide' needs classify (the lobe passages it judges)")
            if self.settle:
                raise InputError("horizon 'decide' and settle both stop a run early; give one")
            if self.t_end < FINAL_WINDOW:
                raise InputError(f"--horizon decide needs a maximum span t_end of at least "
                                 f"{FINAL_WINDOW:g} s (the window an undecided point's exponent "
                                 f"is measured over), got {self.t_end:g} s")

    def resolved(self, params: Params) -> Settings:
        """These settings with the stick threshold made explicit (10/eps when None)."""
        if self.stick_threshold is not None:
            return self
        return replace(self, stick_threshold=10.0 / params.eps)

    def replace(self, **changes: object) -> Settings:
        names = {f.name for f in fields(Settings)}
        for key in changes:
            if key not in names:
                raise InputError(f"unknown setting {key!r} (known: {', '.join(sorted(names))})")
        return replace(self, **changes)

    def to_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(Settings)}


def kernel_params(c: Coefficients, phi_mr0: float = 0.0, transition: str = "printed") -> np.ndarray:
    """The float64 parameter vector the kernel reads (layout: the ``P_*`` constants)."""
    p = np.empty(K.N_PARAMS)
    p[K.P_INV_M_A] = 1.0 / c.m_a
    p[K.P_C_A] = c.c_a
    p[K.P_K_A] = c.k_a
    p[K.P_K_C] = c.k_c
    p[K.P_F_0] = c.F_0
    p[K.P_INV_I_T] = 1.0 / c.I_t
    p[K.P_C_T] = c.c_t
    p[K.P_K_T] = c.k_t
    p[K.P_OMEGA] = c.omega_mr
    p[K.P_PHI_MR0] = phi_mr0
    p[K.P_FRIC_ARM] = 2.0 / 3.0 * c.r_h
    p[K.P_CUT] = c.cut
    p[K.P_S_0] = c.s_0
    p[K.P_N_B] = c.n_b
    p[K.P_MU_E] = c.mu_e
    p[K.P_MU_D] = c.mu_d
    p[K.P_TAU] = c.tau
    p[K.P_EPS] = c.eps
    p[K.P_ETA] = c.eta
    p[K.P_CONTINUOUS] = 1.0 if transition == "continuous" else 0.0
    return p


#: The kinds of special point a continued branch marks (drillsweep.periodic), in the order they
#: are looked for; here, beside the other shared names, so plots name them without the kernel.
SPECIAL_KINDS = {"F": "fold", "PD": "period doubling", "NS": "Neimark-Sacker",
                 "G": "grazing of the contact band", "SO": "stick onset"}

"""The rotation number of the stick-slip cycle against the lobe passages.

In stick-slip the bit sticks and slips in a cycle whose period need not be locked to the lobe
passages (psi = n_b phi mod 2 pi crossing 0). Locked, the motion is a periodic orbit of the
section map that :mod:`drillsweep.periodic` can shoot; not locked, it is a torus with no isolated
orbit to find. This module measures which, from a sampled trajectory.

A cycle starts at a *stick exit*: phi_dot rising through ``EXIT_LEVEL`` omega_mr after the bit
has been stuck (|phi_dot| below the stick threshold at a sample since the previous exit). Half
the table speed lies well clear of both the stick phase and the slip peak (about 2.4 omega_mr),
so the crossing is steep and its time is well defined; time and phi at the crossing are
interpolated linearly between the samples. With the exits' bit angles phi_k, k = 0..N-1, the
advances a_k = n_b (phi_{k+1} - phi_k) / 2 pi are the lobe passages of cycle k and

    rho = n_b (phi_{N-1} - phi_0) / (2 pi (N - 1))

their mean, the rotation number of the cycle map (lobe passages per stick-slip cycle). Its
uncertainty is the discrepancy of the orbit over N - 1: the range over k of S_k - k rho, S_k =
a_0 + ... + a_{k-1}. A locked orbit (S_k - k p/q periodic) and a quasi-periodic orbit conjugate
to a rotation (S_k - k rho = h(y_k) - h(y_0), h bounded) both have a bounded discrepancy, and the
error of the mean is the discrepancy at k = N - 1 over N - 1, at most this range over N - 1. (For
any circle homeomorphism it is below 1 / (N - 1); the measured range is tighter and is what the
orbit shows.)

The verdict, from the exit phases psi_k = n_b phi_k mod 2 pi:

* **locked** q cycles / p passages: the phases repeat with period q <= ``Q_MAX``
  (|psi_{k+q} - psi_k| < ``PHASE_TOL`` for every k), and rho is p / q within its uncertainty;
* **quasi-periodic**: the phases fill the circle (largest circular gap between them below
  ``FILL_GAP``, a quarter of 2 pi / Q_MAX, while a periodic orbit of q <= Q_MAX points leaves a
  gap of at least 2 pi / q) and rho is not within its uncertainty of any p / q with q <= Q_MAX;
* **unresolved**: neither (a longer period, a transient not yet over, or too short a span for
  the phases to fill the circle);
* **too few cycles**: fewer than ``MIN_EXITS`` stick exits;
* **no stick-slip**: the bit never stuck.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InputError
from .settings import TWO_PI

#: Stick exits are phi_dot rising through this fraction of the table speed omega_mr.
EXIT_LEVEL = 0.5
#: Longest period (in stick-slip cycles) a lock is looked for at, as shooting's P_MAX.
Q_MAX = 16
#: Fewest stick exits judged: every period q <= Q_MAX then repeats at least once in full.
MIN_EXITS = 2 * Q_MAX + 1
#: [rad] Exit phases that repeat within this are the same point of a locked orbit. A settled
#: locked orbit repeats to 1e-6 rad at sample_dt 0.002-0.02 s (50 RPM, stick-slip preset); the
#: 1e-3 rad of its first cycles after 300 s is the orbit still converging. A torus whose rho is
#: within PHASE_TOL / (2 pi q) of p / q could repeat this closely; the uncertainty test rejects it.
PHASE_TOL = 1e-2
#: [rad] The exit phases fill the circle when their largest gap is below this.
FILL_GAP = TWO_PI / Q_MAX / 4
#: [s] Default span of the continuation (:func:`stick_slip_cycle`): about 340 cycles at 30 RPM.
SPAN = 1000.0
#: [s] Sampling interval of the continuation's trajectory.
SAMPLE_DT = 0.01

@dataclass(frozen=True)
class StickSlipCycle:
    """The stick-slip cycle against the lobe passages (module docstring), SI units.

    ``verdict`` is "locked", "quasi-periodic", "unresolved", "too few cycles" or "no stick-slip";
    ``rho`` lobe passages per cycle ± ``uncertainty`` over ``n_cycles`` cycles of mean ``period``
    [s]; ``phases`` the exit phases psi_k [rad]; ``largest_gap`` [rad] the largest
    circular gap between them; ``p``, ``q`` the lock (0, 0 unless locked); ``span`` the time
    interval [s] the exits were sought in; ``wall_time`` [s] of the continuation run and this
    analysis (:func:`stick_slip_cycle`; 0 when analysed from a given trajectory).
    """

    verdict: str
    rho: float
    uncertainty: float
    n_cycles: int
    period: float
    largest_gap: float
    p: int
    q: int
    span: tuple[float, float]
    level: float
    phases: np.ndarray = field(repr=False)
    wall_time: float = 0.0

    @property
    def locked(self) -> bool:
        return self.verdict == "locked"

    def to_dict(self) -> dict[str, object]:
        """The JSON form (``simulate --shoot --json``'s ``stick_slip_cycle`` object)."""
        return {"verdict": self.verdict, "rho": self.rho, "uncertainty": self.uncertainty,
                "n_cycles": self.n_cycles, "period": self.period,
                "largest_gap": self.largest_gap, "p": self.p, "q": self.q,
                "span": list(self.span), "level": self.level, "wall_time": self.wall_time}

    def describe(self) -> str:
        """One line for the human summary."""
        if self.verdict == "no stick-slip":
            return (f"stick-slip cycle: none (the bit did not stick in "
                    f"[{self.span[0]:g}, {self.span[1]:g}] s)")
        if self.verdict == "too few cycles":
            return (f"stick-slip cycle: too few cycles ({self.phases.size} stick exits in "
                    f"[{self.span[0]:g}, {self.span[1]:g}] s, need {MIN_EXITS})")
        rate = (f"{self.rho:.{_decimals(self.uncertainty)}f} ± {self.uncertainty:.1g} lobe "
                f"passages per cycle over {self.n_cycles} cycles")
        if self.verdict == "locked":
            return (f"stick-slip cycle locked: {self.p} lobe passages per {self.q} cycles "
                    f"({rate})")
        gap = f"largest gap {self.largest_gap:.2g} rad"
        if self.verdict == "quasi-periodic":
            return (f"stick-slip cycle quasi-periodic: {rate} (exit phases fill the circle, "
                    f"{gap}; not locked at q ≤ {Q_MAX})")
        return (f"stick-slip cycle unresolved: {rate} (no repeat at q ≤ {Q_MAX}, {gap}: the "
                f"phases do not fill the circle yet)")


def _decimals(uncertainty: float) -> int:
    """Decimals of rho down to the first significant digit of its uncertainty."""
    if not (math.isfinite(uncertainty) and uncertainty > 0):
        return 6
    return max(0, -math.floor(math.log10(uncertainty)))


def stick_exits(t: np.ndarray, phi: np.ndarray, phi_dot: np.ndarray, level: float,
                stick_threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] and bit angles [rad] of the stick exits of a sampled trajectory: phi_dot rising
    through ``level`` [rad/s] with a stuck sample (|phi_dot| < ``stick_threshold``) since the
    previous exit (or the start), both interpolated linearly between the samples."""
    up = np.flatnonzero((phi_dot[:-1] < level) & (phi_dot[1:] >= level))
    stuck = np.cumsum(np.abs(phi_dot) < stick_threshold)
    keep, seen = [], 0
    for i in up:
        if stuck[i] > seen:
            keep.append(i)
            seen = stuck[i]
    i = np.array(keep, dtype=np.int64)
    s = (level - phi_dot[i]) / (phi_dot[i + 1] - phi_dot[i])
    return t[i] + s * (t[i + 1] - t[i]), phi[i] + s * (phi[i + 1] - phi[i])


def rotation_number(t: np.ndarray, phi: np.ndarray, phi_dot: np.ndarray, n_b: float,
                    omega_mr: float, stick_threshold: float) -> StickSlipCycle:
    """The stick-slip cycle of a sampled trajectory (t [s], phi [rad], phi_dot [rad/s]) of a bit
    with ``n_b`` lobes under a table turning at ``omega_mr`` [rad/s] (module docstring)."""
    t, phi, phi_dot = (np.asarray(a, dtype=np.float64) for a in (t, phi, phi_dot))
    if not (t.ndim == 1 and t.shape == phi.shape == phi_dot.shape and t.size >= 2):
        raise InputError("t, phi and phi_dot must be 1-d arrays of one length, at least 2")
    if not np.all(np.isfinite(phi_dot)) or not np.all(np.isfinite(phi)):
        raise InputError("the trajectory has non-finite samples")
    level = EXIT_LEVEL * omega_mr
    span = (float(t[0]), float(t[-1]))
    t_exit, phi_exit = stick_exits(t, phi, phi_dot, level, stick_threshold)
    psi = np.mod(n_b * phi_exit, TWO_PI)
    n = t_exit.size
    stuck = bool(np.any(np.abs(phi_dot) < stick_threshold))
    if not stuck or n < MIN_EXITS:
        return StickSlipCycle("too few cycles" if stuck else "no stick-slip", math.nan, math.nan,
                              max(n - 1, 0), math.nan, math.nan, 0, 0, span, level, psi)
    advance = n_b * np.diff(phi_exit) / TWO_PI
    rho = float(advance.sum() / (n - 1))
    discrepancy = np.concatenate([[0.0], np.cumsum(advance)]) - rho * np.arange(n)
    uncertainty = float(np.ptp(discrepancy) / (n - 1))
    gap = largest_gap(psi)
    p, q = 0, _repeat_period(psi)
    if q and abs(rho - round(q * rho) / q) <= uncertainty:
        verdict, p = "locked", round(q * rho)
    elif gap < FILL_GAP and all(abs(rho - round(k * rho) / k) > uncertainty
                                for k in range(1, Q_MAX + 1)):
        verdict, q = "quasi-periodic", 0
    else:
        verdict, q = "unresolved", 0
    period = float((t_exit[-1] - t_exit[0]) / (n - 1))
    return StickSlipCycle(verdict, rho, uncertainty, n - 1, period, gap, p, q, span, level, psi)


def largest_gap(psi: np.ndarray) -> float:
    """The largest gap [rad] between phases on the circle (2 pi for fewer than two)."""
    if psi.size < 2:
        return TWO_PI
    s = np.sort(psi)
    return float(max(np.max(np.diff(s)), TWO_PI - s[-1] + s[0]))


def _repeat_period(psi: np.ndarray) -> int:
    """The least q <= Q_MAX with |psi_{k+q} - psi_k| < PHASE_TOL on the circle for all k, or 0."""
    for q in range(1, min(Q_MAX, psi.size - 1) + 1):
        d = np.mod(psi[q:] - psi[:-q] + math.pi, TWO_PI) - math.pi
        if np.max(np.abs(d)) < PHASE_TOL:
            return q
    return 0


def stick_slip_cycle(result, span: float = SPAN, sample_dt: float = SAMPLE_DT) -> StickSlipCycle:
    """The stick-slip cycle after a run: continue ``result`` (a :class:`drillsweep.simulate.Result`)
    from its end (:meth:`Result.handover`) for ``span`` s with its parameters and integration
    settings, sampled every ``sample_dt`` s, and measure the cycle's rotation number on that.

    The run's own window is usually too short (50 s is 17 cycles at 30 RPM) and unsampled; a
    continuation of the end state adds no second transient. An InputError if the run or its
    continuation failed.
    """
    if not result.ok:
        raise InputError(f"the run failed at t = {result.t_reached:.6g} s: {result.status.message}")
    for name, v in (("span", span), ("sample_dt", sample_dt)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
    from .simulate import simulate

    start = time.perf_counter()
    state, phi_mr0 = result.handover()
    settings = result.settings.replace(t_end=float(span), transient=0.0, classify=False,
                                       shoot=False, settle=False, horizon="fixed")
    run = simulate(result.params, settings=settings, initial_state=state, phi_mr0=phi_mr0,
                   sample_dt=sample_dt)
    if not run.ok:
        raise InputError(f"the stick-slip cycle's continuation of {span:g} s failed at "
                         f"t = {run.t_reached:.6g} s: {run.status.message}")
    tr, c = run.trajectory, run.coefficients
    cycle = rotation_number(tr.t + result.t_reached, tr.phi, tr.phi_dot, c.n_b, c.omega_mr,
                            settings.stick_threshold)
    return replace(cycle, wall_time=time.perf_counter() - start)

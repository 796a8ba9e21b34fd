"""Attractor or chaotic transient: an escape ensemble on one state of one parameter set.

A chaotic state that a long run stays on for a while may be an attractor or a chaotic saddle
(a transient): runs started on it leave it after a random time, and for a saddle the times are
close to exponentially distributed, S(t) = P(not yet left by t) ~ exp(-kappa t), with the
escape rate kappa and the mean lifetime 1 / kappa. An :class:`EscapeSpec` places N members on
a state (member k, k = 1..N, has x shifted by k * spread) and runs each in pieces of ``piece``
seconds (:class:`MemberRun`, like :mod:`drillsweep.decide`: ``simulate(..., tangent=False)`` with
the lobe passages on) until a piece satisfies the exit rule (:class:`Leave`, e.g. x_max > 12 mm:
the member reached another attractor) or the span reaches ``t_max``. The escape time is the end
of the leaving piece (the member left within the last ``piece`` seconds); a member that never
leaves is censored at ``t_max`` (a failed integration censors it where the last good piece
ended).

The spec answers what :func:`drillsweep.sweep.run_sweep` asks of every spec, with one 1-D group
``escape`` over the member index, and names its :attr:`EscapeSpec.point_runner`; so an escape
file is resumable, sharded, merged and run on threads, processes or dask like the grids, and
each member is a pure function of the spec (bit for bit the same wherever it runs).

:func:`statistics` is a pure function of the members' (escaped, escape_time) records: the
Kaplan-Meier survival S(t) at the piece ends; the censored-exponential maximum-likelihood rate
kappa = d / T_total (d escapes after ``t_start``, T_total the summed time every member was
observed from ``t_start`` to its escape or censoring) with the exact 95 % interval
[chi2(0.025; 2d) / 2T, chi2(0.975; 2d + 2) / 2T] (d = 0: the one-sided bound -ln(0.05) / T);
the lifetime 1 / kappa with the reciprocal interval; and beside the MLE a least-squares fit of
ln S(t) over the piece ends from the first escape on, so one sees whether the escape is
memoryless (the two agree) or delayed (the MLE from t = 0 is then too low).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .params import Params
from .settings import Settings
from .sweep import OneGroup

ESCAPE = "escape"
#: Piece observables an exit rule may test: Result attribute -> (SI unit, units accepted with
#: their factor to SI; "" is the SI value as typed).
OBSERVABLES = {
    "x_max": ("m", {"": 1.0, "m": 1.0, "mm": 1e-3}),
    "x_min": ("m", {"": 1.0, "m": 1.0, "mm": 1e-3}),
    "phidot_max": ("rad/s", {"": 1.0, "rad/s": 1.0}),
    "phidot_min": ("rad/s", {"": 1.0, "rad/s": 1.0}),
    "stick_fraction": ("1", {"": 1.0}),
    "contact_loss_fraction": ("1", {"": 1.0}),
}
_RULE = re.compile(r"^\s*([a-z_]+)\s*([<>])\s*([-+0-9.eE]+)\s*([A-Za-z/]*)\s*$")


@dataclass(frozen=True)
class Leave:
    """The exit rule: a piece leaves the state when ``observable op threshold`` holds (SI)."""

    observable: str
    op: str                 # ">" or "<"
    threshold: float        # SI
    text: str = ""          # as typed

    def left(self, piece) -> bool:
        value = float(getattr(piece, self.observable))
        return value > self.threshold if self.op == ">" else value < self.threshold

    def describe(self) -> str:
        unit = OBSERVABLES[self.observable][0]
        return f"{self.observable} {self.op} {self.threshold:g}" + ("" if unit == "1" else f" {unit}")

    def to_dict(self) -> dict[str, object]:
        return {"observable": self.observable, "op": self.op, "threshold": self.threshold}


def parse_leave(text: str) -> Leave:
    """``x_max>12mm`` (an observable of :data:`OBSERVABLES`, > or <, a number, a unit) in SI."""
    m = _RULE.match(str(text))
    if not m:
        raise InputError(f"--leave takes OBSERVABLE>VALUE[UNIT] or OBSERVABLE<VALUE[UNIT] "
                         f"(e.g. x_max>12mm), got {text!r}")
    name, op, number, unit = m.groups()
    if name not in OBSERVABLES:
        raise InputError(f"--leave {text}: unknown observable {name!r} "
                         f"(known: {', '.join(OBSERVABLES)})")
    try:
        value = float(number)
    except ValueError:
        raise InputError(f"--leave {text}: {number!r} is not a number") from None
    si, units = OBSERVABLES[name]
    if unit not in units:
        known = ", ".join(u for u in units if u) or "none (a fraction)"
        raise InputError(f"--leave {text}: unit {unit!r} does not fit {name} (units: {known})")
    if not math.isfinite(value):
        raise InputError(f"--leave {text}: the threshold must be finite")
    return Leave(name, op, value * units[unit], str(text).strip())


def piece_ends(piece: float, t_max: float) -> np.ndarray:
    """The ends of the pieces [s]: piece, 2 piece, ..., t_max (the last one shorter if t_max is
    not a whole number of pieces)."""
    n = max(1, math.ceil(t_max / piece - 1e-9))
    return np.minimum(piece * np.arange(1, n + 1), t_max)


def piece_plan(settings: Settings, piece: float, t_max: float
               ) -> tuple[list[float], list[tuple[Settings, bool]]]:
    """The piece ends (:func:`piece_ends`) and the plan of :func:`drillsweep.decide.run_pieces`
    that reaches them (``settings`` with each piece's length, no tangent): an escape member's
    and a mapped start's (drillsweep.mapper)."""
    ends = [float(end) for end in piece_ends(piece, t_max)]
    return ends, [(settings.replace(t_end=end - prev), False)
                  for prev, end in zip([0.0, *ends[:-1]], ends)]


@dataclass(frozen=True)
class MemberRun:
    """Runs one member in pieces until it leaves or reaches ``t_max`` (what each escape point
    computes; picklable, so loky and dask workers take it). Returns the point record of its last
    piece (:func:`drillsweep.sweep.point_record`, stitched like a decided run: counters over the
    whole run, t_reached the time run) with ``escaped`` and ``escape_time``."""

    leave: Leave
    piece: float
    t_max: float

    def __call__(self, params: Params, settings: Settings, state: np.ndarray, phi_mr0: float
                 ) -> dict[str, object]:
        from .decide import run_pieces, stitch
        from .sweep import point_record

        y0 = np.array(state, dtype=np.float64)
        ends, plan = piece_plan(settings, self.piece, self.t_max)
        pieces, t, escaped = [], 0.0, 0
        for end, p in zip(ends, run_pieces(params, plan, y0, phi_mr0)):
            pieces.append(p)
            if not p.ok:                  # censored where the last good piece ended
                break
            t = end
            if self.leave.left(p):
                escaped = 1
                break
        last = pieces[-1]
        start = t - last.settings.t_end if last.ok else t
        rec = point_record(stitch(settings.replace(t_end=self.t_max), y0, phi_mr0, pieces, last,
                                  start, None))
        rec["escaped"] = escaped
        rec["escape_time"] = t
        rec["pieces"] = len(pieces)
        return rec

    def to_dict(self) -> dict[str, object]:
        return {"leave": self.leave.to_dict(), "leave_text": self.leave.text,
                "piece": self.piece, "t_max": self.t_max}


@dataclass(frozen=True)
class EscapeSpec(OneGroup):
    """An escape ensemble: ``members`` starts on ``state`` (with the table angle ``phi_mr0``),
    member k (1-based) shifted by k * ``spread`` in x, each run by ``run``. ``origin`` says where
    the state came from (--state, or --from-time T of a run from ``ic``); ``t_start_stats`` is
    where the statistics start counting. ``settings`` are those of one piece (transient 0)."""

    scenario: str
    base: Params
    settings: Settings
    state: tuple[float, float, float, float]
    phi_mr0: float
    members: int
    spread: float
    run: MemberRun
    origin: dict = field(default_factory=dict)
    t_start_stats: float = 0.0
    version: str = ""

    kind = ESCAPE

    @property
    def initial_state(self) -> tuple[float, float, float, float]:
        return self.state

    @property
    def n_points(self) -> int:
        return self.members

    def point_params(self, name: str, k: int) -> Params:
        return self.base

    def start_state(self, name: str, k: int) -> tuple[np.ndarray, float]:
        """Member k + 1: the state with x shifted by (k + 1) * spread."""
        state = np.array(self.state, dtype=np.float64)
        state[0] += (k + 1) * self.spread
        return state, self.phi_mr0

    def where(self, k: int) -> str:
        return f"member={k + 1}"

    def to_dict(self) -> dict[str, object]:
        return {"kind": ESCAPE, "scenario": self.scenario, "params": self.base.to_dict(),
                "settings": self.settings.to_dict(), "initial_state": list(self.state),
                "phi_mr0": self.phi_mr0, "members": self.members, "spread": self.spread,
                **self.run.to_dict(), "origin": dict(self.origin),
                "t_start_stats": self.t_start_stats, "drillsweep_version": self.version}


def state_at(params: Params, settings: Settings, t: float, ic=(0.0,) * 4
             ) -> tuple[tuple[float, float, float, float], float]:
    """The state and rotary-table angle at time ``t`` of a run from ``ic`` (table angle 0), with
    phi and phi_mr shifted by whole turns as a handover does (the motion is unchanged)."""
    from .simulate import simulate

    run = simulate(params, settings=settings.replace(t_end=t, transient=0.0, classify=False),
                   initial_state=ic, tangent=False)
    if not run.ok:
        raise InputError(f"--from-time {t:g}: the run from {tuple(ic)} failed at "
                         f"{run.t_reached:g} s ({run.status.message})")
    state, phi = run.handover()
    return tuple(float(v) for v in state), float(phi)


def build_escape(base: Params, settings: Settings, *, state, phi_mr0: float, members: int,
                 spread: float, leave: Leave, piece: float, t_max: float,
                 origin: dict | None = None, t_start_stats: float = 0.0,
                 scenario: str = "") -> EscapeSpec:
    """Validate and resolve an escape ensemble (one-line InputErrors for bad numbers)."""
    from ._version import __version__
    from .simulate import check_state

    if isinstance(members, bool) or not isinstance(members, int) or members < 1:
        raise InputError(f"--members must be at least 1, got {members!r}")
    for name, v in (("--piece", piece), ("--spread", spread)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be positive, got {v:g}")
    if not (math.isfinite(t_max) and t_max >= piece):
        raise InputError(f"--t-max {t_max:g} s must be at least one piece ({piece:g} s)")
    if not (math.isfinite(t_start_stats) and 0.0 <= t_start_stats < t_max):
        raise InputError(f"--t-start-stats {t_start_stats:g} s must lie in [0, t_max)")
    if not math.isfinite(phi_mr0):
        raise InputError(f"the rotary-table angle must be finite, got {phi_mr0!r}")
    state = check_state(state, "--state")
    piece_settings = settings.resolved(base).replace(t_end=float(piece), transient=0.0,
                                                     classify=True)
    return EscapeSpec(scenario, base, piece_settings, state, float(phi_mr0), members,
                      float(spread), MemberRun(leave, float(piece), float(t_max)),
                      dict(origin or {}), float(t_start_stats), __version__)


# --- statistics -----------------------------------------------------------------------------------

#: Two-sided confidence level of the escape rate's interval.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class EscapeStats:
    """What the members' records say (:func:`statistics`); rates in 1/s, times in s."""

    members: int
    escaped: int              # all escapes
    t_max: float
    t_start: float
    d: int                    # escapes after t_start
    at_risk: int              # members not escaped by t_start
    T_total: float            # observed member-seconds after t_start
    kappa: float              # d / T_total
    kappa_lo: float
    kappa_hi: float
    lifetime: float           # 1 / kappa (inf with d = 0)
    lifetime_lo: float        # 1 / kappa_hi
    lifetime_hi: float        # 1 / kappa_lo (inf with d = 0)
    fit_kappa: float          # -slope of ln S(t) from the first escape on (NaN: too few points)
    fit_intercept: float      # its ln S at t = 0 (0 for memoryless escape from t = 0)
    fit_points: int
    first_escape: float       # NaN with none
    verdict: str              # "chaotic attractor" | "chaotic transient"

    @property
    def transient(self) -> bool:
        return self.d > 0

    def as_dict(self) -> dict[str, object]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def text(self) -> str:
        """'64 members, 41 escaped by 8000 s; kappa 1.6e-4 1/s [1.2e-4, 2.2e-4] (95 %),
        lifetime 6.2e3 s [4.6e3, 8.5e3]: chaotic transient'."""
        return stats_text(self.as_dict())


def stats_text(s: dict) -> str:
    """The one line of :meth:`EscapeStats.text` from its :meth:`as_dict` (what files keep)."""
    head = f"{s['members']} members, {s['escaped']} escaped by {s['t_max']:g} s"
    if s["t_start"] > 0:
        head += f" ({s['d']} after {s['t_start']:g} s, {s['at_risk']} at risk then)"
    if s["d"] == 0:
        return (f"{head}; kappa < {s['kappa_hi']:.2g} 1/s (95 %), lifetime > "
                f"{s['lifetime_lo']:.2g} s: chaotic attractor (no escape over the span; "
                f"kappa < bound)")
    fit = (f"; ln S fit from {s['first_escape']:g} s: kappa {s['fit_kappa']:.2g} 1/s"
           if math.isfinite(s["fit_kappa"]) else "")
    return (f"{head}; kappa {s['kappa']:.2g} 1/s [{s['kappa_lo']:.2g}, {s['kappa_hi']:.2g}] "
            f"({100 * CONFIDENCE:.0f} %), lifetime {s['lifetime']:.2g} s "
            f"[{s['lifetime_lo']:.2g}, {s['lifetime_hi']:.2g}]: chaotic transient{fit}")


def survival(escaped: np.ndarray, times: np.ndarray, ends: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kaplan-Meier S(t) at the piece ends, with the members at risk and the escapes at each
    (a member censored early, by a failed piece, leaves the risk set there). Without early
    censoring S is the plain fraction not yet escaped."""
    escaped = np.asarray(escaped).astype(bool)
    times = np.asarray(times, dtype=float)
    S, risk, events = np.empty(ends.size), np.empty(ends.size, int), np.empty(ends.size, int)
    s, prev = 1.0, -math.inf
    for j, t in enumerate(ends):
        alive = times > prev                     # neither escaped nor censored before this piece
        n = int(np.count_nonzero(alive))
        e = int(np.count_nonzero(alive & escaped & (times <= t)))
        s *= (1.0 - e / n) if n else 1.0
        S[j], risk[j], events[j], prev = s, n, e, t
    return S, risk, events


def statistics(escaped, times, t_max: float, ends: np.ndarray, t_start: float = 0.0
               ) -> EscapeStats:
    """The escape statistics of members with ``escaped`` (0/1) and ``times`` (escape or
    censoring time [s]); ``ends`` the piece ends, ``t_start`` where the counting starts
    (members that left before it are not at risk; module docstring)."""
    from scipy.stats import chi2

    escaped = np.asarray(escaped).astype(bool)
    times = np.asarray(times, dtype=float)
    n = escaped.size
    risk = times > t_start
    d = int(np.count_nonzero(risk & escaped))
    T = float(np.sum(np.maximum(times[risk] - t_start, 0.0)))
    alpha = 1.0 - CONFIDENCE
    if T <= 0:
        kappa = lo = hi = math.nan
    elif d == 0:
        kappa, lo, hi = 0.0, 0.0, -math.log(alpha) / T       # one-sided 95 % bound
    else:
        kappa = d / T
        lo = float(chi2.ppf(alpha / 2, 2 * d)) / (2 * T)
        hi = float(chi2.ppf(1 - alpha / 2, 2 * d + 2)) / (2 * T)
    inv = (lambda k: 1.0 / k if k > 0 else math.inf)
    S, _, _ = survival(escaped, times, ends)
    first = float(times[escaped].min()) if escaped.any() else math.nan
    keep = (ends >= first) & (S > 0) if escaped.any() else np.zeros(ends.size, bool)
    fit_kappa = fit_b = math.nan
    if np.count_nonzero(keep) >= 2:
        slope, fit_b = np.polyfit(ends[keep], np.log(S[keep]), 1)
        fit_kappa, fit_b = float(-slope), float(fit_b)
    return EscapeStats(n, int(escaped.sum()), float(t_max), float(t_start), d,
                       int(np.count_nonzero(risk)), T, kappa, lo, hi, inv(kappa), inv(hi),
                       inv(lo), fit_kappa, fit_b, int(np.count_nonzero(keep)), first,
                       "chaotic transient" if d > 0 else "chaotic attractor")


def analyse(f) -> EscapeStats:
    """The statistics of an open escape file whose members are all done, written into its
    ``survival`` group (store.write_survival) and the file marked analysed."""
    import json

    from .store.escape import write_survival

    g = f[ESCAPE]
    spec = json.loads(str(f.attrs["spec_json"]))
    ends = f["survival"]["t"][()]
    stats = statistics(g["escaped"][()], g["escape_time"][()], float(spec["t_max"]), ends,
                       float(spec.get("t_start_stats", 0.0)))
    S, risk, events = survival(g["escaped"][()], g["escape_time"][()], ends)
    write_survival(f, S, risk, events, stats.as_dict())
    return stats


def escape_line(summary: dict) -> str:
    """``info``'s line of an escape file (store.escape.summary): its statistics, or that the
    members are not all done yet."""
    if summary.get("stats") is None:
        return "escape: statistics not computed yet (members not all done: resume or merge)"
    return "escape: " + stats_text(summary["stats"])


__all__ = ["ESCAPE", "OBSERVABLES", "EscapeSpec", "EscapeStats", "Leave", "MemberRun",
           "analyse", "build_escape", "escape_line", "parse_leave", "piece_ends", "piece_plan",
           "state_at",
           "statistics", "stats_text", "survival"]

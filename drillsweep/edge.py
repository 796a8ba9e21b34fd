"""The edge between two coexisting attractors, by bisection and edge tracking.

Where two attractors A and B coexist, the boundary of their basins holds a set that neither
attracts: an *edge state* (Skufca, Yorke & Eckhardt 2006, PRL 96, 174101; Schneider, Eckhardt &
Yorke 2007, PRL 99, 034502), a saddle with one unstable direction, periodic or chaotic. It is
found without knowing it: on a segment of initial states from one on A's side to one on B's side
a bisection on the label (which attractor a start reaches) brackets the boundary to any width;
the two bracketing trajectories stay together near the edge state until its unstable direction
separates them; from their states just before that the bisection is repeated, and so on. The
trajectory so refined stays near the edge for as long as one cares to track it, and its lobe
passages seed shooting for the saddle orbit (:func:`drillsweep.multishoot.multishoot`).

A state here is z = (x [m], x_dot [m/s], phi [rad], phi_dot [rad/s], phi_mr [rad]): the model's
state with the table's angle, which the forcing depends on (:func:`drillsweep.simulate.simulate`
starts from ``initial_state=z[:4], phi_mr0=z[4]``). :func:`bisect` and :func:`track` are pure
functions of their inputs and of the callables they are given (``label``, ``advance``,
``distance``), so they can be checked on a toy flow; :class:`Coexistence` binds them to the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .errors import InputError
from .params import Params
from .periodic import Problem
from .settings import Settings
from .simulate import handover, simulate
from .sweep import OneGroup
from .store.variables import EDGE_STOPS

#: Bisection stops when the bracket's distance (the ``distance`` callable) is below this.
BISECT_TOL = 1e-6
#: ... or after this many halvings.
MAX_HALVINGS = 60
#: track: a round whose advanced ends reach the same attractor is retried with dt halved, this
#: many times.
MAX_RETRIES = 4

Label = Callable[[np.ndarray], int]
Advance = Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray]]
Distance = Callable[[np.ndarray, np.ndarray], float]


@dataclass(frozen=True)
class Bracket:
    """Two states on either side of the basin boundary: ``a`` reaches label ``label_a``, ``b``
    another; ``width`` is distance(a, b); ``labels`` how many starts were labelled."""

    a: np.ndarray
    b: np.ndarray
    label_a: int
    label_b: int
    width: float
    labels: int


def bisect(label: Label, distance: Distance, a, b, tol: float = BISECT_TOL,
           max_halvings: int = MAX_HALVINGS, label_a: int | None = None,
           label_b: int | None = None) -> Bracket:
    """Bisection on the segment from a to b for the boundary between the labels' basins.

    ``label(z)`` says which attractor the start z reaches (an int); a and b must reach different
    ones (an InputError otherwise; pass ``label_a`` / ``label_b`` when known, to save a run).
    Halves the segment, keeping the half whose ends differ, until distance(a, b) < tol or
    ``max_halvings`` halvings. With more than two labels the half kept is the one where the
    midpoint differs from ``a``'s label, so the bracket always separates label_a from another.
    """
    a, b = np.asarray(a, dtype=np.float64).copy(), np.asarray(b, dtype=np.float64).copy()
    n = 0
    if label_a is None:
        label_a, n = label(a), n + 1
    if label_b is None:
        label_b, n = label(b), n + 1
    if label_a == label_b:
        raise InputError(f"both ends of the segment reach the same attractor (label {label_a})")
    for _ in range(max_halvings):
        if distance(a, b) < tol:
            break
        m = 0.5 * (a + b)
        lm, n = label(m), n + 1
        if lm == label_a:
            a = m
        else:
            b, label_b = m, lm
    return Bracket(a=a, b=b, label_a=label_a, label_b=label_b, width=distance(a, b), labels=n)


@dataclass
class EdgeTrack:
    """The outcome of :func:`track`: the edge trajectory pieced together from the ``a`` side of
    each bracket (``stop_reason`` says why it ended early, "" when it ran every round).
    ``sections`` are its lobe passages (t [s], x, x_dot, theta, phi_dot), t counted
    from the first bracket; ``times`` the start of each round, ``widths`` the bracket widths,
    ``separations`` the distance of the pair at the end of each round, ``starts`` and ``steps``
    the edge trajectory's state at the start of each round and the round's advance [s] (advance
    from starts[k] by steps[k] reproduces piece k exactly); ``last`` the last bracket."""

    sections: np.ndarray
    times: list[float] = field(default_factory=list)
    widths: list[float] = field(default_factory=list)
    separations: list[float] = field(default_factory=list)
    starts: list[np.ndarray] = field(default_factory=list)
    steps: list[float] = field(default_factory=list)
    labels: int = 0
    last: Bracket | None = None
    stop_reason: str = ""

    @property
    def exponents(self) -> np.ndarray:
        """[1/s] ln(separation / width) / step per round: the rate at which the edge's unstable
        direction pulls the bracketing pair apart (its leading exponent, where the pair stays
        in the linear range)."""
        n = len(self.separations)
        return np.log(np.array(self.separations) / np.array(self.widths[:n])) / \
            np.array(self.steps[:n])

    @property
    def duration(self) -> float:
        """[s] how long the tracked trajectory stayed between the attractors."""
        return self.times[-1] if self.times else 0.0


def track(label: Label, advance: Advance, distance: Distance, a, b, rounds: int, dt: float,
          tol: float = BISECT_TOL, label_a: int | None = None, label_b: int | None = None,
          progress: Callable[[int, EdgeTrack], None] | None = None) -> EdgeTrack:
    """Edge tracking: ``rounds`` times, bisect between a and b to ``tol``, then advance both ends
    of the bracket by ``dt`` [s] (``advance(z, dt)`` returns the state after dt and the lobe
    passages on the way, float[n, 5] with t from 0) and label them anew: the advanced pair is the
    next round's segment. A true label is kept along trajectories, but a computed one only to
    the integration's accuracy: restarting a run at the advanced state changes it by about rtol,
    which the edge's unstable direction amplifies like the bracket itself. So ``tol`` must lie
    well above that noise (1e-6 in the scaled norm at rtol 1e-8), and where both advanced ends
    reach the same attractor the round is retried with dt halved (MAX_RETRIES times; then
    tracking stops and ``stop_reason`` says so). dt should be short enough that the pair, started
    tol apart, is not yet separated (``separations`` show it: they should stay well below the
    attractors' distance).
    """
    out = EdgeTrack(sections=np.empty((0, 5)))
    t, pieces = 0.0, []
    for k in range(rounds):
        br = bisect(label, distance, a, b, tol, label_a=label_a, label_b=label_b)
        out.labels += br.labels
        out.widths.append(br.width)
        out.times.append(t)
        out.last = br
        step = dt
        for _ in range(MAX_RETRIES + 1):
            a, sec = advance(br.a, step)
            b, _ = advance(br.b, step)
            label_a, label_b = label(a), label(b)
            out.labels += 2
            if label_a != label_b:
                break
            step *= 0.5
        else:
            out.stop_reason = (f"round {k}: both ends reach attractor {label_a} even after "
                               f"{step * 2:.3g} s (label noise above the bracket's width?)")
            break
        if sec.shape[0]:
            sec = sec.copy()
            sec[:, 0] += t
            pieces.append(sec)
        out.starts.append(br.a)
        out.steps.append(step)
        t += step
        out.separations.append(distance(a, b))
        out.sections = np.concatenate(pieces) if pieces else out.sections
        if progress:
            progress(k, out)
    out.times.append(t)
    return out


def blend(a, b, w: float) -> np.ndarray:
    """(1 - w) a + w b: the point at w of the segment from a to b."""
    return (1.0 - w) * np.asarray(a, dtype=np.float64) + w * np.asarray(b, dtype=np.float64)


class Coexistence:
    """:func:`bisect` and :func:`track` bound to the model at one parameter set.

    Attractor A is a stable periodic orbit given by its section points (e.g. a shot orbit's
    :func:`drillsweep.periodic.orbit_points`); B is the stick-slip attractor. A start is run in
    pieces of ``piece`` [s] up to ``t_max`` [s]: label 0 (A) as soon as a piece's last lobe
    passage lies within ``d_a`` of A's points (scaled norm of :attr:`Problem.scales`: x / s_0,
    x_dot / (s_0 omega_a), theta / 1 rad, phi_dot / omega_t; A's basin is taken to hold that
    ball), label 1 (B) when ``b_pieces`` consecutive pieces starting at or after ``t_b`` [s]
    stick, or satisfy ``b_when`` (a piece rule, :class:`drillsweep.escape.Leave`) when given (B
    sticks in every piece; a transient on its way to A may stick once, and a single sticking
    piece would make the label depend on where the pieces' grid falls). Not x alone: at
    480 m starts on the segment from A to the zero start also spend 300-500 s bouncing at x > 3
    mm without sticking and then reach A (a transient; measured, benchmarks/RESULTS.md
    "Multiple shooting and the edge state");
    and not before t_b: a transient that sticks once on its way to A must not count as B, or the
    label would change along a trajectory and edge tracking (which needs labels kept along
    trajectories) would follow nothing. A start neither decides by t_max is labelled by its last
    piece (B if it sticks). Distances between states are that scaled norm with psi = n_b phi
    mod 2 pi added (in rad).

    Track with dt = ``piece``: then :meth:`advance` is the label's first piece, the same run
    bit for bit, and the label of the advanced state is computed on the tail of the very
    trajectory that labelled the start, so it is kept exactly. With any other dt the advanced
    state is a restart, off by the integration error, and at 480 m that does not stay small:
    starts near the edge linger 300-650 s on a bouncing chaotic transient (exponent about +0.5
    1/s) before they choose, and the restart's error of 1e-12 is amplified there to O(1), so the
    label of the restarted state is noise (measured: the advanced ends' labels changed with dt =
    0.5, 1, 2, 4, 8 s; benchmarks/RESULTS.md).
    """

    def __init__(self, params: Params, settings: Settings, orbit_points: np.ndarray,
                 d_a: float = 1e-3, piece: float = 50.0, t_b: float = 200.0, b_pieces: int = 3,
                 t_max: float = 2000.0, b_when=None):
        self.params, self.prob = params, Problem(params, settings)
        self.b_when = b_when        # a piece rule (escape.Leave) for B; None: the piece sticks
        self.settings = self.prob.settings.replace(classify=True, shoot=False, settle=False)
        self.orbit = np.asarray(orbit_points, dtype=np.float64)
        self.d_a, self.piece, self.t_b, self.t_max = d_a, piece, t_b, t_max
        self.b_pieces = b_pieces
        self.runs = 0
        self.sim_time = 0.0

    def run(self, z: np.ndarray, span: float):
        """One simulation of ``span`` [s] from z, observed over its whole length."""
        self.runs += 1
        self.sim_time += span
        return simulate(self.params, settings=self.settings.replace(t_end=span, transient=0.0),
                        initial_state=tuple(z[:4]), phi_mr0=float(z[4]))

    def distance_to_a(self, u: np.ndarray) -> float:
        """Scaled distance of a section point u to the nearest of A's points."""
        return float(np.min(np.linalg.norm((self.orbit - u[None, :]) / self.prob.scales, axis=1)))

    def label(self, z: np.ndarray) -> int:
        """0 when the start z reaches A, 1 when it reaches B (class docstring)."""
        t, sticking = 0.0, 0
        while t < self.t_max:
            r = self.run(z, self.piece)
            if not r.ok:
                raise InputError(f"a labelling run failed at t = {t:g} s: {r.status.message}")
            if r.sections.shape[0] and self.distance_to_a(r.sections[-1, 1:]) < self.d_a:
                return 0
            sticking = sticking + 1 if self.on_b(r) and t >= self.t_b else 0
            if sticking >= self.b_pieces:
                return 1
            t += self.piece
            z = _state(r)
        return int(sticking > 0)

    def on_b(self, piece) -> bool:
        """Whether a piece looks like B: it sticks, or satisfies ``b_when`` when one is given."""
        return bool(piece.stick_slip) if self.b_when is None else self.b_when.left(piece)

    def advance(self, z: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The state after dt [s] and the lobe passages on the way (t from 0)."""
        r = self.run(z, dt)
        if not r.ok:
            raise InputError(f"an edge run failed: {r.status.message}")
        return _state(r), np.asarray(r.sections, dtype=np.float64)

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Scaled distance of two states: (x, x_dot, theta, phi_dot) by the section's scales, and
        the lobe phase psi = n_b phi (mod 2 pi) in rad."""
        ua, ub = section_form(a), section_form(b)
        n_b = self.prob.coefficients.n_b
        dpsi = math.remainder(n_b * (a[2] - b[2]), 2.0 * math.pi)
        return float(math.hypot(np.linalg.norm((ua - ub) / self.prob.scales), dpsi))


def section_form(z: np.ndarray) -> np.ndarray:
    """(x, x_dot, theta = phi_mr - phi, phi_dot) of a state z."""
    return np.array([z[0], z[1], z[4] - z[2], z[3]])


def state_from_section(u) -> np.ndarray:
    """The state z at a lobe passage u = (x, x_dot, theta, phi_dot): phi = 0, phi_mr = theta."""
    u = np.asarray(u, dtype=np.float64)
    return np.array([u[0], u[1], 0.0, u[3], u[2]])


def _state(result) -> np.ndarray:
    y, phi_mr = handover(np.asarray(result.final_state, dtype=np.float64), result.phi_mr_end)
    return np.r_[y, phi_mr]


def return_distances(sections: np.ndarray, scales: np.ndarray, p_max: int) -> np.ndarray:
    """min over i of the scaled |s_{i+p} - s_i| of a passage sequence (float[n, 5] with t first),
    for p = 1 .. p_max (NaN where fewer than p + 1 passages): small at the period of a periodic
    edge state, never small on a chaotic one."""
    u = np.asarray(sections, dtype=np.float64)[:, 1:] / scales[None, :]
    out = np.full(p_max, math.nan)
    for p in range(1, p_max + 1):
        if u.shape[0] > p:
            out[p - 1] = float(np.min(np.linalg.norm(u[p:] - u[:-p], axis=1)))
    return out


# --- the ``edge`` command: one edge track per parameter value -----------------------------------

EDGE = "edge"
#: Lags of the return distances stored per point.
LAGS = 24
#: Closest returns shot for a saddle orbit, at each of the two lags shot (shooting_lags).
SHOOT_SEEDS = 2
#: A lag is shot when its closest return is within this factor of the closest at any lag ...
RETURN_FACTOR = 10.0
#: ... and within this scaled distance (the decided classes' shooting gate, decide.SHOOT_GATE:
#: further out Newton wanders; the saddles found at 520 and 700 m came from returns of 0.055
#: and 0.028).
RETURN_GATE = 0.1
#: A saddle's sides are labelled this far (scaled) along its leading eigenvector (saddle_sides;
#: at the 400, 520 and 580 m saddles the labels were the same at 1e-4, 1e-3 and 1e-2; at the
#: 700 m period-3 one the same at 1e-4 and 1e-3, both B at 1e-2).
SIDE_STEP = 1e-3
#: Passages from this time on [s] count as the edge trajectory (the first rounds approach it).
SKIP = 50.0


@dataclass(frozen=True)
class EdgeRun:
    """One parameter value's edge track (what each point of an edge file computes; picklable).

    Shoots A from ``seed`` (p = ``period`` lobe passages), tracks the edge from A's section
    point (as a state: :func:`state_from_section`) to the start the point is given (B's side),
    ``rounds`` rounds of ``dt`` seconds with the bracket's width ``width`` (:func:`track`, the
    labels of :class:`Coexistence` with pieces of dt), then reads the edge trajectory: its
    pieces re-run from the rounds' starts (their observables), its lobe passages from ``SKIP``
    seconds on (return distances per lag, distance to A), and multiple shooting
    (:func:`drillsweep.multishoot.multishoot`) from the closest returns at two lags
    (:func:`shooting_lags`) for a periodic edge state, with nodes at the contact band's
    crossings too where nodes at the passages do not converge (:func:`_band_shot`; at 400 m
    and rtol 1e-10 only those converge); a Newton that does not converge is that
    orbit to the return map's noise when its residual and the noise are within ORBIT_NOISE, the
    rule of the decided classes (:func:`drillsweep.decide.orbit_at_noise`; the noise is stored:
    at 400 m the period-3 edge state crosses the contact band, where P^3 deviates from its
    linearisation by 4e-6 to 9e-6 (scaled) at rtol 1e-8 for steps of 1e-7 to 1e-4, so Newton
    cannot reach the shooting tolerance 1e-6). Returns the record of
    :data:`~drillsweep.store.variables.EDGE_VARIABLES` beside the point record of the stitched
    pieces.
    """

    seed: tuple[float, float, float, float]
    period: int
    rounds: int
    dt: float
    width: float
    d_a: float
    t_b: float
    b_pieces: int
    t_label: float
    b_when: object = None             # escape.Leave or None (the piece sticks)
    sections: int = 2048              # lobe passages of the edge trajectory kept (the last)

    def __call__(self, params: Params, settings: Settings, state: np.ndarray, phi_mr0: float
                 ) -> dict[str, object]:
        from .periodic import orbit_points, shoot

        a_orbit = shoot(params, settings, self.seed, self.period)
        rec = _empty_record(self)
        rec.update(a_record(a_orbit))
        if not a_orbit.converged:        # (build_edge checked every value; kept for safety)
            return _finish(rec, self, params, settings, state, phi_mr0, None, None, "run-failed")
        co = Coexistence(params, settings, orbit_points(Problem(params, settings), a_orbit),
                         d_a=self.d_a, piece=self.dt, t_b=self.t_b, b_pieces=self.b_pieces,
                         t_max=self.t_label, b_when=self.b_when)
        b = np.r_[np.asarray(state, dtype=np.float64), float(phi_mr0)]
        try:
            label_b = co.label(b)
            if label_b == 0:
                return _finish(rec, self, params, settings, state, phi_mr0, co, None,
                               "no-bracket")
            tr = track(co.label, co.advance, co.distance,
                       state_from_section(a_orbit.section_point), b, self.rounds, self.dt,
                       tol=self.width, label_a=0, label_b=label_b)
        except InputError:
            return _finish(rec, self, params, settings, state, phi_mr0, co, None, "run-failed")
        stop = "label-noise" if tr.stop_reason else "rounds"
        return _finish(rec, self, params, settings, state, phi_mr0, co, tr, stop)

    def to_dict(self) -> dict[str, object]:
        return {"seed": list(self.seed), "period": self.period, "rounds": self.rounds,
                "dt": self.dt, "width": self.width, "d_a": self.d_a, "t_b": self.t_b,
                "b_pieces": self.b_pieces, "t_label": self.t_label,
                "b_when": None if self.b_when is None else self.b_when.to_dict(),
                "b_when_text": "" if self.b_when is None else self.b_when.text,
                "sections": self.sections}


def a_record(orbit) -> dict[str, object]:
    """Attractor A's orbit as the record keeps it."""
    return {"a_point": np.asarray(orbit.section_point, dtype=np.float64),
            "a_max_multiplier": orbit.max_multiplier if orbit.converged else math.nan,
            "a_period_s": orbit.period if orbit.converged else math.nan}


def _empty_record(run: EdgeRun) -> dict[str, object]:
    nan4, r = np.full(4, math.nan), run.rounds
    return {"edge_stop": -1, "rounds_run": 0, "labels": 0, "runs": 0, "sim_time": 0.0,
            "duration": 0.0, "width": np.full(r, math.nan), "separation": np.full(r, math.nan),
            "round_step": np.full(r, math.nan), "round_start": np.full((r, 5), math.nan),
            "passages": 0, "edge_sections": np.full((run.sections, 5), math.nan),
            "return_distance": np.full(LAGS, math.nan), "return_lag": 0,
            "distance_to_a_min": math.nan,
            "distance_to_a_max": math.nan, "sticking_pieces": 0, "bouncing_pieces": 0,
            "edge_contact_loss": math.nan, "separation_rate": math.nan,
            "saddle_found": 0, "saddle_crossings": 0, "saddle_point": nan4,
            "saddle_residual": math.nan, "saddle_noise": math.nan,
            "saddle_sides": np.full(2, -1, dtype=np.int8),
            "saddle_max_multiplier": math.nan, "saddle_period_s": math.nan,
            "saddle_bit_bounce": -1, "saddle_stick_slip": -1}


def _finish(rec: dict, run: EdgeRun, params: Params, settings: Settings, state, phi_mr0, co,
            tr, stop: str) -> dict[str, object]:
    """The record of a point: the rounds, the edge trajectory's pieces and passages, a saddle
    orbit shot from its closest returns; the point record of the pieces stitched (or of the
    labelling run from B's start, when there is no bracket)."""
    from .decide import stitch
    from .sweep import point_record

    rec["edge_stop"] = EDGE_STOPS.index(stop)
    if co is not None:
        rec["labels"] = tr.labels if tr else 1      # without a track: B's start alone
        rec["runs"], rec["sim_time"] = co.runs, co.sim_time
    pieces = []
    if tr is not None and tr.steps:
        n = len(tr.steps)
        rec["rounds_run"], rec["duration"] = n, float(sum(tr.steps))
        rec["width"][:len(tr.widths[:n])] = tr.widths[:n]
        rec["separation"][:n] = tr.separations
        rec["round_step"][:n] = tr.steps
        rec["round_start"][:n] = np.array(tr.starts)
        pieces = [co.run(z, dt) for z, dt in zip(tr.starts, tr.steps)]
        _read_pieces(rec, pieces, np.cumsum([0.0, *tr.steps])[:-1])
        _read_sections(rec, run, co, tr.sections, params, settings)
        rates = tr.exponents
        rec["separation_rate"] = float(np.median(rates)) if rates.size else math.nan
    if pieces:
        start = float(sum(tr.steps[:-1]))
        result = stitch(settings.replace(t_end=rec["duration"], transient=0.0),
                        pieces[0].initial_state, pieces[0].phi_mr0, pieces, pieces[-1], start,
                        None)
    else:                             # no round: the record of B's start over one piece
        from .simulate import simulate

        result = simulate(params, settings=settings.replace(t_end=run.dt, transient=0.0),
                          initial_state=tuple(state), phi_mr0=float(phi_mr0))
    out = point_record(result)
    out.update(rec)
    return out


def _read_pieces(rec: dict, pieces: list, starts: np.ndarray) -> None:
    """The edge trajectory's pieces from SKIP on: how many stick and bounce, the mean contact
    loss (time-weighted)."""
    keep = [p for p, t in zip(pieces, starts) if t >= SKIP and p.ok] or \
        [p for p in pieces if p.ok]
    if not keep:
        return
    rec["sticking_pieces"] = sum(bool(p.stick_slip) for p in keep)
    rec["bouncing_pieces"] = sum(bool(p.bit_bounce) for p in keep)
    span = np.array([p.settings.t_end for p in keep])
    rec["edge_contact_loss"] = float(np.sum(span * [p.contact_loss_fraction for p in keep])
                                     / np.sum(span))


def _read_sections(rec: dict, run: EdgeRun, co: Coexistence, sections: np.ndarray, params,
                   settings) -> None:
    """The edge trajectory's passages from SKIP on: kept (the last ``run.sections``), their
    return distances per lag and distance to A, and a periodic edge state shot from the closest
    returns at two lags within RETURN_GATE (the first unstable orbit that converges is kept: a
    stable one is A, or another attractor, not an edge state)."""
    from .decide import ORBIT_NOISE, orbit_at_noise
    from .multishoot import multishoot

    sec = sections[sections[:, 0] >= SKIP] if np.any(sections[:, 0] >= SKIP) else sections
    rec["passages"] = int(sec.shape[0])
    if not sec.shape[0]:
        return
    last = sec[-run.sections:]
    rec["edge_sections"][:last.shape[0]] = last
    scales = co.prob.scales
    rec["return_distance"] = return_distances(sec, scales, LAGS)
    to_a = [co.distance_to_a(u) for u in sec[:, 1:]]
    rec["distance_to_a_min"], rec["distance_to_a_max"] = float(min(to_a)), float(max(to_a))
    u = sec[:, 1:] / scales[None, :]
    lags = shooting_lags(rec["return_distance"])
    rec["return_lag"] = lags[0] if lags else 0
    for p in [q for q in lags if rec["return_distance"][q - 1] <= RETURN_GATE]:
        gaps = np.linalg.norm(u[p:] - u[:-p], axis=1)
        for i in np.argsort(gaps, kind="stable")[:SHOOT_SEEDS]:
            orbit, noise = multishoot(params, settings, sec[i:i + p, 1:]), 0.0
            if not orbit.converged:      # nodes at the contact band too, from where it stalled
                orbit = _band_shot(co.prob, orbit)
            if not orbit.converged:      # stalled at the map's noise (across the contact band)
                orbit, noise = orbit_at_noise(co.prob, orbit, ORBIT_NOISE)
            if orbit.converged and not orbit.stable:   # a stable one is A or another attractor
                rec.update({"saddle_found": 1, "saddle_crossings": orbit.crossings,
                            "saddle_residual": orbit.residual, "saddle_noise": noise,
                            "saddle_point": np.asarray(orbit.section_point, dtype=np.float64),
                            "saddle_max_multiplier": orbit.max_multiplier,
                            "saddle_period_s": orbit.period,
                            "saddle_bit_bounce": int(orbit.bit_bounce),
                            "saddle_stick_slip": int(orbit.stick_slip),
                            "saddle_sides": saddle_sides(co, orbit)})
                return


def _band_shot(prob: Problem, failed):
    """Multiple shooting with nodes at the lobe passages and at the contact band's crossings
    (:func:`drillsweep.multishoot.band_nodes`) from where a passage-node Newton stopped; the
    failure unchanged when that does not converge either (or its seed's segments fail)."""
    from .multishoot import band_nodes, multishoot

    try:
        nodes, layout = band_nodes(prob, failed.section_point, failed.crossings)
    except InputError:
        return failed
    orbit = multishoot(prob.params, prob.settings, nodes, layout=layout)
    return orbit if orbit.converged else failed


def saddle_sides(co: Coexistence, orbit, step: float = SIDE_STEP) -> np.ndarray:
    """The labels (0 A, 1 B) of the starts ``step`` (scaled) either side of a saddle orbit's
    section point along its leading eigenvector (of DP^p there; the real part where the leading
    multiplier is complex): [A, B] in either order when its unstable manifold leads to both --
    the orbit separates the two basins, an edge state -- and one label twice when it lies inside
    one basin's boundary set (e.g. on the chaotic edge, both sides reaching A)."""
    u, p = np.asarray(orbit.section_point, dtype=np.float64), orbit.crossings
    rm = co.prob.evaluate(u, p)
    if not rm.ok:
        return np.full(2, -1, dtype=np.int8)
    w, vecs = np.linalg.eig(rm.jacobian)
    v = np.real(vecs[:, int(np.argmax(np.abs(w)))])
    v = v / np.linalg.norm(v / co.prob.scales)
    return np.array([co.label(state_from_section(u + sign * step * v)) for sign in (1.0, -1.0)],
                    dtype=np.int8)


def shooting_lags(d: np.ndarray, count: int = 2) -> list[int]:
    """The lags p (1-based) to shoot a periodic edge state at: the ``count`` smallest whose
    return distance d[p - 1] is within RETURN_FACTOR of the smallest (a period-3 state returns
    as closely at 6, 9, ...; its own period is the first of them)."""
    finite = np.isfinite(d)
    if not finite.any():
        return []
    best = float(np.min(d[finite]))
    return [int(i) + 1 for i in np.flatnonzero(finite & (d <= RETURN_FACTOR * best))[:count]]


@dataclass(frozen=True)
class EdgeSpec(OneGroup):
    """An edge file: one :class:`EdgeRun` at every value of one parameter axis (a
    :class:`drillsweep.grid.Axis`), from the start ``initial_state`` (B's side, table angle 0).
    ``settings`` are the runs' integration settings (transient 0, classify on)."""

    scenario: str
    base: Params
    settings: Settings
    axis: object
    initial_state: tuple[float, float, float, float]
    run: EdgeRun
    version: str = ""

    kind = EDGE

    @property
    def n_points(self) -> int:
        return len(self.axis.values)

    def point_params(self, name: str, k: int) -> Params:
        return self.base.replace(**{self.axis.target: self.axis.values[k]})

    def start_state(self, name: str, k: int) -> tuple[np.ndarray, float]:
        return np.array(self.initial_state, dtype=np.float64), 0.0

    def where(self, k: int) -> str:
        return f"{self.axis.name}={self.axis.values[k]:g}"

    def to_dict(self) -> dict[str, object]:
        return {"kind": EDGE, "scenario": self.scenario, "params": self.base.to_dict(),
                "settings": self.settings.to_dict(), "axis": self.axis.to_dict(),
                "initial_state": list(self.initial_state), **self.run.to_dict(),
                "drillsweep_version": self.version}


def build_edge(base: Params, settings: Settings, axis, *, seed, period: int = 1,
               initial_state=(0.0,) * 4, rounds: int = 40, dt: float = 10.0,
               width: float = 1e-5, d_a: float = 1e-3, t_b: float = 200.0, b_pieces: int = 3,
               t_label: float = 2000.0, b_when=None, scenario: str = "") -> EdgeSpec:
    """Validate and resolve an edge file's spec (one-line InputErrors): the numbers, and A's
    orbit, shot from ``seed`` at every value of the axis (a seed that converges nowhere near
    is refused here, before any file is made)."""
    from ._version import __version__
    from .periodic import shoot
    from .simulate import check_state

    for name, v in (("--rounds", rounds), ("--period", period), ("--b-pieces", b_pieces)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise InputError(f"{name} must be an integer of at least 1, got {v!r}")
    for name, v in (("--dt", dt), ("--width", width), ("--d-a", d_a)):
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be positive, got {v:g}")
    if not (math.isfinite(t_b) and t_b >= 0):
        raise InputError(f"--t-b must be a time of at least 0 s, got {t_b:g}")
    if not (math.isfinite(t_label) and t_label >= t_b + b_pieces * dt):
        raise InputError(f"--t-label {t_label:g} s must leave room for {b_pieces} pieces of "
                         f"{dt:g} s after --t-b {t_b:g} s")
    if axis.is_state or axis.target == "sample":
        raise InputError(f"--axis {axis.name}: the edge is tracked along a parameter")
    seed = np.asarray(seed, dtype=np.float64)
    if seed.shape != (4,) or not np.all(np.isfinite(seed)) or not seed[3] > 0:
        raise InputError(f"--orbit takes A's section point x,x_dot,theta,phi_dot (four finite "
                         f"numbers, phi_dot > 0), got {','.join(f'{v:g}' for v in seed.ravel())}")
    initial_state = check_state(initial_state, "--ic")
    run_settings = settings.resolved(base).replace(t_end=float(dt), transient=0.0,
                                                   classify=True, shoot=False, settle=False)
    for value in axis.values:
        orbit = shoot(base.replace(**{axis.target: value}), run_settings, seed, int(period))
        if not orbit.converged or not orbit.stable:
            why = orbit.reason if not orbit.converged else \
                f"it is unstable (|mu|max {orbit.max_multiplier:.4g})"
            raise InputError(f"--orbit: no stable period-{period} orbit A from the seed at "
                             f"{axis.name}={value:g}: {why}")
    run = EdgeRun(tuple(float(v) for v in seed), int(period), int(rounds), float(dt),
                  float(width), float(d_a), float(t_b), int(b_pieces), float(t_label), b_when)
    return EdgeSpec(scenario, base, run_settings, axis, tuple(initial_state), run, __version__)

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
    stick (B sticks in every piece; a transient on its way to A may stick once, and a single
    sticking piece would make the label depend on where the pieces' grid falls). Not x alone: at
    480 m starts on the segment from A to the zero start also spend 300-500 s bouncing at x > 3
    mm without sticking and then reach A (a transient; measured, benchmarks/RESULTS.md "Multiple shooting and the edge state");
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
                 t_max: float = 2000.0):
        self.params, self.prob = params, Problem(params, settings)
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
            sticking = sticking + 1 if r.stick_slip and t >= self.t_b else 0
            if sticking >= self.b_pieces:
                return 1
            t += self.piece
            z = _state(r)
        return int(sticking > 0)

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

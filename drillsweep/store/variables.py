"""What each results file holds: the per-point variables of sweep and grid groups, of catalogues
and of branches, their flag meanings, and the layout of one group (:class:`Coord`,
:class:`GroupLayout`). Data only; the writers (:mod:`.write`), readers (:mod:`.read`) and
:func:`~drillsweep.store.merge_shards` all take their lists from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


# --- sweep and grid groups ------------------------------------------------------------------------

STATE_NAMES = ("x", "x_dot", "phi", "phi_dot")
#: (name, dtype, extra dimension or None, fill value, units, long_name) of every per-point variable.
SWEEP_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("x_max", "f8", None, np.nan, "m", "highest axial displacement in the analysis window"),
    ("x_min", "f8", None, np.nan, "m", "lowest axial displacement in the analysis window"),
    ("x_dot_max", "f8", None, np.nan, "m/s", "highest axial velocity in the window"),
    ("x_dot_min", "f8", None, np.nan, "m/s", "lowest axial velocity in the window"),
    ("phidot_max", "f8", None, np.nan, "rad/s", "highest bit angular velocity in the window"),
    ("phidot_min", "f8", None, np.nan, "rad/s", "lowest bit angular velocity in the window"),
    ("twist_mean", "f8", None, np.nan, "rad", "time-mean twist phi_mr - phi in the window"),
    ("twist_amplitude", "f8", None, np.nan, "rad", "half the range of phi_mr - phi in the window"),
    ("stick_fraction", "f8", None, np.nan, "1", "fraction of the window with |phi_dot| below the stick threshold (on the dense output)"),
    ("contact_loss_fraction", "f8", None, np.nan, "1", "fraction of the window without contact (g < -eta, on the dense output)"),
    ("stick_slip", "i1", None, -1, "1", "stick-slip flag (1 yes, 0 no, -1 not computed)"),
    ("bit_bounce", "i1", None, -1, "1", "bit-bounce flag (1 yes, 0 no, -1 not computed)"),
    ("x_peak_max", "f8", None, np.nan, "m", "highest local maximum of x in the window"),
    ("phidot_peak_max", "f8", None, np.nan, "rad/s", "highest local maximum of phi_dot in the window"),
    ("n_peaks_x", "i8", None, -1, "1", "number of local maxima of x in the window"),
    ("n_peaks_phidot", "i8", None, -1, "1", "number of local maxima of phi_dot in the window"),
    ("gap_min", "f8", None, np.nan, "m", "lowest gap g = x - s_0 sin(n_b phi) in the window"),
    ("gap_max", "f8", None, np.nan, "m", "highest gap g = x - s_0 sin(n_b phi) in the window"),
    ("n_stick_episodes", "i8", None, -1, "1", "stick episodes (|phi_dot| below the stick threshold) in the window"),
    ("n_contact_losses", "i8", None, -1, "1", "contact-loss episodes (g < -eta) in the window"),
    ("x_peaks", "f8", "peak", np.nan, "m", "last local maxima of x in the window (NaN-padded)"),
    ("phidot_peaks", "f8", "peak", np.nan, "rad/s", "last local maxima of phi_dot in the window (NaN-padded)"),
    ("status", "i1", None, -1, "1", "integration status (0 ok, >0 failed, -1 not computed)"),
    ("steps", "i8", None, -1, "1", "accepted steps"),
    ("rejected_steps", "i8", None, -1, "1", "rejected step attempts"),
    ("wall_time", "f8", None, np.nan, "s", "wall-clock time of the point"),
    ("initial_state", "f8", "state", np.nan, "m, m/s, rad, rad/s", "initial state (x, x_dot, phi, phi_dot)"),
    ("phi_mr0", "f8", None, np.nan, "rad", "rotary-table angle at the start of the point"),
    ("final_state", "f8", "state", np.nan, "m, m/s, rad, rad/s", "final state (x, x_dot, phi, phi_dot), handed to a followed next point"),
    ("phi_mr_end", "f8", None, np.nan, "rad", "rotary-table angle at the end of the point"),
    ("window_start", "f8", None, np.nan, "s", "start of the analysis window (transient, or where the point settled)"),
    ("t_reached", "f8", None, np.nan, "s", "end of the point's run (t_end, or earlier when it settled)"),
    ("settled_early", "i1", None, -1, "1", "stopped early on a repeat of the lobe passages (settle; 1 yes, 0 no)"),
)
#: Per-point variables of a sweep made with ``classify`` (drillsweep.classify), after the others.
CLASS_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("attractor_class", "i1", None, -1, "1", "class of the motion over the window (flag_meanings)"),
    ("period", "i2", None, -1, "1", "period in lobe passages of a periodic point (0 none, -1 not computed)"),
    ("lyapunov", "f8", None, np.nan, "1/s", "largest Lyapunov exponent over the window (tangent-linear)"),
    ("lyapunov_stderr", "f8", None, np.nan, "1/s", "standard error of the exponent (window blocks)"),
    ("settled", "i1", None, -1, "1", "same class and flags in both halves of the window (1 yes, 0 no)"),
    ("n_sections", "i8", None, -1, "1", "lobe passages (psi = 0, phi_dot > 0) in the window"),
    ("section_points", "f8", "section", np.nan, "s, m, m/s, rad, rad/s", "last lobe passages (t, x, x_dot, theta, phi_dot), NaN-padded"),
)
#: Section points kept per point in a sweep file (the last ones of the window).
SECTION_KEEP = 32
SECTION_COLUMNS = ("t", "x", "x_dot", "theta", "phi_dot")


def class_meanings() -> str:
    """The flag_meanings of ``attractor_class``: -1 not computed, then drillsweep.classify's."""
    from ..classify import CLASSES

    return " ".join(("not_computed", *CLASSES))


#: Per-point variables of a WOB x speed map (drillsweep.grid), after the others.
MAP_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("severity", "f8", None, np.nan, "1", "stick-slip severity (phidot_max - phidot_min) / (2 omega_mr)"),
    ("x_range", "f8", None, np.nan, "m", "range x_max - x_min of the axial displacement in the window"),
    ("regime", "i1", None, -1, "1", "regime: 0 normal, 1 stick-slip, 2 bit-bounce, 3 both (flag_meanings)"),
)
REGIME_MEANINGS = "not_computed normal stick_slip bit_bounce both"
#: Per-point variables of a sweep made with ``shoot`` (drillsweep.periodic), after the others:
#: the exact periodic orbit converged from the window's lobe passages, beside the window's values.
SHOOT_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("periodic", "i1", None, -1, "1", "outcome of shooting (flag_meanings; exact: a periodic orbit)"),
    ("orbit_crossings", "i2", None, -1, "1", "lobe passages in one period of the exact orbit (0 none)"),
    ("orbit_period", "f8", None, np.nan, "s", "period of the exact orbit"),
    ("orbit_section_point", "f8", "state", np.nan, "m, m/s, rad, rad/s", "the exact orbit at psi = 0 (x, x_dot, theta, phi_dot)"),
    ("orbit_multipliers_abs", "f8", "multiplier", np.nan, "1", "moduli of the Floquet multipliers (eigenvalues of the return map's Jacobian)"),
    ("orbit_stable", "i1", None, -1, "1", "all multipliers inside the unit circle (1 yes, 0 no, -1 no orbit)"),
    ("orbit_residual", "f8", None, np.nan, "1", "scaled residual |P^p(u) - u| of the last Newton iterate"),
    ("orbit_x_max", "f8", None, np.nan, "m", "highest x over one period of the exact orbit"),
    ("orbit_x_min", "f8", None, np.nan, "m", "lowest x over one period of the exact orbit"),
    ("orbit_phidot_max", "f8", None, np.nan, "rad/s", "highest phi_dot over one period of the exact orbit"),
    ("orbit_phidot_min", "f8", None, np.nan, "rad/s", "lowest phi_dot over one period of the exact orbit"),
    ("orbit_twist_mean", "f8", None, np.nan, "rad", "time-mean twist over one period of the exact orbit"),
    ("orbit_twist_amplitude", "f8", None, np.nan, "rad", "half the range of the twist over one period"),
    ("orbit_stick_slip", "i1", None, -1, "1", "stick-slip within one period of the exact orbit (1, 0, -1 no orbit)"),
    ("orbit_bit_bounce", "i1", None, -1, "1", "bit-bounce within one period of the exact orbit (1, 0, -1 no orbit)"),
)


#: Per-point variables of a sweep made with ``horizon = "decide"`` (drillsweep.decide).
DECIDE_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("decision", "i1", None, -1, "1", "why the class is what it is (flag_meanings; orbit, repeat, stuck, steady stopped the run early)"),
    ("decided_at", "f8", None, np.nan, "s", "end of the piece that decided the class (NaN: undecided at the maximum span)"),
    ("t_simulated", "f8", None, np.nan, "s", "time integrated for the point in all (pieces and the decided window)"),
    ("orbit_distance", "f8", None, np.nan, "1", "scaled distance of the last lobe passage from the orbit when decided on one"),
    ("orbit_eta", "f8", None, np.nan, "s", "predicted time from decided_at until that distance is 1e-6 (leading multiplier)"),
)


#: Per-point variables of a basins or fractions grid mapped by drillsweep.mapper.
MAPPER_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("mapped", "i2", None, -1, "1", "the atlas attractor the start settled on (>= 0), or -2 a new one, -3 stuck, -4 none by the maximum span, -5 failed (-1 not computed)"),
    ("mapped_at", "f8", None, np.nan, "s", "time of the passage that labelled the start"),
    ("t_simulated", "f8", None, np.nan, "s", "time integrated for the start in all"),
)


#: Per-member variables of an escape ensemble (drillsweep.escape), after the others.
ESCAPE_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("escaped", "i1", None, -1, "1", "the member left the state (1), or was censored (0)"),
    ("escape_time", "f8", None, np.nan, "s", "end of the leaving piece, or the censoring time "
                                            "(t_max, or where a failed piece began)"),
    ("pieces", "i8", None, -1, "1", "pieces run"),
)


#: Per-point variables of an edge file (drillsweep.edge, one edge track per parameter value),
#: after the others; their extra dimensions are the layout's (:func:`edge_dims`).
EDGE_VARIABLES: tuple[tuple[str, str, str | None, object, str, str], ...] = (
    ("edge_stop", "i1", None, -1, "1", "how the tracking ended (flag_meanings)"),
    ("a_point", "f8", "orbit_point", np.nan, "m, m/s, rad, rad/s", "section point of attractor A's orbit (x, x_dot, theta, phi_dot)"),
    ("a_max_multiplier", "f8", None, np.nan, "1", "largest Floquet multiplier modulus of A"),
    ("a_period_s", "f8", None, np.nan, "s", "period of A"),
    ("rounds_run", "i8", None, -1, "1", "rounds of bisection and advance run"),
    ("labels", "i8", None, -1, "1", "starts labelled (A or B)"),
    ("runs", "i8", None, -1, "1", "simulations of the labelling and tracking"),
    ("sim_time", "f8", None, np.nan, "s", "time simulated by the labelling and tracking"),
    ("duration", "f8", None, np.nan, "s", "time the edge trajectory was tracked"),
    ("width", "f8", "round", np.nan, "1", "bracket width after each round's bisection (scaled distance)"),
    ("separation", "f8", "round", np.nan, "1", "distance of the bracketing pair at the end of each round (scaled)"),
    ("round_step", "f8", "round", np.nan, "s", "each round's advance"),
    ("round_start", "f8", "round_state", np.nan, "m, m/s, rad, rad/s, rad", "edge trajectory's state at each round's start (x, x_dot, phi, phi_dot, phi_mr); advancing it by round_step gives the round's piece"),
    ("passages", "i8", None, -1, "1", "lobe passages of the edge trajectory from 50 s on"),
    ("edge_sections", "f8", "edge_passage", np.nan, "s, m, m/s, rad, rad/s", "the last of those lobe passages (t, x, x_dot, theta, phi_dot; NaN-padded)"),
    ("return_distance", "f8", "lag", np.nan, "1", "smallest scaled |s(i+p) - s(i)| over the passages, per lag p"),
    ("return_lag", "i2", None, -1, "1", "the first lag whose closest return is within 10x the smallest at any lag (a periodic edge state's period; 0 none)"),
    ("distance_to_a_min", "f8", None, np.nan, "1", "smallest scaled distance of a passage to A's points"),
    ("distance_to_a_max", "f8", None, np.nan, "1", "largest scaled distance of a passage to A's points"),
    ("sticking_pieces", "i8", None, -1, "1", "pieces of the edge trajectory (from 50 s) that stick"),
    ("bouncing_pieces", "i8", None, -1, "1", "pieces of the edge trajectory (from 50 s) that bounce"),
    ("edge_contact_loss", "f8", None, np.nan, "1", "time fraction of the edge trajectory (from 50 s) without contact"),
    ("separation_rate", "f8", None, np.nan, "1/s", "median over the rounds of ln(separation / width) / round_step: the edge's unstable exponent"),
    ("saddle_found", "i1", None, -1, "1", "a periodic orbit was shot from the closest returns (1) or not (0)"),
    ("saddle_crossings", "i2", None, -1, "1", "its period in lobe passages (0 none)"),
    ("saddle_point", "f8", "orbit_point", np.nan, "m, m/s, rad, rad/s", "its section point (x, x_dot, theta, phi_dot)"),
    ("saddle_residual", "f8", None, np.nan, "1", "its scaled residual |P^p(u) - u| (multiple shooting's over the nodes)"),
    ("saddle_noise", "f8", None, np.nan, "1", "the return map's noise there when Newton did not reach the shooting tolerance and the orbit is taken to that noise (decide.ORBIT_NOISE; 0: converged to the tolerance)"),
    ("saddle_max_multiplier", "f8", None, np.nan, "1", "its largest Floquet multiplier modulus (> 1: a saddle)"),
    ("saddle_period_s", "f8", None, np.nan, "s", "its period"),
    ("saddle_bit_bounce", "i1", None, -1, "1", "it loses contact (1) or not (0)"),
    ("saddle_stick_slip", "i1", None, -1, "1", "it sticks (1) or not (0)"),
    ("saddle_sides", "i1", "side", -1, "1", "where the starts 1e-3 (scaled) either side of it along its leading eigenvector go (0 A, 1 B): A and B, an edge state separating the basins"),
)


def edge_dims(rounds: int, sections: int, lags: int) -> tuple:
    """The extra dimensions of :data:`EDGE_VARIABLES`: name -> the scales of its axes."""
    rnd = Coord("round", np.arange(rounds, dtype=np.int64), "1", "round of edge tracking")
    state = Coord("edge_state", np.array(("x", "x_dot", "phi", "phi_dot", "phi_mr"),
                                         dtype=object), "", "state component")
    passage = Coord("edge_passage", np.arange(sections, dtype=np.int64), "1",
                    "index of a stored lobe passage of the edge trajectory (oldest first)")
    column = Coord("edge_column", np.array(SECTION_COLUMNS, dtype=object), "",
                   "section point component")
    point = Coord("orbit_component", np.array(SECTION_COLUMNS[1:], dtype=object), "",
                  "section point component")
    lag = Coord("lag", np.arange(1, lags + 1, dtype=np.int64), "1", "return lag p [passages]")
    side = Coord("side", np.array(("plus", "minus"), dtype=object), "",
                 "side of the saddle along its leading eigenvector")
    return (("round", (rnd,)), ("round_state", (rnd, state)), ("edge_passage", (passage, column)),
            ("lag", (lag,)), ("orbit_point", (point,)), ("side", (side,)))


def decision_meanings() -> str:
    from ..decide import REASONS

    return " ".join(("not_computed", *(r.replace("-", "_") for r in REASONS)))


#: How an edge point's tracking ended (``edge_stop`` = the index; -1 not computed): it ran every
#: round; a round's advanced ends both reached one attractor even with dt halved (label noise);
#: the start on B's side reaches A (no bracket); a labelling run failed.
EDGE_STOPS = ("rounds", "label-noise", "no-bracket", "run-failed")


def edge_meanings() -> str:
    return " ".join(("not_computed", *(r.replace("-", "_") for r in EDGE_STOPS)))


def shoot_meanings() -> str:
    from ..periodic import OUTCOMES

    return " ".join(("not_computed", *OUTCOMES))


def variables_of(group) -> tuple[tuple[str, str, str | None, object, str, str], ...]:
    """The per-point variables a sweep group holds and every point writes (the classified and
    map ones only if it has them)."""
    return (SWEEP_VARIABLES + (CLASS_VARIABLES if "attractor_class" in group else ())
            + (MAP_VARIABLES if "severity" in group else ())
            + (SHOOT_VARIABLES if "periodic" in group else ())
            + (DECIDE_VARIABLES if "decision" in group else ())
            + (ESCAPE_VARIABLES if "escaped" in group else ())
            + (EDGE_VARIABLES if "edge_stop" in group else ())
            + (MAPPER_VARIABLES if "mapped" in group else ()))


#: Variables that differ between identical runs (timings): excluded from bitwise comparisons.
NONDETERMINISTIC = ("wall_time",)
STATUS_MEANINGS = "not_computed ok max_steps step_too_small nonfinite"


@dataclass(frozen=True)
class Coord:
    """A dimension of a group (a dimension scale), or an auxiliary coordinate along one."""

    name: str
    values: np.ndarray
    units: str
    long_name: str
    dim: int = 0                   # for an auxiliary coordinate: the dimension it runs along


@dataclass(frozen=True)
class GroupLayout:
    """What one group of a sweep file holds: its point dimensions (1 for a line, 2 for a map),
    auxiliary coordinates (rpm beside omega_mr), attributes and extra per-point variables."""

    name: str
    dims: tuple[Coord, ...]
    attrs: dict
    aux: tuple[Coord, ...] = ()
    variables: tuple = ()
    extra_dims: tuple = ()         # (name, (Coord, ...)) the variables' own extra dimensions

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(d.values) for d in self.dims)


# --- attractor catalogues of basins and fractions grids ------------------------------------------

#: (name, dtype, fill, units, long_name) of each catalogue entry (drillsweep.catalogue).
CATALOGUE_VARIABLES = (
    ("attractor_class", "i1", -1, "1", "class of the representative's motion (flag_meanings)"),
    ("stick_slip", "i1", -1, "1", "stick-slip on the attractor (1 yes, 0 no, -1 no entry)"),
    ("bit_bounce", "i1", -1, "1", "bit-bounce on the attractor (1 yes, 0 no, -1 no entry)"),
    ("period", "i2", -1, "1", "period in lobe passages of the representative (0 none)"),
    ("x_max", "f8", np.nan, "m", "highest x of the representative's window"),
    ("x_min", "f8", np.nan, "m", "lowest x of the representative's window"),
    ("phidot_max", "f8", np.nan, "rad/s", "highest phi_dot of the representative's window"),
    ("phidot_min", "f8", np.nan, "rad/s", "lowest phi_dot of the representative's window"),
    ("representative", "i8", -1, "1", "flat index (C order) of the grid point that defines the entry"),
    ("points", "i8", -1, "1", "grid points that reached the attractor"),
)

#: Prefix of the ``catalogue`` attributes of a basins file that hold its basin entropy: one per
#: field of drillsweep.basin_entropy.BasinEntropy (``basin_entropy_S_b`` [nat], ``..._S_bb``,
#: ``..._box`` [cells], ``..._verdict``, ``..._reason``, ...). Absent in files catalogued before
#: drillsweep stored them, and in fractions files.
ENTROPY_PREFIX = "basin_entropy_"


# --- continued branches (``continue``) ------------------------------------------------------------

BRANCH_VARIABLES = {   # name: (units, long_name); the parameter's own unit is filled in
    "section_point": ("SI: m, m/s, rad, rad/s",
                      "section point (x, x_dot, theta, phi_dot) at the lobe passage psi = 0"),
    "period": ("s", "period of the orbit (its crossings lobe passages)"),
    "multipliers_real": ("1", "Floquet multipliers, real part"),
    "multipliers_imag": ("1", "Floquet multipliers, imaginary part"),
    "multipliers_abs": ("1", "Floquet multipliers, modulus"),
    "stable": ("1", "1 if all multipliers lie inside the unit circle"),
    "residual": ("1", "scaled residual |P^p(u) - u| of the converged point"),
    "x_max": ("m", "max x over one period"), "x_min": ("m", "min x over one period"),
    "phidot_max": ("rad/s", "max phi_dot over one period"),
    "phidot_min": ("rad/s", "min phi_dot over one period"),
    "gap_min": ("m", "min gap g = x - s_0 sin(n_b phi) over one period"),
    "stick_slip": ("1", "1 if |phi_dot| falls below the stick threshold within the period"),
    "bit_bounce": ("1", "1 if g < -eta within the period"),
    "special": ("1", ("special point: F fold, PD period doubling, NS Neimark-Sacker, G grazing "
                      "of the contact band, SO stick onset; the point itself where located is 1, "
                      "else between this point and the previous; empty none")),
    "located": ("1", "1 if this point is the special point, located on the arc to tolerance"),
    "stability_jump": ("1", ("1 at a located grazing or stick onset across which the stability "
                             "changes with no multiplier through the unit circle: a "
                             "discontinuous bifurcation")),
    "tangent_dlambda": ("1", "parameter component of the unit tangent (scaled)"),
}


# --- boundary curves (``boundary``) -------------------------------------------------------------

BOUNDARY_VARIABLES = {   # name: (units, long_name); the parameters' own units are filled in
    **{k: BRANCH_VARIABLES[k] for k in ("section_point", "period")},
    "tau": ("1", "the special point's test function at the point (zero on the curve)"),
    **{k: BRANCH_VARIABLES[k] for k in ("multipliers_real", "multipliers_imag", "multipliers_abs",
                                        "stick_slip", "bit_bounce")},
}

"""Grids of points: WOB x rotary-speed maps, basins of attraction, attractor fractions.

A :class:`GridSpec` is a two-dimensional grid of simulations, one group of a results file:

* ``map``: two parameter axes (``wob``, ``rpm``, ``omega``, ``l_dp`` or any parameter field);
  every point restarts from one initial state, or ``follow`` carries the state along one axis
  (one followed chain per index of the other axis, ascending), as followed sweeps do;
* ``basins``: two initial-state axes (``x``, ``x_dot``, ``phi``, ``phi_dot``) at one parameter
  point, the other components from the initial state;
* ``fractions``: one parameter axis times ``samples`` random initial states. The states are drawn
  once (``numpy.random.default_rng(seed)``, uniform in :data:`FRACTION_BOX`) and the same draws
  are used at every parameter value, so the fractions along the axis differ by the dynamics, not
  by the sample. The draws are part of the spec (and its hash), so a resumed or sharded run uses
  exactly the same states whatever numpy version draws them.

Points are numbered in C order (the second axis fastest). A grid spec answers what
:func:`drillsweep.sweep.run_sweep` asks of every spec (``group_names``, ``independent_points``,
``chains``, ``point_params``, ``start_state``), so maps run, resume, shard and merge exactly like
the sweeps of Figs 9-15. All values are SI; ``wob`` takes lbf (or a unit suffix) and ``rpm`` RPM
at the edge, converted once here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .mapper import MapperSettings, MapRun, check_mapper
from .transients import EscapeSettings, check_escape
from .params import Params, numeric_field_names
from .simulate import Settings, check_state
from .units import RAD_S_PER_RPM, lbf, parse_force, parse_number

MAP = "map"
BASINS = "basins"
FRACTIONS = "fractions"
STATE_COMPONENTS = ("x", "x_dot", "phi", "phi_dot")
STATE_UNITS = {"x": "m", "x_dot": "m/s", "phi": "rad", "phi_dot": "rad/s"}
#: The largest |value| of an initial-state component a grid axis may take: a start far outside
#: the motions the model describes (x of mm, x_dot of cm/s, a few turns, phi_dot of a few
#: omega_mr) is a typing mistake, not a question.
STATE_BOUNDS = {"x": 0.1, "x_dot": 1.0, "phi": 2.0 * math.pi * 10.0, "phi_dot": 100.0}
#: The box ``fractions`` draws its initial states from: x [m], x_dot [m/s], phi [rad] and
#: phi_dot in units of the point's omega_mr (so the box follows an --rpm axis).
FRACTION_BOX = {"x": (-0.01, 0.01), "x_dot": (-0.01, 0.01), "phi": (0.0, 2.0 * math.pi),
                "phi_dot": (0.0, 2.0)}

#: Parameter axis names beyond the Params fields: name -> (field, unit typed, SI unit, long name).
_PARAM_ALIASES = {
    "wob": ("F_b", "lbf", "N", "weight on bit"),
    "rpm": ("omega_mr", "rpm", "rad/s", "rotary-table speed"),
    "omega": ("omega_mr", "rad/s", "rad/s", "rotary-table speed"),
    "ldp": ("l_dp", "m", "m", "drill-pipe length"),
}
_LONG_NAMES = {"F_b": "weight on bit", "omega_mr": "rotary-table speed",
               "l_dp": "drill-pipe length", "l_BHA": "bottom-hole-assembly length"}
_SI_UNITS = {"F_b": "N", "omega_mr": "rad/s", "l_dp": "m", "l_BHA": "m"}


@dataclass(frozen=True)
class Axis:
    """One axis of a grid: what it changes (a Params field, a state component, or ``sample``),
    its values in SI, and (for wob and rpm) the values in the unit they were typed in."""

    name: str                      # as typed: wob, rpm, l_dp, x_dot, sample, ...
    target: str                    # Params field, state component, or "sample"
    values: tuple[float, ...]      # SI
    unit: str                      # SI unit of values
    long_name: str
    shown_name: str = ""           # auxiliary coordinate in the typed unit (wob_lbf, rpm)
    shown_unit: str = ""

    @property
    def shown(self) -> np.ndarray:
        v = np.asarray(self.values)
        return np.array([lbf(x) for x in v]) if self.shown_unit == "lbf" else v / RAD_S_PER_RPM

    @property
    def is_state(self) -> bool:
        return self.target in STATE_COMPONENTS

    def to_dict(self) -> dict[str, object]:
        return {"name": self.name, "target": self.target, "values": list(self.values),
                "unit": self.unit}


_UNIT = re.compile(r"[A-Za-z]+$")


def _range_values(text: str, what: str, factor_of) -> np.ndarray:
    """``START:STOP:STEP`` (or one value) in SI. The grid is laid in the unit typed and each
    value converted once (``5000 + 2500 k`` lbf times N/lbf, as ``--wob`` converts a single
    value), so a grid point is the same float a single run at that value uses. A unit after the
    last number (``wob=20:130:10kN``) is the unit of all three; ``factor_of(unit)`` gives the
    factor to SI ('' for the axis's default unit)."""
    from .sweep import range_values

    parts = [p.strip() for p in text.split(":")]
    unit = _UNIT.search(parts[-1])
    unit_text = unit.group() if unit else ""
    nums = []
    for p in parts:                    # the numbers first, each named if it is not one
        number = p[:len(p) - len(unit_text)] if unit_text and p.endswith(unit_text) else p
        try:
            float(number)
        except ValueError:
            if not number.strip():
                raise InputError(f"malformed {what} range {text!r}: expected START:STOP:STEP"
                                 ) from None
            raise InputError(f"{what}={text}: {p!r} is not a number") from None
        nums.append(parse_number(number, f"{what}={text}: a number"))
    try:
        factor = factor_of(unit_text)
    except InputError as exc:
        raise InputError(f"{what}={text}: {exc}") from None
    return range_values(nums, text, what) * factor


def _no_unit(unit: str) -> float:
    if unit:
        raise InputError(f"this axis takes plain numbers without a unit, got {unit!r}")
    return 1.0


def _force_factor(unit: str) -> float:
    """Newtons per unit of a wob axis (lbf when none is typed)."""
    try:
        return parse_force("1" + (unit or "lbf"))
    except InputError:
        raise InputError(f"unknown force unit {unit!r}: use lbf, kN or N") from None


def parse_axis(text: str, allowed: str) -> Axis:
    """``NAME=START:STOP:STEP`` into an Axis; ``allowed`` is ``"param"`` or ``"state"``."""
    name, sep, rng = str(text).partition("=")
    name = name.strip()
    if not sep or not name or not rng.strip():
        raise InputError(f"--axis takes NAME=START:STOP:STEP, got {text!r}")
    what = f"--axis {name}"
    if name in STATE_COMPONENTS:
        if allowed != "state":
            raise InputError(f"--axis {name}: an initial-state component; a map's axes are "
                             "parameters (wob, rpm, omega, l_dp or a parameter field)")
        values = _range_values(rng, what, _no_unit)
        bound = STATE_BOUNDS[name]
        if np.any(np.abs(values) > bound):
            bad = values[np.argmax(np.abs(values))]
            raise InputError(f"--axis {name}: {bad:g} {STATE_UNITS[name]} is out of bounds "
                             f"(|{name}| <= {bound:g} {STATE_UNITS[name]})")
        return Axis(name, name, tuple(values), STATE_UNITS[name], f"initial {name}")
    if allowed == "state":
        raise InputError(f"--axis {name}: not an initial-state component "
                         f"(known: {', '.join(STATE_COMPONENTS)})")
    if name in _PARAM_ALIASES:
        target, typed, unit, long_name = _PARAM_ALIASES[name]
    elif name in numeric_field_names():
        target, typed, unit, long_name = (name, "", _SI_UNITS.get(name, "SI"),
                                          _LONG_NAMES.get(name, name))
    else:
        known = sorted({*_PARAM_ALIASES, *numeric_field_names()})
        raise InputError(f"unknown axis {name!r} (known: {', '.join(known)})")
    factor_of = {"lbf": _force_factor,
                 "rpm": lambda u: _no_unit(u) * RAD_S_PER_RPM}.get(typed, _no_unit)
    values = _range_values(rng, what, factor_of)
    if np.any(values <= 0):
        raise InputError(f"--axis {name} must be positive, got values from {values.min():g}")
    shown = {"lbf": ("wob_lbf", "lbf"), "rpm": ("rpm", "rpm")}.get(typed, ("", ""))
    return Axis(name, target, tuple(values), unit, long_name, *shown)


def sample_axis(n: int) -> Axis:
    return Axis("sample", "sample", tuple(float(i) for i in range(n)), "1",
                "index of a random initial state")


@dataclass(frozen=True)
class GridSpec:
    """A grid of points (see the module docstring); everything that determines its numbers."""

    kind: str                       # MAP | BASINS | FRACTIONS
    scenario: str
    base: Params
    settings: Settings
    initial_state: tuple[float, float, float, float]
    axes: tuple[Axis, Axis]
    follow: int | None = None       # index of the axis the state is carried along (maps)
    seed: int | None = None         # fractions: the draws' seed ...
    draws: tuple[tuple[float, float, float, float], ...] = ()  # ... and the draws in [0, 1)^4
    version: str = field(default="")
    mapper: MapperSettings | None = None     # basins, fractions: map starts (drillsweep.mapper)
    escape: EscapeSettings | None = None     # mapped: escape of chaotic atlas attractors
    atlases: tuple = field(default=(), compare=False)   # the learnt atlas (not in the spec) ...
    atlas_list: tuple = field(default=(), compare=False)  # ... and its attractors per value

    @property
    def point_runner(self) -> MapRun | None:
        """With a mapper, each point is mapped against the learnt atlas (run_sweep)."""
        if self.mapper is None:
            return None
        return MapRun(self.mapper, self.along, self.atlases)

    @property
    def along(self) -> str | None:
        """The parameter of a fractions grid (None for basins)."""
        return self.axes[0].target if self.kind == FRACTIONS else None

    @property
    def rows(self) -> tuple[int, int]:
        """(rows, points per row) as a mapper sees the grid: one row per parameter value of a
        fractions grid, one row of all its starts for basins (one atlas per row)."""
        n0, n1 = self.shape
        return (n0, n1) if self.along is not None else (1, n0 * n1)

    def row_params(self, i: int) -> Params:
        """The parameters of row i (:attr:`rows`)."""
        return self.point_params(self.group, i * self.rows[1])

    @property
    def group(self) -> str:
        return self.kind

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.axes[0].values), len(self.axes[1].values)

    @property
    def n_points(self) -> int:
        return self.shape[0] * self.shape[1]

    def index(self, k: int) -> tuple[int, int]:
        return divmod(k, self.shape[1])

    def point_params(self, name: str, k: int) -> Params:
        i, j = self.index(k)
        changes = {ax.target: ax.values[ij] for ax, ij in zip(self.axes, (i, j))
                   if not ax.is_state and ax.target != "sample"}
        return self.base.replace(**changes) if changes else self.base

    def start_state(self, name: str, k: int) -> tuple[np.ndarray, float]:
        i, j = self.index(k)
        state = np.array(self.initial_state, dtype=np.float64)
        for ax, ij in zip(self.axes, (i, j)):
            if ax.is_state:
                state[STATE_COMPONENTS.index(ax.target)] = ax.values[ij]
            elif ax.target == "sample":
                omega = (self.axes[0].values[i] if self.axes[0].target == "omega_mr"
                         else self.base.omega_mr)         # the point's, without building it
                for c, comp in enumerate(STATE_COMPONENTS):
                    lo, hi = FRACTION_BOX[comp]
                    scale = omega if comp == "phi_dot" else 1.0
                    state[c] = scale * (lo + (hi - lo) * self.draws[ij][c])
        return state, 0.0

    def group_names(self) -> list[str]:
        return [self.group]

    def independent_points(self) -> list[tuple[str, int]]:
        if self.follow is not None:
            return []
        return [(self.group, k) for k in range(self.n_points)]

    def chains(self) -> list[list[tuple[str, int]]]:
        """With ``follow``: one chain per index of the other axis, along the followed one."""
        if self.follow is None:
            return []
        n0, n1 = self.shape
        if self.follow == 1:
            return [[(self.group, i * n1 + j) for j in range(n1)] for i in range(n0)]
        return [[(self.group, i * n1 + j) for i in range(n0)] for j in range(n1)]

    def where(self, k: int) -> str:
        i, j = self.index(k)
        return ", ".join(f"{ax.name}={ax.values[ij]:g}" for ax, ij in zip(self.axes, (i, j)))

    def to_dict(self) -> dict[str, object]:
        return {
            "kind": self.kind, "scenario": self.scenario, "params": self.base.to_dict(),
            "settings": self.settings.to_dict(), "initial_state": list(self.initial_state),
            "axes": [ax.to_dict() for ax in self.axes],
            "follow": None if self.follow is None else self.axes[self.follow].name,
            "seed": self.seed, "draws": [list(d) for d in self.draws],
            "fraction_box": FRACTION_BOX if self.kind == FRACTIONS else None,
            "drillsweep_version": self.version,
            **({"mapper": self.mapper.to_dict(),
                "escape": None if self.escape is None else self.escape.to_dict()}
               if self.mapper is not None else {}),
        }


def _validated(spec: GridSpec) -> GridSpec:
    """Every point must be a valid model (e.g. a positive rate of penetration, Eq 11)."""
    seen: set[tuple] = set()
    n0, n1 = spec.shape
    param_axes = [a for a, ax in enumerate(spec.axes) if not ax.is_state and ax.target != "sample"]
    for k in range(spec.n_points):
        key = tuple(spec.index(k)[a] for a in param_axes)
        if key not in seen:
            seen.add(key)
            try:
                spec.point_params(spec.group, k)
            except InputError as exc:
                raise InputError(f"at {spec.where(k)}: {exc}") from None
    return spec


def _distinct(axes: list[Axis]) -> None:
    if len(axes) != 2:
        raise InputError(f"give exactly two --axis (got {len(axes)})")
    if axes[0].target == axes[1].target:
        raise InputError(f"the same axis twice: {axes[0].name} and {axes[1].name} both set "
                         f"{axes[0].target}")


def build_map(base: Params, settings: Settings, axes: list[Axis], initial_state=(0.0,) * 4,
              follow: str | None = None, scenario: str = "") -> GridSpec:
    """A WOB x speed (or any two-parameter) map; ``follow`` names the axis to carry the state
    along."""
    from ._version import __version__

    _distinct(axes)
    follow_index = None
    if follow is not None:
        names = [ax.name for ax in axes]
        if follow not in names:
            raise InputError(f"--follow {follow!r} is not one of the axes ({', '.join(names)})")
        follow_index = names.index(follow)
    spec = GridSpec(MAP, scenario, base, settings.resolved(base), check_state(initial_state),
                    (axes[0], axes[1]), follow_index, version=__version__)
    return _validated(spec)


def _mapper(settings: Settings, mapper: MapperSettings | None) -> MapperSettings | None:
    if mapper is None:
        return None
    if settings.horizon == "decide":
        raise InputError("--mapper and --horizon decide are two ways to end a start: give one")
    return check_mapper(mapper)


def _escape(mapper: MapperSettings | None, escape: EscapeSettings | None
            ) -> EscapeSettings | None:
    return None if mapper is None else check_escape(escape, mapper.piece)


def build_basins(base: Params, settings: Settings, axes: list[Axis], initial_state=(0.0,) * 4,
                 scenario: str = "", mapper: MapperSettings | None = None,
                 escape: EscapeSettings | None = None) -> GridSpec:
    """A grid over two initial-state components at one parameter point."""
    from ._version import __version__

    _distinct(axes)
    state = check_state(initial_state)
    for c, comp in enumerate(STATE_COMPONENTS):
        if abs(state[c]) > STATE_BOUNDS[comp]:
            raise InputError(f"--ic-state {comp} = {state[c]:g} {STATE_UNITS[comp]} is out of "
                             f"bounds (|{comp}| <= {STATE_BOUNDS[comp]:g})")
    spec = GridSpec(BASINS, scenario, base, settings.resolved(base), state, (axes[0], axes[1]),
                    version=__version__, mapper=_mapper(settings, mapper),
                    escape=_escape(mapper, escape))
    return _validated(spec)


def build_fractions(base: Params, settings: Settings, axis: Axis, samples: int, seed: int,
                    scenario: str = "", mapper: MapperSettings | None = None,
                    escape: EscapeSettings | None = None) -> GridSpec:
    """``samples`` seeded random initial states at every value of one parameter axis."""
    from ._version import __version__

    if samples < 1:
        raise InputError(f"--samples must be at least 1, got {samples}")
    if axis.is_state:
        raise InputError(f"fractions run along a parameter, not the state component {axis.name}")
    draws = np.random.default_rng(seed).random((samples, 4))
    spec = GridSpec(FRACTIONS, scenario, base, settings.resolved(base), (0.0,) * 4,
                    (axis, sample_axis(samples)), seed=seed,
                    draws=tuple(tuple(float(v) for v in row) for row in draws),
                    version=__version__, mapper=_mapper(settings, mapper),
                    escape=_escape(mapper, escape))
    return _validated(spec)

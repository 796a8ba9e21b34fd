"""Figures of the paper (Figs 2-15) from drillsweep HDF5 files.

Three layers, so that a notebook can take any of them:

* readers (h5py, SI, no matplotlib): :func:`read_trajectory`, :func:`read_sweep`,
  :func:`read_runs`, :func:`read_grid` (map, basins and fractions files);
* Axes-level functions that draw on an ``Axes`` they are given and return what they drew:
  :func:`plot_phase_portrait`, :func:`plot_time_history`, :func:`plot_sweep_line`,
  :func:`plot_regime_markers`, :func:`plot_orbit`, :func:`plot_class_strip`, and for grids
  :func:`plot_map`, :func:`plot_severity_contours`, :func:`plot_basins`, :func:`plot_fractions`;
* one ``figure_*`` function per figure kind, which makes a :class:`matplotlib.figure.Figure`
  (or fills one passed as ``fig=``), lays out the panels and adds a footer naming the file, the
  material set, the span and the discarded transient:

  ======================  ====================  ======================================
  function                paper                 source file
  ======================  ====================  ======================================
  figure_scenario         Figs 2-8              trajectory (``simulate --save``)
  figure_length           Figs 9, 12, 13, 14    sweep, ``sweep="length"``
  figure_enlargement      Fig 10                sweep, ``sweep="length"``, an l_dp range
  figure_attractors       Fig 11                attractors file, or several trajectories
  figure_frequency        Fig 15                sweep, ``sweep="frequency"``
  figure_orbit            (orbit diagram)       sweep made with ``--classify``
  figure_map              (regime map)          grid, ``sweep="map"``
  figure_basins           (basins)              grid, ``sweep="basins"``, catalogued
  figure_fractions        (fractions)           grid, ``sweep="fractions"``, catalogued
  ======================  ====================  ======================================

Conventions (the paper's look): stick-slip is an open green circle and bit-bounce a small blue
dot *on* the horizontal axis at the swept value; a failed point (status > 0) is a small red x
there. In frequency sweeps the increasing-speed line is black solid with its markers on the
bottom axis, the decreasing-speed line red dashed with its markers on the top axis (the text of
Section 4.2; the caption of Fig 15 swaps the two). Only points with ``done == 1`` and
``status == 0`` are drawn. The plotted amplitude is the highest local maximum in the analysis
window (``x_peak_max``, ``phidot_peak_max``), or the highest value (``x_max``, ``phidot_max``)
where the window held no interior maximum (a motion that has settled).

Classified sweeps (made with ``--classify``) add the attractor class of each point: the length,
enlargement and frequency figures get a thin strip above each panel, one cell per point coloured
by class (:data:`CLASS_COLORS`, colour-blind safe, in drillsweep.classify.CLASSES order; two
strips, increasing speed below decreasing, in frequency panels), and ``figure_orbit`` draws the
stored lobe-passage section points of every value (ChaosTools' orbit diagram) in those colours.

Grid files (``map``, ``basins``, ``fractions`` commands) are drawn cell by cell with
``pcolormesh`` on cell edges midway between the grid values: x is the second axis, y the first,
in the unit typed where the file keeps it (``wob_lbf`` [lbf], ``rpm``). A map's regimes take four
colours (:data:`REGIMES`; stick-slip and bit-bounce those of the sweep markers) under labelled
severity contours; basins and fractions give each catalogued attractor one colour
(:func:`attractor_colors`, the same number the same colour in both). Failed cells are hatched
grey, cells not computed light grey (grey is never an attractor's colour).

Units on the axes: x in mm, x_dot in mm/s, l_dp in m, angles in rad, phi_dot and omega_mr in
rad/s (an RPM axis on top is optional). Files are SI; the conversions happen only here.

matplotlib is imported inside the functions, and no pyplot state is used: a figure made here is
a plain ``Figure`` (displayed by Jupyter as the value of a cell, saved with ``fig.savefig``).
Pass ``fig=plt.figure(...)`` to draw into a pyplot-managed figure instead.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .classify import CLASSES
from .errors import InputError

#: Metres to millimetres (x, x_dot and the gap are drawn in mm, mm/s).
MM_PER_M = 1.0e3
#: rad/s to RPM, for the optional secondary axis.
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
#: Exact international pound-force [N/lbf] (as drillsweep.units).
N_PER_LBF = 4.4482216152605

STICK_COLOR = "tab:green"
BOUNCE_COLOR = "tab:blue"
FAILED_COLOR = "tab:red"
UP_STYLE = {"color": "black", "linestyle": "-"}
DOWN_STYLE = {"color": "tab:red", "linestyle": "--"}
SURFACE_STYLE = {"color": "0.45", "linestyle": ":", "linewidth": 0.9}

#: Figure kinds known to :func:`make_figure` and the ``plot`` subcommand.
FIGURES = ("scenario", "length", "enlargement", "frequency", "attractors", "orbit", "map",
           "basins", "fractions", "branch")

#: One colour per attractor class, in drillsweep.classify.CLASSES order (Okabe & Ito's
#: colour-blind-safe palette; "regular, not yet periodic" a lighter blue than periodic).
CLASS_COLORS = {"periodic": "#0072B2", "quasi-periodic": "#009E73", "chaotic": "#D55E00",
                "regular": "#56B4E9", "unclassified": "#999999"}
#: Colour of a class this version does not know (a file from a newer drillsweep).
OTHER_CLASS_COLOR = "#CC79A7"
#: Class strips above a panel [points]: gap (clear of the regime markers on the top axis),
#: height of one strip, space between stacked strips.
STRIP_GAP, STRIP_HEIGHT, STRIP_SPACE = 5.0, 6.0, 2.0
#: Section components an orbit diagram can show: (column, factor SI -> plot units, label).
ORBIT_QUANTITY = {"x": ("x", MM_PER_M, r"$x$ at the section [mm]"),
                  "x_dot": ("x_dot", MM_PER_M, r"$\dot x$ at the section [mm/s]"),
                  "theta": ("theta", 1.0, r"twist $\theta$ at the section [rad]"),
                  "phi_dot": ("phi_dot", 1.0, r"$\dot\phi$ at the section [rad/s]")}
#: Markers of the orbit diagram: (marker, size) of a length sweep's lines, of increasing and of
#: decreasing rotary speed; the two directions also sit a little left / right of each value.
ORBIT_MARKERS = {"line": ("o", 1.8), "up": ("^", 2.6), "down": ("v", 2.6)}
#: The offset of the up (left) and down (right) dots, as a fraction of the smallest step.
ORBIT_OFFSET = 0.2

COORD_LABEL = {"l_dp": r"drill-pipe length $l_{dp}$ [m]",
               "omega_mr": r"rotary speed $\omega_{mr}$ [rad/s]"}
PEAK_LABEL = {"x": r"highest peak of $x$ [mm]", "phidot": r"highest peak of $\dot\phi$ [rad/s]"}
ALL_PEAKS_LABEL = {"x": r"peaks of $x$ [mm]", "phidot": r"peaks of $\dot\phi$ [rad/s]"}
#: (highest local maximum, fallback highest value, all kept maxima, factor SI -> plot units)
QUANTITY = {"x": ("x_peak_max", "x_max", "x_peaks", MM_PER_M),
            "phidot": ("phidot_peak_max", "phidot_max", "phidot_peaks", 1.0)}

LETTERS = "abcdefghijklmnopqrstuvwxyz"


# --- readers (I/O only) ---------------------------------------------------------------------------

def _plain(value: object) -> object:
    """An HDF5 attribute as a plain Python value (str, float, int, list)."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _attrs(obj) -> dict[str, object]:
    return {k: _plain(v) for k, v in obj.attrs.items()
            if k not in ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME")}


def _json_attr(attrs: Mapping[str, object], key: str) -> dict:
    try:
        out = json.loads(str(attrs.get(key, "{}")))
    except ValueError:
        return {}
    return out if isinstance(out, dict) else {}


def _open(path: str | os.PathLike):
    """Open a drillsweep file for reading, or an InputError naming what is wrong."""
    import h5py

    p = Path(path)
    if not p.exists():
        raise InputError(f"cannot read {path}: no such file")
    if p.is_dir():
        raise InputError(f"cannot read {path}: is a directory")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise InputError(f"cannot read {path}: not an HDF5 file ({exc})") from None
    if "kind" not in f.attrs:
        f.close()
        raise InputError(f"{path} is not a drillsweep file (no 'kind' attribute at its root)")
    return f


def file_kind(path: str | os.PathLike) -> tuple[str, str]:
    """(``kind``, ``sweep``) root attributes of a drillsweep file (``sweep`` is "" if absent)."""
    with _open(path) as f:
        return str(_plain(f.attrs["kind"])), str(_plain(f.attrs.get("sweep", "")))


TRAJECTORY_COLUMNS = ("t", "x", "x_dot", "phi", "phi_dot", "phi_mr", "twist", "gap")


@dataclass(frozen=True)
class TrajectoryData:
    """A sampled trajectory as stored by ``simulate --save`` (SI), with its attributes.

    ``attrs`` merges the file's root attributes with those of the group (the group's win).
    """

    t: np.ndarray
    x: np.ndarray
    x_dot: np.ndarray
    phi: np.ndarray
    phi_dot: np.ndarray
    phi_mr: np.ndarray
    twist: np.ndarray
    gap: np.ndarray
    attrs: dict = field(repr=False)
    source: str = ""

    @property
    def transient(self) -> float:
        return float(self.attrs.get("transient", self.t[0]))

    @property
    def t_end(self) -> float:
        return float(self.attrs.get("t_end", self.t[-1]))

    @property
    def s_0(self) -> float | None:
        v = self.attrs.get("s_0", self.params.get("s_0"))
        return None if v is None else float(v)

    @property
    def params(self) -> dict:
        return _json_attr(self.attrs, "params_json")

    @property
    def metrics(self) -> dict:
        return _json_attr(self.attrs, "metrics_json")

    @property
    def initial_state(self) -> tuple[float, ...]:
        return tuple(float(v) for v in np.ravel(self.attrs.get("initial_state", [])))

    @property
    def label(self) -> str:
        """The group's ``label`` attribute, else a description of the initial state."""
        if self.attrs.get("label"):
            return str(self.attrs["label"])
        return describe_state(self.initial_state)

    @classmethod
    def from_result(cls, result, scenario: str | None = None, label: str = "") -> TrajectoryData:
        """An in-memory :class:`~drillsweep.simulate.Result` as a figure's source, with the same
        attributes ``simulate --save`` writes (no file needed). The result must carry a
        trajectory: ``simulate(..., sample_dt=1e-3)``."""
        from .store import trajectory_attrs

        if result.trajectory is None:
            raise InputError("this Result has no trajectory to plot; simulate it with "
                             "sample_dt=... (e.g. 1e-3 s)")
        name = scenario if scenario is not None else (result.scenario or "custom parameters")
        attrs = trajectory_attrs(result, name)
        if label:
            attrs["label"] = label
        return cls(**result.trajectory.columns(), attrs=attrs, source=f"in-memory result ({name})")

    def window(self, tlim: tuple[float, float] | None = None) -> np.ndarray:
        """Boolean mask of the samples in ``tlim`` (default: the analysis window t >= transient)."""
        lo, hi = tlim if tlim is not None else (self.transient, math.inf)
        return (self.t >= lo) & (self.t <= hi)


def _as_trajectory(source) -> TrajectoryData | None:
    """A TrajectoryData from one already in memory (itself, or a simulate Result); else None."""
    from .simulate import Result

    if isinstance(source, TrajectoryData):
        return source
    if isinstance(source, Result):
        return TrajectoryData.from_result(source)
    return None


def describe_state(state: Sequence[float]) -> str:
    """'zero initial state', or the non-zero components with units: 'x_dot(0) = 0.003 m/s'."""
    if len(state) != 4:
        return "initial state unknown"
    names = (("x", "m"), ("x_dot", "m/s"), ("phi", "rad"), ("phi_dot", "rad/s"))
    parts = [f"{n}(0) = {v:.4g} {u}" for (n, u), v in zip(names, state) if v != 0.0]
    return ", ".join(parts) if parts else "zero initial state"


def read_trajectory(path: str | os.PathLike, group: str = "/") -> TrajectoryData:
    """Read a trajectory (layout of ``simulate --save``) from the file's root or from ``group``."""
    with _open(path) as f:
        if group not in ("/", ""):
            if group not in f or not hasattr(f[group], "keys"):
                raise InputError(f"{path} has no group {group!r} (groups: "
                                 f"{', '.join(k for k in f if hasattr(f[k], 'keys')) or 'none'})")
            g = f[group]
        else:
            g = f
        missing = [c for c in TRAJECTORY_COLUMNS if c not in g]
        if missing:
            where = f"{path}" + ("" if g is f else f" group {group!r}")
            raise InputError(f"{where} holds no trajectory (missing {', '.join(missing)}; "
                             f"kind={_plain(f.attrs['kind'])!r})")
        columns = {c: np.asarray(g[c][()], dtype=float) for c in TRAJECTORY_COLUMNS}
        attrs = _attrs(f)
        if g is not f:
            attrs.update(_attrs(g))
        source = str(path) if g is f else f"{path}:{g.name}"
    return TrajectoryData(**columns, attrs=attrs, source=source)


def read_runs(paths: str | os.PathLike | Sequence[str | os.PathLike],
              groups: Sequence[str] | None = None) -> list[TrajectoryData]:
    """The runs of an attractors file (groups ``ic0``, ``ic1``, ...), or one run per trajectory file.

    ``groups`` picks runs of an attractors file by group name.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    runs: list[TrajectoryData] = []
    for path in paths:
        kind, _ = file_kind(path)
        if kind == "trajectory":
            if groups:
                raise InputError(f"--group does not apply to the trajectory file {path}")
            runs.append(read_trajectory(path))
        elif kind == "attractors":
            with _open(path) as f:
                names = _group_order(f)
            chosen = _choose(names, groups, path) if groups else names
            runs.extend(read_trajectory(path, g) for g in chosen)
        else:
            raise InputError(f"{path} is a {kind} file; attractor plots need an attractors file "
                             "or trajectory files")
    if not runs:
        raise InputError("no runs to plot")
    return runs


def _group_order(f) -> list[str]:
    """Group names in the order of ``groups_json``, else the file's order."""
    order = _json_list(f.attrs.get("groups_json"))
    present = [k for k in f if hasattr(f[k], "keys")]
    if order:
        return [g for g in order if g in present]
    return present


def _json_list(value: object) -> list[str]:
    if value is None:
        return []
    try:
        out = json.loads(str(_plain(value)))
    except ValueError:
        return []
    return [str(v) for v in out] if isinstance(out, list) else []


def _choose(names: Sequence[str], wanted: Sequence[str], path: object) -> list[str]:
    """Groups named in ``wanted``, each an exact name or a prefix before '_' (``wob5000lbf``)."""
    chosen: list[str] = []
    for w in wanted:
        hits = [n for n in names if n == w or n.startswith(f"{w}_")]
        if not hits:
            raise InputError(f"{path} has no group {w!r} (groups: {', '.join(names) or 'none'})")
        chosen.extend(h for h in hits if h not in chosen)
    return chosen


class _PointVariables:
    """The per-point variables (``data``) of a sweep line or a grid: ``var`` and ``ok``."""

    def var(self, name: str) -> np.ndarray:
        if name not in self.data:
            raise InputError(f"{self._where()} has no variable {name!r}")
        return self.data[name]

    @property
    def ok(self) -> np.ndarray:
        """Points computed successfully: done == 1 and status == 0."""
        return (self.var("done") == 1) & (self.var("status") == 0)


@dataclass(frozen=True)
class SweepLine(_PointVariables):
    """One sweep line (one HDF5 group): a coordinate and the variables along it, SI."""

    name: str
    attrs: dict
    coordinate: str
    coord: np.ndarray
    data: dict = field(repr=False)
    #: name of each attractor_class code >= 0 (from its flag_meanings), () if not classified
    class_names: tuple = ()

    @property
    def wob_N(self) -> float:
        return float(self.attrs.get("wob_N", math.nan))

    @property
    def wob_lbf(self) -> float:
        v = self.attrs.get("wob_lbf")
        return float(v) if v is not None else self.wob_N / N_PER_LBF

    @property
    def ic(self) -> str:
        return str(self.attrs.get("ic", ""))

    @property
    def direction(self) -> str:
        return str(self.attrs.get("direction", "up"))

    def _where(self) -> str:
        return f"sweep group {self.name!r}"

    @property
    def failed(self) -> np.ndarray:
        """Points whose integration failed (status > 0)."""
        return self.var("status") > 0

    def flagged(self, flag: str) -> np.ndarray:
        """Coordinate values of the good points where ``flag`` (stick_slip, bit_bounce) is 1."""
        return self.coord[self.ok & (self.var(flag) == 1)]

    def highest(self, quantity: str = "x") -> np.ndarray:
        """Highest peak per point in SI, NaN where not a good point (see the module docstring)."""
        peak, fallback, _, _ = QUANTITY[_quantity(quantity)]
        y = np.array(self.var(peak), dtype=float)
        if fallback in self.data:
            y = np.where(np.isfinite(y), y, self.data[fallback])
        return np.where(self.ok, y, np.nan)

    def peaks(self, quantity: str = "x") -> tuple[np.ndarray, np.ndarray]:
        """(coordinate, peak) pairs of every stored peak of the good points, SI."""
        _, _, name, _ = QUANTITY[_quantity(quantity)]
        p = np.array(self.var(name), dtype=float).reshape(self.coord.size, -1)
        p[~self.ok] = np.nan
        c = np.repeat(self.coord, p.shape[1])
        keep = np.isfinite(p.ravel())
        return c[keep], p.ravel()[keep]

    @property
    def classified(self) -> bool:
        """Whether the line holds class variables (its sweep was made with ``--classify``)."""
        return "attractor_class" in self.data and "section_points" in self.data

    def classes(self) -> np.ndarray:
        """Class name per point (``""`` where not classified or not a good point)."""
        codes = np.asarray(self.var("attractor_class"), dtype=int)
        names = self.class_names or CLASSES
        out = np.array([names[c] if 0 <= c < len(names) else "" for c in codes], dtype=object)
        out[~self.ok] = ""
        return out

    def sections(self, quantity: str = "x") -> np.ndarray:
        """One component of the stored section points, shape (n_points, kept), SI; NaN-padded,
        NaN for points that are not good or not classified."""
        from .store import SECTION_COLUMNS

        column = _section_column(quantity)
        names = [str(_plain(v)) for v in self.data.get("section_column", SECTION_COLUMNS)]
        if column not in names:
            raise InputError(f"sweep group {self.name!r} stores no section component {column!r}")
        pts = np.asarray(self.var("section_points"), dtype=float)
        values = pts.reshape(self.coord.size, -1, len(names))[:, :, names.index(column)].copy()
        values[self.classes() == ""] = np.nan
        return values

    def describe(self) -> str:
        """'restarted', 'followed', plus 'decreasing' for a downward line."""
        ic = {"restarted": "restarted from the zero state",
              "followed": "previous attractor followed"}.get(self.ic, self.ic or self.name)
        return ic if self.direction != "down" else f"{ic}, decreasing"


@dataclass(frozen=True)
class SweepData:
    """A sweep file: root attributes and its lines in the file's order."""

    path: str
    attrs: dict
    lines: dict

    @property
    def sweep(self) -> str:
        return str(self.attrs.get("sweep", ""))

    def select(self, groups: Sequence[str] | None = None) -> list[SweepLine]:
        names = list(self.lines)
        chosen = _choose(names, groups, self.path) if groups else names
        return [self.lines[n] for n in chosen]


def _class_names(ds) -> tuple[str, ...]:
    """Names of the codes 0, 1, ... of an ``attractor_class`` dataset, from its flag_values and
    flag_meanings (CF); drillsweep.classify's CLASSES if it carries none."""
    values = np.ravel(ds.attrs.get("flag_values", []))
    meanings = str(_plain(ds.attrs.get("flag_meanings", ""))).split()
    if len(values) != len(meanings) or not meanings:
        return CLASSES
    by_code = {int(v): m for v, m in zip(values, meanings) if int(v) >= 0}
    return tuple(by_code.get(i, "") for i in range(max(by_code, default=-1) + 1))


def read_sweep(path: str | os.PathLike) -> SweepData:
    """Read every line of a sweep file into memory (they are small: one row per point)."""
    with _open(path) as f:
        attrs = _attrs(f)
        if attrs.get("kind") != "sweep":
            raise InputError(f"{path} is a {attrs.get('kind')} file, not a sweep file")
        lines: dict[str, SweepLine] = {}
        for name in _group_order(f):
            g = f[name]
            gattrs = _attrs(g)
            coordinate = str(gattrs.get("coordinate") or
                             ("l_dp" if "l_dp" in g else "omega_mr" if "omega_mr" in g else ""))
            if coordinate not in g:
                raise InputError(f"{path} group {name!r} has no coordinate "
                                 f"{coordinate or 'l_dp/omega_mr'}")
            data = {k: g[k][()] for k in g if hasattr(g[k], "shape")}
            coord = np.asarray(data.pop(coordinate), dtype=float)
            names = _class_names(g["attractor_class"]) if "attractor_class" in g else ()
            lines[name] = SweepLine(name, gattrs, coordinate, coord, data, names)
    if not lines:
        raise InputError(f"{path} holds no sweep lines")
    return SweepData(str(path), attrs, lines)


# --- Axes-level functions ------------------------------------------------------------------------

def class_color(name: str) -> str:
    """The colour of an attractor class (:data:`CLASS_COLORS`)."""
    return CLASS_COLORS.get(name, OTHER_CLASS_COLOR)


def _section_column(q: str) -> str:
    q = "phi_dot" if q == "phidot" else q
    if q not in ORBIT_QUANTITY:
        raise InputError(f"unknown section quantity {q!r} (known: {', '.join(ORBIT_QUANTITY)})")
    return q


def plot_orbit(ax, line: SweepLine, quantity: str = "x", *, offset: float = 0.0,
               marker: str = ORBIT_MARKERS["line"][0],
               markersize: float = ORBIT_MARKERS["line"][1], **line_kw) -> dict:
    """Orbit diagram of one sweep line: every stored section point of each value as a dot.

    The dots of a value sit at its coordinate (plus ``offset``, in data units) and are coloured
    by the point's attractor class (:data:`CLASS_COLORS`); points that are not good (failed, not
    done) or not classified are left out.

    Args:
        ax: the Axes.
        line: a :class:`SweepLine` of a sweep made with ``--classify``.
        quantity: a section component: ``"x"`` (drawn in mm), ``"x_dot"`` (mm/s), ``"theta"``
            (rad), ``"phi_dot"`` (rad/s).

    Returns:
        ``{class name: Line2D}`` for the classes present, in CLASSES order (gid ``"orbit"``,
        label the class name).
    """
    if not line.classified:
        raise InputError(f"sweep group {line.name!r} holds no attractor classes; rerun the sweep "
                         "with --classify")
    column, scale, _ = ORBIT_QUANTITY[_section_column(quantity)]
    values = line.sections(column) * scale
    classes = line.classes()
    order = np.argsort(line.coord, kind="stable")
    known = [c for c in CLASSES if c in set(classes)]
    others = sorted(set(classes) - set(CLASSES) - {""})
    out: dict = {}
    for name in known + others:
        rows = order[classes[order] == name]
        v = values[rows]
        keep = np.isfinite(v)
        if not keep.any():
            continue
        x = np.broadcast_to(line.coord[rows, None] + offset, v.shape)[keep]
        kw = {"linestyle": "none", "marker": marker, "markersize": markersize,
              "markeredgewidth": 0.0, "color": class_color(name)} | line_kw
        (out[name],) = ax.plot(x, v[keep], label=name, gid="orbit", **kw)
    return out


def _cell_edges(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right edges of the cells around sorted values c (midway between neighbours)."""
    if c.size == 1:
        half = max(abs(float(c[0])) * 0.01, 0.5)
        return c - half, c + half
    mid = 0.5 * (c[1:] + c[:-1])
    left = np.concatenate(([c[0] - (mid[0] - c[0])], mid))
    right = np.concatenate((mid, [c[-1] + (c[-1] - mid[-1])]))
    return left, right


def plot_class_strip(ax, line: SweepLine):
    """A band of cells, one per point of ``line`` in its Axes' x units, coloured by class.

    Each cell spans midway to the neighbouring values; not good or not classified points are
    left transparent. The cells do not change the data limits (so a strip sharing x with a
    panel does not widen it). The Axes' y is set to [0, 1] with no ticks.

    Returns:
        the PolyCollection (gid ``"class_strip"``), one polygon per point in coordinate order.
    """
    from matplotlib.collections import PolyCollection

    order = np.argsort(line.coord, kind="stable")
    c = line.coord[order]
    classes = line.classes()[order]
    left, right = _cell_edges(c) if c.size else (c, c)
    verts = [[(a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)] for a, b in zip(left, right)]
    colors = [class_color(n) if n else (0.0, 0.0, 0.0, 0.0) for n in classes]
    coll = PolyCollection(verts, facecolors=colors, edgecolors="none", linewidths=0.0,
                          antialiaseds=False, gid="class_strip")
    ax.add_collection(coll, autolim=False)
    ax.set_ylim(0.0, 1.0)
    ax.set_yticks([])
    ax.tick_params(axis="x", bottom=False, labelbottom=False)
    return coll

def _quantity(q: str) -> str:
    if q not in QUANTITY:
        raise InputError(f"unknown quantity {q!r} (known: {', '.join(QUANTITY)})")
    return q


def _strip_transform(ax, side: str):
    """x in data units, y in axes units (0 = bottom axis, 1 = top axis)."""
    from matplotlib.transforms import blended_transform_factory

    if side not in ("bottom", "top"):
        raise InputError(f"marker side must be 'bottom' or 'top', got {side!r}")
    return blended_transform_factory(ax.transData, ax.transAxes), (0.0 if side == "bottom" else 1.0)


def _clip_to_columns(ax, artist) -> None:
    """Clip horizontally at the Axes edges but let a marker straddle the bottom/top axis line."""
    from matplotlib.transforms import Bbox, TransformedBbox

    artist.set_clip_path(None)
    artist.set_clip_box(TransformedBbox(Bbox([[0.0, -1.0], [1.0, 2.0]]), ax.transAxes))
    artist.set_clip_on(True)


def plot_regime_markers(ax, stick_slip: Iterable[float] = (), bit_bounce: Iterable[float] = (),
                        failed: Iterable[float] = (), side: str = "bottom") -> dict:
    """Mark stick-slip (open green circles), bit-bounce (blue dots) and failed points (red x).

    Each argument is the coordinate values (data units of the x axis) to mark. The markers sit on
    the bottom (``side="bottom"``) or top axis line, whatever the y limits; they are clipped at
    the left and right edges when the view is zoomed.

    Returns:
        ``{"stick_slip": Line2D, "bit_bounce": Line2D, "failed": Line2D}`` (gids the same).
    """
    transform, y = _strip_transform(ax, side)
    styles = {
        "stick_slip": {"marker": "o", "markersize": 6.5, "markerfacecolor": "none",
                       "markeredgecolor": STICK_COLOR, "markeredgewidth": 1.1,
                       "label": "stick-slip", "zorder": 6},
        "bit_bounce": {"marker": "o", "markersize": 3.4, "markerfacecolor": BOUNCE_COLOR,
                       "markeredgecolor": BOUNCE_COLOR, "markeredgewidth": 0.0,
                       "label": "bit-bounce", "zorder": 7},
        "failed": {"marker": "x", "markersize": 4.0, "color": FAILED_COLOR,
                   "markeredgewidth": 1.0, "label": "failed point", "zorder": 8},
    }
    out = {}
    for name, xs in (("stick_slip", stick_slip), ("bit_bounce", bit_bounce), ("failed", failed)):
        xs = np.asarray(list(xs), dtype=float)
        style = dict(styles[name])
        if xs.size == 0:
            style["label"] = "_" + style["label"]     # nothing to mark: keep out of legends
        (line,) = ax.plot(xs, np.full(xs.shape, y), linestyle="none", transform=transform,
                          gid=name, **style)
        _clip_to_columns(ax, line)
        out[name] = line
    return out


def plot_sweep_line(ax, line: SweepLine, quantity: str = "x", *, all_peaks: bool = False,
                    markers: str | None = "bottom", label: str | None = None,
                    color: str = "black", linestyle: str = "-", linewidth: float = 0.9) -> dict:
    """Draw one sweep line: highest peak vs the swept coordinate, with its regime markers.

    Args:
        ax: the Axes.
        line: a :class:`SweepLine` (from :func:`read_sweep`).
        quantity: ``"x"`` (axial, drawn in mm) or ``"phidot"`` (torsional, rad/s).
        all_peaks: draw every stored peak of each point as a small dot (bifurcation-diagram
            style) instead of the line of highest peaks.
        markers: ``"bottom"``, ``"top"`` or ``None``: where to put stick-slip / bit-bounce marks.

    Returns:
        a dict with ``"line"`` (or ``"peaks"`` when ``all_peaks``) and, if ``markers``, the
        entries of :func:`plot_regime_markers`.
    """
    quantity = _quantity(quantity)
    scale = QUANTITY[quantity][3]
    out: dict = {}
    if all_peaks:
        c, p = line.peaks(quantity)
        (out["peaks"],) = ax.plot(c, p * scale, linestyle="none", marker="o", markersize=1.3,
                                  markeredgewidth=0.0, color=color, label=label, gid="peaks")
    else:
        order = np.argsort(line.coord, kind="stable")
        y = line.highest(quantity)[order] * scale
        (out["line"],) = ax.plot(line.coord[order], y, color=color, linestyle=linestyle,
                                 linewidth=linewidth, label=label, gid="highest_peak")
    if markers is not None:
        out.update(plot_regime_markers(ax, line.flagged("stick_slip"), line.flagged("bit_bounce"),
                                       line.coord[line.failed], side=markers))
    return out


def _reference_line(ax, value: float, orientation: str, gid: str):
    """A full-width (or full-height) dotted line at ``value`` that does not change the limits."""
    from matplotlib.lines import Line2D
    from matplotlib.transforms import blended_transform_factory

    if orientation == "vertical":
        line = Line2D([value, value], [0.0, 1.0], gid=gid, **SURFACE_STYLE,
                      transform=blended_transform_factory(ax.transData, ax.transAxes))
    else:
        line = Line2D([0.0, 1.0], [value, value], gid=gid, **SURFACE_STYLE,
                      transform=blended_transform_factory(ax.transAxes, ax.transData))
    ax.add_artist(line)  # add_artist leaves dataLim alone; it clips to the Axes patch
    return line


def plot_phase_portrait(ax, traj: TrajectoryData, plane: str = "axial", *,
                        tlim: tuple[float, float] | None = None, surface: bool = True,
                        **line_kw) -> dict:
    """Phase portrait over the analysis window t >= transient (or ``tlim``).

    ``plane="axial"``: x [mm] vs x_dot [mm/s], with the formation surface ±s_0 as dotted
    vertical lines (the surface x = s_0 sin(n_b phi) moves between them). ``plane="torsional"``:
    phi_mr - phi [rad] vs phi_dot [rad/s], with the stick line phi_dot = 0.

    Returns:
        ``{"orbit": Line2D, "surface": [Line2D, ...]}``.
    """
    if plane not in ("axial", "torsional"):
        raise InputError(f"plane must be 'axial' or 'torsional', got {plane!r}")
    m = traj.window(tlim)
    kw = {"color": "black", "linewidth": 0.5} | line_kw
    out: dict = {"surface": []}
    if plane == "axial":
        (out["orbit"],) = ax.plot(traj.x[m] * MM_PER_M, traj.x_dot[m] * MM_PER_M, **kw)
        ax.set_xlabel(r"axial displacement $x$ [mm]")
        ax.set_ylabel(r"axial velocity $\dot x$ [mm/s]")
        if surface and traj.s_0:
            # drawn where the orbit reaches them, without widening the view to them
            out["surface"] = [_reference_line(ax, sign * traj.s_0 * MM_PER_M, "vertical",
                                              "surface") for sign in (-1.0, 1.0)]
    else:
        (out["orbit"],) = ax.plot(traj.twist[m], traj.phi_dot[m], **kw)
        ax.set_xlabel(r"twist $\phi_{mr}-\phi$ [rad]")
        ax.set_ylabel(r"bit speed $\dot\phi$ [rad/s]")
        if surface:
            out["surface"].append(ax.axhline(0.0, gid="stick_line", **SURFACE_STYLE))
    return out


TIME_VARIABLES = {
    # name: (columns, factor, y label)
    "phi": (("phi", "phi_mr"), 1.0, r"angle $\phi$, $\phi_{mr}$ [rad]"),
    "twist": (("twist",), 1.0, r"twist $\phi_{mr}-\phi$ [rad]"),
    "phi_dot": (("phi_dot",), 1.0, r"bit speed $\dot\phi$ [rad/s]"),
    "x": (("x",), MM_PER_M, r"axial displacement $x$ [mm]"),
    "x_dot": (("x_dot",), MM_PER_M, r"axial velocity $\dot x$ [mm/s]"),
    "gap": (("gap",), MM_PER_M, r"penetration $x - s_0\sin(n_b\phi)$ [mm]"),
}
_TIME_STYLE = {"phi": {"color": "black", "linestyle": "-", "label": r"bit $\phi$"},
               "phi_mr": {"color": "tab:red", "linestyle": "--",
                          "label": r"rotary table $\phi_{mr}$"}}


def plot_time_history(ax, traj: TrajectoryData, variable: str, *,
                      tlim: tuple[float, float] | None = None, surface: bool = True,
                      **line_kw) -> list:
    """Time history of ``variable`` (phi [with phi_mr], twist, phi_dot, x, x_dot, gap).

    Over the analysis window by default, or ``tlim`` = (t0, t1) [s]. On x the formation surface
    ±s_0 is drawn as dotted lines; on the gap, the contact boundary 0 (contact above, none
    below); on phi_dot, the stick line 0.

    Returns:
        the list of Line2D drawn (data lines first, then reference lines).
    """
    if variable not in TIME_VARIABLES:
        raise InputError(f"unknown time-history variable {variable!r} "
                         f"(known: {', '.join(TIME_VARIABLES)})")
    columns, factor, ylabel = TIME_VARIABLES[variable]
    m = traj.window(tlim)
    drawn = []
    for col in columns:
        kw = {"color": "black", "linewidth": 0.7} | _TIME_STYLE.get(col, {}) | line_kw
        (ln,) = ax.plot(traj.t[m], getattr(traj, col)[m] * factor, **kw)
        drawn.append(ln)
    if len(columns) > 1:
        ax.legend(loc="lower right", fontsize="small", frameon=False)
    if surface:
        if variable == "x" and traj.s_0:
            from matplotlib.transforms import blended_transform_factory

            where = blended_transform_factory(ax.transAxes, ax.transData)
            s0 = traj.s_0 * MM_PER_M
            span = float(np.ptp(traj.x[m])) * MM_PER_M if m.any() else 0.0
            # one '±s_0' label where the two lines sit too close for two
            names = [(1.0, "$+s_0$"), (-1.0, "$-s_0$")] if span < 15 * s0 else [(0.0, r"$\pm s_0$")]
            for sign in (1.0, -1.0):
                drawn.append(ax.axhline(sign * s0, gid="surface", **SURFACE_STYLE))
            for sign, name in names:
                ax.text(1.005, sign * s0, name, transform=where, ha="left", va="center",
                        fontsize="x-small", color=SURFACE_STYLE["color"])
        elif variable in ("gap", "phi_dot"):
            drawn.append(ax.axhline(0.0, gid="surface" if variable == "gap" else "stick_line",
                                    **SURFACE_STYLE))
    ax.set_xlabel(r"time $t$ [s]")
    ax.set_ylabel(ylabel)
    if tlim is not None:
        ax.set_xlim(*tlim)
    return drawn


# --- figure helpers ------------------------------------------------------------------------------

def _new_figure(fig, size: tuple[float, float]):
    if fig is not None:
        return fig
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _wrap_parts(parts: Sequence[str], width: int) -> str:
    """Join the parts with ' · ', breaking lines only between parts."""
    lines: list[str] = []
    for part in (p for p in parts if p):
        if lines and len(lines[-1]) + 3 + len(part) <= width:
            lines[-1] += " · " + part
        else:
            lines.append(part)
    return "\n".join(lines)


def _add_footer(fig, parts: Sequence[str], width: int = 165):
    """A small grey caption at the bottom left; the layout engine keeps room for it.

    It is the figure's ``supxlabel`` (no figure here uses a shared x label), so constrained
    layout places it below everything else.
    """
    chars = int(width * fig.get_size_inches()[0] / 10.0)
    return fig.supxlabel(_wrap_parts(parts, chars), x=0.01, ha="left", fontsize=7,
                         color="0.35", gid="footer")


def _window_text(attrs: Mapping[str, object]) -> str:
    t_end, transient = attrs.get("t_end"), attrs.get("transient")
    if t_end is None:
        return ""
    tr = float(transient or 0.0)
    return (f"span t_end = {float(t_end):g} s, transient {tr:g} s discarded "
            f"(analysis window [{tr:g}, {float(t_end):g}] s)")


def _tolerance_text(attrs: Mapping[str, object]) -> str:
    if attrs.get("rtol") is None:
        return ""
    return f"rtol {float(attrs['rtol']):g}, atol {float(attrs.get('atol', math.nan)):g}"


def _short(source: str) -> str:
    """'dir/run.h5' -> 'run.h5'; 'dir/att.h5:/ic1' -> 'att.h5:/ic1' (captions stay short)."""
    path, sep, group = str(source).partition(":/")
    return Path(path).name + (f":/{group}" if sep else "")


def trajectory_footer(traj: TrajectoryData) -> list[str]:
    a = traj.attrs
    return [_short(traj.source), f"scenario {a.get('scenario', '?')}", f"materials {a.get('materials', '?')}",
            _window_text(a), describe_state(traj.initial_state), _tolerance_text(a)]


def sweep_footer(sweep: SweepData, lines: Sequence[SweepLine]) -> list[str]:
    a = sweep.attrs
    n_ok = sum(int(ln.ok.sum()) for ln in lines)
    n_failed = sum(int(ln.failed.sum()) for ln in lines)
    n_all = sum(ln.coord.size for ln in lines)
    counts = f"{n_ok} of {n_all} points drawn"
    if n_failed:
        counts += f", {n_failed} failed (red x)"
    return [_short(sweep.path), f"{a.get('sweep', '?')} sweep", f"materials {a.get('materials', '?')}",
            _window_text(a), _tolerance_text(a), counts]


def _wob_text(line: SweepLine) -> str:
    return f"WOB {line.wob_lbf:,.0f} lbf ({line.wob_N / 1e3:.2f} kN)"


def _params_text(traj: TrajectoryData) -> str:
    p = traj.params
    parts = []
    if "F_b" in p:
        parts.append(f"WOB {p['F_b'] / 1e3:.4g} kN")
    if "omega_mr" in p:
        parts.append(f"$\\omega_{{mr}}$ = {p['omega_mr']:.4g} rad/s")
    if "l_dp" in p:
        parts.append(f"$l_{{dp}}$ = {p['l_dp']:g} m")
    return ", ".join(parts)


def _regime_text(traj: TrajectoryData) -> str:
    m = traj.metrics
    if "stick_slip" not in m:
        return ""
    yes = {True: "yes", False: "no"}
    return (f"stick-slip {yes[bool(m['stick_slip'])]}, bit-bounce {yes[bool(m['bit_bounce'])]}")


def _marker_legend_handles(failed: bool) -> list:
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], linestyle="none", marker="o", markersize=6.5, markerfacecolor="none",
               markeredgecolor=STICK_COLOR, markeredgewidth=1.1, label="stick-slip"),
        Line2D([], [], linestyle="none", marker="o", markersize=3.4, markerfacecolor=BOUNCE_COLOR,
               markeredgewidth=0.0, label="bit-bounce"),
    ]
    if failed:
        handles.append(Line2D([], [], linestyle="none", marker="x", markersize=4,
                              color=FAILED_COLOR, label="failed point"))
    return handles


def _title_legend(fig, title: str, handles: list, ncols: int = 3):
    """The figure title with the marker key under it, in one block above the panels.

    (A suptitle and an 'outside' figure legend would share the top margin side by side.)
    """
    leg = fig.legend(handles=handles, loc="outside upper center", ncols=ncols, frameon=False,
                     fontsize="small", title=title, title_fontsize="large")
    leg.set_gid("title_legend")
    return leg


def _floor_at_zero(ax) -> None:
    """Amplitude axes start at 0 when everything drawn is non-negative (markers sit there)."""
    hi = ax.get_ylim()[1]
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()
          if ln.get_gid() in ("highest_peak", "peaks")]
    ys = np.concatenate(ys) if ys else np.array([])
    ys = ys[np.isfinite(ys)]
    if ys.size == 0:
        ax.set_ylim(0.0, 1.0)
        ax.text(0.5, 0.5, "no computed points", transform=ax.transAxes, ha="center",
                va="center", color="0.5")
    elif ys.min() >= 0.0:
        ax.set_ylim(0.0, hi)


def _fit_y_to_xlim(ax, xlim: tuple[float, float]) -> None:
    """Autoscale y to the data inside xlim (matplotlib scales to all data)."""
    ys = []
    for ln in ax.get_lines():
        if ln.get_gid() not in ("highest_peak", "peaks", "orbit"):
            continue
        x, y = (np.asarray(v, float) for v in ln.get_data())
        keep = (x >= xlim[0]) & (x <= xlim[1]) & np.isfinite(y)
        ys.append(y[keep])
    ys = np.concatenate(ys) if ys else np.array([])
    if ys.size:
        lo, hi = float(ys.min()), float(ys.max())
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def _check_xlim(xlim) -> tuple[float, float] | None:
    if xlim is None:
        return None
    try:
        a, b = (float(v) for v in xlim)
    except (TypeError, ValueError):
        raise InputError(f"xlim must be two numbers (A, B), got {xlim!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise InputError(f"xlim must be two finite numbers A < B, got {xlim!r}")
    return a, b


def _sweep(source, kind: str) -> SweepData:
    sweep = source if isinstance(source, SweepData) else read_sweep(source)
    if sweep.sweep != kind:
        raise InputError(f"{sweep.path} is a {sweep.sweep or 'unknown'} sweep; "
                         f"this figure needs a {kind} sweep")
    return sweep


def _one_wob(sweep: SweepData, groups: Sequence[str] | None) -> list[SweepLine]:
    """The lines of one WOB: those named by ``groups``, else every line of the first WOB."""
    lines = sweep.select(groups)
    wobs = sorted({round(ln.wob_N, 6) for ln in lines})
    if groups and len(wobs) > 1:
        raise InputError(f"the groups given span {len(wobs)} WOB values "
                         f"({', '.join(ln.name for ln in lines)}); a length figure shows one WOB")
    first = lines[0].wob_N
    lines = [ln for ln in lines if math.isclose(ln.wob_N, first, rel_tol=1e-9)]
    ic_rank = {"restarted": 0, "followed": 1}
    return sorted(lines, key=lambda ln: (ic_rank.get(ln.ic, 2), ln.direction != "up"))


def _classes_present(lines: Iterable[SweepLine]) -> list[str]:
    """Classes of the good points of the classified lines, in CLASSES order (unknown last)."""
    found: set[str] = set()
    for ln in lines:
        if ln.classified:
            found.update(ln.classes())
    found.discard("")
    return [c for c in CLASSES if c in found] + sorted(found - set(CLASSES))


def _class_legend_handles(classes: Sequence[str], kind: str = "strip") -> list:
    """Legend keys of the classes: squares (the strip's cells) or dots (an orbit diagram's)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if kind == "strip":
        return [Patch(facecolor=class_color(c), edgecolor="none", label=c) for c in classes]
    return [Line2D([], [], linestyle="none", marker="o", markersize=5, markeredgewidth=0.0,
                   color=class_color(c), label=c) for c in classes]


def _strips_top(n: int) -> float:
    """The top of ``n`` class strips above a panel [points above its top]."""
    return STRIP_GAP + n * STRIP_HEIGHT + max(n - 1, 0) * STRIP_SPACE


def _points_above(ax):
    """y in points above the top of ``ax`` -> display (follows layout and dpi changes)."""
    from matplotlib.transforms import Affine2D, ScaledTranslation

    return (Affine2D().scale(1.0 / 72.0) + ax.get_figure(root=True).dpi_scale_trans
            + ScaledTranslation(0.0, 1.0, ax.transAxes))


def add_class_strips(ax, lines: Sequence[SweepLine], labels: Sequence[str] | None = None) -> list:
    """Thin strips above ``ax`` (sharing its x), one per classified line, stacked upwards: each
    point's cell coloured by its attractor class (:func:`plot_class_strip`).

    Lines without class variables are skipped. ``labels`` (one per line) are written small at
    the left of the strips.

    Returns:
        the strip Axes (child axes of ``ax``, gid ``"class_strip_axes"``), bottom one first.
    """
    labels = list(labels) if labels is not None else [""] * len(lines)
    strips = []
    for line, label in zip(lines, labels):
        if not line.classified:
            continue
        from matplotlib.transforms import blended_transform_factory

        bottom = STRIP_GAP + len(strips) * (STRIP_HEIGHT + STRIP_SPACE)
        sax = ax.inset_axes([0.0, bottom, 1.0, STRIP_HEIGHT], sharex=ax,
                            transform=blended_transform_factory(ax.transAxes, _points_above(ax)))
        sax.set_gid("class_strip_axes")
        sax.set_navigate(False)
        for spine in sax.spines.values():
            spine.set_linewidth(0.5)
            spine.set_color("0.4")
        plot_class_strip(sax, line)
        if label:
            sax.text(-0.006, 0.5, label, transform=sax.transAxes, ha="right", va="center",
                     fontsize="x-small", color="0.3")
        strips.append(sax)
    return strips


STRIP_FOOTER = "strip above each panel: attractor class per point"


# --- figures -------------------------------------------------------------------------------------

def figure_length(source, groups: Sequence[str] | None = None, *, all_peaks: bool = False,
                  xlim: tuple[float, float] | None = None, fig=None):
    """Figs 9, 12-14: axial and torsional peaks vs l_dp for one WOB.

    Rows: one per sweep line of that WOB, restarted (a, b) before followed (c, d); columns:
    highest x peak [mm] and highest phi_dot peak [rad/s]. Stick-slip and bit-bounce on the axis.

    Args:
        source: a sweep file path or :class:`SweepData` with ``sweep="length"``.
        groups: group names (or WOB prefixes such as ``"wob10000lbf"``) to draw; they must share
            one WOB. Default: every line of the first WOB in the file.
        all_peaks: every stored peak per point as dots, instead of the highest one.
        xlim: (l_dp min, l_dp max) [m].

    Returns:
        the Figure; its axes are ``fig.axes`` in reading order.
    """
    sweep = _sweep(source, "length")
    lines = _one_wob(sweep, groups)
    xlim = _check_xlim(xlim)
    fig = _new_figure(fig, (10.0, 2.9 * len(lines) + 1.3))
    axes = np.atleast_2d(fig.subplots(len(lines), 2, sharex=True, squeeze=False))
    letters = iter(LETTERS)
    for row, line in zip(axes, lines):
        for ax, quantity, what in zip(row, ("x", "phidot"), ("axial", "torsional")):
            plot_sweep_line(ax, line, quantity, all_peaks=all_peaks)
            ax.set_title(f"({next(letters)}) {what}, {line.describe()}", loc="left",
                         fontsize="medium")
            ax.set_ylabel((ALL_PEAKS_LABEL if all_peaks else PEAK_LABEL)[quantity])
            if xlim:
                ax.set_xlim(*xlim)
                _fit_y_to_xlim(ax, xlim)
            _floor_at_zero(ax)
            add_class_strips(ax, [line])
    for ax in axes[-1]:
        ax.set_xlabel(COORD_LABEL["l_dp"])
    classes = _classes_present(lines)
    _title_legend(fig, f"Drill-pipe length sweep, {_wob_text(lines[0])}",
                  _marker_legend_handles(any(ln.failed.any() for ln in lines))
                  + _class_legend_handles(classes), ncols=3 + len(classes))
    _add_footer(fig, sweep_footer(sweep, lines) + ([STRIP_FOOTER] if classes else []))
    return fig


def figure_enlargement(source, xlim: tuple[float, float], groups: Sequence[str] | None = None, *,
                       all_peaks: bool = False, fig=None):
    """Fig 10: the axial panel(s) of a length sweep enlarged over ``xlim`` = (A, B) [m].

    One panel per sweep line of the WOB (see :func:`figure_length` for ``groups``), y fitted to
    the points inside the range.
    """
    xlim = _check_xlim(xlim)
    if xlim is None:
        raise InputError("the enlargement figure needs an l_dp range (--xlim A:B)")
    sweep = _sweep(source, "length")
    lines = _one_wob(sweep, groups)
    fig = _new_figure(fig, (9.0, 2.8 * len(lines) + 1.3))
    axes = fig.subplots(len(lines), 1, sharex=True, squeeze=False)[:, 0]
    for letter, ax, line in zip(LETTERS, axes, lines):
        plot_sweep_line(ax, line, "x", all_peaks=all_peaks)
        ax.set_xlim(*xlim)
        _fit_y_to_xlim(ax, xlim)
        ax.set_title(f"({letter}) axial, {line.describe()}", loc="left", fontsize="medium")
        ax.set_ylabel((ALL_PEAKS_LABEL if all_peaks else PEAK_LABEL)["x"])
        add_class_strips(ax, [line])
    axes[-1].set_xlabel(COORD_LABEL["l_dp"])
    classes = _classes_present(lines)
    _title_legend(fig, f"Axial amplitude peaks, $l_{{dp}}$ from {xlim[0]:g} to {xlim[1]:g} m, "
                       f"{_wob_text(lines[0])}",
                  _marker_legend_handles(any(ln.failed.any() for ln in lines))
                  + _class_legend_handles(classes), ncols=3 + len(classes))
    _add_footer(fig, sweep_footer(sweep, lines) + ([STRIP_FOOTER] if classes else []))
    return fig


def figure_frequency(source, groups: Sequence[str] | None = None, *, all_peaks: bool = False,
                     xlim: tuple[float, float] | None = None, rpm_axis: bool = False,
                     ncols: int = 2, fig=None):
    """Fig 15: highest x peak vs omega_mr, one panel per WOB.

    Increasing speed: black solid, stick-slip / bit-bounce on the bottom axis; decreasing speed:
    red dashed, markers on the top axis.

    Args:
        source: a sweep file path or :class:`SweepData` with ``sweep="frequency"``.
        groups: group names or WOB prefixes (``"wob5000lbf"``); default: all lines.
        rpm_axis: add a secondary axis in RPM on top.
        ncols: panels per row (the grid is filled row by row in order of WOB).
    """
    sweep = _sweep(source, "frequency")
    lines = sweep.select(groups)
    xlim = _check_xlim(xlim)
    wobs: list[float] = []
    for ln in lines:
        if not any(math.isclose(ln.wob_N, w, rel_tol=1e-9) for w in wobs):
            wobs.append(ln.wob_N)
    wobs.sort()
    ncols = max(1, min(ncols, len(wobs)))
    nrows = math.ceil(len(wobs) / ncols)
    fig = _new_figure(fig, (5.0 * ncols, 2.8 * nrows + 1.4))
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    for ax in axes.ravel()[len(wobs):]:
        ax.remove()
    several_ic = len({ln.ic for ln in lines}) > 1
    for letter, ax, wob in zip(LETTERS, axes.ravel(), wobs):
        mine = sorted((ln for ln in lines if math.isclose(ln.wob_N, wob, rel_tol=1e-9)),
                      key=lambda ln: ln.direction != "up")
        for ln in mine:
            up = ln.direction != "down"
            style = UP_STYLE if up else DOWN_STYLE
            label = "increasing $\\omega_{mr}$" if up else "decreasing $\\omega_{mr}$"
            if several_ic:
                label += f" ({ln.ic})"
            plot_sweep_line(ax, ln, "x", all_peaks=all_peaks, markers="bottom" if up else "top",
                            label=label, **style)
        ax.set_title(f"({letter}) {_wob_text(mine[0])}", loc="left", fontsize="medium", pad=9)
        ax.set_ylabel((ALL_PEAKS_LABEL if all_peaks else PEAK_LABEL)["x"])
        if xlim:
            ax.set_xlim(*xlim)
            _fit_y_to_xlim(ax, xlim)
        _floor_at_zero(ax)
        strips = add_class_strips(ax, mine, [DIRECTION_ARROW[ln.direction != "down"]
                                             for ln in mine])
        if rpm_axis:
            sec = ax.secondary_xaxis("top", functions=(lambda w: w * RPM_PER_RAD_S,
                                                       lambda r: r / RPM_PER_RAD_S))
            if strips:  # above the strips
                sec.set_location(_strips_top(len(strips)) + 1.5, transform=_points_above(ax))
            sec.set_xlabel("[RPM]", fontsize="small")
    shown = axes.ravel()[:len(wobs)]
    for i, ax in enumerate(shown):
        if i + ncols >= len(shown):  # lowest panel of its column
            ax.xaxis.set_tick_params(labelbottom=True)
            ax.set_xlabel(COORD_LABEL["omega_mr"])
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], linewidth=1.0, label="increasing $\\omega_{mr}$ "
                      "(stick-slip / bit-bounce on the bottom axis)", **UP_STYLE),
               Line2D([], [], linewidth=1.0, label="decreasing $\\omega_{mr}$ "
                      "(on the top axis)", **DOWN_STYLE)]
    handles += _marker_legend_handles(any(ln.failed.any() for ln in lines))
    classes = _classes_present(lines)
    handles += _class_legend_handles(classes)
    _title_legend(fig, "Rotary-speed sweeps: axial amplitude peaks", handles, ncols=2)
    footer = sweep_footer(sweep, lines)
    if classes:
        footer.append(f"strips: attractor class per point, {DIRECTION_ARROW[True]} increasing "
                      f"(lower), {DIRECTION_ARROW[False]} decreasing speed (upper)")
    _add_footer(fig, footer)
    return fig


def _min_step(lines: Sequence[SweepLine]) -> float:
    """The smallest spacing between the distinct coordinate values of the lines (0 if one)."""
    c = np.unique(np.concatenate([ln.coord for ln in lines]))
    return float(np.diff(c).min()) if c.size > 1 else 0.0


def figure_orbit(source, groups: Sequence[str] | None = None, *, fig=None,
                 rpm_axis: bool = False, xlim: tuple[float, float] | None = None):
    """Orbit diagrams: the section points of each swept value against the swept parameter.

    The section is the bit passing a lobe (psi = 0 with phi_dot > 0, drillsweep.classify); a
    classified sweep stores the last points of each value's window, and all of them are drawn as
    small dots coloured by the value's attractor class (:data:`CLASS_COLORS`; the legend lists the
    classes present). Top row: x [mm]; bottom row: phi_dot [rad/s].

    A length sweep gets one column per sweep line of one WOB (``groups`` as for
    :func:`figure_length`); a frequency sweep one column per WOB (``groups`` as for
    :func:`figure_frequency`), where increasing speed is drawn as upward triangles a little left
    of each value and decreasing speed as downward triangles a little right of it
    (:data:`ORBIT_OFFSET` of the smallest step).

    Args:
        source: a sweep file path or :class:`SweepData` made with ``--classify``.
        rpm_axis: frequency sweeps: a secondary RPM axis on top.
        xlim: (lo, hi) of the swept parameter, l_dp [m] or omega_mr [rad/s].
    """
    sweep = source if isinstance(source, SweepData) else read_sweep(source)
    if sweep.sweep not in ("length", "frequency"):
        raise InputError(f"{sweep.path} is a {sweep.sweep or 'unknown'} sweep; the orbit figure "
                         "needs a length or frequency sweep")
    length = sweep.sweep == "length"
    if length and rpm_axis:
        raise InputError("the RPM axis (--rpm-axis) applies to frequency sweeps only")
    lines = _one_wob(sweep, groups) if length else sweep.select(groups)
    if not all(ln.classified for ln in lines):
        raise InputError(f"{_short(sweep.path)} holds no attractor classes (made without "
                         "--classify); rerun the sweep with --classify to draw its orbit diagram")
    xlim = _check_xlim(xlim)
    if length:
        columns = [[ln] for ln in lines]
        heads = [ln.describe() for ln in lines]
    else:
        wobs: list[float] = []
        for ln in lines:
            if not any(math.isclose(ln.wob_N, w, rel_tol=1e-9) for w in wobs):
                wobs.append(ln.wob_N)
        columns = [sorted((ln for ln in lines if math.isclose(ln.wob_N, w, rel_tol=1e-9)),
                          key=lambda ln: ln.direction != "up") for w in sorted(wobs)]
        heads = [_wob_text(col[0]) for col in columns]
    ncols = len(columns)
    fig = _new_figure(fig, (max(5.0 * ncols, 7.0), 6.9))
    axes = fig.subplots(2, ncols, sharex="col", squeeze=False)
    letters = iter(LETTERS)
    for row, (quantity, what) in enumerate((("x", "axial"), ("phi_dot", "torsional"))):
        for ax, col, head in zip(axes[row], columns, heads):
            delta = ORBIT_OFFSET * _min_step(col)
            for ln in col:
                if length:
                    plot_orbit(ax, ln, quantity)
                else:
                    up = ln.direction != "down"
                    marker, size = ORBIT_MARKERS["up" if up else "down"]
                    plot_orbit(ax, ln, quantity, offset=-delta if up else delta, marker=marker,
                               markersize=size)
            ax.set_title(f"({next(letters)}) {what}, {head}", loc="left", fontsize="medium")
            ax.set_ylabel(ORBIT_QUANTITY[quantity][2])
            if xlim:
                ax.set_xlim(*xlim)
                _fit_y_to_xlim(ax, xlim)
            if not any(ln.get_gid() == "orbit" for ln in ax.get_lines()):
                ax.text(0.5, 0.5, "no classified points", transform=ax.transAxes,
                        ha="center", va="center", color="0.5")
    for ax in axes[-1]:
        ax.set_xlabel(COORD_LABEL["l_dp" if length else "omega_mr"])
    if rpm_axis:
        for ax in axes[0]:
            sec = ax.secondary_xaxis("top", functions=(lambda w: w * RPM_PER_RAD_S,
                                                       lambda r: r / RPM_PER_RAD_S))
            sec.set_xlabel("[RPM]", fontsize="small")
    if not length:
        from matplotlib.lines import Line2D

        keys = [Line2D([], [], linestyle="none", marker=ORBIT_MARKERS[d][0], markersize=5,
                       markeredgewidth=0.0, color="0.3", label=text)
                for d, text in (("up", "increasing $\\omega_{mr}$ (left of each value)"),
                                ("down", "decreasing $\\omega_{mr}$ (right of each value)"))]
        axes[0, 0].legend(handles=keys, loc="best", fontsize="x-small", framealpha=0.8)
    classes = _classes_present(lines)
    title = ("Orbit diagram at the lobe-passage section, " + _wob_text(lines[0]) if length
             else "Orbit diagrams at the lobe-passage section: rotary-speed sweeps")
    _title_legend(fig, title, _class_legend_handles(classes, kind="dots"),
                  ncols=max(len(classes), 1))
    kept = int(np.asarray(lines[0].var("section_points")).shape[1])
    footer = sweep_footer(sweep, lines)
    footer.insert(-1, f"section psi = 0, phi_dot > 0: the last {kept} passages of each window")
    _add_footer(fig, footer)
    return fig


#: Label of a frequency line's class strip: increasing (True) or decreasing (False) speed.
DIRECTION_ARROW = {True: "→", False: "←"}


SCENARIO_LAYOUT = (("x", "phi"), ("x_dot", "twist"), ("gap", "phi_dot"))


def figure_scenario(source, group: str = "/", *, tlim: tuple[float, float] | None = None,
                    fig=None):
    """Figs 2-8 for one trajectory: phase portraits on top, time histories below.

    ``source``: a trajectory file (``simulate --save``), a :class:`TrajectoryData`, or a simulate
    ``Result`` with a trajectory (``simulate(..., sample_dt=1e-3)``), drawn without a file.

    Top row: (a) axial phase portrait x-x_dot, (b) torsional phi_mr - phi vs phi_dot, over the
    analysis window t >= transient. Below, left (axial): x with ±s_0, x_dot, and the
    penetration g = x - s_0 sin(n_b phi) (contact for g > 0, bit-bounce where g < 0); right
    (torsional): phi and phi_mr, phi_mr - phi, phi_dot. ``tlim`` = (t0, t1) [s] limits the time
    histories (default: the analysis window).
    """
    traj = _as_trajectory(source) or read_trajectory(source, group)
    tlim = _check_xlim(tlim)
    if not traj.window().any():
        raise InputError(f"{traj.source} has no samples in the analysis window "
                         f"t >= {traj.transient:g} s")
    if tlim is not None and not traj.window(tlim).any():
        raise InputError(f"{traj.source} has no samples in {tlim[0]:g} <= t <= {tlim[1]:g} s "
                         f"(samples span {traj.t[0]:g} to {traj.t[-1]:g} s)")
    fig = _new_figure(fig, (10.0, 11.5))
    gs = fig.add_gridspec(4, 2, height_ratios=(1.7, 1.0, 1.0, 1.0))
    letters = iter(LETTERS)
    for col, plane in enumerate(("axial", "torsional")):
        ax = fig.add_subplot(gs[0, col])
        plot_phase_portrait(ax, traj, plane)
        ax.set_title(f"({next(letters)}) {plane} phase portrait, "
                     f"t ≥ {traj.transient:g} s", loc="left", fontsize="medium")
    window = tlim if tlim is not None else (traj.transient, float(traj.t[-1]))
    first = None
    for row, pair in enumerate(SCENARIO_LAYOUT, start=1):
        for col, var in enumerate(pair):
            ax = fig.add_subplot(gs[row, col], sharex=first)
            first = first or ax
            plot_time_history(ax, traj, var, tlim=window)
            if row < len(SCENARIO_LAYOUT):
                ax.set_xlabel("")
                ax.tick_params(labelbottom=False)
            ax.set_title(f"({next(letters)})", loc="left", fontsize="medium")
    title = f"Scenario {traj.attrs.get('scenario', '?')}"
    extra = ", ".join(t for t in (_params_text(traj), _regime_text(traj)) if t)
    fig.suptitle(f"{title}: {extra}" if extra else title)
    _add_footer(fig, trajectory_footer(traj))
    return fig


_RUN_COLORS = ("black", "tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange")


def figure_attractors(sources, groups: Sequence[str] | None = None, *, overlay: bool = False,
                      fig=None):
    """Fig 11: axial and torsional phase portraits of runs from different initial states.

    Args:
        sources: an attractors file (runs in groups ``ic0``, ``ic1``, ...), one or more
            trajectory files, or in memory: a :class:`TrajectoryData` or simulate ``Result``
            (with a trajectory), or a list of them.
        groups: runs of an attractors file to draw (default all).
        overlay: draw all runs in one row of two panels, one colour per run, instead of one row
            per run.
    """
    one = _as_trajectory(sources)
    many = ([_as_trajectory(s) for s in sources] if isinstance(sources, (list, tuple)) and sources
            else [])
    if one is not None:
        runs = [one]
    elif many and all(r is not None for r in many):
        runs = many
    else:
        runs = read_runs(sources, groups)
    nrows = 1 if overlay else len(runs)
    fig = _new_figure(fig, (10.0, (4.6 if overlay else 3.4 * nrows) + 1.3))
    axes = fig.subplots(nrows, 2, squeeze=False)
    letters = iter(LETTERS)
    for i, run in enumerate(runs):
        row = axes[0] if overlay else axes[i]
        color = _RUN_COLORS[i % len(_RUN_COLORS)] if overlay else "black"
        for ax, plane in zip(row, ("axial", "torsional")):
            plot_phase_portrait(ax, run, plane, color=color, label=run.label,
                                alpha=0.8 if overlay else 1.0, surface=(i == 0 or not overlay))
            if not overlay:
                ax.set_title(f"({next(letters)}) {plane}, {run.label}", loc="left",
                             fontsize="medium")
    if overlay:
        for ax, plane in zip(axes[0], ("axial", "torsional")):
            ax.set_title(f"({next(letters)}) {plane}", loc="left", fontsize="medium")
        axes[0, 0].legend(fontsize="small", loc="best")
    same = len({json.dumps(r.params, sort_keys=True) for r in runs}) == 1
    head = _params_text(runs[0])
    fig.suptitle("Coexisting attractors" + (f" at {head}" if head else "") +
                 ("" if same else " (the runs have different parameters!)"))
    footer = [_short(r.source) for r in runs] + [f"materials {runs[0].attrs.get('materials', '?')}",
                                         _window_text(runs[0].attrs)]
    _add_footer(fig, footer)
    return fig


# --- grids: map, basins, fractions (drillsweep.grid) -------------------------------------------
#
# A grid file (``kind="sweep"``, ``sweep`` one of :data:`GRID_SWEEPS`) holds one 2-D group named
# like its sweep; its two dimensions are the axes of ``axes_json`` (parameters, state components
# or ``sample``), with ``wob_lbf`` / ``rpm`` beside ``F_b`` / ``omega_mr``. Basins and fractions
# files add a ``catalogue`` group (drillsweep.catalogue), filled once every point is done.

#: The ``sweep`` values of grid files, each drawn by the figure of the same name.
GRID_SWEEPS = ("map", "basins", "fractions")
#: Regime codes of a map (store.REGIME_MEANINGS without not_computed): name and colour. Stick-slip
#: and bit-bounce take the colours of their markers in the sweep figures.
REGIMES = (("normal", "#F3EDC8"), ("stick-slip", STICK_COLOR), ("bit-bounce", BOUNCE_COLOR),
           ("stick-slip + bit-bounce", "tab:purple"))
#: Cells without a result: failed (status > 0), not computed (done 0), not catalogued (label -2).
NO_RESULT_STYLE = {
    "failed": {"facecolor": "0.62", "edgecolor": "0.25", "hatch": "xxx", "label": "failed"},
    "not_done": {"facecolor": "0.86", "edgecolor": "0.86", "hatch": "", "label": "not computed"},
    "not_catalogued": {"facecolor": "0.75", "edgecolor": "0.4", "hatch": "...",
                       "label": "not catalogued (catalogue full)"},
}
#: Severity levels contoured on maps (those inside the data's range are drawn).
SEVERITY_LEVELS = (0.5, 1.0, 1.5, 2.0)
#: Quantities a map can be coloured by.
MAP_QUANTITIES = ("regime", "severity", "attractor_class")
#: Axis dimension -> (factor SI -> plot units, label), for dimensions without a shown coordinate.
GRID_LABEL = {
    "x": (MM_PER_M, r"initial axial displacement $x(0)$ [mm]"),
    "x_dot": (MM_PER_M, r"initial axial velocity $\dot x(0)$ [mm/s]"),
    "phi": (1.0, r"initial bit angle $\phi(0)$ [rad]"),
    "phi_dot": (1.0, r"initial bit speed $\dot\phi(0)$ [rad/s]"),
    "l_dp": (1.0, COORD_LABEL["l_dp"]),
    "omega_mr": (1.0, COORD_LABEL["omega_mr"]),
    "F_b": (1.0e-3, r"weight on bit $F_b$ [kN]"),
}
#: Shown (auxiliary) coordinate -> label.
SHOWN_LABEL = {"wob_lbf": "weight on bit WOB [lbf]", "rpm": r"rotary speed $\omega_{mr}$ [RPM]"}
NOT_CATALOGUED = ("{path} is a {sweep} file whose attractors are not catalogued yet "
                  "(resume it or merge its shards)")


@dataclass(frozen=True)
class GridAxis:
    """One axis of a grid: its dimension (``F_b``, ``x``, ``sample``, ...) in SI and, for WOB and
    rotary speed, the values in the unit typed (``wob_lbf`` [lbf], ``rpm``)."""

    name: str                      # as typed: wob, rpm, x_dot, l_dp, sample, ...
    dimension: str                 # the dimension scale
    unit: str                      # SI unit of values
    values: np.ndarray
    long_name: str = ""
    shown_name: str = ""
    shown_values: np.ndarray | None = field(default=None, repr=False)

    @property
    def plot_values(self) -> np.ndarray:
        """The values drawn: the shown coordinate if there is one, else SI (x, x_dot in mm)."""
        if self.shown_values is not None:
            return np.asarray(self.shown_values, dtype=float)
        return np.asarray(self.values, dtype=float) * GRID_LABEL.get(self.dimension, (1.0,))[0]

    @property
    def label(self) -> str:
        if self.shown_values is not None:
            return SHOWN_LABEL.get(self.shown_name, self.shown_name)
        if self.dimension in GRID_LABEL:
            return GRID_LABEL[self.dimension][1]
        return f"{self.long_name or self.dimension} {self.dimension} [{self.unit or '1'}]"

    def text(self, value: float) -> str:
        """'l_dp = 2700 m', 'rpm = 80'."""
        if self.shown_values is not None:
            return f"{value:g} {self.shown_name.replace('wob_', '')}".replace("rpm", "RPM")
        return f"{self.dimension} = {value:g} {self.unit}"


@dataclass(frozen=True)
class AttractorCatalogue:
    """The ``catalogue`` group of a basins or fractions file (drillsweep.catalogue).

    ``n_attractors`` is how many attractors were found (-1: not catalogued yet; it may exceed the
    catalogue's size, the rest being labelled -2); ``data`` holds the per-entry variables of the
    first :attr:`n` entries; ``fraction`` is (n,) for basins or (parameter, n) for fractions.
    """

    n_attractors: int
    data: dict = field(repr=False)
    fraction: np.ndarray = field(repr=False)
    class_names: tuple = CLASSES
    size: int = 0

    @property
    def n(self) -> int:
        """Entries held (and drawn)."""
        return max(min(self.n_attractors, self.size), 0)

    def describe(self, e: int) -> str:
        """'chaotic, stick-slip + bit-bounce', 'periodic (period 2), normal'."""
        code = int(self.data["attractor_class"][e])
        name = self.class_names[code] if 0 <= code < len(self.class_names) else "?"
        period = int(self.data["period"][e]) if "period" in self.data else 0
        if name == "periodic" and period > 0:
            name += f" (period {period})"
        flags = [text for key, text in (("stick_slip", "stick-slip"), ("bit_bounce", "bit-bounce"))
                 if int(self.data[key][e]) == 1]
        return f"{name}, {' + '.join(flags) or 'normal'}"

    def label(self, e: int, share: float | None = None) -> str:
        """'A0: chaotic, stick-slip + bit-bounce' (+ ', 41 %' with a share)."""
        text = f"A{e}: {self.describe(e)}"
        return text if share is None else f"{text}, {100.0 * share:.0f} %"


@dataclass(frozen=True)
class GridData(_PointVariables):
    """A map, basins or fractions file: its root attributes, two axes, the per-point variables
    (shape (n0, n1), SI) and, for basins and fractions, the attractor catalogue."""

    path: str
    attrs: dict
    group: str
    gattrs: dict
    axes: tuple
    data: dict = field(repr=False)
    catalogue: AttractorCatalogue | None = None
    class_names: tuple = CLASSES

    @property
    def sweep(self) -> str:
        return str(self.attrs.get("sweep", ""))

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.axes[0].values), len(self.axes[1].values)

    @property
    def params(self) -> dict:
        return _json_attr(self.attrs, "params_json")

    def _where(self) -> str:
        return f"{_short(self.path)} group {self.group!r}"

    @property
    def failed(self) -> np.ndarray:
        return (self.var("done") == 1) & (self.var("status") > 0)

    @property
    def not_done(self) -> np.ndarray:
        return self.var("done") != 1

    @property
    def analysed(self) -> bool:
        """Whether the attractors are catalogued (basins and fractions files)."""
        return (self.catalogue is not None and self.catalogue.n_attractors >= 0
                and int(self.attrs.get("analysed", 0) or 0) == 1)

    def require_catalogue(self) -> AttractorCatalogue:
        if not self.analysed:
            raise InputError(NOT_CATALOGUED.format(path=_short(self.path), sweep=self.sweep))
        return self.catalogue


def _meaning_names(ds) -> tuple[str, ...]:
    """Class names of codes 0, 1, ... from flag_values / flag_meanings; a catalogue's
    attractor_class carries only flag_meanings, starting at -1 with ``not_computed``."""
    if "flag_values" in ds.attrs:
        return _class_names(ds)
    meanings = str(_plain(ds.attrs.get("flag_meanings", ""))).split()
    if meanings and meanings[0] == "not_computed":
        return tuple(meanings[1:])
    return CLASSES


def _aux_of(g, dimension: str) -> tuple[str, np.ndarray | None]:
    """The auxiliary coordinate attached along ``dimension`` (wob_lbf, rpm), if any."""
    for name in g:
        ds = g[name]
        if (not hasattr(ds, "shape") or ds.ndim != 1 or name == dimension
                or ds.attrs.get("CLASS") is not None):
            continue
        scales = [s.name.rsplit("/", 1)[-1] for s in ds.dims[0].values()]
        if dimension in scales:
            return name, np.asarray(ds[()], dtype=float)
    return "", None


def read_grid(path: str | os.PathLike) -> GridData:
    """Read a map, basins or fractions file (its grid group and catalogue) into memory.

    Only the per-point scalars (shape (n0, n1)) are read, not the peaks or section points.
    """
    with _open(path) as f:
        attrs = _attrs(f)
        sweep = str(attrs.get("sweep", ""))
        if attrs.get("kind") != "sweep" or sweep not in GRID_SWEEPS:
            what = f"{sweep} sweep" if attrs.get("kind") == "sweep" else f"{attrs.get('kind')} file"
            raise InputError(f"{path} is a {what}, not a map, basins or fractions grid")
        names = _group_order(f)
        group = sweep if sweep in f else (names[0] if names else "")
        if not group or "axes_json" not in f[group].attrs:
            raise InputError(f"{path} has no {sweep} group with axes_json")
        g = f[group]
        try:
            specs = json.loads(str(_plain(g.attrs["axes_json"])))
            axes = []
            for a in specs:
                scale = g[a["dimension"]]
                aux, shown = _aux_of(g, a["dimension"])
                axes.append(GridAxis(str(a["name"]), str(a["dimension"]), str(a.get("unit", "")),
                                     np.asarray(scale[()], dtype=float),
                                     str(_plain(scale.attrs.get("long_name", ""))), aux, shown))
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f"{path}: malformed axes of group {group!r} ({exc})") from None
        if len(axes) != 2:
            raise InputError(f"{path}: group {group!r} has {len(axes)} axes, expected two")
        shape = (axes[0].values.size, axes[1].values.size)
        data = {k: g[k][()] for k in g if hasattr(g[k], "shape") and g[k].shape == shape}
        classes = _meaning_names(g["attractor_class"]) if "attractor_class" in g else CLASSES
        cat = None
        if "catalogue" in f:
            c = f["catalogue"]
            size = int(c["attractor"].shape[0])
            n_att = int(_plain(c.attrs.get("n_attractors", -1)))
            n = max(min(n_att, size), 0)
            entries = {k: c[k][()][:n] for k in c if hasattr(c[k], "shape") and c[k].ndim == 1
                       and c[k].shape[0] == size and k != "attractor"}
            fraction = np.asarray(c["fraction"][()], dtype=float)[..., :n]
            names_c = (_meaning_names(c["attractor_class"]) if "attractor_class" in c
                       else CLASSES)
            cat = AttractorCatalogue(n_att, entries, fraction, names_c, size)
        gattrs = _attrs(g)
    return GridData(str(path), attrs, group, gattrs, tuple(axes), data, cat, classes)


def _grid(source, sweep: str) -> GridData:
    grid = source if isinstance(source, GridData) else read_grid(source)
    if grid.sweep != sweep:
        raise InputError(f"{_short(grid.path)} is a {grid.sweep} grid; the {sweep} figure needs "
                         f"a {sweep} file (drillsweep {sweep})")
    return grid


#: Attractor colours: the dark then the light tab20 hues (no greys: grey means no result), then
#: tab20b and tab20c by shade; :func:`attractor_colors`.
def _palette() -> list[str]:
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    t20 = [to_hex(c) for c in colormaps["tab20"].colors]
    dark = [c for i, c in enumerate(t20[0::2]) if i != 7]
    light = [c for i, c in enumerate(t20[1::2]) if i != 7]
    b = [to_hex(c) for c in colormaps["tab20b"].colors]
    c = [to_hex(c) for c in colormaps["tab20c"].colors][:16]
    return (dark + light + [b[4 * h + s] for s in range(4) for h in range(5)]
            + [c[4 * h + s] for s in range(4) for h in range(4)])


def attractor_colors(n: int) -> list[str]:
    """One distinct colour per catalogue entry 0 .. n-1, shared by the basins and fractions
    figures: entry e takes the e-th colour of a fixed palette (tab10's hues without grey, their
    light tab20 partners, then tab20b and tab20c), so the same number has the same colour in
    every figure; beyond the palette's 54 colours, n evenly spaced hues."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    palette = _palette()
    if n <= len(palette):
        return palette[:n]
    return [to_hex(colormaps["hsv"](k / n)) for k in range(n)]


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around the values of an axis (midway between neighbours)."""
    v = np.asarray(values, dtype=float)
    left, right = _cell_edges(v)
    return np.append(left, right[-1])


def _grid_mesh(ax, grid: GridData, values: np.ndarray, show: np.ndarray, *, gid: str,
               extra_bad: Mapping[str, np.ndarray] | None = None, **mesh_kw) -> dict:
    """pcolormesh of ``values`` on the cell edges (x: second axis, y: first), cells outside
    ``show`` left out; failed and not-computed cells (and ``extra_bad``: name -> mask) drawn
    over them in the :data:`NO_RESULT_STYLE`. Sets the axis labels."""
    from matplotlib.collections import PolyCollection

    xe, ye = _edges(grid.axes[1].plot_values), _edges(grid.axes[0].plot_values)
    out: dict = {}
    out["mesh"] = ax.pcolormesh(xe, ye, np.ma.masked_where(~show, values), gid=gid, **mesh_kw)
    bad = {"failed": grid.failed, "not_done": grid.not_done} | dict(extra_bad or {})
    for name, mask in bad.items():
        i, j = np.nonzero(mask)
        if i.size == 0:
            continue
        verts = [[(xe[b], ye[a]), (xe[b + 1], ye[a]), (xe[b + 1], ye[a + 1]), (xe[b], ye[a + 1])]
                 for a, b in zip(i, j)]
        style = dict(NO_RESULT_STYLE[name])
        out[name] = PolyCollection(verts, gid=name, linewidths=0.0, **style)
        ax.add_collection(out[name], autolim=False)
    ax.set_xlim(xe.min(), xe.max())
    ax.set_ylim(ye.min(), ye.max())
    ax.set_xlabel(grid.axes[1].label)
    ax.set_ylabel(grid.axes[0].label)
    return out


def _no_result_handles(drawn: Mapping[str, object]) -> list:
    from matplotlib.patches import Patch

    return [Patch(**NO_RESULT_STYLE[k]) for k in NO_RESULT_STYLE if k in drawn]


def plot_map(ax, grid: GridData, quantity: str = "regime", *, contours: bool = True) -> dict:
    """A map's cells coloured by ``quantity``, with labelled severity contours.

    ``"regime"``: the four :data:`REGIMES` colours (normal, stick-slip, bit-bounce, both);
    ``"severity"``: (phidot_max - phidot_min) / (2 omega_mr) on viridis; ``"attractor_class"``:
    the :data:`CLASS_COLORS`. Failed cells are hatched grey, cells not computed light grey.
    ``contours``: severity contours at the :data:`SEVERITY_LEVELS` inside the data's range.

    Returns:
        ``{"mesh": QuadMesh, "severity": ContourSet or None, "handles": legend keys,
        "failed"/"not_done": PolyCollection where present}``.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity {quantity!r} (known: {', '.join(MAP_QUANTITIES)})")
    ok = grid.ok
    if quantity == "regime":
        values = np.asarray(grid.var("regime"), dtype=int)
        show = ok & (values >= 0) & (values < len(REGIMES))
        cmap = ListedColormap([c for _, c in REGIMES])
        norm = BoundaryNorm(np.arange(len(REGIMES) + 1) - 0.5, len(REGIMES))
        out = _grid_mesh(ax, grid, values, show, gid="regime", cmap=cmap, norm=norm)
        handles = [Patch(facecolor=c, edgecolor="0.5", linewidth=0.5, label=n)
                   for n, c in REGIMES]
    elif quantity == "attractor_class":
        values = np.asarray(grid.var("attractor_class"), dtype=int)
        names = list(grid.class_names)
        show = ok & (values >= 0) & (values < len(names))
        cmap = ListedColormap([class_color(n) for n in names])
        norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
        out = _grid_mesh(ax, grid, values, show, gid="attractor_class", cmap=cmap, norm=norm)
        present = [names[c] for c in sorted(set(values[show].tolist()))]
        handles = [Patch(facecolor=class_color(n), edgecolor="none", label=n) for n in present]
    else:
        values = np.asarray(grid.var("severity"), dtype=float)
        show = ok & np.isfinite(values)
        out = _grid_mesh(ax, grid, values, show, gid="severity_mesh", cmap="viridis",
                         vmin=0.0, vmax=max(float(np.nanmax(np.where(show, values, 0.0))), 1.0))
        handles = []
    out["severity"] = plot_severity_contours(ax, grid) if contours else None
    if out["severity"] is not None:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="black", linewidth=0.8,
                              label="severity contours (levels on the lines)"))
    out["handles"] = handles + _no_result_handles(out)
    return out


def plot_severity_contours(ax, grid: GridData, levels: Sequence[float] = SEVERITY_LEVELS):
    """Labelled contours of a map's severity at the ``levels`` inside its range (over the good
    points); None where there is none to draw (fewer than 2 x 2 points, or no level inside)."""
    sev = np.where(grid.ok, np.asarray(grid.var("severity"), dtype=float), np.nan)
    if min(grid.shape) < 2 or not np.isfinite(sev).any():
        return None
    lo, hi = float(np.nanmin(sev)), float(np.nanmax(sev))
    inside = [lv for lv in levels if lo < lv < hi]
    if not inside:
        return None
    cs = ax.contour(grid.axes[1].plot_values, grid.axes[0].plot_values,
                    np.ma.masked_invalid(sev), levels=inside, colors="black", linewidths=0.8)
    cs.set_gid("severity")
    ax.clabel(cs, fmt="%g", fontsize="x-small", inline=True)
    return cs


def plot_basins(ax, grid: GridData, *, zero_marker: bool = True) -> dict:
    """The basin map: each start's cell in the colour of the attractor it reached
    (:func:`attractor_colors`), failed starts hatched grey, uncatalogued ones dotted; a star at
    the zero initial state when it lies inside the grid.

    Returns:
        ``{"mesh": QuadMesh, "handles": legend keys, "zero_start": Line2D or None, ...}``.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    cat = grid.require_catalogue()
    labels = np.asarray(grid.var("attractor"), dtype=int)
    n = cat.n
    colors = attractor_colors(max(n, 1))
    show = grid.ok & (labels >= 0) & (labels < n)
    out = _grid_mesh(ax, grid, labels, show, gid="attractor", cmap=ListedColormap(colors),
                     norm=BoundaryNorm(np.arange(len(colors) + 1) - 0.5, len(colors)),
                     extra_bad={"not_catalogued": grid.ok & (labels == -2)})
    share = np.ravel(cat.fraction)
    out["handles"] = [Patch(facecolor=colors[e], edgecolor="none",
                            label=cat.label(e, float(share[e]) if e < share.size else None))
                      for e in range(n)] + _no_result_handles(out)
    out["zero_start"] = None
    if zero_marker and _zero_start_inside(grid):
        (out["zero_start"],) = ax.plot([0.0], [0.0], linestyle="none", marker="*",
                                       markersize=11, markerfacecolor="white",
                                       markeredgecolor="black", markeredgewidth=0.9,
                                       gid="zero_start", label="zero initial state", zorder=6)
        out["handles"].append(out["zero_start"])
    return out


def _zero_start_inside(grid: GridData) -> bool:
    """Whether the zero state is a point of the basins plane: the components that are not axes
    start at 0, and 0 lies within both axes' cells."""
    from .grid import STATE_COMPONENTS

    state = [float(v) for v in np.ravel(grid.attrs.get("initial_state", [0.0] * 4))]
    dims = [ax.dimension for ax in grid.axes]
    if len(state) != 4 or any(state[c] != 0.0 for c, comp in enumerate(STATE_COMPONENTS)
                              if comp not in dims):
        return False
    for ax in grid.axes:
        e = _edges(ax.plot_values)
        if not e.min() <= 0.0 <= e.max():
            return False
    return True


def plot_fractions(ax, grid: GridData) -> dict:
    """Stacked bands of each attractor's fraction of the random starts against the parameter,
    one colour per attractor (:func:`attractor_colors`), y from 0 to 1. Parameter values with
    no good start get a grey band.

    Returns:
        ``{"bands": [PolyCollection per attractor], "x": parameter values drawn,
        "fraction": (n_values, n_attractors), "handles": legend keys, "no_result": [...]}``.
    """
    from matplotlib.patches import Patch

    cat = grid.require_catalogue()
    axis = grid.axes[0]
    x = axis.plot_values
    frac = np.nan_to_num(np.asarray(cat.fraction, dtype=float).reshape(x.size, -1), nan=0.0)
    order = np.argsort(x, kind="stable")
    n = cat.n
    colors = attractor_colors(max(n, 1))
    out: dict = {"x": x[order], "fraction": frac[order], "no_result": []}
    if n:
        out["bands"] = ax.stackplot(x[order], frac[order].T, colors=colors[:n],
                                    labels=[cat.label(e) for e in range(n)], linewidth=0.0)
        for e, band in enumerate(out["bands"]):
            band.set_gid(f"fraction_A{e}")
    else:
        out["bands"] = []
    good = grid.ok.any(axis=1)
    edges = _edges(x)
    for i in np.flatnonzero(~good):
        lo, hi = sorted((edges[i], edges[i + 1]))
        out["no_result"].append(ax.axvspan(lo, hi, gid="no_result", **{
            k: v for k, v in NO_RESULT_STYLE["failed"].items() if k != "label"}))
    ax.set_ylim(0.0, 1.0)
    if x.size > 1:
        ax.set_xlim(float(x.min()), float(x.max()))
    ax.set_xlabel(axis.label)
    ax.set_ylabel("fraction of the random starts")
    out["handles"] = [Patch(facecolor=colors[e], edgecolor="none", label=cat.label(e))
                      for e in range(n)]
    if out["no_result"]:
        out["handles"].append(Patch(facecolor=NO_RESULT_STYLE["failed"]["facecolor"],
                                    edgecolor=NO_RESULT_STYLE["failed"]["edgecolor"],
                                    hatch=NO_RESULT_STYLE["failed"]["hatch"],
                                    label="no good start"))
    return out


def _grid_title(grid: GridData, what: str) -> str:
    """'<what>, scenario frequency-sweep, l_dp = 4000 m' (the fixed parameters that are not axes)."""
    p = grid.params
    dims = {ax.dimension for ax in grid.axes}
    parts = [f"scenario {grid.attrs.get('scenario') or '?'}"]
    if "F_b" in p and "F_b" not in dims:
        parts.append(f"WOB {p['F_b'] / N_PER_LBF:,.0f} lbf")
    if "omega_mr" in p and "omega_mr" not in dims:
        parts.append(f"$\\omega_{{mr}}$ = {p['omega_mr']:.4g} rad/s")
    if "l_dp" in p and "l_dp" not in dims:
        parts.append(f"$l_{{dp}}$ = {p['l_dp']:g} m")
    return f"{what}, " + ", ".join(parts)


def grid_footer(grid: GridData) -> list[str]:
    a = grid.attrs
    n0, n1 = grid.shape
    counts = f"{int(grid.ok.sum())} of {n0 * n1} points computed"
    if grid.failed.any():
        counts += f", {int(grid.failed.sum())} failed"
    if grid.not_done.any():
        counts += f", {int(grid.not_done.sum())} not computed"
    parts = [_short(grid.path), f"{grid.sweep} grid {n0} x {n1} ({grid.axes[0].name} x "
             f"{grid.axes[1].name})", f"materials {a.get('materials', '?')}", _window_text(a),
             _tolerance_text(a), counts]
    if grid.analysed:
        parts.append(f"{grid.catalogue.n_attractors} attractor(s) catalogued, matching "
                     f"tolerance {float(a.get('match_tolerance', math.nan)):g} (periodic), "
                     f"{float(a.get('match_tolerance_loose', math.nan)):g} (others)")
    return parts


def _side_legend(ax, handles: list, title: str = "", per_column: int = 26):
    """The key to the right of the panel (the layout engine keeps room for it), in as many
    columns as it needs."""
    if not handles:
        return None
    leg = ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                    borderaxespad=0.0, frameon=False, fontsize="small",
                    ncols=max(1, math.ceil(len(handles) / per_column)), title=title or None,
                    title_fontsize="small", alignment="left")
    leg.set_gid("grid_legend")
    return leg


def figure_map(source, *, quantity: str = "regime", fig=None):
    """The regime map of a ``map`` file: WOB (y) against rotary speed (x), or any two parameters
    (y: the first axis, x: the second), in the unit typed (lbf, RPM) where the file has it.

    Cells are coloured by ``quantity``: ``"regime"`` (normal / stick-slip / bit-bounce / both,
    :data:`REGIMES`), ``"severity"`` (with a colour bar) or ``"attractor_class"``; failed points
    are hatched grey, points not computed light grey; labelled contours of the stick-slip
    severity (phidot_max - phidot_min) / (2 omega_mr) at 0.5, 1, 1.5, 2 where present.

    Args:
        source: a map file path or :class:`GridData` (:func:`read_grid`).
    """
    grid = _grid(source, "map")
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity {quantity!r} (known: {', '.join(MAP_QUANTITIES)})")
    fig = _new_figure(fig, (9.0, 6.0))
    ax = fig.add_subplot()
    drawn = plot_map(ax, grid, quantity)
    what = {"regime": "Regime map", "severity": "Stick-slip severity map",
            "attractor_class": "Attractor classes"}[quantity]
    fig.suptitle(_grid_title(grid, what), fontsize="large")
    if quantity == "severity":
        cb = fig.colorbar(drawn["mesh"], ax=ax)
        cb.set_label(r"stick-slip severity $(\dot\phi_{max}-\dot\phi_{min})/(2\omega_{mr})$")
        if drawn["handles"]:
            ax.legend(handles=drawn["handles"], loc="best", fontsize="small",
                      framealpha=0.85).set_gid("grid_legend")
    else:
        _side_legend(ax, drawn["handles"], "regime" if quantity == "regime" else "class")
    _add_footer(fig, grid_footer(grid))
    return fig


def figure_basins(source, *, fig=None):
    """The basins of attraction of a ``basins`` file: each start of the grid of two initial-state
    components coloured by the attractor it reached (one colour per catalogue entry, the key
    'A0: chaotic, stick-slip + bit-bounce, 41 %' giving each entry's class, flags and basin
    fraction); failed starts hatched grey; a star at the zero initial state if inside the grid.

    Args:
        source: a basins file path or :class:`GridData` (:func:`read_grid`), catalogued.
    """
    grid = _grid(source, "basins")
    return _catalogue_figure(grid, fig, (10.0, 6.0), plot_basins, "Basins of attraction",
                             "attractor: class, flags, basin fraction", _other_components(grid))


def _other_components(grid: GridData) -> str:
    """'phi(0) = 0 rad, phi_dot(0) = 0 rad/s at every start': the components that are not axes."""
    from .grid import STATE_COMPONENTS, STATE_UNITS

    state = [float(v) for v in np.ravel(grid.attrs.get("initial_state", []))]
    dims = {ax.dimension for ax in grid.axes}
    if len(state) != 4:
        return ""
    parts = [f"{c}(0) = {v:g} {STATE_UNITS[c]}" for c, v in zip(STATE_COMPONENTS, state)
             if c not in dims]
    return ", ".join(parts) + " at every start"


def figure_fractions(source, *, fig=None):
    """The attractor fractions of a ``fractions`` file: stacked bands of each catalogued
    attractor's share of the random starts against the parameter, in the colours of
    :func:`attractor_colors` (as in the basins figure), y from 0 to 1.

    Args:
        source: a fractions file path or :class:`GridData` (:func:`read_grid`), catalogued.
    """
    grid = _grid(source, "fractions")
    starts = (f"{grid.shape[1]} random starts per value (seed {grid.attrs.get('seed', '?')}), "
              "the same at every value")
    return _catalogue_figure(grid, fig, (10.0, 5.5), plot_fractions, "Attractor fractions",
                             "attractor: class, flags", starts)


def _catalogue_figure(grid: GridData, fig, size, draw, title: str, key: str, note: str):
    """The figure of a catalogued grid: ``draw(ax, grid)`` on one panel, the title above, the
    key beside it, the footer with ``note`` before its last line."""
    grid.require_catalogue()
    fig = _new_figure(fig, size)
    ax = fig.add_subplot()
    drawn = draw(ax, grid)
    fig.suptitle(_grid_title(grid, title), fontsize="large")
    _side_legend(ax, drawn["handles"], key)
    footer = grid_footer(grid)
    footer.insert(-1, note)
    _add_footer(fig, footer)
    return fig


def natural_figure(kind: str, sweep: str = "") -> str:
    """The figure kind a file of this ``kind`` (and ``sweep``) is drawn as by default."""
    if kind == "trajectory":
        return "scenario"
    if kind == "attractors":
        return "attractors"
    if kind == "branch":
        return "branch"
    if kind == "sweep":
        if sweep in ("length", "frequency") or sweep in GRID_SWEEPS:
            return sweep
        raise InputError(f"sweep file with unknown sweep={sweep!r} (expected length, frequency, "
                         f"{', '.join(GRID_SWEEPS)})")
    raise InputError(f"no figure for a file of kind {kind!r}")


def make_figure(paths: Sequence[str | os.PathLike], figure: str | None = None, *,
                groups: Sequence[str] | None = None, xlim: tuple[float, float] | None = None,
                all_peaks: bool = False, overlay: bool = False, rpm_axis: bool = False,
                quantity: str | None = None, fig=None):
    """Dispatch used by the CLI: check the files fit the figure kind and draw it.

    ``figure=None`` picks the natural figure of the file(s) (:func:`natural_figure`); two or more
    trajectory files default to ``attractors``.
    """
    paths = list(paths)
    if not paths:
        raise InputError("no input file")
    kinds = [file_kind(p) for p in paths]
    if figure is None:
        if len(paths) > 1 and any(k == "branch" for k, _ in kinds):
            figure = "branch"
        elif len(paths) > 1:
            if all(k == "trajectory" for k, _ in kinds):
                figure = "attractors"
            else:
                raise InputError("several input files are only drawn together as attractors "
                                 "(trajectory files)")
        else:
            figure = natural_figure(*kinds[0])
    if figure not in FIGURES:
        raise InputError(f"unknown figure {figure!r} (known: {', '.join(FIGURES)})")
    if figure == "branch":
        if overlay or all_peaks or rpm_axis or quantity is not None:
            raise InputError("--overlay, --all-peaks, --rpm-axis and --quantity do not apply to "
                             "the branch figure (give a sweep file beside the branch file to "
                             "overlay it)")
        return figure_branch(paths, groups, xlim=xlim, fig=fig)
    grid = figure in GRID_SWEEPS
    applies = {"xlim": figure != "attractors" and not grid,
               "all_peaks": figure in ("length", "enlargement", "frequency"),
               "overlay": figure == "attractors", "rpm_axis": figure in ("frequency", "orbit"),
               "group": not grid, "quantity": figure == "map"}
    given = {"xlim": xlim is not None, "all_peaks": all_peaks, "overlay": overlay,
             "rpm_axis": rpm_axis, "group": bool(groups), "quantity": quantity is not None}
    for option, used in given.items():
        if used and not applies[option]:
            raise InputError(f"--{option.replace('_', '-')} does not apply to the {figure} figure")
    if figure == "attractors":
        if len(paths) == 1 and kinds[0][0] != "attractors":
            raise InputError(f"the attractors figure needs an attractors file or two or more "
                             f"trajectory files; {paths[0]} is a {kinds[0][0]} file")
        return figure_attractors(paths, groups, overlay=overlay, fig=fig)
    if len(paths) > 1:
        raise InputError(f"the {figure} figure takes one file, got {len(paths)}")
    path, (kind, sweep) = paths[0], kinds[0]
    if figure == "scenario":
        if kind == "trajectory":
            if groups:
                raise InputError(f"--group does not apply to the trajectory file {path}")
            return figure_scenario(path, tlim=xlim, fig=fig)
        if kind == "attractors":
            if not groups or len(groups) != 1:
                raise InputError(f"{path} holds several runs; pick one with --group")
            return figure_scenario(path, groups[0], tlim=xlim, fig=fig)
        raise InputError(f"the scenario figure needs a trajectory file; {path} is a {kind} file")
    if grid:
        if kind != "sweep" or sweep != figure:
            what = f"{sweep} sweep" if kind == "sweep" else f"{kind} file"
            raise InputError(f"the {figure} figure needs a {figure} file (drillsweep {figure}); "
                             f"{path} is a {what}")
        if figure == "map":
            return figure_map(path, quantity=quantity or "regime", fig=fig)
        return (figure_basins if figure == "basins" else figure_fractions)(path, fig=fig)
    if kind != "sweep":
        raise InputError(f"the {figure} figure needs a sweep file; {path} is a {kind} file")
    if sweep in GRID_SWEEPS:
        raise InputError(f"the {figure} figure needs a length or frequency sweep; {path} is a "
                         f"{sweep} grid (draw it with --figure {sweep})")
    if figure in ("length", "enlargement") and sweep != "length":
        raise InputError(f"the {figure} figure needs a length sweep; {path} is a {sweep} sweep")
    if figure == "frequency" and sweep != "frequency":
        raise InputError(f"the frequency figure needs a frequency sweep; {path} is a {sweep} sweep")
    if figure == "orbit":
        if rpm_axis and sweep != "frequency":
            raise InputError(f"--rpm-axis applies to frequency sweeps; {path} is a {sweep} sweep")
        return figure_orbit(path, groups, xlim=xlim, rpm_axis=rpm_axis, fig=fig)
    if figure == "length":
        return figure_length(path, groups, all_peaks=all_peaks, xlim=xlim, fig=fig)
    if figure == "enlargement":
        if xlim is None:
            raise InputError("the enlargement figure needs an l_dp range: --xlim A:B (in m)")
        return figure_enlargement(path, xlim, groups, all_peaks=all_peaks, fig=fig)
    return figure_frequency(path, groups, all_peaks=all_peaks, xlim=xlim, rpm_axis=rpm_axis,
                            fig=fig)


# --- continued branches (``continue``): AUTO-style bifurcation diagrams ---------------------------
#: How each continuation parameter is drawn: (label, scale from SI).
BRANCH_AXES = {"l_dp": ("drill-pipe length l_dp [m]", 1.0),
               "omega_mr": ("rotary speed omega_mr [rad/s]", 1.0),
               "F_b": ("weight on bit F_b [kN]", 1e-3)}
SPECIAL_MARKERS = {"F": "s", "PD": "D", "NS": "^"}


def plot_branch(ax, branch: Mapping, *, color: str = "tab:blue", label: str | None = None) -> dict:
    """Draw one branch (from :func:`drillsweep.store.read_branch`): the highest x over the period
    [mm] against the parameter, stable stretches solid, unstable dashed, special points marked
    and labelled (F fold, PD period doubling, NS Neimark-Sacker). Returns the artists by role."""
    param = str(branch["attrs"].get("param", "l_dp"))
    scale = BRANCH_AXES.get(param, (param, 1.0))[1]
    lam = np.asarray(branch["parameter"], dtype=float) * scale
    y = np.asarray(branch["x_max"], dtype=float) * 1e3
    stable = np.asarray(branch["stable"], dtype=bool)
    out: dict = {"stable": [], "unstable": [], "special": []}
    start = 0
    for k in range(1, lam.size + 1):
        if k == lam.size or stable[k] != stable[start]:
            stop = min(k + 1, lam.size)          # share the joining point: no gap in the curve
            kind = "stable" if stable[start] else "unstable"
            (line,) = ax.plot(lam[start:stop], y[start:stop], color=color,
                              linestyle="-" if stable[start] else "--", linewidth=1.2,
                              label=label if start == 0 else None, gid=f"branch_{kind}")
            out[kind].append(line)
            start = k
    special = [s.decode() if isinstance(s, bytes) else str(s) for s in branch["special"]]
    for k, name in enumerate(special):
        if name:
            (mk,) = ax.plot(lam[k], y[k], linestyle="none", marker=SPECIAL_MARKERS.get(name, "o"),
                            markersize=6, markerfacecolor="white", markeredgecolor=color,
                            gid=f"special_{name}")
            ax.annotate(name, (lam[k], y[k]), textcoords="offset points", xytext=(4, 4),
                        fontsize=8, color=color)
            out["special"].append(mk)
    return out


def figure_branch(paths: Sequence[str | os.PathLike], groups: Sequence[str] | None = None, *,
                  xlim: tuple[float, float] | None = None, fig=None):
    """One or more branch files, optionally over a sweep file's highest x peaks (grey dots): the
    AUTO-style picture of which attractors coexist where the sweep jumps."""
    from .store import read_branch

    branches, sweeps = [], []
    for p in paths:
        kind, _ = file_kind(p)
        if kind == "branch":
            branches.append((p, read_branch(p)))
        elif kind == "sweep":
            sweeps.append(p)
        else:
            raise InputError(f"the branch figure takes branch files and sweep files; {p} is a "
                             f"{kind} file")
    if not branches:
        raise InputError("the branch figure needs a branch file (from `drillsweep continue`)")
    params = {str(b["attrs"].get("param")) for _, b in branches}
    if len(params) > 1:
        raise InputError(f"the branches follow different parameters: {', '.join(sorted(params))}")
    param = params.pop()
    fig = _new_figure(fig, (8.0, 4.8))
    ax = fig.add_subplot(1, 1, 1)
    axis_label, scale = BRANCH_AXES.get(param, (param, 1.0))
    for p in sweeps:
        sweep = read_sweep(p)
        coordinate = "l_dp" if sweep.sweep == "length" else "omega_mr"
        if coordinate != param:
            raise InputError(f"{p} is a {sweep.sweep} sweep; the branch follows {param}")
        for line in sweep.select(groups):
            ax.plot(line.coord * scale, line.highest("x") * 1e3, linestyle="none", marker="o",
                    markersize=2.5, color="0.55", label=f"sweep {line.name}", gid="sweep_points")
    colors = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for i, (p, b) in enumerate(branches):
        plot_branch(ax, b, color=colors[i % len(colors)], label=f"branch {Path(p).name}")
    ax.set_xlabel(axis_label)
    ax.set_ylabel("highest x over the period [mm]")
    if xlim is not None:
        ax.set_xlim(*xlim)
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="black", linestyle="-", label="stable"),
                Line2D([], [], color="black", linestyle="--", label="unstable")]
    handles += [Line2D([], [], linestyle="none", marker=m, markerfacecolor="white",
                       markeredgecolor="black", label=n) for n, m in SPECIAL_MARKERS.items()]
    ax.legend(handles=handles, fontsize=8, loc="best")
    b0 = branches[0][1]["attrs"]
    ax.set_title(f"periodic orbits continued in {param} ({b0.get('scenario', '')}, "
                 f"{int(b0.get('crossings', 1))} lobe passage(s) per period)\n"
                 f"end: {b0.get('stop_reason', '')}", fontsize=9)
    return fig

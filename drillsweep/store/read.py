"""Reading drillsweep files into data classes (h5py, SI, no matplotlib).

:func:`read_trajectory` and :func:`read_runs` (``simulate --save``, ``attractors``) give
:class:`TrajectoryData`; :func:`read_sweep` a :class:`SweepData` of :class:`SweepLine`;
:func:`read_grid` (map, basins and fractions files, :mod:`.grids`) a :class:`GridData`;
:func:`read_branch` a branch's arrays; :func:`load_sweep` the lines as xarray Datasets. Only
points with ``done == 1`` and ``status == 0`` are "ok"; the amplitude of a point is the highest
local maximum in the analysis window (``x_peak_max``, ``phidot_peak_max``), or the highest value
(``x_max``, ``phidot_max``) where the window held no interior maximum (a motion that settled).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..classify import CLASSES
from ..errors import InputError
from .variables import BOUNDARY_VARIABLES, BRANCH_VARIABLES, SECTION_COLUMNS


#: Metres to millimetres (x, x_dot and the gap are shown in mm, mm/s; the data stay SI).
MM_PER_M = 1.0e3
#: Exact international pound-force [N/lbf] (as drillsweep.units).
N_PER_LBF = 4.4482216152605
#: How a swept coordinate is named on an axis (the figures', and GridAxis.label's).
COORD_LABEL = {"l_dp": r"drill-pipe length $l_{dp}$ [m]",
               "omega_mr": r"rotary speed $\omega_{mr}$ [rad/s]"}
#: (highest local maximum, fallback highest value, all kept maxima, factor SI -> plot units)
QUANTITY = {"x": ("x_peak_max", "x_max", "x_peaks", MM_PER_M),
            "phidot": ("phidot_peak_max", "phidot_max", "phidot_peaks", 1.0)}


# --- files ----------------------------------------------------------------------------------------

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


def _short(source: str) -> str:
    """'dir/run.h5' -> 'run.h5'; 'dir/att.h5:/ic1' -> 'att.h5:/ic1' (captions stay short)."""
    path, sep, group = str(source).partition(":/")
    return Path(path).name + (f":/{group}" if sep else "")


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


# --- trajectories ---------------------------------------------------------------------------------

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
        from .write import trajectory_attrs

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


# --- sweeps ---------------------------------------------------------------------------------------

def _quantity(q: str) -> str:
    if q not in QUANTITY:
        raise InputError(f"unknown quantity {q!r} (known: {', '.join(QUANTITY)})")
    return q


#: Section components a sweep line gives (:meth:`SweepLine.sections`).
SECTION_QUANTITIES = SECTION_COLUMNS[1:]


def _section_column(q: str) -> str:
    q = "phi_dot" if q == "phidot" else q
    if q not in SECTION_QUANTITIES:
        raise InputError(f"unknown section quantity {q!r} (known: {', '.join(SECTION_QUANTITIES)})")
    return q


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


# --- continued branches (``continue``) ------------------------------------------------------------

def read_branch(path: str | os.PathLike) -> dict[str, object]:
    """A branch file's arrays and its group attributes (for plots and tests)."""
    out = _read_orbits(path, "branch", ("parameter", *BRANCH_VARIABLES), missing_ok=True)
    for name in ("located", "stability_jump"):      # files made before they were
        out.setdefault(name, np.zeros(out["parameter"].shape, dtype=np.int8))
    return out


def read_boundary(path: str | os.PathLike) -> dict[str, object]:
    """A boundary file's arrays and its group attributes (for plots and tests)."""
    return _read_orbits(path, "boundary", ("parameter_1", "parameter_2", *BOUNDARY_VARIABLES),
                        missing_ok=False)


def _read_orbits(path, kind: str, names, missing_ok: bool) -> dict[str, object]:
    """The arrays ``names`` of group ``kind`` of a file of that kind (with ``missing_ok``, those
    present: a file made before some were added), and the group's attributes."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("kind") != kind:
            raise InputError(f"{path} is not a {kind} file (kind {f.attrs.get('kind')!r})")
        g = f[kind]
        out = {name: g[name][()] for name in names if not missing_ok or name in g}
        out["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
    return out


# --- for notebooks --------------------------------------------------------------------------------

def results_file(variable: str, default: str) -> Path:
    """The file named by the environment variable ``variable``, else ``default`` relative to the
    working directory or its parent (Jupyter started in the repository or in notebooks/)."""
    given = os.environ.get(variable)
    candidates = [Path(given)] if given else [Path.cwd() / default, Path.cwd().parent / default]
    for path in candidates:
        if path.is_file():
            return path
    raise FileNotFoundError(f"{candidates[0]} not found: set {variable} to a results file, or "
                            "run `python -m drillsweep run sweeps/paper.toml` in the repository")


def load_sweep(path: str | os.PathLike) -> dict:
    """Every line of a sweep file as an ``xarray.Dataset``, in the file's order (``groups_json``).

    Each is read into memory and the file closed. Two variables are added: ``ok`` (done and
    status 0: a result) and ``amplitude`` (the highest local maximum of x in the window, or
    ``x_max`` where the window held none, NaN where not ok). Needs xarray and h5netcdf.
    """
    import xarray as xr

    with h5py.File(path, "r") as f:
        if f.attrs.get("kind") != "sweep":
            raise InputError(f"{path} is not a drillsweep sweep file")
        names = json.loads(f.attrs["groups_json"])
    out = {}
    for name in names:
        ds = xr.load_dataset(path, group=name, engine="h5netcdf")
        ok = (ds.done == 1) & (ds.status == 0)
        out[name] = ds.assign(ok=ok, amplitude=ds.x_peak_max.fillna(ds.x_max).where(ok))
    return out


def stretches(values: np.ndarray, mask: np.ndarray, unit: str = "") -> str:
    """Contiguous runs of ``values`` where ``mask`` holds, as ``'a–b, c'`` (+ unit), or 'none'.

    E.g. the lengths where a line stick-slips: ``stretches(ds.l_dp, ds.stick_slip == 1, "m")``.
    """
    values, mask = np.asarray(values), np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return "none"
    cut = np.flatnonzero(np.diff(idx) > 1)
    starts, ends = np.r_[idx[0], idx[cut + 1]], np.r_[idx[cut], idx[-1]]
    runs = ", ".join(f"{values[a]:g}" if a == b else f"{values[a]:g}–{values[b]:g}"
                     for a, b in zip(starts, ends))
    return f"{runs} {unit}".rstrip()

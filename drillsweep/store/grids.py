"""Reading map, basins and fractions files (drillsweep.grid) into :class:`GridData`.

A grid file (``kind="sweep"``, ``sweep`` one of :data:`GRID_SWEEPS`) holds one 2-D group named
like its sweep; its two dimensions are the axes of ``axes_json`` (parameters, state components
or ``sample``), with ``wob_lbf`` / ``rpm`` beside ``F_b`` / ``omega_mr``. Basins and fractions
files add a ``catalogue`` group (drillsweep.catalogue), filled once every point is done; a basins
file's catalogue also holds the basin entropy of its label map (``basin_entropy_*`` attributes).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import MISSING, dataclass, field, fields
from typing import get_type_hints

import numpy as np

from ..basin_entropy import BasinEntropy
from ..classify import CLASSES
from ..errors import InputError
from .read import (
    COORD_LABEL,
    MM_PER_M,
    _attrs,
    _class_names,
    _group_order,
    _json_attr,
    _open,
    _plain,
    _PointVariables,
    _short,
)
from .variables import ENTROPY_PREFIX


#: The ``sweep`` values of grid files, each drawn by the figure of the same name.
GRID_SWEEPS = ("map", "basins", "fractions")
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
    ``entropy`` is the basin entropy of a basins file's label map, None for fractions (random
    starts, no 2-D map) and for files catalogued before drillsweep stored it.
    """

    n_attractors: int
    data: dict = field(repr=False)
    fraction: np.ndarray = field(repr=False)
    class_names: tuple = CLASSES
    size: int = 0
    entropy: BasinEntropy | None = None

    @property
    def n(self) -> int:
        """Entries held (and drawn)."""
        return max(min(self.n_attractors, self.size), 0)

    @property
    def S_b(self) -> float:
        """Basin entropy [nat], NaN when the file holds none."""
        return math.nan if self.entropy is None else self.entropy.S_b

    @property
    def S_bb(self) -> float:
        """Boundary basin entropy [nat], NaN when the file holds none or no box is a boundary."""
        return math.nan if self.entropy is None else self.entropy.S_bb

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
    decision_names: tuple = ()      # a decided grid's (horizon "decide") reason per code
    transients: dict | None = None  # a mapped grid's escape statistics (store.transients)
    mapper: dict | None = None      # a mapped grid's mapper settings (drillsweep.mapper)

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


def read_basin_entropy(attrs) -> BasinEntropy | None:
    """The basin entropy kept in a catalogue's attributes (:data:`ENTROPY_PREFIX`), or None when
    they are absent (a fractions file, or one catalogued before drillsweep stored it). Fields a
    newer file adds are ignored; optional ones an older file lacks take their defaults."""
    types = get_type_hints(BasinEntropy)            # float, int or str per field
    kept = [f.name for f in fields(BasinEntropy) if ENTROPY_PREFIX + f.name in attrs]
    required = {f.name for f in fields(BasinEntropy) if f.default is MISSING}
    if not required <= set(kept):
        return None
    return BasinEntropy(**{name: types[name](_plain(attrs[ENTROPY_PREFIX + name]))
                           for name in kept})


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
            cat = AttractorCatalogue(n_att, entries, fraction, names_c, size,
                                     read_basin_entropy(c.attrs))
        gattrs = _attrs(g)
        decisions = _class_names(g["decision"]) if "decision" in g else ()
        from .transients import read_transients

        tr = read_transients(f)
        mapper = (json.loads(str(_plain(f["atlas"].attrs["mapper_json"])))
                  if "atlas" in f and "mapper_json" in f["atlas"].attrs else None)
    return GridData(str(path), attrs, group, gattrs, tuple(axes), data, cat, classes, decisions,
                    tr, mapper)

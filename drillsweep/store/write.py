"""Writing HDF5 files: trajectories, attractors, the preallocated crash-safe sweep and grid file
(:class:`SweepFile`) with its resume check, attractor catalogues and branches.

Every file opens with ``xarray.open_dataset(path, group=..., engine="h5netcdf")``: each axis of
each dataset has an attached dimension scale, every variable has ``units`` and ``long_name``,
and the root carries the provenance of :func:`drillsweep.provenance.root_attributes`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from ..errors import InputError
from .variables import (
    BOUNDARY_VARIABLES,
    BRANCH_VARIABLES,
    CATALOGUE_VARIABLES,
    CLASS_VARIABLES,
    DECIDE_VARIABLES,
    ENTROPY_PREFIX,
    REGIME_MEANINGS,
    SECTION_COLUMNS,
    SECTION_KEEP,
    SHOOT_VARIABLES,
    STATE_NAMES,
    STATUS_MEANINGS,
    SWEEP_VARIABLES,
    Coord,
    GroupLayout,
    class_meanings,
    decision_meanings,
    edge_meanings,
    shoot_meanings,
    variables_of,
)


#: gzip + shuffle: readable by every HDF5/netCDF tool (lzf is not).
COMPRESSION = {"compression": "gzip", "compression_opts": 4, "shuffle": True}


def refuse_existing(path: str | os.PathLike, overwrite: bool, hint: str = "--overwrite") -> None:
    """An existing file is never clobbered silently."""
    if Path(path).exists() and not overwrite:
        raise InputError(f"{path} already exists; pass {hint} to replace it")


def check_writable(path: str | os.PathLike) -> None:
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise InputError(f"cannot write {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"cannot write {path}: directory {parent} is not writable")


def set_attrs(obj: h5py.HLObject, attrs: dict[str, object]) -> None:
    for key, value in attrs.items():
        if value is None:
            continue
        obj.attrs[key] = value


def make_scale(group: h5py.Group, name: str, values: np.ndarray, units: str, long_name: str
               ) -> h5py.Dataset:
    ds = group.create_dataset(name, data=values)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    ds.make_scale(name)
    return ds


def label_scale(group: h5py.Group, name: str, labels, long_name: str | None = None
                ) -> h5py.Dataset:
    """A dimension scale of string labels (state components, section columns)."""
    ds = group.create_dataset(name, data=np.array(labels, dtype=h5py.string_dtype()))
    if long_name is not None:
        ds.attrs["long_name"] = long_name
    ds.make_scale(name)
    return ds


def attach(ds: h5py.Dataset, *scales: h5py.Dataset) -> None:
    for axis, scale in enumerate(scales):
        ds.dims[axis].attach_scale(scale)


def trajectory_attrs(result, scenario: str) -> dict[str, object]:
    """What a trajectory (group) records of how it was made."""
    from ..provenance import canonical_json

    s, c = result.settings, result.coefficients
    return {
        "kind": "trajectory", "scenario": scenario, "materials": result.params.materials,
        "t_end": s.t_end, "transient": s.transient, "rtol": s.rtol, "atol": s.atol,
        "max_step": s.max_step, "stick_threshold": s.stick_threshold, "transition": s.transition,
        "method": s.method, "classify": int(s.classify), "settle": int(s.settle),
        "shoot": int(s.shoot),
        "initial_state": np.asarray(result.initial_state), "phi_mr0": result.phi_mr0,
        "s_0": c.s_0, "eta": c.eta, "omega_mr": c.omega_mr, "l_dp": result.params.l_dp,
        "wob_N": c.F_b, "stick_slip": int(result.stick_slip), "bit_bounce": int(result.bit_bounce),
        "params_json": canonical_json(result.params.to_dict()),
        "coefficients_json": canonical_json(c.to_dict()),
        "metrics_json": canonical_json(result.metrics()),
    }


def _write_trajectory_group(g: h5py.Group, traj) -> None:
    cols = traj.columns()
    t = make_scale(g, "t", cols["t"], traj.UNITS["t"], traj.LONG_NAMES["t"])
    for name, values in cols.items():
        if name == "t":
            continue
        ds = g.create_dataset(name, data=values, chunks=True, **COMPRESSION)
        ds.attrs["units"] = traj.UNITS[name]
        ds.attrs["long_name"] = traj.LONG_NAMES[name]
        attach(ds, t)


def _atomic_write(path, overwrite: bool, fill) -> None:
    """Write a new file through ``path.tmp`` and an atomic rename; never clobber silently."""
    refuse_existing(path, overwrite)
    check_writable(path)
    tmp = Path(f"{path}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            fill(f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_trajectory(path: str | os.PathLike, result, scenario: str, spec: dict,
                     overwrite: bool = False) -> None:
    """A sampled trajectory (``simulate --save``): one dataset per column over the ``t`` scale."""
    from ..provenance import root_attributes

    def fill(f: h5py.File) -> None:
        set_attrs(f, root_attributes(spec, f"drillsweep simulate --scenario {scenario}"))
        set_attrs(f, trajectory_attrs(result, scenario))
        _write_trajectory_group(f, result.trajectory)

    _atomic_write(path, overwrite, fill)


def write_attractors(path: str | os.PathLike, results: list, scenario: str, spec: dict,
                     overwrite: bool = False) -> None:
    """Several trajectories of one parameter set from different initial states (Fig 11):
    groups ``ic0``, ``ic1``, ... each laid out like a trajectory file."""
    from ..provenance import root_attributes

    def fill(f: h5py.File) -> None:
        set_attrs(f, root_attributes(spec, f"drillsweep attractors --scenario {scenario}"))
        set_attrs(f, trajectory_attrs(results[0], scenario))
        f.attrs["kind"] = "attractors"
        f.attrs["groups_json"] = json.dumps([f"ic{i}" for i in range(len(results))])
        for i, r in enumerate(results):
            g = f.create_group(f"ic{i}")
            set_attrs(g, trajectory_attrs(r, scenario))
            g.attrs["label"] = "initial state (" + ", ".join(f"{v:g}" for v in r.initial_state) + ")"
            _write_trajectory_group(g, r.trajectory)

    _atomic_write(path, overwrite, fill)


# --- sweep files ----------------------------------------------------------------------------------

def _open_for_writing(path) -> h5py.File:
    """Open read-write with HDF5's sieve buffer off, so that raw-data writes reach the operating
    system in program order (a point's data before its done mark)."""
    fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
    fapl.set_sieve_buf_size(0)
    fid = h5py.h5f.open(os.fsencode(str(path)), h5py.h5f.ACC_RDWR, fapl=fapl)
    return h5py.File(fid)


class SweepFile:
    """A preallocated sweep results file written point by point by a single process.

    Layout: one group per line with a coordinate dimension scale (``l_dp`` [m] or ``omega_mr``
    [rad/s]), ``peak`` and ``state`` scales, the :data:`SWEEP_VARIABLES` NaN-filled, and a
    ``done`` mask.

    Crash safety: every dataset is contiguous, uncompressed and written in full when the file is
    created, so writing a point only overwrites bytes in place — no file space is allocated and no
    HDF5 metadata (chunk index, free-space map) changes after creation. With the sieve buffer off,
    the point's data reach the operating system before its done mark, and the flush that follows
    pushes HDF5's caches. A process killed at any moment (SIGKILL included) leaves a readable file
    in which ``done`` is the truth; a point whose data were half written is simply not done.
    (Chunked, compressed datasets are not safe so: HDF5 moves a rewritten compressed chunk to new
    space and updates the on-disk index only at the flush.)
    """

    def __init__(self, path: str | os.PathLike, f: h5py.File):
        self.path = str(path)
        self.f = f
        self._done = {name: np.asarray(f[name]["done"][()], dtype=bool).ravel()
                      for name in f.keys()
                      if isinstance(f[name], h5py.Group) and "done" in f[name]}
        self._shape = {name: f[name]["done"].shape for name in self._done}
        self._rows: dict[str, list] = {}      # per line: (name, dataset id, dtype, row shape)
        self._spaces: dict[tuple, h5py.h5s.SpaceID] = {}

    # creation / opening
    @classmethod
    def create(cls, path, layouts: list[GroupLayout], root_attrs: dict[str, object],
               settings, extra=None) -> SweepFile:
        """Write the empty skeleton to ``path.part``, then rename it to ``path`` (atomic).
        ``extra(f)`` adds what else the file holds (the preallocated catalogue of basins)."""
        check_writable(path)
        part = Path(f"{path}.part")
        try:
            with h5py.File(part, "w") as f:
                set_attrs(f, root_attrs)
                for layout in layouts:
                    _create_group(f, layout, settings)
                if extra is not None:
                    extra(f)
            os.replace(part, path)
        finally:
            part.unlink(missing_ok=True)
        return cls(path, _open_for_writing(path))

    @classmethod
    def open_resume(cls, path, spec_sha256: str, spec_json: str) -> SweepFile:
        """Open a file for --resume; it is checked read-only first, so a refusal leaves it
        untouched (mtime included)."""
        try:
            with h5py.File(path, "r") as f:
                kind, old_hash = f.attrs.get("kind"), f.attrs.get("spec_sha256")
                old_json = str(f.attrs.get("spec_json", "{}"))
                for name, g in f.items():
                    if isinstance(g, h5py.Group) and "done" in g:
                        for var in (*(v[0] for v in variables_of(g)), "done"):
                            g[var][()]              # every dataset must read back
        except OSError as exc:
            raise InputError(f"cannot resume {path}: {exc}") from None
        if kind != "sweep" or old_hash is None:
            raise InputError(f"cannot resume {path}: it is not a drillsweep sweep file")
        from ..provenance import file_spec_hash

        if file_spec_hash(old_json) != spec_sha256:        # by today's rule, not the stored hash
            differ = _spec_difference(old_json, spec_json)
            raise InputError(f"cannot resume {path}: it was made from a different spec "
                             f"(differs in {differ}); use --overwrite or another --out")
        return cls(path, _open_for_writing(path))

    # per point
    def done(self, line: str) -> np.ndarray:
        return self._done[line].copy()

    def write_point(self, line: str, k: int, rec: dict[str, object]) -> None:
        """Point k of a line: its data, then its done mark, then a flush.

        Row writes go through h5py's low-level API with cached dataset ids (about 40 µs each,
        against 270 µs for ``dataset[k] = value``), so the single writer keeps up with many
        workers.
        """
        rows = self._rows.get(line)
        if rows is None:
            g = self.f[line]
            nd = len(self._shape[line])
            rows = [(name, g[name].id, g[name].dtype, (1,) * nd + g[name].shape[nd:])
                    for name in (*(v[0] for v in variables_of(g)), "done")]
            self._rows[line] = rows
        index = np.unravel_index(k, self._shape[line])
        for name, dsid, dtype, shape in rows:
            value = 1 if name == "done" else rec[name]        # the done mark goes last
            self._write_row(dsid, index, np.ascontiguousarray(value, dtype=dtype).reshape(shape))
        self._done[line][k] = True
        self.f.flush()

    def _write_row(self, dsid, index: tuple, row: np.ndarray) -> None:
        mspace = self._spaces.get(row.shape)
        if mspace is None:
            mspace = self._spaces[row.shape] = h5py.h5s.create_simple(row.shape)
        fspace = dsid.get_space()
        fspace.select_hyperslab(tuple(int(i) for i in index) + (0,) * (row.ndim - len(index)),
                                row.shape)
        dsid.write(mspace, fspace, row)

    def read_point(self, line: str, k: int) -> dict[str, object]:
        g = self.f[line]
        index = np.unravel_index(k, self._shape[line])
        return {name: g[name][index] for name, *_ in variables_of(g)}

    def failed(self, lines: list[str]) -> list[tuple[str, str, str]]:
        """(group, where as 'coord=value, ...', status message) of every failed done point."""
        from ..simulate import Status

        out = []
        for line in lines:
            g = self.f[line]
            status = g["status"][()].ravel()
            coords = [(scale.name.rsplit("/", 1)[-1], scale[()]) for scale in
                      (dim[0] for dim in g["done"].dims)]
            for k in np.flatnonzero((status > 0) & self._done[line]):
                index = np.unravel_index(k, self._shape[line])
                where = ", ".join(f"{name}={values[i]:g}" for (name, values), i
                                  in zip(coords, index))
                out.append((line, where, Status(int(status[k])).message))
        return out

    def append_history(self, text: str) -> None:
        old = str(self.f.attrs.get("history", ""))
        self.f.attrs["history"] = (old + "\n" if old else "") + text
        self.f.flush()

    def close(self) -> None:
        self.f.close()

    def __enter__(self) -> SweepFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _create_group(f: h5py.File, layout: GroupLayout, settings) -> None:
    """The group of ``layout``: its coordinates and every per-point variable ``settings`` asks
    for (classify, shoot), preallocated and written in full."""
    max_peaks = settings.max_peaks
    g = f.create_group(layout.name)
    set_attrs(g, layout.attrs)
    coords = [make_scale(g, d.name, np.asarray(d.values), d.units, d.long_name)
              for d in layout.dims]
    for a in layout.aux:
        ds = g.create_dataset(a.name, data=np.asarray(a.values))
        ds.attrs["units"] = a.units
        ds.attrs["long_name"] = a.long_name
        attach(ds, coords[a.dim])
    extra_coords = " ".join(a.name for a in layout.aux)
    peak = make_scale(g, "peak", np.arange(max_peaks, dtype=np.int64), "1",
                      "index of a stored peak (oldest first)")
    state = label_scale(g, "state", STATE_NAMES, "state variable")
    variables = SWEEP_VARIABLES
    extra_dims = {"peak": (peak,), "state": (state,)}
    if settings.classify:
        variables += CLASS_VARIABLES
        section = make_scale(g, "section", np.arange(SECTION_KEEP, dtype=np.int64), "1",
                             "index of a stored lobe passage (oldest first)")
        column = label_scale(g, "section_column", SECTION_COLUMNS, "section point component")
        extra_dims["section"] = (section, column)
    variables += tuple(layout.variables)
    scales: dict[str, h5py.Dataset] = {}
    for key, axes in layout.extra_dims:
        extra_dims[key] = tuple(_layout_scale(g, c, scales) for c in axes)
    if settings.shoot:
        variables += SHOOT_VARIABLES
        extra_dims["multiplier"] = (make_scale(g, "multiplier", np.arange(4, dtype=np.int64), "1",
                                               "index of a Floquet multiplier"),)
    if settings.horizon == "decide":
        variables += DECIDE_VARIABLES
    for name, dtype, extra, fill, units, long_name in variables:
        # contiguous and written in full now: later writes only overwrite bytes (SweepFile)
        dims = extra_dims[extra] if extra is not None else ()
        shape = (*layout.shape, *(d.shape[0] for d in dims))
        ds = g.create_dataset(name, data=np.full(shape, fill, dtype=dtype), fillvalue=fill)
        attach(ds, *coords, *dims)
        ds.attrs["units"] = units
        ds.attrs["long_name"] = long_name
        ds.attrs["_FillValue"] = np.array(fill, dtype=dtype)
        if extra_coords:
            ds.attrs["coordinates"] = extra_coords
        meanings = {"status": STATUS_MEANINGS, "attractor_class": class_meanings(),
                    "regime": REGIME_MEANINGS, "periodic": shoot_meanings() if settings.shoot
                    else None, "decision": decision_meanings() if settings.horizon == "decide"
                    else None, "edge_stop": edge_meanings()}.get(name)
        if meanings is not None:
            ds.attrs["flag_values"] = np.arange(-1, len(meanings.split()) - 1, dtype="i1")
            ds.attrs["flag_meanings"] = meanings
    done = g.create_dataset("done", data=np.zeros(layout.shape, dtype="u1"), fillvalue=0)
    done.attrs["units"] = "1"
    done.attrs["long_name"] = "point finished and written (1) or not (0)"
    attach(done, *coords)


def _layout_scale(g: h5py.Group, c: Coord, made: dict) -> h5py.Dataset:
    """The dimension scale of a layout's extra dimension, made once (string labels or numbers)."""
    if c.name not in made:
        values = np.asarray(c.values)
        made[c.name] = (label_scale(g, c.name, values.astype(str), c.long_name)
                        if values.dtype == object else
                        make_scale(g, c.name, values, c.units, c.long_name))
    return made[c.name]


def _spec_difference(old_json: str, new_json: str) -> str:
    from ..provenance import data_spec

    old, new = data_spec(json.loads(old_json)), data_spec(json.loads(new_json))
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    if "settings" in keys:
        sub = sorted(k for k in set(old.get("settings", {})) | set(new.get("settings", {}))
                     if old.get("settings", {}).get(k) != new.get("settings", {}).get(k))
        keys[keys.index("settings")] = "settings (" + ", ".join(sub) + ")"
    if "params" in keys:
        sub = sorted(k for k in set(old.get("params", {})) | set(new.get("params", {}))
                     if old.get("params", {}).get(k) != new.get("params", {}).get(k))
        keys[keys.index("params")] = "params (" + ", ".join(sub) + ")"
    return ", ".join(keys) or "its encoding"


# --- attractor catalogues of basins and fractions grids ------------------------------------------

def create_catalogue(f: h5py.File, size: int, entry_sections: int,
                     along: Coord | None = None) -> None:
    """The empty ``catalogue`` group (written in full now, filled by write_catalogue):
    ``size`` entries, and the basin fraction per entry, or per (``along`` value, entry)."""
    g = f.create_group("catalogue")
    g.attrs["n_attractors"] = -1
    entry = make_scale(g, "attractor", np.arange(size, dtype=np.int64), "1", "attractor number")
    sec = make_scale(g, "entry_section", np.arange(entry_sections, dtype=np.int64), "1",
                     "index of a stored lobe passage of the representative")
    column = label_scale(g, "section_column", SECTION_COLUMNS)
    for name, dtype, fill, units, long_name in CATALOGUE_VARIABLES:
        _catalogue_dataset(g, name, (size,), dtype, fill, units, long_name, entry)
    _catalogue_dataset(g, "section_points", (size, entry_sections, len(SECTION_COLUMNS)), "f8",
                       np.nan, "s, m, m/s, rad, rad/s", "lobe passages of the representative",
                       entry, sec, column)
    if along is None:
        _catalogue_dataset(g, "fraction", (size,), "f8", np.nan, "1",
                           "basin fraction: share of the good grid points that reached it", entry)
    else:
        coord = make_scale(g, along.name, np.asarray(along.values), along.units, along.long_name)
        _catalogue_dataset(g, "fraction", (len(along.values), size), "f8", np.nan, "1",
                           "basin fraction at each parameter value", coord, entry)
    g["attractor_class"].attrs["flag_meanings"] = class_meanings()


def _catalogue_dataset(g, name, shape, dtype, fill, units, long_name, *scales) -> None:
    ds = g.create_dataset(name, data=np.full(shape, fill, dtype=dtype), fillvalue=fill)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    ds.attrs["_FillValue"] = np.array(fill, dtype=dtype)
    attach(ds, *scales)


def write_catalogue(f: h5py.File, group: str, labels: np.ndarray, entries: dict[str, np.ndarray],
                    fraction: np.ndarray) -> None:
    """Fill the catalogue (entries beyond its size are labelled -2, not catalogued) and each
    grid point's ``attractor`` label; then mark the file analysed."""
    g = f["catalogue"]
    size = g["attractor"].shape[0]
    n = min(size, len(entries["representative"]))
    labels = np.where(labels >= size, -2, labels)
    for name, values in entries.items():
        full = g[name][()]
        full[:n] = values[:n]
        g[name][...] = full
    full = g["fraction"][()]
    full[..., :n] = fraction[..., :n]
    full[..., n:] = 0.0
    g["fraction"][...] = full
    f[group]["attractor"][...] = labels.reshape(f[group]["attractor"].shape)
    g.attrs["n_attractors"] = len(entries["representative"])
    f.attrs["analysed"] = 1
    f.flush()


def write_basin_entropy(f: h5py.File, values: dict[str, object]) -> None:
    """The basin entropy of a basins file (BasinEntropy.as_dict()) as attributes of its
    catalogue, each named :data:`ENTROPY_PREFIX` + field; written with the catalogue, so a
    merge or a resume writes them too."""
    set_attrs(f["catalogue"], {ENTROPY_PREFIX + key: v for key, v in values.items()})
    f.flush()


# --- continued branches (``continue``) ------------------------------------------------------------

def write_branch(path: str | os.PathLike, arrays: dict[str, np.ndarray], param: str, units: str,
                 spec: dict, attrs: dict[str, object], overwrite: bool = False) -> None:
    """A continued branch: group ``branch`` over a ``point`` dimension, with the parameter, the
    section points over (``point``, ``component``) and the per-point records; root and group
    attributes say how it was made (``spec``, ``attrs``)."""
    _write_orbits(path, "branch", f"drillsweep continue in {param}", "point along the branch",
                  [("parameter", units, f"continuation parameter {param}")], BRANCH_VARIABLES,
                  arrays, spec, attrs, overwrite)


# --- boundary curves (``boundary``) -------------------------------------------------------------

def write_boundary(path: str | os.PathLike, arrays: dict[str, np.ndarray],
                   params: tuple[str, str], units: tuple[str, str], spec: dict,
                   attrs: dict[str, object], overwrite: bool = False) -> None:
    """A special point's curve in two parameters: group ``boundary`` over a ``point`` dimension,
    with both parameters, the section points over (``point``, ``component``) and the per-point
    records; written atomically like a branch."""
    _write_orbits(path, "boundary", f"drillsweep boundary in {params[0]}, {params[1]}",
                  "point along the curve",
                  [(f"parameter_{k}", unit, f"parameter {name}")
                   for k, (name, unit) in enumerate(zip(params, units), start=1)],
                  BOUNDARY_VARIABLES, arrays, spec, attrs, overwrite)


def _write_orbits(path, kind: str, title: str, along: str, parameters: list, variables: dict,
                  arrays: dict[str, np.ndarray], spec: dict, attrs: dict[str, object],
                  overwrite: bool) -> None:
    """A file of orbits along a curve (a branch, a boundary): root kind ``kind``, group ``kind``
    over ``point``, the ``parameters`` (name, units, long_name) first, then ``variables`` (the
    section point over ``component``, the multipliers over ``multiplier``); atomic."""
    from ..provenance import root_attributes

    def fill(f: h5py.File) -> None:
        set_attrs(f, root_attributes(spec, title))
        f.attrs["kind"] = kind
        g = f.create_group(kind)
        set_attrs(g, attrs)
        n = arrays[parameters[0][0]].shape[0]
        point = make_scale(g, "point", np.arange(n), "1", along)
        comp = make_scale(g, "component", np.arange(4), "1",
                          "0 x [m], 1 x_dot [m/s], 2 theta [rad], 3 phi_dot [rad/s]")
        mult = make_scale(g, "multiplier", np.arange(4), "1", "multiplier index")
        for name, unit, long_name in parameters:
            ds = g.create_dataset(name, data=arrays[name])
            ds.attrs["units"] = unit
            ds.attrs["long_name"] = long_name
            attach(ds, point)
        for name, (unit, long_name) in variables.items():
            ds = g.create_dataset(name, data=arrays[name])
            ds.attrs["units"] = unit
            ds.attrs["long_name"] = long_name
            second = comp if name == "section_point" else mult
            attach(ds, point, *((second,) if ds.ndim == 2 else ()))

    _atomic_write(path, overwrite, fill)

"""HDF5 files: I/O only.

Every file opens with ``xarray.open_dataset(path, group=..., engine="h5netcdf")``: each axis of
each dataset has an attached dimension scale, every variable has ``units`` and ``long_name``,
and the root carries the provenance of :func:`drillsweep.provenance.root_attributes`.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from .errors import InputError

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


def attach(ds: h5py.Dataset, *scales: h5py.Dataset) -> None:
    for axis, scale in enumerate(scales):
        ds.dims[axis].attach_scale(scale)


def write_trajectory(path: str | os.PathLike, columns: dict[str, np.ndarray],
                     units: dict[str, str], long_names: dict[str, str],
                     attrs: dict[str, object], overwrite: bool = False) -> None:
    """Write a sampled trajectory (one dataset per column over the ``t`` scale), atomically."""
    refuse_existing(path, overwrite)
    check_writable(path)
    tmp = Path(f"{path}.tmp")
    try:
        with h5py.File(tmp, "w") as f:
            set_attrs(f, attrs)
            t = make_scale(f, "t", columns["t"], units["t"], long_names["t"])
            for name, values in columns.items():
                if name == "t":
                    continue
                ds = f.create_dataset(name, data=values, chunks=True, **COMPRESSION)
                ds.attrs["units"] = units[name]
                ds.attrs["long_name"] = long_names[name]
                attach(ds, t)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_kind(path: str | os.PathLike) -> str:
    """The ``kind`` attribute a drillsweep file carries at its root (trajectory, sweep)."""
    try:
        with h5py.File(path, "r") as f:
            return str(f.attrs.get("kind", ""))
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc}") from None

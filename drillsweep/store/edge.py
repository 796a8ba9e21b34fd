"""Reading an edge file (drillsweep.edge, the ``edge`` command): per parameter value the rounds
of edge tracking, the edge trajectory's passages and what was read from them; the lines ``info``
and the command print."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import h5py
import numpy as np

from ..errors import InputError
from .read import _attrs, _json_attr, _open
from .variables import EDGE_STOPS

EDGE = "edge"


@dataclass(frozen=True)
class EdgeData:
    """An edge file: root attributes, the spec, the axis (name, SI values, unit) and every
    variable of the ``edge`` group as arrays over the axis (rounds, passages and lags behind)."""

    path: str
    attrs: dict
    spec: dict
    axis: dict
    values: np.ndarray
    data: dict = field(repr=False)

    @property
    def done(self) -> np.ndarray:
        return self.data["done"].astype(bool)

    def stop(self, k: int) -> str:
        code = int(self.data["edge_stop"][k])
        return EDGE_STOPS[code] if 0 <= code < len(EDGE_STOPS) else "not computed"


def read_edge(path: str | os.PathLike) -> EdgeData:
    """Read every variable of an edge file's ``edge`` group."""
    with _open(path) as f:
        attrs = _attrs(f)
        if attrs.get("kind") != "sweep" or attrs.get("sweep") != EDGE or EDGE not in f:
            raise InputError(f"{path} is not an edge file (drillsweep edge)")
        return _read(f, str(path), attrs)


def _read(f: h5py.File, path: str, attrs: dict) -> EdgeData:
    g = f[EDGE]
    spec = _json_attr(attrs, "spec_json")
    axis = spec["axis"]
    data = {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
    return EdgeData(path, attrs, spec, axis, g[axis["target"]][()], data)


def edge_lines(data: EdgeData) -> list[str]:
    """One line per done value: how tracking ended, the edge's rate, its motion, its closest
    return and the saddle orbit shot from it."""
    d, ax = data.data, data.axis
    out = []
    for k in np.flatnonzero(data.done):
        head = f"edge at {ax['target']} = {data.values[k]:g} {ax['unit']}: "
        stop = data.stop(k)
        if stop == "no-bracket":
            out.append(head + "the start reaches A: no bracket (no coexistence on this segment)")
            continue
        if stop == "run-failed":
            out.append(head + "a labelling run failed")
            continue
        lag = d["return_distance"][k]
        best = int(d["return_lag"][k])
        line = (f"{head}{int(d['rounds_run'][k])} rounds, {d['duration'][k]:g} s tracked"
                + (" (stopped: label noise)" if stop == "label-noise" else "")
                + f"; separation rate {d['separation_rate'][k]:+.3g} 1/s (median)"
                + f"; sticks in {int(d['sticking_pieces'][k])}, bounces in "
                f"{int(d['bouncing_pieces'][k])} pieces, contact lost "
                f"{100 * d['edge_contact_loss'][k]:.0f} %")
        if best > 0:
            line += f"; closest return {lag[best - 1]:.2g} at lag {best}"
        if int(d["saddle_found"][k]) == 1:
            line += (f"; saddle orbit p{int(d['saddle_crossings'][k])}, |mu|max "
                     f"{d['saddle_max_multiplier'][k]:.4g}"
                     + (", bouncing" if int(d["saddle_bit_bounce"][k]) == 1 else "")
                     + (", sticking" if int(d["saddle_stick_slip"][k]) == 1 else "")
                     + (f", to the return map's noise {d['saddle_noise'][k]:.1g}"
                        if d["saddle_noise"][k] > 0 else "") + "; " + _sides(d["saddle_sides"][k]))
        else:
            line += "; no periodic orbit from the closest returns"
        out.append(line)
    missing = int(np.count_nonzero(~data.done))
    if missing:
        out.append(f"edge: {missing} value(s) not done yet (resume or merge)")
    return out


def _sides(labels) -> str:
    """What the saddle's two sides say (edge.saddle_sides)."""
    got = sorted(int(v) for v in labels)
    if got == [0, 1]:
        return "its sides reach A and B: on the basin boundary"
    if -1 in got:
        return "its sides not labelled"
    return f"both sides reach {'AB'[got[0]]}: not separating the basins there"


def summary(f: h5py.File) -> list[str] | None:
    """``info``'s lines of an edge file (None for other files)."""
    if str(f.attrs.get("sweep", "")) != EDGE or EDGE not in f:
        return None
    return edge_lines(_read(f, f.filename, _attrs(f)))


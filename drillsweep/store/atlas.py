"""The ``atlas`` group of a mapped basins or fractions file (drillsweep.mapper): the attractors
the learn stage located, written once before the points are mapped (a resume, a shard or a
merge reads it back instead of learning again).

Layout: one row per cell, sorted by (value, key): ``cell_value`` (index of the parameter value;
0 for basins), ``cell_key`` (drillsweep.mapper.cell_keys) and ``cell_attractor`` (the
attractor's number within its value). One row per attractor: ``value`` (its value's index),
``widths`` (n_values, 3) the cell widths in (x, x_dot, phi_dot); ``learned_from`` (flat index of the learn start that located it), ``n_cells``, ``spread``
(mean distinct cells per ``hits`` consecutive passages, drillsweep.mapper.spread), and that start's
located piece: ``attractor_class``, ``stick_slip``, ``bit_bounce``, ``period``, ``x_max``,
``x_min``, ``phidot_max``, ``phidot_min``, ``section_points`` (its last lobe passages), ``placed_state`` and
``placed_phi_mr`` (where its locate passages ended: a state on the attractor, where the escape
members of drillsweep.transients start). Attributes: ``learn_points``, ``mapper_json``,
``learn_simulated`` [s] (the time the learn starts integrated in all); ``complete`` is set last: a group without it (a run killed while writing it) is
learnt again.
"""

from __future__ import annotations

import json

import h5py
import numpy as np

ATLAS = "atlas"
#: Per-attractor fields kept from the learn start's record (name, dtype).
ENTRY_FIELDS = (("attractor_class", "i1"), ("stick_slip", "i1"), ("bit_bounce", "i1"),
                ("period", "i2"), ("x_max", "f8"), ("x_min", "f8"), ("phidot_max", "f8"),
                ("phidot_min", "f8"), ("placed_phi_mr", "f8"))
ENTRY_SECTIONS = 32


def write_atlas(f: h5py.File, atlases, mapper: dict, learn_points: list[int],
                widths: np.ndarray, simulated: float) -> None:
    """Write the atlases (per value, a list of drillsweep.mapper.Attractor) into ``f``."""
    if ATLAS in f:
        del f[ATLAS]
    g = f.create_group(ATLAS)
    rows = [(i, int(key), e) for i, atlas in enumerate(atlases)
            for e, a in enumerate(atlas) for key in a.keys]
    rows.sort()
    cols = np.array(rows, dtype=np.int64).reshape(-1, 3)
    g.create_dataset("cell_value", data=cols[:, 0].astype(np.int32))
    g.create_dataset("cell_key", data=cols[:, 1])
    g.create_dataset("cell_attractor", data=cols[:, 2].astype(np.int32))
    entries = [(i, a) for i, atlas in enumerate(atlases) for a in atlas]
    g.create_dataset("value", data=np.array([i for i, _ in entries], dtype=np.int32))
    g.create_dataset("learned_from", data=np.array([a.learned_from for _, a in entries],
                                                   dtype=np.int64))
    g.create_dataset("n_cells", data=np.array([len(a.keys) for _, a in entries], dtype=np.int64))
    g.create_dataset("spread", data=np.array([a.spread for _, a in entries], dtype=np.float64))
    for name, dtype in ENTRY_FIELDS:
        g.create_dataset(name, data=np.array([a.record[name] for _, a in entries], dtype=dtype))
    sec = np.full((len(entries), ENTRY_SECTIONS, 5), np.nan)
    for r, (_, a) in enumerate(entries):
        s = np.asarray(a.record["section_points"], dtype=np.float64)[-ENTRY_SECTIONS:]
        sec[r, :len(s)] = s
    g.create_dataset("section_points", data=sec)
    g.create_dataset("placed_state", data=np.array([a.record["placed_state"] for _, a in entries],
                                                   dtype=np.float64).reshape(-1, 4))
    w = g.create_dataset("widths", data=np.asarray(widths, dtype=np.float64).reshape(-1, 3))
    w.attrs["units"] = "m, m/s, rad/s"
    w.attrs["long_name"] = "cell widths in (x, x_dot, phi_dot) at each value"
    g.attrs["mapper_json"] = json.dumps(mapper, sort_keys=True)
    g.attrs["learn_points"] = json.dumps(learn_points)
    g.attrs["n_values"] = len(atlases)
    g.attrs["learn_simulated"] = simulated
    f.flush()
    g.attrs["complete"] = 1
    f.flush()


def has_atlas(f: h5py.File) -> bool:
    return ATLAS in f and int(f[ATLAS].attrs.get("complete", 0)) == 1


def read_atlas(f: h5py.File) -> list[list[tuple[np.ndarray, dict, int]]]:
    """The atlases of ``f``: per value, per attractor (sorted cell keys, the learn record's
    fields, the learn start's flat index, its spread) — drillsweep.mapper.Attractor's fields."""
    g = f[ATLAS]
    value, key, att = g["cell_value"][()], g["cell_key"][()], g["cell_attractor"][()]
    ent_value = g["value"][()]
    fields = {name: g[name][()] for name, _ in ENTRY_FIELDS}
    sec = g["section_points"][()]
    out: list[list] = [[] for _ in range(int(g.attrs["n_values"]))]
    for r, i in enumerate(ent_value):
        e = len(out[i])
        rec = {name: v[r].item() for name, v in fields.items()}
        rec["section_points"] = sec[r]
        rec["placed_state"] = g["placed_state"][r]
        keys = key[(value == i) & (att == e)]
        out[i].append((np.sort(keys), rec, int(g["learned_from"][r]), float(g["spread"][r])))
    return out


def same_atlas(a: h5py.File, b: h5py.File) -> bool:
    """Whether two files hold the same atlas, bit for bit (shards of one spec must)."""
    ga, gb = a[ATLAS], b[ATLAS]
    return all(np.array_equal(ga[n][()], gb[n][()], equal_nan=ga[n].dtype.kind == "f")
               for n in ga)

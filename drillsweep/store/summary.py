"""What a results file holds, in numbers (``drillsweep info``), and the basin entropy line."""

from __future__ import annotations

import json
import os

import h5py
import numpy as np

from ..basin_entropy import BasinEntropy
from ..errors import InputError
from .edge import summary as edge_summary
from .escape import summary as escape_summary
from .grids import read_basin_entropy
from .read import _class_names


def summarize(path: str | os.PathLike) -> dict[str, object]:
    """What a results file holds: kind, groups with sizes, done/failed counts and flag counts."""
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc}") from None
    with f:
        out: dict[str, object] = {"path": str(path), "kind": str(f.attrs.get("kind", "unknown"))}
        for key in ("sweep", "scenario", "materials", "t_end", "transient", "rtol", "atol",
                    "created_utc", "command_line", "drillsweep_version", "git_commit",
                    "spec_sha256"):
            if key in f.attrs:
                v = f.attrs[key]
                out[key] = v.item() if hasattr(v, "item") else str(v)
        groups = []
        for name in json.loads(f.attrs.get("groups_json", "[]")) or list(f.keys()):
            g = f[name]
            if not isinstance(g, h5py.Group) or "done" not in g:
                continue
            done = g["done"][()].astype(bool)
            status = g["status"][()]
            coord = g.attrs.get("coordinate", "")
            values = g[coord][()] if coord in g else np.array([])
            grid = {}
            if "axes_json" in g.attrs:           # a map / basins / fractions grid
                axes = json.loads(g.attrs["axes_json"])
                coord = " x ".join(a["dimension"] for a in axes)
                grid = {"shape": list(done.shape),
                        "axes": [{"name": a["name"], "dimension": a["dimension"],
                                  "first": float(g[a["dimension"]][0]),
                                  "last": float(g[a["dimension"]][-1])} for a in axes]}
            groups.append({**grid,
                "group": name, "ic": str(g.attrs.get("ic", "")),
                "direction": str(g.attrs.get("direction", "")),
                "wob_N": float(g.attrs.get("wob_N", np.nan)),
                "wob_lbf": float(g.attrs.get("wob_lbf", np.nan)),
                "coordinate": str(coord), "points": int(done.size),
                "first": float(values[0]) if values.size else None,
                "last": float(values[-1]) if values.size else None,
                "done": int(done.sum()), "failed": int(np.count_nonzero(done & (status > 0))),
                "stick_slip": int(np.count_nonzero(done & (g["stick_slip"][()] == 1))),
                "bit_bounce": int(np.count_nonzero(done & (g["bit_bounce"][()] == 1))),
                **_class_counts(g, done),
                **_decision_counts(g, done),
                **({"exact_orbits": int(np.count_nonzero(done & (g["periodic"][()] == 0)))}
                   if "periodic" in g else {}),
            })
        out["groups"] = groups
        if "catalogue" in f and int(f["catalogue"].attrs["n_attractors"]) >= 0:
            c = f["catalogue"]
            n = min(int(c.attrs["n_attractors"]), c["attractor"].shape[0])
            out["attractors"] = int(c.attrs["n_attractors"])
            out["points_per_attractor"] = [int(v) for v in c["points"][:n]]
            entropy = read_basin_entropy(c.attrs)
            out["basin_entropy"] = None if entropy is None else entropy.as_dict()
            from .transients import read_transients, transient_lines

            tr = read_transients(f)
            if tr is not None:
                out["transients"] = transient_lines(tr, c["fraction"][()][..., :n])
        escape = escape_summary(f)             # an escape ensemble's statistics
        if escape is not None:
            out["escape"] = escape
        edge = edge_summary(f)                 # an edge file's tracks
        if edge is not None:
            out["edge"] = edge
        if out["kind"] == "trajectory" and "t" in f:
            out["samples"] = int(f["t"].shape[0])
        return out


def entropy_line(s: dict[str, object]) -> str:
    """The basin entropy of a catalogued grid's :func:`summarize` in one line ('basin entropy:
    S_b 0.420, S_bb 0.610 (box 5 x 5 cells, ...); boundary: fractal (S_bb > log 2)'), or why
    there is none; '' for a file without a catalogue."""
    if "basin_entropy" not in s:
        return ""
    if s["basin_entropy"] is not None:
        return "basin entropy: " + BasinEntropy(**s["basin_entropy"]).text()
    if s.get("sweep") == "fractions":
        return "basin entropy: none (a fractions grid has random starts, not a 2-D basin map)"
    return "basin entropy: not stored (catalogued by a drillsweep that did not compute it)"


def _class_counts(g: h5py.Group, done: np.ndarray) -> dict[str, object]:
    """{"classes": {class: count}} of the done points of a classified group, else {}."""
    if "attractor_class" not in g:
        return {}
    from ..classify import CLASSES

    codes = g["attractor_class"][()]
    return {"classes": {name: int(np.count_nonzero(done & (codes == i)))
                        for i, name in enumerate(CLASSES)}}


def _decision_counts(g: h5py.Group, done: np.ndarray) -> dict[str, object]:
    """How the done points of a decided group (horizon "decide") were decided, else {}
    (:func:`decision_counts`), and the median t_simulated [s]."""
    if "decision" not in g:
        return {}
    simulated = g["t_simulated"][()][done]
    return {**decision_counts(g["decision"][()], g["decided_at"][()], _class_names(g["decision"]),
                              done),
            "t_simulated_median": float(np.median(simulated)) if simulated.size else None}


def decision_counts(codes: np.ndarray, decided_at: np.ndarray, names: tuple[str, ...],
                    mask: np.ndarray) -> dict[str, object]:
    """Of the points in ``mask`` of a decided grid or line: the count per reason (``names`` of
    the codes, as ``decide.REASONS`` spells them), how many were decided (a finite
    ``decided_at``) and their median ``decided_at`` [s] (None with none). ``info`` and the
    grid figures' footer both read this."""
    codes, at = np.asarray(codes)[mask], np.asarray(decided_at, dtype=float)[mask]
    finite = at[np.isfinite(at)]
    return {"decisions": {name.replace("_", "-"): int(np.count_nonzero(codes == i))
                          for i, name in enumerate(names)},
            "decided": int(finite.size),
            "decided_at_median": float(np.median(finite)) if finite.size else None}

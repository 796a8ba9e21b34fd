"""Which attractor each start reached: a catalogue of the attractors of a grid, and matching.

Every point of a basins or fractions grid ends on some attractor; the point's record (flags,
class, window extrema, last lobe passages) describes it. How sharply it does depends on the
motion: a periodic orbit has the same extrema and lobe passages from any start; a motion still
converging (class ``regular``: decay times are 250-500 s, MODEL-NOTES §6) carries what is left
of its transient, which differs from start to start; and a chaotic one sampled over a 100 s
window shows extrema that scatter by tens of percent, sticks only now and then, and is sometimes
labelled unclassified or regular by the window's tests (docs/MODEL.md). So two points reached the
**same attractor** when

1. their bit-bounce flags are equal;
2. both or neither are chaotic (an unclassified point may go with either), and if neither is,
   their stick-slip flags are equal (a chaotic attractor's stick-slip is intermittent);
3. their window extrema agree: ``max((|dx_max| + |dx_min|) / (2 X),
   (|dphidot_max| + |dphidot_min|) / (2 W))`` at most :data:`MATCH_TOL` when both are periodic,
   :data:`MATCH_TOL_LOOSE` otherwise, with ``X`` the larger of the two x ranges (at least
   :data:`X_FLOOR`) and ``W`` the larger of the two phidot ranges (at least :data:`W_FLOOR`);
4. if neither is chaotic and both have at least :data:`MIN_SECTIONS` lobe passages: the
   symmetric mean nearest-neighbour distance between their section points in
   (x / X, phi_dot / W) is within the same tolerance.

The catalogue is built in point order (C order of the grid): a point joins the first entry
whose representative (the entry's first point) it matches, or opens a new entry. The result is
a pure function of the records in grid order, so it is the same whatever ran the points.

Along a parameter (``fractions``), each value's attractors are matched by the same test to the
latest representative of every attractor numbered so far, closest first, each at most once
(continuation in the sense of Attractors.jl's global continuation, which matches to the previous
value only; here an attractor absent for a value or two keeps its number); one not matched gets
a new number.
Failed points are labelled -1 and left out of the fractions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .basin_entropy import DEFAULT_BOX, BasinEntropy, basin_entropy

#: Largest normalised distance between two periodic points on the same attractor ...
MATCH_TOL = 0.1
#: ... and between two points not both periodic (converging or chaotic: their windows scatter).
MATCH_TOL_LOOSE = 0.3
#: Smallest x and phi_dot scales of the distance (below them differences are noise) [m], [rad/s].
X_FLOOR = 1.0e-5
W_FLOOR = 1.0e-2
#: Section points both records need before the lobe passages are compared.
MIN_SECTIONS = 4
#: Attractors a file can catalogue.
MAX_ATTRACTORS = 64
#: Section points kept per catalogue entry.
ENTRY_SECTIONS = 8
CHAOTIC = "chaotic"
UNCLASSIFIED = "unclassified"
PERIODIC = "periodic"


@dataclass(frozen=True)
class Records:
    """The per-point variables the matching reads, flattened in grid order."""

    ok: np.ndarray             # done and status 0
    stick_slip: np.ndarray
    bit_bounce: np.ndarray
    chaotic: np.ndarray
    unclassified: np.ndarray
    periodic: np.ndarray
    kind: np.ndarray           # attractor_class codes
    period: np.ndarray
    x_max: np.ndarray
    x_min: np.ndarray
    pd_max: np.ndarray
    pd_min: np.ndarray
    sections: np.ndarray       # (n, K, 5): t, x, x_dot, theta, phi_dot (NaN-padded)

    @classmethod
    def from_group(cls, g) -> Records:
        from .classify import CLASSES

        def flat(name):
            v = g[name][()]
            return v.reshape(-1, *v.shape[2:]) if v.ndim > 2 else v.reshape(-1)

        kind = flat("attractor_class")
        return cls(ok=(flat("done") == 1) & (flat("status") == 0),
                   stick_slip=flat("stick_slip"), bit_bounce=flat("bit_bounce"),
                   chaotic=kind == CLASSES.index(CHAOTIC),
                   unclassified=kind == CLASSES.index(UNCLASSIFIED),
                   periodic=kind == CLASSES.index(PERIODIC), kind=kind,
                   period=flat("period"),
                   x_max=flat("x_max"), x_min=flat("x_min"), pd_max=flat("phidot_max"),
                   pd_min=flat("phidot_min"),
                   sections=g["section_points"][()].reshape(-1, *g["section_points"].shape[-2:]))


def distance(r: Records, a: int, b: int) -> float:
    """The distance between the attractors of points a and b relative to the tolerance that
    applies to them (same attractor when <= 1), inf when they cannot be the same (module
    docstring)."""
    if r.bit_bounce[a] != r.bit_bounce[b]:
        return np.inf
    chaotic = r.chaotic[a] or r.chaotic[b]
    if chaotic and not ((r.chaotic[a] or r.unclassified[a]) and (r.chaotic[b] or r.unclassified[b])):
        return np.inf
    if not chaotic and r.stick_slip[a] != r.stick_slip[b]:
        return np.inf
    tol = MATCH_TOL if r.periodic[a] and r.periodic[b] else MATCH_TOL_LOOSE
    X = max(r.x_max[a] - r.x_min[a], r.x_max[b] - r.x_min[b], X_FLOOR)
    W = max(r.pd_max[a] - r.pd_min[a], r.pd_max[b] - r.pd_min[b], W_FLOOR)
    d = max((abs(r.x_max[a] - r.x_max[b]) + abs(r.x_min[a] - r.x_min[b])) / (2 * X),
            (abs(r.pd_max[a] - r.pd_max[b]) + abs(r.pd_min[a] - r.pd_min[b])) / (2 * W))
    if not chaotic:
        pa, pb = _section_cloud(r, a, X, W), _section_cloud(r, b, X, W)
        if len(pa) >= MIN_SECTIONS and len(pb) >= MIN_SECTIONS:
            gap = np.max(np.abs(pa[:, None, :] - pb[None, :, :]), axis=2)   # L-infinity, scaled
            d = max(d, gap.min(axis=1).mean(), gap.min(axis=0).mean())
    return float(d / tol)


def _section_cloud(r: Records, i: int, X: float, W: float) -> np.ndarray:
    s = r.sections[i]
    s = s[np.isfinite(s[:, 0])]
    return np.column_stack([s[:, 1] / X, s[:, 4] / W])


@dataclass
class Catalogue:
    """The attractors found, each by its representative point, and every point's label."""

    labels: np.ndarray                 # per point: entry number, -1 failed
    representatives: list[int]         # per entry: flat index of its first point

    def counts(self, points: np.ndarray | None = None) -> np.ndarray:
        lab = self.labels if points is None else self.labels[points]
        return np.bincount(lab[lab >= 0], minlength=len(self.representatives))


def catalogue(r: Records, points: np.ndarray | None = None) -> Catalogue:
    """Label the given points (all by default) in order against a catalogue built as they come."""
    n = r.ok.shape[0]
    points = np.arange(n) if points is None else points
    labels = np.full(n, -1, dtype=np.int64)
    reps: list[int] = []
    for i in points:
        if not r.ok[i]:
            continue
        for e, rep in enumerate(reps):
            if distance(r, rep, i) <= 1.0:
                labels[i] = e
                break
        else:
            labels[i] = len(reps)
            reps.append(int(i))
    return Catalogue(labels, reps)


def basins(r: Records) -> tuple[Catalogue, np.ndarray]:
    """The catalogue of a basins grid and each attractor's basin fraction (of the good points)."""
    cat = catalogue(r)
    counts = cat.counts()
    return cat, counts / max(int(r.ok.sum()), 1)


def continued(r: Records, shape: tuple[int, int]) -> tuple[Catalogue, np.ndarray]:
    """Attractors of a fractions grid (parameter x sample), numbered consistently along the
    parameter. Each value's attractors are matched, closest first and each at most once, to the
    latest representative of every attractor numbered so far — so one that vanishes for a value
    or two and comes back keeps its number. Returns the global catalogue (labels per point, a
    representative per attractor: its first point) and the fractions,
    float[n_parameter, n_attractors]."""
    from .mapper import number_along

    n_par, n_smp = shape
    labels = np.full(n_par * n_smp, -1, dtype=np.int64)
    reps: list[int] = []
    latest: dict[int, int] = {}            # global id -> its latest representative
    for i in range(n_par):
        local = catalogue(r, np.arange(i * n_smp, (i + 1) * n_smp))
        assign = number_along(latest, local.representatives, lambda a, b: distance(r, a, b),
                              1.0, len(reps))
        reps += [rep for e, rep in enumerate(local.representatives) if assign[e] >= len(reps)]
        mine = local.labels[i * n_smp:(i + 1) * n_smp]
        labels[i * n_smp:(i + 1) * n_smp] = [assign[e] if e >= 0 else -1 for e in mine]
    cat = Catalogue(labels, reps)
    fractions = np.zeros((n_par, len(reps)))
    for i in range(n_par):
        lab = labels[i * n_smp:(i + 1) * n_smp]
        good = lab[lab >= 0]
        if good.size:
            fractions[i] = np.bincount(good, minlength=len(reps)) / good.size
    return cat, fractions


def entries(r: Records, cat: Catalogue) -> dict[str, np.ndarray]:
    """What the file keeps of each entry: its representative's class, flags, extrema and first
    :data:`ENTRY_SECTIONS` section points, and how many points reached it."""
    reps = np.asarray(cat.representatives, dtype=np.int64)
    return {
        "attractor_class": r.kind[reps], "stick_slip": r.stick_slip[reps],
        "bit_bounce": r.bit_bounce[reps], "period": r.period[reps], "x_max": r.x_max[reps],
        "x_min": r.x_min[reps], "phidot_max": r.pd_max[reps], "phidot_min": r.pd_min[reps],
        "representative": reps, "points": cat.counts(),
        "section_points": r.sections[reps][:, -ENTRY_SECTIONS:, :],
    }


def analyse(f) -> tuple[Catalogue, np.ndarray]:
    """Catalogue the attractors of an open basins or fractions file whose points are all done,
    and write the catalogue, the labels and the fractions into it (store.write_catalogue); a
    basins file also gets the basin entropy of its label map (:func:`map_entropy`,
    store.write_basin_entropy). Fractions get none: their starts are random, not a 2-D map."""
    from .store import write_basin_entropy, write_catalogue

    kind = str(f.attrs["sweep"])
    g = f[kind]
    r = Records.from_group(g)
    if "mapped" in g:                  # mapped against an atlas (drillsweep.mapper)
        from .mapper import catalogue_entries, mapped_catalogue, read_atlases
        from .transients import communicating

        classes = communicating(f, [len(a) for a in read_atlases(f)])
        mc = mapped_catalogue(f, r, classes)
        cat, frac = Catalogue(mc.labels, [e.representative for e in mc.entries]), mc.fraction
        found = catalogue_entries(mc.entries, mc.labels, ENTRY_SECTIONS)
        from .transients import analyse as transients_analyse

        transients_analyse(f, mc.numbers, frac, mc.member_entries, mc.alias)
    elif kind == "basins":
        cat, frac = basins(r)
        found = entries(r, cat)
    else:
        cat, frac = continued(r, g["done"].shape)
        found = entries(r, cat)
    write_catalogue(f, kind, cat.labels, found, frac)
    if kind == "basins":
        write_basin_entropy(f, map_entropy(g["attractor"][()]).as_dict())
    if "mapped" in g:
        from .mapper import MATCH_CELLS

        for key in attributes():           # a re-analysis of a file catalogued the old way
            if key in f.attrs:
                del f.attrs[key]
        f.attrs["match_cells"] = MATCH_CELLS
    else:
        for key, value in attributes().items():
            f.attrs[key] = value
    return cat, frac


def attributes() -> dict[str, object]:
    """How the points were matched (file attributes)."""
    return {"match_tolerance": MATCH_TOL, "match_tolerance_loose": MATCH_TOL_LOOSE,
            "match_x_floor": X_FLOOR, "match_phidot_floor": W_FLOOR,
            "match_min_sections": MIN_SECTIONS}


def map_entropy(labels: np.ndarray) -> BasinEntropy:
    """The basin entropy of a basins grid's stored labels (drillsweep.basin_entropy) at the fixed
    box of :data:`~drillsweep.basin_entropy.DEFAULT_BOX` cells, so that files compare. A grid
    narrower than the box has no box to average: NaN entropies and an undetermined verdict with
    the reason, not an error (a small test grid is still a good file)."""
    labels = np.asarray(labels)
    if min(labels.shape) >= DEFAULT_BOX:
        return basin_entropy(labels, DEFAULT_BOX)
    n0, n1 = labels.shape
    return BasinEntropy(S_b=np.nan, S_bb=np.nan, box=DEFAULT_BOX, n_boxes=0, n_boundary=0,
                        n_attractors=int(np.unique(labels[labels >= 0]).size),
                        verdict="undetermined", test="", left_out=int(labels.size),
                        reason=f"the {n0} x {n1} grid is narrower than the {DEFAULT_BOX}-cell box")

"""Which attractor a start reaches, without a fixed horizon: a recurrences mapper on the section.

In the spirit of Attractors.jl's ``AttractorsViaRecurrences`` (Datseris & Wagemakers, Chaos 32,
023104, 2022), on the lobe-passage section of :mod:`drillsweep.classify`. Each passage
(x, x_dot, theta, phi_dot) falls in a **cell**: floor(x / (c s_0)), floor(x_dot / (c s_0 n_b
omega_mr)), floor(phi_dot / (c omega_mr / 10)) with the cell size ``c`` (:data:`CELL`, in units
of :func:`drillsweep.classify.section_scales`; the table angle theta is left out: it follows the
other three closely and a fourth axis multiplies the cells a chaotic state needs, so that it
takes several times longer to recur). A start is run in pieces (:class:`MapRun`) and its
passages are followed one by one (:class:`Tracker`):

* **known attractor**: :data:`HITS` consecutive passages in the cells of one attractor of the
  atlas, visiting about as many distinct cells as it does (its *spread*, :class:`Tracker`),
  label the start with it, and its run stops (the early stop);
* **new attractor**: :data:`RECURRENCES` consecutive passages in cells the start itself has
  visited before declare that it has found an attractor; it then runs :data:`LOCATE` passages
  more, whose cells are the attractor's. A locate window of which less than
  :data:`LOCATE_SEEN` falls in cells seen before it is a start still on its way (a slow
  approach, or a chaotic transient that it left): the recurrence count starts again from there.
  This is the mapper's guard against the first failure mode of the research note
  (``../shared/research/attractor-identification.md``): slow convergence read as an attractor;
* **stuck**: a piece without a lobe passage and with the bit stuck throughout: its own label
  (a start that sticks forever has no passages to follow);
* **unmapped**: none of these by the maximum span ``t_max``.

A grid is mapped in two stages, each a pure function of the spec, so that the answer is the same
wherever the points run. **Learn**: :data:`LEARN` starts spread evenly over the grid (per value
of the parameter, for ``fractions``) are mapped with an empty atlas; the cells of the attractors
they locate make the **atlas**, in learn order, an attractor that shares at least
:data:`MERGE_SHARE` of its cells (of the smaller set) with one before it being the same one found
twice (merged, not an error: the second failure mode) when their spreads are alike too
(:func:`alike`). **Map**: every start is then mapped against the frozen atlas; a start that
finds an attractor the atlas lacks is labelled *new* and keeps its last passages; the catalogue
(:func:`mapped_catalogue`) joins a new one to the atlas attractor whose cells hold
:data:`JOIN_SHARE` of its passages (spreads alike), else to the first new one it is
:func:`alike`, else to the entry within :data:`JOIN_CELLS` of it (:func:`set_distance`), else
opens an entry; escape members that found an attractor the atlas lacks are placed the same way
(drillsweep.transients). Crossings that graze (phi_dot -> 0+,
where the section is ill-conditioned) fall in the cells of the lowest phi_dot row and need no
special case: they are passages of the attractor like the others.

Each attractor of the atlas keeps its cells and a window of the start that found it, run on
from the end of its locate passages for :data:`drillsweep.decide.FINAL_WINDOW` seconds with the
tangent (class with the exponent, flags, extrema and last passages: over the attractor, not over
a start's transient).
Along a parameter (``fractions``), attractors of neighbouring values are matched by the
modified Hausdorff distance between their cells (:func:`set_distance`), closest first, only
when their spreads are alike (:func:`entry_distance`); before that, at each value, atlas
attractors found twice are joined (:func:`coincident`, and chaotic ones whose escape members
reach each other, drillsweep.transients.communicating; docs/MODEL.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .params import Params
from .settings import FINAL_WINDOW, Settings

#: Cell size in units of the section scales (x: s_0, x_dot: s_0 n_b omega_mr, phi_dot:
#: omega_mr / 10). Measured at 2690 m (5000 lbf): the small chaotic state fills 181 cells, the
#: large stick-slipping attractor 144, none shared; at half the size the small state does not
#: recur 100 times in a row within 1200 s.
CELL = 4.0
#: Consecutive passages in already visited cells of its own that declare a new attractor.
RECURRENCES = 100
#: Passages run after that whose cells are the attractor's.
LOCATE = 600
#: Fraction of the locate passages that must fall in cells seen before them.
LOCATE_SEEN = 0.9
#: Consecutive passages in one atlas attractor's cells that label a start with it.
HITS = 30
#: Shared cells (of the smaller set) at which two located attractors are the same one.
MERGE_SHARE = 0.1
#: A streak of HITS passages labels a start with an attractor only if the distinct cells it
#: visits are within this fraction of the attractor's spread, both ways; two located attractors
#: are one only if their spreads are (:func:`alike`).
SPREAD_FRACTION = 0.5
#: Starts mapped with an empty atlas to learn it (per parameter value for fractions).
LEARN = 16
#: [s] Pieces a start is run in; the tracker reads each piece's passages.
PIECE = 50.0
#: [s] Default maximum span of a start.
T_MAX = 3000.0
#: Lobe passages kept per piece, per lobe rate n_b omega_mr / 2 pi (slip phases turn faster).
PASSAGE_MARGIN = 3.0
#: Labels of a start that reached no atlas attractor.
NEW, STUCK, UNMAPPED, FAILED = -2, -3, -4, -5
#: Cell keys pack three cell indices of |index| < 2**20 into one int64.
_OFF = 1 << 20
_SPAN = 1 << 21


@dataclass(frozen=True)
class MapperSettings:
    """How starts are mapped (module docstring); part of the spec."""

    cell: float = CELL
    recurrences: int = RECURRENCES
    locate: int = LOCATE
    hits: int = HITS
    learn: int = LEARN
    piece: float = PIECE
    t_max: float = T_MAX

    def to_dict(self) -> dict[str, object]:
        return {"cell": self.cell, "recurrences": self.recurrences, "locate": self.locate,
                "hits": self.hits, "learn": self.learn, "piece": self.piece, "t_max": self.t_max,
                "locate_seen": LOCATE_SEEN, "merge_share": MERGE_SHARE}


def check_mapper(m: MapperSettings) -> MapperSettings:
    """One-line InputErrors for settings the mapper cannot work with."""
    if not (math.isfinite(m.cell) and m.cell > 0):
        raise InputError(f"--cell must be positive, got {m.cell:g}")
    for name, v in (("--recurrences", m.recurrences), ("--locate", m.locate),
                    ("--hits", m.hits), ("--learn", m.learn)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InputError(f"{name} must be a whole number of at least 1, got {v!r}")
    if not (math.isfinite(m.piece) and m.piece > 0):
        raise InputError(f"--piece must be positive, got {m.piece:g}")
    if not (math.isfinite(m.t_max) and m.t_max >= m.piece):
        raise InputError(f"--t-max {m.t_max:g} s must be at least one piece ({m.piece:g} s)")
    return m


def cell_widths(params: Params, cell: float) -> np.ndarray:
    """Widths of the cells in (x, x_dot, phi_dot) [m, m/s, rad/s]."""
    from .classify import section_scales
    from .params import derive

    c = derive(params)
    s = section_scales(c.s_0, c.n_b, c.omega_mr)
    return cell * np.array([s[0], s[1], s[3] / 10.0])


def cell_keys(points: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """The cell key (int64) of each section point (n, 4: x, x_dot, theta, phi_dot)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 4)[:, [0, 1, 3]]
    idx = np.clip(np.floor(pts / widths), -_OFF + 1, _OFF - 1).astype(np.int64) + _OFF
    return (idx[:, 0] * _SPAN + idx[:, 1]) * _SPAN + idx[:, 2]


def key_cells(keys: np.ndarray) -> np.ndarray:
    """The cell indices (n, 3) of keys (the inverse of :func:`cell_keys`)."""
    keys = np.asarray(keys, dtype=np.int64)
    return np.column_stack([keys // (_SPAN * _SPAN), (keys // _SPAN) % _SPAN, keys % _SPAN]) - _OFF


def set_distance(a: np.ndarray, b: np.ndarray, widths: np.ndarray) -> float:
    """The modified Hausdorff distance (Dubuisson & Jain 1994) between two point clouds (n, 3)
    in cells of ``widths``: the larger of the two mean distances from a point of one to the
    nearest of the other (L-infinity). Unlike the Hausdorff distance (the larger maximum) it
    does not hinge on the one cell a short locate window visited and the other's did not:
    measured along 2650-2750 m, the large attractor at neighbouring lengths is 0.7-0.9 cells
    from itself and 5-5.5 cells from the small state (Hausdorff 2-4 and 11)."""
    return max(directed_distance(a, b, widths), directed_distance(b, a, widths))


def directed_distance(a: np.ndarray, b: np.ndarray, widths: np.ndarray) -> float:
    """The mean distance from a point of cloud ``a`` to the nearest of ``b`` (L-infinity, in
    cells of ``widths``): how far a sample ``a`` lies from a set ``b``."""
    if not len(a) or not len(b):
        return math.inf
    d = np.max(np.abs(a[:, None, :] - b[None, :, :]) / widths, axis=2)
    return float(d.min(axis=1).mean())


def share(a: np.ndarray, b: np.ndarray) -> float:
    """Shared cells of two sorted key sets, as a fraction of the smaller one."""
    if not len(a) or not len(b):
        return 0.0
    return np.intersect1d(a, b, assume_unique=True).size / min(len(a), len(b))


def spread(keys, window: int) -> float:
    """The mean number of distinct cells in windows of ``window`` consecutive passages (all
    passages if fewer): how many cells a stretch of the motion visits. A periodic orbit of p
    passages visits at most p."""
    keys = list(keys)
    w = min(window, len(keys))
    if w == 0:
        return 0.0
    starts = range(0, len(keys) - w + 1, max(1, w // 3))
    return float(np.mean([len(set(keys[s:s + w])) for s in starts]))


@dataclass
class Tracker:
    """The recurrence state of one start, fed its passages' cell keys in time order.

    ``cells``: per atlas attractor of this value its sorted cell keys, ``spreads`` its
    :func:`spread`. A small attractor may lie in cells of a large one (an in-contact orbit
    inside the cloud of a chaotic bouncing state): so the hits are counted per attractor, and a
    streak of ``hits`` passages labels the start with an attractor only if the number of
    distinct cells it visits is within :data:`SPREAD_FRACTION` of that attractor's spread, both
    ways (a start parked on the small orbit does not look like the chaotic state that passes
    through its cells, nor a start on the chaotic state like the orbit). ``home``:
    an escape member's own attractor, which its recurrences do not count as new. A member's
    arrival on another attractor is confirmed: after the streak of ``hits`` passages,
    LOCATE_SEEN of the next ``locate`` passages must fall in that attractor's cells too (its
    escape time is still the streak's first passage). Measured at 72, 76 and 80 RPM
    (10000 lbf, 4000 m): members of the chaotic state passed 30 passages through the cells of
    the in-contact orbit's slow approach and were counted as escaped within 0.02-85 s, while
    ``escape`` from the zero start's state gives lifetimes of 1.6e3-3.1e4 s. A new
    attractor it finds is located twice: the second locate window must fall in the first one's
    cells (LOCATE_SEEN of it), as the passages of an attractor do. Its home's cells are not in
    its atlas, and a quiet stretch of a chaotic home passes one window (measured at 64-66 RPM, 10000 lbf, 4000 m: members of the chaotic state located
    states of spread 9-11 against its 23, and run on from there each went back into the
    chaotic state within 500 s)."""

    m: MapperSettings
    cells: tuple = ()                  # per attractor, sorted keys
    spreads: tuple = ()                # per attractor, spread()
    home: tuple | None = None          # an escape member's own attractor (keys, spread)
    visited: set = field(default_factory=set)
    recurring: int = 0
    locating: list | None = None
    seen: set | None = None
    counts: np.ndarray | None = None
    recent: list = field(default_factory=list)
    label: int | None = None           # set when decided
    found: np.ndarray | None = None    # a new attractor's cells ...
    found_spread: float = math.nan     # ... and its spread
    n_seen: int = 0                    # passages fed so far
    streak_first: int = -1             # the first passage of the streak that labelled it
    confirming: tuple | None = None    # an escape member's first locate window (keys, spread)
    pending: tuple | None = None       # an escape member's arrival: (attractor, streak, inside)
    _recur_first: int = -1

    def feed(self, keys: np.ndarray) -> int:
        """Take passages until the start is labelled; returns how many were used."""
        keys = np.asarray(keys, dtype=np.int64)
        inside = np.zeros((len(keys), len(self.cells)), dtype=bool)
        for a, cells in enumerate(self.cells):
            if len(cells):
                where = np.minimum(np.searchsorted(cells, keys), len(cells) - 1)
                inside[:, a] = cells[where] == keys
        if self.counts is None:
            self.counts = np.zeros(len(self.cells), dtype=np.int64)
        for n, key in enumerate(keys.tolist()):
            self.n_seen += 1
            self.recent = (self.recent + [key])[-self.m.hits:]
            self.counts = np.where(inside[n], self.counts + 1, 0)
            if self.pending is not None:        # an escape member's arrival, being confirmed
                a, first, passages = self.pending
                passages.append(bool(inside[n, a]))
                if len(passages) < self.m.locate:
                    continue
                self.pending = None
                if np.mean(passages) >= LOCATE_SEEN:
                    self.label, self.streak_first = a, first
                    return n + 1
                self.counts[:] = 0
                continue
            for a in np.flatnonzero(self.counts >= self.m.hits):
                if _similar(len(set(self.recent)), self.spreads[a]):
                    if self.home is not None:
                        self.pending = (int(a), self.n_seen - self.m.hits, [])
                        break
                    self.label, self.streak_first = int(a), self.n_seen - self.m.hits
                    return n + 1
            if self.pending is None and self._recur(key):
                self.streak_first = self._recur_first
                return n + 1
        return len(keys)

    def _recur(self, key: int) -> bool:
        if self.locating is not None:
            self.locating.append(key)
            if len(self.locating) < self.m.locate:
                return False
            inside = sum(k in self.seen for k in self.locating) / len(self.locating)
            found = np.unique(np.array(self.locating, dtype=np.int64))
            sp = spread(self.locating, self.m.hits)
            if inside >= LOCATE_SEEN and not (self.home is not None
                                              and alike(self.home[0], self.home[1], found, sp)):
                if self.home is not None and self.confirming is None:
                    # an escape member's find is located twice (its home's cells are not in its
                    # atlas, so a quiet stretch of the home could pass for a new attractor)
                    self.confirming = (found, sp)
                    self.locating, self.seen = [], self.seen | set(self.locating)
                    return False
                if self.confirming is None or np.isin(
                        self.locating, self.confirming[0]).mean() >= LOCATE_SEEN:
                    found, sp = self.confirming or (found, sp)
                    self.label, self.found, self.found_spread = NEW, found, sp
                    return True
            self.visited, self.recurring = set(self.locating), 0     # still on its way
            self.locating = self.seen = self.confirming = None
            return False
        if key in self.visited:
            self.recurring += 1
            if self.recurring >= self.m.recurrences:
                self.locating, self.seen = [], set(self.visited)
                self._recur_first = self.n_seen - self.recurring
        else:
            self.visited.add(key)
            self.recurring = 0
        return False


@dataclass(frozen=True)
class MapRun:
    """Maps one start in pieces against an atlas (a point runner: picklable, so loky and dask
    workers take it). ``atlases``: per value of ``along`` (the parameter of a fractions grid,
    None for basins), each atlas attractor's sorted cell keys and spread. Returns the point
    record of its last piece (stitched like an escape member) with ``mapped``, ``mapped_at`` (the
    first passage of the streak that labelled it) and ``t_simulated``; while learning
    (``learning``) also ``cells`` and ``spread`` of a new attractor and ``placed_state``,
    ``placed_phi_mr``, where its locate passages ended. ``home``: an escape member's own
    attractor (drillsweep.transients), whose cells it is not labelled with nor leaves for."""

    m: MapperSettings
    along: str | None = None
    atlases: tuple = ()               # ((value, cells per attractor, spreads), ...)
    learning: bool = False
    home: tuple | None = None         # an escape member's own attractor (keys, spread)

    def atlas(self, params: Params) -> tuple[tuple, tuple]:
        value = None if self.along is None else float(getattr(params, self.along))
        for v, cells, spreads in self.atlases:
            if v == value or self.along is None:
                return tuple(cells), tuple(spreads)
        return (), ()

    def __call__(self, params: Params, settings: Settings, state: np.ndarray, phi_mr0: float
                 ) -> dict[str, object]:
        from .decide import run_pieces, stitch
        from .escape import piece_plan
        from .params import derive
        from .sweep import point_record

        c = derive(params)
        keep = math.ceil(self.m.piece * PASSAGE_MARGIN * c.n_b * c.omega_mr / (2.0 * math.pi))
        base = settings.replace(transient=0.0, classify=True, horizon="fixed", shoot=False,
                                max_sections=max(settings.max_sections, keep))
        ends, plan = piece_plan(base, self.m.piece, self.m.t_max)
        tracker = Tracker(self.m, *self.atlas(params), home=self.home)
        widths = cell_widths(params, self.m.cell)
        y0 = np.array(state, dtype=np.float64)
        pieces, t, at, times = [], 0.0, math.nan, []
        for end, p in zip(ends, run_pieces(params, plan, y0, phi_mr0)):
            pieces.append(p)
            if not p.ok:
                tracker.label = FAILED
                break
            t = end
            sec = np.asarray(p.sections, dtype=np.float64)
            if sec.shape[0] == 0:
                if p.stick_fraction >= 1.0:
                    tracker.label, at = STUCK, end
                    break
            else:
                times += (sec[:, 0] + end - p.settings.t_end).tolist()
                tracker.feed(cell_keys(sec[:, 1:], widths))
                if tracker.label is not None:
                    at = float(times[tracker.streak_first])
                    break
        placed = pieces[-1].handover() if pieces[-1].ok else (y0, phi_mr0)
        if (self.learning or self.home is not None) and tracker.label == NEW:
            # the attractor's own window, with the exponent: its class, flags and extrema (a
            # learn start's, or an escape member's that found one the atlas lacks)
            state, phi = placed
            window = base.replace(t_end=FINAL_WINDOW, max_sections=max(
                base.max_sections, math.ceil(FINAL_WINDOW / self.m.piece * keep)))
            pieces.append(next(run_pieces(params, [(window, True)], state, phi)))
            t += FINAL_WINDOW

        last = pieces[-1]
        start = t - last.settings.t_end if last.ok else t
        rec = point_record(stitch(base.replace(t_end=max(self.m.t_max, t)), y0, phi_mr0,
                                  pieces, last, start, None))
        rec["mapped"] = UNMAPPED if tracker.label is None else tracker.label
        rec["mapped_at"] = at
        rec["t_simulated"] = float(sum(q.t_reached for q in pieces))
        if self.learning:
            rec["cells"] = tracker.found if tracker.found is not None else np.zeros(0, np.int64)
            rec["spread"] = tracker.found_spread
            # where the locate passages ended: on the attractor (escape members start here)
            rec["placed_state"], rec["placed_phi_mr"] = np.asarray(placed[0]), float(placed[1])
        return rec

    def to_dict(self) -> dict[str, object]:
        return self.m.to_dict()


# --- the atlas ------------------------------------------------------------------------------------

def learn_points(n_points: int, learn: int) -> list[int]:
    """The flat indices of the learn starts among ``n_points``: ``learn`` evenly spread."""
    n = min(learn, n_points)
    return sorted({int(i * n_points // n) for i in range(n)})


@dataclass(eq=False)
class Attractor:
    """One attractor of the atlas: its cells and the learn record that located it."""

    keys: np.ndarray
    record: dict
    learned_from: int
    spread: float = math.nan      # spread() of its locate passages


def alike(keys_a: np.ndarray, spread_a: float, keys_b: np.ndarray, spread_b: float) -> bool:
    """Whether two located attractors are one found twice: they share :data:`MERGE_SHARE` of
    the smaller cell set and visit cells alike (spreads within :data:`SPREAD_FRACTION` of each
    other: an orbit of three cells inside a chaotic state's cloud is not that state)."""
    return share(keys_a, keys_b) >= MERGE_SHARE and _similar(spread_a, spread_b)


def settled_window(record: dict, spread_located: float, widths: np.ndarray, hits: int
                   ) -> tuple[np.ndarray, float] | None:
    """The cell keys and spread of a located attractor's window (its last lobe passages, run
    on after the locate passages: over the attractor) when its locate passages were an
    approach: the window is not chaotic and visits fewer than SPREAD_FRACTION as many cells per
    stretch as they did; else None. (A slowly converging in-contact orbit's locate passages
    span 16-77 cells, spread 2.6-5.2, at 72-80 RPM, 10000 lbf, 4000 m, while its window's last
    passages lie within 4e-6 m of one another; a large stick-slipping attractor's window, spread
    28 as its locate passages, is a sparse sample of its 300 cells and not used.)"""
    from .classify import CLASSES

    if int(record["attractor_class"]) == CLASSES.index("chaotic"):
        return None
    sec = np.asarray(record["section_points"], dtype=np.float64)
    sec = sec[np.isfinite(sec[:, 0])]
    if not len(sec):
        return None
    seq = cell_keys(sec[:, 1:], widths)
    sp = spread(seq.tolist(), hits)
    if _similar(sp, spread_located) or sp > spread_located:
        return None
    return np.unique(seq), sp


def build_atlas(learned: list[tuple[int, dict]], widths: np.ndarray | None = None,
                hits: int = HITS) -> list[Attractor]:
    """The attractors the learn records located, merged in learn order (module docstring); with
    the value's cell ``widths``, an attractor whose locate passages were an approach takes the
    cells of its window (:func:`settled_window`): the cells a start must stay in to be on it."""
    atlas: list[Attractor] = []
    for k, rec in learned:
        if rec.get("mapped") != NEW or not len(rec["cells"]):
            continue
        keys = np.asarray(rec["cells"], dtype=np.int64)
        settled = None if widths is None else settled_window(rec, rec["spread"], widths, hits)
        if settled is not None:
            keys, rec = settled[0], {**rec, "spread": settled[1]}
        same = [a for a in atlas if alike(a.keys, a.spread, keys, rec["spread"])]
        if same:
            same[0].keys = np.union1d(same[0].keys, keys)
            for other in same[1:]:
                same[0].keys = np.union1d(same[0].keys, other.keys)
            atlas = [a for a in atlas if not any(a is o for o in same[1:])]
        else:
            atlas.append(Attractor(keys, rec, k, float(rec["spread"])))
    return atlas


def atlas_cells(atlas: list[Attractor]) -> tuple[tuple, tuple]:
    """(cell keys per attractor, spread per attractor) of an atlas, as the Tracker takes them."""
    return tuple(a.keys for a in atlas), tuple(a.spread for a in atlas)


# --- the learn stage ------------------------------------------------------------------------------

def learn(spec, backend) -> tuple[list[list[Attractor]], float]:
    """Map the learn starts of ``spec`` (a basins or fractions GridSpec with a mapper) with an
    empty atlas on ``backend`` and build one atlas per value of the parameter (one for basins);
    returns them and the seconds the learn starts simulated. A pure function of the spec: each
    start is, and the atlas is built in learn order."""
    n_rows, per_row = spec.rows
    runner = MapRun(spec.mapper, spec.along, (), learning=True)
    wave = []
    for i in range(n_rows):
        for j in learn_points(per_row, spec.mapper.learn):
            k = i * per_row + j
            wave.append(((i, k), (spec.point_params(spec.group, k), spec.settings,
                                  *spec.start_state(spec.group, k), runner)))
    with backend:
        records = dict(backend.map(wave))
    atlases = [build_atlas([(k, records[(i, k)]) for (ii, k) in sorted(records) if ii == i],
                           cell_widths(spec.row_params(i), spec.mapper.cell), spec.mapper.hits)
               for i in range(n_rows)]
    return atlases, float(sum(rec["t_simulated"] for _, rec in sorted(records.items())))


def read_atlases(f) -> list[list[Attractor]]:
    """The atlases stored in an open file (store.atlas), one per parameter value."""
    from .store.atlas import read_atlas

    return [[Attractor(*a) for a in atlas] for atlas in read_atlas(f)]


def attach(spec, atlases: list[list[Attractor]]):
    """The spec whose point runner maps against ``atlases`` (one per parameter value)."""
    from dataclasses import replace

    values = ([None] if spec.along is None
              else [float(v) for v in spec.axes[0].values])
    table = tuple((v, *atlas_cells(a)) for v, a in zip(values, atlases))
    return replace(spec, atlases=table, atlas_list=tuple(tuple(a) for a in atlases))


def json_settings(f) -> dict:
    """The mapper settings a file's atlas was learnt with."""
    import json

    return json.loads(str(f["atlas"].attrs["mapper_json"]))


def with_atlas(spec, writer, backend, quiet: bool = False):
    """The spec ready to map its points: the atlas read from the file (a resume, a shard) or
    learnt now and written into it first (store.atlas)."""
    import sys

    from .store.atlas import has_atlas, write_atlas
    from .sweep import _Interrupts

    f = writer.f
    if has_atlas(f):
        return attach(spec, read_atlases(f))
    n_rows, per_row = spec.rows
    pts = learn_points(per_row, spec.mapper.learn)
    if not quiet:
        rows = f" at each of {n_rows} values" if spec.along is not None else ""
        print(f"learning the atlas from {len(pts)} starts{rows}", file=sys.stderr)
    with _Interrupts():
        atlases, simulated = learn(spec, backend)
    widths = [cell_widths(spec.row_params(i), spec.mapper.cell) for i in range(n_rows)]
    write_atlas(f, atlases, spec.mapper.to_dict(), pts, np.array(widths), simulated)
    return attach(spec, atlases)


# --- the catalogue of a mapped grid ---------------------------------------------------------------

#: Along a parameter, attractors of neighbouring values are the same one when their modified
#: Hausdorff distance (:func:`set_distance`) is at most this many cells (of the later value).
MATCH_CELLS = 2.0
#: A new attractor joins an atlas one when this share of its passages lie in its cells and it
#: visits cells alike (spreads within SPREAD_FRACTION).
JOIN_SHARE = 0.5
#: ... or when its passages are within this many cells of an entry's (set_distance).
JOIN_CELLS = 1.0


@dataclass
class _Entry:
    """One attractor of one parameter value in a mapped grid's catalogue."""

    record: dict            # class, flags, extrema, section_points
    representative: int     # flat grid index
    cloud: np.ndarray       # (n, 3) section points (x, x_dot, phi_dot) [SI], for matching
    stuck: bool = False
    spread: float = math.nan  # spread() of its passages (NaN: unknown)


def _cloud_of_keys(keys: np.ndarray, widths: np.ndarray) -> np.ndarray:
    return (key_cells(keys) + 0.5) * widths


def _cloud_of_sections(sec: np.ndarray) -> np.ndarray:
    s = sec[np.isfinite(sec[:, 0])]
    return s[:, [1, 2, 4]]


def alike_spreads(a: float, b: float) -> bool:
    """Whether two catalogue entries' spreads are alike: within SPREAD_FRACTION with one cell of
    slack. A spread counts distinct cells, and a point-like state's is uncertain by a cell (a
    cell boundary through it, a last turn of its approach): the small state at 48 and 50 RPM
    (10000 lbf, 4000 m) has spreads 3 and 1; the in-contact orbit at 76 RPM (5) and the chaotic
    state at 78 RPM (19) are not alike."""
    return _similar(a + 1.0, b + 1.0)


def _similar(a: float, b: float) -> bool:
    lo, hi = sorted((float(a), float(b)))
    return lo >= SPREAD_FRACTION * hi


def _atlas_entry(a: Attractor, widths: np.ndarray, hits: int) -> _Entry:
    """An atlas attractor's entry, matched by the cells of its locate passages and their
    spread, or, where those were an approach (:func:`settled_window`; an atlas learnt before
    the atlas took such windows' cells), by its window's last lobe passages."""
    settled = settled_window(a.record, a.spread, widths, hits)
    if settled is None:
        return _Entry(a.record, a.learned_from, _cloud_of_keys(a.keys, widths), spread=a.spread)
    sec = np.asarray(a.record["section_points"], dtype=np.float64)
    return _Entry(a.record, a.learned_from, _cloud_of_sections(sec), spread=settled[1])


def _row_entries(r, atlas: list[Attractor], mapped: np.ndarray, points: np.ndarray,
                 widths: np.ndarray, hits: int, escapes: list[tuple] = ()
                 ) -> tuple[list[_Entry], np.ndarray, list[int]]:
    """The entries of one value (its atlas, then new attractors and stuck starts in point order,
    then attractors only escape members found) and each of its points' local label (-1 failed,
    -2 not catalogued), and the local entry of each of ``escapes`` (the last lobe passages of
    members that found an attractor the atlas lacks, with what their windows say of it;
    representative -1: no grid point)."""
    entries = [_atlas_entry(a, widths, hits) for a in atlas]
    labels = np.full(len(points), -1, dtype=np.int64)
    stuck_entry = None
    new_entries: list[tuple[int, np.ndarray, float]] = []   # (entry, first keys, spread)

    def place(sec: np.ndarray, record: dict, representative: int) -> int:
        """A new attractor's entry: an atlas one it lies in or next to, a new one it is alike or
        next to (within :data:`JOIN_CELLS` by set_distance), or its own. (Its passages are
        few, 32: two samples of one orbit, one still converging, may share no cell.)"""
        seq = cell_keys(sec[np.isfinite(sec[:, 0])][:, 1:], widths)
        keys, sp = np.unique(seq), spread(seq.tolist(), hits)
        cloud = _cloud_of_sections(sec)
        inside = [np.isin(keys, a.keys).mean() if len(keys) and _similar(sp, a.spread)
                  else 0.0 for a in atlas]
        if inside and max(inside) >= JOIN_SHARE:
            return int(np.argmax(inside))
        for e, first, first_sp in new_entries:
            if alike(first, first_sp, keys, sp):
                return e
        # (the larger mean of the two ways: a small orbit inside a chaotic state's cloud is
        # near it one way and far the other; or, to an entry that visits cells alike, one way,
        # from its 32 passages, a sparse sample of the attractor, to the entry's cells)
        near = [(min(set_distance(cloud, entries[e].cloud, widths),
                     directed_distance(cloud, entries[e].cloud, widths)
                     if alike_spreads(sp, entries[e].spread) else math.inf), e)
                for e in [*range(len(atlas)), *(e for e, _, _ in new_entries)]]
        if near and min(near)[0] <= JOIN_CELLS:
            return min(near)[1]
        new_entries.append((len(entries), keys, sp))
        entries.append(_Entry(record, representative, cloud, spread=sp))
        return len(entries) - 1

    for n, k in enumerate(points):
        if not r.ok[k] or mapped[k] in (FAILED, -1):
            continue
        m = int(mapped[k])
        if m >= 0:
            labels[n] = m
        elif m == UNMAPPED:
            labels[n] = -2
        elif m == STUCK:
            if stuck_entry is None:
                stuck_entry = len(entries)
                entries.append(_Entry(_record(r, k), int(k), np.zeros((0, 3)), stuck=True))
            labels[n] = stuck_entry
        else:                                            # NEW: join, or open an entry
            labels[n] = place(r.sections[k], _record(r, k), int(k))
    found = [place(sec, _escape_record(sec, rec), -1) for sec, rec in escapes]
    return entries, labels, found


def _escape_record(sec: np.ndarray, window: dict) -> dict:
    """What a member says of an attractor only escape members found: the class, flags and
    extrema of its window over it (store.transients.destination_record), and its last passages;
    in a file written before members had windows (class -1), x / phi_dot range over those
    passages."""
    s = sec[np.isfinite(sec[:, 0])]
    if int(window["attractor_class"]) >= 0:
        return {**window, "section_points": sec}
    return {"attractor_class": -1, "stick_slip": -1, "bit_bounce": -1, "period": -1,
            "x_max": float(s[:, 1].max()) if len(s) else math.nan,
            "x_min": float(s[:, 1].min()) if len(s) else math.nan,
            "phidot_max": float(s[:, 4].max()) if len(s) else math.nan,
            "phidot_min": float(s[:, 4].min()) if len(s) else math.nan, "section_points": sec}


def entry_distance(a: _Entry, b: _Entry, widths: np.ndarray) -> float:
    """:func:`set_distance` between two entries' clouds, infinite when their spreads are not
    alike (:data:`SPREAD_FRACTION`, as the Tracker labels a start: cells of c = 4 section scales
    are coarse, and a small in-contact orbit's cells lie within a cell or two of the chaotic
    state around it; measured along 40-80 RPM at 10000 lbf, 0.55 cells between the chaotic
    state at 78 RPM, spread 19, and the 77-cell regular state at 76 RPM, spread 5); stuck
    entries are at 0 from each other and infinitely far from the others."""
    if a.stuck or b.stuck:
        return 0.0 if a.stuck and b.stuck else math.inf
    if (math.isfinite(a.spread) and math.isfinite(b.spread)
            and not alike_spreads(a.spread, b.spread)):
        return math.inf
    return set_distance(a.cloud, b.cloud, widths)


def number_along(latest: dict, local: list, distance, limit: float, n_known: int
                 ) -> dict[int, int]:
    """The global number of each of one parameter value's ``local`` attractors: matched to the
    latest occurrence of every attractor numbered so far (``latest``: number -> occurrence),
    closest first by ``distance(occurrence, attractor)`` and each at most once, within
    ``limit``; one not matched gets the next number from ``n_known`` on. ``latest`` is updated
    to this value's occurrences. (An attractor absent for a value or two keeps its number.) The
    numbering of mapped grids (:func:`mapped_catalogue`) and of fixed-horizon fractions
    (drillsweep.catalogue.continued), each with its own distance."""
    pairs = sorted((distance(last, e), gid, j) for j, e in enumerate(local)
                   for gid, last in latest.items())
    assign: dict[int, int] = {}
    taken: set[int] = set()
    for d, gid, j in pairs:
        if d <= limit and j not in assign and gid not in taken:
            assign[j] = gid
            taken.add(gid)
    for j in range(len(local)):
        if j not in assign:
            assign[j] = n_known
            n_known += 1
    for j, e in enumerate(local):
        latest[assign[j]] = e
    return assign


def mapped_catalogue(f, r, classes: list[list[int]] | None = None) -> Mapped:
    """Labels (per point), entries, fractions, per value the catalogue number of each of its
    atlas attractors, and the catalogue number of every escape member that found an attractor
    the atlas lacks, of a mapped basins or fractions file: per value its entries
    (:func:`_row_entries`), one attractor found twice joined first (:func:`merged` of the
    communicating ``classes`` and :func:`coincident`); along a parameter, matched to the latest
    occurrence of every attractor numbered so far by :func:`entry_distance`, closest first,
    each at most once, within :data:`MATCH_CELLS`. ``classes``: per value, each atlas
    attractor's communicating class (drillsweep.transients.communicating; default: each its
    own)."""
    kind = str(f.attrs["sweep"])
    g = f[kind]
    mapped = g["mapped"][()].reshape(-1)
    atlases = read_atlases(f)
    hits = int(json_settings(f)["hits"])
    if classes is None:
        classes = [list(range(len(a))) for a in atlases]
    alias = [coincident(atlas, al, f["atlas"]["widths"][i], hits)
             for i, (atlas, al) in enumerate(zip(atlases, classes))]
    atlases, index = merged(atlases, alias)
    new_escapes = _new_escapes(f)
    member_entries: dict[tuple[int, int], int] = {}
    n0, n1 = g["done"].shape
    rows = n0 if kind == "fractions" else 1
    per_row = n1 if kind == "fractions" else n0 * n1
    labels = np.full(n0 * n1, -1, dtype=np.int64)
    glob: list[_Entry] = []
    latest: dict[int, _Entry] = {}
    fractions, numbers, per_value = [], [], []
    for i in range(rows):
        pts = np.arange(i * per_row, (i + 1) * per_row)
        here = mapped[pts]
        mapped[pts] = np.where(here >= 0, np.asarray(index[i] + [0])[np.maximum(here, 0)], here)
        widths = f["atlas"]["widths"][i]
        escapes = [(key, (sec, rec)) for key, (value, sec, rec) in new_escapes.items()
                   if value == i]
        entries, local, found = _row_entries(r, atlases[i], mapped, pts, widths, hits,
                                             [found for _, found in escapes])
        assign = number_along(latest, entries, lambda a, b: entry_distance(a, b, widths),
                              MATCH_CELLS, len(glob))
        glob += [e for j, e in enumerate(entries) if assign[j] >= len(glob)]
        lab = np.array([assign[v] if v >= 0 else v for v in local], dtype=np.int64)
        labels[pts] = lab
        fractions.append(lab)
        numbers.append({a: assign[index[i][a]] for a in range(len(index[i]))})
        member_entries.update({key: assign[e] for (key, _), e in zip(escapes, found)})
        per_value.append({assign[j]: e for j, e in enumerate(entries)})
    frac = np.zeros((rows, len(glob)))
    for i, lab in enumerate(fractions):
        good = lab[lab != -1]
        if good.size:
            frac[i] = np.bincount(good[good >= 0], minlength=len(glob)) / good.size
    return Mapped(labels, glob, frac[0] if kind == "basins" else frac, numbers, member_entries,
                  per_value, alias)


def coincident(atlas: list[Attractor], alias: list[int], widths: np.ndarray, hits: int
               ) -> list[int]:
    """``alias`` (attractor -> representative) with every two atlas attractors of one value
    whose entries (:func:`_atlas_entry`) are within :data:`JOIN_CELLS` of each other, spreads
    alike (:func:`entry_distance`), joined as well: one attractor found twice by learn starts
    whose locate passages differed (measured at 78 and 80 RPM, 10000 lbf: a start located 130
    cells of a chaotic transient, another 7 cells of the in-contact orbit's approach, and the
    windows of both end on that orbit, 0.004 cells apart). The representative of a joined set
    is its least member."""
    entries = [_atlas_entry(a, widths, hits) for a in atlas]
    rep = list(alias)

    def root(a: int) -> int:
        while rep[a] != a:
            a = rep[a]
        return a

    for a in range(len(atlas)):
        for b in range(a):
            if entry_distance(entries[a], entries[b], widths) <= JOIN_CELLS:
                ra, rb = root(a), root(b)
                rep[max(ra, rb)] = min(ra, rb)
    return [root(a) for a in range(len(atlas))]


def merged(atlases: list[list[Attractor]], alias: list[list[int]]
           ) -> tuple[list[list[Attractor]], list[list[int]]]:
    """Each value's atlas with every class of one attractor found twice (``alias``: attractor
    -> representative, from drillsweep.transients.communicating and :func:`coincident`) joined
    into its representative: the
    union of their cells, the representative's record and spread; and per value each old
    attractor's index in the new atlas."""
    out, index = [], []
    for atlas, al in zip(atlases, alias):
        reps = sorted(set(al))
        new = [Attractor(np.unique(np.concatenate([atlas[a].keys for a in range(len(atlas))
                                                   if al[a] == rep])),
                         atlas[rep].record, atlas[rep].learned_from, atlas[rep].spread)
               for rep in reps]
        out.append(new if len(reps) < len(atlas) else atlas)
        index.append([reps.index(al[a]) for a in range(len(atlas))])
    return out, index


@dataclass(frozen=True)
class Mapped:
    """The catalogue of a mapped file (:func:`mapped_catalogue`)."""

    labels: np.ndarray             # per point: catalogue number, -1 failed, -2 not catalogued
    entries: list                  # per catalogue number: its first _Entry
    fraction: np.ndarray           # first settling: (entries,) or (values, entries)
    numbers: list                  # per value: atlas attractor -> catalogue number
    member_entries: dict           # (row, member) -> catalogue number of an escape's find
    per_value: list                # per value: catalogue number -> that value's _Entry
    alias: list                    # per value: atlas attractor -> its communicating class's

    def separation(self, widths: np.ndarray) -> tuple[float, tuple]:
        """The smallest distance (entry_distance, in cells of each value) between two
        different catalogue entries present at the same value or at neighbouring values, and
        the pair and values where it is: how close two entries come to being one attractor
        (the matching joins at MATCH_CELLS)."""
        best, where = math.inf, ()
        for i, here in enumerate(self.per_value):
            for k in (i, i + 1):
                if k >= len(self.per_value):
                    continue
                for a, ea in here.items():
                    for b, eb in self.per_value[k].items():
                        if a != b:
                            d = entry_distance(ea, eb, widths[k])
                            if d < best:
                                best, where = d, (a, b, i, k)
        return best, where


def _new_escapes(f) -> dict[tuple[int, int], tuple[int, np.ndarray, dict]]:
    """(row, member) -> (value, last passages, what its window says) of the escape members
    that found an attractor the atlas lacks (drillsweep.transients; none without the group or
    with members not done)."""
    from .store.transients import destination_record

    if "transients" not in f:
        return {}
    g = f["transients"]
    dest, done = g["destination"][()], g["member_done"][()].astype(bool)
    if not done.all():
        return {}
    value, sec = g["value"][()], g["destination_sections"]
    return {(int(r), int(k)): (int(value[r]), sec[r, k], destination_record(g, r, k))
            for r, k in zip(*np.nonzero((dest == NEW) & done))}


def _record(r, k: int) -> dict:
    return {"attractor_class": int(r.kind[k]), "stick_slip": int(r.stick_slip[k]),
            "bit_bounce": int(r.bit_bounce[k]), "period": int(r.period[k]),
            "x_max": float(r.x_max[k]), "x_min": float(r.x_min[k]),
            "phidot_max": float(r.pd_max[k]), "phidot_min": float(r.pd_min[k]),
            "section_points": r.sections[k]}


def catalogue_entries(glob: list[_Entry], labels: np.ndarray, keep: int) -> dict[str, np.ndarray]:
    """What the file keeps of each entry (catalogue.entries' fields)."""
    names = ("attractor_class", "stick_slip", "bit_bounce", "period", "x_max", "x_min",
             "phidot_max", "phidot_min")
    out = {n: np.array([e.record[n] for e in glob]) for n in names}
    out["representative"] = np.array([e.representative for e in glob], dtype=np.int64)
    good = labels[labels >= 0]
    out["points"] = np.bincount(good, minlength=len(glob)).astype(np.int64)
    sec = np.full((len(glob), keep, 5), np.nan)
    for j, e in enumerate(glob):
        s = np.asarray(e.record["section_points"], dtype=np.float64)
        s = s[np.isfinite(s[:, 0])][-keep:]
        sec[j, :len(s)] = s
    out["section_points"] = sec
    return out

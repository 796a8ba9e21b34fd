"""Attractor or chaotic transient, for every chaotic attractor of a mapped grid's atlas; and the
asymptotic fractions.

A mapped start is labelled with the first attractor of the atlas it settles on
(:mod:`drillsweep.mapper`). A chaotic state may be a saddle that every start leaves after a
random time (the small state at 2690 m lives about 3.8e3 s; docs/REPRODUCTION.md). So after the
atlas is learnt, every atlas attractor whose learn window is ``chaotic`` gets an escape
ensemble, as the ``escape`` command measures one (:mod:`drillsweep.escape`): ``members`` starts
on the state where the learn start's locate passages ended, member k (1-based) with x shifted
by k ``spread``, each mapped against the *other* attractors of the atlas
(:class:`drillsweep.mapper.MapRun` without its own cells, which are its home): it has left when
:data:`drillsweep.mapper.HITS` consecutive passages fall in another attractor's cells (that
attractor is its destination), when its own recurrences find an attractor the atlas lacks and
that is not its home (its last passages then make a catalogue entry), or when a piece sticks
throughout; it is censored at ``t_max``. The escape rate, its 95 % interval and the
lifetime are :func:`drillsweep.escape.statistics` of those records; no escape over the span is a
chaotic attractor (with the bound), an escape a chaotic transient.

The **asymptotic fractions** follow: a transient's share of the starts goes to its members'
destinations in the proportions they escaped to (and on, if a destination is itself a
transient), so they say where the starts end once the transients are left; an attractor keeps
its share. The fractions at the horizon-free first settling stay beside them.

The members are points of a group ``transients`` of the grid file, written one by one as they
finish (a killed run keeps them; ``--resume`` runs the rest), each a pure function of the spec
and the atlas. Under ``--shard`` shard 0 runs them (the merge takes shard 0's file first).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .errors import InputError

#: Members per chaotic atlas attractor, their span [s] and x shift [m] (as ``escape``'s) ...
MEMBERS = 64
T_MAX = 8000.0
SPREAD = 1e-6
#: ... and along a parameter (``fractions``: one ensemble per chaotic attractor at every value;
#: the bound with no escape is then kappa < 3 / (16 x 4000 s) = 4.7e-5 1/s).
FRACTION_MEMBERS = 16
FRACTION_T_MAX = 4000.0
GROUP = "transients"
CHAOTIC = "chaotic"


@dataclass(frozen=True)
class EscapeSettings:
    members: int = MEMBERS
    t_max: float = T_MAX
    spread: float = SPREAD

    def to_dict(self) -> dict[str, object]:
        return {"members": self.members, "t_max": self.t_max, "spread": self.spread}


def check_escape(e: EscapeSettings | None, piece: float) -> EscapeSettings | None:
    if e is None:
        return None
    if isinstance(e.members, bool) or not isinstance(e.members, int) or e.members < 1:
        raise InputError(f"--escape-members must be at least 1, got {e.members!r} "
                         "(--no-escape measures none)")
    if not (math.isfinite(e.t_max) and e.t_max >= piece):
        raise InputError(f"--escape-t-max {e.t_max:g} s must be at least one piece ({piece:g} s)")
    return e


def chaotic(spec) -> list[tuple[int, int]]:
    """(value index, attractor) of every chaotic attractor of the spec's atlases."""
    from .classify import CLASSES

    code = CLASSES.index(CHAOTIC)
    out = []
    for i, atlas in enumerate(spec.atlas_list):
        out += [(i, e) for e, a in enumerate(atlas) if int(a.record["attractor_class"]) == code]
    return out


def member_runner(spec, i: int, e: int):
    """The MapRun of a member of attractor e at value i: the atlas without e's cells, e as its
    home (its recurrences there do not count as a new attractor), the escape span."""
    from .mapper import MapRun

    value, cells, spreads = spec.atlases[i]
    # its own cells emptied: the other attractors keep their numbers
    home = (cells[e], spreads[e])
    cells = tuple(np.zeros(0, np.int64) if a == e else c for a, c in enumerate(cells))
    m = replace(spec.mapper, t_max=spec.escape.t_max)
    return MapRun(m, spec.along, ((value, cells, spreads),), home=home)


def run(spec, writer, backend, quiet: bool = False) -> None:
    """Run the members not yet done into the file's ``transients`` group (created here)."""
    import sys

    from .mapper import NEW
    from .store.transients import create_transients, done_mask, write_member
    from .sweep import _Interrupts

    entries = chaotic(spec)
    f = writer.f
    if GROUP not in f:
        create_transients(f, entries, [spec.atlas_list[i][e].learned_from for i, e in entries],
                          spec.escape.to_dict())
    done = done_mask(f)
    wave = []
    for r, (i, e) in enumerate(entries):
        rec = spec.atlas_list[i][e].record
        runner = member_runner(spec, i, e)
        for k in range(spec.escape.members):
            if done[r, k]:
                continue
            state = np.array(rec["placed_state"], dtype=np.float64)
            state[0] += (k + 1) * spec.escape.spread
            wave.append(((r, k), (spec.row_params(i), spec.settings, state,
                                  float(rec["placed_phi_mr"]), runner)))
    if not wave:
        return
    if not quiet:
        print(f"escape of {len(entries)} chaotic attractor(s): {len(wave)} member(s) to run",
              file=sys.stderr)
    with _Interrupts(), backend:
        for (r, k), rec in backend.map(wave):
            out = outcome(rec)
            write_member(f, r, k, *out, rec["section_points"], rec if out[2] == NEW else None)


def outcome(rec: dict) -> tuple[int, float, int, float]:
    """(escaped, escape or censoring time, destination, time integrated) of a member's MapRun
    record: it left when it was labelled with another atlas attractor, with one the atlas lacks
    (NEW) or stuck; otherwise it is censored where its run ended (t_max, or a failed piece)."""
    from .mapper import NEW, STUCK

    m = int(rec["mapped"])
    if m >= 0 or m in (STUCK, NEW):
        return 1, float(rec["mapped_at"]), m, float(rec["t_simulated"])
    return 0, float(rec["t_simulated"]), -1, float(rec["t_simulated"])


@dataclass(frozen=True)
class Transient:
    """What the members of one chaotic atlas attractor say (pooled over its communicating class,
    :func:`communicating`)."""

    value: int
    attractor: int                 # its number in its value's atlas
    stats: object                  # drillsweep.escape.EscapeStats
    destinations: dict             # atlas attractor (mapper.NEW, STUCK) -> members that went there
    rows: tuple = ()               # the group's rows pooled (its class's measured attractors)


def communicating(f, sizes: list[int]) -> list[list[int]]:
    """Per value, the representative of each atlas attractor's communicating class (its least
    atlas number): two chaotic attractors whose escape members reach each other -- some of A's
    members enter B's cells and some of B's enter A's -- are one chaotic state found twice
    (the research note's second failure mode: a quiet stretch of a chaotic state located as an
    attractor of its own, with a spread too different to be merged by its cells), and neither is
    an attractor on its own. Measured along 40-80 RPM at 10000 lbf: at 46 RPM the members of a
    66-cell piece left for the 384-cell state in 0.53 s, and that state's members entered the
    piece in 444 s. ``sizes``: the atlas sizes; identity where the file has no complete
    ensembles."""
    alias = [list(range(n)) for n in sizes]
    if GROUP not in f:
        return alias
    from .store.transients import done_mask

    if not done_mask(f).all():
        return alias
    g = f[GROUP]
    reach = [np.eye(n, dtype=bool) for n in sizes]
    for r in range(g["value"].shape[0]):
        i, a = int(g["value"][r]), int(g["attractor"][r])
        for d in g["destination"][r][g["escaped"][r] == 1]:
            if 0 <= d < sizes[i]:
                reach[i][a, int(d)] = True
    for i, m in enumerate(reach):
        for k in range(m.shape[0]):                    # transitive closure (Warshall)
            m |= m[:, k:k + 1] & m[k:k + 1, :]
        both = m & m.T
        alias[i] = [int(np.argmax(both[a])) for a in range(m.shape[0])]
    return alias


def measured(f, alias: list[list[int]] | None = None) -> list[Transient]:
    """The statistics of a file's ``transients`` group (its members all done), one per row, each
    pooled over the members of its attractor's communicating class (``alias``, per value: atlas
    attractor -> representative; default each its own): a member that entered another attractor
    of its own class did not leave the state; it is censored where its run stopped."""
    from .escape import piece_ends, statistics
    from .mapper import json_settings

    g = f[GROUP]
    m = json_settings(f)
    t_max = float(g.attrs["t_max"])
    ends = piece_ends(float(m["piece"]), t_max)
    value, attractor = g["value"][()].astype(int), g["attractor"][()].astype(int)
    dest_all, esc_all, time_all = g["destination"][()], g["escaped"][()], g["escape_time"][()]
    home = ([alias[i][a] for i, a in zip(value, attractor)] if alias is not None
            else list(range(len(value))))
    out = []
    for r in range(len(value)):
        rows = [q for q in range(len(value)) if value[q] == value[r] and home[q] == home[r]]
        dest = np.concatenate([dest_all[q] for q in rows])
        inside = np.array([alias is not None and 0 <= d < len(alias[value[r]])
                           and alias[value[r]][d] == home[r] for d in dest], dtype=bool)
        escaped = np.concatenate([esc_all[q] for q in rows]) * ~inside
        stats = statistics(escaped, np.concatenate([time_all[q] for q in rows]), t_max, ends)
        went = {int(d): int(np.count_nonzero(dest[escaped == 1] == d))
                for d in np.unique(dest[escaped == 1])}
        out.append(Transient(int(value[r]), int(attractor[r]), stats, went, tuple(rows)))
    return out


def asymptotic(fraction: np.ndarray, moves: dict[int, dict[int, float]]) -> np.ndarray:
    """Fractions once transients are left: entry j's share moves to its destinations in the
    proportions ``moves[j]`` (destination -> share of its escapes), repeatedly, until it rests on
    entries without escapes (a cycle among transients keeps the share that is left after
    len(fraction) rounds where it is)."""
    f = np.asarray(fraction, dtype=np.float64).copy()
    for _ in range(len(f) + 1):
        moved = False
        for j, dest in moves.items():
            if f[j] > 0 and dest:
                share, f[j] = f[j], 0.0
                for d, p in dest.items():
                    f[d] += share * p
                moved = True
        if not moved:
            break
    return f


def analyse(f, numbers: list[dict], fraction: np.ndarray, member_entries: dict | None = None,
            alias: list[list[int]] | None = None) -> list[dict] | None:
    """Each measured attractor's statistics under its catalogue number, and the asymptotic
    fractions (per value; the basins' single row), written into the ``transients`` group.
    ``numbers``: per value, atlas attractor -> catalogue number; ``member_entries``: (row,
    member) -> catalogue number of a member that found an attractor the atlas lacks; ``alias``:
    per value, each atlas attractor's class of one attractor found twice (the communicating
    classes of :func:`communicating` joined with mapper.coincident; all from
    mapper.mapped_catalogue). None when the file has no members, or not all done (a shard)."""
    from .store.transients import done_mask, write_statistics

    if GROUP not in f or not done_mask(f).all():
        return None
    frac = np.atleast_2d(np.asarray(fraction, dtype=np.float64))
    rows, moves = [], [dict() for _ in range(frac.shape[0])]
    member_entries = member_entries or {}
    for r, t in enumerate(measured(f, alias)):
        gid = numbers[t.value][t.attractor]
        s = t.stats
        rows.append({"entry": gid, "kappa": s.kappa, "kappa_lo": s.kappa_lo,
                     "kappa_hi": s.kappa_hi, "lifetime": s.lifetime,
                     "lifetime_lo": s.lifetime_lo, "lifetime_hi": s.lifetime_hi,
                     "escapes": s.escaped, "transient": int(s.transient)})
        went: dict[int, int] = {}
        for d, n in t.destinations.items():
            if d >= 0 and d in numbers[t.value]:
                went[numbers[t.value][d]] = went.get(numbers[t.value][d], 0) + n
        for (rr, _), e in member_entries.items():     # attractors the atlas lacked
            if rr in t.rows:
                went[e] = went.get(e, 0) + 1
        total = sum(went.values())
        if s.transient and total:
            moves[t.value][gid] = {d: n / total for d, n in went.items()}
    asym = np.array([asymptotic(frac[i], moves[i]) for i in range(frac.shape[0])])
    write_statistics(f, rows, asym[0] if np.ndim(fraction) == 1 else asym)
    return rows

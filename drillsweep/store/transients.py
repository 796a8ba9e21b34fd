"""The ``transients`` group of a mapped grid file (drillsweep.transients): the escape members of
every chaotic atlas attractor, written one by one, and (once the grid is catalogued) each
one's statistics and the asymptotic fractions.

Layout: per measured attractor r (rows) ``value``, ``attractor`` (its number in its value's
atlas), ``learned_from``; per (r, member) ``member_done`` (not ``done``: the group is not a grid of points), ``escaped`` (1 left, 0 censored),
``escape_time`` [s] (the passage that labelled its destination, or where it was censored) and
``destination`` (the atlas attractor it reached, -2 one the atlas lacks, found by its own
recurrences, -3 stuck, -1 none), ``member_simulated`` [s] (the time it integrated) and
``destination_sections`` (its last lobe passages: how a destination the atlas lacks is
catalogued). Written at analysis:
``entry`` (the catalogue entry of each row), ``kappa``, ``kappa_lo``, ``kappa_hi`` [1/s],
``lifetime``, ``lifetime_lo``, ``lifetime_hi`` [s], ``escapes``, ``transient`` (1 a chaotic
transient, 0 no escape over the span: an attractor at this span), and
``fraction_asymptotic`` (per value and catalogue entry; the catalogue's ``fraction`` beside it
is the first settling's).
"""

from __future__ import annotations

import json

import h5py
import numpy as np

GROUP = "transients"
#: Lobe passages kept per member (its last ones: on the attractor it reached, if any).
SECTIONS = 32
MEMBER_FIELDS = (("member_done", "i1", 0), ("escaped", "i1", -1), ("escape_time", "f8", np.nan),
                 ("destination", "i2", -1), ("member_simulated", "f8", np.nan))
#: What a member that found an attractor the atlas lacks says of it, from its own window over it
#: (class code, flags, period; -1 unknown) and its extrema [m, rad/s].
DESTINATION_FIELDS = (("destination_class", "i1", -1), ("destination_stick_slip", "i1", -1),
                      ("destination_bit_bounce", "i1", -1), ("destination_period", "i4", -1),
                      ("destination_x_max", "f8", np.nan), ("destination_x_min", "f8", np.nan),
                      ("destination_phidot_max", "f8", np.nan),
                      ("destination_phidot_min", "f8", np.nan))
#: ... under the names of a catalogue entry's record.
RECORD_NAMES = ("attractor_class", "stick_slip", "bit_bounce", "period", "x_max", "x_min",
                "phidot_max", "phidot_min")
STATS_FIELDS = (("entry", "i8"), ("kappa", "f8"), ("kappa_lo", "f8"), ("kappa_hi", "f8"),
                ("lifetime", "f8"), ("lifetime_lo", "f8"), ("lifetime_hi", "f8"),
                ("escapes", "i8"), ("transient", "i1"))


def create_transients(f: h5py.File, entries: list[tuple[int, int]], learned_from: list[int],
                      settings: dict) -> None:
    """The empty group: one row per chaotic atlas attractor (value, attractor)."""
    g = f.create_group(GROUP)
    n, members = len(entries), int(settings["members"])
    g.create_dataset("value", data=np.array([i for i, _ in entries], dtype=np.int32))
    g.create_dataset("attractor", data=np.array([e for _, e in entries], dtype=np.int32))
    g.create_dataset("learned_from", data=np.array(learned_from, dtype=np.int64))
    for name, dtype, fill in MEMBER_FIELDS + DESTINATION_FIELDS:
        g.create_dataset(name, data=np.full((n, members), fill, dtype=dtype), fillvalue=fill)
    g.create_dataset("destination_sections", data=np.full((n, members, SECTIONS, 5), np.nan),
                     fillvalue=np.nan)
    for key, value in settings.items():
        g.attrs[key] = value
    g.attrs["settings_json"] = json.dumps(settings, sort_keys=True)
    f.flush()


def done_mask(f: h5py.File) -> np.ndarray:
    return f[GROUP]["member_done"][()].astype(bool)


def write_member(f: h5py.File, r: int, k: int, escaped: int, time: float, destination: int,
                 simulated: float, sections: np.ndarray, record: dict | None = None) -> None:
    """One member's outcome, the time it integrated, its last lobe passages and (``record``,
    for one that found an attractor the atlas lacks) what its window says of that attractor
    (:data:`RECORD_NAMES`), its done flag last."""
    g = f[GROUP]
    if record is not None:
        for (name, _, _), key in zip(DESTINATION_FIELDS, RECORD_NAMES):
            g[name][r, k] = record[key]
    g["destination_sections"][r, k] = sections
    g["member_simulated"][r, k] = simulated
    g["escaped"][r, k] = escaped
    g["escape_time"][r, k] = time
    g["destination"][r, k] = destination
    f.flush()
    g["member_done"][r, k] = 1


def destination_record(g: h5py.Group, r: int, k: int) -> dict:
    """What member (r, k) says of the attractor it found (:data:`RECORD_NAMES`; unknown, -1 and
    NaN, in a file written before these fields)."""
    return {key: (g[name][r, k].item() if name in g else fill)
            for (name, _, fill), key in zip(DESTINATION_FIELDS, RECORD_NAMES)}


def write_statistics(f: h5py.File, rows: list[dict], asymptotic: np.ndarray) -> None:
    """The per-row statistics and the asymptotic fractions (replaced if written before)."""
    g = f[GROUP]
    for name, dtype in STATS_FIELDS:
        if name in g:
            del g[name]
        g.create_dataset(name, data=np.array([r[name] for r in rows], dtype=dtype))
    if "fraction_asymptotic" in g:
        del g["fraction_asymptotic"]
    ds = g.create_dataset("fraction_asymptotic", data=np.asarray(asymptotic, dtype=np.float64))
    ds.attrs["long_name"] = ("share of the starts on each catalogue entry once the chaotic "
                             "transients are left")
    f.flush()


def read_transients(f: h5py.File) -> dict | None:
    """The statistics and asymptotic fractions of a file (None without, or not analysed)."""
    if GROUP not in f or "fraction_asymptotic" not in f[GROUP]:
        return None
    g = f[GROUP]
    out = {name: g[name][()] for name, _ in STATS_FIELDS}
    out["value"] = g["value"][()]
    out["fraction_asymptotic"] = g["fraction_asymptotic"][()]
    out["members"] = int(g.attrs["members"])
    out["t_max"] = float(g.attrs["t_max"])
    return out


def transient_lines(tr: dict | None, fraction: np.ndarray | None = None) -> list[str]:
    """One line per measured chaotic attractor ('A1: chaotic transient, lifetime 3.9e+03 s
    [3e+03, 5.1e+03] (64 members, 56 escaped by 8000 s)' or '... chaotic attractor over 8000 s
    (no escape; lifetime > ...)'), and the asymptotic fractions beside the first settling's
    (basins; for fractions, the largest over the values)."""
    if tr is None:
        return []
    lines = []
    entries = tr["entry"].tolist()
    for e in sorted(set(entries)):
        rows = [r for r, v in enumerate(entries) if v == e]
        # one row per value (the rows of one communicating class carry the same statistics)
        rows = [r for n, r in enumerate(rows) if tr["value"][r] not in tr["value"][rows[:n]]]
        if len(rows) > 1:                         # along a parameter: one line per entry
            tr_rows = [r for r in rows if tr["transient"][r]]
            line = f"A{e}: chaotic at {len(rows)} values: "
            if tr_rows:
                life = tr["lifetime"][tr_rows]
                line += (f"a transient at {len(tr_rows)} (lifetime {life.min():.2g}"
                         f"-{life.max():.2g} s), ")
            lines.append(line + f"no escape over {tr['t_max']:g} s at {len(rows) - len(tr_rows)}")
            continue
        r = rows[0]
        head = f"A{int(e)}: "
        if tr["transient"][r]:
            lines.append(f"{head}chaotic transient, lifetime {tr['lifetime'][r]:.2g} s "
                         f"[{tr['lifetime_lo'][r]:.2g}, {tr['lifetime_hi'][r]:.2g}] (95 %; "
                         f"{tr['members']} members, {int(tr['escapes'][r])} escaped by "
                         f"{tr['t_max']:g} s)")
        else:
            lines.append(f"{head}chaotic attractor over {tr['t_max']:g} s (no escape of "
                         f"{tr['members']} members; lifetime > {tr['lifetime_lo'][r]:.2g} s)")
    asym = np.atleast_2d(tr["fraction_asymptotic"])
    first = None if fraction is None else np.atleast_2d(fraction)
    parts = []
    for e in range(asym.shape[1]):
        a = float(np.nanmax(asym[:, e]))
        f = "" if first is None or e >= first.shape[1] else f" (first settling {np.nanmax(first[:, e]):.3f})"
        parts.append(f"A{e} {a:.3f}{f}")
    what = "asymptotic fractions" if asym.shape[0] == 1 else "largest asymptotic fractions"
    lines.append(f"{what}: " + ", ".join(parts))
    return lines

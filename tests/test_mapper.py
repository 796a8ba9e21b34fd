"""The recurrences attractor mapper (drillsweep.mapper): the tracker's rules on hand-made passages,
cells and distances, merging an attractor found twice, and mapped basins and fractions files —
points equal to direct runs against the stored atlas, early stops, the same file whatever runs
the points (jobs, threads, shards + merge, dask), resume, and bad input."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from sweep_helpers import (
    assert_one_line_error, assert_same_results, cli, cli_inproc, interrupted_after,
    sharded_and_merged, stop_after, with_flags,
)

from drillsweep import mapper as M

MAPPED = ["basins", "--wob", "5000", "--set", "l_dp=2690", "--axis", "x=-0.01:0.0125:0.0075",
          "--axis", "x_dot=-0.012:0.0105:0.0075", "--mapper", "--learn", "4",
          "--recurrences", "40", "--locate", "80", "--hits", "10", "--t-max", "800",
          "--escape-members", "6", "--escape-t-max", "2000", "--quiet"]
FRACTIONS = ["fractions", "--wob", "5000", "--ldp", "2650:2750:100", "--samples", "6",
             "--seed", "3", "--mapper", "--learn", "3", "--recurrences", "40", "--locate", "80",
             "--hits", "10", "--t-max", "800", "--no-escape", "--quiet"]


# --- the tracker on hand-made passages ------------------------------------------------------------

def settings(**kw) -> M.MapperSettings:
    return M.MapperSettings(**{"recurrences": 5, "locate": 10, "hits": 3, **kw})


def test_a_repeating_orbit_is_a_new_attractor_after_its_recurrences_and_locate():
    t = M.Tracker(settings())
    orbit = np.array([11, 22, 33] * 20, dtype=np.int64)
    used = t.feed(orbit)
    # 3 first visits, 5 recurrences start the locate, 10 locate passages end it
    assert (t.label, used) == (M.NEW, 3 + 5 + 10)
    assert t.found.tolist() == [11, 22, 33] and t.found_spread == 3.0


def test_a_locate_window_mostly_outside_the_seen_cells_starts_the_count_again():
    t = M.Tracker(settings())
    seq = [1, 2] * 4 + list(range(100, 110))          # recurs, then moves on while locating
    assert t.feed(np.array(seq, dtype=np.int64)) == len(seq) and t.label is None
    assert t.feed(np.array([200, 201] * 20, dtype=np.int64)) < 40 and t.label == M.NEW
    assert t.found.tolist() == [200, 201]


def test_an_escape_member_recurring_on_its_own_attractor_has_not_left_it():
    home = (np.array([1, 2, 3], np.int64), 3.0)
    t = M.Tracker(settings(), (), (), home=home)
    assert t.feed(np.array([1, 2, 3] * 12, np.int64)) == 36 and t.label is None
    # then it moves to a cycle of its own: found after its recurrences and two locate windows
    # (a member's find is located twice), and the streak starts at the first recurrence of
    # the new cycle
    assert t.feed(np.array([7, 8] * 20, np.int64)) == 2 + 5 + 10 + 10 and t.label == M.NEW
    assert t.found.tolist() == [7, 8] and t.streak_first == 36 + 2


def test_an_escape_members_quiet_stretch_of_its_home_is_not_a_new_attractor():
    home = (np.array(range(1, 13), np.int64), 10.0)
    m = settings(hits=10)
    wide = [1, 5, 9, 2, 6, 10, 3, 7, 11, 4, 8, 12]
    # a stretch on two of its home's cells (36-47) passes one locate window (34-43), then the
    # member moves on through the home (on two other cells, then on all): its second window is
    # not in the first one's cells
    seq = np.array(wide * 3 + [1, 2] * 6 + [3, 4] * 6 + wide * 4, np.int64)
    t = M.Tracker(m, (), (), home=home)
    assert t.feed(seq) == len(seq) and t.label is None
    # a grid start takes the stretch for an attractor; a member that stays on it finds it too
    plain = M.Tracker(m)
    assert plain.feed(seq) < len(seq) and plain.label == M.NEW
    t = M.Tracker(m, (), (), home=home)
    assert t.feed(np.array(wide * 3 + [1, 2] * 20, np.int64)) == 54 and t.label == M.NEW
    assert t.found.tolist() == [1, 2, 8, 12]


def test_an_escape_members_arrival_is_confirmed_before_it_counts():
    home = (np.array([1, 2, 3, 4, 5, 6], np.int64), 6.0)
    cells = (np.array([7, 8], np.int64),)
    m = settings(hits=3)
    # three passages in the other attractor's cells, then back home: not an escape
    t = M.Tracker(m, cells, (2.0,), home=home)
    passing = [1, 2, 3, 4, 5, 6] + [7, 8, 7] + [1, 2, 3, 4, 5, 6] * 3
    assert t.feed(np.array(passing, np.int64)) == len(passing) and t.label is None
    # one that stays there: labelled, its escape at the streak's first passage
    t = M.Tracker(m, cells, (2.0,), home=home)
    assert t.feed(np.array([1, 2, 3, 4, 5, 6] + [7, 8] * 10, np.int64)) == 6 + 3 + 10
    assert t.label == 0 and t.streak_first == 6
    # a grid start is labelled at the streak (no confirmation)
    t = M.Tracker(m, cells, (2.0,))
    assert t.feed(np.array(passing, np.int64)) == 9 and t.label == 0


def test_consecutive_hits_on_a_known_attractor_label_the_start():
    cells = (np.array([5, 6], np.int64), np.array([7, 9], np.int64))
    t = M.Tracker(settings(), cells, (1.0, 1.0))
    # 5 then 9 (another attractor) resets the count; 7, 9, 7 are three hits on attractor 1
    assert t.feed(np.array([5, 9, 40, 7, 9, 7, 5, 5], np.int64)) == 6 and t.label == 1


def test_a_small_orbit_inside_a_large_attractors_cells_is_not_labelled_with_it():
    # attractor 0 visits about 3 distinct cells per 3 passages; the start sits on one of its cells
    big = (np.arange(10, 40, dtype=np.int64),)
    t = M.Tracker(settings(), big, (3.0,))
    assert t.feed(np.array([12] * 40, np.int64)) == 3 + 5 + 10 - 2 and t.label == M.NEW
    assert t.found.tolist() == [12]
    # the same streak wandering over its cells is labelled at the third hit
    t = M.Tracker(settings(), big, (3.0,))
    assert t.feed(np.array([12, 17, 31, 20], np.int64)) == 3 and t.label == 0
    # ... and a start wandering over the cells of a one-cell orbit is not labelled with it
    orbit = (np.arange(10, 16, dtype=np.int64),)
    t = M.Tracker(settings(), orbit, (1.0,))
    assert t.feed(np.array([10, 12, 14, 11, 13, 15], np.int64)) == 6 and t.label is None


def test_cell_keys_round_trip_and_distances():
    w = np.array([1e-3, 1e-2, 0.3])
    pts = np.array([[0.0105, -0.025, 0.0, 0.95], [-0.003, 0.004, 1.0, 0.1]])
    cells = M.key_cells(M.cell_keys(pts, w))
    assert cells.tolist() == [[10, -3, 3], [-3, 0, 0]]
    a, b = M.cell_keys(pts[:1], w), M.cell_keys(pts, w)
    assert M.share(np.sort(a), np.sort(b)) == 1.0
    ca, cb = ((M.key_cells(k) + 0.5) * w for k in (a, b))
    # one cloud is half of the other: 0 from it, and the other's far point (13 cells) counts half
    assert M.set_distance(ca, ca, w) == 0.0 and M.set_distance(ca, cb, w) == 6.5


def test_an_attractor_found_twice_is_merged_and_a_disjoint_one_kept():
    def rec(cells, spread=2.0):
        return {"mapped": M.NEW, "cells": np.array(cells, np.int64), "spread": spread}
    atlas = M.build_atlas([(0, rec([1, 2, 3, 4])), (5, rec([50, 51])), (9, rec([3, 4, 5, 6])),
                           (12, {"mapped": M.UNMAPPED, "cells": np.zeros(0, np.int64)}),
                           (14, rec([2], spread=1.0)), (15, rec([1, 6], spread=0.9))])
    # 14 shares its cell with the first but visits cells alike (1 vs 2): merged; 15 does not
    assert [a.keys.tolist() for a in atlas] == [[1, 2, 3, 4, 5, 6], [50, 51], [1, 6]]
    assert [a.learned_from for a in atlas] == [0, 5, 15]
    cells, spreads = M.atlas_cells(atlas)
    assert [c.tolist() for c in cells] == [[1, 2, 3, 4, 5, 6], [50, 51], [1, 6]]
    assert spreads == (2.0, 2.0, 0.9)
    # one that joins two found before merges them into the first
    atlas = M.build_atlas([(0, rec([1, 2])), (1, rec([5, 6])), (2, rec([2, 5]))])
    assert [a.keys.tolist() for a in atlas] == [[1, 2, 5, 6]] and atlas[0].learned_from == 0


def test_asymptotic_fractions_follow_the_escapes():
    from drillsweep.transients import asymptotic

    # entry 1 is a transient that leaves 3 : 1 to entries 0 and 2; entry 2 one that leaves to 0
    f = asymptotic(np.array([0.2, 0.6, 0.2]), {1: {0: 0.75, 2: 0.25}, 2: {0: 1.0}})
    assert np.allclose(f, [1.0, 0.0, 0.0])
    assert np.allclose(asymptotic(np.array([0.3, 0.7]), {}), [0.3, 0.7])
    assert np.allclose(asymptotic(np.array([0.5, 0.5]), {1: {0: 1.0}}), [1.0, 0.0])


def _transients_file(path, sizes, rows):
    """A file with a mapper's settings and a complete transients group: ``rows`` of (value,
    attractor, destinations per member, escape times per member)."""
    from drillsweep.store.transients import create_transients

    f = h5py.File(path, "w")
    f.create_group("atlas").attrs["mapper_json"] = json.dumps(M.MapperSettings().to_dict())
    create_transients(f, [(v, a) for v, a, _, _ in rows], [0] * len(rows),
                      {"members": len(rows[0][2]), "t_max": 1000.0, "spread": 1e-6})
    g = f["transients"]
    for r, (_, _, dest, times) in enumerate(rows):
        g["destination"][r] = dest
        g["escaped"][r] = [1 if d != -1 else 0 for d in dest]
        g["escape_time"][r] = times
        g["member_done"][r] = 1
    return f


def test_chaotic_attractors_whose_members_reach_each_other_are_one(tmp_path):
    from drillsweep.transients import communicating, measured

    # value 0: 0 -> 1 and 1 -> 0 (one state found twice), 2 -> 0 only (a transient into it);
    # value 1: 0 -> 1 only
    rows = [(0, 0, [1, 1, -1], [400.0, 500.0, 1000.0]), (0, 1, [0, 0, 0], [0.5, 0.4, 0.6]),
            (0, 2, [0, -1, -1], [50.0, 1000.0, 1000.0]), (1, 0, [1, -1, -1], [20.0, 1e3, 1e3])]
    with _transients_file(tmp_path / "t.h5", [3, 2], rows) as f:
        alias = communicating(f, [3, 2])
        assert alias == [[0, 0, 2], [0, 1]]
        t = measured(f, alias)
        # the pooled class of 0 and 1 has no escape out of it: its members are censored
        assert t[0].stats.escaped == 0 and t[1].stats.escaped == 0 and t[0].rows == (0, 1)
        assert t[0].stats.kappa == 0.0
        assert t[2].stats.escaped == 1 and t[2].destinations == {0: 1}
        # without the classes each row is its own: 0 and 1 are transients into each other
        plain = measured(f)
        assert plain[0].stats.escaped == 2 and plain[1].stats.escaped == 3


def _orbit_attractor(x, cls=3, keys=(1, 2, 3), spread=3.0, n=32):
    sec = np.zeros((n, 5))
    sec[:, 0] = np.arange(n)
    sec[:, 1] = x
    sec[:, 4] = 5.0
    return M.Attractor(np.array(keys, np.int64), {"attractor_class": cls, "section_points": sec},
                       0, spread)


def test_atlas_attractors_whose_windows_coincide_are_joined():
    widths = np.array([1e-3, 1e-3, 1.0])
    # 0 and 2 located different cells of their approaches (spreads 5.2 and 3), but their
    # windows end on the same orbit (spread 1); 1 is elsewhere
    atlas = [_orbit_attractor(1.778e-3, keys=(1, 2, 3, 4, 5), spread=5.2),
             _orbit_attractor(9.0e-3), _orbit_attractor(1.779e-3, keys=(7,), spread=3.0)]
    assert M.coincident(atlas, [0, 1, 2], widths, 10) == [0, 1, 0]
    new, index = M.merged([atlas], [[0, 1, 0]])
    assert index == [[0, 1, 0]] and len(new[0]) == 2
    assert new[0][0].keys.tolist() == [1, 2, 3, 4, 5, 7]
    # a chaotic attractor is matched by its located cells, not by its window's last passages,
    # and so is one whose window visits cells as its locate passages did (not an approach)
    chaotic = [_orbit_attractor(1.778e-3, cls=2, keys=(10, 11), spread=5.0), atlas[0]]
    assert M.coincident(chaotic, [0, 1], widths, 10) == [0, 1]
    settled = [_orbit_attractor(1.778e-3, keys=(10, 11), spread=1.0), atlas[0]]
    assert M.coincident(settled, [0, 1], widths, 10) == [0, 1]


def test_an_attractor_located_on_its_approach_takes_its_windows_cells():
    widths = np.array([1e-3, 1e-3, 1.0])
    orbit = _orbit_attractor(1.5e-3).record           # its window: 32 passages in one cell
    cell = M.cell_keys(orbit["section_points"][:1, 1:], widths)
    approach = {"mapped": M.NEW, "cells": np.arange(100, 116, dtype=np.int64), "spread": 5.0,
                **orbit}
    # a slow approach located 16 cells (spread 5); the attractor is where its window settled
    (a,) = M.build_atlas([(0, approach)], widths, hits=10)
    assert a.keys.tolist() == cell.tolist() and a.spread == 1.0
    # without the widths (or for a chaotic state, or a window as spread as its locate
    # passages) the located cells stay
    assert M.build_atlas([(0, approach)])[0].keys.size == 16
    chaotic = {**approach, "attractor_class": 2}
    assert M.build_atlas([(0, chaotic)], widths, hits=10)[0].keys.size == 16
    assert M.settled_window(orbit, 1.5, widths, 10) is None


def test_spreads_compare_with_a_cell_of_slack():
    assert M.alike_spreads(1.0, 3.0) and M.alike_spreads(19.0, 28.0)
    assert not M.alike_spreads(5.2, 19.4) and not M.alike_spreads(1.0, 20.0)


def test_entries_with_unlike_spreads_are_not_the_same_attractor():
    widths = np.array([1.0, 1.0, 1.0])
    cloud = np.zeros((4, 3))
    a = M._Entry({}, 0, cloud, spread=19.4)
    assert M.entry_distance(a, M._Entry({}, 1, cloud + 0.5, spread=5.2), widths) == np.inf
    assert M.entry_distance(a, M._Entry({}, 1, cloud + 0.5, spread=15.0), widths) == 0.5
    assert M.entry_distance(a, M._Entry({}, 1, cloud + 0.5), widths) == 0.5


def test_a_members_find_keeps_what_its_window_says(tmp_path):
    from drillsweep.store.transients import (DESTINATION_FIELDS, create_transients,
                                             destination_record, write_member)

    window = {"attractor_class": 0, "stick_slip": 0, "bit_bounce": 1, "period": 1,
              "x_max": 2.3e-3, "x_min": 0.8e-3, "phidot_max": 7.9, "phidot_min": 7.3}
    sec = np.full((32, 5), np.nan)
    sec[:4] = [[1.0, 1.7e-3, 0.0, 0.1, 7.5]] * 4
    with h5py.File(tmp_path / "t.h5", "w") as f:
        create_transients(f, [(0, 0)], [0], {"members": 2, "t_max": 100.0, "spread": 1e-6})
        write_member(f, 0, 0, 1, 50.0, M.NEW, 100.0, sec, {**window, "section_points": sec})
        write_member(f, 0, 1, 0, 100.0, -1, 100.0, sec)
        g = f["transients"]
        assert destination_record(g, 0, 0) == window
        assert destination_record(g, 0, 1)["attractor_class"] == -1
        rec = M._escape_record(sec, destination_record(g, 0, 0))
        assert rec["attractor_class"] == 0 and rec["x_max"] == 2.3e-3
        for name, _, _ in DESTINATION_FIELDS:        # a file from before the windows
            del g[name]
        old = M._escape_record(sec, destination_record(g, 0, 0))
        assert old["attractor_class"] == -1 and old["x_max"] == 1.7e-3


def test_learn_points_spread_over_the_grid():
    assert M.learn_points(100, 4) == [0, 25, 50, 75]
    assert M.learn_points(3, 16) == [0, 1, 2]


# --- mapped files ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("mapped")
    mp = pytest.MonkeyPatch()
    try:
        assert cli_inproc([*MAPPED, "--jobs", "1", "--out", "ref.h5"], d, mp) == 0
        assert cli_inproc([*FRACTIONS, "--jobs", "1", "--out", "frac.h5"], d, mp) == 0
    finally:
        mp.undo()
    return d


def assert_same_mapped(a, b) -> None:
    assert_same_results(a, b)
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for g in ("atlas", "catalogue", "transients"):
            assert set(fa[g]) == set(fb[g])
            for name in fa[g]:
                x, y = fa[g][name][()], fb[g][name][()]
                same = x.tolist() == y.tolist() if x.dtype == object else x.tobytes() == y.tobytes()
                assert same, (g, name)
            assert {k: repr(v) for k, v in fa[g].attrs.items()} == \
                   {k: repr(v) for k, v in fb[g].attrs.items()}


def test_points_equal_direct_runs_against_the_stored_atlas(reference):
    from drillsweep.simulate import Params, Settings

    with h5py.File(reference / "ref.h5", "r") as f:
        spec = json.loads(f.attrs["spec_json"])
        g = f["basins"]
        mapped, at, tsim = g["mapped"][()].ravel(), g["mapped_at"][()].ravel(), g["t_simulated"][()].ravel()
        x_max, init = g["x_max"][()].ravel(), g["initial_state"][()].reshape(-1, 4)
        atlases = M.read_atlases(f)
        n_att = int(f["catalogue"].attrs["n_attractors"])
        labels = f["basins"]["attractor"][()].ravel()
    m = M.MapperSettings(**{k: spec["mapper"][k] for k in ("cell", "recurrences", "locate",
                                                           "hits", "learn", "piece", "t_max")})
    run = M.MapRun(m, None, ((None, *M.atlas_cells(atlases[0])),))
    params, s = Params(**spec["params"]), Settings(**spec["settings"])
    for k in (0, 5, 15):
        rec = run(params, s, init[k], 0.0)
        assert (rec["mapped"], rec["mapped_at"], rec["t_simulated"], rec["x_max"]) == \
               (mapped[k], at[k], tsim[k], x_max[k])
    assert len(atlases[0]) == 2 and n_att == 2
    assert set(mapped.tolist()) == {0, 1} and np.array_equal(labels, mapped)
    # every start was labelled early: well inside the maximum span, after its label's passage
    assert np.all(tsim < 800.0) and np.all(at <= tsim)


def test_the_catalogue_holds_the_atlas_attractors_with_their_own_windows(reference):
    with h5py.File(reference / "ref.h5", "r") as f:
        c, a = f["catalogue"], f["atlas"]
        n = int(c.attrs["n_attractors"])
        assert np.array_equal(c["representative"][:n], a["learned_from"][()])
        assert np.array_equal(c["x_max"][:n], a["x_max"][()])
        assert c["points"][:n].sum() == 16
        assert abs(c["fraction"][:n].sum() - 1.0) < 1e-12
        # the two attractors are told apart: the large one reaches x > 12 mm, the small one not
        assert sorted(c["x_max"][:n] > 0.012) == [False, True]


def test_the_chaotic_attractor_gets_its_escape_ensemble_and_asymptotic_fractions(reference):
    from drillsweep.classify import CLASSES
    from drillsweep.escape import piece_ends, statistics

    with h5py.File(reference / "ref.h5", "r") as f:
        t, c, a = f["transients"], f["catalogue"], f["atlas"]
        chaotic = np.flatnonzero(a["attractor_class"][()] == CLASSES.index("chaotic"))
        assert t["attractor"][()].tolist() == chaotic.tolist() and t["member_done"][()].all()
        esc, times = t["escaped"][()], t["escape_time"][()]
        stats = statistics(esc[0], times[0], 2000.0, piece_ends(50.0, 2000.0))
        assert t["kappa"][0] == stats.kappa and t["transient"][0] == int(stats.transient)
        # members that left reached the other attractor; the censored ones ran the span
        assert np.all(t["destination"][()][esc == 1] != t["attractor"][0])
        assert np.all(times[esc == 0] == 2000.0)
        frac, asym = c["fraction"][()][:2], t["fraction_asymptotic"][()]
        e = int(t["entry"][0])
        if stats.transient:            # its share went to the large attractor
            assert asym[e] == 0.0 and np.isclose(asym.sum(), frac.sum())
        else:
            assert np.array_equal(asym, frac[:asym.size])


def test_info_gives_the_transient_and_the_asymptotic_fractions(reference, capsys):
    from drillsweep.cli import main

    assert main(["info", str(reference / "ref.h5")]) == 0
    out = capsys.readouterr().out
    assert "asymptotic fractions: A0 " in out and "(first settling " in out
    assert ": chaotic transient, lifetime " in out or ": chaotic attractor over 2000 s" in out


def test_fractions_learn_an_atlas_per_value_and_match_along_it(reference):
    with h5py.File(reference / "frac.h5", "r") as f:
        a, c = f["atlas"], f["catalogue"]
        assert int(a.attrs["n_values"]) == 2 and set(a["value"][()].tolist()) == {0, 1}
        frac = c["fraction"][()]
        n = int(c.attrs["n_attractors"])
        assert frac.shape[0] == 2 and np.all(frac[:, :n].sum(axis=1) <= 1.0 + 1e-12)
        # no value has two entries with the same number: labels are one entry per attractor
        lab = f["fractions"]["attractor"][()]
        assert lab.min() >= -2 and lab.max() < n


@pytest.mark.parametrize("run", [["--jobs", "2"], ["--jobs", "2", "--backend", "threads"]])
def test_jobs_and_threads_give_the_same_file(run, reference, tmp_path, monkeypatch):
    assert cli_inproc([*MAPPED, *run, "--out", "b.h5"], tmp_path, monkeypatch) == 0
    assert_same_mapped(reference / "ref.h5", tmp_path / "b.h5")


def test_shards_merged_equal_the_whole(reference, tmp_path, monkeypatch):
    assert_same_mapped(reference / "ref.h5", sharded_and_merged(MAPPED, tmp_path, monkeypatch))


def test_a_shard_with_another_atlas_is_refused(reference, tmp_path, monkeypatch, capsys):
    for i in (0, 1):
        assert cli_inproc([*MAPPED, "--jobs", "1", "--shard", f"{i}/2", "--out", "s.h5"],
                          tmp_path, monkeypatch) == 0
    with h5py.File(tmp_path / "s.shard-1-of-2.h5", "r+") as f:
        keys = f["atlas"]["cell_key"][()]
        f["atlas"]["cell_key"][...] = keys + 1
    assert cli_inproc(["merge", "s.shard-0-of-2.h5", "s.shard-1-of-2.h5", "--out", "m.h5"],
                      tmp_path, monkeypatch) == 2
    assert "another atlas" in capsys.readouterr().err
    assert not (tmp_path / "m.h5").exists()


def test_resume_after_a_partial_run_reads_the_atlas_and_equals_the_whole(reference, tmp_path,
                                                                         monkeypatch):
    from drillsweep import mapper

    with h5py.File(interrupted_after(MAPPED, 5, tmp_path, monkeypatch), "r") as f:
        assert f["basins"]["done"][()].sum() == 5 and int(f["atlas"].attrs["complete"]) == 1

    def no_learning(*a, **k):
        raise AssertionError("the atlas is in the file: a resume must not learn it again")
    monkeypatch.setattr(mapper, "learn", no_learning)
    assert cli_inproc([*MAPPED, "--jobs", "1", "--out", "r.h5", "--resume"], tmp_path,
                      monkeypatch) == 0
    assert_same_mapped(reference / "ref.h5", tmp_path / "r.h5")


def test_an_unfinished_atlas_is_learnt_again(reference, tmp_path, monkeypatch):
    assert cli_inproc([*MAPPED, "--jobs", "1", "--out", "u.h5"], tmp_path, monkeypatch) == 0
    with h5py.File(tmp_path / "u.h5", "r+") as f:          # as if killed while writing it
        del f["atlas"].attrs["complete"]
        f["atlas"]["cell_key"][...] = 0
        f["basins"]["done"][...] = 0
    assert cli_inproc([*MAPPED, "--jobs", "1", "--out", "u.h5", "--resume"], tmp_path,
                      monkeypatch) == 0
    assert_same_mapped(reference / "ref.h5", tmp_path / "u.h5")


BAD = [
    (["--cell", "0"], "--cell"), (["--cell", "-1"], "--cell"), (["--cell", "nan"], "--cell"),
    (["--t-max", "20"], "--t-max 20 s must be at least one piece"), (["--piece", "0"], "--piece"),
    (["--learn", "0"], "--learn"), (["--hits", "0"], "--hits"),
    (["--recurrences", "-2"], "--recurrences"), (["--horizon", "decide"], "--horizon decide"),
    (["--escape-members", "0"], "--escape-members must be at least 1"),
    (["--escape-t-max", "10"], "--escape-t-max 10 s must be at least one piece"),
    (["--no-escape", "--escape-members", "8"], "contradict"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_mapper_input_is_one_line_and_exit_2(change, message, tmp_path, monkeypatch, capsys):
    argv = list(MAPPED)
    if change[0] == "--no-escape":
        argv, change = [*argv, "--no-escape"], change[1:]
    argv = with_flags(argv, change)
    assert cli_inproc([*argv, "--out", "bad.h5"], tmp_path, monkeypatch) == 2
    assert_one_line_error(capsys, message, tmp_path)


def test_a_mapper_setting_without_mapper_is_refused(tmp_path, monkeypatch, capsys):
    argv = [a for a in MAPPED if a != "--mapper"]
    assert cli_inproc([*argv, "--out", "bad.h5"], tmp_path, monkeypatch) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "give --mapper too" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_dask_gives_the_same_file(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        proc = cli([*MAPPED, "--backend", "dask", "--scheduler", cluster.scheduler_address,
                    "--out", "dask.h5"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert_same_mapped(reference / "ref.h5", tmp_path / "dask.h5")


def test_escape_members_killed_midway_are_resumed_to_the_same_file(reference, tmp_path,
                                                                    monkeypatch):
    from drillsweep.store import transients as store_transients

    real = stop_after(monkeypatch, store_transients, "write_member", 2)
    assert cli_inproc([*MAPPED, "--jobs", "1", "--out", "e.h5"], tmp_path, monkeypatch) == 130
    with h5py.File(tmp_path / "e.h5", "r") as f:
        assert f["transients"]["member_done"][()].sum() == 2 and f["basins"]["done"][()].sum() == 0
    monkeypatch.setattr(store_transients, "write_member", real)
    assert cli_inproc([*MAPPED, "--jobs", "1", "--out", "e.h5", "--resume"], tmp_path,
                      monkeypatch) == 0
    assert_same_mapped(reference / "ref.h5", tmp_path / "e.h5")

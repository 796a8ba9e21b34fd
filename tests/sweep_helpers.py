"""Helpers shared by the sweep tests: running the CLI, reading sweep files, comparing them bitwise.

Everything here reads files through h5py only, so a helper cannot hide a bug of drillsweep.store.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

from drillsweep import Params, Settings
from drillsweep.cli import main

#: Root attributes that legitimately differ between two runs of the same spec.
RUN_ATTRS = {"created_utc", "command_line", "history", "git_commit", "platform",
             "merged_from"}
#: Per-point variables that differ between identical runs.
TIMINGS = {"wall_time"}
TWO_PI = 2.0 * math.pi


def cli(args: list[str], cwd: Path, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """``python -m drillsweep ARGS`` in a real subprocess, output captured as text."""
    return subprocess.run([sys.executable, "-m", "drillsweep", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, check=False)


def cli_inproc(args: list[str], cwd: Path, monkeypatch) -> int:
    """``drillsweep.cli.main(ARGS)`` in this process, relative paths taken from ``cwd``."""
    monkeypatch.chdir(cwd)
    return main([str(a) for a in args])


def computed(stderr: str) -> int:
    """How many points a sweep command says it computed (its summary line on stderr)."""
    m = re.search(r"(\d+) (?:points )?computed", stderr)
    assert m, stderr
    return int(m.group(1))


def assert_input_error(proc: subprocess.CompletedProcess) -> str:
    """Exit 2 with exactly one line ``error: ...`` on stderr and no traceback; returns the line."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    return lines[0]


def group_names(path: Path) -> list[str]:
    with h5py.File(path, "r") as f:
        return json.loads(f.attrs["groups_json"])


def read_group(path: Path, group: str) -> dict[str, np.ndarray]:
    """Every dataset of one sweep group, as numpy arrays."""
    with h5py.File(path, "r") as f:
        g = f[group]
        return {name: g[name][()] for name in g if isinstance(g[name], h5py.Dataset)}


def group_attrs(path: Path, group: str) -> dict[str, object]:
    with h5py.File(path, "r") as f:
        return {k: _plain(v) for k, v in f[group].attrs.items()}


def root_attrs(path: Path) -> dict[str, object]:
    with h5py.File(path, "r") as f:
        return {k: _plain(v) for k, v in f.attrs.items()}


def _plain(v: object) -> object:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, bytes):
        return v.decode()
    return v.item() if hasattr(v, "item") else v


def same_attrs(a: h5py.AttributeManager, b: h5py.AttributeManager) -> bool:
    """Whether two objects carry the same attributes, a NaN equal to a NaN (repr compares)."""
    return {k: repr(_plain(v)) for k, v in a.items()} == {k: repr(_plain(v)) for k, v in b.items()}


def assert_same_results(a: Path, b: Path, ignore: set[str] = TIMINGS) -> None:
    """Same groups, same attributes (bar run metadata) and bitwise the same data but ``ignore``."""
    ra, rb = root_attrs(a), root_attrs(b)
    assert ra.keys() - {"merged_from"} == rb.keys() - {"merged_from"}
    assert {k: v for k, v in ra.items() if k not in RUN_ATTRS} == \
           {k: v for k, v in rb.items() if k not in RUN_ATTRS}
    assert group_names(a) == group_names(b)
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        assert set(fa.keys()) == set(fb.keys())
        for name in group_names(a):
            ga, gb = fa[name], fb[name]
            assert {k: _plain(v) for k, v in ga.attrs.items()} == \
                   {k: _plain(v) for k, v in gb.attrs.items()}
            assert set(ga.keys()) == set(gb.keys())
            for var in ga:
                if var in ignore:
                    continue
                x, y = ga[var][()], gb[var][()]
                assert x.dtype == y.dtype and x.shape == y.shape, (name, var)
                same = (x.tolist() == y.tolist()) if x.dtype == object else x.tobytes() == y.tobytes()
                assert same, f"{name}/{var} differs: {x!r} vs {y!r}"


def point_inputs(path: Path, group: str, k: int) -> tuple[Params, Settings]:
    """The parameters and settings of point k as recorded in the file (spec JSON + coordinate)."""
    spec = json.loads(root_attrs(path)["spec_json"])
    attrs = group_attrs(path, group)
    coord = attrs["coordinate"]
    value = float(read_group(path, group)[coord][k])
    params = Params(**spec["params"]).replace(F_b=float(attrs["wob_N"]), **{coord: value})
    return params, Settings(**spec["settings"])


def expected_handover(final_state: np.ndarray, phi_mr_end: float) -> tuple[np.ndarray, float]:
    """What a followed point must start from, written out independently of drillsweep: the final
    state and table angle with phi and phi_mr both brought back by the whole turns of phi."""
    turns = math.floor(final_state[2] / TWO_PI)
    state = np.array(final_state, dtype=np.float64)
    state[2] -= turns * TWO_PI
    return state, phi_mr_end - turns * TWO_PI


def fingerprint(path: Path) -> tuple[str, int, int]:
    """(sha256 of the bytes, size, mtime in ns) of a file."""
    st = path.stat()
    return hashlib.sha256(path.read_bytes()).hexdigest(), st.st_size, st.st_mtime_ns


def age(path: Path, seconds: float = 3600.0) -> None:
    """Set a file's mtime into the past, so that any later write shows as a changed mtime."""
    t = path.stat().st_mtime - seconds
    os.utime(path, (t, t))


def done_count(path: Path) -> int | None:
    """Done points in a file that another process may be writing (None if not readable now)."""
    try:
        with h5py.File(path, "r", locking=False) as f:
            return int(sum(int(np.count_nonzero(f[g]["done"][()]))
                           for g in json.loads(f.attrs["groups_json"])))
    except Exception:  # noqa: BLE001 - a file mid-creation or mid-write: just try again later
        return None


def stop_after(monkeypatch, owner, name: str, n: int):
    """Replace ``owner.name`` (a writer, or run_point) by one that runs n times and then raises
    KeyboardInterrupt, as Ctrl-C between two calls does; returns the real one (to put back)."""
    real, done = getattr(owner, name), []

    def run_then_stop(*args):
        if len(done) == n:
            raise KeyboardInterrupt
        out = real(*args)
        done.append(1)
        return out

    monkeypatch.setattr(owner, name, run_then_stop)
    return real


def with_flags(argv: list[str], change: list[str]) -> list[str]:
    """``argv`` with each FLAG VALUE pair of ``change`` replacing that flag's value, or added."""
    argv = list(argv)
    for flag, value in zip(change[::2], change[1::2]):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    return argv


def assert_one_line_error(capsys, message: str, directory: Path) -> None:
    """The command printed one line ``error: ...`` holding ``message`` and left ``directory``
    empty (no file, not even a partial one)."""
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert list(directory.iterdir()) == []


def sharded_and_merged(argv: list[str], tmp_path: Path, monkeypatch, shards: int = 2) -> Path:
    """Run ``argv`` as ``shards`` shards (one worker each) and merge them; the merged file."""
    for i in range(shards):
        assert cli_inproc([*argv, "--jobs", "1", "--shard", f"{i}/{shards}", "--out", "s.h5"],
                          tmp_path, monkeypatch) == 0
    parts = [f"s.shard-{i}-of-{shards}.h5" for i in range(shards)]
    assert cli_inproc(["merge", *parts, "--out", "m.h5"], tmp_path, monkeypatch) == 0
    return tmp_path / "m.h5"


def interrupted_after(argv: list[str], n: int, tmp_path: Path, monkeypatch) -> Path:
    """Run ``argv`` on one worker, interrupted (exit 130) after n points are written; the file.
    The writer is put back, so a ``--resume`` after it runs to the end."""
    from drillsweep.store import SweepFile

    real = stop_after(monkeypatch, SweepFile, "write_point", n)
    assert cli_inproc([*argv, "--jobs", "1", "--out", "r.h5"], tmp_path, monkeypatch) == 130
    monkeypatch.setattr(SweepFile, "write_point", real)
    return tmp_path / "r.h5"

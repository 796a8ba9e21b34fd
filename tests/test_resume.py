"""Crash safety and --resume: a sweep killed with SIGKILL (parent and workers) leaves a readable
file whose ``done`` mask is the truth, and --resume completes it to exactly what an uninterrupted
run writes. A resume of another spec, or a second run onto an existing file, is refused and the
file left as it was.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from sweep_helpers import (
    age,
    assert_input_error,
    assert_same_results,
    cli,
    cli_inproc,
    computed,
    done_count,
    fingerprint,
    group_names,
    read_group,
    same_attrs,
)

#: 2 lines x 15 points of 60 s; --max-step 2e-4 makes each point cost ~0.1-0.2 s so the run lasts a
#: few seconds and can be interrupted in the middle. Both lines: a followed chain must resume
#: from the last stored state, restarted points from scratch.
SPEC = ["length", "--wob", "5000", "--ldp", "700:980:20", "--ic", "both",
        "--t-end", "60", "--transient", "50", "--max-step", "2e-4", "--quiet"]
N_POINTS = 30
#: A small sweep for the refusal tests.
SMALL = ["length", "--wob", "5000", "--ldp", "700:780:40", "--ic", "both",
         "--t-end", "20", "--transient", "10", "--quiet", "--jobs", "1"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("reference")
    proc = cli([*SPEC, "--jobs", "2", "--out", "ref.h5"], cwd=d)
    assert proc.returncode == 0, proc.stderr
    return d / "ref.h5"


def with_option(args: list[str], flag: str, value: str) -> list[str]:
    """``args`` with ``flag`` set to ``value`` (replaced if present, else appended)."""
    if flag not in args:
        return [*args, flag, value]
    out = list(args)
    out[out.index(flag) + 1] = value
    return out


def kill_midway(args: list[str], out: Path, cwd: Path, sig: int = signal.SIGKILL,
                timeout: float = 120.0, n_points: int = N_POINTS) -> tuple[int, int, str]:
    """Start the sweep, wait until some but not all points are done, send ``sig`` to its whole
    process group (the parent and its loky workers, as a terminal's Ctrl-C or a batch system's
    kill does); returns the done count seen before, the exit code and stderr."""
    proc = subprocess.Popen([sys.executable, "-m", "drillsweep", *args, "--out", str(out)],
                            cwd=cwd, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout
        seen = None
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"the sweep ended (exit {proc.returncode}) before it could be "
                            f"interrupted; make its points longer\n{proc.stderr.read()}")
            seen = done_count(out) if out.exists() else None
            if seen is not None and 4 <= seen <= n_points - 8:
                break
            time.sleep(0.01)
        else:
            pytest.fail(f"no partial progress seen within {timeout} s (last count {seen})")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, sig)
        try:                     # SIGINT / SIGTERM: the points running finish, then it exits
            _, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            pytest.fail(f"the sweep did not exit within {timeout} s of signal {sig}")
    return seen, proc.returncode, stderr


def assert_consistent_partial(path: Path) -> int:
    """Done points carry complete data; the others are untouched fill values, except at most one
    point whose write the kill cut between its data and its done mark (``done`` is the truth:
    that point is not done and --resume computes it again). Returns #done."""
    total = 0
    cut = 0
    with h5py.File(path, "r") as f:        # readable after the kill, with the normal file lock
        assert f.attrs["kind"] == "sweep"
    for name in group_names(path):
        g = read_group(path, name)
        done = g["done"].astype(bool)
        total += int(done.sum())
        assert (g["status"][done] == 0).all()
        touched = np.zeros(done.shape, dtype=bool)
        for var in ("x_max", "phidot_peak_max", "phi_mr_end", "final_state", "initial_state"):
            assert np.isfinite(g[var][done]).all(), (name, var)
            values = g[var].reshape(done.shape + (-1,))
            touched |= ~np.isnan(values).all(axis=-1) & ~done
        touched |= (g["status"] != -1) & ~done
        touched |= (g["stick_slip"] != -1) & ~done
        cut += int(touched.sum())
    assert cut <= 1, f"{cut} points not done hold data; the single writer cuts at most one"
    return total


def unreadable(path: Path) -> list[str]:
    """The datasets of a sweep file that cannot be read back."""
    bad = []
    with h5py.File(path, "r") as f:
        for name in group_names(path):
            for var in f[name]:
                try:
                    f[name][var][()]
                except OSError:
                    bad.append(f"{name}/{var}")
    return bad


@pytest.mark.parametrize("backend", ["local", "threads"])
def test_kill_and_resume_equals_an_uninterrupted_run(backend, reference, tmp_path):
    out = tmp_path / "sweep.h5"
    run = [*SPEC, "--jobs", "2", "--backend", backend]
    seen, code, _ = kill_midway(run, out, tmp_path)
    assert code == -signal.SIGKILL
    assert unreadable(out) == []
    done = assert_consistent_partial(out)
    assert seen <= done < N_POINTS
    info = cli(["info", "--json", out], cwd=tmp_path)
    assert info.returncode == 0, info.stderr
    assert sum(g["done"] for g in json.loads(info.stdout)["groups"]) == done
    proc = cli([*run, "--out", out, "--resume"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert computed(proc.stderr) == N_POINTS - done          # done points are not recomputed
    assert_same_results(reference, out)
    assert not list(tmp_path.glob("*.part")) and not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize("backend, sig", [("local", signal.SIGINT), ("threads", signal.SIGINT),
                                          ("threads", signal.SIGTERM)],
                         ids=["local-SIGINT", "threads-SIGINT", "threads-SIGTERM"])
def test_ctrl_c_or_sigterm_stops_the_sweep_and_resume_completes_it(backend, sig, reference,
                                                                   tmp_path):
    """Ctrl-C (SIGINT to the process group) or SIGTERM: the sweep stops within the points
    running, exits 130 with one line saying how to continue, keeps what it wrote (the points the
    threads were integrating are dropped, not half-written), and --resume completes it to the
    uninterrupted file."""
    out = tmp_path / "sweep.h5"
    run = [*SPEC, "--jobs", "2", "--backend", backend]
    seen, code, stderr = kill_midway(run, out, tmp_path, sig=sig)
    assert code == 130, stderr
    # loky's resource tracker, a separate process of the group, may print its own warning about
    # the workers' semaphores after drillsweep's line; that is loky's, not drillsweep's output
    lines = [ln for ln in stderr.strip().splitlines()
             if "resource_tracker" not in ln and not ln.startswith(" ")]
    assert lines[-1] == f"error: interrupted; finished points are in {out}; continue with --resume"
    assert "Traceback" not in stderr
    if backend == "threads":         # (loky may add its own lines about its workers)
        assert len(lines) == 1, stderr
    assert unreadable(out) == []
    done = assert_consistent_partial(out)
    assert seen <= done < N_POINTS
    with h5py.File(out, "r") as f:
        assert str(f.attrs["history"]).rstrip().endswith("interrupted")
    proc = cli([*run, "--out", out, "--resume"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert computed(proc.stderr) == N_POINTS - done
    assert_same_results(reference, out)


#: Runs drillsweep.cli.main(ARGS) and SIGKILLs its own process group (itself and its loky
#: workers) just before or just after the N-th h5py flush; flush 1 is the history line the run
#: starts with, flush k + 1 the one that ends point k.
CRASH_SCRIPT = """\
import os, signal, sys
import h5py
from drillsweep.cli import main

when, n = sys.argv[1], int(sys.argv[2])
real, count = h5py.File.flush, 0

def flush(self):
    global count
    count += 1
    if when == "before" and count == n:
        os.killpg(0, signal.SIGKILL)
    real(self)
    if when == "after" and count == n:
        os.killpg(0, signal.SIGKILL)

h5py.File.flush = flush
sys.exit(main(sys.argv[3:]))
"""
CRASH = ["length", "--wob", "5000", "--ldp", "700:860:40", "--ic", "both",
         "--t-end", "20", "--transient", "10", "--quiet"]


def crash(tmp_path: Path, when: str, n: int, jobs: int, backend: str | None = None) -> Path:
    script = tmp_path / "crash.py"
    script.write_text(CRASH_SCRIPT)
    run = [*CRASH, "--jobs", str(jobs), *(["--backend", backend] if backend else [])]
    proc = subprocess.run([sys.executable, str(script), when, str(n), *run,
                           "--out", "crash.h5"], cwd=tmp_path, start_new_session=True,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    return tmp_path / "crash.h5"


@pytest.mark.parametrize("jobs, backend", [(1, None), (2, "local"), (2, "threads")])
def test_kill_between_two_points_then_resume(tmp_path, monkeypatch, jobs, backend):
    """Killed right after point 3 was flushed: exactly 3 points are done (with one worker, the
    first 3 of the followed line, so its resume must start from the stored state), and --resume
    makes the file an uninterrupted run would have made."""
    out = crash(tmp_path, "after", 4, jobs, backend)
    assert unreadable(out) == []
    assert assert_consistent_partial(out) == 3
    assert cli_inproc([*CRASH, "--jobs", "1", "--out", out.name, "--resume"], tmp_path,
                      monkeypatch) == 0
    assert cli_inproc([*CRASH, "--jobs", "1", "--out", "ref.h5"], tmp_path, monkeypatch) == 0
    assert_same_results(tmp_path / "ref.h5", out)


def test_kill_just_before_a_flush_leaves_a_readable_file(tmp_path, monkeypatch):
    out = crash(tmp_path, "before", 6, 1)
    assert unreadable(out) == []
    done = assert_consistent_partial(out)
    assert done in (4, 5)
    assert cli(["info", "--json", out.name], cwd=tmp_path).returncode == 0
    assert cli_inproc([*CRASH, "--jobs", "1", "--out", out.name, "--resume"], tmp_path,
                      monkeypatch) == 0
    assert cli_inproc([*CRASH, "--jobs", "1", "--out", "ref.h5"], tmp_path, monkeypatch) == 0
    assert_same_results(tmp_path / "ref.h5", out)


def test_resume_of_a_complete_file_computes_nothing(reference, tmp_path):
    out = tmp_path / "ref.h5"
    out.write_bytes(reference.read_bytes())
    proc = cli([*SPEC, "--jobs", "1", "--out", out, "--resume"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert computed(proc.stderr) == 0
    assert_same_results(reference, out, ignore=set())       # wall times too: nothing rewritten


class Crash(OSError):
    """What a full disk or a dead NFS server would raise in the middle of a write."""


def test_a_write_interrupted_midway_leaves_the_point_not_done(tmp_path, monkeypatch):
    """write_point writes the data, then the done mark: a failure while writing the data of a
    point leaves that point not done (so a resume recomputes it), however far the data got."""
    from drillsweep import sweep

    real = sweep.run_point
    calls = {"n": 0}

    class Poisoned(dict):
        """A record whose 10th read fails, i.e. part of its data is already in the file."""

        reads = 0

        def __getitem__(self, key):
            self.reads += 1
            if self.reads == 10:
                raise Crash("simulated I/O failure")
            return super().__getitem__(key)

    def run_point(*args):
        calls["n"] += 1
        rec = real(*args)
        return Poisoned(rec) if calls["n"] == 4 else rec

    monkeypatch.setattr(sweep, "run_point", run_point)
    with pytest.raises(Crash):
        cli_inproc([*SMALL, "--out", "s.h5"], tmp_path, monkeypatch)
    done = {name: read_group(tmp_path / "s.h5", name)["done"] for name in group_names(tmp_path / "s.h5")}
    assert sum(int(d.sum()) for d in done.values()) == 3, done
    monkeypatch.setattr(sweep, "run_point", real)
    assert cli_inproc([*SMALL, "--out", "s.h5", "--resume"], tmp_path, monkeypatch) == 0
    assert cli_inproc([*SMALL, "--out", "ref.h5"], tmp_path, monkeypatch) == 0
    assert_same_results(tmp_path / "ref.h5", tmp_path / "s.h5")


@pytest.fixture()
def small_file(tmp_path, monkeypatch):
    assert cli_inproc([*SMALL, "--out", "s.h5"], tmp_path, monkeypatch) == 0
    path = tmp_path / "s.h5"
    age(path)
    return path


@pytest.mark.parametrize("change", [
    ["--t-end", "21"], ["--wob", "6000"], ["--ldp", "700:820:40"], ["--rtol", "1e-9"],
    ["--set", "mu_e=0.4"], ["--ic", "restarted"], ["--ic-state", "0,0,0,1"],
])
def test_resume_of_another_spec_is_refused_and_the_file_keeps_its_bytes(change, small_file):
    before = fingerprint(small_file)
    args = with_option([*SMALL, "--out", small_file.name, "--resume"], *change)
    line = assert_input_error(cli(args, cwd=small_file.parent))
    assert "different spec" in line and "--overwrite" in line
    assert fingerprint(small_file)[:2] == before[:2]


def test_resume_of_another_spec_leaves_the_mtime(small_file):
    before = fingerprint(small_file)
    args = with_option([*SMALL, "--out", small_file.name, "--resume"], "--t-end", "21")
    assert_input_error(cli(args, cwd=small_file.parent))
    assert fingerprint(small_file) == before


def test_an_existing_file_is_refused_without_resume_or_overwrite(small_file):
    before = fingerprint(small_file)
    for args in (SMALL, with_option(SMALL, "--jobs", "2"), with_option(SMALL, "--wob", "6000")):
        line = assert_input_error(cli([*args, "--out", small_file.name], cwd=small_file.parent))
        assert "already exists" in line and "--resume" in line and "--overwrite" in line
        assert fingerprint(small_file) == before


def test_resume_of_a_missing_file_starts_it_fresh_and_says_so(small_file):
    """As ``run --resume`` does (the SLURM array script relies on it): one line, then the same
    file as a run without --resume."""
    proc = cli([*SMALL, "--out", "new.h5", "--resume"], cwd=small_file.parent)
    assert proc.returncode == 0, proc.stderr
    notes = [ln for ln in proc.stderr.splitlines() if "does not exist" in ln]
    assert notes == ["--resume: new.h5 does not exist yet; starting it fresh"], proc.stderr
    assert "error" not in proc.stderr
    assert_same_results(small_file, small_file.parent / "new.h5")


def test_resume_of_a_file_that_is_not_a_sweep_is_refused(tmp_path):
    (tmp_path / "x.h5").write_bytes(b"not hdf5 at all")
    assert_input_error(cli([*SMALL, "--out", "x.h5", "--resume"], cwd=tmp_path))
    assert (tmp_path / "x.h5").read_bytes() == b"not hdf5 at all"


def test_overwrite_replaces_the_file(small_file, monkeypatch):
    other = with_option(SMALL, "--t-end", "25")
    assert cli_inproc([*other, "--out", small_file.name, "--overwrite"], small_file.parent,
                      monkeypatch) == 0
    with h5py.File(small_file, "r") as f:
        assert f.attrs["t_end"] == 25.0
    assert cli_inproc([*other, "--out", "fresh.h5"], small_file.parent, monkeypatch) == 0
    assert_same_results(small_file.parent / "fresh.h5", small_file)


#: A basins grid of 5 x 6 slow points (as SPEC's): the points and then the catalogue.
BASINS = ["basins", "--set", "l_dp=2690", "--wob", "5000", "--axis", "x=-0.004:0.004:0.002",
          "--axis", "x_dot=-0.005:0.005:0.002", "--t-end", "60", "--transient", "50",
          "--max-step", "2e-4", "--quiet", "--jobs", "2"]


def test_a_killed_basins_run_resumes_to_the_uninterrupted_file_and_catalogue(tmp_path):
    """SIGKILL to a basins run midway leaves a readable file whose done points are complete and
    whose catalogue is not written yet (analysed 0); --resume computes the rest and writes the
    catalogue, equal to an uninterrupted run's."""
    ref = cli([*BASINS, "--out", "ref.h5"], cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "b.h5"
    seen, code, _ = kill_midway(BASINS, out, tmp_path, n_points=30)
    assert code == -signal.SIGKILL
    done = assert_consistent_partial(out)
    assert seen <= done < 30
    with h5py.File(out, "r") as f:
        assert f.attrs["analysed"] == 0 and f["catalogue"].attrs["n_attractors"] == -1
    proc = cli([*BASINS, "--out", out, "--resume"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert computed(proc.stderr) == 30 - done
    assert_same_results(tmp_path / "ref.h5", out)
    with h5py.File(tmp_path / "ref.h5", "r") as fa, h5py.File(out, "r") as fb:
        assert fb.attrs["analysed"] == 1
        assert same_attrs(fa["catalogue"].attrs, fb["catalogue"].attrs)   # basin entropy too
        assert np.isfinite(fb["catalogue"].attrs["basin_entropy_S_b"])
        for var in fa["catalogue"]:
            assert np.array_equal(fa["catalogue"][var][()], fb["catalogue"][var][()],
                                  equal_nan=fa["catalogue"][var].dtype.kind == "f"), var


ESCAPE = ["escape", "--wob", "5000", "--set", "l_dp=2690", "--from-time", "1000", "--leave",
          "x_max>12mm", "--members", "40", "--t-max", "600", "--max-step", "2e-3", "--quiet",
          "--jobs", "2"]


def test_a_killed_escape_run_resumes_to_the_uninterrupted_file_and_statistics(tmp_path):
    """SIGKILL to an escape ensemble midway leaves a readable file whose done members are
    complete and whose statistics are not written yet; --resume computes the other members and
    writes the survival curve and the escape rate, equal to an uninterrupted run's."""
    ref = cli([*ESCAPE, "--out", "ref.h5"], cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "e.h5"
    seen, code, _ = kill_midway(ESCAPE, out, tmp_path, n_points=40)
    assert code == -signal.SIGKILL
    done = assert_consistent_partial(out)
    assert seen <= done < 40
    with h5py.File(out, "r") as f:
        assert f.attrs["analysed"] == 0 and not any(k.startswith("escape_")
                                                   for k in f["survival"].attrs)
    proc = cli([*ESCAPE, "--out", out, "--resume"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert computed(proc.stderr) == 40 - done
    assert_same_results(tmp_path / "ref.h5", out)
    with h5py.File(tmp_path / "ref.h5", "r") as fa, h5py.File(out, "r") as fb:
        assert fb.attrs["analysed"] == 1
        assert same_attrs(fa["survival"].attrs, fb["survival"].attrs)
        for var in ("survival", "at_risk", "escapes"):
            assert np.array_equal(fa["survival"][var][()], fb["survival"][var][()],
                                  equal_nan=True), var


MAPPED = ["basins", "--set", "l_dp=2690", "--wob", "5000", "--axis", "x=-0.01:0.0125:0.0025",
          "--axis", "x_dot=-0.012:0.0105:0.0025", "--mapper", "--learn", "4",
          "--recurrences", "40", "--locate", "80", "--hits", "10", "--t-max", "800",
          "--escape-members", "4", "--escape-t-max", "1000", "--max-step", "2e-3", "--quiet",
          "--jobs", "2"]


def test_a_killed_mapped_basins_run_resumes_to_the_uninterrupted_file(tmp_path):
    """SIGKILL to a mapped basins run midway (its atlas and escape members written, some
    points done) leaves a readable file; --resume reads the atlas, maps the rest and writes
    the catalogue and the asymptotic fractions, equal to an uninterrupted run's."""
    ref = cli([*MAPPED, "--out", "ref.h5"], cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "m.h5"
    seen, code, _ = kill_midway(MAPPED, out, tmp_path, n_points=100)
    assert code == -signal.SIGKILL
    done = assert_consistent_partial(out)
    assert seen <= done < 100
    proc = cli([*MAPPED, "--out", out, "--resume"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "learning the atlas" not in proc.stderr
    assert computed(proc.stderr) == 100 - done
    assert_same_results(tmp_path / "ref.h5", out)
    with h5py.File(tmp_path / "ref.h5", "r") as fa, h5py.File(out, "r") as fb:
        for g in ("atlas", "transients", "catalogue"):
            for var in fa[g]:
                x, y = fa[g][var][()], fb[g][var][()]
                assert (x.tolist() == y.tolist() if x.dtype == object
                        else x.tobytes() == y.tobytes()), (g, var)

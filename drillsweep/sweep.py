"""Continuation sweeps over drill-pipe length l_dp or rotary speed omega_mr (the paper's Section 4).

Vocabulary (after ChaosTools' orbit diagrams):

* a **line** is one curve of a diagram: one WOB, one way of choosing initial states, one direction;
* **restarted**: every point of a line starts from the same initial state (zeros by default);
* **followed**: point k starts from the final state of point k-1 (:meth:`Result.handover`), the
  rotary table continuing from the angle where the previous point left it;
* a **down** frequency line starts from the final state of the up line's last point (same WOB).

A :class:`SweepSpec` is fully resolved and validated before anything runs: every point's
parameters are built (so a negative rate of penetration anywhere is refused up front). Its
:meth:`SweepSpec.to_dict` is what is hashed and stored, so ``--resume`` can refuse a different spec.

Execution (:func:`run_sweep`): restarted points are independent tasks; a followed line is a chain
whose next point becomes ready when its predecessor is written. Tasks go to a backend in waves of
ready tasks: threads of this process (:class:`ThreadBackend`; the kernel releases the GIL), loky
worker processes (:class:`LocalBackend`) or a dask cluster through joblib
(:class:`drillsweep.cluster.DaskBackend`). Only the calling thread of this process writes the file,
point by point (data, then done mark, then flush). Each point is a pure function of its inputs, so
the results do not depend on the backend or the number of workers.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .params import Params
from .simulate import Result, Settings, check_state, handover, simulate
from .units import N_PER_LBF, RAD_S_PER_RPM, lbf

LENGTH = "length"
FREQUENCY = "frequency"
RESTARTED = "restarted"
FOLLOWED = "followed"
UP = "up"
DOWN = "down"
COORDINATE = {LENGTH: "l_dp", FREQUENCY: "omega_mr"}


def parse_range(text: str, what: str) -> np.ndarray:
    """``START:STOP:STEP`` (STOP included when on the grid) or a single value, as floats."""
    nums = []
    for p in str(text).split(":"):
        try:
            nums.append(float(p))
        except ValueError:
            if not p.strip():
                raise InputError(f"malformed {what} range {text!r}: expected START:STOP:STEP"
                                 ) from None
            raise InputError(f"{what} {text}: {p.strip()!r} is not a number") from None
    return range_values(nums, text, what)


def range_values(nums: list[float], text: str, what: str) -> np.ndarray:
    """The grid of ``[START, STOP, STEP]`` (or ``[VALUE]``) parsed from ``text``."""
    if len(nums) == 1:
        nums = [nums[0], nums[0], 1.0]
    if len(nums) != 3 or not all(math.isfinite(v) for v in nums):
        raise InputError(f"malformed {what} range {text!r}: expected START:STOP:STEP")
    start, stop, step = nums
    if step <= 0:
        raise InputError(f"{what} range {text!r} needs a positive STEP, got {step:g}")
    if stop < start:
        raise InputError(f"{what} range {text!r} is reversed (STOP < START); "
                         "give it ascending, the direction is a separate option")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    values = start + step * np.arange(n)
    if values.size == 0:
        raise InputError(f"{what} range {text!r} is empty")
    return values


@dataclass(frozen=True)
class Line:
    """One curve of a diagram, its points in computation order."""

    name: str
    wob_N: float
    ic: str                  # RESTARTED | FOLLOWED
    direction: str           # UP | DOWN (order of the coordinate values)
    values: tuple[float, ...]
    start_after: str | None = None   # name of the line whose last point seeds this one

    def to_dict(self) -> dict[str, object]:
        return {"name": self.name, "wob_N": self.wob_N, "wob_lbf": lbf(self.wob_N),
                "ic": self.ic, "direction": self.direction, "values": list(self.values),
                "start_after": self.start_after}


@dataclass(frozen=True)
class SweepSpec:
    """Everything that determines a sweep's numbers (and nothing that does not, like --jobs)."""

    sweep: str                     # LENGTH | FREQUENCY
    scenario: str
    base: Params                   # resolved parameters; F_b and the coordinate vary per point
    settings: Settings
    initial_state: tuple[float, float, float, float]
    lines: tuple[Line, ...]
    version: str = field(default="")

    @property
    def coordinate(self) -> str:
        return COORDINATE[self.sweep]

    def point_params(self, line: Line | str, k: int) -> Params:
        """A new Params for point k of a line (never a mutated shared object)."""
        if isinstance(line, str):
            line = self.line(line)
        return self.base.replace(F_b=line.wob_N, **{self.coordinate: line.values[k]})

    def line(self, name: str) -> Line:
        return next(ln for ln in self.lines if ln.name == name)

    # what run_sweep asks of every spec (sweep lines here; drillsweep.grid for maps and basins)
    def group_names(self) -> list[str]:
        return [ln.name for ln in self.lines]

    def independent_points(self) -> list[tuple[str, int]]:
        """The points that start from a given state (restarted lines), in order."""
        return [(ln.name, k) for ln in self.lines if ln.ic == RESTARTED
                for k in range(len(ln.values))]

    def chains(self) -> list[list[tuple[str, int]]]:
        """Points that start from the previous one's final state, chain by chain (followed
        lines; a frequency down line continues its up line's chain)."""
        return [[(ln.name, k) for ln in ch.lines for k in range(len(ln.values))]
                for ch in _chains(self, set(self.group_names()))]

    def start_state(self, name: str, k: int) -> tuple[np.ndarray, float]:
        """State and rotary-table angle of an independent point or a chain's first point."""
        return np.array(self.initial_state, dtype=np.float64), 0.0

    @property
    def n_points(self) -> int:
        return sum(len(ln.values) for ln in self.lines)

    def to_dict(self) -> dict[str, object]:
        return {
            "kind": "sweep", "sweep": self.sweep, "scenario": self.scenario,
            "coordinate": self.coordinate, "params": self.base.to_dict(),
            "settings": self.settings.to_dict(), "initial_state": list(self.initial_state),
            "lines": [ln.to_dict() for ln in self.lines], "drillsweep_version": self.version,
        }


class OneGroup:
    """What :func:`run_sweep` asks of a spec whose points are independent runs of one group
    named ``kind`` (escape members, edge tracks): the spec gives ``kind``, ``n_points`` and its
    ``run`` (the picklable point runner)."""

    kind = ""

    @property
    def group(self) -> str:
        return self.kind

    @property
    def point_runner(self):
        return self.run

    def group_names(self) -> list[str]:
        return [self.kind]

    def independent_points(self) -> list[tuple[str, int]]:
        return [(self.kind, k) for k in range(self.n_points)]

    def chains(self) -> list:
        return []


def _wob_label(wob_N: float) -> str:
    lbf = wob_N / N_PER_LBF
    return f"wob{lbf:.0f}lbf" if abs(lbf - round(lbf)) < 1e-6 * max(1.0, lbf) else f"wob{lbf:.6g}lbf"


def build_spec(sweep: str, base: Params, settings: Settings, wobs_N: list[float],
               values: np.ndarray, ic: str = "both", direction: str = "both",
               initial_state=(0.0, 0.0, 0.0, 0.0), scenario: str = "") -> SweepSpec:
    """Resolve a sweep into lines and validate every point's parameters.

    Length sweeps: one line per WOB and IC mode (``ic`` restarted, followed or both), l_dp
    ascending. Frequency sweeps: followed lines per WOB, up (ascending omega_mr) and/or down
    (descending); with both, the down line starts from the up line's last point.
    """
    from ._version import __version__

    if sweep not in COORDINATE:
        raise InputError(f"unknown sweep {sweep!r} (known: length, frequency)")
    if not wobs_N:
        raise InputError("no WOB given")
    for w in wobs_N:
        if not (math.isfinite(w) and w > 0):
            raise InputError(f"WOB must be positive, got {w:g} N")
    if len(set(wobs_N)) != len(wobs_N):
        raise InputError("the same WOB is given twice")
    state = check_state(initial_state)
    vals = tuple(float(v) for v in values)
    if len(vals) == 0:
        raise InputError("the sweep has no points")
    lines: list[Line] = []
    labels = [_wob_label(w) for w in wobs_N]
    if len(set(labels)) != len(labels):
        labels = [f"wob{w:.6g}N" for w in wobs_N]
    for w, label in zip(wobs_N, labels):
        if sweep == LENGTH:
            modes = {"both": (RESTARTED, FOLLOWED), RESTARTED: (RESTARTED,), FOLLOWED: (FOLLOWED,)}
            if ic not in modes:
                raise InputError(f"unknown --ic {ic!r} (known: restarted, followed, both)")
            for mode in modes[ic]:
                lines.append(Line(f"{label}_{mode}", w, mode, UP, vals))
        else:
            dirs = {"both": (UP, DOWN), UP: (UP,), DOWN: (DOWN,)}
            if direction not in dirs:
                raise InputError(f"unknown --direction {direction!r} (known: up, down, both)")
            if ic not in (FOLLOWED, "both"):
                raise InputError("frequency sweeps are quasi-static continuations: --ic followed")
            for d in dirs[direction]:
                ordered = vals if d == UP else vals[::-1]
                after = f"{label}_up" if (d == DOWN and direction == "both") else None
                lines.append(Line(f"{label}_{d}", w, FOLLOWED, d, ordered, after))
    spec = SweepSpec(sweep, scenario, base, settings.resolved(base), state, tuple(lines),
                     __version__)
    for ln in spec.lines:            # every point must be a valid model (e.g. ROP > 0, Eq 11)
        for k in range(len(ln.values)):
            spec.point_params(ln, k)
    return spec


# --- one point (runs in a worker) -----------------------------------------------------------------

#: Scalar per-point results stored in the file, in this order.
POINT_SCALARS = (
    "x_max", "x_min", "x_dot_max", "x_dot_min", "phidot_max", "phidot_min", "twist_mean",
    "twist_amplitude", "stick_fraction", "contact_loss_fraction", "x_peak_max", "phidot_peak_max",
    "gap_min", "gap_max", "phi_mr0", "phi_mr_end", "wall_time", "window_start", "t_reached",
)
POINT_FLAGS = ("stick_slip", "bit_bounce", "settled_early")
POINT_COUNTS = ("n_peaks_x", "n_peaks_phidot", "n_stick_episodes", "n_contact_losses", "steps",
                "rejected_steps")


def point_record(result: Result) -> dict[str, object]:
    """What is stored of one point (plain numbers and small arrays)."""
    rec: dict[str, object] = {name: float(getattr(result, name)) for name in POINT_SCALARS}
    rec["twist_amplitude"] = float(result.twist_amplitude)
    for name in POINT_FLAGS:
        rec[name] = int(getattr(result, name))
    for name in POINT_COUNTS:
        rec[name] = int(getattr(result, name))
    rec["status"] = int(result.status)
    rec["x_peaks"] = np.asarray(result.peaks_x, dtype=np.float64)
    rec["phidot_peaks"] = np.asarray(result.peaks_phidot, dtype=np.float64)
    rec["initial_state"] = np.asarray(result.initial_state, dtype=np.float64)
    rec["final_state"] = np.asarray(result.final_state, dtype=np.float64)
    if result.settings.classify:
        rec.update(class_record(result))
    if result.settings.shoot:
        rec.update(shoot_record(result.periodic_orbit))
    if result.settings.horizon == "decide":
        rec.update(decision_record(result.decision))
    rec.update(map_record(result))
    return rec


def shoot_record(orbit) -> dict[str, object]:
    """The exact periodic orbit's part of a record (store.SHOOT_VARIABLES); NaN / -1 where
    shooting found none (``periodic`` says why)."""
    from .periodic import OUTCOMES

    found = orbit.converged
    mult = np.full(4, np.nan)
    mult[:orbit.multipliers.size] = orbit.multipliers_abs
    flag = (lambda v: int(v)) if found else (lambda v: -1)
    return {
        "periodic": OUTCOMES.index(orbit.outcome), "orbit_crossings": orbit.crossings if found else 0,
        "orbit_period": orbit.period, "orbit_residual": orbit.residual,
        "orbit_section_point": np.asarray(orbit.section_point if found else np.full(4, np.nan),
                                          dtype=np.float64),
        "orbit_multipliers_abs": mult, "orbit_stable": flag(orbit.stable),
        **{f"orbit_{name}": getattr(orbit, name) if found else np.nan
           for name in ("x_max", "x_min", "phidot_max", "phidot_min", "twist_mean",
                        "twist_amplitude")},
        "orbit_stick_slip": flag(orbit.stick_slip), "orbit_bit_bounce": flag(orbit.bit_bounce),
    }


def decision_record(decision) -> dict[str, object]:
    """How a decided point's class was decided (store.DECIDE_VARIABLES)."""
    from .decide import REASONS

    return {"decision": REASONS.index(decision.reason), "decided_at": decision.decided_at,
            "t_simulated": decision.t_simulated, "orbit_distance": decision.orbit_distance,
            "orbit_eta": decision.orbit_eta}


def map_record(result: Result) -> dict[str, object]:
    """What a map stores beyond a sweep's record (store.MAP_VARIABLES): the stick-slip severity
    (phidot_max - phidot_min) / (2 omega_mr), the range of x and the regime code."""
    omega = result.coefficients.omega_mr
    return {"severity": (result.phidot_max - result.phidot_min) / (2.0 * omega),
            "x_range": result.x_max - result.x_min,
            "regime": int(result.stick_slip) + 2 * int(result.bit_bounce)}


def class_record(result: Result) -> dict[str, object]:
    """The classified point's part of its record (store.CLASS_VARIABLES)."""
    from .classify import CLASSES
    from .store import SECTION_KEEP

    att = result.attractor
    sec = np.full((SECTION_KEEP, 5), np.nan)
    last = att.section_points[-SECTION_KEEP:]
    sec[:last.shape[0]] = last
    return {"attractor_class": CLASSES.index(att.kind), "period": att.period or 0,
            "lyapunov": att.lyapunov, "lyapunov_stderr": att.lyapunov_stderr,
            "settled": int(att.settled), "n_sections": att.n_sections, "section_points": sec}


def run_point(params: Params, settings: Settings, state: np.ndarray, phi_mr0: float,
              runner=None) -> dict[str, object]:
    """Simulate one point (over the fixed span, or until its class is decided: settings.horizon);
    returns its record (a failed integration is a record, not an error). ``runner``: a spec's
    own picklable ``point_runner(params, settings, state, phi_mr0) -> record`` instead (an
    escape member, drillsweep.escape)."""
    if runner is not None:
        return runner(params, settings, state, phi_mr0)
    if settings.horizon == "decide":
        from .decide import run

        return point_record(run(params, settings=settings, initial_state=state, phi_mr0=phi_mr0))
    return point_record(simulate(params, settings=settings, initial_state=state, phi_mr0=phi_mr0))


# --- scheduling -----------------------------------------------------------------------------------

@dataclass
class _Chain:
    """Points of a sweep that each start from the previous one's final state."""

    points: list[tuple[str, int]]
    pos: int = 0                     # the next point to compute
    state: np.ndarray | None = None  # handover for the next point
    phi_mr0: float = 0.0


@dataclass
class _LineChain:
    """The followed lines that feed each other (a frequency up line and its down line)."""

    lines: list[Line]


def _chains(spec: SweepSpec, names: set[str]) -> list[_LineChain]:
    followed = [ln for ln in spec.lines if ln.ic == FOLLOWED and ln.name in names]
    chains: list[_LineChain] = []
    for ln in followed:
        if ln.start_after is not None and ln.start_after in names:
            chain = next(c for c in chains if c.lines[-1].name == ln.start_after)
            chain.lines.append(ln)
        else:
            chains.append(_LineChain([ln]))
    return chains


class Progress:
    """A tqdm bar on a terminal; periodic plain lines in batch logs; a summary line at the end."""

    def __init__(self, total: int, done: int, quiet: bool, label: str, interval: float = 30.0):
        self.total, self.done, self.quiet, self.label = total, done, quiet, label
        self.start = time.monotonic()
        self.last = self.start
        self.interval = interval
        self.start_done = done
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc=label, unit="pt", file=sys.stderr,
                            dynamic_ncols=True)

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
            return
        now = time.monotonic()
        if not self.quiet and now - self.last >= self.interval:
            self.last = now
            print(self.line(now), file=sys.stderr, flush=True)

    def line(self, now: float | None = None) -> str:
        elapsed = (now or time.monotonic()) - self.start
        new = self.done - self.start_done
        if new == 0 and self.done == self.total:
            return f"{self.label}: all {self.total} points were already done"
        rate = new / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.inf
        eta_text = f"{eta:.0f} s" if math.isfinite(eta) else "?"
        return (f"{self.label}: {self.done}/{self.total} points, {rate:.3g} points/s, "
                f"elapsed {elapsed:.0f} s, ETA {eta_text}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@dataclass
class SweepOutcome:
    path: str
    n_points: int
    n_computed: int
    failed: list[tuple[str, str, str]]     # (group, "coordinate=value", reason)
    wall_time: float                        # [s] including loading the kernel and workers
    summary: str = ""                       # the progress line at the end
    complete: bool = False                  # every point of every group is done (all shards)


#: Where the worker pools' helper threads come from (joblib's loky, concurrent.futures).
_POOL_MODULES = ("joblib", "loky", "concurrent", "multiprocessing")


class _Interrupts:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the calling thread (SIGTERM would otherwise
    kill the process without the one-line message) and are remembered, so that the exceptions
    they cause in the worker pool's helper threads (loky's manager thread sees its workers,
    which got the same Ctrl-C, die) are not printed as tracebacks: the interrupt is reported
    once, by the CLI. Any other thread's exception, or a pool thread's with no interrupt within
    a second, is printed as usual."""

    def __init__(self):
        self.event = threading.Event()
        self.old: dict[int, object] = {}
        self.old_hook = None

    def _handler(self, signum, frame):  # noqa: ARG002
        self.event.set()
        raise KeyboardInterrupt

    def _hook(self, args) -> None:
        pool = type(args.thread).__module__.split(".")[0] in _POOL_MODULES if args.thread else False
        if not (pool and self.event.wait(1.0)):
            self.old_hook(args)

    def __enter__(self) -> _Interrupts:
        if _main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self.old[sig] = signal.signal(sig, self._handler)
        self.old_hook, threading.excepthook = threading.excepthook, self._hook
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.old.items():
            signal.signal(sig, handler)
        if not self.event.is_set():  # after an interrupt the pool's threads may still report
            threading.excepthook = self.old_hook


class LocalBackend:
    """Worker processes on this machine (joblib's loky). ``n_jobs == 1`` runs in-process."""

    name = "loky"

    def __init__(self, n_jobs: int):
        self.n_jobs = n_jobs
        self.slots = n_jobs

    def __enter__(self) -> LocalBackend:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def map(self, wave: list[tuple]) -> Iterator[tuple]:
        """Run a wave of (key, args) tasks, yielding (key, record) as each finishes."""
        if self.n_jobs == 1 or len(wave) == 1:
            for key, args in wave:
                yield key, run_point(*args)
            return
        from joblib import Parallel, delayed

        parallel = Parallel(n_jobs=self.n_jobs, return_as="generator_unordered")
        yield from parallel(delayed(_keyed)(key, args) for key, args in wave)


def _keyed(key, args):
    return key, run_point(*args)


class ThreadBackend:
    """Threads of this process. The kernel releases the GIL (``nogil``), so ``n_jobs`` points
    integrate at once with no worker start-up and one copy of numba in memory; the Python around
    the kernel call (validation, derive(), allocation) touches no shared state. ``n_jobs == 1``
    runs in-process, as :class:`LocalBackend` does.

    Interrupted (KeyboardInterrupt, which SIGTERM becomes, raised in the calling thread while it
    waits or writes): the points not started are cancelled; a thread cannot be stopped, so the
    points already integrating run to the end of their kernel call and their records are dropped
    (they stay not done and ``--resume`` recomputes them). Only the calling thread ever writes,
    and it writes nothing after the interrupt; the process exits when those calls return, i.e.
    within one point's time.
    """

    name = "threads"

    def __init__(self, n_jobs: int):
        self.n_jobs = n_jobs
        self.slots = n_jobs
        self._pool = None

    def __enter__(self) -> ThreadBackend:
        if self.n_jobs > 1:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(self.n_jobs, thread_name_prefix="drillsweep-point")
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=True)
            self._pool = None

    def map(self, wave: list[tuple]) -> Iterator[tuple]:
        """Run a wave of (key, args) tasks, yielding (key, record) as each finishes."""
        if self._pool is None or len(wave) == 1:
            for key, args in wave:
                yield key, run_point(*args)
            return
        from concurrent.futures import as_completed

        keys = {self._pool.submit(run_point, *args): key for key, args in wave}
        try:
            for future in as_completed(keys):
                yield keys[future], future.result()
        finally:                      # interrupted, or a point raised: start nothing more
            for future in keys:
                future.cancel()


#: How ``--shard`` splits a sweep, recorded in every shard file (``shard_split``): shard files
#: made before issue 15 have no such attribute and were split round-robin (chain c and the j-th
#: restarted point to share c mod N and j mod N); resuming one keeps its split.
SHARD_SPLIT = "balanced"


def shard_share(chains: list[list], points: list, shard: tuple[int, int] | None,
                split: str = SHARD_SPLIT) -> tuple[list[list], list]:
    """The share ``I/N`` of a spec's followed chains and restarted points, about N-th of the
    points each. A followed chain stays whole (each point starts from the one before, so one
    shard computes it); the chains go first, longest first, each to the least-loaded share, and
    then every restarted point to the least-loaded share (ties: the lowest index). So a single
    WOB's ``--ic both`` sweep splits its chain from its restarted points, 1 : 1 on two shards,
    where a chain longer than N-th of the sweep is a share of its own. The split depends on the
    spec and N alone, so every shard computes the same one; merged, the shards equal the
    unsharded run bit for bit (a point's numbers do not depend on where it runs)."""
    if shard is None:
        return chains, points
    index, count = shard
    if split == "round-robin":
        return chains[index::count], points[index::count]
    load = [0] * count

    def least_loaded() -> int:
        return min(range(count), key=lambda i: (load[i], i))

    mine_chains = []
    for c in sorted(range(len(chains)), key=lambda c: (-len(chains[c]), c)):
        to = least_loaded()
        load[to] += len(chains[c])
        if to == index:
            mine_chains.append(c)
    mine_points = []
    for point in points:
        to = least_loaded()
        load[to] += 1
        if to == index:
            mine_points.append(point)
    return [chains[c] for c in sorted(mine_chains)], mine_points


def run_sweep(spec: SweepSpec, writer, backend=None, quiet: bool = False,
              shard: tuple[int, int] | None = None, label: str = "sweep") -> SweepOutcome:
    """Compute every point of ``spec`` not yet done in ``writer`` (a :class:`store.SweepFile`).

    ``backend``: where points run (one worker in this process by default;
    :class:`ThreadBackend`, :class:`LocalBackend` or :class:`drillsweep.cluster.DaskBackend`).
    ``shard = (I, N)`` computes the I-th of N shares of about equal numbers of points
    (:func:`shard_share`: followed chains whole, restarted points filling the shares up). The
    writer is told about each finished point at once; on SIGTERM/SIGINT the loop stops and what
    was written stays (continue with --resume; see :class:`ThreadBackend` for the points running).
    """
    from .simulate import warm_up

    backend = backend or LocalBackend(1)
    names = spec.group_names()
    done = {name: writer.done(name) for name in names}
    attrs = getattr(getattr(writer, "f", None), "attrs", {})
    split = str(attrs.get("shard_split", "round-robin")) if "shard_index" in attrs else SHARD_SPLIT
    my_chains, mine = shard_share(spec.chains(), spec.independent_points(), shard, split)
    chains = [_Chain(pts) for pts in my_chains]
    restarted = [(name, k) for name, k in mine if not done[name][k]]
    for ch in chains:
        while ch.pos < len(ch.points) and done[ch.points[ch.pos][0]][ch.points[ch.pos][1]]:
            ch.pos += 1
        ch.state, ch.phi_mr0 = _chain_seed(spec, writer, ch)
    total = len(mine) + sum(len(ch.points) for ch in chains)
    already = (len(mine) - len(restarted)) + sum(ch.pos for ch in chains)
    runner = getattr(spec, "point_runner", None)     # None: run_point's own (escape: members)
    extra = () if runner is None else (runner,)     # run_point's arguments stay four without
    warm_up(spec.settings)        # compile or load the numba cache here, before workers start
    progress = Progress(total, already, quiet, label)   # (its rate and ETA: points, not compiling)
    computed = 0
    try:
        with _Interrupts(), backend:
            while True:
                wave: list[tuple] = []
                for ci, ch in enumerate(chains):
                    if ch.pos < len(ch.points):
                        name, k = ch.points[ch.pos]
                        wave.append((("chain", ci, name, k), (spec.point_params(name, k),
                                                              spec.settings, ch.state, ch.phi_mr0,
                                                              *extra)))
                # beside ready chain points, fill the free workers; without chains, stream all
                n_slots = backend.slots
                fill = (-(-max(n_slots, len(wave)) // n_slots) * n_slots if wave
                        else len(restarted))
                while restarted and len(wave) < fill:
                    name, k = restarted.pop(0)
                    wave.append((("restarted", -1, name, k),
                                 (spec.point_params(name, k), spec.settings,
                                  *spec.start_state(name, k), *extra)))
                if not wave:
                    break
                for key, rec in backend.map(wave):
                    kind, ci, name, k = key
                    writer.write_point(name, k, rec)
                    computed += 1
                    progress.update()
                    if kind == "chain":
                        ch = chains[ci]
                        ch.pos += 1
                        if rec["status"] == 0:   # a failed point hands on the last good state
                            ch.state, ch.phi_mr0 = handover(rec["final_state"], rec["phi_mr_end"])
    finally:
        progress.close()
    failed = writer.failed(names)
    complete = all(bool(np.all(writer.done(name))) for name in names)
    return SweepOutcome(writer.path, total, computed, failed, time.monotonic() - progress.start,
                        progress.line(), complete)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _chain_seed(spec, writer, ch: _Chain) -> tuple[np.ndarray, float]:
    """The state the chain's next point starts from: the handover of the last good done point,
    or the spec's start state of the chain's first point when nothing of it is done yet."""
    for j in range(ch.pos - 1, -1, -1):
        name, k = ch.points[j]
        rec = writer.read_point(name, k)
        if rec["status"] == 0:
            return handover(rec["final_state"], rec["phi_mr_end"])
    return spec.start_state(*ch.points[0])


def default_jobs() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def omega_values(rpm_range: str | None, omega_range: str | None) -> np.ndarray:
    """omega_mr [rad/s] for a frequency sweep from an RPM or rad/s range (RPM 10:200:1 default)."""
    if omega_range is not None:
        return parse_range(omega_range, "--omega")
    return parse_range(rpm_range or "10:200:1", "--rpm") * RAD_S_PER_RPM


#: What a job costs beyond its points [s]: making its file, starting the workers, loading the
#: compiled kernel in each (measured on the paper's run, benchmarks/RESULTS.md).
JOB_OVERHEAD = 1.0


def _cpu_seconds(spec, name: str, k: int, span: float) -> float:
    """The CPU time of point (name, k) simulated from its start state for ``span`` s."""
    from .simulate import simulate

    s = spec.settings       # the window keeps its share of the span: observers cost per step
    settings = s.replace(t_end=span, transient=span * s.transient / s.t_end, shoot=False)
    state, phi_mr0 = spec.start_state(name, k)
    t0 = time.thread_time()
    simulate(spec.point_params(name, k), settings=settings, initial_state=state, phi_mr0=phi_mr0)
    return time.thread_time() - t0


def estimate_seconds(job, n_jobs: int, spans: tuple[float, float] = (100.0, 300.0),
                     n_picks: int = 8) -> float:
    """Wall time of a job on ``n_jobs`` free cores.

    Calibration: ``n_picks`` of its points, evenly spread over its lines (a point's cost depends
    on where it lies: slow speeds and long strings stick more), are simulated for ``spans[0]``
    and ``spans[1]`` s with the analysis window the same share of the span as in the job (the
    observers cost per step: a window over the whole span costs about 40 % more), timed in CPU
    time (a busy machine inflates wall time many times, CPU time much less), and a point's cost
    is the long run plus the rate between the two spans times the rest of the span: the first
    seconds from rest, and the fixed cost of a call, are not extrapolated over the whole span.
    (The estimate before issue 15, a 20 s run with the window over all of it, in wall time,
    times t_end / 20, said 30.7 min for the paper's run of 4-6 min.) Followed chains cannot be
    split, so the longest one bounds the job; :data:`JOB_OVERHEAD` is added once."""
    from .simulate import warm_up

    warm_up()                   # so that loading the numba cache is not counted as work
    spec = job.spec
    if spec is None:            # simulate / attractors: one parameter set, n runs in sequence
        return job.n_points * job.t_end * 1e-4 + JOB_OVERHEAD
    t_end = job.t_end           # a point's span: settings.t_end, or an upper bound of pieces
    short, long = (min(s, t_end) for s in spans)
    chains = spec.chains()
    points = spec.independent_points() + [pt for ch in chains for pt in ch]
    picks = sorted({int(i) for i in np.linspace(0, len(points) - 1, min(len(points), n_picks))})
    costs = []
    for i in picks:
        c_short = _cpu_seconds(spec, *points[i], short)
        if long <= short:
            costs.append(c_short)
            continue
        c_long = _cpu_seconds(spec, *points[i], long)
        rate = max(c_long - c_short, 0.0) / (long - short)
        costs.append(c_long + rate * (t_end - long))
    per_point = float(np.mean(costs))
    total = len(points) * per_point
    longest = max((len(ch) for ch in chains), default=0) * per_point
    return max(total / n_jobs, longest) + JOB_OVERHEAD

"""Beyond one machine: a dask.distributed backend and SLURM job-array shards.

* :class:`DaskBackend` runs a sweep's points on a dask.distributed cluster through joblib's dask
  backend. Only the client (this process) writes the results file, so crash safety and
  ``--resume`` work exactly as locally. Before any point is sent, every worker is set to one
  numba/BLAS thread and loads the kernel: first one worker (which compiles into the numba cache if
  it is cold), then all the others (which then only read it).
* :func:`shard_from_text` resolves ``--shard I/N``, defaulting to the SLURM array variables.

``dask`` and ``distributed`` are an optional extra: ``pip install 'drillsweep[dask]'``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

from .errors import InputError

#: Environment variable holding the scheduler address, e.g. ``tcp://10.0.0.5:8786``.
SCHEDULER_ENV = "DRILLSWEEP_SCHEDULER"
#: Thread-count variables set to 1 on workers: points are single-threaded tasks.
THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _need_dask():
    try:
        import distributed  # noqa: F401
        from joblib import parallel_config  # noqa: F401
    except ImportError:
        raise InputError("the dask backend needs dask and distributed: "
                         "pip install 'drillsweep[dask]'") from None


def worker_setup() -> float:
    """Run on each worker before its first point: one thread per worker, kernel loaded."""
    for var in THREAD_VARS:
        os.environ[var] = "1"
    from .simulate import warm_up

    return warm_up()


class DaskBackend:
    """Points on a dask.distributed cluster (address, or a LocalCluster of ``n_workers``)."""

    name = "dask"

    def __init__(self, scheduler: str | None, n_workers: int):
        _need_dask()
        self.scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
        self.n_workers = n_workers
        self.client = None
        self.cluster = None
        self.slots = 1
        self._config = None

    def __enter__(self) -> DaskBackend:
        from distributed import Client, LocalCluster
        from joblib import parallel_config

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout="30s")
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the dask scheduler at {self.scheduler}: {exc}"
                                 ) from None
        else:
            self.cluster = LocalCluster(n_workers=self.n_workers, threads_per_worker=1,
                                        processes=True, dashboard_address=None)
            self.client = Client(self.cluster)
        workers = list(self.client.scheduler_info()["workers"])
        if not workers:
            self.client.wait_for_workers(1, timeout=120)
            workers = list(self.client.scheduler_info()["workers"])
        self.client.run(worker_setup, workers=workers[:1])   # may compile into the cache
        self.client.run(worker_setup)                        # the others only load it
        self.slots = max(1, sum(self.client.nthreads().values()))
        self._config = parallel_config(backend="dask", n_jobs=-1)
        self._config.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        if self._config is not None:
            self._config.__exit__(*exc)
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def map(self, wave: list[tuple]) -> Iterator[tuple]:
        from joblib import Parallel, delayed

        from .sweep import _keyed

        parallel = Parallel(n_jobs=-1, return_as="generator_unordered")
        yield from parallel(delayed(_keyed)(key, args) for key, args in wave)


def shard_from_text(text: str | None) -> tuple[int, int] | None:
    """``I/N`` (0 <= I < N), or from SLURM_ARRAY_TASK_ID/COUNT (minus TASK_MIN) when unset."""
    if text is None:
        task = os.environ.get("SLURM_ARRAY_TASK_ID")
        count = os.environ.get("SLURM_ARRAY_TASK_COUNT")
        if task is None or count is None:
            return None
        first = os.environ.get("SLURM_ARRAY_TASK_MIN", "0")
        try:
            return _check_shard(int(task) - int(first), int(count), f"SLURM task {task}/{count}")
        except ValueError:
            raise InputError(f"malformed SLURM array variables: task {task!r}, count {count!r}"
                             ) from None
    index, sep, count = text.partition("/")
    try:
        if not sep:
            raise ValueError
        return _check_shard(int(index), int(count), text)
    except ValueError:
        raise InputError(f"--shard takes I/N with 0 <= I < N, got {text!r}") from None


def _check_shard(index: int, count: int, text: str) -> tuple[int, int]:
    if count < 1 or not 0 <= index < count:
        raise InputError(f"--shard takes I/N with 0 <= I < N, got {text!r}")
    return index, count


def shard_path(out: str, shard: tuple[int, int]) -> str:
    """``fig09.h5`` -> ``fig09.shard-003-of-008.h5``."""
    root, ext = os.path.splitext(out)
    width = len(str(shard[1] - 1))
    return f"{root}.shard-{shard[0]:0{width}d}-of-{shard[1]}{ext or '.h5'}"

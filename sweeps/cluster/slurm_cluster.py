"""Run sweeps/paper.toml on a SLURM cluster through dask-jobqueue (PBS: use PBSCluster).

    pip install '.[dask]' dask-jobqueue
    python sweeps/cluster/slurm_cluster.py [SPEC.toml] [--jobs N]

Run it on a login node (or inside a small allocation): it asks SLURM for N batch jobs of dask
workers, waits for them, and runs the sweep with ``--backend dask --scheduler <address>``. Only
this client process writes the results file (results/ on the shared filesystem), so a killed client
loses nothing: rerun the same command, it resumes (``--resume`` is passed).

Adapt queue, account, cores and memory to your site. The numba cache: every worker loads the
compiled kernel before its first point; drillsweep lets one worker compile first and the others
then only read the cache. On a shared filesystem, prefer a node-local cache directory
(NUMBA_CACHE_DIR=$TMPDIR/numba below): each node then compiles once (about 6 s), and no two nodes
write the same cache files. Alternatively, compile once on the login node into a shared directory
(``NUMBA_CACHE_DIR=/shared/numba python -m drillsweep simulate --scenario normal --t-end 1
--transient 0``) and point every worker at it read-only; numba falls back to compiling in memory if
the CPU differs.
"""

import argparse
import subprocess
import sys

from dask_jobqueue import SLURMCluster
from distributed import Client

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("spec", nargs="?", default="sweeps/paper.toml")
    ap.add_argument("--jobs", type=int, default=4, help="SLURM jobs of workers")
    ap.add_argument("--cores", type=int, default=16, help="cores (= single-threaded workers) per job")
    opts = ap.parse_args()
    cluster = SLURMCluster(
        cores=opts.cores, processes=opts.cores, memory=f"{2 * opts.cores}GB",
        walltime="02:00:00", queue="compute",          # your partition
        job_script_prologue=[
            "export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1",
            "export NUMBA_CACHE_DIR=${TMPDIR:-/tmp}/numba-$USER",
            "export HDF5_USE_FILE_LOCKING=FALSE",
        ],
    )
    cluster.scale(jobs=opts.jobs)
    with Client(cluster) as client:
        client.wait_for_workers(1, timeout=3600)
        cmd = [sys.executable, "-m", "drillsweep", "run", opts.spec, "--backend", "dask",
               "--scheduler", cluster.scheduler_address, "--resume"]
        print(" ".join(cmd), flush=True)
        code = subprocess.call(cmd)
    cluster.close()
    sys.exit(code)

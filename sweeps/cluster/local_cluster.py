"""Run a drillsweep sweep on a dask.distributed LocalCluster started here.

    python sweeps/cluster/local_cluster.py [SPEC.toml]      (default: sweeps/fig10.toml)

The same command runs on any dask cluster: only the scheduler address changes. drillsweep itself
could start a LocalCluster (``--backend dask`` without ``--scheduler``); this script shows the
general shape — a cluster object, its address handed to ``--scheduler`` — that SLURMCluster and
PBSCluster (slurm_cluster.py) share. Needs ``pip install '.[dask]'``.
"""

import os
import subprocess
import sys

from distributed import LocalCluster

if __name__ == "__main__":      # process-based clusters re-import the main module in workers
    spec = sys.argv[1] if len(sys.argv) > 1 else "sweeps/fig10.toml"
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    with LocalCluster(n_workers=os.cpu_count(), threads_per_worker=1, processes=True,
                      dashboard_address=None, env=env) as cluster:
        cmd = [sys.executable, "-m", "drillsweep", "run", spec, "--backend", "dask",
               "--scheduler", cluster.scheduler_address, "--resume"]
        print(" ".join(cmd), flush=True)
        sys.exit(subprocess.call(cmd))

"""HDF5 results files: what they hold, writing, reading, merging, summaries (I/O only).

* :mod:`.variables`: the per-point variables of sweep and grid groups, catalogues and branches,
  their flag meanings, and a group's layout (:class:`Coord`, :class:`GroupLayout`);
* :mod:`.write`: trajectories and attractors files, the preallocated crash-safe sweep and grid
  file (:class:`SweepFile`, with the ``--resume`` check), catalogues (and a basins file's basin
  entropy, :func:`write_basin_entropy`), branches;
* :mod:`.read` and :mod:`.grids`: the readers and their data classes (:class:`TrajectoryData`,
  :class:`SweepData` of :class:`SweepLine`, :class:`GridData` with its :class:`GridAxis` and
  :class:`AttractorCatalogue` with the basin entropy of :func:`read_basin_entropy`),
  :func:`read_branch`, and :func:`load_sweep` (xarray) for notebooks;
* :mod:`.merge`: :func:`merge_shards`; :mod:`.summary`: :func:`summarize` (``info``).

Nothing here imports matplotlib: a notebook or script that only reads results needs h5py and
numpy (and xarray for :func:`load_sweep`). Every file opens with ``xarray.open_dataset(path,
group=..., engine="h5netcdf")``; the figures are drawn by :mod:`drillsweep.plot`.
"""

from __future__ import annotations

from .grids import (
    GRID_SWEEPS,
    AttractorCatalogue,
    GridAxis,
    GridData,
    read_basin_entropy,
    read_grid,
)
from .merge import merge_shards
from .read import (
    SECTION_QUANTITIES,
    TRAJECTORY_COLUMNS,
    SweepData,
    SweepLine,
    TrajectoryData,
    describe_state,
    file_kind,
    load_sweep,
    read_boundary,
    read_branch,
    read_runs,
    read_sweep,
    read_trajectory,
    results_file,
    stretches,
)
from .summary import summarize
from .variables import (
    BOUNDARY_VARIABLES,
    BRANCH_VARIABLES,
    CATALOGUE_VARIABLES,
    CLASS_VARIABLES,
    DECIDE_VARIABLES,
    ENTROPY_PREFIX,
    MAP_VARIABLES,
    NONDETERMINISTIC,
    REGIME_MEANINGS,
    SECTION_COLUMNS,
    SECTION_KEEP,
    SHOOT_VARIABLES,
    STATE_NAMES,
    STATUS_MEANINGS,
    SWEEP_VARIABLES,
    Coord,
    GroupLayout,
    class_meanings,
    decision_meanings,
    shoot_meanings,
    variables_of,
)
from .write import (
    COMPRESSION,
    SweepFile,
    attach,
    check_writable,
    create_catalogue,
    make_scale,
    refuse_existing,
    set_attrs,
    trajectory_attrs,
    write_attractors,
    write_basin_entropy,
    write_boundary,
    write_branch,
    write_catalogue,
    write_trajectory,
)

__all__ = ["BOUNDARY_VARIABLES", "BRANCH_VARIABLES", "CATALOGUE_VARIABLES", "CLASS_VARIABLES",
           "COMPRESSION", "DECIDE_VARIABLES", "ENTROPY_PREFIX", "GRID_SWEEPS", "MAP_VARIABLES",
           "NONDETERMINISTIC", "REGIME_MEANINGS", "SECTION_COLUMNS", "SECTION_KEEP",
           "SECTION_QUANTITIES", "SHOOT_VARIABLES", "STATE_NAMES", "STATUS_MEANINGS",
           "SWEEP_VARIABLES", "TRAJECTORY_COLUMNS", "AttractorCatalogue", "Coord", "GridAxis",
           "GridData", "GroupLayout", "SweepData", "SweepFile", "SweepLine", "TrajectoryData",
           "attach", "check_writable", "class_meanings", "create_catalogue", "decision_meanings",
           "describe_state", "file_kind", "load_sweep", "make_scale", "merge_shards",
           "read_basin_entropy", "read_boundary", "read_branch", "read_grid", "read_runs",
           "read_sweep", "read_trajectory", "refuse_existing", "results_file", "set_attrs",
           "shoot_meanings", "stretches", "summarize", "trajectory_attrs", "variables_of",
           "write_attractors", "write_basin_entropy", "write_boundary", "write_branch",
           "write_catalogue", "write_trajectory"]

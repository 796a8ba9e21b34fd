"""Figures of the paper (Figs 2-15) from drillsweep HDF5 files.

Three layers, so that a notebook can take any of them:

* readers (h5py, SI, no matplotlib), in :mod:`drillsweep.store` (and re-exported here):
  :func:`read_trajectory`, :func:`read_sweep`, :func:`read_runs`, :func:`read_grid` (map, basins
  and fractions files), :func:`read_branch`;
* Axes-level functions that draw on an ``Axes`` they are given and return what they drew:
  :func:`plot_phase_portrait`, :func:`plot_time_history`, :func:`plot_sweep_line`,
  :func:`plot_regime_markers`, :func:`plot_orbit`, :func:`plot_class_strip`, and for grids
  :func:`plot_map`, :func:`plot_severity_contours`, :func:`plot_basins`, :func:`plot_fractions`;
* one ``figure_*`` function per figure kind, which makes a :class:`matplotlib.figure.Figure`
  (or fills one passed as ``fig=``), lays out the panels and adds a footer naming the file, the
  material set, the span and the discarded transient:

  ======================  ====================  ======================================
  function                paper                 source file
  ======================  ====================  ======================================
  figure_scenario         Figs 2-8              trajectory (``simulate --save``)
  figure_length           Figs 9, 12, 13, 14    sweep, ``sweep="length"``
  figure_enlargement      Fig 10                sweep, ``sweep="length"``, an l_dp range
  figure_attractors       Fig 11                attractors file, or several trajectories
  figure_frequency        Fig 15                sweep, ``sweep="frequency"``
  figure_orbit            (orbit diagram)       sweep made with ``--classify``
  figure_map              (regime map)          grid, ``sweep="map"``
  figure_basins           (basins)              grid, ``sweep="basins"``, catalogued
  figure_fractions        (fractions)           grid, ``sweep="fractions"``, catalogued
  figure_branch           (branches)            branch file(s) (``continue``), + a sweep
  figure_escape           (survival curve)      escape file (``escape``), analysed
  figure_edge             (edge tracking)       edge file (``edge``)
  ======================  ====================  ======================================

Conventions (the paper's look): stick-slip is an open green circle and bit-bounce a small blue
dot *on* the horizontal axis at the swept value; a failed point (status > 0) is a small red x
there. In frequency sweeps the increasing-speed line is black solid with its markers on the
bottom axis, the decreasing-speed line red dashed with its markers on the top axis (the text of
Section 4.2; the caption of Fig 15 swaps the two). Only points with ``done == 1`` and
``status == 0`` are drawn. The plotted amplitude is the highest local maximum in the analysis
window (``x_peak_max``, ``phidot_peak_max``), or the highest value (``x_max``, ``phidot_max``)
where the window held no interior maximum (a motion that has settled).

Classified sweeps (made with ``--classify``) add the attractor class of each point: the length,
enlargement and frequency figures get a thin strip above each panel, one cell per point coloured
by class (:data:`CLASS_COLORS`, colour-blind safe, in drillsweep.classify.CLASSES order; two
strips, increasing speed below decreasing, in frequency panels), and ``figure_orbit`` draws the
stored lobe-passage section points of every value (ChaosTools' orbit diagram) in those colours.

Grid files (``map``, ``basins``, ``fractions`` commands) are drawn cell by cell with
``pcolormesh`` on cell edges midway between the grid values: x is the second axis, y the first,
in the unit typed where the file keeps it (``wob_lbf`` [lbf], ``rpm``). A map's regimes take four
colours (:data:`REGIMES`; stick-slip and bit-bounce those of the sweep markers) under labelled
severity contours; basins and fractions give each catalogued attractor one colour
(:func:`attractor_colors`, the same number the same colour in both). Failed cells are hatched
grey, cells not computed light grey (grey is never an attractor's colour).

Units on the axes: x in mm, x_dot in mm/s, l_dp in m, angles in rad, phi_dot and omega_mr in
rad/s (an RPM axis on top is optional). Files are SI; the conversions happen only here.

The modules, by figure family: :mod:`.paper` (Figs 2-15 and their Axes-level functions),
:mod:`.motion` (orbit diagrams, class strips, branches), :mod:`.grids` (maps, basins,
fractions), and :mod:`.style`, the colours, markers, footers and legends they share.

matplotlib is imported inside the functions, and no pyplot state is used: a figure made here is
a plain ``Figure`` (displayed by Jupyter as the value of a cell, saved with ``fig.savefig``).
Pass ``fig=plt.figure(...)`` to draw into a pyplot-managed figure instead.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

from ..errors import InputError
from ..store.grids import (
    GRID_LABEL,
    GRID_SWEEPS,
    NOT_CATALOGUED,
    SHOWN_LABEL,
    AttractorCatalogue,
    GridAxis,
    GridData,
    read_grid,
)
from ..store.read import (
    COORD_LABEL,
    MM_PER_M,
    N_PER_LBF,
    QUANTITY,
    TRAJECTORY_COLUMNS,
    SweepData,
    SweepLine,
    TrajectoryData,
    describe_state,
    file_kind,
    read_branch,
    read_runs,
    read_sweep,
    read_trajectory,
)
from .grids import (
    MAP_QUANTITIES,
    NO_RESULT_STYLE,
    REGIMES,
    SEVERITY_LEVELS,
    figure_basins,
    figure_fractions,
    figure_map,
    plot_basins,
    plot_fractions,
    plot_map,
    plot_severity_contours,
)
from .motion import (
    BRANCH_AXES,
    DIRECTION_ARROW,
    ORBIT_MARKERS,
    ORBIT_OFFSET,
    ORBIT_QUANTITY,
    SPECIAL_MARKERS,
    STRIP_FOOTER,
    add_class_strips,
    figure_branch,
    figure_orbit,
    plot_branch,
    plot_class_strip,
    plot_orbit,
)
from .paper import (
    SCENARIO_LAYOUT,
    TIME_VARIABLES,
    figure_attractors,
    figure_enlargement,
    figure_frequency,
    figure_length,
    figure_scenario,
    plot_phase_portrait,
    plot_regime_markers,
    plot_sweep_line,
    plot_time_history,
)
from .style import (
    ALL_PEAKS_LABEL,
    BOUNCE_COLOR,
    CLASS_COLORS,
    DOWN_STYLE,
    FAILED_COLOR,
    LETTERS,
    OTHER_CLASS_COLOR,
    PEAK_LABEL,
    RPM_PER_RAD_S,
    STICK_COLOR,
    STRIP_GAP,
    STRIP_HEIGHT,
    STRIP_SPACE,
    SURFACE_STYLE,
    UP_STYLE,
    attractor_colors,
    class_color,
    grid_footer,
    sweep_footer,
    trajectory_footer,
)


#: Figure kinds known to :func:`make_figure` and the ``plot`` subcommand.
FIGURES = ("scenario", "length", "enlargement", "frequency", "attractors", "orbit", "map",
           "basins", "fractions", "branch", "escape", "edge")


def natural_figure(kind: str, sweep: str = "") -> str:
    """The figure kind a file of this ``kind`` (and ``sweep``) is drawn as by default."""
    if kind == "trajectory":
        return "scenario"
    if kind == "attractors":
        return "attractors"
    if kind == "branch":
        return "branch"
    if kind == "sweep":
        if sweep in ("length", "frequency", "escape", "edge") or sweep in GRID_SWEEPS:
            return sweep
        raise InputError(f"sweep file with unknown sweep={sweep!r} (expected length, frequency, "
                         f"{', '.join(GRID_SWEEPS)})")
    raise InputError(f"no figure for a file of kind {kind!r}")


def make_figure(paths: Sequence[str | os.PathLike], figure: str | None = None, *,
                groups: Sequence[str] | None = None, xlim: tuple[float, float] | None = None,
                all_peaks: bool = False, overlay: bool = False, rpm_axis: bool = False,
                quantity: str | None = None, fig=None):
    """Dispatch used by the CLI: check the files fit the figure kind and draw it.

    ``figure=None`` picks the natural figure of the file(s) (:func:`natural_figure`); two or more
    trajectory files default to ``attractors``.
    """
    paths = list(paths)
    if not paths:
        raise InputError("no input file")
    kinds = [file_kind(p) for p in paths]
    curves = [p for p, (k, _) in zip(paths, kinds) if k == "boundary"]
    if curves:        # boundary curves are drawn over the map they bound
        rest = [(p, k) for p, k in zip(paths, kinds) if k[0] != "boundary"]
        if len(rest) != 1 or rest[0][1] != ("sweep", "map") or figure not in (None, "map"):
            raise InputError("boundary files are drawn over one map file (plot MAP.h5 "
                             "CURVE.h5 ...)")
        if xlim is not None or groups or all_peaks or overlay or rpm_axis:
            raise InputError("the map figure with boundaries takes only --quantity")
        return figure_map(rest[0][0], quantity=quantity or "regime", boundaries=curves, fig=fig)
    if figure is None:
        if len(paths) > 1 and any(k == "branch" for k, _ in kinds):
            figure = "branch"
        elif len(paths) > 1:
            if all(k == "trajectory" for k, _ in kinds):
                figure = "attractors"
            else:
                raise InputError("several input files are only drawn together as attractors "
                                 "(trajectory files)")
        else:
            figure = natural_figure(*kinds[0])
    if figure not in FIGURES:
        raise InputError(f"unknown figure {figure!r} (known: {', '.join(FIGURES)})")
    if figure == "branch":
        if overlay or all_peaks or rpm_axis or quantity is not None:
            raise InputError("--overlay, --all-peaks, --rpm-axis and --quantity do not apply to "
                             "the branch figure (give a sweep file beside the branch file to "
                             "overlay it)")
        return figure_branch(paths, groups, xlim=xlim, fig=fig)
    if figure in ("escape", "edge"):    # one file of that command, no option
        if xlim is not None or groups or all_peaks or overlay or rpm_axis or quantity is not None:
            raise InputError(f"the {figure} figure takes one {figure} file and no other option")
        if len(paths) > 1 or kinds[0] != ("sweep", figure):
            raise InputError(f"the {figure} figure needs one {figure} file (drillsweep "
                             f"{figure}); {paths[0]} is a {kinds[0][1] or kinds[0][0]} file")
        if figure == "escape":
            from .escape import figure_escape as draw
        else:
            from .edge import figure_edge as draw
        return draw(paths[0], fig=fig)
    grid = figure in GRID_SWEEPS
    applies = {"xlim": figure != "attractors" and not grid,
               "all_peaks": figure in ("length", "enlargement", "frequency"),
               "overlay": figure == "attractors", "rpm_axis": figure in ("frequency", "orbit"),
               "group": not grid, "quantity": figure == "map"}
    given = {"xlim": xlim is not None, "all_peaks": all_peaks, "overlay": overlay,
             "rpm_axis": rpm_axis, "group": bool(groups), "quantity": quantity is not None}
    for option, used in given.items():
        if used and not applies[option]:
            raise InputError(f"--{option.replace('_', '-')} does not apply to the {figure} figure")
    if figure == "attractors":
        if len(paths) == 1 and kinds[0][0] != "attractors":
            raise InputError(f"the attractors figure needs an attractors file or two or more "
                             f"trajectory files; {paths[0]} is a {kinds[0][0]} file")
        return figure_attractors(paths, groups, overlay=overlay, fig=fig)
    if len(paths) > 1:
        raise InputError(f"the {figure} figure takes one file, got {len(paths)}")
    path, (kind, sweep) = paths[0], kinds[0]
    if figure == "scenario":
        if kind == "trajectory":
            if groups:
                raise InputError(f"--group does not apply to the trajectory file {path}")
            return figure_scenario(path, tlim=xlim, fig=fig)
        if kind == "attractors":
            if not groups or len(groups) != 1:
                raise InputError(f"{path} holds several runs; pick one with --group")
            return figure_scenario(path, groups[0], tlim=xlim, fig=fig)
        raise InputError(f"the scenario figure needs a trajectory file; {path} is a {kind} file")
    if grid:
        if kind != "sweep" or sweep != figure:
            what = f"{sweep} sweep" if kind == "sweep" else f"{kind} file"
            raise InputError(f"the {figure} figure needs a {figure} file (drillsweep {figure}); "
                             f"{path} is a {what}")
        if figure == "map":
            return figure_map(path, quantity=quantity or "regime", fig=fig)
        return (figure_basins if figure == "basins" else figure_fractions)(path, fig=fig)
    if kind != "sweep":
        raise InputError(f"the {figure} figure needs a sweep file; {path} is a {kind} file")
    if sweep in GRID_SWEEPS:
        raise InputError(f"the {figure} figure needs a length or frequency sweep; {path} is a "
                         f"{sweep} grid (draw it with --figure {sweep})")
    if figure in ("length", "enlargement") and sweep != "length":
        raise InputError(f"the {figure} figure needs a length sweep; {path} is a {sweep} sweep")
    if figure == "frequency" and sweep != "frequency":
        raise InputError(f"the frequency figure needs a frequency sweep; {path} is a {sweep} sweep")
    if figure == "orbit":
        if rpm_axis and sweep != "frequency":
            raise InputError(f"--rpm-axis applies to frequency sweeps; {path} is a {sweep} sweep")
        return figure_orbit(path, groups, xlim=xlim, rpm_axis=rpm_axis, fig=fig)
    if figure == "length":
        return figure_length(path, groups, all_peaks=all_peaks, xlim=xlim, fig=fig)
    if figure == "enlargement":
        if xlim is None:
            raise InputError("the enlargement figure needs an l_dp range: --xlim A:B (in m)")
        return figure_enlargement(path, xlim, groups, all_peaks=all_peaks, fig=fig)
    return figure_frequency(path, groups, all_peaks=all_peaks, xlim=xlim, rpm_axis=rpm_axis,
                            fig=fig)

#: Everything drillsweep.plot offers, readers included (re-exported from drillsweep.store).
__all__ = ["ALL_PEAKS_LABEL", "AttractorCatalogue", "BOUNCE_COLOR", "BRANCH_AXES", "CLASS_COLORS",
           "COORD_LABEL", "DIRECTION_ARROW", "DOWN_STYLE", "FAILED_COLOR", "FIGURES",
           "GRID_LABEL", "GRID_SWEEPS", "GridAxis", "GridData", "LETTERS", "MAP_QUANTITIES",
           "MM_PER_M", "NOT_CATALOGUED", "NO_RESULT_STYLE", "N_PER_LBF", "ORBIT_MARKERS",
           "ORBIT_OFFSET", "ORBIT_QUANTITY", "OTHER_CLASS_COLOR", "PEAK_LABEL", "QUANTITY",
           "REGIMES", "RPM_PER_RAD_S", "SCENARIO_LAYOUT", "SEVERITY_LEVELS", "SHOWN_LABEL",
           "SPECIAL_MARKERS", "STICK_COLOR", "STRIP_FOOTER", "STRIP_GAP", "STRIP_HEIGHT",
           "STRIP_SPACE", "SURFACE_STYLE", "SweepData", "SweepLine", "TIME_VARIABLES",
           "TRAJECTORY_COLUMNS", "TrajectoryData", "UP_STYLE", "add_class_strips",
           "attractor_colors", "class_color", "describe_state", "figure_attractors",
           "figure_basins", "figure_branch", "figure_enlargement", "figure_fractions",
           "figure_frequency", "figure_length", "figure_map", "figure_orbit", "figure_scenario",
           "file_kind", "grid_footer", "make_figure", "natural_figure", "plot_basins",
           "plot_branch", "plot_class_strip", "plot_fractions", "plot_map", "plot_orbit",
           "plot_phase_portrait", "plot_regime_markers", "plot_severity_contours",
           "plot_sweep_line", "plot_time_history", "read_branch", "read_grid", "read_runs",
           "read_sweep", "read_trajectory", "sweep_footer", "trajectory_footer"]

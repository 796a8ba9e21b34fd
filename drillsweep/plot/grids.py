"""Grid figures: the regime map of a ``map`` file, the basins of attraction of a ``basins`` file and
the attractor fractions of a ``fractions`` file, drawn cell by cell on edges midway between the
grid values (x: the second axis, y: the first), in the unit typed where the file keeps it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..store.grids import GridData, read_grid
from ..store.read import N_PER_LBF, _short
from .style import (
    BOUNCE_COLOR,
    STICK_COLOR,
    _add_footer,
    _cell_edges,
    _new_figure,
    _side_legend,
    attractor_colors,
    class_color,
    grid_footer,
)


#: Regime codes of a map (store.REGIME_MEANINGS without not_computed): name and colour. Stick-slip
#: and bit-bounce take the colours of their markers in the sweep figures.
REGIMES = (("normal", "#F3EDC8"), ("stick-slip", STICK_COLOR), ("bit-bounce", BOUNCE_COLOR),
           ("stick-slip + bit-bounce", "tab:purple"))
#: Cells without a result: failed (status > 0), not computed (done 0), not catalogued (label -2).
NO_RESULT_STYLE = {
    "failed": {"facecolor": "0.62", "edgecolor": "0.25", "hatch": "xxx", "label": "failed"},
    "not_done": {"facecolor": "0.86", "edgecolor": "0.86", "hatch": "", "label": "not computed"},
    "not_catalogued": {"facecolor": "0.75", "edgecolor": "0.4", "hatch": "...",
                       "label": "not catalogued (catalogue full)"},
}
#: Severity levels contoured on maps (those inside the data's range are drawn).
SEVERITY_LEVELS = (0.5, 1.0, 1.5, 2.0)
#: Quantities a map can be coloured by.
MAP_QUANTITIES = ("regime", "severity", "attractor_class")


def _grid(source, sweep: str) -> GridData:
    grid = source if isinstance(source, GridData) else read_grid(source)
    if grid.sweep != sweep:
        raise InputError(f"{_short(grid.path)} is a {grid.sweep} grid; the {sweep} figure needs "
                         f"a {sweep} file (drillsweep {sweep})")
    return grid


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around the values of an axis (midway between neighbours)."""
    v = np.asarray(values, dtype=float)
    left, right = _cell_edges(v)
    return np.append(left, right[-1])


def _grid_mesh(ax, grid: GridData, values: np.ndarray, show: np.ndarray, *, gid: str,
               extra_bad: Mapping[str, np.ndarray] | None = None, **mesh_kw) -> dict:
    """pcolormesh of ``values`` on the cell edges (x: second axis, y: first), cells outside
    ``show`` left out; failed and not-computed cells (and ``extra_bad``: name -> mask) drawn
    over them in the :data:`NO_RESULT_STYLE`. Sets the axis labels."""
    from matplotlib.collections import PolyCollection

    xe, ye = _edges(grid.axes[1].plot_values), _edges(grid.axes[0].plot_values)
    out: dict = {}
    out["mesh"] = ax.pcolormesh(xe, ye, np.ma.masked_where(~show, values), gid=gid, **mesh_kw)
    bad = {"failed": grid.failed, "not_done": grid.not_done} | dict(extra_bad or {})
    for name, mask in bad.items():
        i, j = np.nonzero(mask)
        if i.size == 0:
            continue
        verts = [[(xe[b], ye[a]), (xe[b + 1], ye[a]), (xe[b + 1], ye[a + 1]), (xe[b], ye[a + 1])]
                 for a, b in zip(i, j)]
        style = dict(NO_RESULT_STYLE[name])
        out[name] = PolyCollection(verts, gid=name, linewidths=0.0, **style)
        ax.add_collection(out[name], autolim=False)
    ax.set_xlim(xe.min(), xe.max())
    ax.set_ylim(ye.min(), ye.max())
    ax.set_xlabel(grid.axes[1].label)
    ax.set_ylabel(grid.axes[0].label)
    return out


def _no_result_handles(drawn: Mapping[str, object]) -> list:
    from matplotlib.patches import Patch

    return [Patch(**NO_RESULT_STYLE[k]) for k in NO_RESULT_STYLE if k in drawn]


def plot_map(ax, grid: GridData, quantity: str = "regime", *, contours: bool = True) -> dict:
    """A map's cells coloured by ``quantity``, with labelled severity contours.

    ``"regime"``: the four :data:`REGIMES` colours (normal, stick-slip, bit-bounce, both);
    ``"severity"``: (phidot_max - phidot_min) / (2 omega_mr) on viridis; ``"attractor_class"``:
    the :data:`CLASS_COLORS`. Failed cells are hatched grey, cells not computed light grey.
    ``contours``: severity contours at the :data:`SEVERITY_LEVELS` inside the data's range.

    Returns:
        ``{"mesh": QuadMesh, "severity": ContourSet or None, "handles": legend keys,
        "failed"/"not_done": PolyCollection where present}``.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity {quantity!r} (known: {', '.join(MAP_QUANTITIES)})")
    ok = grid.ok
    if quantity == "regime":
        values = np.asarray(grid.var("regime"), dtype=int)
        show = ok & (values >= 0) & (values < len(REGIMES))
        cmap = ListedColormap([c for _, c in REGIMES])
        norm = BoundaryNorm(np.arange(len(REGIMES) + 1) - 0.5, len(REGIMES))
        out = _grid_mesh(ax, grid, values, show, gid="regime", cmap=cmap, norm=norm)
        handles = [Patch(facecolor=c, edgecolor="0.5", linewidth=0.5, label=n)
                   for n, c in REGIMES]
    elif quantity == "attractor_class":
        values = np.asarray(grid.var("attractor_class"), dtype=int)
        names = list(grid.class_names)
        show = ok & (values >= 0) & (values < len(names))
        cmap = ListedColormap([class_color(n) for n in names])
        norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
        out = _grid_mesh(ax, grid, values, show, gid="attractor_class", cmap=cmap, norm=norm)
        present = [names[c] for c in sorted(set(values[show].tolist()))]
        handles = [Patch(facecolor=class_color(n), edgecolor="none", label=n) for n in present]
    else:
        values = np.asarray(grid.var("severity"), dtype=float)
        show = ok & np.isfinite(values)
        out = _grid_mesh(ax, grid, values, show, gid="severity_mesh", cmap="viridis",
                         vmin=0.0, vmax=max(float(np.nanmax(np.where(show, values, 0.0))), 1.0))
        handles = []
    out["severity"] = plot_severity_contours(ax, grid) if contours else None
    if out["severity"] is not None:
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="black", linewidth=0.8,
                              label="severity contours (levels on the lines)"))
    out["handles"] = handles + _no_result_handles(out)
    return out


def plot_severity_contours(ax, grid: GridData, levels: Sequence[float] = SEVERITY_LEVELS):
    """Labelled contours of a map's severity at the ``levels`` inside its range (over the good
    points); None where there is none to draw (fewer than 2 x 2 points, or no level inside)."""
    sev = np.where(grid.ok, np.asarray(grid.var("severity"), dtype=float), np.nan)
    if min(grid.shape) < 2 or not np.isfinite(sev).any():
        return None
    lo, hi = float(np.nanmin(sev)), float(np.nanmax(sev))
    inside = [lv for lv in levels if lo < lv < hi]
    if not inside:
        return None
    cs = ax.contour(grid.axes[1].plot_values, grid.axes[0].plot_values,
                    np.ma.masked_invalid(sev), levels=inside, colors="black", linewidths=0.8)
    cs.set_gid("severity")
    ax.clabel(cs, fmt="%g", fontsize="x-small", inline=True)
    return cs


def plot_basins(ax, grid: GridData, *, zero_marker: bool = True) -> dict:
    """The basin map: each start's cell in the colour of the attractor it reached
    (:func:`attractor_colors`), failed starts hatched grey, uncatalogued ones dotted; a star at
    the zero initial state when it lies inside the grid.

    Returns:
        ``{"mesh": QuadMesh, "handles": legend keys, "zero_start": Line2D or None, ...}``.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    cat = grid.require_catalogue()
    labels = np.asarray(grid.var("attractor"), dtype=int)
    n = cat.n
    colors = attractor_colors(max(n, 1))
    show = grid.ok & (labels >= 0) & (labels < n)
    out = _grid_mesh(ax, grid, labels, show, gid="attractor", cmap=ListedColormap(colors),
                     norm=BoundaryNorm(np.arange(len(colors) + 1) - 0.5, len(colors)),
                     extra_bad={"not_catalogued": grid.ok & (labels == -2)})
    share = np.ravel(cat.fraction)
    out["handles"] = [Patch(facecolor=colors[e], edgecolor="none",
                            label=cat.label(e, float(share[e]) if e < share.size else None)
                            + _transient_note(grid, e))
                      for e in range(n)] + _no_result_handles(out)
    out["zero_start"] = None
    if zero_marker and _zero_start_inside(grid):
        (out["zero_start"],) = ax.plot([0.0], [0.0], linestyle="none", marker="*",
                                       markersize=11, markerfacecolor="white",
                                       markeredgecolor="black", markeredgewidth=0.9,
                                       gid="zero_start", label="zero initial state", zorder=6)
        out["handles"].append(out["zero_start"])
    return out


def _transient_note(grid: GridData, e: int) -> str:
    """', first settling; a chaotic transient (4.3e3 s)' for a mapped grid's entry whose escape
    ensemble left it (at every value it was measured at), '' otherwise."""
    tr = grid.transients
    if tr is None:
        return ""
    rows = [r for r, v in enumerate(tr["entry"]) if int(v) == e]
    if not rows:
        return ""
    if all(tr["transient"][r] for r in rows):
        life = ", ".join(f"{tr['lifetime'][r]:.2g} s" for r in rows[:3])
        return f"; chaotic transient ({life}{', ...' if len(rows) > 3 else ''})"
    return "; no escape" if not any(tr["transient"][r] for r in rows) else "; transient at some values"


def _zero_start_inside(grid: GridData) -> bool:
    """Whether the zero state is a point of the basins plane: the components that are not axes
    start at 0, and 0 lies within both axes' cells."""
    from ..grid import STATE_COMPONENTS

    state = [float(v) for v in np.ravel(grid.attrs.get("initial_state", [0.0] * 4))]
    dims = [ax.dimension for ax in grid.axes]
    if len(state) != 4 or any(state[c] != 0.0 for c, comp in enumerate(STATE_COMPONENTS)
                              if comp not in dims):
        return False
    for ax in grid.axes:
        e = _edges(ax.plot_values)
        if not e.min() <= 0.0 <= e.max():
            return False
    return True


def plot_fractions(ax, grid: GridData) -> dict:
    """Stacked bands of each attractor's fraction of the random starts against the parameter,
    one colour per attractor (:func:`attractor_colors`), y from 0 to 1. Parameter values with
    no good start get a grey band.

    Returns:
        ``{"bands": [PolyCollection per attractor], "x": parameter values drawn,
        "fraction": (n_values, n_attractors), "handles": legend keys, "no_result": [...]}``.
    """
    from matplotlib.patches import Patch

    cat = grid.require_catalogue()
    axis = grid.axes[0]
    x = axis.plot_values
    frac = np.nan_to_num(np.asarray(cat.fraction, dtype=float).reshape(x.size, -1), nan=0.0)
    order = np.argsort(x, kind="stable")
    n = cat.n
    colors = attractor_colors(max(n, 1))
    out: dict = {"x": x[order], "fraction": frac[order], "no_result": []}
    if n:
        out["bands"] = ax.stackplot(x[order], frac[order].T, colors=colors[:n],
                                    labels=[cat.label(e) for e in range(n)], linewidth=0.0)
        for e, band in enumerate(out["bands"]):
            band.set_gid(f"fraction_A{e}")
    else:
        out["bands"] = []
    out["asymptotic"] = []
    if grid.transients is not None and n:     # where the starts end once transients are left
        asym = np.asarray(grid.transients["fraction_asymptotic"], dtype=float).reshape(x.size, -1)
        tops = np.cumsum(asym[order][:, :n], axis=1)
        for e in range(n - 1):
            (line,) = ax.plot(x[order], tops[:, e], color="black", linestyle="--",
                              linewidth=1.0, gid=f"asymptotic_A{e}")
            out["asymptotic"].append(line)
    good = grid.ok.any(axis=1)
    edges = _edges(x)
    for i in np.flatnonzero(~good):
        lo, hi = sorted((edges[i], edges[i + 1]))
        out["no_result"].append(ax.axvspan(lo, hi, gid="no_result", **{
            k: v for k, v in NO_RESULT_STYLE["failed"].items() if k != "label"}))
    ax.set_ylim(0.0, 1.0)
    if x.size > 1:
        ax.set_xlim(float(x.min()), float(x.max()))
    ax.set_xlabel(axis.label)
    ax.set_ylabel("fraction of the random starts")
    out["handles"] = [Patch(facecolor=colors[e], edgecolor="none",
                            label=cat.label(e) + _transient_note(grid, e)) for e in range(n)]
    if out["asymptotic"]:
        from matplotlib.lines import Line2D

        out["handles"].append(Line2D([], [], color="black", linestyle="--", linewidth=1.0,
                                     label="asymptotic (transients left)"))
    if out["no_result"]:
        out["handles"].append(Patch(facecolor=NO_RESULT_STYLE["failed"]["facecolor"],
                                    edgecolor=NO_RESULT_STYLE["failed"]["edgecolor"],
                                    hatch=NO_RESULT_STYLE["failed"]["hatch"],
                                    label="no good start"))
    return out


def _grid_title(grid: GridData, what: str) -> str:
    """'<what>, scenario frequency-sweep, l_dp = 4000 m' (the fixed parameters that are not axes)."""
    p = grid.params
    dims = {ax.dimension for ax in grid.axes}
    parts = [f"scenario {grid.attrs.get('scenario') or '?'}"]
    if "F_b" in p and "F_b" not in dims:
        parts.append(f"WOB {p['F_b'] / N_PER_LBF:,.0f} lbf")
    if "omega_mr" in p and "omega_mr" not in dims:
        parts.append(f"$\\omega_{{mr}}$ = {p['omega_mr']:.4g} rad/s")
    if "l_dp" in p and "l_dp" not in dims:
        parts.append(f"$l_{{dp}}$ = {p['l_dp']:g} m")
    return f"{what}, " + ", ".join(parts)


def plot_boundaries(ax, grid: GridData, paths: Sequence) -> list:
    """Boundary curves (``drillsweep boundary`` files) over a map, in the map's plotted units,
    each drawn in its kind's line style; a curve in parameters the map does not have is refused.
    Returns the legend keys (one per kind)."""
    from ..store import read_boundary

    dims = [a.dimension for a in grid.axes]
    factor = [float(a.plot_values[0] / a.values[0]) for a in grid.axes]
    styles = {"G": "-", "NS": "--", "SO": ":", "F": "-.", "PD": (0, (5, 1, 1, 1))}
    lines, labelled = [], set()
    for path in paths:
        c = read_boundary(path)
        names = (c["attrs"]["param_1"], c["attrs"]["param_2"])
        if set(names) != set(dims):
            raise InputError(f"{_short(str(path))} is a curve in {names[0]}, {names[1]}; the map "
                             f"is in {dims[0]}, {dims[1]}")
        values = {names[0]: c["parameter_1"], names[1]: c["parameter_2"]}
        kind = c["attrs"]["special"]
        (line,) = ax.plot(values[dims[1]] * factor[1], values[dims[0]] * factor[0], color="k",
                          linestyle=styles.get(kind, "-"), linewidth=1.6,
                          label=f"{kind}: {c['attrs'].get('special_name', kind)}",
                          gid=f"boundary_{kind}")
        if kind not in labelled:          # one legend key per kind
            lines.append(line)
            labelled.add(kind)
    return lines


def figure_map(source, *, quantity: str = "regime", boundaries: Sequence = (), fig=None):
    """The regime map of a ``map`` file: WOB (y) against rotary speed (x), or any two parameters
    (y: the first axis, x: the second), in the unit typed (lbf, RPM) where the file has it.

    Cells are coloured by ``quantity``: ``"regime"`` (normal / stick-slip / bit-bounce / both,
    :data:`REGIMES`), ``"severity"`` (with a colour bar) or ``"attractor_class"``; failed points
    are hatched grey, points not computed light grey; labelled contours of the stick-slip
    severity (phidot_max - phidot_min) / (2 omega_mr) at 0.5, 1, 1.5, 2 where present; the
    ``boundaries`` (boundary files) drawn over it (:func:`plot_boundaries`).

    Args:
        source: a map file path or :class:`GridData` (:func:`read_grid`).
    """
    grid = _grid(source, "map")
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity {quantity!r} (known: {', '.join(MAP_QUANTITIES)})")
    fig = _new_figure(fig, (9.0, 6.0))
    ax = fig.add_subplot()
    drawn = plot_map(ax, grid, quantity)
    drawn["handles"] = drawn["handles"] + plot_boundaries(ax, grid, boundaries)
    what = {"regime": "Regime map", "severity": "Stick-slip severity map",
            "attractor_class": "Attractor classes"}[quantity]
    fig.suptitle(_grid_title(grid, what), fontsize="large")
    if quantity == "severity":
        cb = fig.colorbar(drawn["mesh"], ax=ax)
        cb.set_label(r"stick-slip severity $(\dot\phi_{max}-\dot\phi_{min})/(2\omega_{mr})$")
        if drawn["handles"]:
            ax.legend(handles=drawn["handles"], loc="best", fontsize="small",
                      framealpha=0.85).set_gid("grid_legend")
    else:
        _side_legend(ax, drawn["handles"], "regime" if quantity == "regime" else "class")
    _add_footer(fig, grid_footer(grid))
    return fig


def figure_basins(source, *, fig=None):
    """The basins of attraction of a ``basins`` file: each start of the grid of two initial-state
    components coloured by the attractor it reached (one colour per catalogue entry, the key
    'A0: chaotic, stick-slip + bit-bounce, 41 %' giving each entry's class, flags and basin
    fraction); failed starts hatched grey; a star at the zero initial state if inside the grid.

    Args:
        source: a basins file path or :class:`GridData` (:func:`read_grid`), catalogued.
    """
    grid = _grid(source, "basins")
    return _catalogue_figure(grid, fig, (10.0, 6.0), plot_basins, "Basins of attraction",
                             "attractor: class, flags, basin fraction", _other_components(grid))


def _other_components(grid: GridData) -> str:
    """'phi(0) = 0 rad, phi_dot(0) = 0 rad/s at every start': the components that are not axes."""
    from ..grid import STATE_COMPONENTS, STATE_UNITS

    state = [float(v) for v in np.ravel(grid.attrs.get("initial_state", []))]
    dims = {ax.dimension for ax in grid.axes}
    if len(state) != 4:
        return ""
    parts = [f"{c}(0) = {v:g} {STATE_UNITS[c]}" for c, v in zip(STATE_COMPONENTS, state)
             if c not in dims]
    return ", ".join(parts) + " at every start"


def figure_fractions(source, *, fig=None):
    """The attractor fractions of a ``fractions`` file: stacked bands of each catalogued
    attractor's share of the random starts against the parameter, in the colours of
    :func:`attractor_colors` (as in the basins figure), y from 0 to 1.

    Args:
        source: a fractions file path or :class:`GridData` (:func:`read_grid`), catalogued.
    """
    grid = _grid(source, "fractions")
    starts = (f"{grid.shape[1]} random starts per value (seed {grid.attrs.get('seed', '?')}), "
              "the same at every value")
    return _catalogue_figure(grid, fig, (10.0, 5.5), plot_fractions, "Attractor fractions",
                             "attractor: class, flags", starts)


def _catalogue_figure(grid: GridData, fig, size, draw, title: str, key: str, note: str):
    """The figure of a catalogued grid: ``draw(ax, grid)`` on one panel, the title above, the
    key beside it, the footer with ``note`` before its last line."""
    grid.require_catalogue()
    fig = _new_figure(fig, size)
    ax = fig.add_subplot()
    drawn = draw(ax, grid)
    fig.suptitle(_grid_title(grid, title), fontsize="large")
    _side_legend(ax, drawn["handles"], key)
    footer = grid_footer(grid)
    footer.insert(-1, note)
    _add_footer(fig, footer)
    return fig

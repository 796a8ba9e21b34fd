"""The look every figure shares: colours, line styles and markers, class strip geometry, figure
creation, footers, the title key and side legends, attractor palettes, and small axis helpers.

matplotlib is imported inside the functions (``import drillsweep.plot`` stays light).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..store.grids import GridData
from ..store.read import (
    SweepData,
    SweepLine,
    TrajectoryData,
    _short,
    describe_state,
    read_sweep,
)
from ..store.summary import decision_counts


# --- colours, styles, markers ----------------------------------------------------------------------

#: rad/s to RPM, for the optional secondary axis.
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)
STICK_COLOR = "tab:green"
BOUNCE_COLOR = "tab:blue"
FAILED_COLOR = "tab:red"
UP_STYLE = {"color": "black", "linestyle": "-"}
DOWN_STYLE = {"color": "tab:red", "linestyle": "--"}
SURFACE_STYLE = {"color": "0.45", "linestyle": ":", "linewidth": 0.9}
#: One colour per attractor class, in drillsweep.classify.CLASSES order (Okabe & Ito's
#: colour-blind-safe palette; "regular, not yet periodic" a lighter blue than periodic).
CLASS_COLORS = {"periodic": "#0072B2", "quasi-periodic": "#009E73", "chaotic": "#D55E00",
                "regular": "#56B4E9", "unclassified": "#999999", "stuck": "#CC79A7",
                "steady": "#F0E442"}
#: Colour of a class this version does not know (a file from a newer drillsweep).
OTHER_CLASS_COLOR = "#CC79A7"
#: Class strips above a panel [points]: gap (clear of the regime markers on the top axis),
#: height of one strip, space between stacked strips.
STRIP_GAP, STRIP_HEIGHT, STRIP_SPACE = 5.0, 6.0, 2.0
PEAK_LABEL = {"x": r"highest peak of $x$ [mm]", "phidot": r"highest peak of $\dot\phi$ [rad/s]"}
ALL_PEAKS_LABEL = {"x": r"peaks of $x$ [mm]", "phidot": r"peaks of $\dot\phi$ [rad/s]"}
LETTERS = "abcdefghijklmnopqrstuvwxyz"


def class_color(name: str) -> str:
    """The colour of an attractor class (:data:`CLASS_COLORS`)."""
    return CLASS_COLORS.get(name, OTHER_CLASS_COLOR)


#: Attractor colours: the dark then the light tab20 hues (no greys: grey means no result), then
#: tab20b and tab20c by shade; :func:`attractor_colors`.
def _palette() -> list[str]:
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    t20 = [to_hex(c) for c in colormaps["tab20"].colors]
    dark = [c for i, c in enumerate(t20[0::2]) if i != 7]
    light = [c for i, c in enumerate(t20[1::2]) if i != 7]
    b = [to_hex(c) for c in colormaps["tab20b"].colors]
    c = [to_hex(c) for c in colormaps["tab20c"].colors][:16]
    return (dark + light + [b[4 * h + s] for s in range(4) for h in range(5)]
            + [c[4 * h + s] for s in range(4) for h in range(4)])


def attractor_colors(n: int) -> list[str]:
    """One distinct colour per catalogue entry 0 .. n-1, shared by the basins and fractions
    figures: entry e takes the e-th colour of a fixed palette (tab10's hues without grey, their
    light tab20 partners, then tab20b and tab20c), so the same number has the same colour in
    every figure; beyond the palette's 54 colours, n evenly spaced hues."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    palette = _palette()
    if n <= len(palette):
        return palette[:n]
    return [to_hex(colormaps["hsv"](k / n)) for k in range(n)]


# --- figures, footers, keys -----------------------------------------------------------------------

def _new_figure(fig, size: tuple[float, float]):
    if fig is not None:
        return fig
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _wrap_parts(parts: Sequence[str], width: int) -> str:
    """Join the parts with ' · ', breaking lines only between parts."""
    lines: list[str] = []
    for part in (p for p in parts if p):
        if lines and len(lines[-1]) + 3 + len(part) <= width:
            lines[-1] += " · " + part
        else:
            lines.append(part)
    return "\n".join(lines)


def _add_footer(fig, parts: Sequence[str], width: int = 165):
    """A small grey caption at the bottom left; the layout engine keeps room for it.

    It is the figure's ``supxlabel`` (no figure here uses a shared x label), so constrained
    layout places it below everything else.
    """
    chars = int(width * fig.get_size_inches()[0] / 10.0)
    return fig.supxlabel(_wrap_parts(parts, chars), x=0.01, ha="left", fontsize=7,
                         color="0.35", gid="footer")


def _window_text(attrs: Mapping[str, object]) -> str:
    t_end, transient = attrs.get("t_end"), attrs.get("transient")
    if t_end is None:
        return ""
    tr = float(transient or 0.0)
    return (f"span t_end = {float(t_end):g} s, transient {tr:g} s discarded "
            f"(analysis window [{tr:g}, {float(t_end):g}] s)")


def _mapped_text(grid: GridData) -> str:
    """How a mapped grid's starts were run: the mapper's settings and the time they took."""
    m = grid.mapper
    t = np.asarray(grid.var("t_simulated"), dtype=float)[grid.ok]
    took = (f"; median {np.median(t):.4g} s, total {t.sum():.4g} s simulated" if t.size else "")
    return (f"mapped: cells {m['cell']:g} x section scales, {m['hits']} hits, "
            f"{m['recurrences']} recurrences + {m['locate']} locate passages, pieces "
            f"{m['piece']:g} s up to {m['t_max']:g} s{took}")


def _decided_text(grid: GridData) -> str:
    """The horizon of a decided grid: its pieces, maximum span and how its points were decided
    (a fixed window's "[transient, t_end]" would misstate where each point was observed)."""
    a = grid.attrs
    t_end, tr = float(a.get("t_end", math.nan)), float(a.get("transient", 0.0) or 0.0)
    ok = grid.ok
    d = decision_counts(grid.var("decision"), grid.var("decided_at"), grid.decision_names, ok)
    counts = ", ".join(f"{name} {n}" for name, n in d["decisions"].items() if n)
    median = (f", median at {d['decided_at_median']:.4g} s" if d["decided_at_median"] is not None
              else "")
    return (f"horizon decide: pieces of {t_end - tr:g} s up to {t_end:g} s; {d['decided']} of "
            f"{int(ok.sum())} decided ({counts}){median}")


def _tolerance_text(attrs: Mapping[str, object]) -> str:
    if attrs.get("rtol") is None:
        return ""
    return f"rtol {float(attrs['rtol']):g}, atol {float(attrs.get('atol', math.nan)):g}"


def trajectory_footer(traj: TrajectoryData) -> list[str]:
    a = traj.attrs
    return [_short(traj.source), f"scenario {a.get('scenario', '?')}", f"materials {a.get('materials', '?')}",
            _window_text(a), describe_state(traj.initial_state), _tolerance_text(a)]


def sweep_footer(sweep: SweepData, lines: Sequence[SweepLine]) -> list[str]:
    a = sweep.attrs
    n_ok = sum(int(ln.ok.sum()) for ln in lines)
    n_failed = sum(int(ln.failed.sum()) for ln in lines)
    n_all = sum(ln.coord.size for ln in lines)
    counts = f"{n_ok} of {n_all} points drawn"
    if n_failed:
        counts += f", {n_failed} failed (red x)"
    return [_short(sweep.path), f"{a.get('sweep', '?')} sweep", f"materials {a.get('materials', '?')}",
            _window_text(a), _tolerance_text(a), counts]


def grid_footer(grid: GridData) -> list[str]:
    a = grid.attrs
    n0, n1 = grid.shape
    counts = f"{int(grid.ok.sum())} of {n0 * n1} points computed"
    if grid.failed.any():
        counts += f", {int(grid.failed.sum())} failed"
    if grid.not_done.any():
        counts += f", {int(grid.not_done.sum())} not computed"
    window = (_mapped_text(grid) if grid.mapper else
              _decided_text(grid) if grid.decision_names else _window_text(a))
    parts = [_short(grid.path), f"{grid.sweep} grid {n0} x {n1} ({grid.axes[0].name} x "
             f"{grid.axes[1].name})", f"materials {a.get('materials', '?')}", window,
             _tolerance_text(a), counts]
    if grid.analysed and grid.mapper:
        parts.append(f"{grid.catalogue.n_attractors} attractor(s) catalogued"
                     + (f", matched along {grid.axes[0].name} within "
                        f"{float(a.get('match_cells', math.nan)):g} cells (modified Hausdorff)"
                        if grid.sweep == "fractions" else ""))
    elif grid.analysed:
        parts.append(f"{grid.catalogue.n_attractors} attractor(s) catalogued, matching "
                     f"tolerance {float(a.get('match_tolerance', math.nan)):g} (periodic), "
                     f"{float(a.get('match_tolerance_loose', math.nan)):g} (others)")
    if grid.analysed:
        if grid.catalogue.entropy is not None:          # basins files since it is stored
            parts.append("basin entropy " + grid.catalogue.entropy.text())
        if grid.transients is not None:                 # mapped grids (drillsweep.transients)
            from ..store.transients import transient_lines

            parts += transient_lines(grid.transients, grid.catalogue.fraction)
    return parts


def _wob_text(line: SweepLine) -> str:
    return f"WOB {line.wob_lbf:,.0f} lbf ({line.wob_N / 1e3:.2f} kN)"


def _params_text(traj: TrajectoryData) -> str:
    p = traj.params
    parts = []
    if "F_b" in p:
        parts.append(f"WOB {p['F_b'] / 1e3:.4g} kN")
    if "omega_mr" in p:
        parts.append(f"$\\omega_{{mr}}$ = {p['omega_mr']:.4g} rad/s")
    if "l_dp" in p:
        parts.append(f"$l_{{dp}}$ = {p['l_dp']:g} m")
    return ", ".join(parts)


def _regime_text(traj: TrajectoryData) -> str:
    m = traj.metrics
    if "stick_slip" not in m:
        return ""
    yes = {True: "yes", False: "no"}
    return (f"stick-slip {yes[bool(m['stick_slip'])]}, bit-bounce {yes[bool(m['bit_bounce'])]}")


def _marker_legend_handles(failed: bool) -> list:
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], linestyle="none", marker="o", markersize=6.5, markerfacecolor="none",
               markeredgecolor=STICK_COLOR, markeredgewidth=1.1, label="stick-slip"),
        Line2D([], [], linestyle="none", marker="o", markersize=3.4, markerfacecolor=BOUNCE_COLOR,
               markeredgewidth=0.0, label="bit-bounce"),
    ]
    if failed:
        handles.append(Line2D([], [], linestyle="none", marker="x", markersize=4,
                              color=FAILED_COLOR, label="failed point"))
    return handles


def _class_legend_handles(classes: Sequence[str], kind: str = "strip") -> list:
    """Legend keys of the classes: squares (the strip's cells) or dots (an orbit diagram's)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if kind == "strip":
        return [Patch(facecolor=class_color(c), edgecolor="none", label=c) for c in classes]
    return [Line2D([], [], linestyle="none", marker="o", markersize=5, markeredgewidth=0.0,
                   color=class_color(c), label=c) for c in classes]


def _title_legend(fig, title: str, handles: list, ncols: int = 3):
    """The figure title with the marker key under it, in one block above the panels.

    (A suptitle and an 'outside' figure legend would share the top margin side by side.)
    """
    leg = fig.legend(handles=handles, loc="outside upper center", ncols=ncols, frameon=False,
                     fontsize="small", title=title, title_fontsize="large")
    leg.set_gid("title_legend")
    return leg


def _side_legend(ax, handles: list, title: str = "", per_column: int = 26):
    """The key to the right of the panel (the layout engine keeps room for it), in as many
    columns as it needs."""
    if not handles:
        return None
    leg = ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0),
                    borderaxespad=0.0, frameon=False, fontsize="small",
                    ncols=max(1, math.ceil(len(handles) / per_column)), title=title or None,
                    title_fontsize="small", alignment="left")
    leg.set_gid("grid_legend")
    return leg


# --- axes -----------------------------------------------------------------------------------------

def _floor_at_zero(ax) -> None:
    """Amplitude axes start at 0 when everything drawn is non-negative (markers sit there)."""
    hi = ax.get_ylim()[1]
    ys = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()
          if ln.get_gid() in ("highest_peak", "peaks")]
    ys = np.concatenate(ys) if ys else np.array([])
    ys = ys[np.isfinite(ys)]
    if ys.size == 0:
        ax.set_ylim(0.0, 1.0)
        ax.text(0.5, 0.5, "no computed points", transform=ax.transAxes, ha="center",
                va="center", color="0.5")
    elif ys.min() >= 0.0:
        ax.set_ylim(0.0, hi)


def _fit_y_to_xlim(ax, xlim: tuple[float, float]) -> None:
    """Autoscale y to the data inside xlim (matplotlib scales to all data)."""
    ys = []
    for ln in ax.get_lines():
        if ln.get_gid() not in ("highest_peak", "peaks", "orbit"):
            continue
        x, y = (np.asarray(v, float) for v in ln.get_data())
        keep = (x >= xlim[0]) & (x <= xlim[1]) & np.isfinite(y)
        ys.append(y[keep])
    ys = np.concatenate(ys) if ys else np.array([])
    if ys.size:
        lo, hi = float(ys.min()), float(ys.max())
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def _check_xlim(xlim) -> tuple[float, float] | None:
    if xlim is None:
        return None
    try:
        a, b = (float(v) for v in xlim)
    except (TypeError, ValueError):
        raise InputError(f"xlim must be two numbers (A, B), got {xlim!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise InputError(f"xlim must be two finite numbers A < B, got {xlim!r}")
    return a, b


def _strip_transform(ax, side: str):
    """x in data units, y in axes units (0 = bottom axis, 1 = top axis)."""
    from matplotlib.transforms import blended_transform_factory

    if side not in ("bottom", "top"):
        raise InputError(f"marker side must be 'bottom' or 'top', got {side!r}")
    return blended_transform_factory(ax.transData, ax.transAxes), (0.0 if side == "bottom" else 1.0)


def _clip_to_columns(ax, artist) -> None:
    """Clip horizontally at the Axes edges but let a marker straddle the bottom/top axis line."""
    from matplotlib.transforms import Bbox, TransformedBbox

    artist.set_clip_path(None)
    artist.set_clip_box(TransformedBbox(Bbox([[0.0, -1.0], [1.0, 2.0]]), ax.transAxes))
    artist.set_clip_on(True)


def _points_above(ax):
    """y in points above the top of ``ax`` -> display (follows layout and dpi changes)."""
    from matplotlib.transforms import Affine2D, ScaledTranslation

    return (Affine2D().scale(1.0 / 72.0) + ax.get_figure(root=True).dpi_scale_trans
            + ScaledTranslation(0.0, 1.0, ax.transAxes))


def _strips_top(n: int) -> float:
    """The top of ``n`` class strips above a panel [points above its top]."""
    return STRIP_GAP + n * STRIP_HEIGHT + max(n - 1, 0) * STRIP_SPACE


def _rpm_axis(ax, strips: int = 0):
    """A secondary x axis in RPM on top of ``ax`` (whose x is omega_mr [rad/s]), above ``strips``
    class strips if there are any."""
    sec = ax.secondary_xaxis("top", functions=(lambda w: w * RPM_PER_RAD_S,
                                               lambda r: r / RPM_PER_RAD_S))
    if strips:
        sec.set_location(_strips_top(strips) + 1.5, transform=_points_above(ax))
    sec.set_xlabel("[RPM]", fontsize="small")
    return sec


def _reference_line(ax, value: float, orientation: str, gid: str):
    """A full-width (or full-height) dotted line at ``value`` that does not change the limits."""
    from matplotlib.lines import Line2D
    from matplotlib.transforms import blended_transform_factory

    if orientation == "vertical":
        line = Line2D([value, value], [0.0, 1.0], gid=gid, **SURFACE_STYLE,
                      transform=blended_transform_factory(ax.transData, ax.transAxes))
    else:
        line = Line2D([0.0, 1.0], [value, value], gid=gid, **SURFACE_STYLE,
                      transform=blended_transform_factory(ax.transAxes, ax.transData))
    ax.add_artist(line)  # add_artist leaves dataLim alone; it clips to the Axes patch
    return line


def _cell_edges(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right edges of the cells around sorted values c (midway between neighbours)."""
    if c.size == 1:
        half = max(abs(float(c[0])) * 0.01, 0.5)
        return c - half, c + half
    mid = 0.5 * (c[1:] + c[:-1])
    left = np.concatenate(([c[0] - (mid[0] - c[0])], mid))
    right = np.concatenate((mid, [c[-1] + (c[-1] - mid[-1])]))
    return left, right


# --- choosing the lines of a figure ---------------------------------------------------------------

def _sweep(source, kind: str) -> SweepData:
    sweep = source if isinstance(source, SweepData) else read_sweep(source)
    if sweep.sweep != kind:
        raise InputError(f"{sweep.path} is a {sweep.sweep or 'unknown'} sweep; "
                         f"this figure needs a {kind} sweep")
    return sweep


def _one_wob(sweep: SweepData, groups: Sequence[str] | None) -> list[SweepLine]:
    """The lines of one WOB: those named by ``groups``, else every line of the first WOB."""
    lines = sweep.select(groups)
    wobs = sorted({round(ln.wob_N, 6) for ln in lines})
    if groups and len(wobs) > 1:
        raise InputError(f"the groups given span {len(wobs)} WOB values "
                         f"({', '.join(ln.name for ln in lines)}); a length figure shows one WOB")
    first = lines[0].wob_N
    lines = [ln for ln in lines if math.isclose(ln.wob_N, first, rel_tol=1e-9)]
    ic_rank = {"restarted": 0, "followed": 1}
    return sorted(lines, key=lambda ln: (ic_rank.get(ln.ic, 2), ln.direction != "up"))


def _by_wob(lines: Sequence[SweepLine]) -> list[list[SweepLine]]:
    """The lines grouped by WOB, in increasing WOB; increasing speed before decreasing in each."""
    wobs: list[float] = []
    for ln in lines:
        if not any(math.isclose(ln.wob_N, w, rel_tol=1e-9) for w in wobs):
            wobs.append(ln.wob_N)
    return [sorted((ln for ln in lines if math.isclose(ln.wob_N, w, rel_tol=1e-9)),
                   key=lambda ln: ln.direction != "up") for w in sorted(wobs)]

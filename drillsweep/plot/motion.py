"""What the motion is: orbit diagrams of the section points and class strips of classified sweeps,
and the continued branches of periodic orbits (AUTO-style bifurcation diagrams).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..classify import CLASSES
from ..errors import InputError
from ..settings import SPECIAL_KINDS
from ..store.read import (
    COORD_LABEL,
    MM_PER_M,
    SweepData,
    SweepLine,
    _section_column,
    _short,
    file_kind,
    read_branch,
    read_sweep,
)
from .style import (
    LETTERS,
    STRIP_GAP,
    STRIP_HEIGHT,
    STRIP_SPACE,
    _add_footer,
    _by_wob,
    _cell_edges,
    _check_xlim,
    _class_legend_handles,
    _fit_y_to_xlim,
    _new_figure,
    _one_wob,
    _points_above,
    _rpm_axis,
    _title_legend,
    _wob_text,
    class_color,
    sweep_footer,
)


#: Section components an orbit diagram can show: (column, factor SI -> plot units, label).
ORBIT_QUANTITY = {"x": ("x", MM_PER_M, r"$x$ at the section [mm]"),
                  "x_dot": ("x_dot", MM_PER_M, r"$\dot x$ at the section [mm/s]"),
                  "theta": ("theta", 1.0, r"twist $\theta$ at the section [rad]"),
                  "phi_dot": ("phi_dot", 1.0, r"$\dot\phi$ at the section [rad/s]")}
#: Markers of the orbit diagram: (marker, size) of a length sweep's lines, of increasing and of
#: decreasing rotary speed; the two directions also sit a little left / right of each value.
ORBIT_MARKERS = {"line": ("o", 1.8), "up": ("^", 2.6), "down": ("v", 2.6)}
#: The offset of the up (left) and down (right) dots, as a fraction of the smallest step.
ORBIT_OFFSET = 0.2
#: Label of a frequency line's class strip: increasing (True) or decreasing (False) speed.
DIRECTION_ARROW = {True: "→", False: "←"}
STRIP_FOOTER = "strip above each panel: attractor class per point"


# --- class strips and orbit diagrams --------------------------------------------------------------

def plot_orbit(ax, line: SweepLine, quantity: str = "x", *, offset: float = 0.0,
               marker: str = ORBIT_MARKERS["line"][0],
               markersize: float = ORBIT_MARKERS["line"][1], **line_kw) -> dict:
    """Orbit diagram of one sweep line: every stored section point of each value as a dot.

    The dots of a value sit at its coordinate (plus ``offset``, in data units) and are coloured
    by the point's attractor class (:data:`CLASS_COLORS`); points that are not good (failed, not
    done) or not classified are left out.

    Args:
        ax: the Axes.
        line: a :class:`SweepLine` of a sweep made with ``--classify``.
        quantity: a section component: ``"x"`` (drawn in mm), ``"x_dot"`` (mm/s), ``"theta"``
            (rad), ``"phi_dot"`` (rad/s).

    Returns:
        ``{class name: Line2D}`` for the classes present, in CLASSES order (gid ``"orbit"``,
        label the class name).
    """
    if not line.classified:
        raise InputError(f"sweep group {line.name!r} holds no attractor classes; rerun the sweep "
                         "with --classify")
    column, scale, _ = ORBIT_QUANTITY[_section_column(quantity)]
    values = line.sections(column) * scale
    classes = line.classes()
    order = np.argsort(line.coord, kind="stable")
    known = [c for c in CLASSES if c in set(classes)]
    others = sorted(set(classes) - set(CLASSES) - {""})
    out: dict = {}
    for name in known + others:
        rows = order[classes[order] == name]
        v = values[rows]
        keep = np.isfinite(v)
        if not keep.any():
            continue
        x = np.broadcast_to(line.coord[rows, None] + offset, v.shape)[keep]
        kw = {"linestyle": "none", "marker": marker, "markersize": markersize,
              "markeredgewidth": 0.0, "color": class_color(name)} | line_kw
        (out[name],) = ax.plot(x, v[keep], label=name, gid="orbit", **kw)
    return out


def plot_class_strip(ax, line: SweepLine):
    """A band of cells, one per point of ``line`` in its Axes' x units, coloured by class.

    Each cell spans midway to the neighbouring values; not good or not classified points are
    left transparent. The cells do not change the data limits (so a strip sharing x with a
    panel does not widen it). The Axes' y is set to [0, 1] with no ticks.

    Returns:
        the PolyCollection (gid ``"class_strip"``), one polygon per point in coordinate order.
    """
    from matplotlib.collections import PolyCollection

    order = np.argsort(line.coord, kind="stable")
    c = line.coord[order]
    classes = line.classes()[order]
    left, right = _cell_edges(c) if c.size else (c, c)
    verts = [[(a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)] for a, b in zip(left, right)]
    colors = [class_color(n) if n else (0.0, 0.0, 0.0, 0.0) for n in classes]
    coll = PolyCollection(verts, facecolors=colors, edgecolors="none", linewidths=0.0,
                          antialiaseds=False, gid="class_strip")
    ax.add_collection(coll, autolim=False)
    ax.set_ylim(0.0, 1.0)
    ax.set_yticks([])
    ax.tick_params(axis="x", bottom=False, labelbottom=False)
    return coll


def _classes_present(lines: Iterable[SweepLine]) -> list[str]:
    """Classes of the good points of the classified lines, in CLASSES order (unknown last)."""
    found: set[str] = set()
    for ln in lines:
        if ln.classified:
            found.update(ln.classes())
    found.discard("")
    return [c for c in CLASSES if c in found] + sorted(found - set(CLASSES))


def add_class_strips(ax, lines: Sequence[SweepLine], labels: Sequence[str] | None = None) -> list:
    """Thin strips above ``ax`` (sharing its x), one per classified line, stacked upwards: each
    point's cell coloured by its attractor class (:func:`plot_class_strip`).

    Lines without class variables are skipped. ``labels`` (one per line) are written small at
    the left of the strips.

    Returns:
        the strip Axes (child axes of ``ax``, gid ``"class_strip_axes"``), bottom one first.
    """
    labels = list(labels) if labels is not None else [""] * len(lines)
    strips = []
    for line, label in zip(lines, labels):
        if not line.classified:
            continue
        from matplotlib.transforms import blended_transform_factory

        bottom = STRIP_GAP + len(strips) * (STRIP_HEIGHT + STRIP_SPACE)
        sax = ax.inset_axes([0.0, bottom, 1.0, STRIP_HEIGHT], sharex=ax,
                            transform=blended_transform_factory(ax.transAxes, _points_above(ax)))
        sax.set_gid("class_strip_axes")
        sax.set_navigate(False)
        for spine in sax.spines.values():
            spine.set_linewidth(0.5)
            spine.set_color("0.4")
        plot_class_strip(sax, line)
        if label:
            sax.text(-0.006, 0.5, label, transform=sax.transAxes, ha="right", va="center",
                     fontsize="x-small", color="0.3")
        strips.append(sax)
    return strips


def _min_step(lines: Sequence[SweepLine]) -> float:
    """The smallest spacing between the distinct coordinate values of the lines (0 if one)."""
    c = np.unique(np.concatenate([ln.coord for ln in lines]))
    return float(np.diff(c).min()) if c.size > 1 else 0.0


def figure_orbit(source, groups: Sequence[str] | None = None, *, fig=None,
                 rpm_axis: bool = False, xlim: tuple[float, float] | None = None):
    """Orbit diagrams: the section points of each swept value against the swept parameter.

    The section is the bit passing a lobe (psi = 0 with phi_dot > 0, drillsweep.classify); a
    classified sweep stores the last points of each value's window, and all of them are drawn as
    small dots coloured by the value's attractor class (:data:`CLASS_COLORS`; the legend lists the
    classes present). Top row: x [mm]; bottom row: phi_dot [rad/s].

    A length sweep gets one column per sweep line of one WOB (``groups`` as for
    :func:`figure_length`); a frequency sweep one column per WOB (``groups`` as for
    :func:`figure_frequency`), where increasing speed is drawn as upward triangles a little left
    of each value and decreasing speed as downward triangles a little right of it
    (:data:`ORBIT_OFFSET` of the smallest step).

    Args:
        source: a sweep file path or :class:`SweepData` made with ``--classify``.
        rpm_axis: frequency sweeps: a secondary RPM axis on top.
        xlim: (lo, hi) of the swept parameter, l_dp [m] or omega_mr [rad/s].
    """
    sweep = source if isinstance(source, SweepData) else read_sweep(source)
    if sweep.sweep not in ("length", "frequency"):
        raise InputError(f"{sweep.path} is a {sweep.sweep or 'unknown'} sweep; the orbit figure "
                         "needs a length or frequency sweep")
    length = sweep.sweep == "length"
    if length and rpm_axis:
        raise InputError("the RPM axis (--rpm-axis) applies to frequency sweeps only")
    lines = _one_wob(sweep, groups) if length else sweep.select(groups)
    if not all(ln.classified for ln in lines):
        raise InputError(f"{_short(sweep.path)} holds no attractor classes (made without "
                         "--classify); rerun the sweep with --classify to draw its orbit diagram")
    xlim = _check_xlim(xlim)
    if length:
        columns = [[ln] for ln in lines]
        heads = [ln.describe() for ln in lines]
    else:
        columns = _by_wob(lines)
        heads = [_wob_text(col[0]) for col in columns]
    ncols = len(columns)
    fig = _new_figure(fig, (max(5.0 * ncols, 7.0), 6.9))
    axes = fig.subplots(2, ncols, sharex="col", squeeze=False)
    letters = iter(LETTERS)
    for row, (quantity, what) in enumerate((("x", "axial"), ("phi_dot", "torsional"))):
        for ax, col, head in zip(axes[row], columns, heads):
            delta = ORBIT_OFFSET * _min_step(col)
            for ln in col:
                if length:
                    plot_orbit(ax, ln, quantity)
                else:
                    up = ln.direction != "down"
                    marker, size = ORBIT_MARKERS["up" if up else "down"]
                    plot_orbit(ax, ln, quantity, offset=-delta if up else delta, marker=marker,
                               markersize=size)
            ax.set_title(f"({next(letters)}) {what}, {head}", loc="left", fontsize="medium")
            ax.set_ylabel(ORBIT_QUANTITY[quantity][2])
            if xlim:
                ax.set_xlim(*xlim)
                _fit_y_to_xlim(ax, xlim)
            if not any(ln.get_gid() == "orbit" for ln in ax.get_lines()):
                ax.text(0.5, 0.5, "no classified points", transform=ax.transAxes,
                        ha="center", va="center", color="0.5")
    for ax in axes[-1]:
        ax.set_xlabel(COORD_LABEL["l_dp" if length else "omega_mr"])
    if rpm_axis:
        for ax in axes[0]:
            _rpm_axis(ax)
    if not length:
        from matplotlib.lines import Line2D

        keys = [Line2D([], [], linestyle="none", marker=ORBIT_MARKERS[d][0], markersize=5,
                       markeredgewidth=0.0, color="0.3", label=text)
                for d, text in (("up", "increasing $\\omega_{mr}$ (left of each value)"),
                                ("down", "decreasing $\\omega_{mr}$ (right of each value)"))]
        axes[0, 0].legend(handles=keys, loc="best", fontsize="x-small", framealpha=0.8)
    classes = _classes_present(lines)
    title = ("Orbit diagram at the lobe-passage section, " + _wob_text(lines[0]) if length
             else "Orbit diagrams at the lobe-passage section: rotary-speed sweeps")
    _title_legend(fig, title, _class_legend_handles(classes, kind="dots"),
                  ncols=max(len(classes), 1))
    kept = int(np.asarray(lines[0].var("section_points")).shape[1])
    footer = sweep_footer(sweep, lines)
    footer.insert(-1, f"section psi = 0, phi_dot > 0: the last {kept} passages of each window")
    _add_footer(fig, footer)
    return fig


# --- continued branches (``continue``): AUTO-style bifurcation diagrams ---------------------------

#: How each continuation parameter is drawn: (label, scale from SI).
BRANCH_AXES = {"l_dp": ("drill-pipe length l_dp [m]", 1.0),
               "omega_mr": ("rotary speed omega_mr [rad/s]", 1.0),
               "F_b": ("weight on bit F_b [kN]", 1e-3)}
SPECIAL_MARKERS = {"F": "s", "PD": "D", "NS": "^", "G": "v", "SO": "o"}


def plot_branch(ax, branch: Mapping, *, color: str = "tab:blue", label: str | None = None) -> dict:
    """Draw one branch (from :func:`drillsweep.store.read_branch`): the highest x over the period
    [mm] against the parameter, stable stretches solid, unstable dashed, special points marked
    and labelled (F fold, PD period doubling, NS Neimark-Sacker, G grazing, SO stick onset).
    Returns the artists by role."""
    param = str(branch["attrs"].get("param", "l_dp"))
    scale = BRANCH_AXES.get(param, (param, 1.0))[1]
    lam = np.asarray(branch["parameter"], dtype=float) * scale
    y = np.asarray(branch["x_max"], dtype=float) * 1e3
    stable = np.asarray(branch["stable"], dtype=bool)
    out: dict = {"stable": [], "unstable": [], "special": []}
    start = 0
    for k in range(1, lam.size + 1):
        if k == lam.size or stable[k] != stable[start]:
            stop = min(k + 1, lam.size)          # share the joining point: no gap in the curve
            kind = "stable" if stable[start] else "unstable"
            (line,) = ax.plot(lam[start:stop], y[start:stop], color=color,
                              linestyle="-" if stable[start] else "--", linewidth=1.2,
                              label=label if start == 0 else None, gid=f"branch_{kind}")
            out[kind].append(line)
            start = k
    special = [s.decode() if isinstance(s, bytes) else str(s) for s in branch["special"]]
    for k, name in enumerate(special):
        if name:
            (mk,) = ax.plot(lam[k], y[k], linestyle="none", marker=SPECIAL_MARKERS.get(name, "o"),
                            markersize=6, markerfacecolor="white", markeredgecolor=color,
                            gid=f"special_{name}")
            ax.annotate(name, (lam[k], y[k]), textcoords="offset points", xytext=(4, 4),
                        fontsize=8, color=color)
            out["special"].append(mk)
    return out


def figure_branch(paths: Sequence[str | os.PathLike], groups: Sequence[str] | None = None, *,
                  xlim: tuple[float, float] | None = None, fig=None):
    """One or more branch files, optionally over a sweep file's highest x peaks (grey dots): the
    AUTO-style picture of which attractors coexist where the sweep jumps."""
    branches, sweeps = [], []
    for p in paths:
        kind, _ = file_kind(p)
        if kind == "branch":
            branches.append((p, read_branch(p)))
        elif kind == "sweep":
            sweeps.append(p)
        else:
            raise InputError(f"the branch figure takes branch files and sweep files; {p} is a "
                             f"{kind} file")
    if not branches:
        raise InputError("the branch figure needs a branch file (from `drillsweep continue`)")
    params = {str(b["attrs"].get("param")) for _, b in branches}
    if len(params) > 1:
        raise InputError(f"the branches follow different parameters: {', '.join(sorted(params))}")
    param = params.pop()
    fig = _new_figure(fig, (8.0, 4.8))
    ax = fig.add_subplot(1, 1, 1)
    axis_label, scale = BRANCH_AXES.get(param, (param, 1.0))
    for p in sweeps:
        sweep = read_sweep(p)
        coordinate = "l_dp" if sweep.sweep == "length" else "omega_mr"
        if coordinate != param:
            raise InputError(f"{p} is a {sweep.sweep} sweep; the branch follows {param}")
        for line in sweep.select(groups):
            ax.plot(line.coord * scale, line.highest("x") * 1e3, linestyle="none", marker="o",
                    markersize=2.5, color="0.55", label=f"sweep {line.name}", gid="sweep_points")
    colors = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    for i, (p, b) in enumerate(branches):
        plot_branch(ax, b, color=colors[i % len(colors)], label=f"branch {Path(p).name}")
    ax.set_xlabel(axis_label)
    ax.set_ylabel("highest x over the period [mm]")
    if xlim is not None:
        ax.set_xlim(*xlim)
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="black", linestyle="-", label="stable"),
                Line2D([], [], color="black", linestyle="--", label="unstable")]
    present = {s.decode() if isinstance(s, bytes) else str(s)
               for _, b in branches for s in b["special"]}
    handles += [Line2D([], [], linestyle="none", marker=m, markerfacecolor="white",
                       markeredgecolor="black", label=f"{n} {SPECIAL_KINDS[n]}")
                for n, m in SPECIAL_MARKERS.items() if n in present]     # the kinds drawn
    ax.legend(handles=handles, fontsize=8, loc="best")
    b0 = branches[0][1]["attrs"]
    ax.set_title(f"periodic orbits continued in {param} ({b0.get('scenario', '')}, "
                 f"{int(b0.get('crossings', 1))} lobe passage(s) per period)\n"
                 f"end: {b0.get('stop_reason', '')}", fontsize=9)
    return fig

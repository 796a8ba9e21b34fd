"""The edge figure of an ``edge`` file: per parameter value (one colour each) the bracket's width
and the pair's separation over the rounds, the edge trajectory's lobe passages beside A's orbit
(and a saddle orbit shot from them), the closest return per lag, and the edge's separation rate
along the parameter."""

from __future__ import annotations

import numpy as np

from ..store.edge import EdgeData, read_edge
from ..store.read import N_PER_LBF, _short
from ..store.variables import EDGE_STOPS
from .style import _add_footer, _new_figure, _tolerance_text


def figure_edge(source, *, fig=None):
    """The four panels of an edge file (path or :class:`EdgeData`)."""
    data = source if isinstance(source, EdgeData) else read_edge(source)
    d, ax_spec = data.data, data.axis
    fig = _new_figure(fig, (11.0, 8.0))
    (a_round, a_sec), (a_lag, a_rate) = fig.subplots(2, 2)
    done = np.flatnonzero(data.done & (d["rounds_run"] > 0))
    colors = [f"C{i % 10}" for i in range(len(done))]
    unit = ax_spec["unit"]
    for k, c in zip(done, colors):
        label = f"{ax_spec['target']} = {data.values[k]:g} {unit}"
        n = int(d["rounds_run"][k])
        t = np.cumsum(np.r_[0.0, d["round_step"][k][:n]])
        # each round: from the bisected width up to the separation, then down to the next width
        a_round.semilogy(np.repeat(t, 2)[1:-1],
                         np.column_stack((d["width"][k][:n], d["separation"][k][:n])).ravel(),
                         "-", color=c, lw=1.1, marker=".", ms=4, label=label,
                         gid=f"separation_{k}")
        s = d["edge_sections"][k]
        s = s[np.isfinite(s[:, 0])]
        a_sec.plot(1e3 * s[:, 1], s[:, 4], ".", ms=2.5, color=c, alpha=0.6, gid=f"edge_{k}")
        a = d["a_point"][k]
        a_sec.plot(1e3 * a[0], a[3], "o", mfc="none", mec=c, ms=9, mew=1.6, gid=f"a_{k}")
        if int(d["saddle_found"][k]) == 1:
            u = d["saddle_point"][k]
            a_sec.plot(1e3 * u[0], u[3], "x", color=c, ms=10, mew=2.0, gid=f"saddle_{k}")
        lag = d["return_distance"][k]
        a_lag.semilogy(np.arange(1, lag.size + 1), lag, "o-", color=c, ms=3, lw=0.8)
    a_round.set_xlabel("time along the edge trajectory [s]")
    a_round.set_ylabel("scaled distance")
    a_round.set_title("each round: the bracket's width, then the pair's separation",
                      fontsize="medium")
    if len(done):
        a_round.legend(fontsize="small", loc="lower right")
    a_sec.set_xlabel("$x$ at the lobe passages [mm]")
    a_sec.set_ylabel(r"$\dot\varphi$ at the lobe passages [rad/s]")
    a_sec.set_title("edge trajectory (dots), A (circle), saddle orbit shot from it (cross)",
                    fontsize="medium")
    a_lag.set_xlabel("lag $p$ [lobe passages]")
    a_lag.set_ylabel(r"min$_i$ $|s_{i+p} - s_i|$ (scaled)")
    a_lag.set_title("closest return per lag (small at a periodic edge state's period)",
                    fontsize="medium")
    if len(done):
        x = data.values[done]
        a_rate.plot(x, d["separation_rate"][done], "o", color="k", gid="rate")
        saddle = done[d["saddle_found"][done] == 1]
        if saddle.size:
            a_rate.plot(data.values[saddle], d["separation_rate"][saddle], "x", color="tab:red",
                        ms=10, mew=2.0, label="a saddle orbit was found", gid="rate_saddle")
    none = np.flatnonzero(data.done & (d["edge_stop"] == EDGE_STOPS.index("no-bracket")))
    if none.size:
        a_rate.plot(data.values[none], np.zeros(none.size), "o", mfc="none", mec="0.5",
                    label="the start reaches A: no bracket", gid="rate_none")
    if a_rate.get_legend_handles_labels()[0]:
        a_rate.legend(fontsize="small")
    a_rate.axhline(0.0, color="0.6", lw=0.8)
    a_rate.set_xlabel(f"{ax_spec['target']} [{unit}]")
    a_rate.set_ylabel("separation rate (median over the rounds) [1/s]")
    a_rate.set_title("the edge's unstable exponent along the parameter", fontsize="medium")
    p, run = data.spec.get("params", {}), data.spec
    fig.suptitle(f"Edge between A and B, scenario {data.attrs.get('scenario', '?')}"
                 + (f", WOB {p['F_b'] / N_PER_LBF:,.0f} lbf" if "F_b" in p else ""),
                 fontsize="large")
    _add_footer(fig, [
        _short(data.path), f"materials {data.attrs.get('materials', '?')}",
        f"A from the section point {tuple(round(v, 6) for v in run.get('seed', ()))} "
        f"(period {run.get('period', 1)}); B's side from {tuple(run.get('initial_state', ()))}",
        f"{run.get('rounds', '?')} rounds of {run.get('dt', '?')} s, bisection to "
        f"{run.get('width', '?')}; B: {data.attrs.get('b_when', '?')}",
        _tolerance_text(data.attrs)])
    return fig

# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Operating maps, basins of attraction and attractor fractions
#
# The paper's Figs 9–15 are one-dimensional cuts: one handle varied, the others held. Three grid
# commands widen them (docs/MODEL.md, "Maps, basins and fractions"):
#
# * **map** — the *operating map*: a plane of two parameters, normally weight on bit (WOB) against
#   rotary speed, every point restarted from one initial state. It answers the driller's question
#   "at which WOB and speed does the string stick-slip or bounce, and how badly?".
# * **basins** — one parameter point, a plane of initial states (two of `x`, `ẋ`, `φ`, `φ̇`). Each
#   start is coloured by the attractor (long-time motion) it reached. Where several attractors
#   coexist this says how likely each is, and which one the zero start falls into.
# * **fractions** — one parameter axis times a fixed set of random starts: the share of starts
#   reaching each attractor, followed along the parameter.
#
# The attractors of a basins or fractions file are numbered in a **catalogue** (`A0`, `A1`, …):
# two starts reached the same attractor when their flags, class, window extrema and lobe passages
# agree within the file's tolerances (`drillsweep/catalogue.py`).
#
# Defaults: `results/map_wob_rpm.h5`, `results/basins_2690.h5` and `results/fractions_ldp.h5`,
# made by `python -m drillsweep run sweeps/map_wob_rpm.toml` (and `basins_2690.toml`,
# `fractions_ldp.toml`); section 4 reads `results/edge_ldp.h5` (`sweeps/edge_ldp.toml`). Any
# `map`, `basins`, `fractions` or `edge` file works: point `DRILLSWEEP_MAP_FILE`,
# `DRILLSWEEP_BASINS_FILE`, `DRILLSWEEP_FRACTIONS_FILE`, `DRILLSWEEP_EDGE_FILE` at it. Short spans
# give transients rather than settled motions, so the numbers printed below describe the file read,
# nothing more.

# %%
# %matplotlib inline

# %%
import json

import h5py
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr
from IPython.display import display

from drillsweep.classify import CLASSES
from drillsweep.plot import figure_basins, figure_fractions, figure_map
from drillsweep.store import results_file, stretches

MAP_FILE = results_file("DRILLSWEEP_MAP_FILE", "results/map_wob_rpm.h5")
BASINS_FILE = results_file("DRILLSWEEP_BASINS_FILE", "results/basins_2690.h5")
FRACTIONS_FILE = results_file("DRILLSWEEP_FRACTIONS_FILE", "results/fractions_ldp.h5")
EDGE_FILE = results_file("DRILLSWEEP_EDGE_FILE", "results/edge_ldp.h5")
for what, path in (("map", MAP_FILE), ("basins", BASINS_FILE), ("fractions", FRACTIONS_FILE),
                   ("edge", EDGE_FILE)):
    print(f"{what:9s} file: {path}")

# %% [markdown]
# ## Reading a grid file
#
# The root carries `kind = "sweep"` and `sweep` = `map`, `basins` or `fractions`, and one group of
# that name, a 2-D dataset over two dimension scales (`F_b` [N] with `wob_lbf` beside it,
# `omega_mr` [rad/s] with `rpm`, `l_dp`, a state component, or `sample`). Basins and fractions
# files also have a `catalogue` group. A point has a result where `done == 1` and `status == 0`.
# The helpers below read a group into memory and find, for each dimension, the coordinate an
# engineer reads it in (lbf and RPM where the file has them).

# %%
UNITS_SHOWN = {"wob_lbf": "lbf", "rpm": "RPM", "x": "m", "x_dot": "m/s", "phi": "rad",
               "phi_dot": "rad/s"}


def open_grid(path, sweep):
    """(root attributes, the grid group, the catalogue group or None), all read into memory."""
    with h5py.File(path, "r") as f:
        attrs = dict(f.attrs)
        has_catalogue = "catalogue" in f
    assert attrs["kind"] == "sweep" and attrs["sweep"] == sweep, (path, attrs.get("sweep"))
    ds = xr.load_dataset(path, group=sweep, engine="h5netcdf")
    cat = xr.load_dataset(path, group="catalogue", engine="h5netcdf") if has_catalogue else None
    ds["ok"] = (ds.done == 1) & (ds.status == 0)
    return attrs, ds, cat


def dims_of(ds):
    """The grid's two dimensions, in the file's order (axes_json)."""
    return [a["dimension"] for a in json.loads(ds.attrs["axes_json"])]


def shown(ds, dim):
    """(name, values, unit) of the coordinate to read dimension `dim` in: the auxiliary
    coordinate along it (wob_lbf, rpm) if there is one, else the dimension itself."""
    for name, coord in ds.coords.items():
        if name != dim and coord.dims == (dim,):
            return name, coord.values, UNITS_SHOWN.get(name, coord.attrs.get("units", ""))
    return dim, ds[dim].values, ds[dim].attrs.get("units", "")


def class_name(code):
    code = int(code)
    return CLASSES[code] if 0 <= code < len(CLASSES) else "?"


def describe(cat, e):
    """'A1: chaotic, stick-slip + bit-bounce': class and flags of catalogue entry e."""
    c = cat.isel(attractor=e)
    flags = [text for key, text in (("stick_slip", "stick-slip"), ("bit_bounce", "bit-bounce"))
             if int(c[key]) == 1]
    return f"A{e}: {class_name(c.attractor_class)}, {' + '.join(flags) or 'normal'}"


# %% [markdown]
# ## 1. The operating map
#
# Every point is classified into one of four regimes — `regime` 0 normal, 1 stick-slip,
# 2 bit-bounce, 3 both — and carries the **stick-slip severity** `(φ̇_max − φ̇_min) / (2 ω_mr)`
# over the analysis window: 0 for steady rotation, about 1 when the bit comes to rest once per
# cycle, above 1 when it overshoots to more than twice the table speed. The shares are of the
# points with a result.

# %%
map_attrs, mp, _ = open_grid(MAP_FILE, "map")
ROW, COL = dims_of(mp)                      # e.g. F_b (WOB) and omega_mr (rotary speed)
row_name, row_values, row_unit = shown(mp, ROW)
col_name, col_values, col_unit = shown(mp, COL)
print(map_attrs["command_line"])
print(f"{mp.sizes[ROW]} x {mp.sizes[COL]} points: {row_name} "
      f"{row_values.min():g}–{row_values.max():g} {row_unit} x {col_name} "
      f"{col_values.min():g}–{col_values.max():g} {col_unit}; span {map_attrs['t_end']:g} s, "
      f"first {map_attrs['transient']:g} s discarded")

ok = mp.ok.values
n_ok = int(ok.sum())
print(f"{n_ok} of {ok.size} points have a result")
REGIME_NAMES = ("normal", "stick-slip", "bit-bounce", "stick-slip + bit-bounce")
regime = mp.regime.values
shares = {name: float((ok & (regime == code)).sum()) / max(n_ok, 1)
          for code, name in enumerate(REGIME_NAMES)}
for name, share in shares.items():
    print(f"  {name:24s} {share:7.1%}")

# %% [markdown]
# For each row of the map (each WOB, on the default file), the stretches of the second axis
# (rotary speed) where the points stick-slip and where they bounce. On a map from rest these are
# where the motion reached from the initial state has the flag; a sweep that carries its state
# along (Fig 15) can hold a regime past these edges.

# %%
for i, rv in enumerate(row_values):
    row = mp.isel({ROW: i})
    good = row.ok.values
    ss = stretches(col_values, good & (row.stick_slip.values == 1), col_unit)
    bb = stretches(col_values, good & (row.bit_bounce.values == 1), col_unit)
    print(f"{row_name} {rv:>9,.6g} {row_unit}: stick-slip {ss}; bit-bounce {bb}")

# %% [markdown]
# Severity statistics over the points with a result, and separately over those flagged
# stick-slip and those not: a useful severity index is large where the flag is set.

# %%
sev = mp.severity.where(mp.ok)
flat = sev.values[ok]
stick = (mp.stick_slip == 1).values & ok
print(f"severity over {flat.size} points: min {np.nanmin(flat):.3f}, median "
      f"{np.nanmedian(flat):.3f}, max {np.nanmax(flat):.3f}; above 1 at "
      f"{np.mean(flat > 1):.1%} of the points")
for label, mask in (("stick-slip", stick), ("no stick-slip", ok & ~stick)):
    if mask.any():
        s = mp.severity.values[mask]
        print(f"  {label:14s} {int(mask.sum()):5d} points: median {np.median(s):.3f}, "
              f"range {s.min():.3f}–{s.max():.3f}")
    else:
        print(f"  {label:14s}     0 points")
k = np.unravel_index(int(np.nanargmax(sev.values)), sev.shape)
print(f"most severe point: {row_name} {row_values[k[0]]:,.6g} {row_unit}, "
      f"{col_name} {col_values[k[1]]:g} {col_unit}, severity {float(sev.values[k]):.3f}, "
      f"regime {REGIME_NAMES[int(regime[k])]}")

# %% [markdown]
# The map as `figure_map` draws it (regime colours, labelled severity contours where the range
# allows, failed and missing points hatched / grey, the file and window in the footer).

# %%
map_fig = figure_map(MAP_FILE)
display(map_fig)
plt.close(map_fig)

# %% [markdown]
# One of our own from the xarray dataset: the severity along the second axis for a few rows (up
# to four, evenly spread), with the stick-slip points marked. A severity of 1 is drawn as a
# reference.

# %%
ROWS = sorted(set(np.linspace(0, mp.sizes[ROW] - 1, min(4, mp.sizes[ROW])).round().astype(int)))
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
sev_lines = []
for j, i in enumerate(ROWS):
    row = mp.isel({ROW: i})
    s = row.severity.where(row.ok)
    (line,) = ax.plot(col_values, s.values, marker="o", color=f"C{j}",
                      label=f"{row_values[i]:,.6g} {row_unit}")
    sev_lines.append(line)
    hit = (row.ok & (row.stick_slip == 1)).values
    ax.plot(col_values[hit], s.values[hit], linestyle="none", marker="o", markersize=10,
            markerfacecolor="none", markeredgecolor=f"C{j}")
ax.axhline(1.0, color="0.5", linestyle=":", linewidth=1)
ax.set_xlabel(f"{col_name} [{col_unit}]")
ax.set_ylabel(r"stick-slip severity $(\dot\phi_{max}-\dot\phi_{min})/(2\omega_{mr})$")
ax.set_title("Severity along the map's rows (open circles: stick-slip flagged)", fontsize="medium")
ax.set_ylim(bottom=0)
ax.legend(title=row_name, fontsize="small")
plt.show()

# %% [markdown]
# ## 2. Basins of attraction
#
# One parameter point, a grid of starts over two state components (the others from the file's
# `initial_state`). Each start's `attractor` is its catalogue number: −1 failed, −2 not catalogued
# (the catalogue holds at most its size; more are counted in `n_attractors`). The catalogue keeps
# each attractor's representative (its first start in grid order): class, flags, window extrema
# and how many starts reached it, and the basin fraction (share of the good starts).

# %%
bas_attrs, bs, bcat = open_grid(BASINS_FILE, "basins")
assert bcat is not None and int(bas_attrs.get("analysed", 0)) == 1, "basins not catalogued yet"
B0, B1 = dims_of(bs)
params = json.loads(bas_attrs["params_json"])
print(bas_attrs["command_line"])
print(f"{bs.sizes[B0]} x {bs.sizes[B1]} starts over {B0} x {B1}; l_dp = {params['l_dp']:g} m, "
      f"WOB {params['F_b'] / 4.4482216152605:,.0f} lbf, omega_mr = {params['omega_mr']:.4g} "
      f"rad/s; other components from initial_state {np.ravel(bas_attrs['initial_state'])}")

b_labels = bs.attractor.fillna(-1).astype(int).values
b_ok = bs.ok.values
n_att = int(bcat.attrs["n_attractors"])
n_held = max(min(n_att, bcat.sizes["attractor"]), 0)
print(f"{n_att} attractor(s) found, {n_held} catalogued; {int(b_ok.sum())} of {b_ok.size} starts "
      f"good, {int((b_ok & (b_labels == -2)).sum())} not catalogued")


def catalogue_table(cat, n, share=None):
    """The first n catalogue entries as a plain text table; share: fraction per entry or None."""
    head = f"{'':4s} {'class':15s} {'stick-slip':>10s} {'bit-bounce':>10s} {'x range [mm]':>19s} " \
           f"{'points':>7s}" + (f" {'fraction':>9s}" if share is not None else "")
    rows = [head, "-" * len(head)]
    for e in range(n):
        c = cat.isel(attractor=e)
        text = (f"A{e:<3d} {class_name(c.attractor_class):15s} {int(c.stick_slip):>10d} "
                f"{int(c.bit_bounce):>10d} {1e3 * float(c.x_min):>8.2f} … {1e3 * float(c.x_max):<8.2f}"
                f" {int(c.points):>7d}")
        if share is not None:
            text += f" {float(share[e]):>9.1%}"
        rows.append(text)
    return "\n".join(rows)


print(catalogue_table(bcat, n_held, bcat.fraction.values))

# %% [markdown]
# Which attractor the **zero start** reaches (all four components 0, the paper's usual start):
# it is a point of the plane if the components that are not axes start at 0 and 0 lies on both
# axes; otherwise the start nearest to it is reported.

# %%
state = np.ravel(bas_attrs["initial_state"]).astype(float)
others_zero = all(state[c] == 0.0 for c, comp in enumerate(("x", "x_dot", "phi", "phi_dot"))
                  if comp not in (B0, B1))
nearest = bs.sel({B0: 0.0, B1: 0.0}, method="nearest")
at = {d: float(nearest[d]) for d in (B0, B1)}
exact = others_zero and all(abs(v) < 1e-12 for v in at.values())
zero_label = int(nearest.attractor.fillna(-1))
where = ", ".join(f"{d} = {v:g} {UNITS_SHOWN[d]}" for d, v in at.items())
if zero_label >= 0:
    reached = describe(bcat, zero_label)
else:
    reached = {-1: "no result (failed)", -2: "an attractor not catalogued"}.get(zero_label, "?")
print(("zero start" if exact else f"start nearest to zero ({where}; not the zero state)")
      + f" reaches {reached}")

# %% [markdown]
# The basin map as `figure_basins` draws it: one colour per attractor, its class, flags and basin
# fraction in the key, and a star at the zero state when it lies in the plane.

# %%
basins_fig = figure_basins(BASINS_FILE)
display(basins_fig)
plt.close(basins_fig)

# %% [markdown]
# ## 3. Attractor fractions along a parameter
#
# The same random starts (drawn once from the file's seed) at every value of the parameter; the
# attractors are numbered consistently along it, so `A2` at one value is `A2` at the next.
# `catalogue/fraction` is (parameter, attractor): the share of the good starts at each value that
# reached each attractor. Below, the dominant attractors (up to three, by mean share along the
# parameter), their shares value by value, and which attractor has the largest share at each value (all of them on a tie).

# %%
fr_attrs, fs, fcat = open_grid(FRACTIONS_FILE, "fractions")
assert fcat is not None and int(fr_attrs.get("analysed", 0)) == 1, "fractions not catalogued yet"
PAR, SAMPLE = dims_of(fs)
par_name, par_values, par_unit = shown(fs, PAR)
print(fr_attrs["command_line"])
print(f"{fs.sizes[PAR]} values of {par_name} ({par_values.min():g}–{par_values.max():g} "
      f"{par_unit}) x {fs.sizes[SAMPLE]} random starts (seed {fr_attrs.get('seed', '?')})")
f_n_att = int(fcat.attrs["n_attractors"])
f_held = max(min(f_n_att, fcat.sizes["attractor"]), 0)
frac = fcat.fraction.isel(attractor=slice(0, f_held)).fillna(0.0)   # (parameter, attractor)
mean_share = frac.mean(PAR).values
DOMINANT = [int(e) for e in np.argsort(-mean_share, kind="stable")[:min(3, f_held)]]
print(catalogue_table(fcat, f_held))
print()
print(f"{par_name + ' [' + par_unit + ']':>14s} " + " ".join(f"{'A' + str(e):>7s}" for e in DOMINANT)
      + "   largest")
for i, pv in enumerate(par_values):
    row = frac.isel({PAR: i}).values
    top = (", ".join(f"A{e}" for e in np.flatnonzero(row == row.max())) if row.sum() > 0
           else "no good start")
    print(f"{pv:>14g} " + " ".join(f"{row[e]:>7.1%}" for e in DOMINANT) + f"   {top}")

# %%
frac_fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
frac_lines = []
for e in DOMINANT:
    (line,) = ax.plot(par_values, frac.isel(attractor=e).values, marker="o",
                      label=describe(fcat, e))
    frac_lines.append(line)
ax.set_xlabel(f"{par_name} [{par_unit}]")
ax.set_ylabel("fraction of the random starts")
ax.set_ylim(-0.02, 1.02)
ax.set_title("The dominant attractors' shares along the parameter", fontsize="medium")
if frac_lines:
    ax.legend(fontsize="small")
plt.show()

# %% [markdown]
# And `figure_fractions`: every catalogued attractor as a stacked band (the colours are the basins
# figure's), so the bands fill the height wherever all good starts reached a catalogued attractor.

# %%
fractions_fig = figure_fractions(FRACTIONS_FILE)
display(fractions_fig)
plt.close(fractions_fig)

# %% [markdown]
# ## 4. What separates two coexisting attractors: the edge
#
# An `edge` file holds, per value of one parameter, the tracking of the boundary between the
# basins of A (a stable periodic orbit) and B (the attractor the start reaches): every round's
# bracket width and the pair's separation after it, the edge trajectory's lobe passages, its
# closest return per lag, and a saddle orbit shot from those returns with where its two sides go
# (`saddle_sides`: 0 A, 1 B; A and B means it separates the basins). `edge_stop` says how the
# tracking ended (`flag_meanings`).

# %%
es = xr.open_dataset(EDGE_FILE, group="edge", engine="h5netcdf")
E_PAR = es.attrs.get("axes_json") and json.loads(es.attrs["axes_json"])[0]["dimension"]
stops = dict(zip(es.edge_stop.attrs["flag_values"].tolist(),
                 es.edge_stop.attrs["flag_meanings"].split()))
print(f"{es.sizes[E_PAR]} values of {E_PAR}; {es.sizes['round']} rounds of {es.attrs['dt']:g} s")
for v in es[E_PAR].values:
    p = es.sel({E_PAR: v})
    n = int(p.rounds_run)
    line = f"{E_PAR} = {v:g}: {stops[int(p.edge_stop)]}, {n} rounds"
    if n > 0:
        line += (f", separation rate {float(p.separation_rate):+.3f} 1/s, closest return "
                 f"{float(p.return_distance.min()):.2g}")
    if int(p.saddle_found) == 1:
        line += (f"; saddle p{int(p.saddle_crossings)}, |mu|max "
                 f"{float(p.saddle_max_multiplier):.4f}, sides {p.saddle_sides.values.tolist()}")
    print(line)

# %%
edge_fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
edge_lines = []
for v in es[E_PAR].values:
    p = es.sel({E_PAR: v})
    n = int(p.rounds_run)
    if n > 0:
        t = np.cumsum(np.r_[0.0, p.round_step.values[:n]])
        (line,) = ax.semilogy(t[1:], p.separation.values[:n], marker="o",
                              label=f"{E_PAR} = {v:g}")
        edge_lines.append(line)
ax.axhline(float(es.attrs["width"]), color="0.5", ls=":", label="bisection width")
ax.set_xlabel("time along the edge trajectory [s]")
ax.set_ylabel("separation of the pair after a round (scaled)")
ax.legend(fontsize="small")
plt.show()

# %% [markdown]
# ## Checks
#
# The map's regime is the two flags (`regime = stick_slip + 2 bit_bounce`) and its shares sum to 1;
# `x_range = x_max − x_min`; the severity is finite and non-negative where there is a result. Each
# catalogue's `points` count its labels, and with the uncatalogued starts they are all the good
# starts; the fractions (per value) plus the uncatalogued share sum to 1. The figures' axes are
# labelled.

# %%
# map
assert n_ok > 0
assert abs(sum(shares.values()) - 1.0) < 1e-12, shares
ss, bb = mp.stick_slip.values[ok], mp.bit_bounce.values[ok]
assert set(np.unique(ss)) <= {0.0, 1.0} and set(np.unique(bb)) <= {0.0, 1.0}
assert np.array_equal(regime[ok], ss + 2 * bb)
assert np.allclose(mp.x_range.values[ok], (mp.x_max - mp.x_min).values[ok], rtol=1e-12, atol=0)
assert np.isfinite(flat).all() and (flat >= 0).all()
assert len(sev_lines) == len(ROWS) and any(np.isfinite(ln.get_ydata()).any() for ln in sev_lines)

# basins
n_b_ok = int(b_ok.sum())
assert n_b_ok > 0 and 1 <= n_held <= n_att
assert set(np.unique(b_labels[b_ok])) <= set(range(n_held)) | {-2}
assert (b_labels[~b_ok] == -1).all()
b_points = bcat.points.values[:n_held].astype(int)
assert all(b_points[e] == int((b_labels == e).sum()) for e in range(n_held))
assert b_points.sum() + int((b_ok & (b_labels == -2)).sum()) == n_b_ok
b_share = bcat.fraction.values[:n_held]
assert np.allclose(b_share, b_points / n_b_ok)
assert abs(b_share.sum() + (b_ok & (b_labels == -2)).sum() / n_b_ok - 1.0) < 1e-9
if exact:
    assert zero_label == int(bs.attractor.fillna(-1).sel({B0: 0.0, B1: 0.0}))

# fractions
f_labels = fs.attractor.fillna(-1).astype(int).values        # (parameter, sample)
f_ok = fs.ok.values
assert f_ok.any() and 1 <= f_held <= f_n_att and frac.dims == (PAR, "attractor")
f_points = fcat.points.values[:f_held].astype(int)
assert all(f_points[e] == int((f_labels == e).sum()) for e in range(f_held))
for i in range(fs.sizes[PAR]):
    good = f_ok[i]
    if good.any():
        missing = (f_labels[i][good] == -2).mean()
        assert abs(float(frac.isel({PAR: i}).sum()) + missing - 1.0) < 1e-9, i
        for e in range(f_held):
            assert abs(float(frac[i, e]) - (f_labels[i][good] == e).mean()) < 1e-12, (i, e)
    else:
        assert float(frac.isel({PAR: i}).sum()) == 0.0
assert len(frac_lines) == len(DOMINANT) >= 1

# edge
ran = es.rounds_run.values > 0
assert (es.edge_stop.values >= 0).all() and ran.any()
for v in es[E_PAR].values[ran]:
    p = es.sel({E_PAR: v})
    n = int(p.rounds_run)
    assert (p.width.values[:n] < float(es.attrs["width"])).all()        # bisected to --width
    assert (p.separation.values[:n] > p.width.values[:n]).all()         # and the pair separates
    assert np.isnan(p.width.values[n:]).all()
assert len(edge_lines) == int(ran.sum())

# figures
for fig_ in (map_fig, basins_fig, fractions_fig, edge_fig):
    main = fig_.axes[0]
    assert main.get_xlabel() and main.get_ylabel(), fig_
assert all(a.get_xlabel() and a.get_ylabel() for a in (fig.axes[0], frac_fig.axes[0]))
print("all checks passed")

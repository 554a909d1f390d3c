#!/usr/bin/env python3
"""Draws the paper's Figures 1-10 (DESIGN 7) from the output of `biasreg run`.

usage: make_figures.py RESULTS_DIR [--out FIG_DIR] [--format png]

  fig01_trajectories            the targets' paths, radar at the origin
  fig02..  moments_<scenario>   mean and covariance of the systematic error:
                                Monte Carlo against the model given the truth
                                (M1-M2) and the conditional model (M3-M4)
  fig05..  estimates_<scenario> mean bias estimate per step, +-1 std band, truth
  fig08..  rmse_<scenario>      RMSE per step (log axis) with the sqrt(CRLB) bound
  then     nees_<scenario>      NEES per step with the 95 % chi-square band
  and, if the run had a [sweep]: sweep_efficiency, sweep_nees
Numbering follows the paper for three scenarios (2-4, 5-7, 8-10).

A run of the general form (DESIGN 8) gets instead, per scenario:
  geometry_<scenario>           radar sites, true tracks, which targets the references report
  errors_<scenario>             RMSE per parameter over time against the sqrt(CRLB) bound (G4)
  radars_<scenario>             each radar's biases: final RMSE / sqrt(CRLB) by estimator
  nees_<scenario>               NEES over time with its 95 % band (dof = estimated biases)
and, if the run had a [sweep]: sweep_efficiency (per parameter), sweep_nees

Units on the axes: metres, angles in mrad, range gain in m/km, time in s; on
the earth ([world] frame = "wgs84", DESIGN A) the geometry is a map (east and
north in km on the centre's plane) and the errors are in the units ATC reads:
range bias m, azimuth bias deg, gain m/NM, time bias s.  NEES is drawn on a
linear axis cut at a few times its expected value; a line that leaves the top
says so in the legend, with its largest value.

`figures(RESULTS_DIR)` returns the (name, matplotlib figure) pairs without
saving them, for a test to read.
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import FuncFormatter  # noqa: E402
import numpy as np  # noqa: E402

DPI = 100

# Estimators are told apart by line style and marker as well as colour:
# 4 styles and 7 markers give 28 distinct pairs.
LINESTYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "D", "v", "x", "P")
HATCHES = ("", "//", "..", "xx", "\\\\", "oo", "--", "++", "||", "**", "//..", "\\\\oo")

# Each estimated bias on an axis: (factor from the SI value in the CSV, unit).
FLAT_UNITS = {"range_bias": (1.0, "m"), "bearing_bias": (1e3, "mrad"),
              "azimuth_bias": (1e3, "mrad"), "range_gain": (1e3, "m/km"), "time_bias": (1.0, "s")}
EARTH_UNITS = {"range_bias": (1.0, "m"), "azimuth_bias": (180.0 / np.pi, "deg"),
               "bearing_bias": (180.0 / np.pi, "deg"), "range_gain": (1852.0, "m/NM"),
               "time_bias": (1.0, "s")}
# A swept config key by the unit its name ends in (bearing_bias_rad, gps.sigma_m,
# outlier_fraction): (suffix, factor, unit, whether the suffix is a unit to drop).
KEY_UNITS = (("_radps", 1e3, "mrad/s", True), ("_rad", 1e3, "mrad", True),
             ("_deg", 1.0, "deg", True), ("_mps", 1.0, "m/s", True), ("_m", 1.0, "m", True),
             ("_s", 1.0, "s", True), ("_fraction", 100.0, "%", False))

BOUND = r"$\sqrt{\mathrm{CRLB}}$ bound"
RATIO = r"RMSE / $\sqrt{\mathrm{CRLB}}$ (ratio, 1 = at the bound)"
NEES_LABEL = "NEES, mean over trials (dimensionless)"


def read_csv(path):
    return np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")


def by_estimator(table):
    names = list(dict.fromkeys(table["estimator"].tolist()))
    return [(name, table[table["estimator"] == name]) for name in names]


def look(index, points=10, count=1):
    """Line keywords of the index-th estimator. Thicker lines go under thinner
    ones and markers are staggered, so two estimators with the same curve both
    show."""
    every = max(1, points // 8)
    return dict(color=f"C{index % 10}", ls=LINESTYLES[index % len(LINESTYLES)],
                marker=MARKERS[index % len(MARKERS)], ms=max(3.5, 7.0 - index), mfc="none", mew=1.2,
                markevery=((index * max(1, every // max(1, count))) % every, every),
                lw=max(1.0, 2.6 - 0.4 * index), alpha=0.9, zorder=3 + index)


def plain_log(ax, axis="y"):
    """A log axis with plain numbers (0.2, 5, 20) instead of powers of ten;
    one that spans less than a decade gets a number at every tick."""
    if axis == "y":
        ax.set_yscale("log")
        scale, limits, labelled = ax.yaxis, ax.get_ylim, (2, 3, 5)
    else:  # wider labels side by side: fewer of them
        ax.set_xscale("log")
        scale, limits, labelled = ax.xaxis, ax.get_xlim, (2, 5)

    def minor(v, _):
        lo, hi = sorted(limits())
        narrow = lo > 0 and hi / lo < 10.0
        return f"{v:g}" if v > 0 and (narrow or round(v / 10 ** np.floor(np.log10(v))) in labelled) else ""

    scale.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    scale.set_minor_formatter(FuncFormatter(minor))


def unit_of(parameter, earth):
    return (EARTH_UNITS if earth else FLAT_UNITS).get(parameter, (1.0, "SI unit"))


def words(parameter):
    return parameter.replace("_", " ")


def swept(parameter, values):
    """(factor, axis label) of a swept config key such as radar[0].bearing_bias_rad;
    distances beyond 5 km in km."""
    key = parameter.split(".")[-1]
    owner = parameter[: -len(key) - 1] if "." in parameter else ""
    for suffix, factor, unit, drop in KEY_UNITS:
        if key.endswith(suffix):
            name = words(key[: -len(suffix)] if drop else key)
            if unit == "m" and np.nanmax(np.abs(values)) > 5e3:
                factor, unit = 1e-3, "km"
            return factor, f"{owner} {name} ({unit})".strip()
    return 1.0, f"{parameter} (as in the config)"


def chi2_band(trials, dof=2, z=1.959964):
    """95 % band of the trial-averaged NEES: chi2(dof*M)/M, Wilson-Hilferty."""
    k = dof * trials
    lo = k * (1 - 2 / (9 * k) - z * np.sqrt(2 / (9 * k))) ** 3 / trials
    hi = k * (1 - 2 / (9 * k) + z * np.sqrt(2 / (9 * k))) ** 3 / trials
    return lo, hi


def draw_nees(ax, lines, trials, dof):
    """NEES lines [(label, x, nees)] on a linear axis with the 95 % band shaded.
    The axis stops at about three times the expected value; a line above it
    says so in its label."""
    lo, hi = chi2_band(trials, dof)
    lines = [(label, np.asarray(x, float), np.asarray(y, float)) for label, x, y in lines]
    lines = [line for line in lines if np.any(np.isfinite(line[2]))]
    xs = np.concatenate([x for _, x, _ in lines]) if lines else np.array([0.0, 1.0])
    peaks = [np.nanmax(y) for _, _, y in lines]
    top = max(1.25 * hi, min(max(3.0 * dof, 1.5 * hi), 1.1 * max(peaks + [hi])))
    ax.fill_between([np.nanmin(xs), np.nanmax(xs)], lo, hi, color="0.6", alpha=0.35, lw=0,
                    zorder=1, label=f"95 % chi-square band ({trials} trials)")
    ax.axhline(dof, color="k", ls="-", lw=0.8, zorder=2, label=f"consistent: NEES = {dof}")
    n = max([len(x) for _, x, _ in lines] + [1])
    for i, ((label, x, y), peak) in enumerate(zip(lines, peaks)):
        if peak > top:
            label += f" (off the top, up to {peak:.3g})"
        ax.plot(x, y, label=label, **look(i, n, len(lines)))
    ax.set_ylim(0.0, top)
    ax.set_ylabel(NEES_LABEL)


def legend_beside(ax, fontsize=7):
    """A legend of many estimators right of the panel, clear of the data."""
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)


def legend_below(ax, fontsize=7, ncol=2):
    ax.legend(fontsize=fontsize, ncol=ncol, loc="upper center", bbox_to_anchor=(0.5, -0.16))


def figure_trajectories(results, scenarios):
    fig, ax = plt.subplots(figsize=(6, 5))
    for i, s in enumerate(scenarios):
        t = read_csv(os.path.join(results, s["name"], "trajectory.csv"))
        ax.plot(t["x_m"], t["y_m"], "-", color=f"C{i}", label=f"{s['name']} target")
        ax.plot(t["x_m"][0], t["y_m"][0], "o", color=f"C{i}")
    ax.plot(0, 0, "k^", markersize=10, label="radar site")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Figure 1: target trajectories (dots: start)")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def step_label(results, name):
    t = read_csv(os.path.join(results, name, "trajectory.csv"))["time_s"].astype(float)
    period = t[1] - t[0] if len(t) > 1 else 1.0
    return f"step k (scans, {period:g} s apart)"


def figure_moments(results, name, number):
    """Monte Carlo (circles) against the model given the truth (wide line in the
    component's colour) and the conditional model (thin dashed black line); the
    legend names the sources once and the components by colour."""
    m = read_csv(os.path.join(results, name, "moments.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.0))
    panels = ((axes[0], "mean", "mean", "M1", "M3", (("x", "C0"), ("y", "C1"))),
              (axes[1], "cov", "covariance", "M2", "M4", (("xx", "C0"), ("xy", "C2"), ("yy", "C1"))))
    for ax, column, moment, model, conditional, components in panels:
        for comp, c in components:
            ax.plot(m["step"], m[f"mc_{column}_{comp}"], "o", ms=4, mfc="none", color=c, zorder=4)
            ax.plot(m["step"], m[f"model_{column}_{comp}"], "-", lw=3, alpha=0.5, color=c, zorder=2)
            ax.plot(m["step"], m[f"cond_{column}_{comp}"], "--", lw=1.1, color="k", zorder=3)
        handles = [Line2D([], [], marker="o", ls="none", mfc="none", color="0.3", label="Monte Carlo"),
                   Line2D([], [], ls="-", lw=3, alpha=0.5, color="0.3", label=f"model ({moment}, {model})"),
                   Line2D([], [], ls="--", lw=1.1, color="k",
                          label=f"conditional model ({moment}, {conditional})")]
        handles += [Patch(color=c, alpha=0.7, label=f"{comp} component") for comp, c in components]
        ax.legend(handles=handles, fontsize=7.5, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.14))
        ax.set_xlabel(step_label(results, name))
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"Figure {number}(a): mean of the systematic error, {name}")
    axes[0].set_ylabel("mean systematic error (m)")
    axes[1].set_title(f"Figure {number}(b): covariance of the systematic error, {name}")
    axes[1].set_ylabel("covariance of the systematic error (m²)")
    fig.suptitle("systematic error: the converted report minus the true position. model: averaged "
                 "over the radar noise given the truth; conditional model: given the measurement, "
                 "averaged over the trials", fontsize=8, y=0.995)
    return fig


def figure_estimates(results, name, number, truth):
    e = read_csv(os.path.join(results, name, "estimates.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    groups = by_estimator(e)
    for col, (quantity, label, factor, unit) in enumerate(
        (("range_bias_m", "range", 1.0, "m"), ("bearing_bias_rad", "bearing", 1e3, "mrad"))
    ):
        ax = axes[col]
        for i, (est, rows) in enumerate(groups):
            mean = factor * rows[f"mean_{quantity}"]
            std = factor * rows[f"std_{quantity}"]
            style = look(i, len(rows), len(groups))
            ax.plot(rows["step"], mean, label=f"{est}, mean over trials", **style)
            ax.fill_between(rows["step"], mean - std, mean + std, color=style["color"], alpha=0.15,
                            lw=0, label=f"{est}, $\\pm$1 std over trials")
        ax.axhline(factor * truth[col], color="k", ls="-", lw=1, zorder=10, label="truth")
        ax.set_title(f"Figure {number}({'ab'[col]}): {label} bias estimate, {name}")
        ax.set_xlabel(step_label(results, name))
        ax.set_ylabel(f"{label} bias estimate ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def figure_rmse(results, name, number):
    r = read_csv(os.path.join(results, name, "rmse.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    groups = by_estimator(r)
    for col, (quantity, label, factor, unit) in enumerate(
        (("range_m", "range", 1.0, "m"), ("bearing_rad", "bearing", 1e3, "mrad"))
    ):
        ax = axes[col]
        for i, (est, rows) in enumerate(groups):
            ax.plot(rows["step"], factor * rows[f"rmse_{quantity}"], label=est,
                    **look(i, len(rows), len(groups)))
        first = groups[0][1]
        ax.plot(first["step"], factor * first[f"crlb_sqrt_{quantity}"], "k--", lw=1.3, zorder=20,
                label=BOUND)
        plain_log(ax)
        ax.set_title(f"Figure {number}({'ab'[col]}): {label} bias RMSE, {name}")
        ax.set_xlabel(step_label(results, name))
        ax.set_ylabel(f"RMSE of the {label} bias ({unit})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def figure_nees(results, name, number, trials):
    r = read_csv(os.path.join(results, name, "rmse.csv"))
    if "nees" not in r.dtype.names:
        return None
    fig, ax = plt.subplots(figsize=(7, 4.5))
    draw_nees(ax, [(est, rows["step"], rows["nees"]) for est, rows in by_estimator(r)], trials, 2)
    ax.set_title(f"Figure {number}: NEES of the bias estimate, {name}")
    ax.set_xlabel(step_label(results, name))
    ax.grid(True, alpha=0.3)
    legend_beside(ax, 8)
    return fig


def figures_sweep(results, summary):
    path = os.path.join(results, "sweep.csv")
    if not os.path.exists(path):
        return
    s = read_csv(path)
    scenarios = list(dict.fromkeys(s["scenario"].tolist()))
    estimators = list(dict.fromkeys(s["estimator"].tolist()))
    trials = {sc["name"]: sc["trials"] for sc in summary["scenarios"]}
    values_all = s["value"].astype(float)
    factor, xlabel = swept(summary.get("sweep", {}).get("parameter", "swept value"), values_all)
    log_x = bool(np.all(values_all > 0))

    fig, axes = plt.subplots(2, len(scenarios), figsize=(4.8 * len(scenarios), 8.0), squeeze=False,
                             constrained_layout=True)
    for row, (column, label) in enumerate((("efficiency_range", "range"),
                                           ("efficiency_bearing", "bearing"))):
        for col, scenario in enumerate(scenarios):
            ax = axes[row][col]
            for i, est in enumerate(estimators):
                sel = (s["scenario"] == scenario) & (s["estimator"] == est)
                values = s[column][sel].astype(float)
                if np.all(np.isnan(values)):
                    continue
                ax.plot(factor * values_all[sel], values, label=est, **look(i, 1, len(estimators)))
            plain_log(ax)
            if log_x:
                plain_log(ax, "x")
            ax.axhline(1.0, color="k", ls="-", lw=0.8, label=BOUND)
            ax.set_title(f"{scenario}: {label} bias efficiency")
            ax.set_xlabel(xlabel)
            ax.set_ylabel(f"{label} " + RATIO)
            ax.grid(True, which="both", alpha=0.3)
    legend_beside(axes[0][-1])
    yield "sweep_efficiency", fig

    fig, axes = plt.subplots(1, len(scenarios), figsize=(max(7.0, 4.8 * len(scenarios)), 4.5), squeeze=False,
                             constrained_layout=True)
    for col, scenario in enumerate(scenarios):
        ax = axes[0][col]
        lines = []
        for est in estimators:
            sel = (s["scenario"] == scenario) & (s["estimator"] == est)
            lines.append((est, factor * values_all[sel], s["final_nees"][sel]))
        draw_nees(ax, lines, trials.get(scenario, 1), 2)
        if log_x:
            plain_log(ax, "x")
        ax.set_title(f"{scenario}: final NEES")
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
        legend_below(ax)
    yield "sweep_nees", fig


def figures_general_sweep(results, summary):
    """sweep_efficiency: RMSE / sqrt(CRLB) per parameter against the swept value,
    one panel per (scenario, parameter); sweep_nees: final NEES per scenario."""
    path = os.path.join(results, "sweep.csv")
    if not os.path.exists(path):
        return
    s = read_csv(path)
    earth = "world" in summary
    trials = {sc["name"]: sc["trials"] for sc in summary["scenarios"]}
    scenarios = list(dict.fromkeys(s["scenario"].tolist()))
    estimators = list(dict.fromkeys(s["estimator"].tolist()))
    values_all = s["value"].astype(float)
    factor, xlabel = swept(summary.get("sweep", {}).get("parameter", "swept value"), values_all)
    log_x = bool(np.all(values_all > 0))
    panels = []
    for scenario in scenarios:
        rows = s[s["scenario"] == scenario]
        for key in dict.fromkeys(zip(rows["radar"].tolist(), rows["parameter"].tolist())):
            panels.append((scenario, key))
    cols = min(4, len(panels))
    nrows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False,
                             constrained_layout=True)
    for p, (scenario, (radar, name)) in enumerate(panels):
        ax = axes[p // cols][p % cols]
        for i, est in enumerate(estimators):
            sel = (s["scenario"] == scenario) & (s["estimator"] == est) & (s["radar"] == radar) & (
                s["parameter"] == name)
            values = s["efficiency"][sel].astype(float)
            if values.size == 0 or np.all(np.isnan(values)):
                continue
            ax.plot(factor * values_all[sel], values, label=est, **look(i, 1, len(estimators)))
        ax.axhline(1.0, color="k", ls="-", lw=0.8, label=BOUND)
        plain_log(ax)
        if log_x:
            plain_log(ax, "x")
        ax.set_title(f"{scenario}: {radar} {words(name)} ({unit_of(name, earth)[1]})", fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(RATIO, fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    for p in range(len(panels), nrows * cols):
        axes[p // cols][p % cols].axis("off")
    legend_beside(axes[0][-1])
    yield "sweep_efficiency", fig

    fig, axes = plt.subplots(1, len(scenarios), figsize=(max(7.0, 4.8 * len(scenarios)), 4.5), squeeze=False,
                             constrained_layout=True)
    for col, scenario in enumerate(scenarios):
        ax = axes[0][col]
        here = s["scenario"] == scenario
        dof = len(dict.fromkeys(zip(s["radar"][here].tolist(), s["parameter"][here].tolist())))
        lines = []
        for est in estimators:
            sel = here & (s["estimator"] == est)
            at = values_all[sel]
            _, first = np.unique(at, return_index=True)  # one row per value
            lines.append((est, factor * at[first], s["final_nees"][sel].astype(float)[first]))
        draw_nees(ax, lines, trials.get(scenario, 1), dof)
        if log_x:
            plain_log(ax, "x")
        ax.set_title(f"{scenario}: final NEES ({dof} estimated biases)")
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
        legend_below(ax)
    yield "sweep_nees", fig


def figure_geometry(results, summary, s, covered):
    radars = summary["radars"]
    name = s["name"]
    g = read_csv(os.path.join(results, name, "geometry.csv"))
    targets = [t["name"] for t in s["targets"]]
    many = len(targets) > 20  # traffic (DESIGN T7): a map of tracks, no legend per aircraft
    fig, ax = plt.subplots(figsize=(8, 7) if many else (6.5, 5.5))
    for i, target in enumerate(targets):
        rows = g[g["target"] == target]
        if len(rows) == 0:
            continue
        if many:
            ax.plot(rows["x_m"] / 1e3, rows["y_m"] / 1e3, "-", color="C0", lw=0.5, alpha=0.5,
                    label="true tracks" if i == 0 else None)
            continue
        reported = "*" in covered or target in covered
        ax.plot(rows["x_m"] / 1e3, rows["y_m"] / 1e3, "-" if reported else "--", color=f"C{i}",
                label=f"{target}" + (" (reference reports it)" if reported else " (radar only)"))
        ax.plot(rows["x_m"][0] / 1e3, rows["y_m"][0] / 1e3, "o", color=f"C{i}")
    for k, r in enumerate(radars):
        ax.plot(r["site_m"][0] / 1e3, r["site_m"][1] / 1e3, "k^", markersize=10,
                label="radar site" if k == 0 else None)
        ax.annotate(r["name"], (r["site_m"][0] / 1e3, r["site_m"][1] / 1e3),
                    textcoords="offset points", xytext=(6, 6), fontsize=8, zorder=30,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.75, lw=0))
        if "max_range_m" in r:  # T1: its slant range limit, drawn as a ground circle
            a = np.linspace(0.0, 2.0 * np.pi, 181)
            radius = r["max_range_m"] / 1e3
            ax.plot(r["site_m"][0] / 1e3 + radius * np.cos(a),
                    r["site_m"][1] / 1e3 + radius * np.sin(a), ":", color="0.5", lw=0.8,
                    label="radar coverage (max_range_m)" if k == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    if "world" in summary:
        lat, lon = summary["world"]["centre_deg"]
        ax.plot(0.0, 0.0, "k+", markersize=12, label="map centre")
        ax.set_xlabel(f"east of {lat:.2f} N {lon:.2f} E (km, azimuthal equidistant)")
        ax.set_ylabel("north (km)")
    else:
        ax.set_xlabel("x (km)")
        ax.set_ylabel("y (km)")
    ax.set_title(f"{name}: radar sites and true tracks"
                 + (f" ({len(targets)} aircraft)" if many else " (dots: t = 0)"))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def figure_errors(e, name, earth):
    keys = list(dict.fromkeys(zip(e["radar"].tolist(), e["parameter"].tolist())))
    cols = min(4, len(keys))
    rows_n = (len(keys) + cols - 1) // cols
    fig, axes = plt.subplots(rows_n, cols, figsize=(3.9 * cols, 3.2 * rows_n), squeeze=False,
                             constrained_layout=True)
    estimators = list(dict.fromkeys(e["estimator"].tolist()))
    for n, (radar, parameter) in enumerate(keys):
        ax = axes[n // cols][n % cols]
        sel = (e["radar"] == radar) & (e["parameter"] == parameter)
        factor, unit = unit_of(parameter, earth)
        for i, est in enumerate(estimators):
            rows = e[sel & (e["estimator"] == est)]
            ax.plot(rows["time_s"], factor * rows["rmse"].astype(float), label=est,
                    **look(i, len(rows), len(estimators)))
        first = e[sel & (e["estimator"] == estimators[0])]
        bound = factor * first["crlb_sqrt"].astype(float)
        bound[~np.isfinite(bound)] = np.nan  # still singular: no bound yet
        ax.plot(first["time_s"], bound, "k--", lw=1.3, zorder=20, label=BOUND)
        plain_log(ax)
        ax.set_title(f"{radar}: {words(parameter)}", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"RMSE ({unit})")
        ax.grid(True, which="both", alpha=0.3)
    for n in range(len(keys), rows_n * cols):
        axes[n // cols][n % cols].axis("off")
    legend_beside(axes[0][-1])
    fig.suptitle(f"{name}: RMSE of each estimated bias over the trials, against the bound")
    return fig


def figure_radars(e, s):
    keys = list(dict.fromkeys(zip(e["radar"].tolist(), e["parameter"].tolist())))
    estimators = list(dict.fromkeys(e["estimator"].tolist()))
    last = e[e["time_s"].astype(float) == e["time_s"].astype(float).max()]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(keys) + 2.0), 4.8),
                           constrained_layout=True)
    width = 0.8 / max(1, len(estimators))
    for i, est in enumerate(estimators):
        ratio = []
        for radar, parameter in keys:
            row = last[(last["radar"] == radar) & (last["parameter"] == parameter)
                       & (last["estimator"] == est)]
            bound = float(row["crlb_sqrt"][0]) if len(row) else float("nan")
            ratio.append(float(row["rmse"][0]) / bound if len(row) and bound > 0 else np.nan)
        ax.bar(np.arange(len(keys)) + (i - 0.5 * (len(estimators) - 1)) * width, ratio, width,
               color=f"C{i % 10}", hatch=HATCHES[i % len(HATCHES)], edgecolor="k", lw=0.5,
               label=est)
    ax.axhline(1.0, color="k", ls="--", lw=1, label=BOUND)
    ax.set_xticks(np.arange(len(keys)))
    ax.set_xticklabels([f"{radar}\n{words(parameter)}" for radar, parameter in keys], fontsize=7,
                       rotation=90)
    ax.set_xlabel("radar and estimated bias")
    ax.set_ylabel("final " + RATIO)
    ax.set_title(f"{s['name']}: registration per radar at t = {float(last['time_s'][0]):g} s "
                 f"({s['trials']} trials)")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def figures_general(results, summary):
    earth = "world" in summary
    covered = set()
    for ref in summary["references"]:
        covered.update(ref["targets"] or ["*"])
    for s in summary["scenarios"]:
        name = s["name"]
        yield f"geometry_{name}", figure_geometry(results, summary, s, covered)
        e = read_csv(os.path.join(results, name, "errors.csv"))
        yield f"errors_{name}", figure_errors(e, name, earth)
        yield f"radars_{name}", figure_radars(e, s)

        nees = read_csv(os.path.join(results, name, "nees.csv"))
        dof = len(dict.fromkeys(zip(e["radar"].tolist(), e["parameter"].tolist())))
        fig, ax = plt.subplots(figsize=(7, 4.5))
        draw_nees(ax, [(est, rows["time_s"], rows["nees"]) for est, rows in by_estimator(nees)],
                  s["trials"], dof)
        ax.set_title(f"{name}: NEES over the {dof} estimated biases")
        ax.set_xlabel("time (s)")
        ax.grid(True, alpha=0.3)
        legend_beside(ax, 8)
        yield f"nees_{name}", fig


def figures_paper(results, summary):
    scenarios = summary["scenarios"]
    truth = summary.get("true_bias", [15.0, 0.3])
    n = len(scenarios)
    yield "fig01_trajectories", figure_trajectories(results, scenarios)
    for i, s in enumerate(scenarios):
        name = s["name"]
        yield f"fig{2 + i:02d}_moments_{name}", figure_moments(results, name, 2 + i)
        yield f"fig{2 + n + i:02d}_estimates_{name}", figure_estimates(results, name, 2 + n + i, truth)
        yield f"fig{2 + 2 * n + i:02d}_rmse_{name}", figure_rmse(results, name, 2 + 2 * n + i)
        fig = figure_nees(results, name, 2 + 3 * n + i, s["trials"])
        if fig is not None:
            yield f"fig{2 + 3 * n + i:02d}_nees_{name}", fig
    yield from figures_sweep(results, summary)


def figures(results):
    """Every figure of a run folder as (name, figure), nothing saved."""
    summary = json.load(open(os.path.join(results, "summary.json")))
    if summary.get("form") == "general":
        return list(figures_general(results, summary)) + list(figures_general_sweep(results, summary))
    return list(figures_paper(results, summary))


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", help="directory written by `biasreg run`")
    parser.add_argument("--out", help="figure directory (default: RESULTS/figures)")
    parser.add_argument("--format", default="png", help="image format (default png)")
    args = parser.parse_args(argv)
    summary_path = os.path.join(args.results, "summary.json")
    if not os.path.exists(summary_path):
        print(f"make_figures: {summary_path}: not found (run `biasreg run` first)", file=sys.stderr)
        return 2
    out = args.out or os.path.join(args.results, "figures")
    os.makedirs(out, exist_ok=True)
    for stem, fig in figures(args.results):
        path = os.path.join(out, f"{stem}.{args.format}")
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
        plt.close(fig)
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

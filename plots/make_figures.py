#!/usr/bin/env python3
"""Draws the paper's Figures 1-10 (DESIGN 7) from the output of `biasreg run`.

usage: make_figures.py RESULTS_DIR [--out FIG_DIR] [--format png]

  fig01_trajectories            the targets' paths, radar at the origin
  fig02..  moments_<scenario>   Monte-Carlo vs model (M1-M2) vs conditional (M3-M4)
                                mean and covariance of the systematic error
  fig05..  estimates_<scenario> mean bias estimate per step, +-1 sigma band, truth
  fig08..  rmse_<scenario>      RMSE per step (log axis) with sqrt(CRLB)
  then     nees_<scenario>      NEES per step with the 95 % chi-square band
  and, if the run had a [sweep]: sweep_efficiency, sweep_nees
Numbering follows the paper for three scenarios (2-4, 5-7, 8-10).

A run of the general form (DESIGN 8) gets instead, per scenario:
  geometry_<scenario>           radar sites, true tracks, which targets the references report
  errors_<scenario>             RMSE per parameter over time against sqrt(G4)
  radars_<scenario>             each radar's biases: final RMSE / sqrt(G4) by estimator
  nees_<scenario>               NEES over time with its 95 % band (dof = estimated biases)
and, if the run had a [sweep]: sweep_efficiency (per parameter), sweep_nees
On the earth ([world] frame = "wgs84", DESIGN A) the geometry is a map (east
and north in km on the centre's plane) and the errors are in the units ATC
reads: range bias m, azimuth bias deg, gain m/NM, time bias s.
"""
import argparse
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LINESTYLES = ("-", "--", "-.", ":")

# On the earth, each bias in the unit users read: (factor from SI, unit).
EARTH_UNITS = {"range_bias": (1.0, "m"), "azimuth_bias": (180.0 / np.pi, "deg"),
               "range_gain": (1852.0, "m/NM"), "time_bias": (1.0, "s")}


def read_csv(path):
    return np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")


def by_estimator(table):
    names = list(dict.fromkeys(table["estimator"].tolist()))
    return [(name, table[table["estimator"] == name]) for name in names]


def color(name, index):
    """Estimators keep their colour across figures by their position in the config."""
    return f"C{index % 10}"


def style(index):
    return LINESTYLES[(index // 10) % len(LINESTYLES)] if index >= 10 else LINESTYLES[index % 2]


def save(fig, out_dir, stem, fmt, written):
    path = os.path.join(out_dir, f"{stem}.{fmt}")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    written.append(path)


def chi2_band(trials, dof=2, z=1.959964):
    """95 % band of the trial-averaged NEES: chi2(dof*M)/M, Wilson-Hilferty."""
    k = dof * trials
    lo = k * (1 - 2 / (9 * k) - z * np.sqrt(2 / (9 * k))) ** 3 / trials
    hi = k * (1 - 2 / (9 * k) + z * np.sqrt(2 / (9 * k))) ** 3 / trials
    return lo, hi


def figure_trajectories(results, scenarios, out, fmt, written):
    fig, ax = plt.subplots(figsize=(6, 5))
    for i, s in enumerate(scenarios):
        t = read_csv(os.path.join(results, s["name"], "trajectory.csv"))
        ax.plot(t["x_m"], t["y_m"], "-", color=f"C{i}", label=s["name"])
        ax.plot(t["x_m"][0], t["y_m"][0], "o", color=f"C{i}")
    ax.plot(0, 0, "k^", markersize=10, label="radar")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Figure 1: target trajectories (o: start)")
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend()
    save(fig, out, "fig01_trajectories", fmt, written)


def figure_moments(results, name, number, out, fmt, written):
    m = read_csv(os.path.join(results, name, "moments.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for comp, c in (("x", "C0"), ("y", "C1")):
        axes[0].plot(m["step"], m[f"mc_mean_{comp}"], "o", ms=3, color=c, label=f"Monte Carlo {comp}")
        axes[0].plot(m["step"], m[f"model_mean_{comp}"], "-", color=c, label=f"model M1 {comp}")
        axes[0].plot(m["step"], m[f"cond_mean_{comp}"], "--", color=c, label=f"conditional M3 {comp}")
    axes[0].set_title(f"Figure {number}(a): mean of the systematic error, {name}")
    axes[0].set_ylabel("mean error (m)")
    for comp, c in (("xx", "C0"), ("xy", "C2"), ("yy", "C1")):
        axes[1].plot(m["step"], m[f"mc_cov_{comp}"], "o", ms=3, color=c, label=f"Monte Carlo {comp}")
        axes[1].plot(m["step"], m[f"model_cov_{comp}"], "-", color=c, label=f"model M2 {comp}")
        axes[1].plot(m["step"], m[f"cond_cov_{comp}"], "--", color=c, label=f"conditional M4 {comp}")
    axes[1].set_title(f"Figure {number}(b): covariance of the systematic error, {name}")
    axes[1].set_ylabel("covariance (m$^2$)")
    for ax in axes:
        ax.set_xlabel("step")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    save(fig, out, f"fig{number:02d}_moments_{name}", fmt, written)


def figure_estimates(results, name, number, truth, out, fmt, written):
    e = read_csv(os.path.join(results, name, "estimates.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for col, (quantity, unit, true_value) in enumerate(
        (("range_bias_m", "m", truth[0]), ("bearing_bias_rad", "rad", truth[1]))
    ):
        ax = axes[col]
        for i, (est, rows) in enumerate(by_estimator(e)):
            mean, std = rows[f"mean_{quantity}"], rows[f"std_{quantity}"]
            ax.plot(rows["step"], mean, ls=style(i), color=color(est, i), label=f"{est} mean")
            ax.fill_between(rows["step"], mean - std, mean + std, color=color(est, i), alpha=0.2,
                            label=f"{est} $\\pm1\\sigma$")
        ax.axhline(true_value, color="k", ls=":", label="true value")
        label = "range" if col == 0 else "bearing"
        ax.set_title(f"Figure {number}({'ab'[col]}): {label} bias estimate, {name}")
        ax.set_xlabel("step")
        ax.set_ylabel(f"{label} bias ({unit})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    save(fig, out, f"fig{number:02d}_estimates_{name}", fmt, written)


def figure_rmse(results, name, number, out, fmt, written):
    r = read_csv(os.path.join(results, name, "rmse.csv"))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    groups = by_estimator(r)
    for col, (quantity, unit) in enumerate((("range_m", "m"), ("bearing_rad", "rad"))):
        ax = axes[col]
        for i, (est, rows) in enumerate(groups):
            ax.semilogy(rows["step"], rows[f"rmse_{quantity}"], ls=style(i), color=color(est, i), label=est)
        first = groups[0][1]
        ax.semilogy(first["step"], first[f"crlb_sqrt_{quantity}"], "k--", label="$\\sqrt{CRLB}$")
        label = "range" if col == 0 else "bearing"
        ax.set_title(f"Figure {number}({'ab'[col]}): {label} bias RMSE, {name}")
        ax.set_xlabel("step")
        ax.set_ylabel(f"RMSE ({unit})")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    save(fig, out, f"fig{number:02d}_rmse_{name}", fmt, written)


def figure_nees(results, name, number, trials, out, fmt, written):
    r = read_csv(os.path.join(results, name, "rmse.csv"))
    if "nees" not in r.dtype.names:
        return
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (est, rows) in enumerate(by_estimator(r)):
        nees = rows["nees"].astype(float)
        if np.all(np.isnan(nees)):
            continue
        ax.semilogy(rows["step"], nees, ls=style(i), color=color(est, i), label=est)
    lo, hi = chi2_band(trials)
    ax.axhspan(lo, hi, color="0.8", alpha=0.6, label=f"95 % band (M={trials})")
    ax.axhline(2.0, color="k", ls=":", lw=1)
    ax.set_title(f"Figure {number}: NEES of the bias estimate, {name}")
    ax.set_xlabel("step")
    ax.set_ylabel("NEES (2 = consistent)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save(fig, out, f"fig{number:02d}_nees_{name}", fmt, written)


def figures_sweep(results, out, fmt, written):
    path = os.path.join(results, "sweep.csv")
    if not os.path.exists(path):
        return
    s = read_csv(path)
    scenarios = list(dict.fromkeys(s["scenario"].tolist()))
    estimators = list(dict.fromkeys(s["estimator"].tolist()))
    summary = json.load(open(os.path.join(results, "summary.json")))
    parameter = summary.get("sweep", {}).get("parameter", "swept value")
    for stem, columns, ylabel in (
        ("sweep_efficiency", ("efficiency_range", "efficiency_bearing"), "RMSE / $\\sqrt{CRLB}$"),
        ("sweep_nees", ("final_nees",), "final NEES"),
    ):
        fig, axes = plt.subplots(len(columns), len(scenarios), figsize=(4.8 * len(scenarios), 4.0 * len(columns)),
                                 squeeze=False, constrained_layout=True)
        values_all = s["value"].astype(float)
        log_x = bool(np.all(values_all > 0))
        for row, column in enumerate(columns):
            for col, scenario in enumerate(scenarios):
                ax = axes[row][col]
                for i, est in enumerate(estimators):
                    sel = (s["scenario"] == scenario) & (s["estimator"] == est)
                    values = s[column][sel].astype(float)
                    if np.all(np.isnan(values)):
                        continue
                    ax.plot(s["value"][sel], values, marker="o", ms=3, ls=style(i), color=color(est, i), label=est)
                ax.set_yscale("log")
                if log_x:
                    ax.set_xscale("log")
                ax.axhline(2.0 if column == "final_nees" else 1.0, color="k", ls=":", lw=1)
                ax.set_title(f"{scenario}: {column.replace('_', ' ')}")
                ax.set_xlabel(parameter)
                ax.set_ylabel(ylabel)
                ax.grid(True, which="both", alpha=0.3)
        axes[0][0].legend(fontsize=7)
        save(fig, out, stem, fmt, written)


def figures_general_sweep(results, summary, out, fmt, written):
    """sweep_efficiency: RMSE / sqrt(G4) per parameter against the swept value,
    one panel per (scenario, parameter); sweep_nees: final NEES per scenario."""
    path = os.path.join(results, "sweep.csv")
    if not os.path.exists(path):
        return
    s = read_csv(path)
    parameter = summary.get("sweep", {}).get("parameter", "swept value")
    scenarios = list(dict.fromkeys(s["scenario"].tolist()))
    estimators = list(dict.fromkeys(s["estimator"].tolist()))
    values_all = s["value"].astype(float)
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
            ax.plot(s["value"][sel], values, marker="o", ms=3, ls=style(i), color=color(est, i), label=est)
        ax.axhline(1.0, color="k", ls=":", lw=1)
        ax.set_yscale("log")
        if log_x:
            ax.set_xscale("log")
        ax.set_title(f"{scenario}: {radar} {name}", fontsize=9)
        ax.set_xlabel(parameter)
        ax.set_ylabel("RMSE / $\\sqrt{G4}$")
        ax.grid(True, which="both", alpha=0.3)
    for p in range(len(panels), nrows * cols):
        axes[p // cols][p % cols].axis("off")
    axes[0][0].legend(fontsize=7)
    save(fig, out, "sweep_efficiency", fmt, written)

    fig, axes = plt.subplots(1, len(scenarios), figsize=(4.8 * len(scenarios), 3.8), squeeze=False,
                             constrained_layout=True)
    for col, scenario in enumerate(scenarios):
        ax = axes[0][col]
        dof = sum(1 for _ in dict.fromkeys(zip(s["radar"][s["scenario"] == scenario].tolist(),
                                                  s["parameter"][s["scenario"] == scenario].tolist())))
        for i, est in enumerate(estimators):
            sel = (s["scenario"] == scenario) & (s["estimator"] == est)
            values, at = s["final_nees"][sel].astype(float), s["value"][sel].astype(float)
            _, first = np.unique(at, return_index=True)  # one row per value
            ax.plot(at[first], values[first], marker="o", ms=3, ls=style(i), color=color(est, i), label=est)
        ax.axhline(dof, color="k", ls=":", lw=1)
        ax.set_yscale("log")
        if log_x:
            ax.set_xscale("log")
        ax.set_title(f"{scenario}: final NEES (dof {dof})")
        ax.set_xlabel(parameter)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].legend(fontsize=7)
    save(fig, out, "sweep_nees", fmt, written)


def figures_general(results, summary, out, fmt, written):
    radars = summary["radars"]
    earth = "world" in summary
    covered = set()
    for ref in summary["references"]:
        covered.update(ref["targets"] or ["*"])
    for s in summary["scenarios"]:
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
                    label=f"{target}" + (" (reference)" if reported else " (radar only)"))
            ax.plot(rows["x_m"][0] / 1e3, rows["y_m"][0] / 1e3, "o", color=f"C{i}")
        for k, r in enumerate(radars):
            ax.plot(r["site_m"][0] / 1e3, r["site_m"][1] / 1e3, "k^", markersize=10)
            ax.annotate(r["name"], (r["site_m"][0] / 1e3, r["site_m"][1] / 1e3),
                        textcoords="offset points", xytext=(6, 6), fontsize=8)
            if "max_range_m" in r:  # T1: its slant range limit, drawn as a ground circle
                a = np.linspace(0.0, 2.0 * np.pi, 181)
                radius = r["max_range_m"] / 1e3
                ax.plot(r["site_m"][0] / 1e3 + radius * np.cos(a),
                        r["site_m"][1] / 1e3 + radius * np.sin(a), ":", color="0.5", lw=0.8,
                        label="max_range_m" if k == 0 else None)
        ax.set_aspect("equal", adjustable="datalim")
        if earth:
            lat, lon = summary["world"]["centre_deg"]
            ax.plot(0.0, 0.0, "k+", markersize=12)
            ax.set_xlabel(f"east of {lat:.2f} N {lon:.2f} E (km, azimuthal equidistant)")
            ax.set_ylabel("north (km)")
        else:
            ax.set_xlabel("x (km)")
            ax.set_ylabel("y (km)")
        ax.set_title(f"{name}: radar sites (triangles) and true tracks"
                     + (f" ({len(targets)} aircraft)" if many else " (dots: t = 0)"))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, out, f"geometry_{name}", fmt, written)

        e = read_csv(os.path.join(results, name, "errors.csv"))
        keys = list(dict.fromkeys(zip(e["radar"].tolist(), e["parameter"].tolist())))
        cols = min(4, len(keys))
        rows_n = (len(keys) + cols - 1) // cols
        fig, axes = plt.subplots(rows_n, cols, figsize=(3.8 * cols, 3.0 * rows_n), squeeze=False,
                                 constrained_layout=True)
        estimators = list(dict.fromkeys(e["estimator"].tolist()))
        for n, (radar, parameter) in enumerate(keys):
            ax = axes[n // cols][n % cols]
            sel = (e["radar"] == radar) & (e["parameter"] == parameter)
            factor, unit = EARTH_UNITS.get(parameter, (1.0, "")) if earth else (1.0, "")
            for i, est in enumerate(estimators):
                rows = e[sel & (e["estimator"] == est)]
                ax.semilogy(rows["time_s"], factor * rows["rmse"].astype(float), ls=style(i),
                            color=color(est, i), marker="o", ms=3, label=est)
            first = e[sel & (e["estimator"] == estimators[0])]
            ax.semilogy(first["time_s"], factor * first["crlb_sqrt"].astype(float), "k--",
                        label="$\\sqrt{G4}$")
            ax.set_title(f"{radar}: {parameter}" + (f" ({unit})" if unit else ""), fontsize=9)
            ax.set_xlabel("time (s)")
            ax.grid(True, which="both", alpha=0.3)
        for n in range(len(keys), rows_n * cols):
            axes[n // cols][n % cols].axis("off")
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{name}: RMSE per parameter against the bound")
        save(fig, out, f"errors_{name}", fmt, written)

        # Per radar: each estimated bias's final RMSE over sqrt(G4), by estimator.
        last = e[e["time_s"].astype(float) == e["time_s"].astype(float).max()]
        fig, ax = plt.subplots(figsize=(max(6.0, 0.55 * len(keys) + 2.0), 4.5),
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
                   color=color(est, i), label=est)
        ax.axhline(1.0, color="k", ls="--", lw=1, label="the bound")
        ax.set_xticks(np.arange(len(keys)))
        ax.set_xticklabels([f"{radar}\n{parameter}" for radar, parameter in keys], fontsize=7,
                           rotation=90)
        ax.set_ylabel("final RMSE / $\\sqrt{G4}$")
        ax.set_title(f"{name}: registration per radar at t = {float(last['time_s'][0]):g} s "
                     f"({s['trials']} trials)")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, out, f"radars_{name}", fmt, written)

        nees = read_csv(os.path.join(results, name, "nees.csv"))
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for i, (est, rows) in enumerate(by_estimator(nees)):
            ax.plot(rows["time_s"], rows["nees"].astype(float), ls=style(i), color=color(est, i),
                    marker="o", ms=3, label=est)
        dof = len(keys)
        lo, hi = chi2_band(s["trials"], dof=dof)
        ax.axhspan(lo, hi, color="0.8", alpha=0.6, label=f"95 % band (M={s['trials']})")
        ax.axhline(dof, color="k", ls=":", lw=1)
        ax.set_title(f"{name}: NEES over the {dof} estimated biases")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"NEES ({dof} = consistent)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, out, f"nees_{name}", fmt, written)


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
    summary = json.load(open(summary_path))
    out = args.out or os.path.join(args.results, "figures")
    os.makedirs(out, exist_ok=True)
    written = []
    if summary.get("form") == "general":
        figures_general(args.results, summary, out, args.format, written)
        figures_general_sweep(args.results, summary, out, args.format, written)
        for path in written:
            print(path)
        return 0
    scenarios = summary["scenarios"]
    truth = summary.get("true_bias", [15.0, 0.3])
    n = len(scenarios)
    figure_trajectories(args.results, scenarios, out, args.format, written)
    for i, s in enumerate(scenarios):
        figure_moments(args.results, s["name"], 2 + i, out, args.format, written)
        figure_estimates(args.results, s["name"], 2 + n + i, truth, out, args.format, written)
        figure_rmse(args.results, s["name"], 2 + 2 * n + i, out, args.format, written)
        figure_nees(args.results, s["name"], 2 + 3 * n + i, s["trials"], out, args.format, written)
    figures_sweep(args.results, out, args.format, written)
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/env python3
"""Draws each radar's residuals after registration (DESIGN D6) as maps.

usage: residual_map.py RESIDUALS.csv [--out FIG.png]

RESIDUALS.csv is what `biasreg estimate --config ... --residuals FILE.csv`
writes: per radar, azimuth sector and range band, the plots' mean residual
over its standard error (z).  Each radar gets two polar maps, range and
azimuth, sectors clockwise from north (the plane's bearing is drawn the same
way), bands outwards, each cell coloured by its z from -6 to 6.  Where the
model holds every cell is pale (|z| below about 3); an error the model lacks,
a bias that varies with azimuth or an eccentric antenna, paints sectors in a
pattern.  Prints, per radar, the largest |z| and its cell.
"""
import argparse
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

LIMIT = 6.0


def read(path):
    radars = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        for row in reader:
            radars.setdefault(row["radar"], []).append(row)
    if not radars:
        sys.exit(f"residual_map: {path}: no cells")
    return radars


def draw(ax, cells, column, title):
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.grid(False)
    mesh = None
    for c in cells:
        if not c[column]:
            continue
        z = float(c[column])
        t0, t1 = (math.radians(float(c[k])) for k in ("azimuth_from_deg", "azimuth_to_deg"))
        r0, r1 = float(c["range_from_km"]), float(c["range_to_km"])
        theta = np.array([[t0, t1], [t0, t1]])
        radius = np.array([[r0, r0], [r1, r1]])
        mesh = ax.pcolormesh(theta, radius, np.array([[z]]), cmap="RdBu_r", vmin=-LIMIT,
                             vmax=LIMIT, shading="flat")
    ax.grid(True, alpha=0.3)
    ax.set_title(title, fontsize=9)
    ax.tick_params(labelsize=7)
    return mesh


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("residuals")
    parser.add_argument("--out", default="residuals.png")
    args = parser.parse_args()
    radars = read(args.residuals)
    fig, axes = plt.subplots(2, len(radars), subplot_kw={"projection": "polar"},
                             figsize=(3.2 * len(radars), 6.4), squeeze=False)
    mesh = None
    for i, (name, cells) in enumerate(radars.items()):
        mesh = draw(axes[0][i], cells, "range_mean_z", f"{name}: range residual z") or mesh
        mesh = draw(axes[1][i], cells, "azimuth_mean_z", f"{name}: azimuth residual z") or mesh
        worst = max((c for c in cells for k in ("range_mean_z", "azimuth_mean_z") if c[k]),
                    key=lambda c: max(abs(float(c[k] or 0)) for k in ("range_mean_z",
                                                                         "azimuth_mean_z")))
        z = max(abs(float(worst[k] or 0)) for k in ("range_mean_z", "azimuth_mean_z"))
        print(f"{name}: largest |z| {z:.1f} at azimuth {worst['azimuth_from_deg']}-"
              f"{worst['azimuth_to_deg']} deg, range {worst['range_from_km']}-"
              f"{worst['range_to_km']} km")
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, shrink=0.6, label="mean / standard error")
    fig.savefig(args.out, dpi=110)
    print(f"residual_map: wrote {args.out}")


if __name__ == "__main__":
    main()

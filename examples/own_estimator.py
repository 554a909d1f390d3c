#!/usr/bin/env python3
"""An estimator of your own, in NumPy, scored by biasreg beside its own.

Runs the paper's config with `wnls` and `exact-ml` and a polar-domain
averaging estimator written here (the GPS fix converted to range and bearing,
the radar's differences averaged with their weights), and draws each one's
range and bearing RMSE per step against the bound sqrt(C1).

usage: PYTHONPATH=build/release/python /usr/bin/python3 examples/own_estimator.py \
           [--trials N] [--out FIGURE.png]
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import biasreg  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "configs", "paper.toml")


def polar_average(time_s, range_m, bearing_rad, gps_xy, sensors):
    """The first n steps -> (bias, covariance), with the config's noise
    (`sensors`: biasreg gives it to an estimator that takes it)."""
    s_r = sensors["radars"][0]["sigma_range_m"]
    s_th = sensors["radars"][0]["sigma_bearing_rad"]
    s_g = sensors["references"][0]["sigma_m"]
    r_g = np.hypot(gps_xy[:, 0], gps_xy[:, 1])
    th_g = np.arctan2(gps_xy[:, 1], gps_xy[:, 0])
    w_r = np.full_like(r_g, 1.0 / (s_r**2 + s_g**2))
    w_th = 1.0 / (s_th**2 + s_g**2 / r_g**2)
    d = np.angle(np.exp(1j * (bearing_rad - th_g)))  # wrapped differences
    d0 = d[0]
    bearing = d0 + np.sum(w_th * np.angle(np.exp(1j * (d - d0)))) / np.sum(w_th)
    bias = np.array([np.sum(w_r * (range_m - r_g)) / np.sum(w_r), np.angle(np.exp(1j * bearing))])
    return bias, np.diag([1.0 / np.sum(w_r), 1.0 / np.sum(w_th)])


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--out", default="own_estimator.png")
    args = parser.parse_args()
    text = open(CONFIG).read() + '\n[[estimator]]\nname = "exact-ml"\nkind = "exact-ml"\n'
    result = biasreg.run(text, trials=args.trials, estimators={"mine": polar_average})
    bounds = biasreg.bound(text)["scenarios"]
    fig, axes = plt.subplots(2, len(bounds), figsize=(4.5 * len(bounds), 6.5), squeeze=False,
                             constrained_layout=True)
    for col, (scenario, bound) in enumerate(zip(result["scenarios"], bounds)):
        steps = np.arange(1, len(bound["time_s"]) + 1)
        for row, unit in enumerate(("range (m)", "bearing (rad)")):
            ax = axes[row][col]
            for name, e in scenario["estimators"].items():
                if name == "taylor":
                    continue
                ax.plot(steps, e["rmse"][:, row], label=name)
            ax.plot(steps, bound["crlb_sqrt"][:, row], "k:", label="sqrt(C1)")
            ax.set_yscale("log")
            ax.set_title(f"{scenario['name']}: RMSE {unit}")
            ax.set_xlabel("step")
            ax.grid(True, which="both", alpha=0.3)
        final = scenario["estimators"]["mine"]
        print(f"{scenario['name']}: mine final NEES {final['final_nees']:.2f}, "
              f"final RMSE {final['rmse'][-1][0]:.3f} m, {final['rmse'][-1][1]:.5f} rad")
    axes[0][0].legend(fontsize=8)
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()

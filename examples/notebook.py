#!/usr/bin/env python3
"""A researcher's session with biasreg, as notebook cells (`# %%`).

One trial of the paper's constant-velocity case drawn and plotted, its
biases estimated and set against the bound, then a Kalman filter of our own
(in NumPy, in the style of filterpy's KalmanFilter) scored on the Monte
Carlo beside the built-in estimators, every trial's estimates at hand.

Open it in an editor that runs `# %%` cells, or headless:

    PYTHONPATH=build/release/python /usr/bin/python3 examples/notebook.py [OUT]

OUT is a folder or a .png path for the figure (default: a new temporary
folder); the script prints where it wrote it.
"""
# %% Setup
import os
import sys
import tempfile

import matplotlib

if "ipykernel" not in sys.modules:
    matplotlib.use("Agg")  # headless outside a notebook
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import biasreg  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
CONFIG = os.path.join(HERE, "..", "configs", "quick.toml")
TRIALS = 60
target = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="biasreg-notebook-")
FIGURE = target if target.endswith(".png") else os.path.join(target, "notebook.png")
print("biasreg", biasreg.__version__)

# %% One trial, as the Monte Carlo draws it
trial = biasreg.simulate(CONFIG, scenario="cv", trial=0)
radar_xy = np.column_stack([trial["range_m"] * np.cos(trial["bearing_rad"]),
                            trial["range_m"] * np.sin(trial["bearing_rad"])])
fig, axes = plt.subplots(1, 3, figsize=(15, 4.5), constrained_layout=True)
ax = axes[0]
ax.plot(*trial["truth_xy"].T, "k-", label="truth")
ax.plot(*trial["gps_xy"].T, ".", ms=3, label="GPS fixes")
ax.plot(*radar_xy.T, "x", ms=3, label="radar reports (biased)")
ax.plot(0, 0, "k^", label="radar")
ax.set_aspect("equal")
ax.set_title("scenario 'cv', trial 0")
ax.legend(fontsize=8)

# %% Estimate the biases of that trial and compare with the bound
fit = biasreg.estimate(trial["time_s"], trial["range_m"], trial["bearing_rad"], trial["gps_xy"],
                       estimator="wnls")
bound = biasreg.bound(CONFIG)["scenarios"][1]  # 'cv'
claimed = np.sqrt(np.diag(np.array(fit["covariance"])))
print(f"wnls: range bias {fit['range_bias_m']:.3f} m, bearing bias "
      f"{fit['bearing_bias_rad']:.5f} rad ({fit['status']})")
print(f"  its sigmas {claimed[0]:.3f} m, {claimed[1]:.5f} rad; "
      f"sqrt(C1) {bound['crlb_sqrt'][-1, 0]:.3f} m, {bound['crlb_sqrt'][-1, 1]:.5f} rad")


# %% A stateful filter of our own
class BiasKalman:
    """A Kalman filter of the two offsets (range m, bearing rad), constant
    in time (F = I, Q = 0), each step's residual against the GPS fix its
    measurement (H = I), R the radar's noise plus the fix's mapped into range
    and bearing: filterpy's predict/update by hand.  biasreg calls reset at
    the start of each trial and update with each new step."""

    def reset(self, sensors):
        radar, gps = sensors["radars"][0], sensors["references"][0]
        self.sigma = radar["sigma_range_m"], radar["sigma_bearing_rad"], gps["sigma_m"]
        self.x = np.zeros(2)
        self.P = np.diag([1e6, 1.0])  # a vague prior
        self.F, self.Q, self.H = np.eye(2), np.zeros((2, 2)), np.eye(2)

    def predict(self):
        self.x = self.F @ self.x
        self.P = self.F @ self.P @ self.F.T + self.Q

    def update(self, steps):
        s_r, s_b, s_g = self.sigma
        for r, b, g in zip(steps["range_m"], steps["bearing_rad"], steps["gps_xy"]):
            self.predict()
            distance = np.hypot(*g)
            z = np.array([r - distance, np.angle(np.exp(1j * (b - np.arctan2(g[1], g[0]))))])
            R = np.diag([s_r**2 + s_g**2, s_b**2 + (s_g / distance)**2])
            y = z - self.H @ self.x
            y[1] = np.angle(np.exp(1j * y[1]))
            S = self.H @ self.P @ self.H.T + R
            K = self.P @ self.H.T @ np.linalg.inv(S)
            self.x = self.x + K @ y
            I_KH = np.eye(2) - K @ self.H
            self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # Joseph form

    def estimate(self):
        return self.x.copy(), self.P.copy()


# %% Score it on the Monte Carlo, every trial kept
result = biasreg.run(CONFIG, trials=TRIALS, estimators={"kalman": BiasKalman},
                     return_trials=True)
cv = result["scenarios"][1]
steps = np.arange(1, len(bound["time_s"]) + 1)
for name, e in cv["estimators"].items():
    axes[1].plot(steps, e["rmse"][:, 0], label=name)
    axes[2].plot(steps, e["nees"], label=name)
axes[1].plot(steps, bound["crlb_sqrt"][:, 0], "k:", label="sqrt(C1)")
axes[1].set(yscale="log", xlabel="step", title="range-bias RMSE (m)")
axes[2].axhline(2.0, color="k", ls=":", label="2 (consistent)")
axes[2].set(yscale="log", xlabel="step", title="NEES")
for ax in axes[1:]:
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
kalman = cv["estimators"]["kalman"]
final = kalman["trials"]["estimate"][:, -1, :]  # (trials, 2)
print(f"kalman: final NEES {kalman['nees'][-1]:.2f}, final RMSE {kalman['rmse'][-1, 0]:.3f} m; "
      f"the trials' range biases from {final[:, 0].min():.2f} to {final[:, 0].max():.2f} m")
assert np.all(np.isfinite(kalman["nees"])), "the filter's NEES is not finite"

# %% Save the figure
os.makedirs(os.path.dirname(os.path.abspath(FIGURE)), exist_ok=True)
fig.savefig(FIGURE, dpi=100)
print(FIGURE)

"""The Python module against the command and against independent NumPy code.

Run by ctest (see tests/CMakeLists.txt) with PYTHONPATH at the built module,
BIASREG_PROGRAM the built command and BIASREG_SOURCE_DIR the repository.
"""
import json
import os
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import biasreg

SOURCE = os.environ["BIASREG_SOURCE_DIR"]
PROGRAM = os.environ["BIASREG_PROGRAM"]
SAMPLE = os.path.join(SOURCE, "tests", "data", "sample_paper_cv.csv")
QUICK = os.path.join(SOURCE, "configs", "quick.toml")


def command(*args):
    done = subprocess.run([PROGRAM, *args], capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def sample():
    d = np.genfromtxt(SAMPLE, delimiter=",", names=True)
    return d["time_s"], d["range_m"], d["bearing_rad"], np.column_stack([d["gps_x_m"], d["gps_y_m"]])


@pytest.mark.parametrize("estimator", ["wnls", "taylor", "polar-wls", "exact-ml", "ekf"])
def test_estimate_equals_the_command(estimator):
    mine = biasreg.estimate(*sample(), estimator=estimator)
    theirs = command("estimate", "--input", SAMPLE, "--estimator", estimator)
    for key in ("range_bias_m", "bearing_bias_rad", "final_cost"):
        assert mine[key] == pytest.approx(theirs[key], rel=1e-12, abs=1e-300), key
    assert np.allclose(mine["covariance"], theirs["covariance"], rtol=1e-12, atol=0)
    assert mine["converged"] == theirs["converged"]


def test_estimate_options_and_bad_input():
    lm = biasreg.estimate(*sample(), estimator="wnls", solver="levenberg-marquardt")
    assert lm["solver"] == "levenberg-marquardt"
    with pytest.raises(ValueError, match="takes no option 'no_such'"):
        biasreg.estimate(*sample(), no_such=1)
    t, r, b, g = sample()
    r = r.copy()
    r[3] = np.nan
    with pytest.raises(ValueError, match=r"arrays:5: field 'range_m'"):
        biasreg.estimate(t, r, b, g)
    with pytest.raises(ValueError, match="gps_xy"):
        biasreg.estimate(t, r, b, g[:, 0])


def general_case(tmp_path):
    """The public sample as recorded reports of the general model."""
    t, r, b, g = sample()
    sensors = (
        '[[radar]]\nname = "radar"\nsite_m = [0.0, 0.0]\nsigma_range_m = 1.0\n'
        'sigma_bearing_rad = 0.01\n[[reference]]\nname = "gps"\nsigma_m = 10.0\n'
        '[[target]]\nname = "cv"\nmotion = "constant-velocity"\n'
    )
    n = len(t)
    reports = {
        "time_s": np.concatenate([t, t]),
        "sensor": ["radar"] * n + ["gps"] * n,
        "target": ["cv"] * (2 * n),
        "range_m": np.concatenate([r, np.full(n, np.nan)]),
        "bearing_rad": np.concatenate([b, np.full(n, np.nan)]),
        "x_m": np.concatenate([np.full(n, np.nan), g[:, 0]]),
        "y_m": np.concatenate([np.full(n, np.nan), g[:, 1]]),
    }
    rows = ["time_s,sensor,target,range_m,bearing_rad,x_m,y_m"]
    for k in range(2 * n):
        cells = [repr(float(reports["time_s"][k])), reports["sensor"][k], reports["target"][k]]
        for key in ("range_m", "bearing_rad", "x_m", "y_m"):
            v = reports[key][k]
            cells.append("" if np.isnan(v) else repr(float(v)))
        rows.append(",".join(cells))
    (tmp_path / "sensors.toml").write_text(sensors)
    (tmp_path / "reports.csv").write_text("\n".join(rows) + "\n")
    return reports, sensors, str(tmp_path / "sensors.toml"), str(tmp_path / "reports.csv")


@pytest.mark.parametrize("estimator", ["trajectory-ml", "polar-regression", "ekf"])
def test_estimate_reports_equals_the_command(tmp_path, estimator):
    reports, sensors, sensors_path, csv = general_case(tmp_path)
    mine = biasreg.estimate_reports(reports, sensors, estimator=estimator)
    theirs = command("estimate", "--config", sensors_path, "--input", csv, "--estimator", estimator)
    for p, q in zip(mine["parameters"], theirs["parameters"]):
        assert p["estimate"] == pytest.approx(q["estimate"], rel=1e-12)
        assert p["sigma"] == pytest.approx(q["sigma"], rel=1e-12)


def test_simulate_is_the_trial_run_draws():
    seen = []

    def last_steps(t, r, b, g):
        if len(t) == 50:
            seen.append((t.copy(), r.copy(), b.copy(), g.copy()))
        return np.zeros(2), np.eye(2)

    biasreg.run(QUICK, trials=1, threads=1, estimators={"probe": last_steps})
    assert len(seen) == 3  # one trial of each scenario
    for scenario, (t, r, b, g) in enumerate(seen):
        s = biasreg.simulate(QUICK, scenario=scenario, trial=0)
        assert s["gps_xy"].shape == (50, 2) and s["truth_xy"].shape == (50, 2)
        assert np.array_equal(s["time_s"], t)
        assert np.array_equal(s["range_m"], r)
        assert np.array_equal(s["bearing_rad"], b)
        assert np.array_equal(s["gps_xy"], g)


def polar_wls(t, r, b, g, s_r=1.0, s_th=0.01, s_g=10.0):
    """DESIGN P1 in NumPy: the GPS point in polar form, differences weighted."""
    r_g = np.hypot(g[:, 0], g[:, 1])
    th_g = np.arctan2(g[:, 1], g[:, 0])
    w_r = 1.0 / (s_r**2 + s_g**2)
    w_th = 1.0 / (s_th**2 + s_g**2 / r_g**2)
    wrap = lambda a: np.arctan2(np.sin(a), np.cos(a))  # noqa: E731
    d = wrap(b - th_g)
    bearing = wrap(d[0] + np.sum(w_th * wrap(d - d[0])) / np.sum(w_th))
    bias = np.array([np.sum(w_r * (r - r_g)) / (w_r * len(r)), bearing])
    return bias, np.diag([1.0 / (w_r * len(r)), 1.0 / np.sum(w_th)])


def test_a_numpy_estimator_is_scored_like_the_builtin():
    out = biasreg.run(QUICK, trials=40, threads=2, estimators={"numpy-p1": polar_wls})
    text = open(QUICK).read().replace('kind = "taylor"', 'kind = "polar-wls"')
    builtin = biasreg.run(text, trials=40, threads=2)
    for mine, theirs in zip(out["scenarios"], builtin["scenarios"]):
        a, b = mine["estimators"]["numpy-p1"], theirs["estimators"]["taylor"]
        assert a["rmse"].shape == (50, 2)
        assert np.allclose(a["rmse"], b["rmse"], rtol=1e-9, atol=0)
        assert np.allclose(a["nees"], b["nees"], rtol=1e-9, atol=0)


def test_run_equals_the_command(tmp_path):
    out = biasreg.run(QUICK, trials=30, seed=9)
    subprocess.run([PROGRAM, "run", QUICK, "--trials", "30", "--seed", "9", "--out",
                    str(tmp_path / "out")], check=True, capture_output=True)
    summary = json.load(open(tmp_path / "out" / "summary.json"))
    for mine, theirs in zip(out["scenarios"], summary["scenarios"]):
        for name, e in theirs["estimators"].items():
            assert mine["estimators"][name]["final_nees"] == pytest.approx(e["final_nees"], rel=1e-12)


def test_bound_is_c1_and_g4():
    b = biasreg.bound(QUICK)
    stationary = b["scenarios"][0]
    # DESIGN G4 on the paper's stationary target equals C1.
    assert np.allclose(stationary["crlb_sqrt"], stationary["g4_sqrt"], rtol=1e-9)
    assert stationary["g4_sqrt"][-1] == pytest.approx([1.42127, 1.5e-3], rel=1e-5)


def test_run_releases_the_gil():
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(1)
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    start = time.monotonic()
    biasreg.run(QUICK, trials=3000, threads=1)
    elapsed = time.monotonic() - start
    done.set()
    counter.join()
    # Held GIL: the counter would not run at all during the call.
    assert elapsed > 0.05 and len(ticks) > 10


def test_ctrl_c_stops_a_run_promptly():
    def interrupt():
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt).start()
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        biasreg.run(QUICK, trials=10**7, threads=1)
    assert time.monotonic() - start < 5.0


def test_a_user_estimators_error_propagates():
    def broken(t, r, b, g):
        raise ZeroDivisionError("mine failed")

    with pytest.raises(ZeroDivisionError, match="mine failed"):
        biasreg.run(QUICK, trials=4, threads=2, estimators={"broken": broken})


def test_bad_config_text_raises_the_commands_message():
    with pytest.raises(ValueError, match=r"config:2: field 'run.trials'"):
        biasreg.run("[run]\ntrials = -3\n")


def test_help_and_stub():
    assert "paper model" in biasreg.estimate.__doc__
    assert set(biasreg.estimators()) >= {"wnls", "trajectory-ml", "polar-regression"}
    assert os.path.exists(os.path.join(os.path.dirname(biasreg.__file__), "biasreg.pyi"))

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
import tomllib

import numpy as np
import pytest

import biasreg
from general_form import general_config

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
    with pytest.raises(ValueError, match=r"^estimate\(\): range_m\[3\]: "):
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


def test_arrays_are_read_in_memory(tmp_path, monkeypatch):
    """No scratch file: with no usable temporary folder the arrays still go
    through the command's checks, and give its answers to the bit."""
    reports, sensors, sensors_path, csv = general_case(tmp_path)
    monkeypatch.setenv("TMPDIR", str(tmp_path / "no-such-folder"))
    mine = biasreg.estimate(*sample(), estimator="wnls")
    theirs = command("estimate", "--input", SAMPLE, "--estimator", "wnls")
    assert (mine["range_bias_m"], mine["bearing_bias_rad"]) == \
        (theirs["range_bias_m"], theirs["bearing_bias_rad"])
    mine = biasreg.estimate_reports(reports, sensors, estimator="trajectory-ml")
    theirs = command("estimate", "--config", sensors_path, "--input", csv)
    assert [p["estimate"] for p in mine["parameters"]] == \
        [p["estimate"] for p in theirs["parameters"]]
    bad = dict(reports, sensor=["radar"] * 3 + ["nobody"] + reports["sensor"][4:])
    with pytest.raises(ValueError, match=r"^estimate_reports\(\): reports\['sensor'\]\[3\]: unknown sensor 'nobody'"):
        biasreg.estimate_reports(bad, sensors)


def test_a_paper_estimator_on_the_paper_case_in_reports(tmp_path):
    """The sample as the general form's reports: wnls answers as on the rows."""
    reports, sensors, _, _ = general_case(tmp_path)
    mine = biasreg.estimate_reports(reports, sensors, estimator="wnls")
    rows = biasreg.estimate(*sample(), estimator="wnls")
    assert [p["estimate"] for p in mine["parameters"]] == \
        [rows["range_bias_m"], rows["bearing_bias_rad"]]
    assert mine["covariance"] == rows["covariance"]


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


def test_config_dict_is_read_in_memory():
    """A dict is the document itself: a bad value is named by its key path
    (it has no lines), and a good one runs as the file does, to the bit."""
    with open(QUICK, "rb") as f:
        quick = tomllib.load(f)
    quick["run"]["trials"] = -3
    with pytest.raises(ValueError, match=r"^config: field 'run.trials': must be between 1"):
        biasreg.run(quick)
    quick["run"]["trials"] = 3
    from_dict = biasreg.run(quick, threads=1)
    from_file = biasreg.run(QUICK, trials=3, threads=1)
    for a, b in zip(from_dict["scenarios"], from_file["scenarios"]):
        for name, e in a["estimators"].items():
            assert np.array_equal(e["rmse"], b["estimators"][name]["rmse"])


def test_help_and_stub():
    assert "paper model" in biasreg.estimate.__doc__
    for f in (biasreg.simulate, biasreg.bound, biasreg.run):
        assert "Paper form" in f.__doc__ and "General form" in f.__doc__, f.__name__
    assert set(biasreg.estimators()) >= {"wnls", "trajectory-ml", "polar-regression"}
    assert os.path.exists(os.path.join(os.path.dirname(biasreg.__file__), "biasreg.pyi"))


# ------------------------------------------------------------ general form

# Two radars (offsets estimated, P = 4), ADS-B on one of two targets, three
# evaluations; a second scenario with one target.
GENERAL = general_config(12, 31, east_phase_s=0.5,
                         more='\n[[estimator]]\nname = "ekf"\nkind = "ekf"\n')
PARAMETERS = [("west", "range_bias"), ("west", "bearing_bias"), ("east", "range_bias"),
              ("east", "bearing_bias")]
REPORT_COLUMNS = ("time_s", "sensor", "target", "range_m", "bearing_rad", "x_m", "y_m",
                  "sensor_kind", "sensor_index", "target_index")


@pytest.fixture
def general(tmp_path):
    path = tmp_path / "general.toml"
    path.write_text(GENERAL)
    return str(path)


def command_run(config, out, *args):
    subprocess.run([PROGRAM, "run", config, "--out", str(out), *args], check=True,
                   capture_output=True)
    summary = json.load(open(out / "summary.json"))
    tables = {}
    for s in summary["scenarios"]:
        errors = np.genfromtxt(out / s["name"] / "errors.csv", delimiter=",", names=True,
                               dtype=None, encoding="utf-8")
        nees = np.genfromtxt(out / s["name"] / "nees.csv", delimiter=",", names=True,
                             dtype=None, encoding="utf-8")
        tables[s["name"]] = errors, nees
    return summary, tables


def test_general_run_equals_the_command(general, tmp_path):
    mine = biasreg.run(general, trials=20, seed=9, threads=2)
    theirs, tables = command_run(general, tmp_path / "out", "--trials", "20", "--seed", "9")
    assert mine["form"] == "general" and mine["seed"] == 9
    assert [s["name"] for s in mine["scenarios"]] == ["two", "one"]
    for m, t in zip(mine["scenarios"], theirs["scenarios"]):
        errors, nees = tables[t["name"]]
        assert m["trials"] == 20 and m["reports_per_trial"] == t["reports_per_trial"]
        assert np.array_equal(m["time_s"], [20.0, 40.0, 60.0])
        assert set(m["estimators"]) == set(t["estimators"]) == {"ml", "ekf"}
        for name, e in t["estimators"].items():
            me = m["estimators"][name]
            for key in ("final_nees", "converged_fraction", "mean_iterations"):
                assert me[key] == pytest.approx(e[key], rel=1e-12), (name, key)
            for p, q in zip(me["parameters"], e["parameters"]):
                assert (p["radar"], p["parameter"]) == (q["radar"], q["parameter"])
                for key in ("truth", "final_rmse", "final_mean_error", "final_crlb_sqrt"):
                    assert p[key] == pytest.approx(q[key], rel=1e-12), (name, key)
            rows = errors[errors["estimator"] == name]
            assert me["rmse"].shape == (3, 4)
            assert np.allclose(me["rmse"], rows["rmse"].reshape(3, 4), rtol=1e-12, atol=0)
            assert np.allclose(me["nees"], nees[nees["estimator"] == name]["nees"], rtol=1e-12,
                               atol=0)


def test_general_simulate_is_the_trial_run_draws(general):
    seen = []

    def probe(reports):
        seen.append({key: np.copy(reports[key]) for key in reports})
        return np.zeros(4), np.eye(4)

    biasreg.run(general, trials=1, threads=1, estimators={"probe": probe})
    assert len(seen) == 6  # one trial of two scenarios, three evaluations each
    for scenario in (0, 1):
        s = biasreg.simulate(general, scenario=scenario, trial=0)
        assert s["parameters"] == PARAMETERS
        n = len(s["time_s"])
        for key in REPORT_COLUMNS:
            assert s[key].shape == (n,), key
        ends = s["evaluation_reports"]
        assert np.array_equal(ends, [np.sum(s["time_s"] <= t + 1e-9) for t in (20.0, 40.0, 60.0)])
        assert ends[-1] == n
        for k, end in enumerate(ends):
            given = seen[3 * scenario + k]
            assert set(given) == set(REPORT_COLUMNS)
            for key in REPORT_COLUMNS:
                assert np.array_equal(given[key], s[key][:end], equal_nan=key.endswith("_m")
                                      or key == "bearing_rad"), (scenario, k, key)


def test_general_simulate_truth_explains_the_reports(general):
    # DESIGN G1 without gains and time biases: range = |p - site| + range_bias + noise.
    s = biasreg.simulate(general, scenario=0, trial=3)
    bias = dict(zip(s["parameters"], s["bias"]))
    assert bias == {("west", "range_bias"): 20.0, ("west", "bearing_bias"): 0.01,
                    ("east", "range_bias"): -10.0, ("east", "bearing_bias"): -0.005}
    for radar, site, sigma in (("west", (-8000.0, 0.0), 5.0), ("east", (8000.0, 1000.0), 8.0)):
        rows = s["sensor"] == radar
        assert np.all(s["sensor_kind"][rows] == "radar") and np.all(np.isnan(s["x_m"][rows]))
        d = s["truth_xy"][rows] - site
        noise = (s["range_m"][rows] - np.hypot(d[:, 0], d[:, 1]) - bias[(radar, "range_bias")])
        # About 50 draws: RMS/sigma within 0.6 to 1.4 is beyond 3 sigma of chi.
        assert 0.6 < np.sqrt(np.mean(noise**2)) / sigma < 1.4, radar
    fixes = s["sensor"] == "adsb"
    assert np.all(s["target"][fixes] == "a1") and np.all(np.isnan(s["range_m"][fixes]))
    noise = np.column_stack([s["x_m"][fixes], s["y_m"][fixes]]) - s["truth_xy"][fixes]
    assert 0.6 < np.sqrt(np.mean(noise**2)) / 10.0 < 1.4


SENSORS = """
[[radar]]
name = "west"
site_m = [-8000.0, 0.0]
scan_period_s = 2.0
sigma_range_m = 5.0
sigma_bearing_rad = 0.002

[[radar]]
name = "east"
site_m = [8000.0, 1000.0]
scan_period_s = 3.0
sigma_range_m = 8.0
sigma_bearing_rad = 0.003

[[reference]]
name = "adsb"
sigma_m = 10.0

[[target]]
name = "a1"
motion = "constant-velocity"

[[target]]
name = "a2"
motion = "constant-velocity"
"""


def test_estimate_reports_on_a_simulated_trial_meets_the_bound(general):
    s = biasreg.simulate(general, scenario=0, trial=5)
    g4 = biasreg.bound(general)["scenarios"][0]["g4_sqrt"][-1]
    e = biasreg.estimate_reports(s, SENSORS)
    assert [(p["radar"], p["parameter"]) for p in e["parameters"]] == PARAMETERS
    for p, truth, bound in zip(e["parameters"], s["bias"], g4):
        # DESIGN G4: the ML's sigma at its estimate is the bound at the truth up to
        # the geometry moved by the estimate's error (here about 1e-5 of it).
        assert p["sigma"] == pytest.approx(bound, rel=1e-3)
        assert abs(p["estimate"] - truth) < 4.5 * bound


def test_a_robust_loss_through_estimate_reports(tmp_path):
    """DESIGN D6 from Python: a trial with 10 % clutter on each radar; the squared
    fit says it does not fit, loss="huber" converges, drops about the clutter and
    finds every bias within 5 of its sigmas."""
    config = tmp_path / "cluttered.toml"
    config.write_text(GENERAL.replace("sigma_bearing_rad = 0.002\n",
                                      "sigma_bearing_rad = 0.002\noutlier_fraction = 0.1\n")
                      .replace("sigma_bearing_rad = 0.003\n",
                               "sigma_bearing_rad = 0.003\noutlier_fraction = 0.1\n"))
    s = biasreg.simulate(str(config), scenario=0, trial=2)
    clean = biasreg.simulate(general_text_path(tmp_path), scenario=0, trial=2)
    clutter = int(np.sum(np.abs(np.nan_to_num(s["range_m"]) - np.nan_to_num(clean["range_m"])) > 0))
    assert clutter >= 3
    assert biasreg.estimate_reports(s, SENSORS)["status"] != "converged"
    e = biasreg.estimate_reports(s, SENSORS, loss="huber")
    assert e["status"] == "converged"
    assert e["loss"] == "huber"
    assert clutter - 2 <= e["dropped_residuals"] <= clutter + 2
    for p, truth in zip(e["parameters"], s["bias"]):
        assert abs(p["estimate"] - truth) < 5 * p["sigma"]


def general_text_path(tmp_path):
    path = tmp_path / "clean.toml"
    path.write_text(GENERAL)
    return str(path)


COVARIANCE = np.diag([25.0, 4e-6, 64.0, 9e-6])


def crude(reports):
    """Per radar: the mean range residual against the first ADS-B fix's range, and
    the mean bearing; a fixed covariance.  Not a good estimator, a simple one."""
    fix = np.flatnonzero(reports["sensor"] == "adsb")[0]
    out = []
    for radar, site in (("west", (-8000.0, 0.0)), ("east", (8000.0, 1000.0))):
        rows = (reports["sensor"] == radar) & (reports["target"] == "a1")
        r0 = np.hypot(reports["x_m"][fix] - site[0], reports["y_m"][fix] - site[1])
        out += [np.mean(reports["range_m"][rows]) - r0,
                1e-3 * np.mean(reports["bearing_rad"][rows])]
    return np.array(out), COVARIANCE


def test_a_numpy_estimator_is_scored_like_numpy_scores_it(general):
    trials = 8
    out = biasreg.run(general, trials=trials, threads=2, estimators={"crude": crude})
    for scenario in (0, 1):
        errors = []
        for trial in range(trials):
            s = biasreg.simulate(general, scenario=scenario, trial=trial)
            per_evaluation = []
            for end in s["evaluation_reports"]:
                biases, _ = crude({key: s[key][:end] for key in REPORT_COLUMNS})
                per_evaluation.append(biases - s["bias"])  # small: no bearing wraps
            errors.append(per_evaluation)
        errors = np.array(errors)  # trials x E x P
        rmse = np.sqrt(np.mean(errors**2, axis=0))
        nees = np.mean(np.sum(errors**2 / np.diag(COVARIANCE), axis=2), axis=0)
        e = out["scenarios"][scenario]["estimators"]["crude"]
        assert np.allclose(e["rmse"], rmse, rtol=1e-12, atol=0)
        assert np.allclose(e["nees"], nees, rtol=1e-12, atol=0)
        assert e["final_nees"] == pytest.approx(nees[-1], rel=1e-12)
        assert e["converged_fraction"] == 1.0


def test_general_bound_equals_the_commands(general, tmp_path):
    b = biasreg.bound(general)
    assert b["parameters"] == PARAMETERS
    _, tables = command_run(general, tmp_path / "out", "--trials", "2")
    assert [s["name"] for s in b["scenarios"]] == ["two", "one"]
    for s in b["scenarios"]:
        errors, _ = tables[s["name"]]
        rows = errors[errors["estimator"] == "ml"]
        assert list(zip(rows["radar"][:4], rows["parameter"][:4])) == PARAMETERS
        assert np.array_equal(s["time_s"], rows["time_s"][::4])
        assert s["g4_sqrt"].shape == (3, 4)
        assert np.allclose(s["g4_sqrt"], rows["crlb_sqrt"].reshape(3, 4), rtol=1e-12, atol=0)
        assert np.all(np.diff(s["g4_sqrt"], axis=0) < 0)  # more reports, more information
    # The same config as a dict.
    same = biasreg.bound(tomllib.loads(GENERAL))
    for s, t in zip(same["scenarios"], b["scenarios"]):
        assert np.array_equal(s["g4_sqrt"], t["g4_sqrt"])


def test_general_bad_input_raises_value_error(general):
    with pytest.raises(ValueError, match=r"scenario 2: the config has 2 scenario\(s\), 0 to 1"):
        biasreg.simulate(general, scenario=2)
    with pytest.raises(ValueError, match=r"scenario -1"):
        biasreg.simulate(QUICK, scenario=-1)

    def wrong_covariance(reports):
        return np.zeros(4), np.eye(3)

    with pytest.raises(ValueError, match=r"estimator 'mine': covariance of shape \(3, 3\), "
                                         r"expected \(4, 4\)"):
        biasreg.run(general, trials=3, threads=2, estimators={"mine": wrong_covariance})

    def wrong_biases(reports):
        return np.zeros(2), np.eye(4)

    with pytest.raises(ValueError, match=r"estimator 'mine': biases of shape \(2,\), expected "
                                         r"\(4,\): one per estimated bias"):
        biasreg.run(general, trials=1, estimators={"mine": wrong_biases})
    with pytest.raises(ValueError, match="'ml' is already an estimator of the config"):
        biasreg.run(general, trials=1, estimators={"ml": wrong_biases})
    with pytest.raises(ValueError, match=r"config:\d+: field 'radar\[1\]\.scan_phaze_s': "
                                         r"unknown key"):
        biasreg.bound(GENERAL.replace("scan_phase_s", "scan_phaze_s"))


def test_a_general_user_estimators_error_propagates(general):
    def broken(reports):
        raise ZeroDivisionError("mine failed")

    with pytest.raises(ZeroDivisionError, match="mine failed"):
        biasreg.run(general, trials=4, threads=2, estimators={"broken": broken})


def test_a_user_estimators_nan_names_the_estimator_and_trial(general):
    # One NaN in one trial's estimate: the run stops saying whose it was, where
    # (the first such trial whatever the threads), not "the run overflowed".
    calls = []

    def nan_once(reports):
        calls.append(1)
        x = np.zeros(4)
        if len(calls) == 5:
            x[2] = np.nan
        return x, np.eye(4)

    with pytest.raises(Exception, match=r"estimator 'nan_once' gave a non-finite estimate .* "
                                        r"scenario '\w+', trial \d+, at t = \d+ s"):
        biasreg.run(general, trials=4, threads=1, estimators={"nan_once": nan_once})


def test_a_paper_user_estimators_nan_names_the_estimator_and_trial():
    # The paper form too: one NaN bias stops the run naming whose it was and
    # where, not "the run overflowed" when the statistics are written.
    calls = []

    def nan_once(t, r, b, g):
        calls.append(1)
        return (np.array([np.nan, 0.0]) if len(calls) == 7 else np.zeros(2)), np.eye(2)

    with pytest.raises(Exception, match=r"estimator 'nan_once' gave a non-finite estimate .* "
                                        r"scenario '\w+', trial \d+, at t = \d+ s"):
        biasreg.run(QUICK, trials=4, threads=1, estimators={"nan_once": nan_once})


def test_ctrl_c_stops_a_general_run_promptly(general):
    def interrupt():
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt).start()
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        biasreg.run(general, trials=10**7, threads=1)
    assert time.monotonic() - start < 5.0


def test_ctrl_c_with_a_run_in_a_background_thread(general):
    """Ctrl-C stops the run in the background thread (KeyboardInterrupt there)
    and is the main thread's KeyboardInterrupt too, as Python has it."""
    outcome = []

    def background():
        try:
            biasreg.run(general, trials=10**7, threads=1)
            outcome.append("finished")
        except KeyboardInterrupt:
            outcome.append("stopped")

    worker = threading.Thread(target=background)
    worker.start()
    time.sleep(0.5)
    interrupted = False
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5.0)
    except KeyboardInterrupt:
        interrupted = True
    worker.join(10.0)
    assert interrupted, "the main thread never saw Ctrl-C"
    assert outcome == ["stopped"]


def test_readme_quick_start_runs(monkeypatch, capsys):
    """The README's Python block, as written, from the repository's root."""
    with open(os.path.join(SOURCE, "README.md"), encoding="utf-8") as f:
        text = f.read()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(SOURCE)
    exec(compile(block, "README.md", "exec"), {})
    printed = capsys.readouterr().out.split("\n")
    nees = float(printed[0].split()[0])
    assert 4.0 < nees < 12.0  # 8 parameters, 50 trials: chi2(400)/50, far inside


def test_a_path_with_an_equals_sign_is_a_path(tmp_path):
    """`a=b.toml` names a file when one is there (it was parsed as TOML text),
    and a pathlib.Path is always a path."""
    import pathlib
    assert biasreg.bound(pathlib.Path(QUICK))["scenarios"][0]["name"] == "stationary"
    with pytest.raises(ValueError, match="cannot open the file"):
        biasreg.bound(pathlib.Path(tmp_path / "x=y.toml"))
    path = tmp_path / "a=b.toml"
    with open(QUICK) as f:
        path.write_text(f.read())
    same = biasreg.bound(str(path))
    for a, b in zip(same["scenarios"], biasreg.bound(QUICK)["scenarios"]):
        assert np.array_equal(a["crlb_sqrt"], b["crlb_sqrt"])


def test_run_refuses_what_memory_cannot_hold():
    """As the command does, before anything is allocated: 64 scenarios of
    1e7 steps need hundreds of GB."""
    scenarios = "".join(
        f'[[scenario]]\nname = "s{i}"\nmotion = "stationary"\nposition_m = [2000.0, 2000.0]\n'
        for i in range(64))
    text = ("[run]\nsteps = 10000000\nsample_time_s = 0.001\n" + scenarios +
            '[[estimator]]\nname = "w"\nkind = "wnls"\n')
    with pytest.raises(ValueError, match=r"config:1: field 'run.steps': the run needs about"):
        biasreg.run(text, trials=1)


def test_run_out_follows_the_commands_rules(tmp_path, monkeypatch):
    """`out` is replaced in one step as `biasreg run --out` replaces it: the
    working directory and a folder of a user's files are refused before the
    run, and nothing of an earlier output is left behind."""
    res = tmp_path / "res"
    biasreg.run(QUICK, trials=3, out=str(res))
    assert json.loads((res / "summary.json").read_text())["seed"] == 2016
    (res / "stale").mkdir()
    biasreg.run(QUICK, trials=3, out=str(res))
    assert not (res / "stale").exists() and (res / "cv" / "rmse.csv").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("t")
    with pytest.raises(ValueError, match="not a biasreg output"):
        biasreg.run(QUICK, trials=3, out=str(mine))
    assert (mine / "thesis.tex").read_text() == "t"
    monkeypatch.chdir(mine)
    with pytest.raises(ValueError, match="is the working directory"):
        biasreg.run(QUICK, trials=3, out=".")
    assert sorted(os.listdir(mine)) == ["thesis.tex"]


def test_runs_in_two_threads_keep_their_own_errors_and_results():
    """Each run() has its own stop flag and error slot: run A's estimator
    error is raised in A, and B, beside it, returns its own numbers."""
    solo = biasreg.run(QUICK, trials=20, threads=1)

    def broken(t, r, b, g):
        time.sleep(0.01)
        raise ZeroDivisionError("A failed")

    outcome = {}

    def run_a():
        try:
            biasreg.run(QUICK, trials=200, threads=1, estimators={"broken": broken})
            outcome["a"] = "returned"
        except ZeroDivisionError as e:
            outcome["a"] = str(e)

    def run_b():
        outcome["b"] = biasreg.run(QUICK, trials=20, threads=1)

    threads = [threading.Thread(target=run_a), threading.Thread(target=run_b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcome["a"] == "A failed"
    for a, b in zip(outcome["b"]["scenarios"], solo["scenarios"]):
        for name, e in a["estimators"].items():
            assert np.array_equal(e["rmse"], b["estimators"][name]["rmse"])


def test_a_run_inside_a_user_estimator_and_ctrl_c_after_it():
    """A user estimator may call run() itself (it crashed the interpreter), and
    after overlapping runs Ctrl-C still interrupts (the handler they restored
    out of order ignored it)."""
    inner = []

    def nested(t, r, b, g):
        if not inner:
            inner.append(biasreg.run(QUICK, trials=2, threads=2))
        return np.zeros(2), np.eye(2)

    biasreg.run(QUICK, trials=4, threads=2, estimators={"nested": nested})
    assert inner and len(inner[0]["scenarios"]) == 3
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

    def interrupt():
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt).start()
    with pytest.raises(KeyboardInterrupt):
        biasreg.run(QUICK, trials=10**7, threads=1)


def test_names_and_numbers_are_checked_before_the_run(tmp_path):
    """A user estimator's name follows the config's rule up front; a report's
    target name that is none of the sensors' targets is refused on its row;
    an integer beyond 64 bits is a ValueError."""
    def mine(t, r, b, g):
        return np.zeros(2), np.eye(2)

    with pytest.raises(ValueError, match=r"estimators: 'a,b': use letters"):
        biasreg.run(QUICK, trials=2, estimators={"a,b": mine})
    reports, sensors, _, _ = general_case(tmp_path)
    bad = dict(reports)
    bad["target"] = ["cv"] * (len(bad["target"]) - 1) + ["cv,x"]
    row = len(bad["target"]) - 1
    with pytest.raises(ValueError, match=rf"reports\['target'\]\[{row}\]: unknown target 'cv,x'"):
        biasreg.estimate_reports(bad, sensors)
    with open(QUICK, "rb") as f:
        quick = tomllib.load(f)
    quick["run"]["seed"] = 2**70
    with pytest.raises(ValueError, match=r"beyond a 64-bit integer"):
        biasreg.run(quick, trials=2)


def test_a_covariance_that_is_not_positive_definite_has_no_nees():
    """-I gives no NEES (it gave -1): the trial is left out of the NEES."""
    def negative(t, r, b, g):
        return np.array([15.0, 0.3]), -np.eye(2)

    out = biasreg.run(QUICK, trials=3, threads=1, estimators={"negative": negative})
    for s in out["scenarios"]:
        assert np.all(np.isnan(s["estimators"]["negative"]["nees"]))


CROATIA = os.path.join(SOURCE, "configs", "croatia.toml")
EARTH_COLUMNS = ("range_m", "azimuth_deg", "altitude_m", "lat_deg", "lon_deg", "height_m")


def test_earth_simulate_gives_the_earths_columns_and_estimate_reports_reads_them(tmp_path):
    # DESIGN A3, A4: a radar row has slant range, azimuth in [0, 360) and the
    # SSR's altitude; a fix its latitude, longitude and height (NaN elsewhere),
    # as reports.csv has them; estimate_reports on them finds every bias.
    s = biasreg.simulate(CROATIA, trial=1)
    radar = s["sensor_kind"] == "radar"
    for key in EARTH_COLUMNS:
        assert s[key].shape == s["time_s"].shape, key
    assert np.all(np.isfinite(s["range_m"][radar])) and np.all(np.isnan(s["lat_deg"][radar]))
    assert np.all((s["azimuth_deg"][radar] >= 0.0) & (s["azimuth_deg"][radar] < 360.0))
    assert np.all(np.abs(s["lat_deg"][~radar] - 45.5) < 2.0)
    assert "bearing_rad" not in s
    sensors = tmp_path / "sim"
    subprocess.run([PROGRAM, "simulate", CROATIA, "--trial", "1", "--out", str(sensors)],
                   check=True, capture_output=True)
    e = biasreg.estimate_reports(s, str(sensors / "sensors.toml"))
    names = [(p["radar"], p["parameter"]) for p in e["parameters"]]
    assert ("sljeme", "azimuth_bias") in names
    for p, truth in zip(e["parameters"], s["bias"]):
        assert abs(p["estimate"] - truth) < 4.5 * p["sigma"], p
    theirs = command("estimate", "--config", str(sensors / "sensors.toml"), "--input",
                     str(sensors / "reports.csv"))
    for p, q in zip(e["parameters"], theirs["parameters"]):
        assert p["estimate"] == pytest.approx(q["estimate"], rel=1e-9, abs=1e-12), p
    # The plane's columns for earth sensors are refused, as the CSV's header is.
    plane = {k: s[k] for k in ("time_s", "sensor", "target", "range_m")}
    plane["bearing_rad"] = np.radians(s["azimuth_deg"])
    with pytest.raises(ValueError, match=r"estimate_reports\(\): reports: expected the columns of "
                                         r"'time_s,sensor,target,range_m,azimuth_deg"):
        biasreg.estimate_reports(plane, str(sensors / "sensors.toml"))


def test_the_nees_is_over_the_trials_with_a_covariance():
    """An estimator whose covariance is singular in about half the trials: its
    NEES is the mean over the others, recomputed here from the same trials
    (averaged over all trials instead, it would be about half of it)."""
    def half(t, r, b, g):
        e = biasreg.estimate(t, r, b, g)
        c = np.array(e["covariance"])
        if int(round(r[0] * 1e3)) % 2:  # the trial's first range: one choice per trial
            c = np.zeros((2, 2))
        return np.array([e["range_bias_m"], e["bearing_bias_rad"]]), c

    trials = 24
    out = biasreg.run(QUICK, trials=trials, threads=1, estimators={"half": half})
    truth = np.array([15.0, 0.3])
    for index, s in enumerate(out["scenarios"]):
        values = []
        for trial in range(trials):
            d = biasreg.simulate(QUICK, scenario=index, trial=trial)
            bias, c = half(d["time_s"], d["range_m"], d["bearing_rad"], d["gps_xy"])
            if c[0, 0] > 0:
                e = bias - truth
                e[1] = (e[1] + np.pi) % (2 * np.pi) - np.pi
                values.append(e @ np.linalg.solve(c, e))
        assert 3 <= len(values) <= trials - 3
        assert s["estimators"]["half"]["nees"][-1] == pytest.approx(np.mean(values), rel=1e-9)

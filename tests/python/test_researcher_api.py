"""The notebook's API: scenarios by name, every trial's estimates, the sensors
and stateful estimators, messages in the terms of the Python arguments, the
docstrings the stub carries, and the version.

Run with test_biasreg.py (same environment: PYTHONPATH, BIASREG_SOURCE_DIR).
"""
import ast
import os
import re
import subprocess
import threading
import tomllib

import numpy as np
import pytest

import biasreg
from general_form import general_config

SOURCE = os.environ["BIASREG_SOURCE_DIR"]
PROGRAM = os.environ["BIASREG_PROGRAM"]
QUICK = os.path.join(SOURCE, "configs", "quick.toml")
STUB = os.path.join(SOURCE, "python", "biasreg.pyi")
PUBLIC = ("estimate", "estimate_reports", "simulate", "bound", "run", "estimators")

# Two radars (P = 4), ADS-B on one of two targets, three evaluations; a
# second scenario.
GENERAL = general_config(6, 7)


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------- scenarios

def test_a_scenario_by_name_is_the_scenario_by_index():
    by_name = biasreg.simulate(QUICK, scenario="cv", trial=3)
    by_index = biasreg.simulate(QUICK, scenario=1, trial=3)
    assert np.array_equal(by_name["range_m"], by_index["range_m"])
    other = biasreg.simulate(QUICK, scenario="ct", trial=3)
    assert not np.array_equal(other["range_m"], by_index["range_m"])
    with pytest.raises(ValueError, match=r"scenario 'cvv': not a scenario of the config "
                                         r"\(its scenarios: 'stationary', 'cv', 'ct'\)"):
        biasreg.simulate(QUICK, scenario="cvv")
    with pytest.raises(TypeError, match="scenario's name"):
        biasreg.simulate(QUICK, scenario=1.0)


# ------------------------------------------------------------ every trial

def test_paper_trials_explain_the_runs_statistics():
    trials = 30
    out = biasreg.run(QUICK, trials=trials, return_trials=True)
    with open(QUICK, "rb") as f:
        radar = tomllib.load(f)["radar"]
    truth = np.array([radar["range_bias_m"], radar["bearing_bias_rad"]])
    for scenario in out["scenarios"]:
        e = scenario["estimators"]["wnls"]
        t = e["trials"]
        steps = e["rmse"].shape[0]
        assert t["estimate"].shape == (trials, steps, 2)
        assert t["covariance"].shape == (trials, 2, 2)
        assert t["nees"].shape == (trials, steps)
        assert t["status"].shape == (trials, steps) and t["final_status"].shape == (trials,)
        errors = t["estimate"] - truth
        errors[..., 1] = wrap(errors[..., 1])
        assert np.allclose(np.sqrt(np.mean(errors**2, axis=0)), e["rmse"], rtol=1e-9, atol=0)
        assert np.allclose(np.nanmean(t["nees"], axis=0), e["nees"], rtol=1e-9, atol=0)
        assert np.all(np.isfinite(t["covariance"]))
        assert np.mean(t["final_status"] == "converged") == e["converged_fraction"]


def test_general_trials_are_the_same_for_any_thread_count():
    one = biasreg.run(GENERAL, threads=1, return_trials=True)
    two = biasreg.run(GENERAL, threads=2, return_trials=True)
    for s, (a, b) in enumerate(zip(one["scenarios"], two["scenarios"])):
        ta, tb = a["estimators"]["ml"]["trials"], b["estimators"]["ml"]["trials"]
        assert ta["estimate"].shape == (6, 3, 4) and ta["covariance"].shape == (6, 4, 4)
        for key in ("estimate", "covariance", "nees"):
            assert ta[key].tobytes() == tb[key].tobytes(), key
        assert np.array_equal(ta["status"], tb["status"])
        truth = biasreg.simulate(GENERAL, scenario=s)["bias"]
        errors = ta["estimate"] - truth
        rmse = np.sqrt(np.mean(errors**2, axis=0))
        assert np.allclose(rmse, a["estimators"]["ml"]["rmse"], rtol=1e-9, atol=0)


def test_trials_are_kept_only_when_asked():
    out = biasreg.run(QUICK, trials=4)
    assert "trials" not in out["scenarios"][0]["estimators"]["wnls"]


# ------------------------------------------------------ user estimators

def test_a_two_parameter_estimator_is_given_the_sensors():
    seen = []

    def with_sensors(reports, sensors):
        seen.append(sensors)
        return np.zeros(4), np.eye(4)

    def without(reports):
        return np.zeros(4), np.eye(4)

    biasreg.run(GENERAL, trials=1, estimators={"with": with_sensors, "without": without})
    sensors = seen[0]
    assert [r["name"] for r in sensors["radars"]] == ["west", "east"]
    west = sensors["radars"][0]
    assert west["sigma_range_m"] == 5.0 and west["sigma_bearing_rad"] == 0.002
    assert np.array_equal(west["site_m"], [-8000.0, 0.0])
    assert list(west["estimated"]) == ["range_bias", "bearing_bias"]
    assert west["known_biases"]["range_gain"] == 0.0
    assert [(r["name"], r["sigma_m"]) for r in sensors["references"]] == [("adsb", 10.0)]
    assert list(sensors["parameters"])[0] == ("west", "range_bias")


class Recorder:
    """Keeps what update() is given, trial by trial."""

    def __init__(self):
        self.trials = []

    def reset(self, sensors):
        self.sensors = sensors
        self.trials.append([])

    def update(self, reports):
        self.trials[-1].append(reports)

    def estimate(self):
        return np.zeros(4), np.eye(4)


def test_update_gets_each_report_once_per_trial():
    recorder = Recorder()
    biasreg.run(GENERAL, estimators={"rec": recorder})  # one thread: trials in order
    assert len(recorder.trials) == 2 * 6  # two scenarios
    for i, updates in enumerate(recorder.trials):
        trial = biasreg.simulate(GENERAL, scenario=i // 6, trial=i % 6)
        assert len(updates) == 3  # one per evaluation
        end = trial["evaluation_reports"][-1]
        for key in ("time_s", "range_m", "sensor"):
            got = np.concatenate([u[key] for u in updates])
            assert np.array_equal(got, trial[key][:end], equal_nan=key != "sensor"), (i, key)
        sizes = [len(u["time_s"]) for u in updates]
        assert np.array_equal(np.cumsum(sizes), trial["evaluation_reports"])


class RecursiveMean:
    """Recursive least squares of the paper form's two offsets, H = I: each
    step's residual against the GPS fix, weighted by its variance (the
    radar's noise plus the fix's, along range and across it)."""

    def reset(self, sensors):
        radar, gps = sensors["radars"][0], sensors["references"][0]
        self.sigma = radar["sigma_range_m"], radar["sigma_bearing_rad"], gps["sigma_m"]
        self.information = np.zeros(2)
        self.weighted = np.zeros(2)

    def update(self, step):
        s_r, s_b, s_g = self.sigma
        gps = step["gps_xy"]
        distance = np.hypot(gps[:, 0], gps[:, 1])
        residual = np.column_stack([step["range_m"] - distance,
                                    wrap(step["bearing_rad"] - np.arctan2(gps[:, 1], gps[:, 0]))])
        weight = np.column_stack([1.0 / (s_r**2 + s_g**2), 1.0 / (s_b**2 + (s_g / distance)**2)])
        self.information += weight.sum(axis=0)
        self.weighted += (weight * residual).sum(axis=0)

    def estimate(self):
        return self.weighted / self.information, np.diag(1.0 / self.information)


def test_a_stateful_numpy_filter_scores_a_finite_nees():
    out = biasreg.run(QUICK, trials=40, estimators={"rls": RecursiveMean})  # a class
    for scenario in out["scenarios"]:
        e = scenario["estimators"]["rls"]
        assert np.all(np.isfinite(e["nees"]))
        assert 0.5 < e["nees"][-1] < 4.0, scenario["name"]
        assert e["rmse"][-1, 0] < e["rmse"][0, 0]


def test_user_estimators_default_to_one_thread():
    threads = set()

    def mine(t, r, b, g):
        threads.add(threading.get_ident())
        return np.zeros(2), np.eye(2)

    biasreg.run(QUICK, trials=32, estimators={"mine": mine})
    assert len(threads) == 1
    assert "one thread" in biasreg.run.__doc__ and "GIL" in biasreg.run.__doc__


# ------------------------------------------------------------ messages

def test_messages_name_the_python_arguments():
    trial = biasreg.simulate(QUICK, scenario="cv")
    args = trial["time_s"], trial["range_m"], trial["bearing_rad"], trial["gps_xy"]
    with pytest.raises(ValueError, match=r"^estimate\(\): argument 'solvr': "):
        biasreg.estimate(*args, solvr="gauss-newton")
    with pytest.raises(ValueError, match=r"^estimate\(\): argument 'estimator': unknown value"):
        biasreg.estimate(*args, estimator="nope")
    gps = trial["gps_xy"].copy()
    gps[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"^estimate\(\): gps_xy\[2, 1\]: "):
        biasreg.estimate(*args[:3], gps)
    with pytest.raises(ValueError, match=r"^run\(\): argument 'trials' must be 1 to 1e9"):
        biasreg.run(QUICK, trials=0)
    with pytest.raises(ValueError, match=r"^run\(\): argument 'threads'"):
        biasreg.run(QUICK, threads=0)
    for text in ("command line", "--set", "arrays:"):
        try:
            biasreg.estimate(*args, solvr="x")
        except ValueError as e:
            assert text not in str(e)
    # Arrays of the wrong shape: the argument and the shape found.
    n = len(trial["time_s"])
    with pytest.raises(ValueError, match=rf"^estimate\(\): argument 'gps_xy' must have shape "
                                         rf"\({n}, 2\), found shape \(2, {n}\)$"):
        biasreg.estimate(*args[:3], trial["gps_xy"].T)
    with pytest.raises(ValueError, match=rf"^estimate\(\): argument 'range_m' must have shape "
                                         rf"\({n},\), found shape \(3,\)$"):
        biasreg.estimate(args[0], args[1][:3], *args[2:])
    with pytest.raises(ValueError, match=r"^estimate\(\): argument 'bearing_rad': "):
        biasreg.estimate(args[0], args[1], ["a"] * n, args[3])


class HalfStateful:  # reset and update, but no estimate
    def reset(self, sensors):
        pass

    def update(self, reports):
        pass


def test_a_half_stateful_estimator_is_named_with_what_it_lacks():
    with pytest.raises(TypeError, match=r"'half' has reset\(\), update\(\) but not estimate\(\)"):
        biasreg.run(QUICK, trials=2, estimators={"half": HalfStateful})


def test_a_runs_result_says_what_made_it():
    out = biasreg.run(QUICK, trials=3, seed=11, return_trials=True)
    p = out["provenance"]
    assert p["version"] == biasreg.__version__ and p["build"] == biasreg.__build__
    assert p["config_text"] == open(QUICK).read()
    assert p["overrides"] == {"run.trials": 3, "run.seed": 11}
    assert (p["trials"], p["seed"]) == (3, 11)
    status = out["scenarios"][0]["estimators"]["wnls"]["trials"]["status"]
    assert status.shape == (3, 50) and status.dtype.kind == "U"
    assert set(status.ravel()) <= {"converged", "max_iterations", "singular", "non_physical",
                                   "poor_fit", "weak_geometry", "poor-fit", "max-iterations",
                                   "non-physical", "weak-geometry"}


# -------------------------------------------------- docstrings and version

def stub_functions():
    tree = ast.parse(open(STUB).read())
    return {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}


def test_the_stub_carries_the_modules_docstrings_and_parameters():
    stub = stub_functions()
    assert set(PUBLIC) <= set(stub)
    for name in PUBLIC:
        runtime = getattr(biasreg, name).__doc__
        documented = ast.get_docstring(stub[name])
        assert runtime.rstrip().endswith(documented), name  # after pybind11's signature line
        for section in ("Parameters", "Returns", "Raises", "Examples"):
            if name == "estimators" and section == "Parameters":
                continue
            assert f"\n{section}\n{'-' * len(section)}\n" in documented, (name, section)
        signature = runtime.splitlines()[0]
        bound = re.findall(r"(\w+): ", signature[signature.index("("):])
        args = [a.arg for a in stub[name].args.args]
        assert bound == args, name
    assert ast.get_docstring(ast.parse(open(STUB).read())) == biasreg.__doc__


def test_version_is_the_projects():
    cmake = open(os.path.join(SOURCE, "CMakeLists.txt")).read()
    version = re.search(r"project\(biasreg VERSION ([0-9.]+)", cmake).group(1)
    assert biasreg.__version__ == version
    # The program says the same version and build, and so does a run's summary.
    line = subprocess.run([PROGRAM, "--version"], capture_output=True, text=True,
                          check=True).stdout.strip()
    assert line == f"biasreg {biasreg.__version__} (build {biasreg.__build__})"


def test_a_stateful_instance_in_two_threads_scores_as_its_class_in_one():
    one = biasreg.run(QUICK, trials=20, threads=1, estimators={"r": RecursiveMean})
    instance = RecursiveMean()
    two = biasreg.run(QUICK, trials=20, threads=2, estimators={"r": instance})
    assert not hasattr(instance, "information")  # each thread had a copy of its own
    for a, b in zip(one["scenarios"], two["scenarios"]):
        assert a["estimators"]["r"]["rmse"].tobytes() == b["estimators"]["r"]["rmse"].tobytes()


def test_a_stateful_estimators_errors_reach_the_caller():
    class NeedsArgument(RecursiveMean):
        def __init__(self, x):
            pass

    class BadReset(RecursiveMean):
        def reset(self, sensors):
            raise RuntimeError("reset failed")

    for threads in (1, 2):
        with pytest.raises(TypeError, match="missing 1 required positional argument"):
            biasreg.run(QUICK, trials=4, threads=threads, estimators={"bad": NeedsArgument})
        with pytest.raises(RuntimeError, match="reset failed"):
            biasreg.run(GENERAL, trials=2, threads=threads, estimators={"bad": BadReset})
    with pytest.raises(TypeError, match=r"^run\(\): argument 'estimators': 'bad' is neither"):
        biasreg.run(QUICK, trials=2, estimators={"bad": 3})

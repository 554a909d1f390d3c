"""Radar bias estimation from Python: the estimators, the simulated trials,
the bounds and the Monte Carlo of the `biasreg` command, in memory.

simulate, bound and run take a config of either form, the paper's one radar
or the general form's [[radar]], [[reference]] and run.duration_s (DESIGN 8),
and answer in its terms.  Bad input raises ValueError naming the argument,
the array cell or the config key at fault.

Attributes
----------
__version__ : str
    The project's version, e.g. "0.1.0" (`biasreg --version` prints the same).
__build__ : str
    The build: `git describe` of the sources it was built from, or
    "<version> (not built from a git checkout)".
"""
from os import PathLike
from typing import Any, Callable, Dict, List, Mapping, Optional, Protocol, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
__build__: str

Config = Union[str, PathLike, Mapping[str, Any]]
Array = npt.ArrayLike
Reports = Dict[str, np.ndarray]
Sensors = Dict[str, Any]

# Paper form: fn(time_s, range_m, bearing_rad, gps_xy[, sensors]) -> (bias (2,), covariance (2, 2)).
PaperEstimator = Callable[..., Tuple[Array, Array]]
# General form: fn(reports[, sensors]) -> (biases (P,), covariance (P, P)).
GeneralEstimator = Callable[..., Tuple[Array, Array]]


class StatefulEstimator(Protocol):
    """A user estimator that keeps its own state within a trial."""

    def reset(self, sensors: Sensors) -> None: ...
    def update(self, reports: Reports) -> None: ...
    def estimate(self) -> Tuple[Array, Array]: ...


UserEstimator = Union[PaperEstimator, GeneralEstimator, StatefulEstimator,
                      type]


def estimate(time_s: Array, range_m: Array, bearing_rad: Array, gps_xy: Array,
             estimator: str = "wnls", sigma_range: float = 1.0, sigma_bearing: float = 0.01,
             sigma_gps: float = 10.0, **options: Any) -> Dict[str, Any]:
    """Estimate the paper model's two biases from N steps.

    Parameters
    ----------
    time_s, range_m, bearing_rad : array_like, shape (N,)
        The radar's reports: stamp (s), range (m) and bearing (rad).
    gps_xy : array_like, shape (N, 2)
        The GPS fixes relative to the radar's site (m).
    estimator : str, default "wnls"
        Any paper-model estimator of ``estimators()``.
    sigma_range, sigma_bearing, sigma_gps : float
        The noise standard deviations (m, rad, m), 1e-9 to 1e6.
    **options
        The estimator's options (see ``estimators()[name]['options']``),
        e.g. ``solver='levenberg-marquardt'``.

    Returns
    -------
    dict
        The JSON of ``biasreg estimate``: range_bias_m, bearing_bias_rad,
        covariance (2 x 2), converged, status, iterations, final_cost, steps.

    Raises
    ------
    ValueError
        A bad argument, option or value, named as the argument
        (``estimate(): argument 'solver': ...``) or the array cell
        (``estimate(): range_m[3]: ...``).

    Examples
    --------
    >>> import biasreg
    >>> trial = biasreg.simulate("configs/quick.toml")
    >>> r = biasreg.estimate(trial["time_s"], trial["range_m"], trial["bearing_rad"],
    ...                      trial["gps_xy"])
    >>> sorted(r)[:2]
    ['bearing_bias_rad', 'converged']
    """


def estimate_reports(reports: Mapping[str, Array], sensors: Config,
                     estimator: str = "trajectory-ml", **options: Any) -> Dict[str, Any]:
    """Estimate the general model's biases from recorded reports.

    Parameters
    ----------
    reports : dict of array_like, each of shape (N,)
        The report CSV's columns: time_s, sensor and target (names),
        range_m and bearing_rad (radar rows; NaN elsewhere), x_m and y_m
        (reference rows).  On the earth: range_m, azimuth_deg and altitude_m
        (radar rows), lat_deg, lon_deg and height_m (fixes).
    sensors : str, path or dict
        SENSORS.toml as a path, TOML text or a dict.
    estimator : str, default "trajectory-ml"
        Any general-model estimator of ``estimators()``.
    **options
        The estimator's options.

    Returns
    -------
    dict
        The JSON of ``biasreg estimate --config``.

    Raises
    ------
    ValueError
        A bad argument or report, named as the argument or the cell
        (``estimate_reports(): reports['sensor'][3]: unknown sensor ...``).

    Examples
    --------
    >>> trial = biasreg.simulate("configs/atc.toml")
    >>> r = biasreg.estimate_reports(trial, "configs/atc.toml")
    """


def simulate(config: Config, scenario: Union[int, str] = 0, trial: int = 0) -> Dict[str, Any]:
    """Draw one trial of a config, exactly the one ``run`` draws.

    Parameters
    ----------
    config : str, path or dict
        A run config as a path, TOML text or a dict.
    scenario : int or str, default 0
        The scenario by index or by name.
    trial : int, default 0
        The trial's index (its random stream).

    Returns
    -------
    dict
        Paper form: 'time_s', 'range_m', 'bearing_rad' (N,), 'gps_xy' and
        'truth_xy' (N, 2).
        General form: the N reports in stamp order as the report CSV's
        columns, 'time_s', 'sensor', 'target' (names), 'range_m',
        'bearing_rad' (radar rows, NaN elsewhere), 'x_m', 'y_m' (reference
        rows), with 'sensor_kind' ('radar' or 'reference'), 'sensor_index'
        (into the radars, then the references) and 'target_index'; the
        truth: 'truth_xy' (N, 2), 'parameters' [(radar, bias)] and 'bias'
        (P,); 'evaluation_time_s' and 'evaluation_reports' (E,: how many
        reports an estimator gets at each evaluation).

    Raises
    ------
    ValueError
        A bad config, a scenario index out of range or a name that is not
        a scenario's (the message lists the names), a negative trial.

    Examples
    --------
    >>> trial = biasreg.simulate("configs/quick.toml", scenario="cv")
    >>> trial["gps_xy"].shape[1]
    2
    """


def bound(config: Config) -> Dict[str, Any]:
    """The bounds of a config, per scenario.

    Parameters
    ----------
    config : str, path or dict
        A run config as a path, TOML text or a dict.

    Returns
    -------
    dict
        'parameters' and 'scenarios', each scenario with 'name' and 'time_s'.
        Paper form, per step: 'crlb_sqrt' (C1) and 'g4_sqrt' (G4, the motion
        model known), each (N, 2) (range m, bearing rad).
        General form, per evaluation: 'g4_sqrt' (E, P) in the order of
        'parameters' [(radar, bias)]; inf while not yet determined.

    Raises
    ------
    ValueError
        A bad config.

    Examples
    --------
    >>> b = biasreg.bound("configs/quick.toml")
    >>> b["scenarios"][0]["crlb_sqrt"].shape[1]
    2
    """


def run(config: Config, trials: Optional[int] = None, threads: Optional[int] = None,
        seed: Optional[int] = None, estimators: Mapping[str, UserEstimator] = ...,
        out: Optional[str] = None, return_trials: bool = False) -> Dict[str, Any]:
    """Run the Monte Carlo of a config (its base run, without a [sweep]).

    Parameters
    ----------
    config : str, path or dict
        A run config as a path, TOML text or a dict.
    trials, seed : int, optional
        Override run.trials (1 to 1e9) and run.seed.
    threads : int, optional
        Threads, 1 to 1024.  By default all cores, but one thread when
        `estimators` is given: a Python estimator holds the GIL while it
        runs, so more threads only wait for each other.  The results are the
        same for any thread count.
    estimators : dict of str to estimator
        Estimators written in Python, scored on the same trials as the
        config's.  Each is a function or a stateful object:

        * Paper form: ``fn(time_s, range_m, bearing_rad, gps_xy)`` called
          at step n with the first n steps, returning (bias (2,),
          covariance (2, 2)).
        * General form: ``fn(reports)`` called at each evaluation time with
          the reports stamped up to it (the report columns of simulate),
          returning (biases (P,), covariance (P, P)) in the order of
          bound()'s 'parameters'.
        * A function with one positional parameter more (without a default,
          or named ``sensors``) is also given the sensors:
          ``fn(reports, sensors)``, where `sensors` is
          {'radars': [{'name', 'site_m', 'sigma_range_m',
          'sigma_bearing_rad', 'estimated' [bias names], 'known_biases'
          {name: value}}], 'references': [{'name', 'sigma_m'}],
          'parameters' [(radar, bias)], 'earth'} (the paper form's radar
          is 'radar' at the origin, its reference 'gps').
        * an object (or a class, made once per thread) with
          ``reset(sensors)``, called at the start of each trial,
          ``update(reports)``, called at each evaluation with only the
          reports since the previous one (in the paper form the new step,
          as a dict of time_s, range_m, bearing_rad, gps_xy), and
          ``estimate() -> (x, covariance)``.  An instance is used as it is
          in one thread, deep-copied per thread in several.
    out : str, optional
        Also write the output folder as ``biasreg run --out`` does.
    return_trials : bool, default False
        Also give every trial's estimates (kept only when asked).

    Returns
    -------
    dict
        summary.json's document with arrays added to each estimator.
        Paper form: 'rmse' (N, 2) and 'nees' (N,) per step.  General form:
        'rmse' (E, P) and 'nees' (E,) per evaluation, at the scenario's 'time_s'
        (E,); NaN where no trial had a usable covariance.  With
        `return_trials`, each estimator's 'trials': 'estimate' (T, E, P),
        'covariance' (T, P, P) at the last evaluation, 'nees' (T, E),
        'status' (T, E) and 'final_status' (T,), by trial index (T trials,
        E evaluations or paper steps, P estimated biases).  'provenance':
        what made the run, as in summary.json (version, build, the config's
        text, its overrides, seed, trials, threads, date, host).

    Raises
    ------
    ValueError
        A bad config or argument (``run(): argument 'trials' ...``), or a
        user estimator's answer of the wrong shape.
    KeyboardInterrupt
        Ctrl-C, which stops the run promptly.
    Exception
        A user estimator's exception stops the run and is raised.

    Examples
    --------
    >>> s = biasreg.run("configs/quick.toml", trials=20, return_trials=True)
    >>> s["scenarios"][0]["estimators"]["wnls"]["trials"]["estimate"].shape[0]
    20
    """


def estimators() -> Dict[str, Dict[str, Any]]:
    """Every registered estimator.

    Returns
    -------
    dict
        Per name: 'summary', 'models' and 'options' {key: (default, meaning)}.

    Raises
    ------
    Nothing: it takes no arguments.

    Examples
    --------
    >>> "wnls" in biasreg.estimators()
    True
    """

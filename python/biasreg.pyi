"""Type stubs of the biasreg extension module (see help(biasreg)).

simulate, bound and run take a config of either form, the paper's or the
general one (DESIGN 8), and answer in its terms; see their docstrings.
"""
from os import PathLike
from typing import Any, Callable, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

Config = Union[str, PathLike, Mapping[str, Any]]
Array = npt.ArrayLike

# Paper form: fn(time_s, range_m, bearing_rad, gps_xy) -> (bias (2), covariance (2 x 2)).
PaperEstimator = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], Tuple[Array, Array]]
# General form: fn(reports) -> (biases (P), covariance (P x P)), `reports` the
# report columns of simulate() stamped up to the evaluation time.
GeneralEstimator = Callable[[dict], Tuple[Array, Array]]

def estimate(time_s: Array, range_m: Array, bearing_rad: Array, gps_xy: Array,
             estimator: str = "wnls", sigma_range: float = 1.0, sigma_bearing: float = 0.01,
             sigma_gps: float = 10.0, **options: Any) -> dict: ...
def estimate_reports(reports: Mapping[str, Array], sensors: Config,
                     estimator: str = "trajectory-ml", **options: Any) -> dict: ...
def simulate(config: Config, scenario: int = 0, trial: int = 0) -> dict: ...
def bound(config: Config) -> dict: ...
def run(config: Config, trials: Optional[int] = None, threads: Optional[int] = None,
        seed: Optional[int] = None,
        estimators: Mapping[str, Union[PaperEstimator, GeneralEstimator]] = ...,
        out: Optional[str] = None) -> dict: ...
def estimators() -> dict: ...

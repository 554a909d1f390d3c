"""Type stubs of the biasreg extension module (see help(biasreg))."""
from os import PathLike
from typing import Any, Callable, Mapping, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

Config = Union[str, PathLike, Mapping[str, Any]]
Array = npt.ArrayLike

def estimate(time_s: Array, range_m: Array, bearing_rad: Array, gps_xy: Array,
             estimator: str = "wnls", sigma_range: float = 1.0, sigma_bearing: float = 0.01,
             sigma_gps: float = 10.0, **options: Any) -> dict: ...
def estimate_reports(reports: Mapping[str, Array], sensors: Config,
                     estimator: str = "trajectory-ml", **options: Any) -> dict: ...
def simulate(config: Config, scenario: int = 0, trial: int = 0) -> dict: ...
def bound(config: Config) -> dict: ...
def run(config: Config, trials: Optional[int] = None, threads: Optional[int] = None,
        seed: Optional[int] = None,
        estimators: Mapping[str, Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                                          Tuple[Array, Array]]] = ...,
        out: Optional[str] = None) -> dict: ...
def estimators() -> dict: ...

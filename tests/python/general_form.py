"""The small general-form config the Python tests share: two radars (P = 4),
ADS-B on one of two targets, three evaluations of 60 s; a second scenario
with one target.  general_config() sets its trials, seed and the east radar's
scan phase; `more` is appended (e.g. another [[estimator]])."""


def general_config(trials, seed, east_phase_s=None, more=""):
    phase = "" if east_phase_s is None else f"scan_phase_s = {east_phase_s}\n"
    return f"""
[run]
trials = {trials}
duration_s = 60.0
report_period_s = 20.0
seed = {seed}

[[radar]]
name = "west"
site_m = [-8000.0, 0.0]
scan_period_s = 2.0
sigma_range_m = 5.0
sigma_bearing_rad = 0.002
range_bias_m = 20.0
bearing_bias_rad = 0.01

[[radar]]
name = "east"
site_m = [8000.0, 1000.0]
scan_period_s = 3.0
{phase}sigma_range_m = 8.0
sigma_bearing_rad = 0.003
range_bias_m = -10.0
bearing_bias_rad = -0.005

[[reference]]
name = "adsb"
period_s = 2.0
sigma_m = 10.0
targets = ["a1"]

[[scenario]]
name = "two"

[[scenario.target]]
name = "a1"
motion = "constant-velocity"
position_m = [2000.0, 15000.0]
velocity_mps = [-120.0, 30.0]

[[scenario.target]]
name = "a2"
motion = "constant-velocity"
position_m = [-3000.0, -12000.0]
velocity_mps = [100.0, 80.0]

[[scenario]]
name = "one"

[[scenario.target]]
name = "a1"
motion = "constant-velocity"
position_m = [0.0, 20000.0]
velocity_mps = [150.0, 0.0]

[[estimator]]
name = "ml"
kind = "trajectory-ml"
""" + more

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
PSINS_MAT = (DATA / "psins-vehicle" / "insgpseo_tc.mat").resolve()
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "process_psins_vehicle.toml"


@pytest.fixture(scope="session")
def psins_mat():
    if not PSINS_MAT.is_file():
        pytest.skip(f"real data not found: {PSINS_MAT} (../shared/data absent)")
    return PSINS_MAT


# The GEONET-0759 static case (synthetic CSV IMU in GPS time + the station's real RINEX),
# shared by the RINEX, recovery and ZUPT/ZARU tests.
STATION_IMU = {"gyro_bias": "0.01 deg/h", "accel_bias": "0.05 mg", "arw": "0.003 deg/sqrt(h)",
               "vrw": "0.001 m/s/sqrt(h)", "gyro_bi": "0.001 deg/h", "accel_bi": "0.001 mg"}


def station_toml(obs, nav, *, run: str = "", imu: dict | None = None, on_bad: str | None = "error",
                 init: str = "", filter_: str = "", extra: str = "") -> str:
    """Process config of the 0759 static case: CSV ``imu.csv`` (rates in rad/s and m/s^2,
    50 Hz, GPS seconds of week), the station's RINEX, static gyrocompass start. ``imu``
    replaces the error-model keys, ``run``/``init``/``filter_`` add lines to their
    sections, ``extra`` appends sections; ``on_bad = None`` keeps the reader's default."""
    model = "\n".join(f'{k} = "{v}"' for k, v in (STATION_IMU if imu is None else imu).items())
    bad = f'on_bad = "{on_bad}"\n' if on_bad is not None else ""
    return f"""
[run]
plots = false
{run}
[imu]
format = "csv"
path = "imu.csv"
{bad}{model}
[imu.layout]
kind = "rate"
gyro_unit = "rad/s"
accel_unit = "m/s^2"
time = "t"
time_scale = "gps_sow"
rate_hz = "50 Hz"
[gnss]
format = "rinex"
obs = "{obs}"
nav = "{nav}"
pr_sigma = "1.5 m"
pr_sigma_el = "0.5 m"
[init]
mode = "static"
heading = "gyrocompass"
min_static = "60 s"
pos_sigma = "5 m"
vel_sigma = "0.05 m/s"
att_sigma = ["0.05 deg", "0.05 deg", "0.5 deg"]
{init}
[filter]
cov_rate = "10 Hz"
{filter_}
{extra}"""

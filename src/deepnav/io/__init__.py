"""Reading recorded data: IMU logs, PSINS files, reference trajectories; atomic output.

All readers return SI arrays (rad, m, m/s, s) and raise :class:`InputError`
(a ``ValueError``) whose message names the file, line and column.

The names below are loaded on first use (PEP 562): ``from deepnav.io import
read_imu_csv`` works as before, but importing a light module of the package
(``deepnav.io.errors``, ``deepnav.io.atomic``; ``deepnav spp`` needs only those) does
not load the IMU and reference readers.
"""
from .errors import InputError

__all__ = [
    "InputError", "ImuLayout", "ImuLog", "QualityIssue", "QualityReport", "read_imu_csv",
    "PsinsHeader", "read_psins_imu", "read_psins_tc_mat", "ReferenceLayout",
    "ReferenceTrajectory", "read_reference_csv", "read_rtklib_pos",
]

_LAZY = {
    "ImuLayout": "imu_readers", "ImuLog": "imu_readers", "QualityIssue": "imu_readers",
    "QualityReport": "imu_readers", "read_imu_csv": "imu_readers",
    "PsinsHeader": "psins", "read_psins_imu": "psins", "read_psins_tc_mat": "psins",
    "ReferenceLayout": "reference", "ReferenceTrajectory": "reference",
    "read_reference_csv": "reference", "read_rtklib_pos": "reference",
}


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

"""Reading recorded data: IMU logs, PSINS files, reference trajectories; atomic output.

All readers return SI arrays (rad, m, m/s, s) and raise :class:`InputError`
(a ``ValueError``) whose message names the file, line and column.
"""
from .errors import InputError
from .imu_readers import ImuLayout, ImuLog, QualityIssue, QualityReport, read_imu_csv
from .psins import PsinsHeader, read_psins_imu, read_psins_tc_mat
from .reference import ReferenceLayout, ReferenceTrajectory, read_reference_csv, read_rtklib_pos

__all__ = [
    "InputError", "ImuLayout", "ImuLog", "QualityIssue", "QualityReport", "read_imu_csv",
    "PsinsHeader", "read_psins_imu", "read_psins_tc_mat", "ReferenceLayout",
    "ReferenceTrajectory", "read_reference_csv", "read_rtklib_pos",
]

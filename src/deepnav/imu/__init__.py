"""Inertial instruments: the paper's 27-parameter error model, specs/grades, simulator."""
from .grades import IMU_GRADES, ImuSpec, draw_errors
from .model import ACCEL_NAMES, GYRO_NAMES, PARAM_NAMES, ImuErrors, apply_errors, compensate
from .simulator import ImuOutput, simulate_imu

__all__ = ["IMU_GRADES", "ImuSpec", "draw_errors", "ACCEL_NAMES", "GYRO_NAMES", "PARAM_NAMES",
           "ImuErrors", "apply_errors", "compensate", "ImuOutput", "simulate_imu"]

"""IMU specifications (3-sigma values of the constant errors, plus noise) and presets.

Every number is SI here; the preset table converts once from the datasheet units.
A constant error parameter is drawn as ``x ~ N(0, (spec_3sigma / 3)^2)``.

Noise model (per axis, independent)::

    angle random walk     dtheta_noise_k ~ N(0, ARW^2 T)            ARW [rad/sqrt(s)]
    velocity random walk  dv_noise_k     ~ N(0, VRW^2 T)            VRW [m/s/sqrt(s)]
    bias instability      x_k = a x_{k-1} + sigma sqrt(1 - a^2) w_k, a = exp(-T/tau)
                          (first-order Gauss-Markov, added as x_k T to the increment)
    quantization          output_k = q (round(S_k/q) - round(S_{k-1}/q)),  S_k the
                          running sum of the continuous increments (remainder carried)
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..constants import ARCSEC, DEG_PER_H, DEG_PER_SQRT_H, G0, MG, MICRO_G, PPM
from .model import ImuErrors

__all__ = ["ImuSpec", "IMU_GRADES", "draw_errors"]


@dataclass(frozen=True)
class ImuSpec:
    """3-sigma constant-error specs and noise parameters (SI)."""

    accel_bias: float          # m/s^2 (3-sigma)
    accel_sf: float            # - (3-sigma)
    accel_misalign: float      # rad (3-sigma)
    accel_k2: float            # 1/(m/s^2) (3-sigma)
    gyro_drift: float          # rad/s (3-sigma)
    gyro_sf: float             # -
    gyro_misalign: float       # rad
    arw: float = 0.0           # rad/sqrt(s)
    vrw: float = 0.0           # m/s/sqrt(s)
    gyro_bi_sigma: float = 0.0  # rad/s (1-sigma steady state of the Gauss-Markov bias)
    gyro_bi_tau: float = 3600.0  # s
    accel_bi_sigma: float = 0.0  # m/s^2
    accel_bi_tau: float = 3600.0  # s
    gyro_quantum: float = 0.0  # rad per count (0: none)
    accel_quantum: float = 0.0  # m/s per count
    rate_hz: float = 200.0

    def sigma_vector(self) -> np.ndarray:
        """1-sigma of the 27 constant parameters, in :data:`deepnav.imu.model.PARAM_NAMES` order."""
        a = [self.accel_bias] * 3 + [self.accel_sf] * 3 + [self.accel_misalign] * 6 + [self.accel_k2] * 3
        g = [self.gyro_drift] * 3 + [self.gyro_sf] * 3 + [self.gyro_misalign] * 6
        return np.array(a + g) / 3.0

    def noiseless(self) -> "ImuSpec":
        return replace(self, arw=0.0, vrw=0.0, gyro_bi_sigma=0.0, accel_bi_sigma=0.0,
                       gyro_quantum=0.0, accel_quantum=0.0)


def draw_errors(spec: ImuSpec, rng: np.random.Generator) -> ImuErrors:
    """Draw one IMU's constant errors from the 3-sigma specs with an explicit generator."""
    return ImuErrors.from_vector(rng.standard_normal(27) * spec.sigma_vector())


IMU_GRADES: dict[str, ImuSpec] = {
    # The paper's Table 1 (all 3-sigma). The paper gives no noise figures: the ARW and
    # VRW below are assumptions typical of a ring-laser-gyro / quartz-accelerometer
    # navigation-grade unit (e.g. Honeywell GG1320 ARW <= 0.0035 deg/sqrt(h); quartz
    # pendulous accelerometers ~10 ug/sqrt(Hz)); set them to 0 for the paper's bare model.
    "paper": ImuSpec(
        accel_bias=2e-4 * G0, accel_sf=2e-4, accel_misalign=20 * ARCSEC, accel_k2=2e-5 / G0,
        gyro_drift=0.1 * DEG_PER_H, gyro_sf=3e-5, gyro_misalign=20 * ARCSEC,
        arw=0.003 * DEG_PER_SQRT_H, vrw=10 * MICRO_G,
    ),
    # Representative tactical grade (ranges of Groves, "Principles of GNSS, Inertial and
    # Multisensor Integrated Navigation Systems", 2nd ed., 2013, sec. 4.4: gyro bias
    # 1-10 deg/h, accel bias 1-10 mg, ARW ~0.1 deg/sqrt(h)); HG1700-class numbers.
    "tactical": ImuSpec(
        accel_bias=3 * 1.0 * MG, accel_sf=3 * 300 * PPM, accel_misalign=3 * 100 * ARCSEC,
        accel_k2=3 * 20e-6 / G0, gyro_drift=3 * 1.0 * DEG_PER_H, gyro_sf=3 * 150 * PPM,
        gyro_misalign=3 * 100 * ARCSEC, arw=0.125 * DEG_PER_SQRT_H, vrw=65 * MICRO_G,
        gyro_bi_sigma=0.35 * DEG_PER_H, gyro_bi_tau=300.0, accel_bi_sigma=0.05 * MG,
        accel_bi_tau=300.0,
    ),
    # Representative industrial MEMS (Analog Devices ADIS16488A datasheet, rev. C:
    # in-run gyro bias stability 5.1 deg/h, ARW 0.26 deg/sqrt(h), accel in-run bias
    # 0.07 mg, VRW 0.029 m/s/sqrt(h); turn-on biases and scale factors taken at the
    # datasheet's typical repeatability, 3-sigma).
    "mems": ImuSpec(
        accel_bias=3 * 3.0 * MG, accel_sf=3 * 1000 * PPM, accel_misalign=3 * 0.05 * np.pi / 180,
        accel_k2=3 * 1e-4 / G0, gyro_drift=3 * 100 * DEG_PER_H, gyro_sf=3 * 1000 * PPM,
        gyro_misalign=3 * 0.05 * np.pi / 180, arw=0.26 * DEG_PER_SQRT_H,
        vrw=0.029 / 60.0, gyro_bi_sigma=5.1 * DEG_PER_H, gyro_bi_tau=100.0,
        accel_bi_sigma=0.07 * MG, accel_bi_tau=100.0,
    ),
}

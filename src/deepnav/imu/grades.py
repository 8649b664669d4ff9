"""IMU specifications (3-sigma values of the constant errors, plus noise) and presets.

Every number is SI here; the preset table converts once from the datasheet units.
A constant error parameter is drawn as ``x ~ N(0, (spec_3sigma / 3)^2)``; each
3-sigma may be one number shared by the axes or per axis (3 values; 6 for the
misalignments, order xy xz yx yz zx zy). Fixed per-axis truth values replace the
draws (the draw is still made so the random streams do not shift):
``fixed_accel_bias`` / ``fixed_gyro_bias`` (3,), ``fixed_accel_matrix`` /
``fixed_gyro_matrix`` (9, row-major ``S + M``: scale factors on the diagonal,
cross-couplings ``M[i, j]`` off it, Groves' ``M_a`` / ``M_g``), ``gyro_g_sens``
(9, row-major ``G_g``, rad/s per m/s^2; truth only, no filter state).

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
    fixed_accel_bias: tuple | None = None     # (3,) m/s^2, replaces the draw
    fixed_accel_matrix: tuple | None = None   # (9,) S + M row-major, -
    fixed_gyro_bias: tuple | None = None      # (3,) rad/s
    fixed_gyro_matrix: tuple | None = None    # (9,) E + N row-major, -
    gyro_g_sens: tuple | None = None          # (9,) G_g row-major, rad/s / (m/s^2), truth only

    def __post_init__(self):
        for name, n in (("accel_bias", 3), ("accel_sf", 3), ("accel_misalign", 6), ("accel_k2", 3),
                        ("gyro_drift", 3), ("gyro_sf", 3), ("gyro_misalign", 6)):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim > 1 or (v.ndim == 1 and v.size != n):
                raise ValueError(f"ImuSpec.{name}: expected one number or {n} per-axis values, "
                                 f"got {v.size}")
        for name, n in (("fixed_accel_bias", 3), ("fixed_accel_matrix", 9), ("fixed_gyro_bias", 3),
                        ("fixed_gyro_matrix", 9), ("gyro_g_sens", 9)):
            v = getattr(self, name)
            if v is not None and np.asarray(v, dtype=float).size != n:
                raise ValueError(f"ImuSpec.{name}: expected {n} values"
                                 f"{' (a 3x3 matrix)' if n == 9 else ''}, got {np.asarray(v).size}")
            if v is not None and not np.all(np.isfinite(np.asarray(v, dtype=float))):
                raise ValueError(f"ImuSpec.{name}: values must be finite")

    def sigma_vector(self) -> np.ndarray:
        """1-sigma of the 27 constant parameters, in :data:`deepnav.imu.model.PARAM_NAMES` order."""
        def ax(v, n):
            return np.broadcast_to(np.asarray(v, dtype=float), (n,))
        return np.concatenate([ax(self.accel_bias, 3), ax(self.accel_sf, 3), ax(self.accel_misalign, 6),
                               ax(self.accel_k2, 3), ax(self.gyro_drift, 3), ax(self.gyro_sf, 3),
                               ax(self.gyro_misalign, 6)]) / 3.0

    def noiseless(self) -> "ImuSpec":
        return replace(self, arw=0.0, vrw=0.0, gyro_bi_sigma=0.0, accel_bi_sigma=0.0,
                       gyro_quantum=0.0, accel_quantum=0.0)


def draw_errors(spec: ImuSpec, rng: np.random.Generator) -> ImuErrors:
    """Draw one IMU's constant errors from the 3-sigma specs with an explicit generator;
    the fixed values of the spec (module doc) then replace their draws."""
    from .model import MISALIGN_INDEX
    p = rng.standard_normal(27) * spec.sigma_vector()
    if spec.fixed_accel_bias is not None:
        p[0:3] = spec.fixed_accel_bias
    if spec.fixed_accel_matrix is not None:
        A = np.asarray(spec.fixed_accel_matrix, dtype=float).reshape(3, 3)
        p[3:6] = np.diag(A)
        p[6:12] = [A[i, j] for i, j in MISALIGN_INDEX]
    if spec.fixed_gyro_bias is not None:
        p[15:18] = spec.fixed_gyro_bias
    if spec.fixed_gyro_matrix is not None:
        A = np.asarray(spec.fixed_gyro_matrix, dtype=float).reshape(3, 3)
        p[18:21] = np.diag(A)
        p[21:27] = [A[i, j] for i, j in MISALIGN_INDEX]
    err = ImuErrors.from_vector(p)
    if spec.gyro_g_sens is not None:
        err = replace(err, G=np.asarray(spec.gyro_g_sens, dtype=float).reshape(3, 3))
    return err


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
    # Consumer MEMS (phones, wearables, cheap boards; the class of the processing preset
    # ``grade = "consumer"``, deepnav.process.presets): 1-sigma gyro bias 0.2 deg/s and
    # accelerometer bias 20 mg (the 0.1-0.3 deg/s and 10-30 mg), scale factors
    # 1 %, cross-axis 0.75 deg, ARW 0.35 deg/sqrt(h), VRW 0.12 m/s/sqrt(h), in-run bias
    # instability 0.01 deg/s and 0.5 mg over 60 s (the middle of the ranges).
    "consumer": ImuSpec(
        accel_bias=3 * 20.0 * MG, accel_sf=3 * 0.01, accel_misalign=3 * 0.75 * np.pi / 180,
        accel_k2=3 * 1e-4 / G0, gyro_drift=3 * 0.2 * np.pi / 180, gyro_sf=3 * 0.01,
        gyro_misalign=3 * 0.75 * np.pi / 180, arw=0.35 * DEG_PER_SQRT_H,
        vrw=0.12 / 60.0, gyro_bi_sigma=0.01 * np.pi / 180, gyro_bi_tau=60.0,
        accel_bi_sigma=0.5 * MG, accel_bi_tau=60.0,
    ),
}

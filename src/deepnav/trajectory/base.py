"""The truth container shared by every trajectory generator.

A :class:`Truth` is sampled on a uniform grid ``t_k = k * dt`` (processing time,
s since the run epoch, ``k = 0..N``) in the launch-inertial frame ``l`` of
:mod:`deepnav.frames`; any other frame is derived from it. Alongside the
samples it carries the **exact increments** over each interval
``[t_k, t_k+1]`` (``k = 0..N-1``)::

    dtheta_b[k] = integral w_ib_b dt          (rad)
    dv_b[k]     = integral f_b dt             (m/s)

taken in body axes as an ideal strapdown IMU would output them (the integrals
of the instantaneous rate and specific force along the *moving* body axes,
computed by high-order quadrature of the continuous truth, never by inverting
a strapdown algorithm), so that integrating them reproduces the trajectory
to the accuracy of the integration algorithm itself.

Shapes: ``t (N+1,)``; ``r_l, v_l, a_l, f_b, w_ib_b (N+1, 3)``;
``C_lb (N+1, 3, 3)``; ``dtheta_b, dv_b (N, 3)``. ``v_l`` is the inertial
velocity resolved in l; ``a_l`` the inertial acceleration (incl. gravitation);
``f_b = C_bl (a_l - G_l(r_l))``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..frames import LaunchFrame

__all__ = ["Truth"]


@dataclass(frozen=True)
class Truth:
    frame: LaunchFrame
    t: np.ndarray
    r_l: np.ndarray
    v_l: np.ndarray
    C_lb: np.ndarray
    f_b: np.ndarray
    w_ib_b: np.ndarray
    dtheta_b: np.ndarray
    dv_b: np.ndarray
    a_l: np.ndarray | None = None
    name: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.t.shape[0]
        for k in ("r_l", "v_l", "f_b", "w_ib_b"):
            a = getattr(self, k)
            if a.shape != (n, 3):
                raise ValueError(f"Truth.{k}: expected shape ({n}, 3), got {a.shape}")
        if self.C_lb.shape != (n, 3, 3):
            raise ValueError(f"Truth.C_lb: expected shape ({n}, 3, 3), got {self.C_lb.shape}")
        for k in ("dtheta_b", "dv_b"):
            a = getattr(self, k)
            if a.shape != (n - 1, 3):
                raise ValueError(f"Truth.{k}: expected shape ({n - 1}, 3), got {a.shape}")

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    def ecef(self):
        """(r_e, v_e, C_eb) time series in ECEF (v_e relative to the Earth)."""
        r_e, v_e = self.frame.to_ecef(self.t, self.r_l, self.v_l)
        C_eb = self.frame.dcm_el(self.t) @ self.C_lb
        return r_e, v_e, C_eb

    def geodetic(self):
        """(lat, lon, h) arrays (rad, rad, m)."""
        return self.frame.to_geodetic(self.t, self.r_l)

    def decimate(self, step: int) -> "Truth":
        """Every ``step``-th sample, with increments summed over the merged intervals
        (the angle increments are summed, which is exact only without coning: use for plots
        and measurement generation, not for strapdown)."""
        n = (self.n_samples - 1) // step
        idx = np.arange(0, n * step + 1, step)
        dth = self.dtheta_b[: n * step].reshape(n, step, 3).sum(axis=1)
        dv = self.dv_b[: n * step].reshape(n, step, 3).sum(axis=1)
        a = None if self.a_l is None else self.a_l[idx]
        return Truth(self.frame, self.t[idx], self.r_l[idx], self.v_l[idx], self.C_lb[idx],
                     self.f_b[idx], self.w_ib_b[idx], dth, dv, a, self.name, dict(self.meta))

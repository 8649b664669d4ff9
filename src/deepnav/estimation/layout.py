"""Error-state layout built from named blocks.

Every filter in deepnav estimates an error state whose layout is a sequence of
named blocks. The engine only reads the start indices of the navigation blocks
and, for each of the 27 instrument parameters of :mod:`deepnav.imu.model`, the
state index that holds its residual error (or -1 when not estimated), so any
subset of instrument blocks can be chosen without touching the engine.

Blocks and the meaning/sign of their states::

    pos   dr   = r_hat - r       (m), in the navigation frame (l or e)
    vel   dv   = v_hat - v       (m/s)
    att   phi  attitude error:   C_nb_hat = (I - [phi x]) C_nb   (rad)
    accel_bias  (b_x b_y b_z)     residual = true - estimated (m/s^2)
    accel_sf    (s_x s_y s_z)     (-)
    accel_mis   (m_xy ... m_zy)   (rad)
    accel_k2    (k2_x k2_y k2_z)  (1/(m/s^2))
    gyro_drift  (d_x d_y d_z)     (rad/s)
    gyro_sf     (e_x e_y e_z)     (-)
    gyro_mis    (n_xy ... n_zy)   (rad)
    gyro_g_sens (gg_xx gg_xy ... gg_zz)  g-dependent gyro bias G_g, row-major, residual
                true - estimated (rad/s per m/s^2): the gyro error ``G_g f_b`` (``f_b`` the
                specific force along body axes, m/s^2; imu.model); optional, in no preset
    clock       (cdt, cddt)       residual = true - estimated (m, m/s)
    clone       (cl_x, cl_y, cl_z, cl_cdt) stochastic clone for time-differenced carrier phase
                (TDCP): at each phase epoch the error of the antenna position
                (``dr + [a x] phi``, m, ``a = C_nb l_b``) and of ``cdt`` (m) are copied into
                these states (covariance and cross-covariances, :func:`deepnav.estimation.
                _steps.clone_step`); no dynamics, no process noise until the next phase
                epoch's TDCP rows use them (``_epoch.tdcp_rows``); in no preset
    isb_E, isb_C, isb_R, isb_J    inter-system bias of Galileo / BeiDou / GLONASS / QZSS
                (m): that system's receiver clock offset minus GPS's, including the
                fractional part of the system-time offset (GST/BDT - GPST) the
                broadcast does not remove and the receiver's inter-system hardware
                delay; residual = true - estimated; a random walk (FilterConfig.isb_rw)

Presets: ``paper38`` (all of them, the paper's 38 states) and ``bias17``
(pos, vel, att, accel_bias, gyro_drift, clock: the textbooks' 17-state filter).
The kernels take :attr:`StateLayout.instrument_index` (36,): the 27 parameters of
``imu.model`` then the 9 entries of G_g; :attr:`StateLayout.param_index` stays (27,).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..imu.model import ACCEL_NAMES, GYRO_NAMES, PARAM_NAMES

__all__ = ["BLOCKS", "GSENS_NAMES", "StateLayout", "LAYOUT_PRESETS", "SYSTEMS", "system_of"]

_AX = ("x", "y", "z")
# g-dependent gyro bias G_g (3x3, row-major; row = gyro axis, column = specific-force axis)
GSENS_NAMES = tuple(f"gg_{a}{b}" for a in _AX for b in _AX)
BLOCKS: dict[str, tuple[str, ...]] = {
    "pos": tuple(f"dr_{a}" for a in _AX),
    "vel": tuple(f"dv_{a}" for a in _AX),
    "att": tuple(f"phi_{a}" for a in _AX),
    "accel_bias": tuple(ACCEL_NAMES[0:3]),
    "accel_sf": tuple(ACCEL_NAMES[3:6]),
    "accel_mis": tuple(ACCEL_NAMES[6:12]),
    "accel_k2": tuple(ACCEL_NAMES[12:15]),
    "gyro_drift": tuple(GYRO_NAMES[0:3]),
    "gyro_sf": tuple(GYRO_NAMES[3:6]),
    "gyro_mis": tuple(GYRO_NAMES[6:12]),
    "gyro_g_sens": GSENS_NAMES,
    "clock": ("cdt", "cddt"),
    "clone": ("cl_x", "cl_y", "cl_z", "cl_cdt"),
    "isb_E": ("isb_E",),
    "isb_C": ("isb_C",),
    "isb_R": ("isb_R",),
    "isb_J": ("isb_J",),
}
# system index of the measurement tables (GnssEpochs.sys_idx): GPS is the reference clock
SYSTEMS = "GECRJ"
NAV_BLOCKS = ("pos", "vel", "att")
UNITS = {"pos": "m", "vel": "m/s", "att": "rad", "accel_bias": "m/s^2", "accel_sf": "-",
         "accel_mis": "rad", "accel_k2": "1/(m/s^2)", "gyro_drift": "rad/s", "gyro_sf": "-",
         "gyro_mis": "rad", "gyro_g_sens": "rad/s/(m/s^2)", "clock": "m, m/s", "clone": "m", "isb_E": "m", "isb_C": "m", "isb_R": "m", "isb_J": "m"}

LAYOUT_PRESETS = {
    "paper38": ("pos", "vel", "att", "accel_bias", "accel_sf", "accel_mis", "accel_k2", "gyro_drift", "gyro_sf",
                "gyro_mis", "clock"),
    "bias17": ("pos", "vel", "att", "accel_bias", "gyro_drift", "clock"),
    # + scale factors: a consumer gyro's 1 % scale factor turns every 360 deg of turning
    # into 3.6 deg of heading error (process grade presets)
    "sf23": ("pos", "vel", "att", "accel_bias", "accel_sf", "gyro_drift", "gyro_sf", "clock"),
    # + gyro misalignments (cross-axis): a hand turns the device about every axis
    "sf29": ("pos", "vel", "att", "accel_bias", "accel_sf", "gyro_drift", "gyro_sf", "gyro_mis", "clock"),
    "nav9": ("pos", "vel", "att", "clock"),
}


def system_of(sat: str, default: int | None = None) -> int:
    """System index (in ``SYSTEMS``) of a satellite name such as 'G05', 'C12', 'E11'.
    Other letters (SBAS 'S', NavIC 'I') give ``default`` (the measurement tables use 0:
    such satellites are taken on the GPS clock), or raise when ``default`` is None."""
    i = SYSTEMS.find(str(sat)[:1].upper())
    if i < 0:
        if default is not None:
            return int(default)
        raise ValueError(f"satellite {sat!r}: unknown system letter (known: {', '.join(SYSTEMS)})")
    return i


@dataclass(frozen=True)
class StateLayout:
    blocks: tuple[str, ...]

    def __post_init__(self):
        for b in self.blocks:
            if b not in BLOCKS:
                raise ValueError(f"unknown state block {b!r}; known blocks: {', '.join(BLOCKS)}")
        if len(set(self.blocks)) != len(self.blocks):
            raise ValueError(f"state blocks listed twice in {self.blocks}")
        for b in NAV_BLOCKS:
            if b not in self.blocks:
                raise ValueError(f"state layout must contain the navigation block {b!r}")

    @classmethod
    def preset(cls, name: str) -> "StateLayout":
        if name not in LAYOUT_PRESETS:
            raise ValueError(f"unknown layout preset {name!r}; known: {', '.join(LAYOUT_PRESETS)}")
        # canonical order
        return cls(tuple(b for b in BLOCKS if b in LAYOUT_PRESETS[name]))

    @cached_property
    def slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for b in self.blocks:
            n = len(BLOCKS[b])
            out[b] = slice(i, i + n)
            i += n
        return out

    def __getattr__(self, name):
        # layout.accel_bias -> slice
        if name in BLOCKS:
            sl = self.slices.get(name)
            if sl is None:
                raise AttributeError(f"block {name!r} is not in this layout {self.blocks}")
            return sl
        raise AttributeError(name)

    def __contains__(self, block: str) -> bool:
        return block in self.blocks

    @cached_property
    def n(self) -> int:
        return sum(len(BLOCKS[b]) for b in self.blocks)

    @cached_property
    def labels(self) -> list[str]:
        return [lab for b in self.blocks for lab in BLOCKS[b]]

    @cached_property
    def param_index(self) -> np.ndarray:
        """(27,) int: state index of each instrument parameter, -1 if not estimated."""
        idx = -np.ones(27, dtype=np.int64)
        lab = {l: i for i, l in enumerate(self.labels)}
        for k, name in enumerate(PARAM_NAMES):
            idx[k] = lab.get(name, -1)
        return idx

    @cached_property
    def instrument_index(self) -> np.ndarray:
        """(36,) int: :attr:`param_index` followed by the state index of each G_g entry
        (row-major ``gg_xx .. gg_zz``; -1 when the block ``gyro_g_sens`` is absent). The
        kernels (F, feedback, compensation) take this one."""
        idx = -np.ones(36, dtype=np.int64)
        idx[:27] = self.param_index
        if "gyro_g_sens" in self.blocks:
            idx[27:] = np.arange(self.slices["gyro_g_sens"].start, self.slices["gyro_g_sens"].stop)
        return idx

    @cached_property
    def isb_index(self) -> np.ndarray:
        """(5,) int: state index of the inter-system bias of each system of ``SYSTEMS``
        ('GECRJ'; GPS, the reference, is always -1), -1 if not estimated."""
        idx = -np.ones(5, dtype=np.int64)
        for k, c in enumerate(SYSTEMS[1:], start=1):
            b = f"isb_{c}"
            if b in self.blocks:
                idx[k] = self.slices[b].start
        return idx

    @cached_property
    def clone_index(self) -> int:
        """First state of the TDCP clone block (``cl_x``), -1 when absent."""
        return self.start("clone")

    def start(self, block: str) -> int:
        sl = self.slices.get(block)
        return -1 if sl is None else sl.start

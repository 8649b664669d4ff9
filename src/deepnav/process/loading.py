"""Inputs: the IMU log and the GNSS measurements named by the config, and the
GNSS-epoch -> IMU-sample time alignment."""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT
from ..io.errors import InputError
from .config import GnssSource, ImuSource

__all__ = ["GnssData", "nav_from_psins_eph", "load_imu", "load_gnss", "align_epochs"]


@dataclass(frozen=True)
class GnssData:
    """Dense GNSS measurements: ``week0``; ``sow (E,)`` receiver tags (s of week0);
    ``sats (S,)``; ``pr (E,S)`` m, ``prr (E,S)`` m/s (NaN absent); ``nav`` broadcast source."""

    week0: int
    sow: np.ndarray
    sats: tuple
    pr: np.ndarray
    prr: np.ndarray
    nav: object
    source: str = ""


def nav_from_psins_eph(eph: dict, source: str = "psins"):
    """:class:`~deepnav.gnss.ephemeris.NavigationData` from PSINS ``ephs`` columns
    (:data:`deepnav.io.psins.EPHS_COLUMNS`, GPS LNAV). A zero fit interval means the
    standard 4 h."""
    from ..gnss.ephemeris import NavigationData
    recs = []
    for i in range(len(eph["prn"])):
        wk = int(eph["week"][i])
        fit = float(eph["fit_interval"][i])
        recs.append(dict(
            system="G", nav_type="LNAV", prn=int(eph["prn"][i]), toe_week=wk, toc_week=wk,
            toe_sow=float(eph["toe"][i]), toe_sys=float(eph["toe"][i]), toc_sow=float(eph["toc"][i]),
            sqrt_a=float(eph["sqrt_a"][i]), e=float(eph["e"][i]), i0=float(eph["i0"][i]),
            omega0=float(eph["omega0"][i]), omega=float(eph["omega"][i]), m0=float(eph["m0"][i]),
            delta_n=float(eph["delta_n"][i]), omega_dot=float(eph["omega_dot"][i]),
            idot=float(eph["i_dot"][i]), cuc=float(eph["cuc"][i]), cus=float(eph["cus"][i]),
            crc=float(eph["crc"][i]), crs=float(eph["crs"][i]), cic=float(eph["cic"][i]),
            cis=float(eph["cis"][i]), af0=float(eph["af0"][i]), af1=float(eph["af1"][i]),
            af2=float(eph["af2"][i]), tgd=float(eph["tgd"][i]), health=int(eph["health"][i]),
            iode=int(eph["iode"][i]), fit_interval_s=(fit if fit > 0 else 4.0) * 3600.0))
    return NavigationData.from_records(recs, source=source)


def _require_file(path, what):
    if not path:
        raise InputError("<config>", None, what, "no file given")
    if not os.path.isfile(path):
        raise InputError(path, None, None, "file not found")


def load_imu(src: ImuSource):
    """The IMU log (:class:`~deepnav.io.imu_readers.ImuLog`, body FRD, t in GPS sow)."""
    from ..io.imu_readers import read_imu_csv
    from ..io.psins import read_psins_imu, read_psins_tc_mat
    _require_file(src.path, "imu.path")
    if src.format == "psins_mat":
        log = read_psins_tc_mat(src.path, on_bad=src.on_bad).imu
    elif src.format == "psins_imu":
        log = read_psins_imu(src.path, on_bad=src.on_bad)[0]
    else:
        log = read_imu_csv(src.path, src.layout, on_bad=src.on_bad, body="frd")
    if len(log) < 10:
        raise InputError(src.path, None, None, f"only {len(log)} IMU samples")
    if src.time_offset:
        log = dataclasses.replace(log, t=log.t + src.time_offset)
    return log


def load_gnss(src: GnssSource) -> GnssData:
    from ..constants import F_L1
    if src.format == "psins_mat":
        from ..io.psins import read_psins_tc_mat
        _require_file(src.path, "gnss.path")
        d = read_psins_tc_mat(src.path)
        nav = nav_from_psins_eph(d.eph, os.path.basename(src.path))
        week0 = int(np.median(d.eph["week"])) if len(d.eph["week"]) else 0
        o = d.obs
        sow_u, inv = np.unique(o.sow, return_inverse=True)
        sats = tuple(sorted({f"G{int(p):02d}" for p in o.prn}))
        col = {s: i for i, s in enumerate(sats)}
        j = np.array([col[f"G{int(p):02d}"] for p in o.prn], dtype=np.int64)
        pr = np.full((sow_u.size, len(sats)), np.nan)
        prr = np.full_like(pr, np.nan)
        pr[inv, j] = o.pseudorange_m
        prr[inv, j] = o.pseudorange_rate_m_s
        g = GnssData(week0, sow_u, sats, pr, prr, nav, src.path)
    else:
        from ..gnss.rinex_nav import read_rinex_nav
        from ..gnss.rinex_obs import read_rinex_obs
        from ..constants import SECONDS_PER_WEEK
        _require_file(src.obs, "gnss.obs")
        _require_file(src.nav, "gnss.nav")
        obs = read_rinex_obs(src.obs)
        nav = read_rinex_nav(src.nav)
        if not obs.n_epochs:
            raise InputError(src.obs, None, None, "no observation epoch")
        week0 = int(obs.week[0])
        sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
        pr = obs.pseudorange_l1()
        dop = obs.doppler_l1()
        prr = -C_LIGHT / F_L1 * dop
        keep = np.array([s.startswith("G") for s in obs.sats])
        g = GnssData(week0, np.asarray(sow, float), tuple(np.array(obs.sats)[keep]), pr[:, keep],
                     prr[:, keep], nav, src.obs)
    if src.exclude:
        m = np.array([s not in src.exclude for s in g.sats], bool)
        g = dataclasses.replace(g, sats=tuple(np.array(g.sats)[m]), pr=g.pr[:, m], prr=g.prr[:, m])
    return g


def align_epochs(t_imu, sow, T: float):
    """Nearest IMU sample of each GNSS epoch. ``t_imu (N,)`` end times of the samples,
    ``sow (E,)`` epoch tags (same time scale). Returns ``(i (E,) int`` 0-based sample,
    ``dt (E,)`` = sow - t_imu[i] s, ``ok (E,)`` |dt| <= T)."""
    t_imu = np.asarray(t_imu, float)
    sow = np.asarray(sow, float)
    j = np.clip(np.searchsorted(t_imu, sow), 1, len(t_imu) - 1)
    left = t_imu[j - 1]
    right = t_imu[j]
    i = np.where(np.abs(sow - left) <= np.abs(right - sow), j - 1, j)
    dt = sow - t_imu[i]
    return i.astype(np.int64), dt, np.abs(dt) <= T


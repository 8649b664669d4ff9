"""Receiver-side preparation of raw measurements for the navigation filter.

This is what the receiver's own software does before tight coupling; it sees only
what a receiver sees (its time tags, pseudoranges, rates, the decoded broadcast
ephemeris and an approximate position of its own), never the simulation truth.

For every measurement (epoch tag ``t_tag`` on the receiver clock, pseudorange ``PR``):

    t_tx   = t_tag - PR/c - dt_s(t_tx)       transmit time in GPST (exact: PR/c spans the
                                             receiver clock reading minus the satellite's)
    s, sd  = satellite ECEF state at t_tx (broadcast)
    PR_c   = PR + c (dt_s - TGD) - I_model - T_model
    PRR_c  = PRR + c ddt_s
    ADR_c  = lambda L + c (dt_s - TGD) + I_model - T_model     (carrier phase, optional)

(the phase is advanced by the ionosphere: ``+I``; the constant TGD cancels in the
time differences the filter forms, ``GnssEpochs.adr``);

and the satellite state is expressed in the navigation frame:

* ``l`` (inertial): ``s_i = C_ie(t_tx) s_e``, ``sd_i = C_ie(t_tx)(sd_e + w_ie x s_e)``,
  then ``s_l = C_li (s_i - r0)``: the range is a plain norm in an inertial frame.
* ``e``: ``s' = R3(w_ie tau) s_e`` (the Earth's rotation during the flight time
  ``tau = t_k - t_tx``, the Sagnac correction), ``sd' = R3(w_ie tau) sd_e``; the
  Sagnac *rate* term ``w/c (sd_y x - sd_x y + ...)`` (< 1 cm/s) is neglected.

``I_model``/``T_model`` (Klobuchar with the height fraction, Saastamoinen/Niell) are
applied only when asked, evaluated at an approximate receiver position (the
receiver's single-point fix), since the residual error of these models is what a
real receiver lives with.
"""
from __future__ import annotations

import numpy as np

from ..attitude import rot_z
from ..constants import C_LIGHT, OMEGA_E, SECONDS_PER_WEEK
from ..earth import ecef_to_geodetic
from ..frames import LaunchFrame, ecef_to_eci
from ..time import GpsTime
from . import atmosphere as atm
from .spp import epochs_from_table, satellite_states_at_transmit

__all__ = ["prepare_tight", "dense_epochs"]


def dense_epochs(table):
    """Dense (epoch, satellite) arrays from an observation table (see spp.epochs_from_table)."""
    return epochs_from_table(table)


def prepare_tight(week0: int, sow_tag, k, sats, pr, prr, nav, t0: GpsTime, frame: LaunchFrame | None,
                  nav_frame: str, dt_imu: float, pr_sigma: float, prr_sigma: float,
                  approx_r_e=None, iono: bool = False, tropo: bool = False, doy: float = 180.0,
                  t_epoch=None, adr=None, adr_sigma=None, adr_cont=None):
    """Build :class:`deepnav.estimation.engine.GnssEpochs` from dense measurements.

    ``sow_tag (E,)`` receiver time tags (s of ``week0``), ``k (E,)`` IMU sample index of
    each epoch, ``pr, prr (E,S)`` (NaN = absent), ``approx_r_e (E,3)`` receiver position
    for the atmosphere models (needed only if ``iono`` or ``tropo``). ``t_epoch (E,)``:
    processing time of each epoch (s since ``t0``; the actual end time of IMU sample
    ``k`` for an irregular log); default ``k * dt_imu``. The result carries the system
    index of each satellite column (``GnssEpochs.sys_idx``, (S,), 'GECRJ' order) for the
    filter's inter-system bias states.

    Carrier phase (TDCP): ``adr (E,S)`` m (``lambda L``, NaN absent), ``adr_sigma`` m
    (scalar or (E,S)), ``adr_cont (E,S)`` bool continuity since the previous epoch (no
    slip or gap; None: all); the continuity is also broken where the satellite's
    broadcast record changes between two epochs (its orbit jumps by up to metres).

    System times: the navigation reader converts each system's broadcast ephemerides to
    GPST (BDT = GPST - 14 s, GST aligned to GPST weeks); what remains
    of the system-time offset (the fractional GPST-BDT / GGTO, tens of ns) and the
    receiver's inter-system hardware delays are common to all satellites of a system:
    the filter's ``isb_X`` states absorb them.
    """
    from ..estimation.engine import GnssEpochs

    pr = np.asarray(pr, dtype=float)
    prr = np.asarray(prr, dtype=float)
    E, S = pr.shape
    st = satellite_states_at_transmit(nav, sats, week0, sow_tag, pr)
    # transmit time in processing time (s since t0), per (E, S)
    t_tx_sow = (sow_tag[:, None] - pr / C_LIGHT) - np.where(np.isfinite(st["clk"]), st["clk"], 0.0)
    t_tx = (week0 - t0.week) * float(SECONDS_PER_WEEK) + t_tx_sow - t0.sow
    pos_e, vel_e = st["pos"], st["vel"]
    ok = st["valid"] & np.isfinite(pr)
    pos_n = np.zeros((E, S, 3))
    vel_n = np.zeros((E, S, 3))
    tt = np.where(ok, t_tx, 0.0)
    pe = np.where(ok[..., None], pos_e, 0.0)
    ve = np.where(ok[..., None], vel_e, 0.0)
    if nav_frame == "l":
        r_i, v_i = ecef_to_eci(tt, pe, ve)
        pos_n, vel_n = frame.from_eci(r_i, v_i)
    else:
        t_k = np.asarray(k, dtype=float) * dt_imu if t_epoch is None else np.asarray(t_epoch, dtype=float)
        R = rot_z(OMEGA_E * (t_k[:, None] - tt))
        pos_n = np.einsum("esij,esj->esi", R, pe)
        vel_n = np.einsum("esij,esj->esi", R, ve)
    corr = C_LIGHT * (np.where(ok, st["clk"], 0.0) - np.where(ok, st["tgd"], 0.0))
    pr_c = pr + corr
    i_mod = np.zeros((E, S))
    t_mod = np.zeros((E, S))
    prr_c = prr + C_LIGHT * np.where(ok, st["drift"], 0.0)
    if iono or tropo:
        if approx_r_e is None:
            raise ValueError("prepare_tight: atmosphere corrections need an approximate receiver position")
        r = np.asarray(approx_r_e, dtype=float)
        lat, lon, h = ecef_to_geodetic(r)
        from ..earth import dcm_en_enu
        C = dcm_en_enu(lat, lon)                       # (E,3,3) ENU -> ECEF
        d = np.where(ok[..., None], pos_e, r[:, None, :] + 2e7) - r[:, None, :]
        enu = np.einsum("eji,esj->esi", C, d)
        el = np.arctan2(enu[..., 2], np.hypot(enu[..., 0], enu[..., 1]))
        az = np.mod(np.arctan2(enu[..., 0], enu[..., 1]), 2 * np.pi)
        if iono and getattr(nav, "klobuchar", None) is not None:
            a, b = nav.klobuchar
            tow = np.mod(sow_tag, SECONDS_PER_WEEK)[:, None]
            i_mod = atm.iono_delay_m(a, b, lat[:, None], lon[:, None], h[:, None], az, el, tow)
            pr_c = pr_c - i_mod
        if tropo:
            t_mod = atm.tropo_delay_m(lat[:, None], h[:, None], el, doy)
            pr_c = pr_c - t_mod
    ok &= np.isfinite(pr_c) & np.isfinite(prr_c)
    pr_c = np.where(ok, pr_c, 0.0)
    prr_c = np.where(ok, prr_c, 0.0)
    from ..estimation.layout import system_of
    ph = {}
    if adr is not None:
        a_c = np.asarray(adr, dtype=float) + corr + i_mod - t_mod
        cont = np.ones((E, S), bool) if adr_cont is None else np.asarray(adr_cont, bool).copy()
        rec = st.get("rec")
        if rec is not None and E > 1:
            cont[1:] &= np.asarray(rec)[1:] == np.asarray(rec)[:-1]
        sg = np.broadcast_to(np.asarray(adr_sigma, dtype=float), (E, S))
        ph = dict(adr=np.where(ok, a_c, np.nan), adr_sigma=np.ascontiguousarray(sg, dtype=float), adr_cont=cont)
    return GnssEpochs(idx=np.asarray(k, dtype=np.int64), sat_pos=np.ascontiguousarray(pos_n),
                      sat_vel=np.ascontiguousarray(vel_n), pr=pr_c, prr=prr_c,
                      pr_sigma=np.full((E, S), float(pr_sigma)), prr_sigma=np.full((E, S), float(prr_sigma)),
                      ok=ok, sats=tuple(sats), sys_idx=np.array([system_of(s, 0) for s in sats], dtype=np.int64),
                      **ph)

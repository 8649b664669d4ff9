"""Broadcast navigation messages decoded from raw subframes / pages.

- :mod:`.gps_lnav` -- GPS LNAV (L1 C/A): parity, subframes 1-3, subframe 4 page 18
- :mod:`.galileo_inav` -- Galileo I/NAV (E1-B, E5b-I): page assembly, CRC-24Q, words 1-6
- :mod:`.beidou_d12` -- BeiDou D1 (MEO/IGSO) and D2 (GEO): BCH(15,11), D1 subframes
  1-3, D2 subframe-1 pages 1-10

Each produces record dicts with exactly the keys the RINEX navigation reader builds,
so :class:`~deepnav.gnss.ephemeris.NavigationData` (and its neighbour screening)
serves both paths. :class:`NavDecoder` dispatches u-blox RXM-SFRBX payloads by
(gnssId, sigId) and collects records, ionosphere parameters (the RINEX labels
'GPSA', 'GPSB', 'GAL', 'BDSA', 'BDSB'), GPS UTC parameters and leap seconds.
"""
from __future__ import annotations

import numpy as np

from ..ephemeris import NavigationData, screen_neighbours
from .beidou_d12 import BdsAssembler
from .galileo_inav import InavAssembler
from .gps_lnav import LnavAssembler

__all__ = ["NavDecoder"]

# u-blox (gnssId, sigId) decoded here
_LNAV = {(0, 0)}                       # GPS L1 C/A
_INAV = {(2, 1), (2, 5)}               # Galileo E1-B, E5b-I
_BDS = {(3, 0), (3, 1), (3, 2), (3, 3), (3, 4), (3, 10)}   # B1I, B2I, B3I (D1/D2)
_SYS = {0: "G", 1: "S", 2: "E", 3: "C", 5: "J", 6: "R", 7: "I"}


class NavDecoder:
    """Feed u-blox subframes with :meth:`add`; :meth:`navigation` builds the store."""

    def __init__(self):
        self.gps = LnavAssembler()
        self.gal = InavAssembler()
        self.bds = BdsAssembler()
        self.not_decoded: dict[str, int] = {}

    def add(self, gnss_id: int, sv_id: int, sig_id: int, words, ref_week: int,
            ref_sow: float) -> None:
        """One RXM-SFRBX message: ids as u-blox numbers them, ``words`` the dwrd list,
        ``ref_week``/``ref_sow`` the GPST of the latest receiver epoch (to resolve
        week numbers broadcast modulo 1024/4096)."""
        key = (gnss_id, sig_id)
        if key in _LNAV:
            self.gps.add(sv_id, words, ref_week)
        elif key in _INAV:
            self.gal.add(sv_id, words, ref_week, ref_sow)
        elif key in _BDS:
            self.bds.add(sv_id, words)
        else:
            name = f"{_SYS.get(gnss_id, str(gnss_id))}/sig{sig_id}"
            self.not_decoded[name] = self.not_decoded.get(name, 0) + 1

    def records(self) -> list[dict]:
        return self.gps.records + self.gal.records + self.bds.records

    def stats(self) -> dict:
        out = {}
        for s, a in (("G", self.gps), ("E", self.gal), ("C", self.bds)):
            st = a.stats
            out[s] = {"subframes": st["subframes"],
                      "parity_fail": st.get("parity_fail", 0) + st.get("crc_fail", 0),
                      "ephemerides": st["ephemerides"]}
            if "alert" in st:
                out[s]["alert_pages"] = st["alert"]
        out["not_decoded"] = dict(self.not_decoded)
        return out

    def navigation(self, source: str = "", screen: bool = True) -> NavigationData:
        """A :class:`NavigationData` of every decoded ephemeris, with ``iono``,
        ``time_corr`` ('GPUT' from GPS page 18) and ``leap_seconds`` when decoded;
        screened by :func:`screen_neighbours` like the RINEX path."""
        iono = {**self.gal.iono, **self.bds.iono, **self.gps.iono}
        iono = {k: np.asarray(v, dtype=float) for k, v in iono.items()}
        tcorr = {}
        if self.gps.utc is not None:
            tcorr["GPUT"] = self.gps.utc
        leap = self.gps.leap_seconds if self.gps.leap_seconds is not None \
            else self.gal.leap_seconds
        recs = [{k: v for k, v in r.items() if k != "ura_index"} for r in self.records()]
        nav = NavigationData.from_records(recs, iono=iono, time_corr=tcorr,
                                          leap_seconds=leap, source=source)
        if screen and len(nav):
            nav = screen_neighbours(nav)
        return nav

"""RTKLIB (PyPI pyrtklib, RTKLIB 2.4.3 b34) decoding of a UBX file, as plain Python
data: the independent reference of tests/gnss/test_ubx.py and benchmarks/bench_ubx.py.

Observations come from RTKLIB's raw decoder (``init_raw`` / ``input_rawf`` with
STRFMT_UBX, i.e. decode_rxmrawx), ephemerides are copied at each status-2 return
(decode_rxmsfrbx -> decode_frame / decode_bds_d1 / decode_gal_inav)."""
from __future__ import annotations

GPS_UNIX = 315964800          # GPST origin (1980-01-06) in RTKLIB's gtime seconds
WEEK = 604800


def _sat_id(p, sat: int) -> str:
    n = sat
    for letter, nsat, minprn in (("G", p.NSATGPS, p.MINPRNGPS), ("R", p.NSATGLO, p.MINPRNGLO),
                                 ("E", p.NSATGAL, p.MINPRNGAL), ("J", p.NSATQZS, p.MINPRNQZS),
                                 ("C", p.NSATCMP, p.MINPRNCMP), ("I", p.NSATIRN, p.MINPRNIRN),
                                 ("L", p.NSATLEO, p.MINPRNLEO), ("S", p.NSATSBS, p.MINPRNSBS)):
        if n <= nsat:
            prn = n + minprn - 1
            if letter == "J":
                prn -= 192
            if letter == "S":
                prn -= 100
            return f"{letter}{prn:02d}"
        n -= nsat
    return "?"


def _gpst(t) -> tuple[int, float]:
    s = (t.time - GPS_UNIX) + t.sec
    w = int(s // WEEK)
    return w, s - w * WEEK


def rtklib_decode(path: str):
    """Return (epochs, ephemerides). epochs: list of (week, sow, {(sat, '1C'): (P, L, D,
    SNR dB-Hz, LLI)}); ephemerides: list of dicts (sat, RTKLIB eph fields)."""
    import pyrtklib as p
    raw = p.raw_t()
    p.init_raw(raw, p.STRFMT_UBX)
    fw = p.FileWrapper(str(path), "rb")
    nf = p.NFREQ + p.NEXOBS
    epochs, ephs = [], []
    while True:
        st = p.input_rawf(raw, p.STRFMT_UBX, fw)
        if st < -1:
            break
        if st == 1:
            cells = {}
            t = None
            for i in range(raw.obs.n):
                d = raw.obs.data[i]
                t = _gpst(d.time)
                sat = _sat_id(p, d.sat)
                for k in range(nf):
                    if d.code[k] == 0:
                        continue
                    cells[(sat, p.code2obs(d.code[k]))] = (
                        d.P[k], d.L[k], d.D[k], d.SNR[k] * p.SNR_UNIT, d.LLI[k])
            if t is not None:
                epochs.append((t[0], t[1], cells))
        elif st == 2:
            e = raw.nav.eph[raw.ephsat - 1]
            ephs.append(dict(
                sat=_sat_id(p, e.sat), A=e.A, e=e.e, i0=e.i0, OMG0=e.OMG0, omg=e.omg, M0=e.M0,
                deln=e.deln, OMGd=e.OMGd, idot=e.idot, crc=e.crc, crs=e.crs, cuc=e.cuc,
                cus=e.cus, cic=e.cic, cis=e.cis, toes=e.toes, f0=e.f0, f1=e.f1, f2=e.f2,
                tgd0=e.tgd[0], tgd1=e.tgd[1], iode=e.iode, iodc=e.iodc, sva=e.sva, svh=e.svh,
                week=e.week, toe=_gpst(e.toe), toc=_gpst(e.toc)))
    return epochs, ephs

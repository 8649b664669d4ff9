"""u-blox UBX binary logs read directly: RXM-RAWX, RXM-SFRBX, NAV-PVT -> :class:`UbxLog`.

Framing and checksums: :class:`pyubx2.UBXReader` (``parsing=PARSE_NONE``) splits the
byte stream into UBX / NMEA / RTCM frames and :func:`pyubx2.calc_checksum` checks
each UBX frame (8-bit Fletcher over class, id, length and payload). Payload fields
of the three message types used are read with fixed little-endian layouts (numpy
structured dtypes for RXM-RAWX and NAV-PVT, ``struct`` for RXM-SFRBX) taken from
the u-blox interface description and equal to pyubx2's own definitions
(``UBX_PAYLOADS_GET``) -- tests/gnss/test_ubx.py checks every field of every message
of the real log against pyubx2's full parse. (pyubx2's per-field parse of the
134 s log takes ~4-5 s; the layouts keep the read well under the 2 s budget.)

Damage inside a file is counted, never fatal: a UBX frame with a bad checksum is
skipped (``stats['bad_checksum']``) and scanning resumes after it if a frame header
follows, else one byte after its start; bytes belonging to no frame are counted in
``stats['non_ubx_bytes']`` (NMEA sentences are frames, counted in
``stats['nmea']``); an incomplete last frame is ``stats['truncated_tail_bytes']``.
A checksum-valid RXM-RAWX epoch whose time does not move forward (repeated, going
back, a lone epoch ahead of its successors) is dropped and counted with its byte
offset, a non-finite measurement flagged valid and a carrier phase beyond 1e10 cycles
are blanked and counted, and a lock time contradicting the epoch times restarts the
phase arc and is counted (:mod:`deepnav.gnss.ubx_screen`; one ``UbxScreeningWarning``).
A file holding no valid UBX frame, or no RXM-RAWX epoch, raises
:class:`~deepnav.gnss.errors.FormatError` naming the file and the byte offset.

Observations (``UbxLog.obs``, an :class:`~deepnav.gnss.rinex_obs.ObsData`): one epoch
per RXM-RAWX, time tag ``(week, rcvTow)`` GPST as the receiver gives it (not
rounded); satellites ``'G05' 'E11' 'C23' 'R07' 'J02' 'S31'`` (SBAS PRN - 100);
codes RINEX 3 per signal (table :data:`SIGNALS`): ``C`` pseudorange m (NaN unless
trkStat prValid), ``L`` carrier phase cycles (NaN unless cpValid), ``D`` Doppler Hz,
``S`` C/N0 dB-Hz. ``lli`` of ``L`` codes: bit 0 loss of lock (lock time 0 or
decreased since the previous epoch of that signal, inconsistent with the epoch times,
or the sub-half-cycle flag changed), bit 1 half-cycle ambiguity unresolved (trkStat halfCyc = 0); ``ssi`` the
RINEX 3 signal strength ``clip(floor(cno/6), 1, 9)``. GLONASS with an unknown slot
(svId 255) is dropped and counted. The receiver's own accuracies are in ``std``
(u-blox encodings: prStdev ``0.01*2^n`` m, cpStdev ``0.004*n`` cycles, doStdev
``0.002*2^n`` Hz).
"""
from __future__ import annotations

import io
import os
import struct
import warnings
from dataclasses import dataclass, field

import numpy as np
from pyubx2 import NMEA_PROTOCOL, RTCM3_PROTOCOL, UBX_PROTOCOL, UBXReader, calc_checksum
from pyubx2.ubxtypes_core import UBX_MSGIDS

from ..earth import dcm_en_ned, geodetic_to_ecef
from .errors import FormatError
from .navmsg import NavDecoder
from .rinex_obs import ObsData
from .ubx_screen import (
    UbxScreeningWarning,
    count_non_finite,
    lock_time_inconsistent,
    phase_out_of_range,
    screen_epochs,
    warning_text,
)

__all__ = ["UbxLog", "read_ubx", "SIGNALS"]

#: u-blox (gnssId, sigId) -> (system letter, RINEX 3 signal code); u-blox F9/X20
#: interface description, "GNSS signal identifiers", and RINEX 3.05 Table 4-5.
SIGNALS = {
    (0, 0): ("G", "1C"), (0, 3): ("G", "2L"), (0, 4): ("G", "2S"),
    (0, 6): ("G", "5I"), (0, 7): ("G", "5Q"),
    (1, 0): ("S", "1C"),
    (2, 0): ("E", "1C"), (2, 1): ("E", "1B"), (2, 3): ("E", "5I"), (2, 4): ("E", "5Q"),
    (2, 5): ("E", "7I"), (2, 6): ("E", "7Q"), (2, 8): ("E", "6B"), (2, 9): ("E", "6C"),
    (3, 0): ("C", "2I"), (3, 1): ("C", "2I"), (3, 2): ("C", "7I"), (3, 3): ("C", "7I"),
    (3, 4): ("C", "6I"), (3, 10): ("C", "6I"), (3, 5): ("C", "1P"), (3, 6): ("C", "1D"),
    (3, 7): ("C", "5P"), (3, 8): ("C", "5D"),
    (5, 0): ("J", "1C"), (5, 1): ("J", "1Z"), (5, 4): ("J", "2S"), (5, 5): ("J", "2L"),
    (5, 8): ("J", "5I"), (5, 9): ("J", "5Q"), (5, 12): ("J", "1E"),
    (6, 0): ("R", "1C"), (6, 2): ("R", "2C"),
    (7, 0): ("I", "5A"),
}
_SYS_ORDER = "GRECJIS"

# RXM-RAWX repeated block (32 bytes) and NAV-PVT (first 92 bytes), little-endian
_RAWX_HDR = 16
_RAWX_MEAS = np.dtype([
    ("prMes", "<f8"), ("cpMes", "<f8"), ("doMes", "<f4"), ("gnssId", "u1"), ("svId", "u1"),
    ("sigId", "u1"), ("freqId", "u1"), ("locktime", "<u2"), ("cno", "u1"),
    ("prStdev", "u1"), ("cpStdev", "u1"), ("doStdev", "u1"), ("trkStat", "u1"),
    ("reserved3", "u1")])
_NAV_PVT = np.dtype([
    ("iTOW", "<u4"), ("year", "<u2"), ("month", "u1"), ("day", "u1"), ("hour", "u1"),
    ("min", "u1"), ("sec", "u1"), ("valid", "u1"), ("tAcc", "<u4"), ("nano", "<i4"),
    ("fixType", "u1"), ("flags", "u1"), ("flags2", "u1"), ("numSV", "u1"),
    ("lon", "<i4"), ("lat", "<i4"), ("height", "<i4"), ("hMSL", "<i4"),
    ("hAcc", "<u4"), ("vAcc", "<u4"), ("velN", "<i4"), ("velE", "<i4"), ("velD", "<i4"),
    ("gSpeed", "<i4"), ("headMot", "<i4"), ("sAcc", "<u4"), ("headAcc", "<u4"),
    ("pDOP", "<u2"), ("flags3", "<u2"), ("reserved0", "<u4"), ("headVeh", "<i4"),
    ("magDec", "<i2"), ("magAcc", "<u2")])
assert _RAWX_MEAS.itemsize == 32 and _NAV_PVT.itemsize == 92

_ID_RAWX, _ID_SFRBX, _ID_PVT = b"\x02\x15", b"\x02\x13", b"\x01\x07"
_SYNC = b"\xb5\x62"


@dataclass(frozen=True, eq=False)
class UbxLog:
    """Content of one UBX log (see module doc).

    obs: :class:`ObsData` (time_system 'GPS', version 3.05-like codes).
    std: code -> (E,S) float: ``'C..'`` pseudorange std m, ``'L..'`` carrier-phase std
    cycles, ``'D..'`` Doppler std Hz, as the receiver reports them (NaN absent).
    lock_ms: ``'L..'`` -> (E,S) float lock time ms. half_cycle / sub_half_cycle:
    ``'L..'`` -> (E,S) int8 trkStat bits 2 / 3 (-1 absent). trk_stat: ``'L..'`` ->
    (E,S) int16 raw trkStat (-1 absent).
    nav: :class:`~deepnav.gnss.ephemeris.NavigationData` of the decoded ephemerides.
    pvt: NAV-PVT arrays (N,): week, sow (GPST), r_e (N,3) m ECEF, v_e (N,3) m/s ECEF,
    lat_rad, lon_rad, height_m (ellipsoidal), fix_type, num_sv, h_acc_m, v_acc_m,
    t_acc_s, p_dop, valid (raw ``valid`` byte), gnss_fix_ok, diff_soln, carr_soln
    (0 none, 1 float, 2 fixed), invalid_llh.
    stats: counters (see :func:`read_ubx`).
    """

    obs: ObsData
    std: dict
    lock_ms: dict
    half_cycle: dict
    sub_half_cycle: dict
    trk_stat: dict
    nav: object
    pvt: dict
    stats: dict
    source: str = ""
    header: dict = field(default_factory=dict)


# ---------------------------------------------------------------------- framing
def _next_header(data: bytes, i: int) -> int:
    """Offset of the next possible frame start (UBX sync or '$') at or after ``i``."""
    a = data.find(_SYNC, i)
    b = data.find(b"$", i)
    c = [x for x in (a, b) if x >= 0]
    return min(c) if c else len(data)


def _scan(data: bytes, path) -> tuple[list, dict]:
    """Split ``data`` into checksum-valid UBX frames: list of (offset, id2, payload)."""
    n = len(data)
    st = {"bad_checksum": 0, "non_ubx_bytes": 0, "truncated_tail_bytes": 0, "nmea": 0,
          "rtcm3": 0, "first_bad_offset": None}
    out = []
    stream = io.BytesIO(data)
    pos = 0          # where the current reader started
    last_end = 0     # end of the last accepted frame (or resync point)
    while pos < n:
        stream.seek(pos)
        rdr = UBXReader(stream, protfilter=UBX_PROTOCOL | NMEA_PROTOCOL | RTCM3_PROTOCOL,
                        quitonerror=0, parsing=0, validate=0)
        restart = None
        while True:
            before = stream.tell()
            try:
                raw, _ = rdr.read()
            except Exception:        # pyubx2 lets some junk through (e.g. non-ASCII '$')
                restart = _next_header(data, before + 1)
                break
            if raw is None:
                break
            end = stream.tell()
            start = end - len(raw)
            if raw[:2] == _SYNC:
                if len(raw) < 8 or calc_checksum(raw[2:-2]) != raw[-2:]:
                    st["bad_checksum"] += 1
                    if st["first_bad_offset"] is None:
                        st["first_bad_offset"] = start
                    nxt = data[end:end + 2]
                    if nxt == _SYNC or nxt[:1] == b"$" or end >= n:
                        st["non_ubx_bytes"] += start - last_end
                        last_end = end      # length field plausible: skip the frame
                        continue
                    restart = _next_header(data, start + 1)   # length may be corrupt
                    break
                st["non_ubx_bytes"] += start - last_end
                out.append((start, raw[2:4], raw[6:-2]))
            elif raw[:1] == b"$":
                if _SYNC in raw or len(raw) > 1024 or not raw.endswith(b"\n"):
                    restart = _next_header(data, start + 1)   # '$' in junk
                    break
                st["nmea"] += 1
                st["non_ubx_bytes"] += start - last_end
            else:
                st["rtcm3"] += 1
                st["non_ubx_bytes"] += start - last_end
            last_end = end
        if restart is not None:
            st["non_ubx_bytes"] += max(restart - last_end, 0)
            last_end = pos = restart
            continue
        # the reader stopped at EOF: anything after last_end is junk or a truncated frame
        if last_end >= n:
            break
        q = data.find(_SYNC, last_end)
        if q < 0:
            st["non_ubx_bytes"] += n - last_end
            break
        q2 = data.find(_SYNC, q + 1)
        if q2 > 0:               # an implausible frame at q: try the next header
            st["non_ubx_bytes"] += q2 - last_end
            last_end = pos = q2
            continue
        st["non_ubx_bytes"] += q - last_end
        st["truncated_tail_bytes"] = n - q
        st["truncated_tail_offset"] = q
        break
    return out, st


# ---------------------------------------------------------------------- RAWX
def _sat_id(gnss: np.ndarray, sv: np.ndarray) -> np.ndarray:
    """Satellite ids ('G05', 'S31', ...) of u-blox (gnssId, svId); '' if unknown."""
    letters = np.array(list("GSECXJRI"))           # gnssId 0..7 (4 = IMES)
    g = np.clip(gnss, 0, 7)
    num = sv.astype(np.int64) - np.where(gnss == 1, 100, 0)
    ok = (gnss <= 7) & (gnss != 4) & (sv != 255) & (num > 0) & (num < 100)
    ids = np.char.add(letters[g], np.char.zfill(num.astype(str), 2))
    return np.where(ok, ids, "")


def _decode_rawx(payloads, stats):
    """RAWX payloads -> (week, sow, leap, meas (M,) structured, epoch index (M,)); epochs
    out of time order dropped and non-finite values blanked (:mod:`deepnav.gnss.ubx_screen`)."""
    weeks, sows, leaps, blocks, counts, offs = [], [], [], [], [], []
    for off, p in payloads:
        if len(p) < _RAWX_HDR:
            stats["malformed"] += 1
            continue
        tow, week, leap, nmeas = struct.unpack_from("<dHbB", p, 0)
        if len(p) != _RAWX_HDR + 32 * nmeas or week == 0:
            stats["malformed"] += 1
            continue
        weeks.append(week)
        sows.append(tow)
        leaps.append(leap)
        blocks.append(p[_RAWX_HDR:])
        counts.append(nmeas)
        offs.append(off)
    t = np.array(weeks, dtype=float) * 604800.0 + np.array(sows, dtype=float)
    keep, dropped = screen_epochs(t, offs)
    if dropped:
        stats["epochs_dropped"] = {}
        for _, why in dropped:
            k = "time not finite" if "not finite" in why else "repeated time" if "same" in why else \
                "time going back" if "before" in why else "time jumping ahead"
            stats["epochs_dropped"][k] = stats["epochs_dropped"].get(k, 0) + 1
        stats["epochs_dropped_at"] = dropped[:5]
    sel = np.flatnonzero(keep)
    weeks, sows, leaps = [weeks[i] for i in sel], [sows[i] for i in sel], [leaps[i] for i in sel]
    blocks, counts, offs = [blocks[i] for i in sel], [counts[i] for i in sel], [offs[i] for i in sel]
    meas = np.frombuffer(b"".join(blocks), dtype=_RAWX_MEAS).copy()
    nf, bpr, bcp, bdo = count_non_finite(meas)
    if nf:
        stats["non_finite"] = nf
        first = int(np.argmax(bpr | bcp | bdo))
        stats["non_finite_first_offset"] = int(np.repeat(np.array(offs), counts)[first])
        meas["trkStat"] &= ~(bpr.astype(np.uint8) | (bcp.astype(np.uint8) << 1))
        meas["doMes"][bdo] = np.nan
    bad_cp = phase_out_of_range(meas)
    if bad_cp.any():
        stats["phase_out_of_range"] = int(bad_cp.sum())
        stats["phase_out_of_range_offset"] = int(np.repeat(np.array(offs), counts)[np.argmax(bad_cp)])
        meas["trkStat"][bad_cp] &= np.uint8(0xFD)
    epoch = np.repeat(np.arange(len(counts)), counts)
    return (np.array(weeks, dtype=np.int64), np.array(sows, dtype=float),
            np.array(leaps, dtype=np.int64), meas, epoch)


def _build_obs(path, week, sow, meas, epoch, stats):
    E = len(sow)
    sat = _sat_id(meas["gnssId"], meas["svId"])
    key = meas["gnssId"].astype(np.int64) * 256 + meas["sigId"]
    sig = np.full(len(meas), "", dtype="<U2")
    for (g, s), (_, code) in SIGNALS.items():
        sig[key == g * 256 + s] = code
    bad_sat = sat == ""
    bad_sig = (sig == "") & ~bad_sat
    if bad_sat.any():
        stats["measurements_dropped"]["unknown satellite"] = int(bad_sat.sum())
    if bad_sig.any():
        stats["measurements_dropped"]["unknown signal"] = int(bad_sig.sum())
    keep = ~bad_sat & ~bad_sig
    meas, epoch, sat, sig = meas[keep], epoch[keep], sat[keep], sig[keep]
    usat = sorted(set(sat.tolist()), key=lambda s: (_SYS_ORDER.find(s[0]), s))
    col = {s: i for i, s in enumerate(usat)}
    sc = np.array([col[s] for s in sat], dtype=np.int64) if len(sat) else np.zeros(0, int)
    S = len(usat)
    sysl = np.array([s[0] for s in sat]) if len(sat) else np.zeros(0, "<U1")
    obs, lli, ssi, std = {}, {}, {}, {}
    lock, half, subh, trk = {}, {}, {}, {}
    types: dict[str, list] = {}
    ts = meas["trkStat"]
    t_ms = ((week - week[0]) * 604800.0 + (sow - sow[0])) * 1e3 if E else np.zeros(0)
    ssi_v = np.clip(meas["cno"] // 6, 1, 9).astype(np.int8)
    for code in sorted(set(sig.tolist()), key=lambda c: (c[0], c)):
        m = sig == code
        e, c = epoch[m], sc[m]
        for s in sorted(set(sysl[m].tolist()), key=_SYS_ORDER.find):
            types.setdefault(s, []).extend(t + code for t in "CLDS")
        mm = meas[m]
        tsm = ts[m]

        def grid(v, fill=np.nan, dt=float):
            a = np.full((E, S), fill, dtype=dt)
            a[e, c] = v
            return a

        obs["C" + code] = grid(np.where(tsm & 1, mm["prMes"], np.nan))
        obs["L" + code] = grid(np.where(tsm & 2, mm["cpMes"], np.nan))
        obs["D" + code] = grid(mm["doMes"].astype(float))
        obs["S" + code] = grid(mm["cno"].astype(float))
        std["C" + code] = grid(0.01 * 2.0 ** (mm["prStdev"] & 15))
        std["L" + code] = grid(0.004 * (mm["cpStdev"] & 15))
        std["D" + code] = grid(0.002 * 2.0 ** (mm["doStdev"] & 15))
        lk = grid(mm["locktime"].astype(float))
        hc = grid((tsm >> 2) & 1, -1, np.int8)
        sh = grid((tsm >> 3) & 1, -1, np.int8)
        lock["L" + code], half["L" + code], subh["L" + code] = lk, hc, sh
        trk["L" + code] = grid(tsm, -1, np.int16)
        # loss of lock vs the previous epoch where this signal was present
        present = np.isfinite(lk)
        idx = np.where(present, np.arange(E)[:, None], -1)
        prev = np.maximum.accumulate(idx, axis=0)
        prev = np.vstack([np.full((1, S), -1), prev[:-1]])
        lk_prev = np.where(prev >= 0, np.take_along_axis(lk, np.maximum(prev, 0), 0), np.nan)
        sh_prev = np.where(prev >= 0, np.take_along_axis(sh, np.maximum(prev, 0), 0), -1)
        t_prev = np.where(prev >= 0, t_ms[np.maximum(prev, 0)], np.nan)
        bad_lk = present & lock_time_inconsistent(lk, lk_prev, t_ms[:, None] - t_prev)
        if bad_lk.any():
            e0, s0 = np.argwhere(bad_lk)[0]
            if not stats.get("lock_time_inconsistent"):
                stats["lock_time_inconsistent_at"] = f"{sow[e0]:.3f}"
                stats["lock_time_inconsistent_sig"] = f"{usat[s0]} L{code}"
            stats["lock_time_inconsistent"] = stats.get("lock_time_inconsistent", 0) + int(bad_lk.sum())
        slip = present & ((lk == 0) | (lk < lk_prev) | bad_lk | ((prev >= 0) & (sh != sh_prev)))
        lli_l = np.where(present, slip.astype(np.int8) | ((hc == 0) * 2).astype(np.int8), -1)
        ss = grid(ssi_v[m], -1, np.int8)
        for t in "CLDS":
            lli[t + code] = lli_l.astype(np.int8) if t == "L" else np.full((E, S), -1, np.int8)
            ssi[t + code] = ss
    fcn = {}
    glo = (meas["gnssId"] == 6)
    for s, f in zip(sat[glo], meas["freqId"][glo]):
        fcn[s] = int(f) - 7
    od = ObsData(3.05, "", np.full(3, np.nan), None, {k: tuple(v) for k, v in types.items()},
                 "GPS", week, sow, np.zeros(E, dtype=np.int64), np.full(E, np.nan),
                 tuple(usat), obs, lli, ssi, str(path), {"glo_fcn": fcn, "receiver": "u-blox"})
    return od, std, lock, half, subh, trk


# ---------------------------------------------------------------------- NAV-PVT
def _decode_pvt(payloads, rawx_ref, stats) -> dict:
    recs, weeks = [], []
    for (off, p), ref in zip(payloads, rawx_ref):
        if len(p) != 92:
            stats["malformed"] += 1
            continue
        recs.append(p)
        weeks.append(ref)
    a = np.frombuffer(b"".join(recs), dtype=_NAV_PVT)
    sow = a["iTOW"] * 1e-3
    week = np.array([w for w, _ in weeks], dtype=np.int64)
    ref_sow = np.array([s for _, s in weeks], dtype=float)
    week = week + (sow - ref_sow < -302400.0) - (sow - ref_sow > 302400.0)
    lat = np.deg2rad(a["lat"] * 1e-7)
    lon = np.deg2rad(a["lon"] * 1e-7)
    h = a["height"] * 1e-3
    v_n = np.stack([a["velN"], a["velE"], a["velD"]], axis=-1) * 1e-3
    C_en = dcm_en_ned(lat, lon)
    v_e = np.einsum("nij,nj->ni", C_en, v_n) if len(a) else np.zeros((0, 3))
    return {
        "week": week, "sow": sow, "r_e": geodetic_to_ecef(lat, lon, h).reshape(-1, 3),
        "v_e": v_e.reshape(-1, 3), "lat_rad": lat, "lon_rad": lon, "height_m": h,
        "fix_type": a["fixType"].astype(np.int64), "num_sv": a["numSV"].astype(np.int64),
        "h_acc_m": a["hAcc"] * 1e-3, "v_acc_m": a["vAcc"] * 1e-3, "t_acc_s": a["tAcc"] * 1e-9,
        "p_dop": a["pDOP"] * 0.01, "valid": a["valid"].astype(np.int64),
        "gnss_fix_ok": (a["flags"] & 1).astype(bool), "diff_soln": (a["flags"] >> 1 & 1).astype(bool),
        "carr_soln": (a["flags"] >> 6).astype(np.int64),
        "invalid_llh": (a["flags3"] & 1).astype(bool),
    }


# ---------------------------------------------------------------------- reader
def read_ubx(path, screen: bool = True) -> UbxLog:
    """Read a u-blox UBX log (see module doc) into a :class:`UbxLog`.

    ``stats``: ``messages`` (identity -> count, UBX frames with a valid checksum),
    ``nmea``, ``rtcm3``, ``bad_checksum``, ``first_bad_offset``, ``non_ubx_bytes``,
    ``truncated_tail_bytes``, ``malformed`` (valid checksum, impossible length),
    ``measurements_dropped`` (reason -> count), ``subframes`` / ``parity_fail`` /
    ``ephemerides`` (system -> count), ``subframes_not_decoded`` ('E/sig8' -> count),
    ``epochs``. screen: neighbour screening of the ephemerides (as the RINEX path).

    Raises :class:`FormatError` (file, byte offset) when the file holds no valid UBX
    frame or no RXM-RAWX epoch; OSError when it cannot be read.
    """
    with open(path, "rb") as f:
        data = f.read()
    frames, st = _scan(data, path)
    if not frames:
        off = st.get("first_bad_offset")
        if off is None:
            off = st.get("truncated_tail_offset", 0)
        what = "a UBX frame with a bad checksum" if st["bad_checksum"] else \
            "a truncated UBX frame" if st["truncated_tail_bytes"] else "no UBX frame header"
        raise FormatError(path, None, None, f"byte {off}: not a UBX log ({what}; no valid "
                          f"UBX frame in {len(data)} bytes)")
    stats = {"messages": {}, "malformed": 0, "measurements_dropped": {}, **st}
    counts: dict[bytes, int] = {}
    rawx, sfrbx, pvt = [], [], []
    for off, mid, p in frames:
        counts[mid] = counts.get(mid, 0) + 1
        if mid == _ID_RAWX:
            rawx.append((off, p))
        elif mid == _ID_SFRBX:
            sfrbx.append((off, p, len(rawx)))
        elif mid == _ID_PVT:
            pvt.append((off, p, len(rawx)))
    stats["messages"] = {UBX_MSGIDS.get(k, f"0x{k.hex()}"): v for k, v in counts.items()}
    week, sow, leap, meas, epoch = _decode_rawx(rawx, stats)
    if len(sow) == 0:
        raise FormatError(path, None, None, f"byte {frames[0][0]}: no valid RXM-RAWX "
                          f"measurement epoch in {len(data)} bytes ({len(frames)} UBX frames)")
    # reference GPST of each SFRBX/PVT: the latest RAWX epoch before it (else the first)
    rawx_t = [(int(w), float(s)) for w, s in zip(week, sow)]

    def ref(k):
        return rawx_t[max(min(k, len(rawx_t)) - 1, 0)]

    dec = NavDecoder()
    for off, p, k in sfrbx:
        if len(p) < 8:
            stats["malformed"] += 1
            continue
        gnss, sv, sig, _fq, nw = struct.unpack_from("<5B", p, 0)
        if len(p) != 8 + 4 * nw:
            stats["malformed"] += 1
            continue
        w, s = ref(k)
        dec.add(gnss, sv, sig, struct.unpack_from(f"<{nw}I", p, 8), w, s)
    nav = dec.navigation(source=str(path), screen=screen)
    ds = dec.stats()
    stats["subframes"] = {k: v["subframes"] for k, v in ds.items() if k != "not_decoded"}
    stats["parity_fail"] = {k: v["parity_fail"] for k, v in ds.items() if k != "not_decoded"}
    stats["ephemerides"] = {k: v["ephemerides"] for k, v in ds.items() if k != "not_decoded"}
    stats["subframes_not_decoded"] = ds["not_decoded"]
    stats["epochs"] = int(len(sow))
    od, std, lock, half, subh, trk = _build_obs(path, week, sow, meas, epoch, stats)
    pv = _decode_pvt([(o, p) for o, p, _ in pvt], [ref(k) for _, _, k in pvt], stats)
    msg = warning_text(os.path.basename(str(path)), stats)
    if msg:
        warnings.warn(msg, UbxScreeningWarning, stacklevel=2)
    hdr = {"leap_seconds_rawx": int(leap[-1])}
    return UbxLog(od, std, lock, half, subh, trk, nav, pv, stats, str(path), hdr)

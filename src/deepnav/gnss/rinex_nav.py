"""RINEX navigation file reader: RINEX 2.x (GPS 'N'), 3.00-3.05, 4.00-4.02.

Reads GPS LNAV, Galileo I/NAV and F/NAV, BeiDou D1/D2 records into a
:class:`~deepnav.gnss.ephemeris.NavigationData`; records of other systems (GLONASS,
SBAS, QZSS, NavIC) and RINEX 4 messages of other types (CNAV, CNV1-3, FDMA, SBAS,
L1NV...) and ``> STO/EOP/ION`` records are skipped. Header: version and type,
ION ALPHA / ION BETA (RINEX 2), IONOSPHERIC CORR (RINEX 3), LEAP SECONDS,
TIME SYSTEM CORR, DELTA-UTC: A0,A1,T,W. Fortran 'D' exponents are accepted.

Any malformed input raises :class:`~deepnav.gnss.errors.FormatError` naming the file,
the 1-based line and the field. Header labels outside the RINEX navigation label set
are refused (a misspelt label usually means a broken file).

Time handling: the epoch line (toc) is in the system's own time (GPST, GST, BDT);
BeiDou toc/toe are converted to GPST (BDT = GPST - 14 s, BDT week + 1356). The
week of toe is aligned to within half a week of toc (records broadcast across a
week rollover carry the transmission week).
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import warnings

import numpy as np

from ..constants import BDT_WEEK_OFFSET, GPS_BDT_OFFSET_S, SECONDS_PER_WEEK
from ..io.compressed import read_text
from ..time import GPS_EPOCH
from .ephemeris import BDS_GEO_PRNS, DEFAULT_FIT_S, NavigationData, median, screen_neighbours
from .errors import EphemerisScreeningWarning, FormatError
from .nav_plausibility import check_record

_HEADER_LABELS = {
    "RINEX VERSION / TYPE", "PGM / RUN BY / DATE", "COMMENT", "ION ALPHA", "ION BETA",
    "DELTA-UTC: A0,A1,T,W", "CORR TO SYSTEM TIME", "D-UTC A0,A1,T,W,S,U",
    "LEAP SECONDS", "IONOSPHERIC CORR", "TIME SYSTEM CORR", "MERGED FILE", "DOI",
    "LICENSE OF USE", "STATION INFORMATION", "REC # / TYPE / VERS", "END OF HEADER",
}
_IONO_LABELS = {"GAL": 3, "GPSA": 4, "GPSB": 4, "QZSA": 4, "QZSB": 4, "BDSA": 4,
                "BDSB": 4, "IRNA": 4, "IRNB": 4}
_SYSTEM_NAMES = {"G": "GPS", "R": "GLONASS", "E": "Galileo", "C": "BeiDou", "J": "QZSS",
                 "S": "SBAS", "I": "NavIC"}
# RINEX 4 '> EPH' message types per system (RINEX 4.00-4.02, Table A5)
_MSG_TYPES = {
    "G": {"LNAV", "CNAV", "CNV2"}, "E": {"INAV", "FNAV"}, "C": {"D1", "D2", "CNV1", "CNV2", "CNV3"},
    "R": {"FDMA", "L1OC", "L3OC"}, "J": {"LNAV", "CNAV", "CNV2"}, "S": {"SBAS"},
    "I": {"LNAV", "L1NV"},
}
_READ_TYPES = {"G": {"LNAV"}, "E": {"INAV", "FNAV"}, "C": {"D1", "D2"}}
_R4_RECORD_TYPES = {"EPH", "STO", "EOP", "ION"}

# field names of broadcast orbit lines 1..7 (4 per line), RINEX 3/4 order
_ORBIT_NAMES = {
    "G": ["IODE", "Crs", "delta_n", "M0", "Cuc", "e", "Cus", "sqrtA",
          "toe", "Cic", "OMEGA0", "Cis", "i0", "Crc", "omega", "OMEGA_DOT",
          "IDOT", "L2 codes", "GPS week", "L2P flag", "SV accuracy", "SV health", "TGD", "IODC",
          "transmission time", "fit interval", "spare", "spare"],
    "E": ["IODnav", "Crs", "delta_n", "M0", "Cuc", "e", "Cus", "sqrtA",
          "toe", "Cic", "OMEGA0", "Cis", "i0", "Crc", "omega", "OMEGA_DOT",
          "IDOT", "data sources", "GAL week", "spare", "SISA", "SV health", "BGD E5a/E1",
          "BGD E5b/E1", "transmission time", "spare", "spare", "spare"],
    "C": ["AODE", "Crs", "delta_n", "M0", "Cuc", "e", "Cus", "sqrtA",
          "toe", "Cic", "OMEGA0", "Cis", "i0", "Crc", "omega", "OMEGA_DOT",
          "IDOT", "spare", "BDT week", "spare", "SV accuracy", "SatH1", "TGD1 B1/B3",
          "TGD2 B2/B3", "transmission time", "AODC", "spare", "spare"],
}
# fields that must be present (a blank optional field reads as 0)
_REQUIRED = {"IODE", "IODnav", "AODE", "Crs", "delta_n", "M0", "Cuc", "e", "Cus", "sqrtA",
             "toe", "Cic", "OMEGA0", "Cis", "i0", "Crc", "omega", "OMEGA_DOT", "IDOT",
             "GPS week", "GAL week", "BDT week", "SV health", "SatH1"}
# check_record field names -> the system's RINEX field name
_FIELD_ALIAS = {"E": {"IODE": "IODnav", "TGD": "BGD E5b/E1", "week": "GAL week"},
                "C": {"IODE": "AODE", "IODC": "AODC", "TGD": "TGD1 B1/B3", "SV health": "SatH1",
                      "week": "BDT week"},
                "G": {"week": "GPS week"}}
_N_LINES = {"G": 8, "E": 8, "C": 8, "J": 8, "I": 8, "R": 4, "S": 4}


class _Implausible(Exception):
    """A parsed record with an impossible value (dropped, counted, warned)."""

    def __init__(self, line: int, field: str, reason: str):
        super().__init__(reason)
        self.line, self.field, self.reason = line, field, reason


def _num(text: str, path, lineno: int, field: str, required: bool = True) -> float:
    t = text.strip()
    if not t:
        if required:
            raise FormatError(path, lineno, field, "expected a number, got an empty field")
        return 0.0
    try:
        return float(t.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise FormatError(path, lineno, field, f"expected a number, got {t!r}") from None


def _int(text: str, path, lineno: int, field: str) -> int:
    t = text.strip()
    try:
        return int(t)
    except ValueError:
        raise FormatError(path, lineno, field, f"expected an integer, got {t!r}") from None


def _gps_seconds(t: _dt.datetime) -> tuple[int, float]:
    d = t - GPS_EPOCH
    secs = d.days * 86400 + d.seconds
    w, s = divmod(secs, SECONDS_PER_WEEK)
    return int(w), float(s) + d.microseconds * 1e-6


def _epoch(fields: list[str], path, lineno: int, two_digit_year: bool) -> _dt.datetime:
    names = ("year", "month", "day", "hour", "minute", "second")
    vals = []
    for name, f in zip(names[:5], fields[:5]):
        vals.append(_int(f, path, lineno, f"epoch {name}"))
    sec = _num(fields[5], path, lineno, "epoch second")
    if not 0.0 <= sec < 61.0:
        raise FormatError(path, lineno, "epoch second", f"second {fields[5].strip()!r} outside "
                          "[0, 61)")
    y = vals[0]
    if two_digit_year:
        y += 2000 if y < 80 else 1900
    try:
        whole = int(sec)
        return _dt.datetime(y, vals[1], vals[2], vals[3], vals[4], 0) + _dt.timedelta(
            seconds=whole, microseconds=round((sec - whole) * 1e6))
    except ValueError as exc:
        raise FormatError(path, lineno, "epoch", f"invalid date: {exc}") from None


class _Reader:
    def __init__(self, path):
        self.path = path
        self.name = os.path.basename(str(path))

    def err(self, lineno, field, reason):
        return FormatError(self.path, lineno, field, reason)

    # ---------------------------------------------------------------- header
    def header(self, lines: list[str]):
        if not lines:
            raise self.err(None, None, "empty file")
        first = lines[0]
        if first[60:80].strip() != "RINEX VERSION / TYPE":
            raise self.err(1, "RINEX VERSION / TYPE",
                           f"first line must carry the RINEX VERSION / TYPE label, got "
                           f"{first[60:80].strip()!r}")
        vtxt = first[0:9].strip()
        try:
            version = float(vtxt)
        except ValueError:
            raise self.err(1, "version", f"expected a number, got {vtxt!r}") from None
        major = int(version)
        ok = (major == 2) or (major == 3 and version <= 3.05 + 1e-9) or \
             (major == 4 and version <= 4.02 + 1e-9)
        if not ok:
            raise self.err(1, "version", f"unsupported RINEX version {vtxt}; expected 2.xx, "
                           "3.00-3.05 or 4.00-4.02")
        ftype = first[20:21]
        if ftype != "N":
            what = {"G": "a GLONASS navigation file", "H": "a GEO/SBAS navigation file",
                    "O": "an observation file", "M": "a meteorological file",
                    "C": "a clock file"}.get(ftype, f"file type {ftype!r}")
            raise self.err(1, "file type", f"expected 'N' (navigation data), got {what}")
        system = first[40:41].strip() if major >= 3 else "G"
        if major >= 3 and system not in "GRECJSIM":
            raise self.err(1, "satellite system",
                           f"expected one of G R E C J S I M, got {first[40:41]!r}")
        iono: dict[str, np.ndarray] = {}
        tcorr: dict[str, tuple] = {}
        leap = None
        end = None
        for i, line in enumerate(lines[1:], start=2):
            label = line[60:80].strip()
            if label == "END OF HEADER":
                end = i
                break
            if label not in _HEADER_LABELS:
                raise self.err(i, "header label",
                               f"unknown header label {label!r} for RINEX {vtxt} navigation")
            if label in ("ION ALPHA", "ION BETA"):
                key = "GPSA" if label == "ION ALPHA" else "GPSB"
                iono[key] = np.array([_num(line[2 + 12 * k:14 + 12 * k], self.path, i,
                                           f"{label} {k}") for k in range(4)])
            elif label == "IONOSPHERIC CORR":
                key = line[0:4].strip()
                if key not in _IONO_LABELS:
                    raise self.err(i, "IONOSPHERIC CORR type",
                                   f"unknown correction type {key!r}; expected one of "
                                   f"{', '.join(sorted(_IONO_LABELS))}")
                nco = _IONO_LABELS[key]
                vals = []
                for k in range(4):
                    txt = line[5 + 12 * k:17 + 12 * k]
                    if k >= nco and not txt.strip():
                        continue
                    vals.append(_num(txt, self.path, i, f"{key} coefficient {k}"))
                iono[key] = np.array(vals)
            elif label == "TIME SYSTEM CORR":
                key = line[0:4].strip()
                tcorr[key] = (_num(line[5:22], self.path, i, f"{key} a0"),
                              _num(line[22:38], self.path, i, f"{key} a1"),
                              _int(line[38:45], self.path, i, f"{key} T"),
                              _int(line[45:50], self.path, i, f"{key} W"))
            elif label == "DELTA-UTC: A0,A1,T,W":
                tcorr["GPUT"] = (_num(line[3:22], self.path, i, "A0"),
                                 _num(line[22:41], self.path, i, "A1"),
                                 _int(line[41:50], self.path, i, "T"),
                                 _int(line[50:59], self.path, i, "W"))
            elif label == "LEAP SECONDS":
                leap = _int(line[0:6], self.path, i, "LEAP SECONDS")
        if end is None:
            raise self.err(len(lines), "END OF HEADER", "header has no END OF HEADER line")
        return version, system, iono, tcorr, leap, end

    # ---------------------------------------------------------------- records
    def records(self, lines, start: int, version: float, file_system: str):
        """Yield (first line number, system, nav_type, list of lines)."""
        major = int(version)
        n = len(lines)
        i = start  # 0-based index of the first line after END OF HEADER
        pending_type = None
        pending_line = None
        while i < n:
            line = lines[i]
            if not line.strip():
                i += 1
                continue
            lineno = i + 1
            if major >= 4 and line.startswith(">"):
                parts = line[1:].split()
                if not parts or parts[0] not in _R4_RECORD_TYPES:
                    got = parts[0] if parts else ""
                    raise self.err(lineno, "record type", f"unknown RINEX 4 record type "
                                   f"{got!r}; expected EPH, STO, EOP or ION")
                if parts[0] != "EPH":
                    # skip to the next '>' line
                    i += 1
                    while i < n and not lines[i].startswith(">"):
                        i += 1
                    continue
                if len(parts) < 3:
                    raise self.err(lineno, "message type", "'> EPH' line needs a satellite "
                                   "and a message type")
                sat, mtype = parts[1], parts[2]
                s = sat[0]
                if s not in _MSG_TYPES:
                    raise self.err(lineno, "satellite", f"unknown satellite system in {sat!r}")
                if mtype not in _MSG_TYPES[s]:
                    raise self.err(lineno, "message type",
                                   f"unknown navigation message type {mtype!r} for "
                                   f"{_SYSTEM_NAMES[s]}; expected one of "
                                   f"{', '.join(sorted(_MSG_TYPES[s]))}")
                pending_type, pending_line = (sat, mtype), lineno
                i += 1
                if mtype not in _READ_TYPES.get(s, ()):
                    while i < n and not lines[i].startswith(">"):
                        i += 1
                    pending_type = None
                continue
            if major >= 4 and pending_type is None:
                raise self.err(lineno, "record", "RINEX 4 record without a '> EPH' line")
            # a record starts with a non-blank first 3 columns
            if not line[:3].strip():
                raise self.err(lineno, "record", f"expected the first line of a record, got a "
                               f"continuation line {line[:30].rstrip()!r}")
            if major == 2:
                s = "G" if file_system in ("G", "") else file_system
            else:
                s = line[0]
                if s == " ":
                    s = "G"  # RINEX 3.00 allowed a blank for GPS
                if s not in _N_LINES:
                    raise self.err(lineno, "satellite system",
                                   f"unknown satellite system {line[0]!r} in {line[:3]!r}")
            nl = _N_LINES[s]
            j = i + 1
            while j < n and j - i < nl and lines[j][:3].strip() == "" and lines[j].strip():
                j += 1
            block = lines[i:j]
            if s in _READ_TYPES:
                if len(block) < nl:
                    label = line[:3].strip()
                    if major == 2:
                        label = f"G{label.zfill(2)}"
                    raise self.err(j + 1 if j < n else n, "record",
                                   f"{label} record starting at line {lineno} has "
                                   f"{len(block)} lines, expected {nl}")
                if major >= 4:
                    if pending_type[0] != line[:3]:
                        raise self.err(lineno, "satellite",
                                       f"'> EPH' line (line {pending_line}) announces "
                                       f"{pending_type[0]}, record is for {line[:3]!r}")
                    mtype = pending_type[1]
                else:
                    mtype = None
                yield lineno, s, mtype, block
            elif major < 4:
                # other systems in RINEX 3: skip its continuation lines
                while j < n and lines[j][:3].strip() == "" and lines[j].strip():
                    j += 1
            pending_type = None
            i = j

    @staticmethod
    def field_line(s: str, fld: str) -> int:
        """Offset of field ``fld`` (a RINEX name) from the record's first line."""
        names = _ORBIT_NAMES[s]
        return names.index(fld) // 4 + 1 if fld in names else 0

    def parse_record(self, lineno: int, s: str, mtype, block: list[str], major: int) -> dict:
        p = self.path
        first = block[0]
        if major == 2:
            prn = _int(first[0:2], p, lineno, "PRN")
            ep = [first[2:5], first[5:8], first[8:11], first[11:14], first[14:17], first[17:22]]
            toc_dt = _epoch(ep, p, lineno, two_digit_year=True)
            c0 = 22
            off = 3
        else:
            prn = _int(first[1:3], p, lineno, "PRN")
            ep = [first[4:8], first[9:11], first[12:14], first[15:17], first[18:20], first[21:23]]
            toc_dt = _epoch(ep, p, lineno, two_digit_year=False)
            c0 = 23
            off = 4
        af = [_num(first[c0 + 19 * k:c0 + 19 * (k + 1)], p, lineno, nm)
              for k, nm in enumerate(("af0", "af1", "af2"))]
        names = _ORBIT_NAMES[s]
        v = {}
        for li in range(1, 8):
            line = block[li]
            # _num's conversion inlined (12 000 calls on a day of GPS): the exponent letter
            # replaced once per line; float() ignores the blanks that _num strips. A field
            # float() refuses (blank, malformed) goes through _num: 0.0 or its FormatError.
            line_e = line.replace("D", "E").replace("d", "e")
            for k in range(4):
                nm = names[(li - 1) * 4 + k]
                if nm == "spare":
                    continue
                a = off + 19 * k
                try:
                    v[nm] = float(line_e[a:a + 19])
                except ValueError:
                    v[nm] = _num(line[a:a + 19], p, lineno + li, nm, required=nm in _REQUIRED)
        rec = {"system": s, "prn": prn, "sqrt_a": v["sqrtA"], "e": v["e"], "i0": v["i0"],
               "omega0": v["OMEGA0"], "omega": v["omega"], "m0": v["M0"],
               "delta_n": v["delta_n"], "omega_dot": v["OMEGA_DOT"], "idot": v["IDOT"],
               "cuc": v["Cuc"], "cus": v["Cus"], "crc": v["Crc"], "crs": v["Crs"],
               "cic": v["Cic"], "cis": v["Cis"], "af0": af[0], "af1": af[1], "af2": af[2],
               "toe_sys": v["toe"], "ttx_sow": v["transmission time"]}
        if s == "G":
            rec.update(nav_type="LNAV", tgd=v["TGD"], tgd2=np.nan, health=v["SV health"],
                       iode=v["IODE"], iodc=v["IODC"], accuracy_m=v["SV accuracy"])
            fit = v["fit interval"]
            # fit interval in hours; 0 = 4 h; a value of 1 is the ICD fit-interval flag (> 4 h)
            rec["fit_interval_s"] = (fit if fit >= 4.0 else (6.0 if fit == 1.0 else 4.0)) * 3600.0
            week_field = v["GPS week"]
            toc_week, toc_sow = _gps_seconds(toc_dt)
            toe_sow = v["toe"]
        elif s == "E":
            src = v["data sources"]
            if not (math.isfinite(src) and src == int(src) and 0 <= src < 2 ** 16):
                raise _Implausible(lineno + 5, "data sources",
                                   f"data sources {src!r} is not a 16-bit integer")
            src = int(src)
            if mtype is None:
                mtype = "FNAV" if src & 2 else "INAV"
            # clock pair: bit 8 -> (E5a,E1), bit 9 -> (E5b,E1)
            e5b = bool(src & 512) or (not (src & 256) and mtype == "INAV")
            tgd = v["BGD E5b/E1"] if e5b else v["BGD E5a/E1"]
            rec.update(nav_type=mtype, tgd=tgd, tgd2=v["BGD E5a/E1"] if e5b else np.nan,
                       health=v["SV health"], iode=v["IODnav"], iodc=-1,
                       accuracy_m=v["SISA"], fit_interval_s=DEFAULT_FIT_S["E"])
            week_field = v["GAL week"]
            toc_week, toc_sow = _gps_seconds(toc_dt)  # GST = GPST
            toe_sow = v["toe"]
        else:  # BeiDou: epoch and toe in BDT
            if mtype is None:
                mtype = "D2" if prn in BDS_GEO_PRNS else "D1"
            rec.update(nav_type=mtype, tgd=v["TGD1 B1/B3"], tgd2=v["TGD2 B2/B3"],
                       health=v["SatH1"], iode=v["AODE"], iodc=v["AODC"],
                       accuracy_m=v["SV accuracy"], fit_interval_s=DEFAULT_FIT_S["C"])
            week_field = v["BDT week"] + BDT_WEEK_OFFSET
            toc_week, toc_sow = _gps_seconds(toc_dt + _dt.timedelta(seconds=GPS_BDT_OFFSET_S))
            toe_sow = v["toe"] + GPS_BDT_OFFSET_S
        rec["week"] = week_field
        bad = check_record(rec, toc_week)
        if bad is None and not (0.0 <= v["toe"] <= SECONDS_PER_WEEK):
            bad = ("toe", f"toe {v['toe']!r} s is not a time of week")
        if bad is not None:
            fld, reason = bad
            fld = _FIELD_ALIAS.get(s, {}).get(fld, fld)
            raise _Implausible(lineno + self.field_line(s, fld), fld, reason)
        del rec["week"]
        for k in ("health", "iode", "iodc"):
            rec[k] = int(rec[k])
        toe_week = int(week_field)
        # align toe week to toc (within half a week)
        dtw = (toe_week - toc_week) * SECONDS_PER_WEEK + (toe_sow - toc_sow)
        toe_week -= int(round(dtw / SECONDS_PER_WEEK))
        w, s_ = divmod(toe_sow, SECONDS_PER_WEEK)
        rec.update(toe_week=toe_week + int(w), toe_sow=s_, toc_week=toc_week, toc_sow=toc_sow,
                   _line=lineno)
        return rec


def read_rinex_nav(path, screen: bool = True) -> NavigationData:
    """Read a RINEX 2/3/4 navigation file into a :class:`NavigationData`.

    screen: run :func:`~deepnav.gnss.ephemeris.screen_neighbours` (exclude healthy-
    flagged records that disagree with their neighbours, with a warning).
    Plausibility (:mod:`deepnav.gnss.nav_plausibility`): a record with an impossible
    value, or whose epoch lies more than 7 days from the file's median epoch, is
    dropped; one :class:`EphemerisScreeningWarning` gives the count and the first three
    (line, satellite, field, reason), all of them are in ``nav.rejected``. A file
    with no GPS/Galileo/BeiDou record, only implausible ones, or only unhealthy ones,
    raises :class:`FormatError`.
    Raises :class:`FormatError` (file, line, field) on malformed input, OSError if
    the file cannot be read.
    """
    rd = _Reader(path)
    lines = read_text(path).splitlines()
    version, system, iono, tcorr, leap, end = rd.header(lines)
    major = int(version)
    recs = []
    dropped = []
    for lineno, s, mtype, block in rd.records(lines, end, version, system):
        try:
            recs.append(rd.parse_record(lineno, s, mtype, block, major))
        except _Implausible as bad:
            txt = block[0][1:3].strip() if major >= 3 else block[0][0:2].strip()
            sat = f"{s}{int(txt):02d}" if txt.isdigit() else f"{s}{txt}"
            dropped.append((bad.line, sat, bad.field, bad.reason))
    recs, far = _drop_far_epochs(recs)
    dropped += far
    dropped.sort()
    name = os.path.basename(str(path))
    n_read = len(recs) + len(dropped)
    if not recs:
        if dropped:
            ln, sat, fld, why = dropped[0]
            raise FormatError(path, ln, fld, f"no usable ephemeris: all {n_read} GPS/Galileo/"
                              f"BeiDou records are implausible (first, {sat}: {why})")
        raise FormatError(path, None, None, "no GPS, Galileo or BeiDou ephemeris record in the "
                          "file (header only, or only other systems)")
    if dropped:
        first = "; ".join(f"line {ln} {sat} field '{fld}': {why}"
                          for ln, sat, fld, why in dropped[:3])
        more = f"; ... ({len(dropped) - 3} more)" if len(dropped) > 3 else ""
        warnings.warn(f"{name}: {len(dropped)} of {n_read} ephemeris records dropped as "
                      f"implausible: {first}{more}", EphemerisScreeningWarning, stacklevel=2)
    nav = NavigationData.from_records(recs, iono=iono, time_corr=tcorr, leap_seconds=leap,
                                      version=version, source=str(path),
                                      rejected=tuple(dropped))
    if not nav.usable.any():
        raise FormatError(path, None, "SV health", f"no usable ephemeris: all {len(nav)} "
                          "records are flagged unhealthy")
    if screen:
        nav = screen_neighbours(nav)
    return nav


def _drop_far_epochs(recs: list[dict], max_days: float = 7.0):
    """Drop records whose toc is more than ``max_days`` from the median toc of the file
    (a year or month typo in one epoch line). Returns (kept, dropped rows)."""
    if len(recs) < 3:
        return recs, []
    t = np.array([r["toc_week"] * float(SECONDS_PER_WEEK) + r["toc_sow"] for r in recs])
    med = median(t)
    far = np.abs(t - med) > max_days * 86400.0
    out = []
    for r, f in zip(recs, far):
        if f:
            out.append((r["_line"], f"{r['system']}{r['prn']:02d}", "epoch",
                        f"epoch (GPS week {r['toc_week']} {r['toc_sow']:.0f} s) is "
                        f"{abs(r['toc_week'] * SECONDS_PER_WEEK + r['toc_sow'] - med) / 86400:.1f} "
                        f"days from the file's median epoch"))
    return [r for r, f in zip(recs, far) if not f], out

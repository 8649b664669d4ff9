"""RTKLIB stream time-tag files (``str2str -t``, ``FILE.tag``) and GPST stamps for a logged stream.

Format (little-endian; RTKLIB ``stream.c``, demo5 and 2.4.3)::

    bytes  0..59   text header, e.g. "TIMETAG RTKLIB demo5", zero padded
    bytes 60..63   uint32  tick of the logger's millisecond clock when the file was
                           opened (``file->tick_f``; the data README calls it "tick
                           frequency": it is not a frequency and is not needed here)
    bytes 64..67   uint32  start time, integer seconds (GPST counted like Unix time:
                           seconds since 1970-01-01 in the GPST scale, RTKLIB gtime_t)
    bytes 68..75   float64 start time, fraction of a second
    then records   uint32 ms since the start, uint32 byte offset

Each record is written right after a chunk of received bytes was appended to the
stream file: the offset is ``ftell`` **after** the write, so the bytes
``[previous offset, offset)`` were received at ``start + ms / 1000`` (GPST).

Stamping a text stream (an IMU CSV whose lines carry the IMU's own tick): a line is
complete when its newline byte ``e`` has arrived, i.e. at the first record whose
offset is ``> e``: its *receive time*. Receive times carry the serial/USB/OS
latency and its jitter (several ms, one-sided, bunched by the chunking: one record
often completes several lines at once), so the IMU tick is mapped to GPST by a
robust straight line ``t_gpst = a + b (tick - tick_ref)`` fitted to (tick, receive
time) (:func:`fit_tick_to_gpst`, Tukey-biweight IRLS with a MAD scale). The line's
constant part includes the *mean* transport latency: the remaining constant delay
between the physical sample time and its line's arrival is not observable from the
tag and is the ``time_offset`` of the config (the drive-0708 author: -0.125 s with
his own, different, mapping; see ``docs/real_data.md``). ``b`` absorbs the IMU
clock's rate error against GPST.

Files converted to LF line ends after logging (a CRLF stream copied through git or
an editor) no longer match the offsets: the last offset exceeds the file size by
exactly the number of lines. That case is recognised (no CR left in the file and
``last offset == size + number of newlines``) and the offsets are mapped through the
removed CRs; anything else that does not match (an offset beyond the file, offsets
or times going backwards, a truncated record) is an :class:`InputError` naming the
tag file and the record.

The tag must also cover the stream it tags (issue 21): its last offset must reach the
stream's size (the CRLF size for a converted file) to within :data:`TAIL_TOL_BYTES` or
:data:`TAIL_TOL_FRAC` of the size, whichever is larger, and the fitted clock rate must
be within :data:`MAX_RATE_PPM` of GPST (a real crystal is tens of ppm off; drive-0708:
+13 ppm; its tag cut to half its records gave 2.2 % through the LF-only reading).
Otherwise the tag is refused, naming the tag file and its last record (coverage) or the
fit (rate), and fewer than :data:`MIN_PAIRS` stamped lines is refused too.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass

import numpy as np

from .errors import InputError

__all__ = ["TimeTag", "TickFit", "read_tag", "line_receive_times", "fit_tick_to_gpst", "stamp_stream_lines",
           "GPST_UNIX_OFFSET", "check_coverage", "MAX_RATE_PPM"]

HEADER_LEN = 60
PREFIX_LEN = 76                      # 60 text + uint32 tick + uint32 + float64 start time
GPST_UNIX_OFFSET = 315964800         # 1980-01-06 00:00:00 as seconds since 1970-01-01
#: uncovered stream tail a tag may leave (bytes, or fraction of the stream size: the larger)
TAIL_TOL_BYTES, TAIL_TOL_FRAC = 4096, 0.01
#: largest plausible rate error of the logger/IMU clock against GPST (ppm)
MAX_RATE_PPM = 1000.0
#: fewest (tick, receive time) pairs a clock fit needs
MIN_PAIRS = 10


@dataclass(frozen=True, eq=False)
class TimeTag:
    """A parsed tag file: ``header`` text, ``tick_open`` (uint32 ms clock at open),
    ``start_int`` + ``start_frac`` (GPST as Unix-epoch seconds), ``ms (K,)`` ms since
    the start, ``offset (K,)`` byte offset of the stream after each received chunk."""

    path: str
    header: str
    tick_open: int
    start_int: int
    start_frac: float
    ms: np.ndarray
    offset: np.ndarray

    @property
    def start_gps_s(self) -> float:
        """Start time as seconds since the GPS epoch (GPST)."""
        return float(self.start_int - GPST_UNIX_OFFSET) + float(self.start_frac)

    def __len__(self):
        return len(self.ms)


def read_tag(path) -> TimeTag:
    """Read and check an RTKLIB ``.tag`` file (module doc). Raises :class:`InputError`
    (file = the tag, field = ``record N`` 0-based) for a short header, a truncated
    record, a header that is not RTKLIB's, or times / offsets going backwards."""
    fname = os.path.basename(str(path))
    try:
        with open(path, "rb") as fh:
            b = fh.read()
    except OSError as e:
        raise InputError(fname, None, None, f"cannot open: {e.strerror or e}") from None
    if len(b) < PREFIX_LEN:
        raise InputError(fname, None, "header", f"file has {len(b)} bytes, a tag header needs {PREFIX_LEN}")
    head = b[:HEADER_LEN].split(b"\0", 1)[0].decode("ascii", "replace").strip()
    if not head.startswith("TIMETAG RTKLIB"):
        raise InputError(fname, None, "header", f"not an RTKLIB time-tag file (header {head[:30]!r})")
    tick_open, = struct.unpack("<I", b[60:64])
    s_int, s_frac = struct.unpack("<Id", b[64:76])
    if not (0.0 <= s_frac < 1.0):
        raise InputError(fname, None, "header", f"start-time fraction {s_frac!r} not in [0, 1)")
    body = len(b) - PREFIX_LEN
    n = body // 8
    if body % 8:
        raise InputError(fname, None, f"record {n}", f"truncated record ({body % 8} of 8 bytes at the end)")
    r = np.frombuffer(b, dtype="<u4", count=2 * n, offset=PREFIX_LEN).reshape(n, 2).astype(np.int64)
    ms, off = r[:, 0], r[:, 1]
    for arr, what in ((ms, "time (ms)"), (off, "byte offset")):
        bad = np.flatnonzero(np.diff(arr) < 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise InputError(fname, None, f"record {i}", f"{what} goes backwards: {arr[i]} after {arr[i - 1]} "
                             "(not a time-tag file of one stream?)")
    return TimeTag(str(path), head, int(tick_open), int(s_int), float(s_frac), ms, off)


def line_receive_times(tag: TimeTag, stream_path):
    """Per line of the text stream: ``(end (L,) int`` byte offset of its newline in the
    logged stream, ``t_recv (L,)`` GPST seconds since the GPS epoch when it had been
    received (NaN after the last record), ``lines (L,)`` the lines' bytes, ``info`` dict
    (``crlf_restored``, ``n_lines``, ``stream_size``)). Only newline-terminated lines."""
    sname = os.path.basename(str(stream_path))
    try:
        with open(stream_path, "rb") as fh:
            data = fh.read()
    except OSError as e:
        raise InputError(sname, None, None, f"cannot open: {e.strerror or e}") from None
    size = len(data)
    nl = np.flatnonzero(np.frombuffer(data, dtype=np.uint8) == 10).astype(np.int64)
    info = {"stream_size": size, "n_lines": int(nl.size), "crlf_restored": False}
    end = nl
    last = int(tag.offset[-1]) if len(tag) else 0
    tname = os.path.basename(tag.path)
    full = size
    if last > size:
        if b"\r" not in data and last <= size + nl.size:
            end = nl + np.arange(1, nl.size + 1)         # the CR removed before each LF
            info["crlf_restored"] = True
            full = size + int(nl.size)
        else:
            i = int(np.argmax(tag.offset > size))
            raise InputError(tname, None, f"record {i}",
                             f"byte offset {int(tag.offset[i])} beyond the size of {sname} ({size} bytes): "
                             "the tag does not belong to this stream")
    check_coverage(tag, full, sname)
    j = np.searchsorted(tag.offset, end + 1, side="left")    # first record with offset > end
    t = np.full(end.size, np.nan)
    ok = j < len(tag)
    t[ok] = tag.start_gps_s + tag.ms[j[ok]] * 1e-3
    lines = data.split(b"\n")[: nl.size]
    return end, t, lines, info


def check_coverage(tag: TimeTag, stream_size: int, stream_name: str) -> None:
    """The tag's last byte offset must reach ``stream_size`` (the stream as logged) to
    within max(:data:`TAIL_TOL_BYTES`, :data:`TAIL_TOL_FRAC` x size); else an
    :class:`InputError` naming the tag and its last record (a tag cut short, or the tag
    of a shorter stream)."""
    name = os.path.basename(tag.path)
    if len(tag) == 0:
        raise InputError(name, None, "record 0", f"no time-tag record: the tag covers none of {stream_name}")
    last = int(tag.offset[-1])
    tol = max(TAIL_TOL_BYTES, TAIL_TOL_FRAC * stream_size)
    if stream_size - last > tol:
        raise InputError(name, None, f"record {len(tag) - 1}",
                         f"the last record reaches byte {last} of the {stream_size}-byte stream "
                         f"{stream_name} ({100.0 * (stream_size - last) / max(stream_size, 1):.1f} % "
                         f"not covered, at most {tol:.0f} bytes allowed): the tag file is truncated "
                         "or belongs to another stream")


@dataclass(frozen=True)
class TickFit:
    """``t_gps = a + b * (tick - tick_ref)`` (s since the GPS epoch; tick in s).
    Residual statistics of the receive times about the line (s): ``rms`` of the
    inliers, ``mad`` (1.4826 x median absolute deviation), ``p01`` / ``p99``
    percentiles (the latency spread), ``n`` pairs, ``n_out`` rejected (> 4 scale)."""

    a: float
    b: float
    tick_ref: float
    rms: float
    mad: float
    p01: float
    p99: float
    n: int
    n_out: int

    def __call__(self, tick_s):
        return self.a + self.b * (np.asarray(tick_s, float) - self.tick_ref)

    def as_dict(self) -> dict:
        return {"a_gps_s": self.a, "rate_ppm": (self.b - 1.0) * 1e6, "tick_ref_s": self.tick_ref,
                "resid_rms_s": self.rms, "resid_mad_s": self.mad, "resid_p01_s": self.p01,
                "resid_p99_s": self.p99, "n": self.n, "n_outliers": self.n_out}


def fit_tick_to_gpst(tick_s, t_recv, iters: int = 20) -> TickFit:
    """Robust line ``t_recv ~ a + b (tick - tick_ref)``: least squares start, then
    Tukey-biweight IRLS (c = 4.685 x MAD scale). ``tick_s`` and ``t_recv`` in s; NaN
    pairs ignored. Raises ValueError for fewer than :data:`MIN_PAIRS` pairs
    (:func:`stamp_stream_lines` turns it into an :class:`InputError` naming the tag)."""
    x = np.asarray(tick_s, float)
    y = np.asarray(t_recv, float)
    m = np.isfinite(x) & np.isfinite(y)
    x, y = x[m], y[m]
    if x.size < MIN_PAIRS:
        raise ValueError(f"only {x.size} (tick, receive time) pairs: cannot fit the IMU clock")
    x0 = float(np.median(x))
    y0 = float(np.median(y))
    X = np.column_stack([np.ones_like(x), x - x0])
    w = np.ones_like(x)
    coef = np.zeros(2)
    s = 1.0
    for _ in range(iters):
        sw = np.sqrt(w)
        coef_new, *_ = np.linalg.lstsq(X * sw[:, None], (y - y0) * sw, rcond=None)
        res = (y - y0) - X @ coef_new
        med = float(np.median(res))          # outliers bias the first (unweighted) intercept
        s = 1.4826 * float(np.median(np.abs(res - med))) or 1e-6
        u = (res - med) / (4.685 * s)
        w = np.where(np.abs(u) < 1, (1 - u ** 2) ** 2, 0.0)
        done = np.allclose(coef_new, coef, rtol=0, atol=1e-9)
        coef = coef_new
        if done:
            break
    res = (y - y0) - X @ coef
    inl = np.abs(res - np.median(res)) < 4 * s
    return TickFit(a=y0 + float(coef[0]), b=float(coef[1]), tick_ref=x0,
                   rms=float(np.sqrt(np.mean(res[inl] ** 2))), mad=s, p01=float(np.percentile(res, 1)),
                   p99=float(np.percentile(res, 99)), n=int(x.size), n_out=int((~inl).sum()))


def stamp_stream_lines(stream_path, tag_path, tick_column: int, tick_scale: float = 1e-3,
                       delimiter: str | None = ",") -> tuple[TickFit, dict]:
    """Fit the tick -> GPST line of a text stream logged with a tag file: read the tag,
    find each line's receive time, take the tick from field ``tick_column`` (0-based;
    ``tick_scale`` s per tick unit, 1e-3 for ms) of every complete line that parses,
    and fit (:func:`fit_tick_to_gpst`). Returns the fit and an info dict. Refuses
    (:class:`InputError` naming the tag) a tag that does not cover the stream, fewer
    than :data:`MIN_PAIRS` stamped lines, or a clock rate beyond :data:`MAX_RATE_PPM`."""
    tag = read_tag(tag_path)
    _, t, lines, info = line_receive_times(tag, stream_path)
    tick = np.full(len(lines), np.nan)
    for i, ln in enumerate(lines):
        f = ln.split(delimiter.encode() if delimiter else None)
        if len(f) > tick_column:
            try:
                tick[i] = float(f[tick_column]) * tick_scale
            except ValueError:
                pass
    tname = os.path.basename(str(tag_path))
    n_pairs = int((np.isfinite(tick) & np.isfinite(t)).sum())
    if n_pairs < MIN_PAIRS:
        raise InputError(tname, None, f"record {len(tag) - 1}",
                         f"only {n_pairs} stamped lines of {os.path.basename(str(stream_path))} with a "
                         f"tick (at least {MIN_PAIRS} needed to fit the IMU clock)")
    fit = fit_tick_to_gpst(tick, t)
    ppm = (fit.b - 1.0) * 1e6
    if not (np.isfinite(ppm) and abs(ppm) <= MAX_RATE_PPM):
        raise InputError(tname, None, "clock fit",
                         f"the IMU clock fitted through the tag runs {ppm:+.0f} ppm against GPST (bound "
                         f"+-{MAX_RATE_PPM:g} ppm; a real clock is tens of ppm off): the tag file does not "
                         f"match {os.path.basename(str(stream_path))} (truncated or edited tag?)")
    info.update(tag_records=len(tag), tag_start_gps_s=tag.start_gps_s, tag_header=tag.header,
                lines_with_tick=int(np.isfinite(tick).sum()), lines_received=int(np.isfinite(t).sum()))
    return fit, info

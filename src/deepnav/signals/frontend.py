"""IF / baseband sample files: a registry of sample formats, a reader and a writer.

A *format* says how bytes become samples:

* ``bits`` per component (1, 2, 4, 8, 16);
* ``complex``: interleaved I, Q (I first) or real samples;
* ``encoding`` of a sub-byte or byte component:
  ``'twos'`` (two's complement integer), ``'sign'`` (1 bit: 0 -> +1, 1 -> -1),
  ``'offset'`` (unsigned, value - 2^(b-1)), ``'sm'`` (sign-magnitude, sign the high bit);
* ``order`` of sub-byte fields inside a byte: ``'lsb'`` (first sample in the least
  significant bits) or ``'msb'``; 16-bit words are little-endian.

Samples come back as integers as written (float32 arrays of the decoded values; no
offset removed, no scaling), real ``(N,)`` or complex ``(N,)``. Frequencies: ``fs`` the
sampling rate (Hz), ``fif`` the intermediate frequency (Hz) of the carrier in the
samples (0 for baseband I/Q): the frequency at which a carrier of zero Doppler appears.
A spectrally inverted front end (e.g. a low-side LO) is declared with ``inverted=True``:
a carrier of Doppler f_D then appears at ``fif - f_D`` with its phase reversed (the
shared file is not inverted: its Dopplers match the prediction with ``inverted=False``).

Registered names (:data:`FORMATS`): ``int8``, ``int8iq``, ``int16``, ``int16iq``,
``uint8`` (offset binary), ``int4``/``int4iq`` (two nibbles a byte, low nibble
first), ``int2``/``int2iq`` (four 2-bit two's complement fields a byte, LSB pair first),
``sign1``/``sign1iq`` (eight 1-bit signs a byte, MSB first, 0 -> +1), and
``sxnsr2``: the IFEN SX-NSR 2-bit real stream of the shared flight recording
(four samples a byte, least significant pair first, two's complement:
00 = 0, 01 = +1, 10 = -2, 11 = -1) -- identical to ``int2``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepnav.io.errors import InputError

__all__ = ["SampleFormat", "FORMATS", "get_format", "Recording", "read_samples", "write_samples",
           "decode_bytes", "encode_samples"]


@dataclass(frozen=True)
class SampleFormat:
    """How samples are stored (see the module docstring)."""

    name: str
    bits: int
    complex: bool
    encoding: str = "twos"      # 'twos', 'sign', 'offset', 'sm'
    order: str = "lsb"          # sub-byte field order: 'lsb' or 'msb'

    def __post_init__(self):
        if self.bits not in (1, 2, 4, 8, 16):
            raise ValueError(f"format {self.name}: bits must be 1, 2, 4, 8 or 16, got {self.bits}")
        if self.encoding not in ("twos", "sign", "offset", "sm"):
            raise ValueError(f"format {self.name}: unknown encoding {self.encoding!r}")
        if (self.encoding == "sign") != (self.bits == 1):
            raise ValueError(f"format {self.name}: 'sign' encoding is the 1-bit one")
        if self.order not in ("lsb", "msb"):
            raise ValueError(f"format {self.name}: order must be 'lsb' or 'msb'")

    @property
    def components_per_sample(self) -> int:
        return 2 if self.complex else 1

    @property
    def bytes_per_unit(self) -> int:
        """Smallest whole number of bytes holding an integer number of samples."""
        bits = self.bits * self.components_per_sample
        return max(1, bits // 8) if bits >= 8 else 1

    @property
    def samples_per_unit(self) -> int:
        bits = self.bits * self.components_per_sample
        return 8 // bits if bits < 8 else 1

    @property
    def levels(self) -> np.ndarray:
        """The decoded values of the 2^bits codes, indexed by code (sub-byte formats)."""
        b = self.bits
        codes = np.arange(2 ** b)
        if self.encoding == "sign":
            return np.where(codes == 0, 1.0, -1.0)
        if self.encoding == "twos":
            return np.where(codes >= 2 ** (b - 1), codes - 2 ** b, codes).astype(float)
        if self.encoding == "offset":
            return (codes - 2 ** (b - 1)).astype(float)
        mag = codes & (2 ** (b - 1) - 1)                     # sign-magnitude
        return np.where(codes >= 2 ** (b - 1), -mag, mag).astype(float)


FORMATS: dict[str, SampleFormat] = {f.name: f for f in (
    SampleFormat("int8", 8, False), SampleFormat("int8iq", 8, True),
    SampleFormat("uint8", 8, False, "offset"),
    SampleFormat("int16", 16, False), SampleFormat("int16iq", 16, True),
    SampleFormat("int4", 4, False), SampleFormat("int4iq", 4, True),
    SampleFormat("int2", 2, False), SampleFormat("int2iq", 2, True),
    SampleFormat("sign1", 1, False, "sign", "msb"), SampleFormat("sign1iq", 1, True, "sign", "msb"),
    SampleFormat("sxnsr2", 2, False, "twos", "lsb"),
)}


def get_format(name: str | SampleFormat) -> SampleFormat:
    """Look a format up by name (or pass a :class:`SampleFormat` through)."""
    if isinstance(name, SampleFormat):
        return name
    try:
        return FORMATS[str(name).lower()]
    except KeyError:
        raise InputError("<format>", None, None,
                         f"unknown sample format {name!r}; known: {', '.join(sorted(FORMATS))}") from None


@dataclass(frozen=True)
class Recording:
    """Samples of one recording: ``samples`` (N,) float32 (real) or complex64, ``fs`` Hz,
    ``fif`` Hz, ``inverted`` spectrum flag, ``t0_offset_s`` start time within the file (s),
    ``source`` the file name."""

    samples: np.ndarray
    fs: float
    fif: float
    inverted: bool = False
    t0_offset_s: float = 0.0
    source: str = "<memory>"

    @property
    def is_complex(self) -> bool:
        return np.iscomplexobj(self.samples)

    @property
    def duration_s(self) -> float:
        return self.samples.shape[0] / self.fs


def decode_bytes(raw: np.ndarray, fmt: SampleFormat) -> np.ndarray:
    """Decode a uint8 byte array into samples (float32 or complex64), shape (N,)."""
    raw = np.asarray(raw, dtype=np.uint8)
    b = fmt.bits
    if b == 16:
        comp = raw.view("<i2").astype(np.float32)
    elif b == 8:
        comp = (raw.view(np.int8).astype(np.float32) if fmt.encoding == "twos"
                else raw.astype(np.float32) - 128.0 if fmt.encoding == "offset"
                else fmt.levels.astype(np.float32)[raw])
    else:
        per = 8 // b
        mask = (1 << b) - 1
        shifts = np.arange(per) * b
        if fmt.order == "msb":
            shifts = shifts[::-1]
        codes = (raw[:, None] >> shifts[None, :].astype(np.uint8)) & mask
        comp = fmt.levels.astype(np.float32)[codes.ravel()]
    if fmt.complex:
        comp = comp[: comp.size // 2 * 2]
        return (comp[0::2] + 1j * comp[1::2]).astype(np.complex64)
    return comp.astype(np.float32)


def encode_samples(values: np.ndarray, fmt: SampleFormat) -> bytes:
    """Inverse of :func:`decode_bytes` for samples already on the format's levels
    (integers; complex for I/Q formats). Values not on a level raise ValueError."""
    v = np.asarray(values)
    if fmt.complex:
        comp = np.empty(2 * v.size, dtype=float)
        comp[0::2], comp[1::2] = v.real, v.imag
    else:
        if np.iscomplexobj(v):
            raise ValueError(f"format {fmt.name} is real; got complex samples")
        comp = v.astype(float)
    b = fmt.bits
    if b == 16:
        return comp.astype("<i2").tobytes()
    if b == 8 and fmt.encoding == "twos":
        return comp.astype(np.int8).tobytes()
    lv = fmt.levels
    code = np.full(comp.shape, -1, dtype=np.int64)
    for c, l in enumerate(lv):
        code[comp == l] = c
    if np.any(code < 0):
        raise ValueError(f"format {fmt.name}: values off the levels {sorted(set(lv.tolist()))}")
    if b == 8:
        return code.astype(np.uint8).tobytes()
    per = 8 // b
    pad = (-code.size) % per
    code = np.concatenate([code, np.zeros(pad, dtype=np.int64)]).reshape(-1, per)
    shifts = np.arange(per) * b
    if fmt.order == "msb":
        shifts = shifts[::-1]
    return np.bitwise_or.reduce(code << shifts[None, :], axis=1).astype(np.uint8).tobytes()


def _check_rates(path, fs: float, fif: float, fmt: SampleFormat):
    if not np.isfinite(fs) or fs <= 0.0 or fs > 1e9:
        raise InputError(path, None, "fs", f"sampling rate must be in (0, 1e9] Hz, got {fs}")
    if not np.isfinite(fif) or abs(fif) >= (fs if fmt.complex else 0.5 * fs):
        lim = "fs" if fmt.complex else "fs/2"
        raise InputError(path, None, "fif", f"intermediate frequency {fif} Hz must satisfy |fif| < {lim}"
                         f" = {fs if fmt.complex else 0.5 * fs} Hz for {'complex' if fmt.complex else 'real'}"
                         f" samples (format {fmt.name})")


def read_samples(path, fmt: str | SampleFormat, fs: float, fif: float, start_s: float = 0.0,
                 duration_s: float | None = None, inverted: bool = False) -> Recording:
    """Read a recording (or the window ``[start_s, start_s + duration_s)`` of it).

    Raises :class:`InputError` naming the file for an unknown format, impossible rates,
    a file size that is not a whole number of sample units, a window outside the file, or
    samples that cannot be signal (all one value: a wrong format or an empty capture).
    """
    f = get_format(fmt)
    path = Path(path)
    _check_rates(path, fs, fif, f)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    size = os.path.getsize(path)
    unit = f.bytes_per_unit
    if size == 0:
        raise InputError(path, None, None, "empty file")
    if size % unit:
        raise InputError(path, None, None, f"size {size} bytes is not a multiple of {unit} bytes"
                         f" (one {f.name} sample unit): wrong format?")
    n_total = size // unit * f.samples_per_unit
    i0 = int(round(start_s * fs))
    n = n_total - i0 if duration_s is None else int(round(duration_s * fs))
    if i0 < 0 or n <= 0 or i0 + n > n_total:
        raise InputError(path, None, None, f"window start {start_s} s, duration {duration_s} s is outside"
                         f" the recording ({n_total} samples = {n_total / fs:.6f} s at fs = {fs} Hz)")
    u0 = i0 // f.samples_per_unit
    u1 = -(-(i0 + n) // f.samples_per_unit)
    with open(path, "rb") as fh:
        fh.seek(u0 * unit)
        raw = np.frombuffer(fh.read((u1 - u0) * unit), dtype=np.uint8)
    s = decode_bytes(raw, f)
    off = i0 - u0 * f.samples_per_unit
    s = s[off: off + n]
    if s.size < 2 or float(np.ptp(s.real)) == 0.0 and float(np.ptp(s.imag if f.complex else s)) == 0.0:
        raise InputError(path, None, None, f"all {s.size} samples have one value: not a signal"
                         f" (wrong format {f.name}?)")
    return Recording(s, float(fs), float(fif), bool(inverted), i0 / fs, path.name)


def write_samples(path, values: np.ndarray, fmt: str | SampleFormat) -> int:
    """Write samples on the format's levels; returns bytes written."""
    f = get_format(fmt)
    data = encode_samples(values, f)
    Path(path).write_bytes(data)
    return len(data)
